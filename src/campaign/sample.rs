//! A deterministic, stratified subset of a campaign's runs, chosen on axis indices.
//!
//! A slice of a campaign is a list of `run_id`s, so every sampled run keeps its id, its
//! parameters and its seeds, and its metrics row equals the full campaign's row. The
//! choice depends only on the axis lengths, the campaign seed and the requested size:
//! never on threads, shards or the machine. Nothing here expands the grid; memory is
//! O(N + Σ min(n_a, 2²⁰)).
//!
//! The rule (a Latin-hypercube design on the grid): sample `i` takes, on axis `a` of
//! length `n_a`, the index `π_{a,⌊i/n_a⌋}(i mod n_a)`, where `π_{a,0}, π_{a,1}, …` are
//! successive Fisher-Yates permutations of `0..n_a` drawn from the ChaCha8 stream of
//! axis `a`. Each block of `n_a` consecutive samples therefore visits every value of
//! axis `a` once, and the independent permutations decorrelate the axes. The index tuple
//! becomes a `run_id` by [`Campaign::run`]'s mixed radix (first axis slowest). Duplicate
//! tuples are dropped and the shortfall is filled from the flat range
//! ([`sample_flat`]), so the result always has `min(N, len)` ids, sorted. An axis longer
//! than [`PERMUTED_BY_TABLE`] draws each block's permutation as a keyed Feistel network
//! instead of a Fisher-Yates table, so no table of 2³² indices is ever built.

use super::Campaign;
use crate::noise::generator::splitmix64;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashSet;
use std::fmt;
use std::str::FromStr;

/// How many runs to sample: a count, or a percentage of the campaign.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SampleSize {
    /// Exactly this many runs (all of them if the campaign is smaller).
    Count(u64),
    /// This percentage of the runs, rounded up: `N = ⌈p·len/100⌉`.
    Percent(f64),
}

impl SampleSize {
    /// The number of runs this size selects from a campaign of `len` runs: at least one,
    /// at most `len`.
    pub fn count(self, len: u64) -> u64 {
        let n = match self {
            SampleSize::Count(n) => n,
            SampleSize::Percent(p) => (p / 100.0 * len as f64).ceil() as u64,
        };
        n.clamp(1, len.max(1))
    }
}

impl fmt::Display for SampleSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SampleSize::Count(n) => write!(f, "{n}"),
            SampleSize::Percent(p) => write!(f, "{p}%"),
        }
    }
}

/// A sample size that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "invalid sample size '{0}'; expected a run count ≥ 1 (e.g. 6) or a percentage in (0, 100] (e.g. 1%)"
)]
pub struct SampleSizeError(pub String);

impl FromStr for SampleSize {
    type Err = SampleSizeError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || SampleSizeError(s.to_string());
        let t = s.trim();
        if let Some(p) = t.strip_suffix('%') {
            let p: f64 = p.trim().parse().map_err(|_| bad())?;
            if !(p > 0.0 && p <= 100.0) {
                return Err(bad());
            }
            Ok(SampleSize::Percent(p))
        } else {
            let n: u64 = t.parse().map_err(|_| bad())?;
            if n == 0 {
                return Err(bad());
            }
            Ok(SampleSize::Count(n))
        }
    }
}

/// The sampled `run_id`s of `campaign`: `min(n, len)` distinct ids, sorted, stratified
/// over the grid axes as the [module](self) describes.
///
/// A campaign of one grid is stratified over that grid's axes (a zip counts as one axis)
/// and, with `[montecarlo]`, over the sample index as the innermost axis. Concatenated
/// grids fall back to [`sample_flat`] over all run ids.
pub fn sample(campaign: &Campaign, n: u64) -> Vec<u64> {
    SampleRule::of(campaign).ids(n)
}

/// What the sampled ids of a campaign depend on, and nothing else: a `run --sample`
/// records it in the manifest so that `status` can name the sampled runs without the
/// campaign file, and without a list of ids.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case")]
pub enum SampleRule {
    /// One grid: [`sample_grid`] over `lengths`, offset by the grid's first run.
    Grid {
        /// Axis lengths, first axis slowest (a zip is one axis; Monte Carlo samples last).
        lengths: Vec<u64>,
        /// Run id of the grid's first run.
        first_run: u64,
        /// Campaign seed.
        seed: u64,
    },
    /// Several grids: [`sample_flat`] over `0..len`.
    Flat {
        /// Runs in the campaign.
        len: u64,
        /// Campaign seed.
        seed: u64,
    },
}

impl SampleRule {
    /// The rule of `campaign`'s samples.
    pub fn of(campaign: &Campaign) -> Self {
        use super::grid::GridMode;
        let samples = campaign.samples();
        match campaign.grids() {
            [g] => {
                let mut lengths: Vec<u64> = match g.mode {
                    GridMode::Product => g.values.iter().map(super::Values::len).collect(),
                    GridMode::Zip => vec![g.points],
                };
                if samples > 1 {
                    lengths.push(samples);
                }
                SampleRule::Grid {
                    lengths,
                    first_run: g.first_run,
                    seed: campaign.seed,
                }
            }
            _ => SampleRule::Flat {
                len: campaign.len(),
                seed: campaign.seed,
            },
        }
    }

    /// Runs the rule covers (the campaign's length for a campaign's own rule), or `None`
    /// when the lengths overflow u64 (a rule read from a damaged file).
    pub fn covered_runs(&self) -> Option<u64> {
        match self {
            SampleRule::Grid {
                lengths, first_run, ..
            } => lengths
                .iter()
                .try_fold(1u64, |acc, &l| acc.checked_mul(l))
                .and_then(|n| n.checked_add(*first_run)),
            SampleRule::Flat { len, .. } => Some(*len),
        }
    }

    /// The `min(n, len)` sampled ids, sorted. Memory is O(n + Σ min(n_a, 2²⁰)).
    pub fn ids(&self, n: u64) -> Vec<u64> {
        match self {
            SampleRule::Grid {
                lengths,
                first_run,
                seed,
            } => sample_grid(lengths, *seed, n)
                .into_iter()
                .map(|local| first_run + local)
                .collect(),
            SampleRule::Flat { len, seed } => sample_flat(*len, *seed, n),
        }
    }
}

/// [`sample`] for a grid of axis lengths `lengths` (first axis slowest) and seed `seed`,
/// so the rule can be tested and reused without a campaign file.
///
/// # Panics
/// If an axis is empty or the grid has more than `u64::MAX` points: a [`Campaign`] refuses
/// both when it is built.
pub fn sample_grid(lengths: &[u64], seed: u64, n: u64) -> Vec<u64> {
    assert!(
        lengths.iter().all(|&l| l > 0),
        "every axis needs at least one value"
    );
    let len = lengths
        .iter()
        .try_fold(1u64, |acc, &l| acc.checked_mul(l))
        .expect("the grid size fits in u64");
    let n = n.min(len);
    if n == len {
        return (0..len).collect();
    }
    let key = sample_key(seed);
    let mut axes: Vec<AxisDraw> = lengths
        .iter()
        .enumerate()
        .map(|(a, &l)| AxisDraw::new(key, a as u64, l))
        .collect();
    let mut chosen: HashSet<u64> = HashSet::with_capacity(n as usize);
    let mut index = vec![0u64; lengths.len()];
    for i in 0..n {
        for (slot, axis) in index.iter_mut().zip(axes.iter_mut()) {
            *slot = axis.index(i);
        }
        chosen.insert(run_id_of(lengths, &index));
    }
    if (chosen.len() as u64) < n {
        // Rare collisions of tuples: fill up from the flat range, skipping chosen ids.
        for id in FlatWalk::new(len, seed) {
            if chosen.len() as u64 == n {
                break;
            }
            chosen.insert(id);
        }
    }
    let mut ids: Vec<u64> = chosen.into_iter().collect();
    ids.sort_unstable();
    ids
}

/// `min(n, len)` distinct ids from the flat range `0..len`, sorted: the fallback for
/// campaigns whose runs are not one grid (concatenated grids, Monte Carlo draws).
///
/// The ids are `(s + j·k) mod len` for `j = 0, 1, …`, with a start `s` and a stride `k`
/// coprime to `len` drawn from the seed, so they spread over the whole range.
pub fn sample_flat(len: u64, seed: u64, n: u64) -> Vec<u64> {
    let mut ids: Vec<u64> = FlatWalk::new(len, seed).take(n.min(len) as usize).collect();
    ids.sort_unstable();
    ids
}

/// The `run_id` of the index tuple `index` on a grid of `lengths`: mixed radix, first axis
/// slowest, the inverse of [`Campaign::run`].
pub fn run_id_of(lengths: &[u64], index: &[u64]) -> u64 {
    assert_eq!(lengths.len(), index.len(), "one index per axis");
    lengths.iter().zip(index).fold(0, |id, (&l, &i)| {
        assert!(i < l, "index {i} out of range 0..{l}");
        id * l + i
    })
}

/// The index tuple of `run_id` on a grid of `lengths`, as [`Campaign::run`] decodes it.
pub fn index_of(lengths: &[u64], run_id: u64) -> Vec<u64> {
    let mut rest = run_id;
    let mut index = vec![0; lengths.len()];
    for (slot, &l) in index.iter_mut().zip(lengths).rev() {
        *slot = rest % l;
        rest /= l;
    }
    index
}

/// ChaCha8 key of the sampling streams: four SplitMix64 outputs from
/// `seed ^ 0x7361_6D70_6C65_0000` (ASCII "sample"), little-endian, so sampling never
/// shares a stream with the noise sources of the same seed.
fn sample_key(seed: u64) -> [u8; 32] {
    let mut s = seed ^ 0x7361_6D70_6C65_0000;
    let mut key = [0u8; 32];
    for chunk in key.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix64(&mut s).to_le_bytes());
    }
    key
}

/// Axes up to this length are permuted by Fisher-Yates on a table of their indices (8 bytes
/// an index); a longer axis by a keyed Feistel permutation evaluated per index
/// ([`super::montecarlo::permute`]), so a 2³²-value axis costs no table.
pub const PERMUTED_BY_TABLE: u64 = 1 << 20;

/// Successive permutations of one axis's indices, drawn from that axis's stream.
struct AxisDraw {
    rng: ChaCha8Rng,
    perm: Vec<u64>,
    len: u64,
    /// The Feistel key of the current block, for an axis longer than [`PERMUTED_BY_TABLE`].
    key: u64,
}

impl AxisDraw {
    fn new(key: [u8; 32], axis: u64, len: u64) -> Self {
        let mut rng = ChaCha8Rng::from_seed(key);
        rng.set_stream(axis);
        let perm = if len <= PERMUTED_BY_TABLE {
            (0..len).collect()
        } else {
            Vec::new()
        };
        Self {
            rng,
            perm,
            len,
            key: 0,
        }
    }

    /// The axis index of sample `i`; samples must be asked for in order 0, 1, 2, …
    fn index(&mut self, i: u64) -> u64 {
        let len = self.len;
        let j = i % len;
        if len > PERMUTED_BY_TABLE {
            if j == 0 {
                self.key = self.rng.random();
            }
            return super::montecarlo::permute(self.key, len, j);
        }
        if j == 0 {
            // Fisher-Yates on u64 draws, portable across word sizes.
            for k in (1..len).rev() {
                let r = self.rng.random_range(0..=k);
                self.perm.swap(k as usize, r as usize);
            }
        }
        self.perm[j as usize]
    }
}

/// Every id of `0..len` once, as `(s + j·k) mod len` with `k` coprime to `len`.
struct FlatWalk {
    len: u64,
    next: u64,
    stride: u64,
    left: u64,
}

impl FlatWalk {
    fn new(len: u64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::from_seed(sample_key(seed));
        rng.set_stream(u64::MAX);
        let start = if len > 0 { rng.random_range(0..len) } else { 0 };
        let mut stride = if len > 1 { rng.random_range(1..len) } else { 1 };
        while gcd(stride, len) != 1 {
            stride += 1;
        }
        Self {
            len,
            next: start,
            stride,
            left: len,
        }
    }
}

impl Iterator for FlatWalk {
    type Item = u64;

    fn next(&mut self) -> Option<u64> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        let id = self.next;
        self.next =
            ((u128::from(self.next) + u128::from(self.stride)) % u128::from(self.len)) as u64;
        Some(id)
    }
}

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn sizes_parse_as_counts_or_percentages() {
        assert_eq!("6".parse(), Ok(SampleSize::Count(6)));
        assert_eq!("1%".parse(), Ok(SampleSize::Percent(1.0)));
        assert_eq!("12.5 %".parse(), Ok(SampleSize::Percent(12.5)));
        for bad in ["0", "-3", "0%", "101%", "x", "%", "1e3"] {
            assert!(bad.parse::<SampleSize>().is_err(), "{bad}");
        }
        assert_eq!(SampleSize::Percent(1.0).count(18), 1);
        assert_eq!(SampleSize::Percent(50.0).count(17), 9);
        assert_eq!(SampleSize::Count(40).count(18), 18);
    }

    #[test]
    fn run_id_of_inverts_the_campaign_rule() {
        let lengths = [3, 2, 3];
        for id in 0..18 {
            assert_eq!(run_id_of(&lengths, &index_of(&lengths, id)), id);
        }
        assert_eq!(index_of(&lengths, 1), [0, 0, 1]);
        assert_eq!(run_id_of(&[], &[]), 0);
    }

    #[test]
    fn the_smoke_sample_is_pinned() {
        // A change of the rule, of ChaCha8 or of rand's range sampling shows here.
        assert_eq!(sample_grid(&[3, 2, 3], 0, 6), [1, 3, 4, 6, 10, 17]);
    }

    #[test]
    fn a_grid_without_axes_has_one_run() {
        assert_eq!(sample_grid(&[], 7, 5), [0]);
    }

    #[test]
    fn the_flat_walk_visits_every_id_once() {
        for len in [1u64, 2, 9, 10, 97, 120] {
            let mut all = sample_flat(len, 3, len);
            all.dedup();
            assert_eq!(all, (0..len).collect::<Vec<_>>());
        }
    }

    proptest! {
        #[test]
        fn samples_are_unique_sorted_in_range_and_cover_every_axis_value(
            lengths in proptest::collection::vec(1u64..7, 0..5),
            seed in any::<u64>(),
            extra in 0u64..40,
        ) {
            let len: u64 = lengths.iter().product();
            let max_axis = lengths.iter().copied().max().unwrap_or(1);
            let n = max_axis + extra;
            let ids = sample_grid(&lengths, seed, n);
            prop_assert_eq!(ids.len() as u64, n.min(len));
            prop_assert!(ids.windows(2).all(|w| w[0] < w[1]));
            prop_assert!(ids.iter().all(|&id| id < len));
            for (a, &l) in lengths.iter().enumerate() {
                let mut seen = vec![false; l as usize];
                for &id in &ids {
                    seen[index_of(&lengths, id)[a] as usize] = true;
                }
                prop_assert!(seen.iter().all(|&s| s), "axis {} not covered", a);
            }
            prop_assert_eq!(sample_grid(&lengths, seed, n), ids);
        }
    }
}

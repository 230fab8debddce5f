//! Monte Carlo dispersions: `samples` draws of some parameters at every grid point.
//!
//! A draw depends only on (campaign seed, run id, parameter index), through one named
//! portable RNG (ChaCha8, keyed by the seed and the parameter, stream = run id), so a
//! run's values never depend on threads, shards or the order runs are asked for.
//!
//! `sequence` says how the `samples` draws of one grid point fill the parameter space.
//! Every design but `random` gives sample `s` of parameter `k` a point `u ∈ (0, 1)` and
//! draws the parameter's `u`-quantile; each is computed in O(1) per run from (campaign
//! seed, sample index, k) and the run's stream alone, so nothing is tabulated and
//! expansion stays lazy. The same design serves every grid point: sample `s` sits at the
//! same place at every point, which makes comparisons across grid points less noisy.
//! - `random`: independent draws (the default).
//! - `lhs` (or `latin_hypercube = true`): sample `s` falls in stratum `π_k(s)` of
//!   `samples` equal-probability strata, `π_k` a permutation derived from (seed, k) (a
//!   keyed Feistel network with cycle walking), and the position inside the stratum comes
//!   from the run's own stream.
//! - `sobol`: Owen-scrambled Sobol' points (Burley 2020, Joe–Kuo direction numbers, the
//!   `sobol_burley` crate), dimension `k`, scrambling seed from the campaign seed. The
//!   crate gives 23 bits; the rest of the 53 come from the run's stream, uniform inside the
//!   point's 2⁻²³ cell, which keeps every stratification the sequence has (it is at most
//!   2¹⁶ points) and acts as a deeper random scramble.
//! - `halton`: the radical inverse of `s` in the `k`-th prime base with an independent
//!   random permutation of the digits at every digit position (random digit scrambling,
//!   Matoušek 1998, as in Owen's 2017 randomised Halton), each permutation keyed by
//!   (seed, k, position), carried to the digit whose weight is below 2⁻⁵³.
//!
//! `design` says how the runs of a grid point use those points ([`Design`]). `plain` (the
//! default) gives each sample its own point, as above. `saltelli` and `morris` are the
//! designs of `dfsim sensitivity`: `samples` is then the number of Saltelli rows `N` (or
//! Morris trajectories `r`), and a grid point has `N·(d + 2)` (or `r·(d + 1)`) runs. A
//! Saltelli row's `A` and `B` are the first and last `d` dimensions of a `2d`-dimensional
//! point of the sequence, each coordinate computed from (seed, row, dimension) alone, so
//! that `A`, `B` and every `AB^(i)` of a row share their coordinates exactly; a Morris
//! trajectory's points come from [`crate::sensitivity::MorrisDesign`] (the sequence is
//! not used).

use crate::noise::generator::splitmix64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::Distribution as _;

/// A validated distribution of one dispersed parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// Uniform on `[low, high)`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Normal(mean, std²).
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        std: f64,
    },
    /// Normal(mean, std²) restricted to `[low, high]` (by inversion of the CDF; rand_distr
    /// has no truncated normal).
    TruncatedNormal {
        /// Mean of the untruncated normal.
        mean: f64,
        /// Its standard deviation.
        std: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// `exp(N(ln median, sigma²))`.
    Lognormal {
        /// Median.
        median: f64,
        /// Standard deviation of `ln x`.
        sigma: f64,
    },
    /// `exp(U(ln low, ln high))`.
    Loguniform {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
}

impl Distribution {
    /// Checks the parameters of `spec`, or says which one is wrong.
    pub fn new(spec: super::spec::DistSpec) -> Result<Self, String> {
        use super::spec::DistSpec as S;
        let finite = |name: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(format!("{name} must be finite, got {v}"))
            }
        };
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} must be finite and > 0, got {v}"))
            }
        };
        let ordered = |low: f64, high: f64| {
            if high > low {
                Ok(())
            } else {
                Err(format!("high = {high} must be > low = {low}"))
            }
        };
        Ok(match spec {
            S::Uniform { low, high } => {
                finite("low", low)?;
                finite("high", high)?;
                ordered(low, high)?;
                Self::Uniform { low, high }
            }
            S::Normal { mean, std } => {
                finite("mean", mean)?;
                positive("std", std)?;
                Self::Normal { mean, std }
            }
            S::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => {
                finite("mean", mean)?;
                positive("std", std)?;
                finite("low", low)?;
                finite("high", high)?;
                ordered(low, high)?;
                let mass = norm_cdf((high - mean) / std) - norm_cdf((low - mean) / std);
                if mass.is_nan() || mass <= 1e-9 {
                    return Err(format!(
                        "[{low}, {high}] holds almost none of Normal({mean}, {std}²); \
                         move the bounds towards the mean"
                    ));
                }
                Self::TruncatedNormal {
                    mean,
                    std,
                    low,
                    high,
                }
            }
            S::Lognormal { median, sigma } => {
                positive("median", median)?;
                positive("sigma", sigma)?;
                Self::Lognormal { median, sigma }
            }
            S::Loguniform { low, high } => {
                positive("low", low)?;
                positive("high", high)?;
                ordered(low, high)?;
                Self::Loguniform { low, high }
            }
        })
    }

    /// A typical value (mean, median or midpoint), used to check the parameter against
    /// the base scenario when the campaign is built.
    pub fn typical(&self) -> f64 {
        match *self {
            Self::Uniform { low, high } => 0.5 * (low + high),
            Self::Normal { mean, .. } => mean,
            Self::TruncatedNormal {
                mean, low, high, ..
            } => mean.clamp(low, high),
            Self::Lognormal { median, .. } => median,
            Self::Loguniform { low, high } => (low * high).sqrt(),
        }
    }

    /// The `u`-quantile, `0 < u < 1` (inverse CDF), for stratified sampling.
    pub fn quantile(&self, u: f64) -> f64 {
        match *self {
            Self::Uniform { low, high } => low + u * (high - low),
            Self::Normal { mean, std } => mean + std * norm_inv(u),
            Self::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => truncated_quantile(mean, std, low, high, u),
            Self::Lognormal { median, sigma } => median * (sigma * norm_inv(u)).exp(),
            Self::Loguniform { low, high } => (low.ln() + u * (high.ln() - low.ln())).exp(),
        }
    }

    /// One independent draw from `rng`, through rand_distr where it has the distribution.
    fn sample(&self, rng: &mut ChaCha8Rng) -> f64 {
        match *self {
            Self::Uniform { low, high } => rand_distr::Uniform::new(low, high)
                .expect("checked: low < high, both finite")
                .sample(rng),
            Self::Normal { mean, std } => rand_distr::Normal::new(mean, std)
                .expect("checked: std > 0")
                .sample(rng),
            Self::Lognormal { median, sigma } => rand_distr::LogNormal::new(median.ln(), sigma)
                .expect("checked: sigma > 0")
                .sample(rng),
            Self::TruncatedNormal { .. } | Self::Loguniform { .. } => self.quantile(open_unit(rng)),
        }
    }
}

/// How the samples of one grid point are placed (`[montecarlo] sequence`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sequence {
    /// Independent draws.
    #[default]
    Random,
    /// Latin hypercube: each parameter stratified over the samples.
    Lhs,
    /// Owen-scrambled Sobol' points (at most 2¹⁶ samples, 256 parameters).
    Sobol,
    /// Digit-scrambled Halton points.
    Halton,
}

/// How the runs of a grid point use the sequence's points (`[montecarlo] design`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Design {
    /// Each sample its own point.
    #[default]
    Plain,
    /// A Saltelli design over `samples` rows (first- and total-order Sobol' indices).
    Saltelli,
    /// Morris trajectories, `samples` of them.
    Morris,
}

/// The default grid levels of a Morris design (`[montecarlo] levels`).
pub const MORRIS_DEFAULT_LEVELS: u64 = 4;

/// The most samples per grid point a Sobol' design takes (`sobol_burley`'s limit).
pub const SOBOL_MAX_SAMPLES: u64 = 1 << 16;

/// The most parameters a Sobol' design takes (its direction numbers' dimensions).
pub const SOBOL_MAX_PARAMS: usize = sobol_burley::NUM_DIMENSIONS as usize;

/// One dispersed parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Dispersion {
    /// The parameter path (one of [`super::PARAMS`], drawable).
    pub param: String,
    /// Its distribution.
    pub dist: Distribution,
}

/// A campaign's `[montecarlo]` block, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarlo {
    /// Points per grid point: samples (`plain`), Saltelli rows or Morris trajectories.
    pub samples: u64,
    /// How the samples of a grid point are placed.
    pub sequence: Sequence,
    /// How the runs of a grid point use the points.
    pub design: Design,
    /// Grid levels of a Morris design (even, ≥ 2; unused by the others).
    pub levels: u64,
    /// The dispersed parameters, in path order.
    pub params: Vec<Dispersion>,
}

impl MonteCarlo {
    /// Runs per grid point: `samples`, `samples·(d + 2)` (Saltelli) or `samples·(d + 1)`
    /// (Morris), `d` the number of parameters.
    pub fn runs_per_point(&self) -> u64 {
        let d = self.params.len() as u64;
        match self.design {
            Design::Plain => self.samples,
            Design::Saltelli => self.samples * (d + 2),
            Design::Morris => self.samples * (d + 1),
        }
    }

    /// The Morris design of a campaign seeded `campaign_seed`.
    pub fn morris(&self, campaign_seed: u64) -> crate::sensitivity::MorrisDesign {
        crate::sensitivity::MorrisDesign {
            d: self.params.len(),
            levels: self.levels,
            seed: campaign_seed,
        }
    }

    /// The value of parameter `k` on run `run_id`, which is run `sample` of its grid point
    /// (`0 .. runs_per_point`).
    pub fn draw(&self, campaign_seed: u64, run_id: u64, sample: u64, k: usize) -> f64 {
        let dist = &self.params[k].dist;
        let u = match self.design {
            Design::Plain => {
                let key = mix(campaign_seed, k as u64);
                let mut rng = ChaCha8Rng::seed_from_u64(key);
                rng.set_stream(run_id);
                if self.sequence == Sequence::Random {
                    return dist.sample(&mut rng);
                }
                self.unit(campaign_seed, key, sample, k, &mut rng)
            }
            Design::Saltelli => {
                let d = self.params.len();
                let (row, matrix) = crate::sensitivity::saltelli_matrix(d, sample);
                let dim = if matrix.takes_b(k) { d + k } else { k };
                // Keyed by (seed, dimension), stream = row: never by the run.
                let key = mix(mix(campaign_seed, 0x5361_6C74_656C_6C69), dim as u64); // "Saltelli"
                let mut rng = ChaCha8Rng::seed_from_u64(key);
                rng.set_stream(row);
                self.unit(campaign_seed, key, row, dim, &mut rng)
            }
            Design::Morris => {
                let d = self.params.len() as u64;
                let (t, s) = (sample / (d + 1), (sample % (d + 1)) as usize);
                self.morris(campaign_seed).unit(t, s, k)
            }
        };
        dist.quantile(u.clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON / 2.0))
    }

    /// Point `index` of the sequence in dimension `dim`, in (0, 1); `key` keys the Latin
    /// hypercube's permutation and `rng` supplies what the sequence leaves random.
    fn unit(&self, seed: u64, key: u64, index: u64, dim: usize, rng: &mut ChaCha8Rng) -> f64 {
        match self.sequence {
            Sequence::Random => open_unit(rng),
            Sequence::Lhs => {
                let stratum = permute(mix(key, 0x4C48_5300), self.samples, index);
                (stratum as f64 + open_unit(rng)) / self.samples as f64
            }
            Sequence::Sobol => sobol_unit(seed, dim, index, rng),
            Sequence::Halton => halton_unit(seed, dim, index),
        }
    }
}

/// Domain-separated key of parameter `k` under `seed`, so dispersion streams never
/// coincide with the noise streams derived from the same campaign seed.
fn mix(seed: u64, k: u64) -> u64 {
    let mut s = seed ^ 0x6D6F_6E74_6563_6172; // "montecar"
    let a = splitmix64(&mut s);
    let mut t = k ^ a;
    splitmix64(&mut t)
}

/// Point `sample` of the Owen-scrambled Sobol' sequence in dimension `k`, refined below
/// the crate's 2⁻²³ resolution by the run's stream.
fn sobol_unit(seed: u64, k: usize, sample: u64, rng: &mut ChaCha8Rng) -> f64 {
    const CELL: f64 = 1.0 / (1u64 << 23) as f64;
    let scramble = mix(seed, 0x536F_626F_6C00_0000) as u32; // "Sobol"
    let index = u32::try_from(sample).expect("checked: samples ≤ 2¹⁶");
    let k = u32::try_from(k).expect("checked: at most 256 parameters");
    f64::from(sobol_burley::sample(index, k, scramble)) + CELL * open_unit(rng)
}

/// Point `sample` of the digit-scrambled Halton sequence in dimension `k` (base: the
/// `k`-th prime), digits `d_j` of `sample` mapped to `Σ_j σ_kj(d_j) b^−(j+1)`.
fn halton_unit(seed: u64, k: usize, sample: u64) -> f64 {
    let base = nth_prime(k);
    // Digits until b^−D < 2⁻⁵³: the ones after cannot change the double.
    let digits = (53.0 * std::f64::consts::LN_2 / (base as f64).ln()).ceil() as u32;
    let key = mix(seed, 0x4861_6C74_6F6E_0000 ^ k as u64); // "Halton"
    let mut n = sample;
    let mut scrambled = Vec::with_capacity(digits as usize);
    for j in 0..digits {
        scrambled.push(permute(mix(key, u64::from(j)), base, n % base));
        n /= base;
    }
    scrambled
        .iter()
        .rev()
        .fold(0.0, |u, &d| (d as f64 + u) / base as f64)
}

/// The `k`-th prime, `k = 0` → 2 (trial division: `k` is a parameter count).
fn nth_prime(k: usize) -> u64 {
    (2u64..)
        .filter(|&n| (2..).take_while(|d| d * d <= n).all(|d| n % d != 0))
        .nth(k)
        .expect("there are infinitely many primes")
}

/// A uniform draw in the open interval (0, 1): 53 random bits, centred in their cell.
fn open_unit(rng: &mut ChaCha8Rng) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

/// A keyed permutation of `0..n`, evaluated at `i < n`: a 4-round Feistel network on the
/// smallest even bit width holding `n`, walked until it lands below `n` (at most 4
/// expected steps, since that domain is < 4n).
pub fn permute(key: u64, n: u64, i: u64) -> u64 {
    assert!(i < n, "permute: index {i} out of 0..{n}");
    if n == 1 {
        return 0;
    }
    let bits = 64 - (n - 1).leading_zeros();
    let half = bits.div_ceil(2);
    let mask = (1u64 << half) - 1;
    let mut x = i;
    loop {
        let (mut l, mut r) = (x >> half, x & mask);
        for round in 0..4u64 {
            let mut s = key ^ (round << 58) ^ r;
            let f = splitmix64(&mut s) & mask;
            (l, r) = (r, l ^ f);
        }
        x = (l << half) | r;
        if x < n {
            return x;
        }
    }
}

/// Φ(x), the standard normal CDF: `erfc(−x/√2)/2` through libm's erfc (the FreeBSD/musl
/// one, about 1 ulp). Not statrs's: its erfc truncates Boost's offsets `b` to ten digits,
/// which costs it about 5·10⁻¹¹ relative error for `x/√2` above ½.
pub fn norm_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// Φ⁻¹(p), `0 < p < 1`: `−√2·erfc⁻¹(2p)` through statrs, the formula of its
/// `Normal::inverse_cdf`. The lower tail keeps full relative precision down to the
/// smallest normal `p`, since `2p` is exact.
pub fn norm_inv(p: f64) -> f64 {
    -std::f64::consts::SQRT_2 * statrs::function::erf::erfc_inv(2.0 * p)
}

fn truncated_quantile(mean: f64, std: f64, low: f64, high: f64, u: f64) -> f64 {
    // Work in the lower half by symmetry, where Φ keeps its relative precision.
    let (a, b, sign) = if low - mean > mean - high {
        ((mean - high) / std, (mean - low) / std, -1.0)
    } else {
        ((low - mean) / std, (high - mean) / std, 1.0)
    };
    let (pa, pb) = (norm_cdf(a), norm_cdf(b));
    let u = if sign > 0.0 { u } else { 1.0 - u };
    let z = norm_inv((pa + u * (pb - pa)).clamp(1e-300, 1.0 - 1e-16));
    (mean + sign * std * z).clamp(low, high)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permute_is_a_permutation() {
        for n in [1u64, 2, 3, 7, 16, 17, 100, 1000] {
            let mut seen: Vec<u64> = (0..n).map(|i| permute(42, n, i)).collect();
            seen.sort_unstable();
            assert_eq!(seen, (0..n).collect::<Vec<_>>(), "n = {n}");
        }
    }

    #[test]
    fn normal_quantile_and_cdf_agree() {
        for p in [1e-6, 0.01, 0.2, 0.5, 0.8, 0.99] {
            assert!(
                (norm_cdf(norm_inv(p)) - p).abs() < 2e-7 * p.max(1e-2),
                "p = {p}"
            );
        }
    }

    /// |got − want| in units of the spacing of doubles at `want`.
    fn ulps(got: f64, want: f64) -> f64 {
        (got - want).abs() / (want.abs() * f64::EPSILON).max(f64::MIN_POSITIVE)
    }

    /// References from mpmath 1.3.0 at 50 digits (`erfc(-x/sqrt(2))/2`, and the root of
    /// `log Φ(x) = log p` for the inverse, the upper tail by symmetry with `1 − p` exact),
    /// rounded to the nearest double; the arguments are the doubles nearest the decimals.
    #[test]
    fn normal_cdf_and_inverse_match_references_to_a_few_ulp() {
        let inverse = [
            (0.975, 1.959_963_984_540_053_8),
            (0.025, -1.959_963_984_540_054_3),
            (0.3, -0.524_400_512_708_040_8),
            (0.7, 0.524_400_512_708_040_7),
            (0.999_999, 4.753_424_308_817_087),
            (1e-10, -6.361_340_902_404_057),
            (1e-100, -21.273_453_560_965_326),
            (1e-300, -37.047_096_299_361_2),
            (f64::MIN_POSITIVE, -37.519_379_347_144_5),
        ];
        for (p, want) in inverse {
            let got = norm_inv(p);
            assert!(
                ulps(got, want) <= 4.0,
                "Φ⁻¹({p:e}) = {got:e}, want {want:e}"
            );
        }
        let cdf = [
            (-1.959_963_984_540_054, 0.025_000_000_000_000_012),
            (1.0, 0.841_344_746_068_542_9),
            (3.0, 0.998_650_101_968_369_9),
            (8.0, 0.999_999_999_999_999_3),
            (-5.0, 2.866_515_718_791_939e-7),
            (-10.0, 7.619_853_024_160_525e-24),
            (-20.0, 2.753_624_118_606_233_7e-89),
            (-37.5, 4.605_353_009_581_955e-308),
        ];
        // Φ's condition number in the lower tail is about x² (d ln Φ / d ln x → −x²): the
        // rounding of x/√2 alone costs x²/2 ulp, whatever erfc does.
        for (x, want) in cdf {
            let got = norm_cdf(x);
            let bound = 4.0 * (1.0 + x * x);
            assert!(ulps(got, want) <= bound, "Φ({x}) = {got:e}, want {want:e}");
        }
    }

    fn uniform_design(sequence: Sequence, samples: u64, params: usize) -> MonteCarlo {
        let dist = Distribution::Uniform {
            low: 0.0,
            high: 1.0,
        };
        MonteCarlo {
            samples,
            sequence,
            design: Design::Plain,
            levels: MORRIS_DEFAULT_LEVELS,
            params: (0..params)
                .map(|k| Dispersion {
                    param: format!("p{k}"),
                    dist,
                })
                .collect(),
        }
    }

    /// The stratum of `n` equal strata each sample of parameter `k` falls in, sorted.
    fn strata(m: &MonteCarlo, seed: u64, first_run: u64, k: usize, n: f64) -> Vec<u64> {
        let mut s: Vec<u64> = (0..m.samples)
            .map(|i| (m.draw(seed, first_run + i, i, k) * n) as u64)
            .collect();
        s.sort_unstable();
        s
    }

    /// A 2^m-point Sobol' block is a (0, m, 1)-net in every dimension, and in the first two
    /// dimensions a (0, m, 2)-net: each of 4 × 4 boxes holds exactly one of 16 points.
    #[test]
    fn sobol_points_are_nets() {
        let m = uniform_design(Sequence::Sobol, 16, 5);
        for seed in [0, 7, 20261201] {
            for k in 0..5 {
                assert_eq!(strata(&m, seed, 0, k, 16.0), (0..16).collect::<Vec<_>>());
            }
            let mut boxes: Vec<u64> = (0..16)
                .map(|i| {
                    let (x, y) = (m.draw(seed, i, i, 0), m.draw(seed, i, i, 1));
                    (x * 4.0) as u64 * 4 + (y * 4.0) as u64
                })
                .collect();
            boxes.sort_unstable();
            assert_eq!(boxes, (0..16).collect::<Vec<_>>(), "seed {seed}");
        }
    }

    /// The first b^m Halton points in base b fill the b^m strata once each, whatever the
    /// digit permutations: their first m digits take every combination.
    #[test]
    fn halton_points_are_stratified_in_their_base() {
        let m2 = uniform_design(Sequence::Halton, 16, 1);
        assert_eq!(strata(&m2, 3, 0, 0, 16.0), (0..16).collect::<Vec<_>>());
        let m3 = uniform_design(Sequence::Halton, 27, 3);
        assert_eq!(strata(&m3, 3, 0, 1, 27.0), (0..27).collect::<Vec<_>>());
        let m5 = uniform_design(Sequence::Halton, 25, 3);
        assert_eq!(strata(&m5, 3, 0, 2, 25.0), (0..25).collect::<Vec<_>>());
        assert_eq!(
            (0..6).map(nth_prime).collect::<Vec<_>>(),
            [2, 3, 5, 7, 11, 13]
        );
    }

    /// The quasi-random point depends on the sample index, not on the run id (the same
    /// point at every grid point), and the seed changes the scramble.
    #[test]
    fn quasi_random_points_follow_the_sample_and_the_seed() {
        for sequence in [Sequence::Sobol, Sequence::Halton] {
            let m = uniform_design(sequence, 8, 2);
            let cells = |seed, first| strata(&m, seed, first, 1, 8.0);
            assert_eq!(cells(5, 0), cells(5, 800));
            let point = |seed, run| (m.draw(seed, run, 3, 0) * 8.0) as u64;
            assert_eq!(point(5, 3), point(5, 803));
            assert!((0..8).any(|i| m.draw(5, i, i, 0) != m.draw(6, i, i, 0)));
        }
    }

    /// A Saltelli row's A, B and AB^(i) share their coordinates exactly, whatever the run
    /// id; with a stratifying sequence A and B are each stratified over the rows.
    #[test]
    fn saltelli_rows_share_their_coordinates_and_ignore_the_run() {
        let mut m = uniform_design(Sequence::Random, 8, 3);
        m.design = Design::Saltelli;
        assert_eq!(m.runs_per_point(), 8 * 5);
        for sequence in [
            Sequence::Random,
            Sequence::Lhs,
            Sequence::Sobol,
            Sequence::Halton,
        ] {
            m.sequence = sequence;
            for j in 0..8u64 {
                for i in 0..3 {
                    for k in 0..3 {
                        let (a, b) = (m.draw(5, 1000, j * 5, k), m.draw(5, 7, j * 5 + 1, k));
                        let ab = m.draw(5, j, j * 5 + 2 + i as u64, k);
                        assert_eq!(ab, if k == i { b } else { a }, "{sequence:?} row {j}");
                        assert_ne!(a, b, "A and B are different points");
                    }
                }
            }
            if matches!(sequence, Sequence::Lhs | Sequence::Sobol) {
                for mat in [0, 1] {
                    let mut cells: Vec<u64> = (0..8)
                        .map(|j| (m.draw(5, j, j * 5 + mat, 2) * 8.0) as u64)
                        .collect();
                    cells.sort_unstable();
                    assert_eq!(cells, (0..8).collect::<Vec<_>>(), "{sequence:?} {mat}");
                }
            }
        }
    }

    /// A Morris trajectory moves one input per step, by half the unit cube.
    #[test]
    fn morris_steps_move_one_input_by_a_half() {
        let mut m = uniform_design(Sequence::Random, 3, 4);
        m.design = Design::Morris;
        assert_eq!(m.runs_per_point(), 3 * 5);
        for t in 0..3u64 {
            for s in 1..5u64 {
                let step: Vec<f64> = (0..4)
                    .map(|k| m.draw(9, 0, t * 5 + s, k) - m.draw(9, 0, t * 5 + s - 1, k))
                    .collect();
                assert_eq!(step.iter().filter(|d| **d != 0.0).count(), 1, "{step:?}");
                assert!(step.iter().any(|d| (d - 0.5).abs() < 1e-12), "{step:?}");
            }
        }
    }

    #[test]
    fn truncated_normal_stays_inside() {
        for u in [1e-9, 0.3, 0.5, 0.999_999] {
            let x = truncated_quantile(0.0, 1.0, 2.0, 3.0, u);
            assert!((2.0..=3.0).contains(&x), "{x}");
        }
    }
}

//! First- and total-order Sobol' indices from a Saltelli design.
//!
//! The design has `n` rows of three kinds of point: `A_j` and `B_j`, two independent
//! draws of all `d` inputs, and `AB_j^(i)`, `A_j` with input `i` taken from `B_j`. Run
//! `j·(d + 2) + m` of a design is row `j`, matrix `m` (`0` = A, `1` = B, `2 + i` = AB^(i)),
//! so `N·(d + 2)` runs in all. With `f̄` the mean and `V` the variance of the A and B
//! outputs together:
//! - first order (Saltelli et al. 2010, Table 2 (b), centred):
//!   `S_i = mean_j (f(B_j) − f̄)·(f(AB_j^(i)) − f(A_j)) / V`;
//! - total order (Jansen 1999): `ST_i = mean_j (f(A_j) − f(AB_j^(i)))² / (2V)`.
//!
//! Saltelli's form multiplies by `f(B_j)` itself. Its expectation is the same, since
//! `E[f(AB^(i)) − f(A)] = 0`, but its variance grows with `f̄²`. For an output that
//! varies little about a mean far from 0 (a similarity metric, for one), the uncentred
//! estimate is mostly that noise. Centred, `S_i` is unchanged by a constant added to
//! every output, to round-off.
//!
//! Intervals are percentile bootstraps over the rows, from a ChaCha8 stream of the given
//! seed. Rows with a non-finite output (a failed run) are left out.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Which matrix of a Saltelli design a run evaluates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SaltelliMatrix {
    /// The first independent sample.
    A,
    /// The second independent sample.
    B,
    /// `A` with input `i` taken from `B`.
    AB(usize),
}

impl SaltelliMatrix {
    /// True when input `k` of this matrix comes from `B`.
    pub fn takes_b(self, k: usize) -> bool {
        match self {
            Self::A => false,
            Self::B => true,
            Self::AB(i) => i == k,
        }
    }
}

/// Row and matrix of design run `run` with `d` inputs.
pub fn saltelli_matrix(d: usize, run: u64) -> (u64, SaltelliMatrix) {
    let per_row = d as u64 + 2;
    let m = match run % per_row {
        0 => SaltelliMatrix::A,
        1 => SaltelliMatrix::B,
        i => SaltelliMatrix::AB(i as usize - 2),
    };
    (run / per_row, m)
}

/// Estimates and percentile intervals of one input's indices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SobolIndex {
    /// First-order index `S_i`.
    pub s1: f64,
    /// Lower end of its interval.
    pub s1_low: f64,
    /// Upper end of its interval.
    pub s1_high: f64,
    /// Total-order index `ST_i`.
    pub st: f64,
    /// Lower end of its interval.
    pub st_low: f64,
    /// Upper end of its interval.
    pub st_high: f64,
}

/// The indices of each of `d` inputs from the outputs `y` of a Saltelli design in run
/// order (`y.len()` a multiple of `d + 2`), with `resamples` bootstrap resamples giving
/// intervals at level `confidence` (e.g. 0.95). NaN indices when fewer than two rows are
/// finite or the output does not vary.
pub fn sobol_indices(
    y: &[f64],
    d: usize,
    resamples: usize,
    confidence: f64,
    seed: u64,
) -> Vec<SobolIndex> {
    assert!(
        d > 0 && y.len().is_multiple_of(d + 2),
        "a Saltelli design has N·(d + 2) outputs"
    );
    assert!(confidence > 0.0 && confidence < 1.0, "confidence in (0, 1)");
    let rows: Vec<&[f64]> = y
        .chunks_exact(d + 2)
        .filter(|r| r.iter().all(|v| v.is_finite()))
        .collect();
    let all: Vec<usize> = (0..rows.len()).collect();
    let point = estimate(&rows, &all, d);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x736F_626F_6C5F_6273); // "sobol_bs"
    let mut boot: Vec<Vec<(f64, f64)>> = vec![Vec::with_capacity(resamples); d];
    let mut pick = vec![0; rows.len()];
    for _ in 0..resamples {
        for p in pick.iter_mut() {
            *p = rng.random_range(0..rows.len().max(1));
        }
        for (b, e) in boot.iter_mut().zip(estimate(&rows, &pick, d)) {
            b.push(e);
        }
    }
    let tail = (1.0 - confidence) / 2.0;
    point
        .iter()
        .zip(&boot)
        .map(|(&(s1, st), b)| {
            let (lo1, hi1) = interval(b.iter().map(|e| e.0), tail);
            let (lo_t, hi_t) = interval(b.iter().map(|e| e.1), tail);
            SobolIndex {
                s1,
                s1_low: lo1,
                s1_high: hi1,
                st,
                st_low: lo_t,
                st_high: hi_t,
            }
        })
        .collect()
}

/// (S_i, ST_i) of every input over the rows `pick` (with repeats).
fn estimate(rows: &[&[f64]], pick: &[usize], d: usize) -> Vec<(f64, f64)> {
    let n = pick.len() as f64;
    if pick.len() < 2 {
        return vec![(f64::NAN, f64::NAN); d];
    }
    let mean = pick.iter().map(|&j| rows[j][0] + rows[j][1]).sum::<f64>() / (2.0 * n);
    let var = pick
        .iter()
        .map(|&j| (rows[j][0] - mean).powi(2) + (rows[j][1] - mean).powi(2))
        .sum::<f64>()
        / (2.0 * n);
    (0..d)
        .map(|i| {
            let (mut first, mut total) = (0.0, 0.0);
            for &j in pick {
                let (fa, fb, fab) = (rows[j][0], rows[j][1], rows[j][2 + i]);
                first += (fb - mean) * (fab - fa);
                total += (fa - fab).powi(2);
            }
            if var > 0.0 {
                (first / n / var, total / (2.0 * n) / var)
            } else {
                (f64::NAN, f64::NAN)
            }
        })
        .collect()
}

/// The `tail` and `1 − tail` quantiles (linear interpolation) of the finite values.
pub(super) fn interval(values: impl Iterator<Item = f64>, tail: f64) -> (f64, f64) {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| {
        let x = q * (v.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x.fract());
        v[i] + f * (v[(i + 1).min(v.len() - 1)] - v[i])
    };
    (at(tail), at(1.0 - tail))
}

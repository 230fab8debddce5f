//! Every parameter within its tolerance at once: the joint Monte Carlo, its yield with a
//! Wilson score interval, and the shrink of the tolerances to a target yield.
//!
//! Draws come from the campaign's own [`MonteCarlo`] machinery, as Owen-scrambled Sobol'
//! points (sample `i` of design `d` is run id `d·N + i`), so they depend only on the
//! campaign seed, the sample and the parameter. The same points serve every scale of the
//! shrink (common random numbers): the yield then changes with the tolerances alone.
//!
//! Allocation (root-sum-square, weighted by sensitivity): with parameter j's binding
//! metric moving by `S_j` per unit of j near its tolerance and leaving a margin `M_j`
//! below its budget at nominal, the deviations `δ_j` meet the budget to first order, for
//! independent contributions, when `Σ (S_j δ_j)² ≤ M²`. An equal share of that sum gives
//! `δ_j = s · M_j / S_j` with `s = 1/√n`. The shrink starts there and moves `s`, keeping
//! every `δ_j` within its own one-at-a-time tolerance, until the yield's 95% Wilson
//! *lower* bound reaches the target.

use crate::campaign::montecarlo::{Dispersion, Distribution, MonteCarlo, Sequence};

/// How the joint Monte Carlo spreads a parameter over its tolerance `±δ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spread {
    /// Uniform on `[nominal − δ, nominal + δ]`.
    Uniform,
    /// Normal around the nominal, with `δ = k·σ`.
    Normal {
        /// k: how many standard deviations the tolerance is.
        k_sigma: f64,
    },
}

/// The normal quantile of the 95% two-sided intervals.
pub fn z95() -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    Normal::standard().inverse_cdf(0.975)
}

/// The 95% Wilson score interval of a proportion, `passed` of `n`.
pub fn wilson(passed: u64, n: u64) -> (f64, f64) {
    assert!(n > 0 && passed <= n, "a proportion of {passed} in {n}");
    let (k, n) = (passed as f64, n as f64);
    let z = z95();
    let p = k / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The fewest samples whose Wilson lower bound, with no failure, reaches `target`:
/// that bound is `n / (n + z²)`.
pub fn samples_for(target: f64) -> u64 {
    let z2 = z95() * z95();
    (z2 * target / (1.0 - target)).ceil() as u64
}

/// One parameter of the joint draw: path, nominal, tolerance, and whether only `+δ` is
/// admissible (the nominal sits on the edge of its range).
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    /// The parameter path.
    pub path: &'static str,
    /// Its nominal value.
    pub nominal: f64,
    /// Its tolerance δ (> 0).
    pub delta: f64,
    /// Only `[nominal, nominal + δ]` is admissible.
    pub one_sided: bool,
}

/// The draw of `members` under `spread`, `samples` points.
pub fn design(members: &[Member], spread: Spread, samples: u64) -> MonteCarlo {
    let params = members
        .iter()
        .map(|m| {
            let (lo, hi) = if m.one_sided {
                (m.nominal, m.nominal + m.delta)
            } else {
                (m.nominal - m.delta, m.nominal + m.delta)
            };
            let dist = match spread {
                Spread::Uniform => Distribution::Uniform { low: lo, high: hi },
                Spread::Normal { k_sigma } if m.one_sided => Distribution::TruncatedNormal {
                    mean: m.nominal,
                    std: m.delta / k_sigma,
                    low: m.nominal,
                    high: m.nominal + 2.0 * m.delta,
                },
                Spread::Normal { k_sigma } => Distribution::Normal {
                    mean: m.nominal,
                    std: m.delta / k_sigma,
                },
            };
            Dispersion {
                param: m.path.to_string(),
                dist,
            }
        })
        .collect();
    MonteCarlo {
        samples,
        sequence: Sequence::Sobol,
        design: crate::campaign::Design::Plain,
        levels: crate::campaign::montecarlo::MORRIS_DEFAULT_LEVELS,
        params,
    }
}

/// The allocation weights `w_j = (M_j/S_j) / c`, with `c` the largest `(M_j/S_j)/δ_j`, so
/// that `s·w_j ≤ δ_j` for every j and `s ≤ 1` (see the [module docs](self)).
/// `linear[j]` is `M_j/S_j`, the tolerance the slope extrapolates.
pub fn weights(linear: &[f64], deltas: &[f64]) -> Vec<f64> {
    let c = (linear.iter().zip(deltas))
        .map(|(a, d)| a / d)
        .fold(0.0, f64::max);
    linear.iter().map(|a| a / c).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_the_closed_form() {
        // Reference values (Agresti & Coull 1998, table 1 style): 8 of 10 at 95%.
        let (lo, hi) = wilson(8, 10);
        assert!(
            (lo - 0.4902).abs() < 1e-4 && (hi - 0.9433).abs() < 1e-4,
            "{lo} {hi}"
        );
        let (lo, _) = wilson(100, 100);
        let z2 = 1.959963984540054f64.powi(2);
        assert!((lo - 100.0 / (100.0 + z2)).abs() < 1e-12);
        assert_eq!(samples_for(0.9), (z2 * 9.0).ceil() as u64);
    }

    #[test]
    fn weights_keep_every_tolerance_within_its_own() {
        let w = weights(&[2.0, 1.0], &[1.0, 1.0]);
        assert_eq!(w, [1.0, 0.5]);
    }
}

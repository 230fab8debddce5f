//! Monte Carlo dispersions: `samples` draws of some parameters at every grid point.
//!
//! A draw depends only on (campaign seed, run id, parameter index), through one named
//! portable RNG (ChaCha8, keyed by the seed and the parameter, stream = run id), so a
//! run's values never depend on threads, shards or the order runs are asked for.
//!
//! With `latin_hypercube = true` the `samples` draws of one grid point are stratified:
//! sample `s` of parameter `k` falls in stratum `π_k(s)` of `samples` equal-probability
//! strata, where `π_k` is a permutation derived from (campaign seed, k) and computed in
//! O(1) per run (a keyed Feistel network with cycle walking), and the position inside
//! the stratum comes from the run's own stream. Nothing is tabulated, so expansion stays
//! lazy. The same `π_k` serves every grid point: sample `s` sits in the same strata at
//! every point, which makes comparisons across grid points less noisy.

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
    /// Draws per grid point (the innermost dimension of every grid).
    pub samples: u64,
    /// Stratify each parameter over the samples of a grid point.
    pub latin_hypercube: bool,
    /// The dispersed parameters, in path order.
    pub params: Vec<Dispersion>,
}

impl MonteCarlo {
    /// The value of parameter `k` on run `run_id`, which is sample `sample` of its point.
    pub fn draw(&self, campaign_seed: u64, run_id: u64, sample: u64, k: usize) -> f64 {
        let key = mix(campaign_seed, k as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(key);
        rng.set_stream(run_id);
        let dist = &self.params[k].dist;
        if self.latin_hypercube {
            let stratum = permute(mix(key, 0x4C48_5300), self.samples, sample);
            let u = (stratum as f64 + open_unit(&mut rng)) / self.samples as f64;
            dist.quantile(u.clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON / 2.0))
        } else {
            dist.sample(&mut rng)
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

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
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

/// Φ(x), the standard normal CDF, through erfc (Numerical Recipes' Chebyshev fit,
/// fractional error below 1.2e-7: ample for sampling).
pub fn norm_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// Φ⁻¹(p), `0 < p < 1` (P. J. Acklam's rational approximation, relative error below
/// 1.2e-9).
pub fn norm_inv(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const LOW: f64 = 0.024_25;
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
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

    #[test]
    fn truncated_normal_stays_inside() {
        for u in [1e-9, 0.3, 0.5, 0.999_999] {
            let x = truncated_quantile(0.0, 1.0, 2.0, 3.0, u);
            assert!((2.0..=3.0).contains(&x), "{x}");
        }
    }
}

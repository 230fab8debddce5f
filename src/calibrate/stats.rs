//! What a fit can say: the covariance σ̂² (JᵀJ)⁻¹, the 95 % intervals, the residual against
//! the sensor noise, and the parameters the data cannot identify.
//!
//! JᵀJ is first scaled to unit diagonal, R = D⁻¹ JᵀJ D⁻¹ with D = √diag(JᵀJ): its condition
//! number κ(R) does not depend on the parameters' units, and (JᵀJ)⁻¹ = D⁻¹ R⁻¹ D⁻¹ is
//! computed from R, which is far better conditioned than JᵀJ itself.

use super::fit::{Calibration, ChannelFit, Estimate, Problem, channel_key};
use crate::measured::MeasuredRun;
use nalgebra::{DMatrix, DVector};

/// κ(R) above which JᵀJ counts as near-singular: a combination of the parameters is then
/// known 100 times less well than the best-known one.
pub const CONDITION_MAX: f64 = 1e4;

/// |ρ| of two estimates above which they count as not separately identifiable.
pub const CORRELATION_MAX: f64 = 0.95;

/// The 95 % two-sided normal quantile.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The estimates, intervals, channel fits and warnings at scaled point `u`, with weighted
/// residuals `r` and Jacobian columns `jac` (scaled coordinates).
pub(super) fn summarise(
    problem: &Problem<'_>,
    u: &[f64],
    r: &[f64],
    jac: &[Vec<f64>],
    runs: &[MeasuredRun],
    sigmas: &[[(f64, &'static str); 5]],
) -> Calibration {
    let (n, p) = (r.len(), jac.len());
    let chi2: f64 = r.iter().map(|x| x * x).sum();
    let s2 = chi2 / (n.saturating_sub(p)).max(1) as f64;
    let a = DMatrix::from_fn(p, p, |i, j| dot(&jac[i], &jac[j]));
    let d = DVector::from_fn(p, |i, _| a[(i, i)].sqrt());
    let rmat = DMatrix::from_fn(p, p, |i, j| a[(i, j)] / (d[i] * d[j]));
    let kappa = condition(&rmat, &d);
    let cov_u = covariance(&rmat, &d, s2);
    let values = problem.values(u);
    let scale = problem.scale();
    let params = problem.params();
    let estimates = (0..p)
        .map(|j| {
            let var = cov_u.as_ref().map_or(f64::INFINITY, |c| c[(j, j)]);
            let var = if var.is_nan() { f64::INFINITY } else { var };
            let std_error = scale[j] * var.max(0.0).sqrt();
            Estimate {
                path: params[j].path,
                unit: params[j].unit,
                initial: problem.initial()[j],
                value: values[j],
                std_error,
                half_width_95: Z95 * std_error,
            }
        })
        .collect();
    let correlation: Vec<Vec<f64>> = (0..p)
        .map(|i| {
            (0..p)
                .map(|j| match &cov_u {
                    Some(c) => c[(i, j)] / (c[(i, i)] * c[(j, j)]).sqrt(),
                    None => f64::NAN,
                })
                .collect()
        })
        .collect();
    let warnings = warnings(problem, &d, kappa, &correlation);
    Calibration {
        campaign: String::new(),
        run_id: 0,
        files: Vec::new(),
        estimates,
        channels: channels(problem, r, runs, sigmas),
        rms_over_sigma: (chi2 / n.max(1) as f64).sqrt(),
        samples: n,
        condition_number: kappa,
        correlation,
        warnings,
        evaluations: 0,
        termination: String::new(),
    }
}

/// σ̂² (JᵀJ)⁻¹ = σ̂² D⁻¹ R⁻¹ D⁻¹ over the parameters that move the residual (d_j > 0); a
/// parameter without effect gets NaN (its interval is infinite, and a warning says why).
/// `None` when R of the others is singular.
fn covariance(rmat: &DMatrix<f64>, d: &DVector<f64>, s2: f64) -> Option<DMatrix<f64>> {
    let p = d.len();
    let live: Vec<usize> = (0..p).filter(|&j| d[j] > 0.0).collect();
    let sub = DMatrix::from_fn(live.len(), live.len(), |i, j| rmat[(live[i], live[j])]);
    let inv = sub.try_inverse()?;
    let mut c = DMatrix::from_element(p, p, f64::NAN);
    for (a, &i) in live.iter().enumerate() {
        for (b, &j) in live.iter().enumerate() {
            c[(i, j)] = s2 * inv[(a, b)] / (d[i] * d[j]);
        }
    }
    Some(c)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

/// κ(R) = λ_max/λ_min, infinite when a column of J is zero or R is singular.
fn condition(r: &DMatrix<f64>, d: &DVector<f64>) -> f64 {
    if d.iter().any(|&x| x.is_nan() || x <= 0.0) {
        return f64::INFINITY;
    }
    let eig = nalgebra::SymmetricEigen::new(r.clone()).eigenvalues;
    let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &e| {
        (lo.min(e), hi.max(e))
    });
    if lo > 0.0 { hi / lo } else { f64::INFINITY }
}

/// The warnings for parameters the data cannot identify.
fn warnings(problem: &Problem<'_>, d: &DVector<f64>, kappa: f64, rho: &[Vec<f64>]) -> Vec<String> {
    let params = problem.params();
    let mut out = Vec::new();
    for (j, c) in params.iter().enumerate() {
        if d[j].is_nan() || d[j] <= 0.0 {
            out.push(format!(
                "{} has no effect on the measured channels: the data cannot identify it; drop it \
                 or measure what it moves",
                c.path
            ));
        }
    }
    if kappa > CONDITION_MAX {
        out.push(format!(
            "JᵀJ is near-singular (condition number {kappa:.3e} > {CONDITION_MAX:e}): the data \
             cannot identify these parameters together; fit fewer, or add runs that excite them \
             differently"
        ));
    }
    for i in 0..params.len() {
        for j in i + 1..params.len() {
            if rho[i][j].abs() > CORRELATION_MAX {
                out.push(format!(
                    "{} and {} are correlated (ρ = {:.3}, |ρ| > {CORRELATION_MAX}): the data \
                     identify mostly a combination of the two; fix one of them",
                    params[i].path, params[j].path, rho[i][j]
                ));
            }
        }
    }
    out
}

/// Per channel, the RMS of its residual in model units and over σ. The residuals are laid
/// out run by run, and within a run channel by channel, over the run's samples in the window.
fn channels(
    problem: &Problem<'_>,
    r: &[f64],
    runs: &[MeasuredRun],
    sigmas: &[[(f64, &'static str); 5]],
) -> Vec<ChannelFit> {
    let counts = problem.counts();
    let mut sums = [(0usize, 0.0f64, 0.0f64); 5];
    let mut at = 0;
    for (i, s) in problem.sigma().iter().enumerate() {
        for c in 0..5 {
            if s[c] > 0.0 {
                for &w in &r[at..at + counts[i]] {
                    sums[c].0 += 1;
                    sums[c].1 += w * w;
                    sums[c].2 += (w * s[c]).powi(2);
                }
                at += counts[i];
            }
        }
    }
    (0..5)
        .filter(|&c| sums[c].0 > 0)
        .map(|c| {
            let first = (0..runs.len())
                .find(|&i| problem.sigma()[i][c] > 0.0)
                .expect("a fitted channel has a run");
            let k = sums[c].0 as f64;
            ChannelFit {
                channel: channel_key(c),
                sigma: sigmas[first][c].0,
                sigma_source: sigmas[first][c].1,
                samples: sums[c].0,
                rms: (sums[c].2 / k).sqrt(),
                rms_over_sigma: (sums[c].1 / k).sqrt(),
            }
        })
        .collect()
}

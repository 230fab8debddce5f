//! The Levenberg–Marquardt fit of the testbed's parameters to measured runs.
//!
//! The solver is the `levenberg-marquardt` crate (a port of MINPACK's `lmder`, with its
//! scaled trust region). It is built on nalgebra 0.34 while dfsim uses 0.35, so this file
//! alone sees the second version (`nalgebra034`): the problem hands it plain vectors, and
//! everything after the fit ([`super::stats`]) is in dfsim's nalgebra.
//!
//! The fit works in scaled coordinates u_j = (p_j − p0_j)/s_j, with p0 the campaign's value
//! and s_j its scale ([`super::Calibratable::typical`]), so that one finite-difference step
//! ([`super::FD_STEP`]) suits every parameter.

use super::{Calibratable, CalibrateError, sigma, with_values};
use crate::campaign::{Campaign, Params};
use crate::measured::{MeasuredRun, MeasuredSpec, QUANTITIES, replay};
use crate::sim::Trajectory;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra034 as na;
use rayon::prelude::*;
use std::path::PathBuf;

/// One fitted parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Its registry path.
    pub path: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// The campaign's value, where the fit started.
    pub initial: f64,
    /// The estimate.
    pub value: f64,
    /// √C_jj of σ̂² (JᵀJ)⁻¹ (infinite when JᵀJ cannot be inverted).
    pub std_error: f64,
    /// Half-width of the 95 % interval, 1.96 × `std_error` (normal quantile: the residuals
    /// number in the hundreds or more, where Student's t is within 1 % of it).
    pub half_width_95: f64,
}

/// How one channel fits.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelFit {
    /// The quantity key (`x1_m`, …).
    pub channel: &'static str,
    /// Its per-sample sensor noise σ in model units, for the first run that measures it.
    pub sigma: f64,
    /// Where its level came from (`[noise.x1]`, or the paper's).
    pub sigma_source: &'static str,
    /// Residuals of this channel over all runs.
    pub samples: usize,
    /// RMS of the residual z(t; p̂) − z̃ (model units).
    pub rms: f64,
    /// RMS of the residual over σ: 1 when the fit leaves only sensor noise.
    pub rms_over_sigma: f64,
}

/// A calibration: estimates, their intervals, the fit's quality and what it cannot say.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The campaign's name.
    pub campaign: String,
    /// The campaign run the measurements follow.
    pub run_id: u64,
    /// The measured files, in the order given.
    pub files: Vec<PathBuf>,
    /// One per `--param`, in the order given.
    pub estimates: Vec<Estimate>,
    /// One per fitted channel (those the runs measure).
    pub channels: Vec<ChannelFit>,
    /// √(Σρ²/n) over every residual: 1 for a fit down to the sensor noise.
    pub rms_over_sigma: f64,
    /// Number of residuals n.
    pub samples: usize,
    /// Condition number of JᵀJ with its columns scaled to unit diagonal.
    pub condition_number: f64,
    /// Correlation of the estimates, from the covariance.
    pub correlation: Vec<Vec<f64>>,
    /// What the data cannot identify.
    pub warnings: Vec<String>,
    /// Residual evaluations (simulations) the solver made, Jacobians aside.
    pub evaluations: usize,
    /// Why the solver stopped.
    pub termination: String,
}

/// The residual of a trial the simulation refuses (outside a parameter's domain, or a
/// setup that fails): large, so that the trust region shrinks back.
const REFUSED: f64 = 1e10;

/// The weighted least-squares problem: measured runs against simulations at p.
pub(super) struct Problem<'a> {
    campaign: &'a Campaign,
    base: Params,
    params: Vec<&'static Calibratable>,
    p0: Vec<f64>,
    scale: Vec<f64>,
    runs: &'a [MeasuredRun],
    /// Per run, σ of each channel (0: not fitted, the run does not measure it).
    sigma: Vec<[f64; 5]>,
    /// The end of the simulated window, model time (s).
    end_s: f64,
}

impl Problem<'_> {
    /// The parameter values at scaled point `u`, each projected onto its domain (a
    /// damping below 0 is 0), so that a step across a bound moves the other parameters
    /// rather than failing.
    pub(super) fn values(&self, u: &[f64]) -> Vec<f64> {
        (self.p0.iter().zip(&self.scale).zip(u).zip(&self.params))
            .map(|(((p0, s), u), c)| c.domain.project(p0 + s * u, *s))
            .collect()
    }

    /// Every weighted residual at `u`, run by run, channel by channel; `None` when the
    /// values leave a domain or the simulation cannot be set up.
    pub(super) fn residuals(&self, u: &[f64]) -> Option<Vec<f64>> {
        let v = self.values(u);
        let p = with_values(&self.base, &self.params, &v);
        let (_, traj) = replay::simulate(self.campaign, &p).ok()?;
        let per_run: Vec<Vec<f64>> = (self.runs.par_iter().zip(&self.sigma))
            .map(|(run, s)| run_residuals(run, &traj, s))
            .collect();
        let r = per_run.concat();
        r.iter().all(|x| x.is_finite()).then_some(r)
    }

    /// The Jacobian of the residuals at `u`, column by column: central differences, or
    /// one-sided where one side leaves the domain. All 2p + 1 simulations run in parallel,
    /// and each column is assembled in order, so the result does not depend on the threads.
    pub(super) fn jacobian(&self, u: &[f64]) -> Option<Vec<Vec<f64>>> {
        let h = super::FD_STEP;
        let n = u.len();
        let evals: Vec<Option<Vec<f64>>> = (0..2 * n + 1)
            .into_par_iter()
            .map(|k| {
                let mut x = u.to_vec();
                if k < 2 * n {
                    x[k / 2] += if k % 2 == 0 { h } else { -h };
                }
                self.residuals(&x)
            })
            .collect();
        let r0 = evals[2 * n].as_ref();
        (0..n)
            .map(|j| {
                let (plus, minus) = (evals[2 * j].as_ref(), evals[2 * j + 1].as_ref());
                let (a, b, step) = match (plus, minus) {
                    (Some(p), Some(m)) => (p, m, 2.0 * h),
                    (Some(p), None) => (p, r0?, h),
                    (None, Some(m)) => (r0?, m, h),
                    (None, None) => return None,
                };
                Some(a.iter().zip(b).map(|(a, b)| (a - b) / step).collect())
            })
            .collect()
    }
}

/// The weighted residuals (z(t_k) − z̃_k)/σ_c of one run inside the simulated window, per
/// channel with σ_c > 0, the simulation linearly interpolated to the measured times.
fn run_residuals(run: &MeasuredRun, traj: &Trajectory, sigma: &[f64; 5]) -> Vec<f64> {
    let end = traj.model_t_s.last().copied().unwrap_or(0.0);
    let inside = inside(run, end);
    let times: Vec<f64> = inside.iter().map(|&k| run.t_s[k]).collect();
    let mut out = Vec::new();
    for (c, col) in run.coords.iter().enumerate() {
        let Some(y) = col.as_ref().filter(|_| sigma[c] > 0.0) else {
            continue;
        };
        let sim: Vec<f64> = traj.model.iter().map(|m| m[c]).collect();
        let (at, _) = replay::resample(&traj.model_t_s, &sim, &times);
        out.extend((at.iter().zip(&inside)).map(|(z, &k)| (z - y[k]) / sigma[c]));
    }
    out
}

/// The samples of `run` in the simulated window [0, `end_s`].
pub(super) fn inside(run: &MeasuredRun, end_s: f64) -> Vec<usize> {
    (0..run.t_s.len())
        .filter(|&k| run.t_s[k] >= 0.0 && run.t_s[k] <= end_s)
        .collect()
}

/// The solver's view of [`Problem`], at its current scaled point.
struct Lm<'a, 'b> {
    problem: &'b Problem<'a>,
    u: na::DVector<f64>,
    m: usize,
    /// The best point evaluated (Σρ², u): the result, should the solver stop on a
    /// numerical failure after it.
    best: std::cell::RefCell<(f64, Vec<f64>)>,
}

type Owned<R, C> = na::VecStorage<f64, R, C>;

impl LeastSquaresProblem<f64, na::Dyn, na::Dyn> for Lm<'_, '_> {
    type ResidualStorage = Owned<na::Dyn, na::U1>;
    type JacobianStorage = Owned<na::Dyn, na::Dyn>;
    type ParameterStorage = Owned<na::Dyn, na::U1>;

    fn set_params(&mut self, x: &na::DVector<f64>) {
        self.u.copy_from(x);
    }

    fn params(&self) -> na::DVector<f64> {
        self.u.clone()
    }

    fn residuals(&self) -> Option<na::DVector<f64>> {
        let r = match self.problem.residuals(self.u.as_slice()) {
            Some(r) => {
                let chi2: f64 = r.iter().map(|x| x * x).sum();
                let mut best = self.best.borrow_mut();
                if chi2 < best.0 {
                    *best = (chi2, self.u.iter().copied().collect());
                }
                r
            }
            None => vec![REFUSED; self.m],
        };
        Some(na::DVector::from_vec(r))
    }

    fn jacobian(&self) -> Option<na::DMatrix<f64>> {
        let cols = self.problem.jacobian(self.u.as_slice())?;
        Some(na::DMatrix::from_fn(self.m, cols.len(), |i, j| cols[j][i]))
    }
}

/// Fits `params` of campaign run `run_id` (with `[measured.set]` applied) to `runs`.
///
/// Deterministic: the same inputs give the same bits with any number of threads.
pub fn calibrate(
    campaign: &Campaign,
    spec: &MeasuredSpec,
    runs: &[MeasuredRun],
    params: &[String],
    run_id: u64,
) -> Result<Calibration, CalibrateError> {
    let params = super::check_params(params)?;
    if runs.is_empty() {
        return Err(CalibrateError::NoMeasured);
    }
    let base = replay::measured_params(campaign, spec, run_id)?;
    let why = match base.testbed {
        None => Some("has no [testbed]"),
        Some(t) if t.fidelity != crate::testbed::Fidelity::Physical => {
            Some("simulates the ideal model")
        }
        Some(_) => None,
    };
    if let Some(why) = why {
        return Err(CalibrateError::NotPhysical {
            campaign: campaign.name.clone(),
            run_id,
            why,
        });
    }
    let p0: Vec<f64> = params
        .iter()
        .map(|c| match base.get(c.path) {
            Some(crate::campaign::Value::Num(v)) => v,
            _ => unreachable!("a testbed number is set when [testbed] is"),
        })
        .collect();
    let (_, traj) = replay::simulate(campaign, &base).map_err(|e| CalibrateError::Setup {
        at: "the campaign's values".into(),
        message: e.to_string(),
    })?;
    for run in runs {
        replay::check_window(run, spec, &traj.model_t_s)?;
    }
    let sigmas: Vec<[(f64, &'static str); 5]> = runs
        .iter()
        .map(|r| sigma(campaign, base.lambda, super::sample_rate_hz(r)))
        .collect();
    let problem = Problem {
        campaign,
        scale: (params.iter().zip(&p0))
            .map(|(c, p)| c.typical.max(p.abs()))
            .collect(),
        params,
        p0,
        base,
        runs,
        end_s: traj.model_t_s.last().copied().unwrap_or(0.0),
        sigma: (runs.iter().zip(&sigmas))
            .map(|(r, s)| {
                core::array::from_fn(|c| if r.coords[c].is_some() { s[c].0 } else { 0.0 })
            })
            .collect(),
    };
    let n = problem.params.len();
    let m = problem
        .residuals(&vec![0.0; n])
        .map(|r| r.len())
        .unwrap_or(0);
    let start = Lm {
        problem: &problem,
        u: na::DVector::zeros(n),
        m,
        best: std::cell::RefCell::new((f64::INFINITY, vec![0.0; n])),
    };
    let (done, report) = LevenbergMarquardt::new().minimize(start);
    let u = done.best.into_inner().1;
    let at = |what: &str| CalibrateError::Setup {
        at: format!("the estimate {:?}", problem.values(&u)),
        message: format!(
            "its {what} cannot be computed (the solver stopped: {:?})",
            report.termination
        ),
    };
    let r = problem.residuals(&u).ok_or_else(|| at("residual"))?;
    let jac = problem.jacobian(&u).ok_or_else(|| at("Jacobian"))?;
    let mut summary = super::stats::summarise(&problem, &u, &r, &jac, runs, &sigmas);
    if !report.termination.was_successful() {
        summary.warnings.push(format!(
            "the solver stopped without converging ({:?}); the estimates are the best point \
             it evaluated",
            report.termination
        ));
    }
    Ok(Calibration {
        campaign: campaign.name.clone(),
        run_id,
        files: runs.iter().map(|r| r.file.clone()).collect(),
        evaluations: report.number_of_evaluations,
        termination: format!("{:?}", report.termination),
        ..summary
    })
}

impl Problem<'_> {
    /// The fitted parameters.
    pub(super) fn params(&self) -> &[&'static Calibratable] {
        &self.params
    }

    /// Their scales.
    pub(super) fn scale(&self) -> &[f64] {
        &self.scale
    }

    /// Their starting values.
    pub(super) fn initial(&self) -> &[f64] {
        &self.p0
    }

    /// Per run, σ of each fitted channel (0 where not fitted).
    pub(super) fn sigma(&self) -> &[[f64; 5]] {
        &self.sigma
    }

    /// Per run, the number of its samples in the window.
    pub(super) fn counts(&self) -> Vec<usize> {
        self.runs
            .iter()
            .map(|r| inside(r, self.end_s).len())
            .collect()
    }
}

/// The quantity keys in state order, for the channel table.
pub(super) fn channel_key(c: usize) -> &'static str {
    QUANTITIES[c].0
}

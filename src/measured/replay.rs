//! A measured run scaled up by the campaign's laws and compared with the simulated
//! prototype at homologous times: the metrics row of a simulated pair, with the measured
//! run as its model side.
//!
//! The homologous grid is the prototype's integration steps t'_k = k h' and the model times
//! t_k = λ_t t'_k. Where the measurement's sampling differs, it is linearly interpolated; the
//! error of linear interpolation between samples t_j < t < t_j+1 is
//! (t − t_j)(t_j+1 − t)/2 · |y''(ξ)| ≤ h²/8 · max|y''|, with max|y''| estimated from the
//! second divided differences of the neighbouring samples (see `curvature`). Its maximum per channel, scaled up to
//! prototype units, is reported beside the row ([`Replayed::interp_bound`]); a sample that
//! falls on the grid is read as is, with bound 0.

use super::{MeasuredError, MeasuredRun, MeasuredSpec, SetValue};
use crate::campaign::{Campaign, Params, Value};
use crate::engine::CampaignSetup;
use crate::metrics::{Accumulator, ChannelMetrics};
use crate::record::RunRecord;
use crate::scenario::Recording;
use crate::sim::{PairResult, PairSetup, RunStats, Status, Trajectory};
use rayon::prelude::*;
use std::path::PathBuf;

/// One measured run compared with the prototype.
#[derive(Debug, Clone)]
pub struct Replayed {
    /// The file the run came from.
    pub file: PathBuf,
    /// Its metrics row (run_id = its position among the measured runs) and trajectory.
    pub record: RunRecord,
    /// Per state channel (x, y, φ, x1, x2), the bound on the interpolation error in
    /// prototype units (m or rad); NaN where the run does not measure the channel.
    pub interp_bound: [f64; 5],
}

/// The parameters of campaign run `run_id` with `[measured.set]` applied.
pub fn measured_params(
    campaign: &Campaign,
    spec: &MeasuredSpec,
    run_id: u64,
) -> Result<Params, MeasuredError> {
    let mut params = campaign.params(&campaign.run(run_id));
    for (path, v) in &spec.set {
        let value = match v {
            SetValue::Num(x) => Value::Num(*x),
            SetValue::Word(w) => Value::Word(w.clone()),
        };
        params
            .set_value(path, &value)
            .map_err(|e| MeasuredError::Setup(format!("[measured.set] {e}")))?;
    }
    Ok(params)
}

/// The setup of `params` recording every step, and its simulated trajectory.
pub fn simulate(
    campaign: &Campaign,
    params: &Params,
) -> Result<(PairSetup, Trajectory), MeasuredError> {
    let mut setup = campaign
        .setup_params(params)
        .map_err(|e| MeasuredError::Setup(e.to_string()))?;
    setup.recording = Some(Recording { every: 1 });
    let result = crate::sim::run_pair(&setup, campaign.integrator);
    if result.status != Status::Ok {
        return Err(MeasuredError::Setup(format!(
            "the simulation ended {}: {}",
            result.status.as_str(),
            result.message.unwrap_or_default()
        )));
    }
    let traj = result.trajectory.expect("recorded every step");
    Ok((setup, traj))
}

/// Checks that `run` covers the model times `grid` (0 to λ_t T'), to a relative 1e-9.
pub fn check_window(
    run: &MeasuredRun,
    spec: &MeasuredSpec,
    grid: &[f64],
) -> Result<(), MeasuredError> {
    let needed = grid.last().copied().unwrap_or(0.0);
    let eps = 1e-9 * needed.abs().max(f64::MIN_POSITIVE);
    // `read_run` keeps only runs of two samples or more.
    let (first, last) = (run.t_s[0], run.t_s[run.t_s.len() - 1]);
    if first > eps || last < needed - eps {
        return Err(MeasuredError::TooShort {
            file: run.file.clone(),
            column: spec.column_of(super::TIME).0,
            first_s: first,
            last_s: last,
            needed_s: needed,
        });
    }
    Ok(())
}

/// `y(t)` at each time of `grid` by linear interpolation, and the largest bound on its
/// error (see the module docs). `t` strictly increases, has ≥ 2 samples and covers `grid`.
pub fn resample(t: &[f64], y: &[f64], grid: &[f64]) -> (Vec<f64>, f64) {
    let n = t.len();
    // Second divided difference at interior sample i (NaN at the ends).
    let dd2 = |i: usize| -> f64 {
        if i == 0 || i + 1 >= n {
            return f64::NAN;
        }
        let (h0, h1) = (t[i] - t[i - 1], t[i + 1] - t[i]);
        2.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0) / (h0 + h1)
    };
    let mut j = 0;
    let mut bound = 0.0f64;
    let out = grid
        .iter()
        .map(|&g| {
            while j + 2 < n && t[j + 1] <= g {
                j += 1;
            }
            if g == t[j] {
                return y[j];
            }
            let h = t[j + 1] - t[j];
            let w = ((g - t[j]) / h).clamp(0.0, 1.0);
            let curvature = curvature(dd2(j), dd2(j + 1));
            bound = bound.max(w * (1.0 - w) * h * h / 2.0 * curvature);
            y[j] + w * (y[j + 1] - y[j])
        })
        .collect();
    (out, bound)
}

/// max|y''| on [t_j, t_j+1] from the second divided differences `a`, `b` at its ends:
/// max(|a|, |b|) + |b − a|, which also covers a y'' that changes across the neighbouring
/// samples (a pulse's edge, a held thrust's step) as fast as between them. An end without
/// neighbours on both sides (NaN) leaves the other's estimate.
fn curvature(a: f64, b: f64) -> f64 {
    match (a.is_nan(), b.is_nan()) {
        (false, false) => a.abs().max(b.abs()) + (b - a).abs(),
        (true, false) => b.abs(),
        (false, true) => a.abs(),
        (true, true) => f64::NAN,
    }
}

/// Compares each measured run with the simulated prototype of campaign run `run_id`
/// (with `[measured.set]` applied), in parallel over the runs; the result is the same for
/// any thread count. Row i has run_id i.
pub fn replay(
    campaign: &Campaign,
    spec: &MeasuredSpec,
    runs: &[MeasuredRun],
    run_id: u64,
) -> Result<Vec<Replayed>, MeasuredError> {
    let params = measured_params(campaign, spec, run_id)?;
    let (setup, traj) = simulate(campaign, &params)?;
    for run in runs {
        check_window(run, spec, &traj.model_t_s)?;
    }
    let values = campaign.run(run_id).values;
    let pi = crate::audit::pi_max_rel_error(
        &setup.prototype.scenario,
        &setup.model.scenario,
        &setup.factors,
    );
    let scale = crate::sim::channel_scale(&setup.factors);
    Ok(runs
        .par_iter()
        .enumerate()
        .map(|(i, run)| {
            let (result, interp_bound) = compare(run, &traj, scale);
            Replayed {
                file: run.file.clone(),
                interp_bound,
                record: RunRecord {
                    run: crate::campaign::RunSpec {
                        run_id: i as u64,
                        values: values.clone(),
                    },
                    lambda: params.lambda,
                    noise_seed: params.noise_seed,
                    noise_pairing: params.noise_pairing,
                    testbed: setup.testbed.clone(),
                    pi_max_rel_error: pi,
                    result,
                },
            }
        })
        .collect())
}

/// The pair result of one measured run against the prototype trajectory `traj`, and the
/// interpolation bounds; `scale` is λ_c per channel.
fn compare(run: &MeasuredRun, traj: &Trajectory, scale: [f64; 6]) -> (PairResult, [f64; 5]) {
    let n = traj.model_t_s.len();
    let mut model = vec![[f64::NAN; 5]; n];
    let mut bound = [f64::NAN; 5];
    let mut missing = Vec::new();
    for (c, col) in run.coords.iter().enumerate() {
        let Some(y) = col else {
            missing.push(super::QUANTITIES[c].0);
            continue;
        };
        let (v, b) = resample(&run.t_s, y, &traj.model_t_s);
        for (m, v) in model.iter_mut().zip(v) {
            m[c] = v;
        }
        bound[c] = b / scale[c];
    }
    // The kernel's metrics are over the samples after each step, not the initial rest.
    let mut acc = Accumulator::new(scale);
    for (p, m) in traj.prototype.iter().zip(&model).skip(1) {
        acc.add_state(p, m);
    }
    let mut metrics = acc.finish();
    metrics[5] = ChannelMetrics {
        nrmse: f64::NAN,
        max_err: f64::NAN,
        peak_prototype: f64::NAN,
        peak_model: f64::NAN,
    };
    let result = PairResult {
        status: Status::Ok,
        message: (!missing.is_empty()).then(|| format!("not measured: {}", missing.join(", "))),
        metrics,
        stats: RunStats {
            steps: (n - 1) as u64,
            ..RunStats::default()
        },
        trajectory: Some(Trajectory {
            t_s: traj.t_s.clone(),
            model_t_s: traj.model_t_s.clone(),
            prototype: traj.prototype.clone(),
            model,
        }),
        noise: None,
    };
    (result, bound)
}

/// Writes the replayed rows into the new results folder `out`: `out/metrics` and
/// `out/trajectories` as a run writes them, with the `source` column, and
/// `out/replay.csv` with each row's file and interpolation bounds.
pub fn write(
    out: &std::path::Path,
    campaign: &Campaign,
    rows: &[Replayed],
) -> Result<(), MeasuredError> {
    let failed = |message: String| MeasuredError::Write {
        dir: out.to_path_buf(),
        message,
    };
    if out.join("metrics").exists() {
        return Err(failed(
            "it already holds results; give a new folder to --out".into(),
        ));
    }
    let mut kv = crate::engine::provenance(campaign);
    kv.push(("dfsim.source".into(), "measured".into()));
    let mut sink = crate::dataset::ParquetSink::create(
        out,
        0,
        0,
        campaign,
        kv,
        true,
        crate::dataset::PartPolicy::default(),
    )
    .with_measured_source();
    let records: Vec<RunRecord> = rows.iter().map(|r| r.record.clone()).collect();
    crate::record::Sink::accept(&mut sink, &records).map_err(|e| failed(e.to_string()))?;
    sink.finish().map_err(|e| failed(e.to_string()))?;
    let mut csv = String::from(
        "run_id,file,interp_bound_x,interp_bound_y,interp_bound_phi,interp_bound_x1,interp_bound_x2\n",
    );
    for r in rows {
        csv += &format!("{},{}", r.record.run.run_id, r.file.display());
        for b in r.interp_bound {
            csv += &format!(",{b:e}");
        }
        csv.push('\n');
    }
    std::fs::write(out.join("replay.csv"), csv).map_err(|e| failed(e.to_string()))
}

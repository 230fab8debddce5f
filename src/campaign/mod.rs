//! Campaigns: a base scenario and grid axes, read from TOML in two stages.
//!
//! Stage one ([`spec`]) mirrors the file. Stage two, [`Campaign::from_toml`], resolves
//! defaults, checks every value and every axis point against the base scenario, solves the
//! thrust allocation once, and counts the runs before anything is expanded. A [`Campaign`]
//! then hands out runs lazily by `run_id`: a 10⁶-run campaign is never materialised.
//!
//! `run_id` is the mixed-radix index of the axis values, the first axis varying slowest,
//! so a run's id depends only on the file, never on threads or scheduling.

pub mod error;
pub mod params;
pub mod sample;
pub mod spec;

pub use error::ConfigError;
use error::Locator;
pub use params::{
    ModelOverrides, PATHS, ParamError, Params, TestbedParams, TestbedSetup, TmParams, Value,
    WORD_PATHS,
};

use crate::allocation::{Allocator, EfficiencyMatrix, Thruster, ThrusterLayout};
use crate::noise::NoiseDecl;
use crate::sim::{NoiseSetup, PairSetup, Recording, SideSetup};
use sha2::{Digest, Sha256};
use spec::{CampaignSpec, SideSpec};
use std::collections::HashMap;
use std::ops::Range;
use std::sync::Arc;
use std::time::Duration;
use toml::Spanned;

/// Default cap on the number of runs.
pub const DEFAULT_MAX_RUNS: u64 = 1_000_000;

/// One grid axis over a parameter path.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The parameter path (one of [`PATHS`]).
    pub param: String,
    /// Its values, in file order.
    pub values: Vec<Value>,
}

impl Axis {
    /// True when the axis takes words (e.g. `noise.pairing`), false for numbers.
    pub fn is_word(&self) -> bool {
        WORD_PATHS.iter().any(|(p, _)| *p == self.param)
    }

    /// Column name in the metrics table: the path with dots as underscores.
    pub fn column(&self) -> String {
        Self::column_for(&self.param)
    }

    /// The column name of an axis over `param`.
    pub fn column_for(param: &str) -> String {
        format!("axis_{}", param.replace('.', "_"))
    }
}

/// One expanded run: its id and its value on each axis.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Stable id: the mixed-radix index over the axes.
    pub run_id: u64,
    /// The value on each axis, in axis order.
    pub values: Vec<Value>,
}

/// A validated campaign.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// Campaign name.
    pub name: String,
    /// Free text from the file.
    pub description: Option<String>,
    /// Campaign seed.
    pub seed: u64,
    /// SHA-256 of the campaign text, hex.
    pub source_hash: String,
    /// Wall-time limit per run.
    pub run_time_limit: Option<Duration>,
    /// Record trajectories, and how often.
    pub recording: Option<Recording>,
    /// Noise sources and spectral metrics, when the campaign declares `[noise]`.
    pub noise: Option<Arc<NoiseConfig>>,
    base: Params,
    axes: Vec<Axis>,
    runs: u64,
    declared: Arc<Allocator>,
    thrusters_on_model: bool,
}

/// A campaign's noise: what to inject and how to measure it.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseConfig {
    /// The prototype's sources (the model's follow by the laws).
    pub decl: NoiseDecl,
    /// Prototype frequency bands (Hz) for the band-averaged ASD ratios.
    pub bands_hz: Vec<[f64; 2]>,
    /// Welch segment length, in control samples.
    pub welch_segment: usize,
}

/// Default Welch segment length (control samples).
pub const DEFAULT_WELCH_SEGMENT: usize = 256;

fn span<T>(s: &Spanned<T>) -> Option<Range<usize>> {
    Some(s.span())
}

impl Campaign {
    /// Parses and validates a campaign file. `file` is only used in error messages.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ConfigError> {
        let loc = Locator { file, text };
        let spec: CampaignSpec = toml::from_str(text).map_err(|e| {
            let msg = e.message().trim_end().to_string();
            loc.error(e.span(), msg)
        })?;
        let mut spans: HashMap<&'static str, Range<usize>> = HashMap::new();
        let mut put = |path: &'static str, s: &Spanned<f64>| {
            spans.insert(path, s.span());
            *s.get_ref()
        };

        let tms = spec.prototype.test_mass.get_ref();
        if tms.len() != 2 {
            return Err(loc.error(
                span(&spec.prototype.test_mass),
                format!(
                    "expected exactly 2 [[prototype.test_mass]] tables (the paper's two test masses), found {}",
                    tms.len()
                ),
            ));
        }
        let tm = |i: usize, put: &mut dyn FnMut(&'static str, &Spanned<f64>) -> f64| {
            let t = &tms[i];
            let p = |f: &str| -> &'static str {
                params::PATHS
                    .iter()
                    .find(|p| **p == format!("prototype.test_mass.{}.{f}", i + 1))
                    .copied()
                    .expect("every test-mass field has a path")
            };
            TmParams {
                mass_kg: put(p("mass_kg"), &t.mass_kg),
                stiffness_per_s2: put(p("stiffness_per_s2"), &t.stiffness_per_s2),
                x_m: put(p("x_m"), &t.x_m),
                y_m: put(p("y_m"), &t.y_m),
                axis_angle_deg: put(p("axis_angle_deg"), &t.axis_angle_deg),
            }
        };
        let c = &spec.controller;
        let opt = |put: &mut dyn FnMut(&'static str, &Spanned<f64>) -> f64,
                   path: &'static str,
                   v: &Option<Spanned<f64>>,
                   default: f64| v.as_ref().map_or(default, |s| put(path, s));
        let d = spec.disturbance.as_ref();
        let model = spec.model.as_ref();
        let mut model_overrides = ModelOverrides {
            unscaled_gains: model.is_some_and(|m| m.unscaled_gains),
            ..Default::default()
        };
        if let Some(m) = model {
            model_overrides.period_s = m.period_s.as_ref().map(|s| put("model.period_s", s));
            let g = [
                [
                    (&m.kp_x, "model.kp_x"),
                    (&m.kp_y, "model.kp_y"),
                    (&m.kp_phi, "model.kp_phi"),
                ],
                [
                    (&m.ki_x, "model.ki_x"),
                    (&m.ki_y, "model.ki_y"),
                    (&m.ki_phi, "model.ki_phi"),
                ],
                [
                    (&m.kd_x, "model.kd_x"),
                    (&m.kd_y, "model.kd_y"),
                    (&m.kd_phi, "model.kd_phi"),
                ],
            ];
            for (k, row) in g.iter().enumerate() {
                for (a, (v, path)) in row.iter().enumerate() {
                    model_overrides.gains[k][a] = v.as_ref().map(|s| put(path, s));
                }
            }
        }
        let thrusters_on_model = spec.thrusters.side == SideSpec::Model;
        let base = Params {
            lambda: [
                put("scaling.lambda_m", &spec.scaling.lambda_m),
                put("scaling.lambda_x", &spec.scaling.lambda_x),
                put("scaling.lambda_x1", &spec.scaling.lambda_x1),
                put("scaling.lambda_t", &spec.scaling.lambda_t),
            ],
            mass_kg: put("prototype.mass_kg", &spec.prototype.mass_kg),
            inertia_kg_m2: put("prototype.inertia_kg_m2", &spec.prototype.inertia_kg_m2),
            tm: [tm(0, &mut put), tm(1, &mut put)],
            period_s: put("controller.period_s", &c.period_s),
            gains: [
                [
                    put("controller.kp_x", &c.kp_x),
                    put("controller.kp_y", &c.kp_y),
                    put("controller.kp_phi", &c.kp_phi),
                ],
                [
                    put("controller.ki_x", &c.ki_x),
                    put("controller.ki_y", &c.ki_y),
                    put("controller.ki_phi", &c.ki_phi),
                ],
                [
                    put("controller.kd_x", &c.kd_x),
                    put("controller.kd_y", &c.kd_y),
                    put("controller.kd_phi", &c.kd_phi),
                ],
            ],
            gain_scale: opt(&mut put, "controller.gain_scale", &c.gain_scale, 1.0),
            setpoint: [
                opt(&mut put, "controller.setpoint_x1_m", &c.setpoint_x1_m, 0.0),
                opt(&mut put, "controller.setpoint_x2_m", &c.setpoint_x2_m, 0.0),
                opt(
                    &mut put,
                    "controller.setpoint_phi_rad",
                    &c.setpoint_phi_rad,
                    0.0,
                ),
            ],
            max_thrust_n: spec
                .thrusters
                .max_thrust_n
                .as_ref()
                .map(|s| put("thrusters.max_thrust_n", s)),
            thrusters_on_model,
            disturbance: [
                d.map_or(0.0, |d| {
                    opt(&mut put, "disturbance.force_x_n", &d.force_x_n, 0.0)
                }),
                d.map_or(0.0, |d| {
                    opt(&mut put, "disturbance.force_y_n", &d.force_y_n, 0.0)
                }),
                d.map_or(0.0, |d| {
                    opt(&mut put, "disturbance.torque_z_n_m", &d.torque_z_n_m, 0.0)
                }),
            ],
            disturbance_start_s: d.map_or(0.0, |d| {
                opt(&mut put, "disturbance.start_s", &d.start_s, 0.0)
            }),
            disturbance_duration_s: d.map_or(0.0, |d| put("disturbance.duration_s", &d.duration_s)),
            duration_s: put("sim.duration_s", &spec.sim.duration_s),
            step_s: put("sim.step_s", &spec.sim.step_s),
            divergence_bound: opt(
                &mut put,
                "sim.divergence_bound",
                &spec.sim.divergence_bound,
                1.0e3,
            ),
            model: model_overrides,
            noise_seed: spec.noise.as_ref().map_or(0, |n| n.seed),
            noise_pairing: spec
                .noise
                .as_ref()
                .map_or(Default::default(), |n| n.pairing),
            testbed: match &spec.testbed {
                None => None,
                Some(t) => Some(TestbedParams {
                    physical: match t.fidelity.as_ref().map(|f| f.get_ref().as_str()) {
                        None | Some("ideal") => false,
                        Some("physical") => true,
                        Some(other) => {
                            return Err(loc.error(
                                t.fidelity.as_ref().map(|f| f.span()),
                                format!("testbed.fidelity is 'ideal' or 'physical', not '{other}'"),
                            ));
                        }
                    },
                    pendulum_mass_kg: put("testbed.pendulum_mass_kg", &t.pendulum_mass_kg),
                    com_distance_m: put("testbed.com_distance_m", &t.com_distance_m),
                    bar_length_m: put("testbed.bar_length_m", &t.bar_length_m),
                    gravity_m_per_s2: opt(
                        &mut put,
                        "testbed.gravity_m_per_s2",
                        &t.gravity_m_per_s2,
                        crate::plant::STANDARD_GRAVITY_M_PER_S2,
                    ),
                    stiffness_error_ppm: opt(
                        &mut put,
                        "testbed.stiffness_error_ppm",
                        &t.stiffness_error_ppm,
                        0.0,
                    ),
                    damping_n_s_per_m: opt(
                        &mut put,
                        "testbed.damping_n_s_per_m",
                        &t.damping_n_s_per_m,
                        0.0,
                    ),
                    damping_rot_n_m_s_per_rad: opt(
                        &mut put,
                        "testbed.damping_rot_n_m_s_per_rad",
                        &t.damping_rot_n_m_s_per_rad,
                        0.0,
                    ),
                }),
            },
        };
        let at = |e: ParamError| loc.error(spans.get(e.path).cloned(), e.to_string());
        base.check().map_err(at)?;

        let noise = match &spec.noise {
            None => None,
            Some(n) => {
                let decl = NoiseDecl {
                    pairing: n.pairing,
                    thrust: n.thrust.clone(),
                    x1: n.x1.clone(),
                    x2: n.x2.clone(),
                    phi: n.phi.clone(),
                };
                // Noise is drawn at the control instants: fs = 1/Ts'.
                let fs = 1.0 / base.period_s;
                let noise_at = || {
                    let off = text.find("[noise").unwrap_or(text.len());
                    Some(off..off)
                };
                decl.validate(fs)
                    .map_err(|e| loc.error(noise_at(), format!("[noise]: {e}")))?;
                let segment = match &n.welch_segment {
                    Some(w) => {
                        let v = *w.get_ref() as usize;
                        if v < 4 || v % 2 != 0 {
                            return Err(loc.error(
                                span(w),
                                format!("welch_segment = {v} must be even and ≥ 4"),
                            ));
                        }
                        v
                    }
                    None => DEFAULT_WELCH_SEGMENT,
                };
                let bands = n
                    .bands_hz
                    .as_ref()
                    .map_or_else(Vec::new, |b| b.get_ref().clone());
                let df = fs / segment as f64;
                for b in &bands {
                    if !(b[0] >= df && b[1] > b[0] && b[1] <= fs / 2.0) {
                        let s = n.bands_hz.as_ref().map(|b| b.span());
                        return Err(loc.error(
                            s,
                            format!(
                                "band [{}, {}] Hz must satisfy {df} ≤ lo < hi ≤ {} Hz (Welch resolution fs/welch_segment to Nyquist at the control rate)",
                                b[0],
                                b[1],
                                fs / 2.0
                            ),
                        ));
                    }
                }
                Some(Arc::new(NoiseConfig {
                    decl,
                    bands_hz: bands,
                    welch_segment: segment,
                }))
            }
        };

        // Thrusters: declared on one side, solved once (eq. 59).
        let t = &spec.thrusters;
        let matrix = match (&t.efficiency, &t.unit) {
            (Some(m), None) => EfficiencyMatrix::from_rows(m.get_ref())
                .map_err(|e| loc.error(span(m), format!("thrusters.efficiency: {e}")))?,
            (None, Some(u)) => {
                let thrusters = u
                    .get_ref()
                    .iter()
                    .map(|t| Thruster {
                        position_m: [t.x_m, t.y_m],
                        direction: t.direction,
                    })
                    .collect();
                ThrusterLayout::new(thrusters)
                    .and_then(|l| EfficiencyMatrix::from_layout(&l))
                    .map_err(|e| loc.error(span(u), format!("thrusters.unit: {e}")))?
            }
            _ => {
                return Err(loc.error(
                    None,
                    "[thrusters] needs exactly one of `efficiency` (a 3 × N matrix) or `[[thrusters.unit]]` (a layout)",
                ));
            }
        };
        let declared = Allocator::new(&matrix, None).map_err(|e| {
            let s = t
                .efficiency
                .as_ref()
                .map(|m| m.span())
                .or(t.unit.as_ref().map(|u| u.span()));
            loc.error(s, format!("thrust allocation (eq. 59): {e}"))
        })?;

        // Axes: known paths, non-empty, unique, and every value valid against the base.
        let mut axes: Vec<Axis> = Vec::with_capacity(spec.axis.len());
        let mut runs: u64 = 1;
        let max_runs = spec
            .campaign
            .max_runs
            .as_ref()
            .map_or(DEFAULT_MAX_RUNS, |m| *m.get_ref());
        for a in &spec.axis {
            let name = a.param.get_ref();
            if !PATHS.contains(&name.as_str()) {
                return Err(loc.error(
                    span(&a.param),
                    format!(
                        "unknown parameter path '{name}'; expected one of: {}",
                        PATHS.join(", ")
                    ),
                ));
            }
            if axes.iter().any(|b| &b.param == name) {
                return Err(loc.error(
                    span(&a.param),
                    format!("duplicate axis '{name}'; merge its values into one [[axis]]"),
                ));
            }
            let values = a.values.get_ref();
            if values.is_empty() {
                return Err(loc.error(
                    span(&a.values),
                    format!("axis '{name}' has no values; give at least one"),
                ));
            }
            let mut converted = Vec::with_capacity(values.len());
            for v in values {
                let value = match v.get_ref() {
                    spec::AxisValueSpec::Num(x) => Value::Num(*x),
                    spec::AxisValueSpec::Word(w) => Value::Word(w.clone()),
                };
                let mut p = base.clone();
                p.set_value(name, &value)
                    .map_err(|e| loc.error(span(v), format!("axis '{name}': {e}")))?;
                if let Err(e) = p.check() {
                    return Err(loc.error(span(v), format!("axis '{name}' value {value}: {e}")));
                }
                if converted.contains(&value) {
                    return Err(loc.error(
                        span(v),
                        format!("axis '{name}' lists {value} twice; give each value once"),
                    ));
                }
                converted.push(value);
            }
            runs = runs.saturating_mul(values.len() as u64);
            if runs > max_runs {
                return Err(loc.error(
                    span(&a.values),
                    format!(
                        "the grid reaches {runs} runs at axis '{name}', above the cap of {max_runs}; \
                         shrink the axes or raise [campaign] max_runs"
                    ),
                ));
            }
            axes.push(Axis {
                param: name.clone(),
                values: converted,
            });
        }

        let run_time_limit = match &spec.campaign.run_time_limit_s {
            Some(s) if !(s.get_ref().is_finite() && *s.get_ref() > 0.0) => {
                return Err(loc.error(span(s), "run_time_limit_s must be finite and > 0 (seconds)"));
            }
            Some(s) => Some(Duration::from_secs_f64(*s.get_ref())),
            None => None,
        };
        let output = spec.output.unwrap_or_default();
        let every = match &output.trajectory_every {
            Some(e) if *e.get_ref() == 0 => {
                return Err(loc.error(span(e), "trajectory_every must be ≥ 1 (a step count)"));
            }
            Some(e) => *e.get_ref(),
            None => 1,
        };
        let digest = Sha256::digest(text.as_bytes());
        let source_hash = digest.iter().map(|b| format!("{b:02x}")).collect();
        Ok(Self {
            name: spec.campaign.name.into_inner(),
            description: spec.campaign.description,
            seed: spec.campaign.seed,
            source_hash,
            run_time_limit,
            recording: output.trajectories.then_some(Recording { every }),
            noise,
            base,
            axes,
            runs,
            declared: Arc::new(declared),
            thrusters_on_model,
        })
    }

    /// Number of runs: the product of the axis lengths (1 without axes).
    pub fn len(&self) -> u64 {
        self.runs
    }

    /// True when the campaign has no runs (never: an empty axis is refused).
    pub fn is_empty(&self) -> bool {
        self.runs == 0
    }

    /// The grid axes, in file order.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// The base parameters (before axis values).
    pub fn base(&self) -> &Params {
        &self.base
    }

    /// Turns trajectory recording on (every `every` steps) or off.
    pub fn set_recording(&mut self, recording: Option<Recording>) {
        self.recording = recording;
    }

    /// The run with id `run_id` (< [`Campaign::len`]): mixed radix, first axis slowest.
    pub fn run(&self, run_id: u64) -> RunSpec {
        assert!(
            run_id < self.runs,
            "run_id {run_id} out of range 0..{}",
            self.runs
        );
        let mut rest = run_id;
        let mut index = vec![0usize; self.axes.len()];
        for (a, axis) in self.axes.iter().enumerate().rev() {
            let n = axis.values.len() as u64;
            index[a] = (rest % n) as usize;
            rest /= n;
        }
        let values = self
            .axes
            .iter()
            .zip(index)
            .map(|(axis, i)| axis.values[i].clone())
            .collect();
        RunSpec { run_id, values }
    }

    /// The parameters of a run: the base with the run's axis values applied.
    pub fn params(&self, run: &RunSpec) -> Params {
        let mut p = self.base.clone();
        for (axis, v) in self.axes.iter().zip(&run.values) {
            p.set_value(&axis.param, v)
                .expect("axis values were checked when the campaign was built");
        }
        p
    }

    /// Everything the paired simulation of `run` needs, or why this combination is invalid.
    pub fn setup(&self, run: &RunSpec) -> Result<PairSetup, ParamError> {
        self.setup_params(&self.params(run))
    }

    /// Like [`Campaign::setup`], for parameters built or edited by the caller.
    pub fn setup_params(&self, p: &Params) -> Result<PairSetup, ParamError> {
        let (prototype, model, factors) = p.scenarios()?;
        let testbed = p.testbed_setup(&prototype, &model, &factors)?;
        // The allocator of the other side is the declared one seen through the laws: the
        // torque row scales with λ_x (lever arms), the force rows not at all.
        let (ps, ms) = if self.thrusters_on_model {
            (1.0 / factors.length(), 1.0)
        } else {
            (1.0, factors.length())
        };
        let proto_alloc = Arc::new(self.declared.scaled(ps, prototype.max_thrust_n));
        let model_alloc = Arc::new(self.declared.scaled(ms, model.max_thrust_n));
        Ok(PairSetup {
            prototype: SideSetup {
                scenario: prototype,
                allocator: proto_alloc,
            },
            model: SideSetup {
                scenario: model,
                allocator: model_alloc,
            },
            factors,
            divergence_bound: p.divergence_bound,
            time_limit: self.run_time_limit,
            recording: self.recording,
            testbed,
            noise: self.noise.as_ref().map(|config| NoiseSetup {
                config: config.clone(),
                campaign_seed: self.seed,
                noise_seed: p.noise_seed,
                pairing: p.noise_pairing,
            }),
        })
    }
}

//! Campaigns: a base scenario, grids of axes, derived parameters and Monte Carlo
//! dispersions, read from TOML in two stages.
//!
//! Stage one ([`spec`]) mirrors the file. Stage two, [`Campaign::from_toml`], resolves
//! defaults, applies `--set` overrides, checks every value and every axis point against
//! the base scenario, solves the thrust allocation once, and counts the runs before
//! anything is expanded. A [`Campaign`] then hands out runs lazily by `run_id`: a
//! 10⁶-run campaign is never materialised.
//!
//! Run ids: the grids are concatenated in file order, grid 0 first, so grid g's runs
//! follow those of grids 0..g. Within a grid, `local = point × samples + sample`: the
//! Monte Carlo sample is the innermost (fastest) dimension (`samples` is 1 without
//! `[montecarlo]`). A product grid's point is the mixed-radix index of its axis values,
//! first axis slowest; a zip grid's point is the common value index. A run's id, and
//! therefore its values and draws, depend only on the file, never on threads or order.

pub mod derived;
pub mod error;
pub mod grid;
pub mod montecarlo;
pub mod params;
pub mod plan;
pub mod sample;
pub mod spec;

pub use error::ConfigError;
use error::Locator;
pub use params::{
    ModelOverrides, PATHS, ParamError, Params, TestbedParams, TestbedSetup, TmParams, Value,
    WORD_PATHS,
};

use crate::allocation::{Allocator, EfficiencyMatrix, Thruster, ThrusterLayout};
pub use crate::noise::NoiseConfig;
use crate::noise::NoiseDecl;
use crate::scenario::Recording;
pub use derived::{Derived, DerivedSource};
pub use grid::{Grid, GridMode};
pub use montecarlo::{Dispersion, Distribution, MonteCarlo};
use sha2::{Digest, Sha256};
use spec::{CampaignSpec, SideSpec};
use std::collections::{HashMap, HashSet};
use std::ops::Range;
use std::sync::Arc;
use std::time::Duration;
use toml::Spanned;

/// Default cap on the number of runs.
pub const DEFAULT_MAX_RUNS: u64 = 1_000_000;

/// One column of the run table: a grid axis (over one or several grids) or a dispersed
/// parameter. The metrics table gets one column per axis, in [`Campaign::axes`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The parameter path (one of [`PATHS`]).
    pub param: String,
    /// Every value the column takes, in first-appearance order over the grids; it
    /// includes the base value when some grid lacks the axis. Empty for a drawn axis.
    pub values: Vec<Value>,
    /// The distribution, for a Monte Carlo axis (its values are drawn per run).
    pub drawn: Option<Distribution>,
}

impl Axis {
    /// True for a Monte Carlo axis, whose values are drawn per run rather than listed.
    pub fn is_drawn(&self) -> bool {
        self.drawn.is_some()
    }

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
    /// Stable id (see the [module docs](self) for the rule).
    pub run_id: u64,
    /// The value on each of [`Campaign::axes`], in that order. An axis the run's grid
    /// does not have shows the base value (NaN when the base leaves it unset).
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
    /// How the ideal plant is advanced (`[sim] integrator`).
    pub integrator: crate::discretize::Integrator,
    /// Noise sources and spectral metrics, when the campaign declares `[noise]`.
    pub noise: Option<Arc<NoiseConfig>>,
    base: Params,
    axes: Vec<Axis>,
    grids: Vec<Grid>,
    fill: Vec<Value>,
    montecarlo: Option<MonteCarlo>,
    derived: Vec<Derived>,
    samples: u64,
    runs: u64,
    declared: Arc<Allocator>,
    thrusters_on_model: bool,
}

/// Default Welch segment length (control samples).
pub const DEFAULT_WELCH_SEGMENT: usize = 256;

fn span<T>(s: &Spanned<T>) -> Option<Range<usize>> {
    Some(s.span())
}

/// Splits a `--set path=value` argument at its first `=`.
pub fn parse_override(arg: &str) -> Result<(String, String), String> {
    match arg.split_once('=') {
        Some((p, v)) if !p.trim().is_empty() => Ok((p.trim().to_string(), v.trim().to_string())),
        _ => Err(format!("'{arg}' is not of the form path=value")),
    }
}

/// Paths `--set` accepts besides [`PATHS`].
pub const OVERRIDE_EXTRA_PATHS: &[&str] = &[
    "campaign.seed",
    "campaign.max_runs",
    "montecarlo.samples",
    "noise.generator",
];

fn override_error(path: &str, value: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        file: format!("--set {path}={value}"),
        line: 0,
        col: 0,
        message: message.into(),
    }
}

impl Campaign {
    /// Parses and validates a campaign file. `file` is only used in error messages.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ConfigError> {
        Self::from_toml_with_overrides(text, file, &[])
    }

    /// Like [`Campaign::from_toml`], with `--set path=value` overrides applied to the
    /// base before validation. A path is one of [`PATHS`] or [`OVERRIDE_EXTRA_PATHS`];
    /// an override that fails is reported as `--set path=value: message`. The overrides
    /// are part of [`Campaign::source_hash`].
    pub fn from_toml_with_overrides(
        text: &str,
        file: &str,
        overrides: &[(String, String)],
    ) -> Result<Self, ConfigError> {
        let loc = Locator { file, text };
        let spec: CampaignSpec = toml::from_str(text).map_err(|e| {
            let msg = e.message().trim_end().to_string();
            loc.error(e.span(), msg)
        })?;
        if spec.compare.is_some() {
            // The rules are checked here so that a bad one fails at load, with its place.
            crate::golden::tolerance::rules_from_toml(text, file)?;
        }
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
        let mut base = base;
        let mut seed = spec.campaign.seed;
        let mut max_runs = spec
            .campaign
            .max_runs
            .as_ref()
            .map_or(DEFAULT_MAX_RUNS, |m| *m.get_ref());
        let mut samples_override: Option<u64> = None;
        let mut generator_override: Option<crate::noise::Generator> = None;

        // [derived]: known numeric paths, one source each, sources not derived.
        let mut derived: Vec<Derived> = Vec::with_capacity(spec.derived.len());
        let mut derived_spans: Vec<Range<usize>> = Vec::new();
        let numeric = |p: &str| PATHS.contains(&p) && !WORD_PATHS.iter().any(|(w, _)| *w == p);
        let unknown = |p: &str| {
            format!(
                "unknown parameter path '{p}'; expected one of: {}",
                PATHS.join(", ")
            )
        };
        for (key, rule) in &spec.derived {
            let target = key.get_ref();
            let at_key = |m: String| loc.error(span(key), m);
            if !PATHS.contains(&target.as_str()) {
                return Err(at_key(unknown(target)));
            }
            if !numeric(target) || target == "noise.seed" {
                return Err(at_key(format!(
                    "{target} cannot be derived: derived values are real multiples, and {target} takes {}",
                    if target == "noise.seed" {
                        "a whole number"
                    } else {
                        "a word"
                    }
                )));
            }
            let r = rule.get_ref();
            let times = match &r.times {
                Some(t) if !t.get_ref().is_finite() => {
                    return Err(loc.error(
                        span(t),
                        format!("times must be finite, got {}", t.get_ref()),
                    ));
                }
                Some(t) => *t.get_ref(),
                None => 1.0,
            };
            let source = match (&r.of, r.law) {
                (Some(of), false) => {
                    let o = of.get_ref();
                    if !PATHS.contains(&o.as_str()) {
                        return Err(loc.error(span(of), unknown(o)));
                    }
                    if !numeric(o) {
                        return Err(loc.error(
                            span(of),
                            format!("{o} takes a word; a derived value needs a number"),
                        ));
                    }
                    if o == target {
                        return Err(
                            loc.error(span(of), format!("{target} cannot be derived from itself"))
                        );
                    }
                    if spec.derived.keys().any(|k| k.get_ref() == o) {
                        return Err(loc.error(
                            span(of),
                            format!("{target} is derived from {o}, which is derived itself; derive both from the same source"),
                        ));
                    }
                    DerivedSource::Param(o.clone())
                }
                (None, true) => {
                    if !target.starts_with("model.") {
                        return Err(at_key(format!(
                            "law = true applies to model.* values only (gains and period_s), not {target}"
                        )));
                    }
                    DerivedSource::Law
                }
                _ => {
                    return Err(loc.error(
                        span(rule),
                        format!("[derived] {target} needs exactly one of `of = \"path\"` or `law = true`"),
                    ));
                }
            };
            derived.push(Derived {
                param: target.clone(),
                source,
                times,
            });
            derived_spans.push(rule.span());
        }

        // --set: the base changes before anything is checked against it.
        let mut overridden: Vec<(&'static str, &str, &str)> = Vec::new();
        for (path, value) in overrides {
            let fail = |m: String| override_error(path, value, m);
            let whole = || {
                value
                    .parse::<u64>()
                    .map_err(|_| fail(format!("{path} takes a whole number ≥ 0, not '{value}'")))
            };
            match path.as_str() {
                "campaign.seed" => seed = whole()?,
                "campaign.max_runs" => max_runs = whole()?,
                "montecarlo.samples" => {
                    if spec.montecarlo.is_none() {
                        return Err(fail(
                            "the campaign has no [montecarlo] block to set samples of".into(),
                        ));
                    }
                    samples_override = Some(whole()?);
                }
                "noise.generator" => {
                    if spec.noise.is_none() {
                        return Err(fail(
                            "the campaign has no [noise] block to set the generator of".into(),
                        ));
                    }
                    generator_override = Some(match value.as_str() {
                        "chacha8" => crate::noise::Generator::Chacha8,
                        "mrg32k3a" => crate::noise::Generator::Mrg32k3a,
                        other => {
                            return Err(fail(format!(
                                "noise.generator is 'chacha8' or 'mrg32k3a', not '{other}'"
                            )));
                        }
                    });
                }
                p => {
                    let Some(stat) = PATHS.iter().find(|q| **q == p) else {
                        return Err(fail(format!(
                            "unknown path '{p}'; expected {} or one of: {}",
                            OVERRIDE_EXTRA_PATHS.join(", "),
                            PATHS.join(", ")
                        )));
                    };
                    let v = if numeric(p) {
                        Value::Num(
                            value
                                .parse::<f64>()
                                .map_err(|_| fail(format!("{p} takes a number, not '{value}'")))?,
                        )
                    } else {
                        Value::Word(value.clone())
                    };
                    base.set_value(p, &v).map_err(fail)?;
                    overridden.push((stat, path, value));
                }
            }
        }
        let at = |e: ParamError| -> ConfigError {
            if let Some((_, p, v)) = overridden.iter().rev().find(|(s, ..)| *s == e.path) {
                return override_error(p, v, e.to_string());
            }
            if let Some(i) = derived.iter().position(|d| d.param == e.path) {
                return loc.error(Some(derived_spans[i].clone()), format!("[derived] {e}"));
            }
            loc.error(spans.get(e.path).cloned(), e.to_string())
        };
        let checked = |p: &Params| -> Result<(), ParamError> {
            let mut p = p.clone();
            derived::apply(&derived, &mut p);
            p.check()
        };
        checked(&base).map_err(at)?;

        let noise = match &spec.noise {
            None => None,
            Some(n) => {
                let decl = NoiseDecl {
                    pairing: n.pairing,
                    generator: generator_override.unwrap_or(n.generator),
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

        // [montecarlo]: parsed first, since its sample count multiplies every grid.
        let montecarlo = match &spec.montecarlo {
            None => None,
            Some(m) => {
                let samples = samples_override.unwrap_or(*m.samples.get_ref());
                if samples == 0 {
                    return Err(loc.error(span(&m.samples), "samples must be ≥ 1"));
                }
                let mut params = Vec::with_capacity(m.param.len());
                for (key, d) in &m.param {
                    let name = key.get_ref();
                    if !PATHS.contains(&name.as_str()) {
                        return Err(loc.error(span(key), unknown(name)));
                    }
                    if !numeric(name) || name == "noise.seed" || name.starts_with("scaling.") {
                        return Err(loc.error(
                            span(key),
                            format!(
                                "{name} cannot be dispersed: draw testbed and controller parameters; \
                                 give scale factors, seeds and words as grid axes"
                            ),
                        ));
                    }
                    if let Some(i) = derived.iter().position(|r| &r.param == name) {
                        return Err(loc.error(
                            span(key),
                            format!("{name} is derived (at line {}); a parameter is drawn or derived, not both", loc.error(Some(derived_spans[i].clone()), "").line),
                        ));
                    }
                    let dist = Distribution::new(*d.get_ref()).map_err(|e| {
                        loc.error(span(d), format!("[montecarlo.param.\"{name}\"]: {e}"))
                    })?;
                    let mut p = base.clone();
                    p.set(name, dist.typical());
                    checked(&p).map_err(|e| {
                        loc.error(
                            span(d),
                            format!("[montecarlo.param.\"{name}\"] at {}: {e}", dist.typical()),
                        )
                    })?;
                    params.push(Dispersion {
                        param: name.clone(),
                        dist,
                    });
                }
                Some(MonteCarlo {
                    samples,
                    latin_hypercube: m.latin_hypercube,
                    params,
                })
            }
        };
        let samples = montecarlo.as_ref().map_or(1, |m| m.samples);

        // Grids: top-level [[axis]] is one implicit product grid; [[grid]] tables concatenate.
        if !spec.axis.is_empty() && !spec.grid.is_empty() {
            return Err(loc.error(
                span(&spec.axis[0].param),
                "top-level [[axis]] tables cannot be mixed with [[grid]]; move them into a [[grid]] \
                 (a product grid by default) as [[grid.axis]]",
            ));
        }
        let grid_specs: Vec<(GridMode, &[spec::AxisSpec])> = if spec.grid.is_empty() {
            vec![(GridMode::Product, spec.axis.as_slice())]
        } else {
            spec.grid
                .iter()
                .map(|g| (g.mode.into(), g.axis.as_slice()))
                .collect()
        };
        let above_cap = |runs: Option<u64>, at: &str| {
            format!(
                "the campaign reaches {} runs at {at}, above the cap of {max_runs}; \
                 shrink the axes or raise [campaign] max_runs",
                runs.map_or("more than 2^64".to_string(), |r| r.to_string())
            )
        };
        // Count first: every axis length is known without generating a value.
        let mut total: u64 = 0;
        let mut sources = Vec::with_capacity(grid_specs.len());
        for (mode, axes_spec) in &grid_specs {
            let mut points: u64 = 1;
            let mut grid_sources = Vec::with_capacity(axes_spec.len());
            for (j, a) in axes_spec.iter().enumerate() {
                let name = a.param.get_ref();
                if !PATHS.contains(&name.as_str()) {
                    return Err(loc.error(span(&a.param), unknown(name)));
                }
                if axes_spec[..j].iter().any(|b| b.param.get_ref() == name) {
                    return Err(loc.error(
                        span(&a.param),
                        format!("duplicate axis '{name}'; merge its values into one [[axis]]"),
                    ));
                }
                if montecarlo
                    .as_ref()
                    .is_some_and(|m| m.params.iter().any(|d| &d.param == name))
                {
                    return Err(loc.error(
                        span(&a.param),
                        format!("'{name}' is both an axis and a [montecarlo] parameter; keep one"),
                    ));
                }
                if derived.iter().any(|d| &d.param == name) {
                    return Err(loc.error(
                        span(&a.param),
                        format!("'{name}' is both an axis and [derived]; keep one"),
                    ));
                }
                let (src, vspan) = grid::source(a).map_err(|m| loc.error(span(&a.param), m))?;
                let n = grid::count(&src)
                    .map_err(|m| loc.error(Some(vspan.clone()), format!("axis '{name}': {m}")))?;
                if n == 0 {
                    return Err(loc.error(
                        Some(vspan),
                        format!("axis '{name}' has no values; give at least one"),
                    ));
                }
                match mode {
                    GridMode::Zip if j > 0 && n != points => {
                        return Err(loc.error(
                            Some(vspan),
                            format!(
                                "zip grid: axis '{name}' has {n} values but '{}' has {points}; \
                                 a zip pairs values by position, so give every axis the same length",
                                axes_spec[0].param.get_ref()
                            ),
                        ));
                    }
                    GridMode::Zip => points = n,
                    GridMode::Product => points = points.saturating_mul(n),
                }
                let runs = points
                    .checked_mul(samples)
                    .and_then(|r| r.checked_add(total));
                if runs.is_none_or(|r| r > max_runs) {
                    return Err(loc.error(Some(vspan), above_cap(runs, &format!("axis '{name}'"))));
                }
                grid_sources.push((src, vspan, n));
            }
            let runs = points
                .checked_mul(samples)
                .and_then(|r| r.checked_add(total));
            match runs {
                Some(r) if r <= max_runs => total = r,
                _ => {
                    let at = spec.montecarlo.as_ref().map(|m| m.samples.span()).or(spec
                        .campaign
                        .max_runs
                        .as_ref()
                        .map(|m| m.span()));
                    return Err(loc.error(at, above_cap(runs, "the Monte Carlo samples")));
                }
            }
            sources.push((points, grid_sources));
        }

        // Then expand each axis (its length is within the cap) and check every value.
        let mut axes: Vec<Axis> = Vec::new();
        let mut seen: Vec<HashSet<String>> = Vec::new();
        let mut grids: Vec<Grid> = Vec::with_capacity(grid_specs.len());
        let mut first_run = 0u64;
        for ((mode, axes_spec), (points, grid_sources)) in grid_specs.iter().zip(sources) {
            let mut grid = Grid {
                mode: *mode,
                axes: Vec::with_capacity(axes_spec.len()),
                values: Vec::with_capacity(axes_spec.len()),
                points,
                first_run,
            };
            for (a, (src, vspan, n)) in axes_spec.iter().zip(grid_sources) {
                let name = a.param.get_ref();
                let mut local = HashSet::new();
                let mut converted = Vec::with_capacity(n as usize);
                for (value, vs) in grid::values(&src, n) {
                    let here = || vs.clone().or(Some(vspan.clone()));
                    let mut p = base.clone();
                    p.set_value(name, &value)
                        .map_err(|e| loc.error(here(), format!("axis '{name}': {e}")))?;
                    if let Err(e) = checked(&p) {
                        return Err(loc.error(here(), format!("axis '{name}' value {value}: {e}")));
                    }
                    if !local.insert(value.to_string()) {
                        return Err(loc.error(
                            here(),
                            format!("axis '{name}' lists {value} twice; give each value once"),
                        ));
                    }
                    converted.push(value);
                }
                let pos = match axes.iter().position(|x| &x.param == name) {
                    Some(pos) => pos,
                    None => {
                        axes.push(Axis {
                            param: name.clone(),
                            values: Vec::new(),
                            drawn: None,
                        });
                        seen.push(HashSet::new());
                        axes.len() - 1
                    }
                };
                for v in &converted {
                    if seen[pos].insert(v.to_string()) {
                        axes[pos].values.push(v.clone());
                    }
                }
                grid.axes.push(pos);
                grid.values.push(converted);
            }
            first_run += points * samples;
            grids.push(grid);
        }
        let runs = first_run;
        // An axis some grid lacks shows the base value on that grid's runs.
        let mut fill = Vec::with_capacity(axes.len());
        for (pos, axis) in axes.iter_mut().enumerate() {
            let v = base.get(&axis.param).unwrap_or(Value::Num(f64::NAN));
            let lacking = grids.iter().any(|g| !g.axes.contains(&pos));
            if lacking && base.get(&axis.param).is_some() && seen[pos].insert(v.to_string()) {
                axis.values.push(v.clone());
            }
            fill.push(v);
        }
        if let Some(m) = &montecarlo {
            for d in &m.params {
                axes.push(Axis {
                    param: d.param.clone(),
                    values: Vec::new(),
                    drawn: Some(d.dist),
                });
                fill.push(Value::Num(f64::NAN));
            }
        }
        // A derived source needs a value on every run.
        for (r, s) in derived.iter().zip(&derived_spans) {
            if let DerivedSource::Param(o) = &r.source
                && base.get(o).is_none()
                && !axes.iter().any(|a| &a.param == o)
            {
                return Err(loc.error(
                    Some(s.clone()),
                    format!("{} is derived from {o}, which has no value; set {o} in the file or on an axis", r.param),
                ));
            }
        }
        // An override the axes or draws replace on every run would change nothing.
        for (_, p, v) in &overridden {
            let everywhere = grids
                .iter()
                .all(|g| g.axes.iter().any(|&i| &axes[i].param == p))
                || montecarlo
                    .as_ref()
                    .is_some_and(|m| m.params.iter().any(|d| &d.param == p))
                || derived.iter().any(|d| &d.param == p);
            if everywhere {
                return Err(override_error(
                    p,
                    v,
                    format!(
                        "every run takes {p} from an axis, a draw or [derived], so this override would change nothing"
                    ),
                ));
            }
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
        // The overrides are part of the source: a run set differs with them.
        let integrator = match &spec.sim.integrator {
            None => crate::discretize::Integrator::Rk4,
            Some(name) => match name.get_ref().as_str() {
                "rk4" => crate::discretize::Integrator::Rk4,
                "exact" => crate::discretize::Integrator::Exact,
                other => {
                    return Err(loc.error(
                        span(name),
                        format!("[sim] integrator is 'rk4' or 'exact', not '{other}'"),
                    ));
                }
            },
        };
        let mut hasher = Sha256::new();
        hasher.update(text.as_bytes());
        for (p, v) in overrides {
            hasher.update(format!("\0--set {p}={v}").as_bytes());
        }
        let source_hash = hasher
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        Ok(Self {
            name: spec.campaign.name.into_inner(),
            description: spec.campaign.description,
            seed,
            source_hash,
            run_time_limit,
            recording: output.trajectories.then_some(Recording { every }),
            integrator,
            noise,
            base,
            axes,
            grids,
            fill,
            montecarlo,
            derived,
            samples,
            runs,
            declared: Arc::new(declared),
            thrusters_on_model,
        })
    }

    /// Number of runs: over the grids, the sum of (points × Monte Carlo samples).
    pub fn len(&self) -> u64 {
        self.runs
    }

    /// True when the campaign has no runs (never: an empty axis is refused).
    pub fn is_empty(&self) -> bool {
        self.runs == 0
    }

    /// The columns of the run table: the grid axes (union over the grids, in
    /// first-appearance order), then the dispersed parameters (in path order).
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// The grids, in file order, with the run-id range of each.
    pub fn grids(&self) -> &[Grid] {
        &self.grids
    }

    /// Monte Carlo draws per grid point (1 without `[montecarlo]`).
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The `[montecarlo]` block, if any.
    pub fn montecarlo(&self) -> Option<&MonteCarlo> {
        self.montecarlo.as_ref()
    }

    /// The `[derived]` rules, in path order.
    pub fn derived(&self) -> &[Derived] {
        &self.derived
    }

    /// The base parameters (before axis values).
    pub fn base(&self) -> &Params {
        &self.base
    }

    /// Turns trajectory recording on (every `every` steps) or off.
    pub fn set_recording(&mut self, recording: Option<Recording>) {
        self.recording = recording;
    }

    /// The run of grid `grid` with its axis `j` at value `i` and the others at their
    /// first values (a zip moves every axis with it), at Monte Carlo sample 0: the
    /// one-at-a-time probes an audit needs.
    pub fn star_run(&self, grid: usize, j: usize, i: usize) -> u64 {
        let g = &self.grids[grid];
        g.first_run + g.point_with(j, i) * self.samples
    }

    /// The grid holding `run_id`, and the run's (point, sample) in it.
    fn locate(&self, run_id: u64) -> (&Grid, u64, u64) {
        assert!(
            run_id < self.runs,
            "run_id {run_id} out of range 0..{}",
            self.runs
        );
        let g = self.grids.partition_point(|g| g.first_run <= run_id) - 1;
        let grid = &self.grids[g];
        let local = run_id - grid.first_run;
        (grid, local / self.samples, local % self.samples)
    }

    /// The run with id `run_id` (< [`Campaign::len`]); see the [module docs](self) for
    /// the rule. O(axes): nothing is expanded beforehand.
    pub fn run(&self, run_id: u64) -> RunSpec {
        let (grid, point, sample) = self.locate(run_id);
        let mut values = self.fill.clone();
        for ((&pos, vals), i) in grid.axes.iter().zip(&grid.values).zip(grid.indices(point)) {
            values[pos] = vals[i].clone();
        }
        if let Some(m) = &self.montecarlo {
            let first = self.axes.len() - m.params.len();
            for k in 0..m.params.len() {
                values[first + k] = Value::Num(m.draw(self.seed, run_id, sample, k));
            }
        }
        RunSpec { run_id, values }
    }

    /// The parameters of a run: the base, then the run's grid axes and draws, then the
    /// `[derived]` rules.
    pub fn params(&self, run: &RunSpec) -> Params {
        let (grid, _, _) = self.locate(run.run_id);
        let mut p = self.base.clone();
        let drawn = self.montecarlo.as_ref().map_or(0, |m| m.params.len());
        let first_drawn = self.axes.len() - drawn;
        for pos in grid
            .axes
            .iter()
            .copied()
            .chain(first_drawn..self.axes.len())
        {
            p.set_value(&self.axes[pos].param, &run.values[pos])
                .expect("axis values were checked when the campaign was built");
        }
        derived::apply(&self.derived, &mut p);
        p
    }

    /// The thrust allocator of the side the campaign declares its thrusters on.
    pub fn declared_allocator(&self) -> &Arc<Allocator> {
        &self.declared
    }

    /// True when the declared thrusters are the model's (`[model]` side), false for the
    /// prototype's.
    pub fn thrusters_on_model(&self) -> bool {
        self.thrusters_on_model
    }
}

//! Stage two of the configuration, as named steps: each turns part of the [`CampaignSpec`]
//! into validated values, and every error points at the `file:line:col` of the value it
//! refuses (or at the `--set` that caused it).
//!
//! [`super::Campaign::from_toml_with_overrides`] calls the steps in order; the order is
//! the order in which errors are reported.

use super::error::{ConfigError, Locator};
use super::montecarlo::{
    Design, MORRIS_DEFAULT_LEVELS, SOBOL_MAX_PARAMS, SOBOL_MAX_SAMPLES, Sequence,
};
use super::registry::{self, Kind};
use super::spec::{self, CampaignSpec, SideSpec};
use super::{
    Axis, DEFAULT_MAX_RUNS, DEFAULT_WELCH_SEGMENT, Derived, DerivedSource, Dispersion,
    Distribution, Grid, GridMode, ModelOverrides, MonteCarlo, NoiseConfig, ParamError, Params,
    TestbedParams, TmParams, Value, derived, grid,
};
use crate::allocation::{Allocator, EfficiencyMatrix, Thruster, ThrusterLayout};
use crate::noise::NoiseDecl;
use crate::scenario::{Limits, Recording, Scenario};
use rayon::prelude::*;
use std::collections::{HashMap, HashSet};
use std::ops::Range;
use toml::Spanned;

fn span<T>(s: &Spanned<T>) -> Option<Range<usize>> {
    Some(s.span())
}

/// The error of a `--set path=value` that cannot be applied.
pub(super) fn override_error(path: &str, value: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        file: format!("--set {path}={value}"),
        line: 0,
        col: 0,
        message: message.into(),
    }
}

/// Stage one: the file as typed data, and its `[compare]` rules checked where they stand.
pub(super) fn parse(loc: &Locator<'_>) -> Result<CampaignSpec, ConfigError> {
    let spec: CampaignSpec = toml::from_str(loc.text).map_err(|e| {
        let mut msg = e.message().trim_end().to_string();
        // A wrong type names the value's type; say whose value it is.
        let path = e
            .span()
            .and_then(|s| crate::config::key_path_at(loc.text, s.start));
        if let Some(path) = path.filter(|_| msg.starts_with("invalid type")) {
            msg = format!("{path}: {msg}");
        }
        loc.error(e.span(), msg)
    })?;
    if spec.compare.is_some() {
        // The rules are checked here so that a bad one fails at load, with its place.
        crate::tolerance::rules_from_toml(loc.text, loc.file)?;
    }
    Ok(spec)
}

/// Where the file gives each parameter of the base.
pub(super) type Spans = HashMap<&'static str, Range<usize>>;

/// The base parameters: every registered scalar from its place in the file, or its
/// default; the seed and the words from their tables.
pub(super) fn base_params(
    spec: &CampaignSpec,
    loc: &Locator<'_>,
) -> Result<(Params, Spans), ConfigError> {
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
    let unset = TmParams {
        mass_kg: f64::NAN,
        stiffness_per_s2: f64::NAN,
        x_m: f64::NAN,
        y_m: f64::NAN,
        axis_angle_deg: f64::NAN,
    };
    let mut base = Params {
        lambda: [f64::NAN; 4],
        mass_kg: f64::NAN,
        inertia_kg_m2: f64::NAN,
        tm: [unset; 2],
        period_s: f64::NAN,
        gains: [[f64::NAN; 3]; 3],
        gain_scale: f64::NAN,
        setpoint: [f64::NAN; 3],
        max_thrust_n: None,
        thrusters_on_model: spec.thrusters.side == SideSpec::Model,
        disturbance: [f64::NAN; 3],
        disturbance_start_s: f64::NAN,
        disturbance_duration_s: f64::NAN,
        duration_s: f64::NAN,
        step_s: f64::NAN,
        divergence_bound: f64::NAN,
        model: ModelOverrides {
            unscaled_gains: spec.model.as_ref().is_some_and(|m| m.unscaled_gains),
            ..Default::default()
        },
        noise_seed: spec.noise.as_ref().map_or(0, |n| n.seed),
        noise_pairing: spec
            .noise
            .as_ref()
            .map_or(Default::default(), |n| n.pairing),
        testbed: spec.testbed.as_ref().map(|t| TestbedParams {
            fidelity: t
                .fidelity
                .as_ref()
                .map(|f| *f.get_ref())
                .unwrap_or_default(),
            pendulum_mass_kg: f64::NAN,
            com_distance_m: f64::NAN,
            bar_length_m: f64::NAN,
            gravity_m_per_s2: f64::NAN,
            stiffness_error_ppm: f64::NAN,
            stiffness_error_ppm_each: [f64::NAN; 2],
            thrust_efficiency: f64::NAN,
            sensor_delay_s: f64::NAN,
            damping_n_s_per_m: f64::NAN,
            damping_rot_n_m_s_per_rad: f64::NAN,
        }),
    };
    let mut spans = Spans::new();
    for d in registry::PARAMS {
        let Some(field) = d.spec else { continue };
        if d.path.starts_with("testbed.") && base.testbed.is_none() {
            continue;
        }
        let value = match field(spec) {
            Some(s) => {
                spans.insert(d.path, s.span());
                *s.get_ref()
            }
            None => match d.default {
                Some(v) => v,
                None => continue,
            },
        };
        (d.set)(&mut base, &Value::Num(value)).expect("a registered scalar takes a number");
    }
    // Keys that bound a run's work besides the parameters, for errors at the cap.
    if let Some(w) = spec.noise.as_ref().and_then(|n| n.welch_segment.as_ref()) {
        spans.insert("noise.welch_segment", w.span());
    }
    if let Some(e) = spec
        .output
        .as_ref()
        .and_then(|o| o.trajectory_every.as_ref())
    {
        spans.insert("output.trajectory_every", e.span());
    }
    Ok((base, spans))
}

/// `[derived]`: known real-valued targets, one source each, sources not derived.
pub(super) fn derived_rules(
    spec: &CampaignSpec,
    loc: &Locator<'_>,
) -> Result<(Vec<Derived>, Vec<Range<usize>>), ConfigError> {
    let mut rules = Vec::with_capacity(spec.derived.len());
    let mut spans = Vec::with_capacity(spec.derived.len());
    for (key, rule) in &spec.derived {
        let target = key.get_ref();
        let at_key = |m: String| loc.error(span(key), m);
        let def = registry::find(target).ok_or_else(|| at_key(registry::unknown_path(target)))?;
        if !def.is_real() {
            let takes = match def.kind {
                Kind::Seed => "a whole number",
                _ => "a word",
            };
            return Err(at_key(format!(
                "{target} cannot be derived: derived values are real multiples, and {target} takes {takes}"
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
            (Some(of), false) => DerivedSource::Param(derived_source(spec, loc, target, of)?),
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
                    format!(
                        "[derived] {target} needs exactly one of `of = \"path\"` or `law = true`"
                    ),
                ));
            }
        };
        rules.push(Derived {
            param: target.clone(),
            source,
            times,
        });
        spans.push(rule.span());
    }
    Ok((rules, spans))
}

/// The `of` path of the `[derived]` rule for `target`, checked.
fn derived_source(
    spec: &CampaignSpec,
    loc: &Locator<'_>,
    target: &str,
    of: &Spanned<String>,
) -> Result<String, ConfigError> {
    let o = of.get_ref();
    let at = |m: String| loc.error(span(of), m);
    let def = registry::find(o).ok_or_else(|| at(registry::unknown_path(o)))?;
    if def.is_word() {
        return Err(at(format!(
            "{o} takes a word; a derived value needs a number"
        )));
    }
    if o == target {
        return Err(at(format!("{target} cannot be derived from itself")));
    }
    if spec.derived.keys().any(|k| k.get_ref() == o) {
        return Err(at(format!(
            "{target} is derived from {o}, which is derived itself; derive both from the same source"
        )));
    }
    Ok(o.clone())
}

/// What `--set` changed beside the base parameters.
#[derive(Debug)]
pub(super) struct Overrides<'a> {
    /// `campaign.seed`.
    pub seed: u64,
    /// `campaign.max_runs`.
    pub max_runs: u64,
    /// The `[campaign]` caps on one run's work, `--set` ones applied.
    pub limits: Limits,
    /// `montecarlo.samples`, `.design` and `.levels`.
    pub montecarlo: MonteCarloSet,
    /// `noise.generator`.
    pub generator: Option<crate::noise::Generator>,
    /// The registered parameters set, with the override as given.
    pub params: Vec<(&'static str, &'a str, &'a str)>,
}

/// What `--set montecarlo.*` changed.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct MonteCarloSet {
    /// `montecarlo.samples`.
    pub samples: Option<u64>,
    /// `montecarlo.design`.
    pub design: Option<Design>,
    /// `montecarlo.levels`.
    pub levels: Option<u64>,
}

/// Paths `--set` accepts besides the registered parameters.
pub const OVERRIDE_EXTRA_PATHS: &[&str] = &[
    "campaign.seed",
    "campaign.max_runs",
    "campaign.max_steps_per_run",
    "campaign.max_control_updates_per_run",
    "campaign.max_noise_samples_per_run",
    "campaign.max_trajectory_rows_per_run",
    "montecarlo.samples",
    "montecarlo.design",
    "montecarlo.levels",
    "noise.generator",
];

/// The `[campaign]` caps on one run's work, each key or its default.
fn limits(m: &spec::MetaSpec) -> Limits {
    let d = Limits::default();
    let or = |k: &Option<Spanned<u64>>, v: u64| k.as_ref().map_or(v, |k| *k.get_ref());
    Limits {
        max_steps_per_run: or(&m.max_steps_per_run, d.max_steps_per_run),
        max_control_updates_per_run: or(
            &m.max_control_updates_per_run,
            d.max_control_updates_per_run,
        ),
        max_noise_samples_per_run: or(&m.max_noise_samples_per_run, d.max_noise_samples_per_run),
        max_trajectory_rows_per_run: or(
            &m.max_trajectory_rows_per_run,
            d.max_trajectory_rows_per_run,
        ),
    }
}

/// `--set`: the base changes before anything is checked against it.
pub(super) fn apply_overrides<'a>(
    spec: &CampaignSpec,
    overrides: &'a [(String, String)],
    base: &mut Params,
) -> Result<Overrides<'a>, ConfigError> {
    let mut out = Overrides {
        seed: spec.campaign.seed,
        max_runs: spec
            .campaign
            .max_runs
            .as_ref()
            .map_or(DEFAULT_MAX_RUNS, |m| *m.get_ref()),
        limits: limits(&spec.campaign),
        montecarlo: MonteCarloSet::default(),
        generator: None,
        params: Vec::new(),
    };
    for (path, value) in overrides {
        let fail = |m: String| override_error(path, value, m);
        let whole = || {
            value
                .parse::<u64>()
                .map_err(|_| fail(format!("{path} takes a whole number ≥ 0, not '{value}'")))
        };
        let missing = |block: &str, what: &str| {
            fail(format!(
                "the campaign has no [{block}] block to set {what} of"
            ))
        };
        match path.as_str() {
            "campaign.seed" => out.seed = whole()?,
            "campaign.max_runs" => out.max_runs = whole()?,
            "campaign.max_steps_per_run" => out.limits.max_steps_per_run = whole()?,
            "campaign.max_control_updates_per_run" => {
                out.limits.max_control_updates_per_run = whole()?;
            }
            "campaign.max_noise_samples_per_run" => {
                out.limits.max_noise_samples_per_run = whole()?;
            }
            "campaign.max_trajectory_rows_per_run" => {
                out.limits.max_trajectory_rows_per_run = whole()?;
            }
            "montecarlo.samples" if spec.montecarlo.is_none() => {
                return Err(missing("montecarlo", "samples"));
            }
            "montecarlo.samples" => out.montecarlo.samples = Some(whole()?),
            "montecarlo.design" | "montecarlo.levels" if spec.montecarlo.is_none() => {
                return Err(missing("montecarlo", "the design"));
            }
            "montecarlo.design" => {
                out.montecarlo.design = Some(registry::parse_word(path, value).map_err(fail)?);
            }
            "montecarlo.levels" => out.montecarlo.levels = Some(whole()?),
            "noise.generator" if spec.noise.is_none() => {
                return Err(missing("noise", "the generator"));
            }
            "noise.generator" => {
                out.generator = Some(registry::parse_word(path, value).map_err(fail)?);
            }
            p => {
                let Some(def) = registry::find(p) else {
                    return Err(fail(format!(
                        "unknown path '{p}'{}",
                        registry::path_hint(
                            p,
                            &(OVERRIDE_EXTRA_PATHS.iter().copied())
                                .chain(registry::paths())
                                .collect::<Vec<_>>()
                        )
                    )));
                };
                let v = if def.is_word() {
                    Value::Word(value.clone())
                } else {
                    Value::Num(
                        value
                            .parse::<f64>()
                            .map_err(|_| fail(format!("{p} takes a number, not '{value}'")))?,
                    )
                };
                base.set_value(p, &v).map_err(fail)?;
                out.params.push((def.path, path, value));
            }
        }
    }
    Ok(out)
}

/// Checks a parameter set against the scenario rules and says where a failure comes from:
/// an override, a `[derived]` rule, or the file.
pub(super) struct Checker<'a> {
    pub loc: Locator<'a>,
    pub spans: Spans,
    pub overridden: Vec<(&'static str, &'a str, &'a str)>,
    pub derived: Vec<Derived>,
    pub derived_spans: Vec<Range<usize>>,
    pub work: Work,
}

/// What bounds the work of each run: the caps, and what the file records per run.
#[derive(Debug, Clone, Copy)]
pub(super) struct Work {
    pub limits: Limits,
    pub recording: Option<Recording>,
    /// The Welch segment, when the campaign has noise.
    pub welch_segment: Option<u64>,
}

impl Work {
    /// The caps from `limits` and the recording and Welch segment the file declares (an
    /// invalid `trajectory_every` or `welch_segment` is refused later, at its key).
    pub fn of(spec: &CampaignSpec, limits: Limits) -> Self {
        let recording = spec.output.as_ref().filter(|o| o.trajectories).map(|o| {
            let every = o.trajectory_every.as_ref().map_or(1, |e| *e.get_ref());
            Recording { every }
        });
        let welch_segment = spec.noise.as_ref().map(|n| {
            n.welch_segment
                .as_ref()
                .map_or(DEFAULT_WELCH_SEGMENT as u64, |w| *w.get_ref())
        });
        Self {
            limits,
            recording,
            welch_segment,
        }
    }

    /// The pair `prototype`, `model` within the caps, or the error at the parameter
    /// `blame` picks among its causes.
    pub fn check(
        &self,
        [prototype, model]: [&Scenario; 2],
        blame: impl Fn([&'static str; 2]) -> &'static str,
    ) -> Result<(), ParamError> {
        self.limits
            .check_pair([prototype, model], self.recording, self.welch_segment)
            .map_err(|e| ParamError {
                path: blame(e.causes.map(cause_path)),
                message: e.message,
            })
    }
}

/// The path of a quantity a [`crate::scenario::LimitError`] names.
fn cause_path(what: &'static str) -> &'static str {
    match what {
        "integration step" => "sim.step_s",
        "control period" => "controller.period_s",
        "welch segment" => "noise.welch_segment",
        "trajectory every" => "output.trajectory_every",
        _ => "sim.duration_s",
    }
}

impl super::Campaign {
    /// The run of `prototype` and `model` within the campaign's caps, for a combination of
    /// axis values the load did not check (the load checks each value at the base).
    pub fn check_limits(&self, prototype: &Scenario, model: &Scenario) -> Result<(), ParamError> {
        let welch = self.noise.as_ref().map(|n| n.welch_segment as u64);
        self.limits
            .check_pair([prototype, model], self.recording, welch)
            .map_err(|e| ParamError {
                path: cause_path(e.causes[0]),
                message: e.message,
            })
    }
}

impl Checker<'_> {
    /// `p` with the `[derived]` rules applied makes a runnable pair within the caps.
    pub fn check(&self, p: &Params) -> Result<(), ParamError> {
        let mut p = p.clone();
        derived::apply(&self.derived, &mut p);
        // What `Params::check` checks, with the scenarios built once for both checks: the
        // load runs this for every axis value.
        let (prototype, model, factors) = p.scenarios()?;
        p.testbed_setup(&prototype, &model, &factors)?;
        self.work
            .check([&prototype, &model], |causes| self.blame(causes))
    }

    /// Of the parameters that cause an error, the one overridden last, else the first the
    /// file gives, else the first.
    fn blame(&self, causes: [&'static str; 2]) -> &'static str {
        let overridden = self
            .overridden
            .iter()
            .rev()
            .find_map(|(s, ..)| causes.iter().find(|c| *c == s));
        let in_file = || causes.iter().find(|c| self.spans.contains_key(*c));
        overridden.or_else(in_file).copied().unwrap_or(causes[0])
    }

    /// The error of a base that fails [`Checker::check`], at its source.
    pub fn at(&self, e: ParamError) -> ConfigError {
        if let Some((_, p, v)) = self.overridden.iter().rev().find(|(s, ..)| *s == e.path) {
            return override_error(p, v, e.to_string());
        }
        if let Some(i) = self.derived.iter().position(|d| d.param == e.path) {
            return self.loc.error(
                Some(self.derived_spans[i].clone()),
                format!("[derived] {e}"),
            );
        }
        self.loc
            .error(self.spans.get(e.path).cloned(), e.to_string())
    }

    /// The 1-based line of the `[derived]` rule `i`.
    fn derived_line(&self, i: usize) -> usize {
        self.loc.error(Some(self.derived_spans[i].clone()), "").line
    }
}

/// `[noise]`: each source checked at its own table, the bands against the Welch
/// resolution and the control rate fs = 1/Ts'.
pub(super) fn noise_config(
    n: &spec::NoiseTableSpec,
    generator: Option<crate::noise::Generator>,
    period_s: f64,
    loc: &Locator<'_>,
) -> Result<NoiseConfig, ConfigError> {
    let fs = 1.0 / period_s;
    let sources = [
        ("thrust", &n.thrust),
        ("x1", &n.x1),
        ("x2", &n.x2),
        ("phi", &n.phi),
    ];
    for (name, s) in sources {
        if let Some(s) = s {
            s.get_ref()
                .validate(fs)
                .map_err(|e| loc.error(span(s), format!("[noise.{name}]: {e}")))?;
        }
    }
    let inner =
        |s: &Option<Spanned<crate::noise::NoiseSpec>>| s.as_ref().map(|s| s.get_ref().clone());
    let decl = NoiseDecl {
        pairing: n.pairing,
        generator: generator.unwrap_or(n.generator),
        thrust: inner(&n.thrust),
        x1: inner(&n.x1),
        x2: inner(&n.x2),
        phi: inner(&n.phi),
    };
    let segment = match &n.welch_segment {
        Some(w) => {
            let v = *w.get_ref() as usize;
            if v < 4 || !v.is_multiple_of(2) {
                return Err(loc.error(span(w), format!("welch_segment = {v} must be even and ≥ 4")));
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
            return Err(loc.error(
                n.bands_hz.as_ref().map(|b| b.span()),
                format!(
                    "band [{}, {}] Hz must satisfy {df} ≤ lo < hi ≤ {} Hz (Welch resolution fs/welch_segment to Nyquist at the control rate)",
                    b[0],
                    b[1],
                    fs / 2.0
                ),
            ));
        }
    }
    Ok(NoiseConfig {
        decl,
        bands_hz: bands,
        welch_segment: segment,
    })
}

/// `[thrusters]`: declared on one side, solved once (eq. 59).
pub(super) fn declared_allocator(
    t: &spec::ThrustersSpec,
    loc: &Locator<'_>,
) -> Result<Allocator, ConfigError> {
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
    Allocator::new(&matrix, None).map_err(|e| {
        let s = t
            .efficiency
            .as_ref()
            .map(|m| m.span())
            .or(t.unit.as_ref().map(|u| u.span()));
        loc.error(s, format!("thrust allocation (eq. 59): {e}"))
    })
}

/// `[montecarlo]`: parsed before the grids, since its sample count multiplies every grid.
pub(super) fn montecarlo(
    m: &spec::MonteCarloSpec,
    set: MonteCarloSet,
    base: &Params,
    ck: &Checker<'_>,
) -> Result<MonteCarlo, ConfigError> {
    let loc = &ck.loc;
    let samples = set.samples.unwrap_or(*m.samples.get_ref());
    if samples == 0 {
        return Err(loc.error(span(&m.samples), "samples must be ≥ 1"));
    }
    let mut params = Vec::with_capacity(m.param.len());
    for (key, d) in &m.param {
        let name = key.get_ref();
        let at_key = |m: String| loc.error(span(key), m);
        let def = registry::find(name).ok_or_else(|| at_key(registry::unknown_path(name)))?;
        if !def.is_drawable() {
            return Err(at_key(format!(
                "{name} cannot be dispersed: draw testbed and controller parameters; \
                 give scale factors, seeds and words as grid axes"
            )));
        }
        if let Some(i) = ck.derived.iter().position(|r| &r.param == name) {
            return Err(at_key(format!(
                "{name} is derived (at line {}); a parameter is drawn or derived, not both",
                ck.derived_line(i)
            )));
        }
        let dist = Distribution::new(*d.get_ref())
            .map_err(|e| loc.error(span(d), format!("[montecarlo.param.\"{name}\"]: {e}")))?;
        let mut p = base.clone();
        p.set(name, dist.typical());
        ck.check(&p).map_err(|e| {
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
    let design = set
        .design
        .or(m.design.as_ref().map(|d| *d.get_ref()))
        .unwrap_or_default();
    let levels = set
        .levels
        .or(m.levels.as_ref().map(|l| *l.get_ref()))
        .unwrap_or(MORRIS_DEFAULT_LEVELS);
    check_design(m, design, samples, levels, params.len(), loc)?;
    // A Saltelli row is one point of twice the dimension: A and B side by side.
    let dims = params.len() * if design == Design::Saltelli { 2 } else { 1 };
    let sequence = montecarlo_sequence(m, samples, dims, loc)?;
    Ok(MonteCarlo {
        samples,
        sequence,
        design,
        levels,
        params,
    })
}

/// A sensitivity design needs parameters, two rows or trajectories, and (Morris) an even
/// number of levels.
fn check_design(
    m: &spec::MonteCarloSpec,
    design: Design,
    samples: u64,
    levels: u64,
    params: usize,
    loc: &Locator<'_>,
) -> Result<(), ConfigError> {
    let at = m.design.as_ref().map(|d| d.span());
    if levels < 2 || !levels.is_multiple_of(2) {
        let at = m.levels.as_ref().map(|l| l.span()).or(at);
        return Err(loc.error(
            at,
            format!("levels must be even and ≥ 2 (a Morris grid), got {levels}"),
        ));
    }
    let (name, what) = match design {
        Design::Plain => return Ok(()),
        Design::Saltelli => ("saltelli", "rows"),
        Design::Morris => ("morris", "trajectories"),
    };
    if params == 0 {
        return Err(loc.error(
            at,
            format!("design = \"{name}\" needs at least one [montecarlo.param.\"PATH\"] to vary"),
        ));
    }
    if samples < 2 {
        return Err(loc.error(
            span(&m.samples),
            format!("design = \"{name}\" needs samples ≥ 2 ({what}), got {samples}"),
        ));
    }
    Ok(())
}

/// `sequence`, or `lhs` for `latin_hypercube = true`, checked against the design's limits.
fn montecarlo_sequence(
    m: &spec::MonteCarloSpec,
    samples: u64,
    params: usize,
    loc: &Locator<'_>,
) -> Result<Sequence, ConfigError> {
    let at = m.sequence.as_ref().map(|s| s.span());
    let sequence = match (&m.sequence, m.latin_hypercube) {
        (None, true) => Sequence::Lhs,
        (None, false) => Sequence::Random,
        (Some(s), true) if *s.get_ref() != Sequence::Lhs => {
            return Err(loc.error(
                at,
                "latin_hypercube = true asks for sequence = \"lhs\"; \
                 remove latin_hypercube or one of the two",
            ));
        }
        (Some(s), _) => *s.get_ref(),
    };
    if sequence == Sequence::Sobol {
        if samples > SOBOL_MAX_SAMPLES {
            return Err(loc.error(
                span(&m.samples),
                format!(
                    "sequence = \"sobol\" takes at most {SOBOL_MAX_SAMPLES} samples, got \
                     {samples}; lower samples or use sequence = \"halton\""
                ),
            ));
        }
        if params > SOBOL_MAX_PARAMS {
            return Err(loc.error(
                at,
                format!(
                    "sequence = \"sobol\" takes at most {SOBOL_MAX_PARAMS} dimensions (one per \
                     parameter, two with design = \"saltelli\"), got {params}; use \
                     sequence = \"halton\""
                ),
            ));
        }
    }
    Ok(sequence)
}

/// The grids as declared: top-level `[[axis]]` is one implicit product grid; `[[grid]]`
/// tables concatenate.
pub(super) fn grid_specs<'s>(
    spec: &'s CampaignSpec,
    loc: &Locator<'_>,
) -> Result<Vec<(GridMode, &'s [spec::AxisSpec])>, ConfigError> {
    if !spec.axis.is_empty() && !spec.grid.is_empty() {
        return Err(loc.error(
            span(&spec.axis[0].param),
            "top-level [[axis]] tables cannot be mixed with [[grid]]; move them into a [[grid]] \
             (a product grid by default) as [[grid.axis]]",
        ));
    }
    Ok(if spec.grid.is_empty() {
        vec![(GridMode::Product, spec.axis.as_slice())]
    } else {
        spec.grid
            .iter()
            .map(|g| (g.mode, g.axis.as_slice()))
            .collect()
    })
}

/// One axis of a grid, counted but not expanded: its form, the span of its values, its
/// length.
pub(super) type Counted<'s> = (grid::Source<'s>, Range<usize>, u64);

/// Counts every grid before expanding any: each axis length is known without generating
/// a value, so a campaign above the cap is refused at the axis that crosses it.
pub(super) struct Counter<'c, 'a> {
    pub ck: &'c Checker<'a>,
    pub max_runs: u64,
    pub samples: u64,
    pub drawn: &'c [Dispersion],
    /// Where the sample count comes from, for a cap crossed by the samples.
    pub samples_at: Option<Range<usize>>,
}

impl Counter<'_, '_> {
    fn above_cap(&self, runs: Option<u64>, at: &str) -> String {
        format!(
            "the campaign reaches {} runs at {at}, above the cap of {}; \
             shrink the axes or raise [campaign] max_runs",
            runs.map_or("more than 2^64".to_string(), |r| r.to_string()),
            self.max_runs
        )
    }

    /// The points of each grid and its counted axes.
    pub fn count<'s>(
        &self,
        grids: &[(GridMode, &'s [spec::AxisSpec])],
    ) -> Result<Vec<(u64, Vec<Counted<'s>>)>, ConfigError> {
        let mut total: u64 = 0;
        let mut out = Vec::with_capacity(grids.len());
        for (mode, axes) in grids {
            let (points, counted) = self.count_grid(*mode, axes, total)?;
            let runs = points
                .checked_mul(self.samples)
                .and_then(|r| r.checked_add(total));
            match runs {
                Some(r) if r <= self.max_runs => total = r,
                _ => {
                    let at = self.samples_at.clone();
                    let message = self.above_cap(runs, "the Monte Carlo samples");
                    return Err(self.ck.loc.error(at, message));
                }
            }
            out.push((points, counted));
        }
        Ok(out)
    }

    /// One grid's points and counted axes, after `total` runs of the grids before it.
    fn count_grid<'s>(
        &self,
        mode: GridMode,
        axes: &'s [spec::AxisSpec],
        total: u64,
    ) -> Result<(u64, Vec<Counted<'s>>), ConfigError> {
        let loc = &self.ck.loc;
        let mut points: u64 = 1;
        let mut counted = Vec::with_capacity(axes.len());
        for (j, a) in axes.iter().enumerate() {
            let name = a.param.get_ref();
            self.check_axis_name(axes, j)?;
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
                            axes[0].param.get_ref()
                        ),
                    ));
                }
                GridMode::Zip => points = n,
                GridMode::Product => points = points.saturating_mul(n),
            }
            let runs = points
                .checked_mul(self.samples)
                .and_then(|r| r.checked_add(total));
            if runs.is_none_or(|r| r > self.max_runs) {
                let message = self.above_cap(runs, &format!("axis '{name}'"));
                return Err(loc.error(Some(vspan), message));
            }
            counted.push((src, vspan, n));
        }
        Ok((points, counted))
    }

    /// Axis `j` of a grid names a registered path, once, and one neither drawn nor derived.
    fn check_axis_name(&self, axes: &[spec::AxisSpec], j: usize) -> Result<(), ConfigError> {
        let a = &axes[j];
        let name = a.param.get_ref();
        let at = |m: String| self.ck.loc.error(span(&a.param), m);
        if registry::find(name).is_none() {
            return Err(at(registry::unknown_path(name)));
        }
        if axes[..j].iter().any(|b| b.param.get_ref() == name) {
            return Err(at(format!(
                "duplicate axis '{name}'; merge its values into one [[axis]]"
            )));
        }
        if self.drawn.iter().any(|d| &d.param == name) {
            return Err(at(format!(
                "'{name}' is both an axis and a [montecarlo] parameter; keep one"
            )));
        }
        if self.ck.derived.iter().any(|d| &d.param == name) {
            return Err(at(format!(
                "'{name}' is both an axis and [derived]; keep one"
            )));
        }
        Ok(())
    }
}

/// The axes (union over the grids, first-appearance order) with each axis's distinct
/// values, and the grids, every value checked against the base.
pub(super) struct Expanded {
    pub axes: Vec<Axis>,
    /// For each axis, its values in each grid that has it, in grid order.
    parts: Vec<Vec<grid::Values>>,
    pub grids: Vec<Grid>,
    pub runs: u64,
}

/// Values of a generated axis (range, linspace, logspace) beyond this count are not each
/// set on the base and checked: the first and last `CHECKED_VALUES / 2` are, and the
/// spacing of the rest is checked to be resolvable in f64. Up to it, every value is
/// checked, so a 10⁶-value axis is refused at load exactly as a list of those values is.
pub const CHECKED_VALUES: u64 = 1 << 20;

/// Expands every counted axis (its length is within the cap) and checks each value.
pub(super) fn expand<'s>(
    grids: &[(GridMode, &'s [spec::AxisSpec])],
    counted: Vec<(u64, Vec<Counted<'s>>)>,
    samples: u64,
    base: &Params,
    ck: &Checker<'_>,
) -> Result<Expanded, ConfigError> {
    let mut out = Expanded {
        axes: Vec::new(),
        parts: Vec::new(),
        grids: Vec::with_capacity(grids.len()),
        runs: 0,
    };
    for ((mode, axes_spec), (points, counted)) in grids.iter().zip(counted) {
        let mut grid = Grid {
            mode: *mode,
            axes: Vec::with_capacity(axes_spec.len()),
            values: Vec::with_capacity(axes_spec.len()),
            points,
            first_run: out.runs,
        };
        for (a, (src, vspan, n)) in axes_spec.iter().zip(counted) {
            let name = a.param.get_ref();
            let values = axis_values(name, &src, vspan, n, base, ck)?;
            let pos = out.axis_position(name);
            out.parts[pos].push(values.clone());
            grid.axes.push(pos);
            grid.values.push(values);
        }
        out.runs += points * samples;
        out.grids.push(grid);
    }
    Ok(out)
}

/// The values of one axis, each set on the base and checked (see [`CHECKED_VALUES`]),
/// none twice.
fn axis_values(
    name: &str,
    src: &grid::Source<'_>,
    vspan: Range<usize>,
    n: u64,
    base: &Params,
    ck: &Checker<'_>,
) -> Result<grid::Values, ConfigError> {
    let values = grid::values(src, n);
    // The j-th checked value's index: every value, or the first and last halves.
    let checked = n.min(CHECKED_VALUES);
    let index = |j: u64| {
        if n <= CHECKED_VALUES || j < CHECKED_VALUES / 2 {
            j
        } else {
            n - CHECKED_VALUES + j
        }
    };
    let here = |i: u64| grid::value_span(src, i).or(Some(vspan.clone()));
    // Each check builds the value's two scenarios (some 10⁴ instructions), so a long axis
    // is checked on the caller's pool; the error reported is still the first in order.
    let mut failed = (0..checked).into_par_iter().find_map_first(|j| {
        let i = index(j);
        let value = values.get(i);
        let mut p = base.clone();
        if let Err(e) = p.set_value(name, &value) {
            return Some((j, ck.loc.error(here(i), format!("axis '{name}': {e}"))));
        }
        ck.check(&p).err().map(|e| {
            let m = format!("axis '{name}' value {value}: {e}");
            (j, ck.loc.error(here(i), m))
        })
    });
    let mut distinct = Distinct::new(values.is_list());
    for j in 0..checked {
        if failed.as_ref().is_some_and(|(at, _)| *at == j) {
            return Err(failed.take().expect("just matched").1);
        }
        let i = index(j);
        distinct
            .add(i, &values.get(i))
            .map_err(|m| ck.loc.error(here(i), format!("axis '{name}' {m}")))?;
    }
    if n > CHECKED_VALUES && !grid::resolvable(&values) {
        return Err(ck.loc.error(
            Some(vspan),
            format!(
                "axis '{name}': {n} values are closer together than f64 resolves, so some \
                 would repeat; give fewer values or a wider span"
            ),
        ));
    }
    Ok(values)
}

/// Checks that an axis's values are distinct: a list by a set of its (in-memory) values, a
/// generated axis by strict monotonicity in O(1) memory (its values are monotone by
/// construction, so a repeat shows as two equal neighbours).
enum Distinct {
    Seen(HashSet<String>),
    Monotone {
        prev: Option<(u64, f64)>,
        rising: Option<bool>,
    },
}

impl Distinct {
    fn new(list: bool) -> Self {
        if list {
            Distinct::Seen(HashSet::new())
        } else {
            Distinct::Monotone {
                prev: None,
                rising: None,
            }
        }
    }

    /// Adds value `i`; values come in index order.
    fn add(&mut self, i: u64, value: &Value) -> Result<(), String> {
        let twice = || format!("lists {value} twice; give each value once");
        match (self, value) {
            (Distinct::Seen(seen), _) => seen
                .insert(value.to_string())
                .then_some(())
                .ok_or_else(twice),
            (Distinct::Monotone { prev, rising }, Value::Num(x)) => {
                if let Some((j, p)) = *prev {
                    if *x == p {
                        return Err(twice());
                    }
                    let up = *x > p;
                    if rising.is_some_and(|r| r != up) {
                        return Err(format!(
                            "value {x} (index {i}) breaks the order of value {p} (index {j}): \
                             the values are closer together than f64 resolves; give fewer values"
                        ));
                    }
                    *rising = Some(up);
                }
                *prev = Some((i, *x));
                Ok(())
            }
            (Distinct::Monotone { .. }, Value::Word(_)) => Ok(()),
        }
    }
}

impl Expanded {
    /// The position of the axis over `name`, added if new.
    fn axis_position(&mut self, name: &str) -> usize {
        if let Some(pos) = self.axes.iter().position(|x| x.param == name) {
            return pos;
        }
        self.axes.push(Axis {
            param: name.to_string(),
            values: grid::Values::List(Vec::new()),
            drawn: None,
        });
        self.parts.push(Vec::new());
        self.axes.len() - 1
    }

    /// The value each axis shows on runs of a grid that lacks it: the base value (NaN
    /// when the base leaves it unset), added to the axis's values when some grid lacks
    /// it. Then the drawn axes, whose values come per run.
    ///
    /// An axis of one grid keeps that grid's values as they are defined (nothing is
    /// generated); the union of an axis over several grids is listed, each value once.
    pub fn fill(&mut self, base: &Params, drawn: &[Dispersion]) -> Vec<Value> {
        let mut fill = Vec::with_capacity(self.axes.len() + drawn.len());
        for (pos, axis) in self.axes.iter_mut().enumerate() {
            let v = base.get(&axis.param);
            let lacking = self.grids.iter().any(|g| !g.axes.contains(&pos));
            let base_value = v.clone().filter(|_| lacking);
            axis.values = match (&self.parts[pos][..], base_value) {
                ([one], None) => one.clone(),
                (parts, extra) => {
                    let mut seen = HashSet::new();
                    let union = parts
                        .iter()
                        .flat_map(grid::Values::iter)
                        .chain(extra)
                        .filter(|v| seen.insert(v.to_string()))
                        .collect();
                    grid::Values::List(union)
                }
            };
            fill.push(v.unwrap_or(Value::Num(f64::NAN)));
        }
        for d in drawn {
            self.axes.push(Axis {
                param: d.param.clone(),
                values: grid::Values::List(Vec::new()),
                drawn: Some(d.dist),
            });
            fill.push(Value::Num(f64::NAN));
        }
        fill
    }
}

/// A derived source needs a value on every run.
pub(super) fn check_derived_sources(
    base: &Params,
    axes: &[Axis],
    ck: &Checker<'_>,
) -> Result<(), ConfigError> {
    for (r, s) in ck.derived.iter().zip(&ck.derived_spans) {
        if let DerivedSource::Param(o) = &r.source
            && base.get(o).is_none()
            && !axes.iter().any(|a| &a.param == o)
        {
            return Err(ck.loc.error(
                Some(s.clone()),
                format!(
                    "{} is derived from {o}, which has no value; set {o} in the file or on an axis",
                    r.param
                ),
            ));
        }
    }
    Ok(())
}

/// An override the axes, draws or `[derived]` replace on every run would change nothing.
pub(super) fn check_overrides_matter(
    ck: &Checker<'_>,
    axes: &[Axis],
    grids: &[Grid],
    drawn: &[Dispersion],
) -> Result<(), ConfigError> {
    for (_, p, v) in &ck.overridden {
        let everywhere = grids
            .iter()
            .all(|g| g.axes.iter().any(|&i| &axes[i].param == p))
            || drawn.iter().any(|d| &d.param == p)
            || ck.derived.iter().any(|d| &d.param == p);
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
    Ok(())
}

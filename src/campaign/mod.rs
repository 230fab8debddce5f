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

mod build;
pub mod derived;
pub mod error;
pub mod grid;
pub mod montecarlo;
pub mod params;
pub mod plan;
pub mod registry;
pub mod sample;
pub mod spec;
mod sweep;

pub use build::OVERRIDE_EXTRA_PATHS;
pub use error::ConfigError;
use error::Locator;
pub use params::{
    ModelOverrides, ParamError, Params, TestbedParams, TestbedSetup, TmParams, Value,
};
pub use registry::{PARAMS, ParamDef};

use crate::allocation::{Allocator, ScaledAllocators};
pub use crate::noise::NoiseConfig;
use crate::scenario::Recording;
pub use derived::{Derived, DerivedSource};
pub use grid::{Grid, GridMode, Values};
pub use montecarlo::{Design, Dispersion, Distribution, MonteCarlo};
use sha2::{Digest, Sha256};
use spec::SideSpec;
use std::sync::Arc;
use std::time::Duration;

/// Default cap on the number of runs.
pub const DEFAULT_MAX_RUNS: u64 = 1_000_000;

/// One column of the run table: a grid axis (over one or several grids) or a dispersed
/// parameter. The metrics table gets one column per axis, in [`Campaign::axes`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The parameter path (one of [`PARAMS`]).
    pub param: String,
    /// Every value the column takes, in first-appearance order over the grids; it
    /// includes the base value when some grid lacks the axis. Empty for a drawn axis.
    /// An axis of one grid keeps its definition (a linspace is not generated).
    pub values: Values,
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
        registry::find(&self.param).is_some_and(|d| d.is_word())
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
    /// Caps on one run's work (`[campaign] max_*_per_run`).
    pub limits: crate::scenario::Limits,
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
    /// The declared allocator seen through each side's laws, shared between runs.
    scaled: Arc<ScaledAllocators>,
    thrusters_on_model: bool,
}

/// Default Welch segment length (control samples).
pub const DEFAULT_WELCH_SEGMENT: usize = 256;

/// SHA-256 of the campaign text, its overrides and its sweeps, hex: a run set differs
/// with them. Without sweeps it is the hash of the text and the overrides alone.
fn source_hash(text: &str, overrides: &[(String, String)], sweeps: &[(String, String)]) -> String {
    let mut hasher = Sha256::new();
    hasher.update(text.as_bytes());
    for (p, v) in overrides {
        hasher.update(format!("\0--set {p}={v}").as_bytes());
    }
    for (p, v) in sweeps {
        hasher.update(format!("\0--sweep {p}={v}").as_bytes());
    }
    hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Splits a `--set path=value` argument at its first `=`.
pub fn parse_override(arg: &str) -> Result<(String, String), String> {
    match arg.split_once('=') {
        Some((p, v)) if !p.trim().is_empty() => Ok((p.trim().to_string(), v.trim().to_string())),
        _ => Err(format!("'{arg}' is not of the form path=value")),
    }
}

impl Campaign {
    /// Parses and validates a campaign file. `file` is only used in error messages.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ConfigError> {
        Self::from_toml_with_overrides(text, file, &[])
    }

    /// Like [`Campaign::from_toml_with_overrides`], with `--sweep path=spec` axes applied to
    /// the text first (the `sweep` module); the sweeps are part of
    /// [`Campaign::source_hash`] too, and errors in the text name `file` and the sweeps.
    pub fn from_toml_with_sweeps(
        text: &str,
        file: &str,
        overrides: &[(String, String)],
        sweeps: &[(String, String)],
    ) -> Result<Self, ConfigError> {
        if sweeps.is_empty() {
            return Self::from_toml_with_overrides(text, file, overrides);
        }
        let swept = sweep::apply(text, file, sweeps)?;
        let args: Vec<String> = sweeps
            .iter()
            .map(|(p, v)| format!("--sweep {p}={v}"))
            .collect();
        let label = format!("{file} with {}", args.join(" "));
        let mut c = Self::from_toml_with_overrides(&swept, &label, overrides)?;
        c.source_hash = source_hash(text, overrides, sweeps);
        Ok(c)
    }

    /// Like [`Campaign::from_toml`], with `--set path=value` overrides applied to the
    /// base before validation. A path is a registered parameter ([`registry::PARAMS`]) or
    /// one of [`OVERRIDE_EXTRA_PATHS`]; an override that fails is reported as
    /// `--set path=value: message`. The overrides are part of [`Campaign::source_hash`].
    pub fn from_toml_with_overrides(
        text: &str,
        file: &str,
        overrides: &[(String, String)],
    ) -> Result<Self, ConfigError> {
        let loc = Locator { file, text };
        let spec = build::parse(&loc)?;
        let (mut base, spans) = build::base_params(&spec, &loc)?;
        let (derived, derived_spans) = build::derived_rules(&spec, &loc)?;
        let set = build::apply_overrides(&spec, overrides, &mut base)?;
        let ck = build::Checker {
            loc,
            spans,
            overridden: set.params,
            derived,
            derived_spans,
            work: build::Work::of(&spec, set.limits),
        };
        ck.check(&base).map_err(|e| ck.at(e))?;
        let noise = spec
            .noise
            .as_ref()
            .map(|n| build::noise_config(n, set.generator, base.period_s, &loc))
            .transpose()?
            .map(Arc::new);
        let declared = Arc::new(build::declared_allocator(&spec.thrusters, &loc)?);
        let montecarlo = spec
            .montecarlo
            .as_ref()
            .map(|m| build::montecarlo(m, set.montecarlo, &base, &ck))
            .transpose()?;
        let samples = montecarlo.as_ref().map_or(1, MonteCarlo::runs_per_point);
        let drawn = montecarlo.as_ref().map_or(&[][..], |m| &m.params[..]);

        let grid_specs = build::grid_specs(&spec, &loc)?;
        let counter = build::Counter {
            ck: &ck,
            max_runs: set.max_runs,
            samples,
            drawn,
            samples_at: spec.montecarlo.as_ref().map(|m| m.samples.span()).or(spec
                .campaign
                .max_runs
                .as_ref()
                .map(|m| m.span())),
        };
        let counted = counter.count(&grid_specs)?;
        let mut expanded = build::expand(&grid_specs, counted, samples, &base, &ck)?;
        let fill = expanded.fill(&base, drawn);
        build::check_derived_sources(&base, &expanded.axes, &ck)?;
        build::check_overrides_matter(&ck, &expanded.axes, &expanded.grids, drawn)?;

        let run_time_limit = match &spec.campaign.run_time_limit_s {
            Some(s) if !(s.get_ref().is_finite() && *s.get_ref() > 0.0) => {
                return Err(loc.error(
                    Some(s.span()),
                    "run_time_limit_s must be finite and > 0 (seconds)",
                ));
            }
            Some(s) => Some(Duration::from_secs_f64(*s.get_ref())),
            None => None,
        };
        let output = spec.output.unwrap_or_default();
        let every = match &output.trajectory_every {
            Some(e) if *e.get_ref() == 0 => {
                return Err(loc.error(
                    Some(e.span()),
                    "trajectory_every must be ≥ 1 (a step count)",
                ));
            }
            Some(e) => *e.get_ref(),
            None => 1,
        };
        Ok(Self {
            name: spec.campaign.name.into_inner(),
            description: spec.campaign.description,
            seed: set.seed,
            source_hash: source_hash(text, overrides, &[]),
            run_time_limit,
            limits: set.limits,
            recording: output.trajectories.then_some(Recording { every }),
            integrator: spec
                .sim
                .integrator
                .map_or(Default::default(), |i| i.into_inner()),
            noise,
            base,
            axes: expanded.axes,
            grids: expanded.grids,
            fill,
            montecarlo,
            derived: ck.derived,
            samples,
            runs: expanded.runs,
            scaled: Arc::new(ScaledAllocators::new(declared.clone())),
            declared,
            thrusters_on_model: spec.thrusters.side == SideSpec::Model,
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

    /// Runs per grid point (1 without `[montecarlo]`): its samples, or the runs of its
    /// sensitivity design ([`MonteCarlo::runs_per_point`]).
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
    pub fn star_run(&self, grid: usize, j: usize, i: u64) -> u64 {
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
            values[pos] = vals.get(i);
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

    /// The declared allocator through a side's lever-arm scale `s` with that side's
    /// maximum thrust ([`Allocator::scaled`]), shared between the runs that need it.
    pub fn scaled_allocator(&self, s: f64, max_thrust_n: Option<f64>) -> Arc<Allocator> {
        self.scaled.get(s, max_thrust_n)
    }

    /// True when the declared thrusters are the model's (`[model]` side), false for the
    /// prototype's.
    pub fn thrusters_on_model(&self) -> bool {
        self.thrusters_on_model
    }
}

//! Paired prototype/model simulation: both sides step in lock-step, one homologous sample
//! at a time, and the metrics accumulate as they go.
//!
//! Per integration step k (prototype time k·h', model time k·λ_t·h'):
//! 1. at each side's control instants, sample (x1, x2, φ), run the PID and allocate thrusts
//!    (zero-order hold until the next instant, no computation delay);
//! 2. add the disturbance pulse where it is on (whole steps, see [`Scenario::timing`]);
//! 3. advance both plants by one RK4 step;
//! 4. feed the homologous sample to the metric accumulator.
//!
//! Nothing here allocates inside the stepping loop: buffers are sized before it starts.
//! A numeric failure (non-finite state, divergence, time-out) is a [`Status`], not an error.
//!
//! The loop is written once, in [`lanes`], over a lane type: [`run_pair`] is its scalar
//! instantiation and [`run_pairs`] runs groups of 4 or 8 runs per instruction, with the same
//! bits per run. The integrator ([`crate::discretize::Integrator`]) and the model's fidelity
//! ([`crate::testbed::Fidelity`], [`PairSetup::fidelity`]) select the step. [`mod@reference`]
//! holds the stage-by-stage loop the kernel is tested against. A worker lends its
//! [`Workspace`] (step maps, Welch plans, prototype traces, buffers) to every call.

pub mod lanes;
pub mod reference;
mod trace;
mod workspace;

pub use lanes::{run_pair, run_pairs, run_pairs_until};
pub use workspace::Workspace;

use crate::allocation::Allocator;
use crate::metrics::{ChannelMetrics, NoiseMetrics};
use crate::noise::{
    Channel as NoiseChannel, NoiseConfig, NoisePair, NoiseScaling, NoiseSource, NoiseSpec, Pairing,
    ShapingFilter, SourceId,
};
use crate::scaling::Factors;
pub use crate::scenario::Recording;
use crate::scenario::Scenario;
use crate::testbed::Fidelity;
use std::sync::Arc;
use std::time::Duration;

/// How a paired run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Status {
    /// Ran to the end.
    Ok,
    /// A state became NaN or infinite.
    NonFinite,
    /// A state exceeded the divergence bound.
    Diverged,
    /// The run exceeded its wall-time limit.
    Timeout,
    /// The run could not start: its parameters are inconsistent (e.g. timing, sensor layout).
    Invalid,
    /// The run was stopped before its end by a cancellation: it is not done, and no row
    /// is written for it (not in [`Status::ALL`]).
    Cancelled,
}

impl Status {
    /// All statuses a row can have, for summaries.
    pub const ALL: [Status; 5] = [
        Status::Ok,
        Status::NonFinite,
        Status::Diverged,
        Status::Timeout,
        Status::Invalid,
    ];

    /// The string stored in the `status` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::NonFinite => "non_finite",
            Status::Diverged => "diverged",
            Status::Timeout => "timeout",
            Status::Invalid => "invalid",
            Status::Cancelled => "cancelled",
        }
    }
}

/// One side ready to run: its scenario and its allocator.
#[derive(Debug, Clone)]
pub struct SideSetup {
    /// The scenario, in this side's units.
    pub scenario: Scenario,
    /// The thrust allocator of this side's layout (shared between runs).
    pub allocator: Arc<Allocator>,
}

/// The noise of one run: the campaign's declaration and this run's seed and pairing.
#[derive(Debug, Clone)]
pub struct NoiseSetup {
    /// What to inject and how to measure it.
    pub config: Arc<NoiseConfig>,
    /// The campaign seed.
    pub campaign_seed: u64,
    /// The run's noise seed.
    pub noise_seed: u64,
    /// Homologous or independent realisations.
    pub pairing: Pairing,
}

impl NoiseSetup {
    /// The run's streams: the campaign's generator, this run's pairing and seeds.
    pub fn streams(&self) -> crate::noise::RunStreams {
        crate::noise::RunStreams {
            generator: self.config.decl.generator,
            pairing: self.pairing,
            campaign_seed: self.campaign_seed,
            noise_seed: self.noise_seed,
        }
    }
}

/// Everything a paired run needs.
#[derive(Debug, Clone)]
pub struct PairSetup {
    /// The space prototype.
    pub prototype: SideSetup,
    /// The ground model.
    pub model: SideSetup,
    /// The basic factors used to scale the model's outputs back up.
    pub factors: Factors,
    /// |state| bound (prototype units, m or rad) past which a run counts as diverged.
    pub divergence_bound: f64,
    /// Wall-time limit of the run.
    pub time_limit: Option<Duration>,
    /// Record trajectories.
    pub recording: Option<Recording>,
    /// Thruster and sensor noise, if any.
    pub noise: Option<NoiseSetup>,
    /// The designed physical testbed; the model runs on it when its fidelity is [`Fidelity::Physical`].
    pub testbed: Option<crate::testbed::TestbedSetup>,
}

/// Effort and events of a paired run, reported beside its metrics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunStats {
    /// RK4 steps taken per side.
    pub steps: u64,
    /// Control updates of the prototype.
    pub control_updates: u64,
    /// Control updates of the model, at its own period (`[model] period_s`).
    pub control_updates_model: u64,
    /// Thruster-samples clipped at the maximum thrust, prototype.
    pub saturation_hits_prototype: u64,
    /// Thruster-samples clipped at the maximum thrust, model.
    pub saturation_hits_model: u64,
    /// Wall time of the run (s).
    pub wall_time_s: f64,
}

/// Recorded homologous samples of both sides.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// Prototype time t' (s) of each sample.
    pub t_s: Vec<f64>,
    /// Model time t = λ_t·t' (s) of each sample.
    pub model_t_s: Vec<f64>,
    /// Prototype (x, y, φ, x1, x2).
    pub prototype: Vec<[f64; 5]>,
    /// Model (x, y, φ, x1, x2) as it ran, model units.
    pub model: Vec<[f64; 5]>,
}

impl Trajectory {
    /// Room for `n` samples, holding the first: both sides at rest at t = 0.
    pub(crate) fn starting_at_rest(n: u64) -> Self {
        let n = n as usize;
        let mut t = Trajectory {
            t_s: Vec::with_capacity(n),
            model_t_s: Vec::with_capacity(n),
            prototype: Vec::with_capacity(n),
            model: Vec::with_capacity(n),
        };
        t.t_s.push(0.0);
        t.model_t_s.push(0.0);
        t.prototype.push([0.0; 5]);
        t.model.push([0.0; 5]);
        t
    }
}

/// The outcome of a paired run.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// How it ended.
    pub status: Status,
    /// What went wrong, when something did.
    pub message: Option<String>,
    /// Metrics per channel in [`crate::metrics::Channel::ALL`] order (over the samples run).
    pub metrics: [ChannelMetrics; 6],
    /// Effort and events.
    pub stats: RunStats,
    /// Trajectories, when recorded.
    pub trajectory: Option<Trajectory>,
    /// Spectral metrics, when the run has noise.
    pub noise: Option<NoiseMetrics>,
}

impl PairSetup {
    /// The ground model the model side simulates: the physical testbed when the campaign
    /// declares one with `fidelity = "physical"`, else the ideal plant.
    pub fn fidelity(&self) -> Fidelity {
        self.testbed
            .as_ref()
            .map_or(Fidelity::Ideal, |t| t.fidelity)
    }
}

impl PairResult {
    /// A run that could not start.
    pub fn invalid(message: String) -> Self {
        let nan = ChannelMetrics {
            nrmse: f64::NAN,
            max_err: f64::NAN,
            peak_prototype: f64::NAN,
            peak_model: f64::NAN,
        };
        Self {
            status: Status::Invalid,
            message: Some(message),
            metrics: [nan; 6],
            stats: RunStats::default(),
            trajectory: None,
            noise: None,
        }
    }
}

/// λ_c per metric channel (x, y, φ, x1, x2, thrust): the factor a model value is divided by
/// to compare with the prototype.
pub(crate) fn channel_scale(f: &Factors) -> [f64; 6] {
    [
        f.length(),
        f.length(),
        f.angle(),
        f.tm_length(),
        f.tm_length(),
        f.force(),
    ]
}

/// One side's noise sources: one per thruster, and the sensors (x1, x2, φ).
pub(crate) struct SideNoise {
    pub(crate) thrust: Vec<NoiseSource>,
    pub(crate) sensor: [Option<NoiseSource>; 3],
}

/// Both sides' noise sources for one run (prototype, model), each from (campaign seed,
/// noise seed, source id) and scaled by its quantity's λ: thrusts by λ_F, x_i by λ_x1,
/// φ by 1. `fs` is the prototype's noise rate, 1/Ts'.
pub(crate) fn noise_sources(
    n: &NoiseSetup,
    f: &Factors,
    fs: f64,
    thrusters: usize,
) -> Result<(SideNoise, SideNoise), crate::noise::NoiseError> {
    let pair = |spec: &NoiseSpec, filter: &ShapingFilter, lambda_q, source| {
        NoisePair::with_filter(
            spec,
            filter,
            fs,
            NoiseScaling::new(lambda_q, f.time())?,
            &n.streams(),
            source,
        )
    };
    let empty = || SideNoise {
        thrust: Vec::new(),
        sensor: [None, None, None],
    };
    let (mut p, mut m) = (empty(), empty());
    let decl = &n.config.decl;
    if let Some(spec) = &decl.thrust {
        // Every thruster's source has this declaration: one design serves them all.
        let filter = ShapingFilter::design(&spec.shape, fs)?;
        for j in 0..thrusters {
            let np = pair(spec, &filter, f.force(), SourceId::Thrust(j as u16))?;
            p.thrust.push(np.prototype);
            m.thrust.push(np.model);
        }
    }
    for (i, (spec, ch, lambda)) in [
        (&decl.x1, NoiseChannel::X1, f.tm_length()),
        (&decl.x2, NoiseChannel::X2, f.tm_length()),
        (&decl.phi, NoiseChannel::Phi, f.angle()),
    ]
    .into_iter()
    .enumerate()
    {
        if let Some(spec) = spec {
            let filter = ShapingFilter::design(&spec.shape, fs)?;
            let np = pair(spec, &filter, lambda, SourceId::Sensor(ch))?;
            p.sensor[i] = Some(np.prototype);
            m.sensor[i] = Some(np.model);
        }
    }
    Ok((p, m))
}

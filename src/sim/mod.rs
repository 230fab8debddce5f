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

pub mod lanes;
mod trace;

use crate::allocation::{AllocationKernel, Allocator};
use crate::controller::{Controller, PidState, sensor_inverse};
use crate::metrics::{Accumulator, ChannelMetrics, NoiseMetrics, SampleView, noise_metrics};
use crate::noise::{
    Channel as NoiseChannel, NoiseConfig, NoisePair, NoiseScaling, NoiseSource, NoiseSpec, Pairing,
    ShapingFilter, SourceId,
};
use crate::plant::{Input, NX, idx};
use crate::scaling::Factors;
pub use crate::scenario::Recording;
use crate::scenario::{Scenario, Timing};
use std::sync::Arc;
use std::time::{Duration, Instant};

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
}

impl Status {
    /// All statuses, for summaries.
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
    /// The designed physical testbed; the model runs on it when `physical` is set.
    pub testbed: Option<crate::testbed::TestbedSetup>,
}

/// Effort and events of a paired run, reported beside its metrics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunStats {
    /// RK4 steps taken per side.
    pub steps: u64,
    /// Control updates per side (prototype).
    pub control_updates: u64,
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

/// The equations a side integrates: the ideal plant (eqs. 5/7 or 14/16) or the physical
/// testbed's Lagrangian model (eqs. 17-28, exact). An enum rather than a trait object keeps
/// the loop monomorphic.
enum Dynamics {
    Ideal(crate::plant::Plant<f64>),
    Physical(Box<crate::testbed::PhysicalTestbed>),
}

/// A side's loop state.
struct Runner {
    dynamics: Dynamics,
    ctrl: Controller<f64>,
    pid: PidState<f64>,
    alloc: AllocationKernel<f64>,
    timing: Timing,
    h: f64,
    x: [f64; NX],
    thrust: Vec<f64>,
    control_wrench: [f64; 3],
    pulse: [f64; 3],
    clipped: f64,
    /// Columns of A, to add the thrust noise's wrench.
    wrench_cols: Vec<[f64; 3]>,
    /// One source per thruster, or none.
    thrust_noise: Vec<NoiseSource>,
    /// Sensor sources for (x1, x2, φ).
    sensor_noise: [Option<NoiseSource>; 3],
    /// (x, y, φ, x1, x2) at each control instant, when spectra are wanted.
    samples: Vec<[f64; 5]>,
    record_samples: bool,
}

impl Runner {
    fn new(
        side: &SideSetup,
        physical: Option<&crate::testbed::PhysicalTestbed>,
    ) -> Result<Self, String> {
        let s = &side.scenario;
        let timing = s.timing().map_err(|e| e.to_string())?;
        let n_inv = sensor_inverse(&s.plant.test_masses).map_err(|e| e.to_string())?;
        Ok(Self {
            dynamics: match physical {
                None => Dynamics::Ideal(s.plant),
                Some(t) => Dynamics::Physical(Box::new(t.clone())),
            },
            ctrl: Controller::new(&s.gains, s.control_period_s, &n_inv, s.setpoint),
            pid: PidState::new(),
            alloc: AllocationKernel::new(&side.allocator),
            timing,
            h: s.step_s,
            x: [0.0; NX],
            thrust: vec![0.0; side.allocator.thruster_count()],
            control_wrench: [0.0; 3],
            pulse: s.disturbance.wrench,
            clipped: 0.0,
            wrench_cols: (0..side.allocator.thruster_count())
                .map(|j| {
                    [
                        side.allocator.a()[(0, j)],
                        side.allocator.a()[(1, j)],
                        side.allocator.a()[(2, j)],
                    ]
                })
                .collect(),
            thrust_noise: Vec::new(),
            sensor_noise: [None, None, None],
            samples: Vec::new(),
            record_samples: false,
        })
    }

    /// Steps from k to k+1.
    #[inline(always)]
    fn step(&mut self, k: u64) {
        if k % self.timing.steps_per_control == 0 {
            if self.record_samples {
                self.samples.push(self.coords());
            }
            let mut measured = match &self.dynamics {
                Dynamics::Ideal(_) => [self.x[idx::X1], self.x[idx::X2], self.x[idx::PHI]],
                // The monitoring points' displacements x_i = L_i θ_i and the platform's φ.
                Dynamics::Physical(t) => t.measured(&self.x),
            };
            for (m, src) in measured.iter_mut().zip(&mut self.sensor_noise) {
                if let Some(src) = src {
                    *m += src.next_sample();
                }
            }
            let u = self.ctrl.update(&mut self.pid, measured);
            let out = self.alloc.allocate(u, &mut self.thrust);
            self.control_wrench = out.applied;
            self.clipped += out.clipped;
            // Thruster noise perturbs each delivered thrust, held with it until the next
            // instant; its wrench adds to the commanded one through A.
            for ((t, src), col) in self
                .thrust
                .iter_mut()
                .zip(&mut self.thrust_noise)
                .zip(&self.wrench_cols)
            {
                let n = src.next_sample();
                *t += n;
                for (w, c) in self.control_wrench.iter_mut().zip(col) {
                    *w += c * n;
                }
            }
        }
        let on = k >= self.timing.pulse_start_step && k < self.timing.pulse_end_step;
        let mut u = Input::zero();
        for a in 0..3 {
            u.wrench[a] = self.control_wrench[a] + if on { self.pulse[a] } else { 0.0 };
        }
        match &self.dynamics {
            Dynamics::Ideal(p) => p.rk4_step(&mut self.x, &u, self.h),
            Dynamics::Physical(t) => t.rk4_step(&mut self.x, &u, self.h),
        }
    }

    /// (x, y, φ, x1, x2): for the physical testbed, x_i is the monitoring point's
    /// displacement, so metrics compare the same quantities on both models.
    fn coords(&self) -> [f64; 5] {
        match &self.dynamics {
            Dynamics::Ideal(_) => [self.x[0], self.x[1], self.x[2], self.x[3], self.x[4]],
            Dynamics::Physical(t) => {
                let m = t.measured(&self.x);
                [self.x[0], self.x[1], self.x[2], m[0], m[1]]
            }
        }
    }
}

/// Runs the prototype and the model side by side and compares them.
///
/// This is the lane kernel's scalar instantiation ([`lanes`]): the ideal model by its
/// folded RK4 map, the physical testbed by RK4 stage by stage. A run alone and the same
/// run in a SIMD lane therefore agree bit for bit.
pub fn run_pair(setup: &PairSetup) -> PairResult {
    lanes::run_pair_with(setup, crate::discretize::Integrator::Rk4)
}

crate::real::fma_dispatch! {
    /// The stage-by-stage loop: RK4 stages as written, metrics per step. It is the
    /// reference the lane kernel is tested against, for the ideal plant and the physical
    /// testbed.
    ///
    /// Compiled with FMA where the CPU has it, as the scalar path of the kernel is, so
    /// that `mul_add` is an instruction rather than a call; the results are the same
    /// either way.
    pub fn run_pair_staged(setup: &PairSetup) -> PairResult {
        staged(setup)
    }
}

/// [`run_pair_staged`]'s loop, inlined into each instruction-set wrapper.
#[inline(always)]
fn staged(setup: &PairSetup) -> PairResult {
    let started = Instant::now();
    let physical = setup
        .testbed
        .as_ref()
        .filter(|t| t.fidelity == crate::testbed::Fidelity::Physical)
        .map(|t| &t.testbed);
    let (mut p, mut m) = match (
        Runner::new(&setup.prototype, None),
        Runner::new(&setup.model, physical),
    ) {
        (Ok(p), Ok(m)) => (p, m),
        (Err(e), _) => return PairResult::invalid(format!("prototype: {e}")),
        (_, Err(e)) => return PairResult::invalid(format!("model: {e}")),
    };
    if p.timing.steps != m.timing.steps {
        return PairResult::invalid(format!(
            "the model runs {} steps and the prototype {}: the model's duration and step must be \
             λ_t times the prototype's for samples to be homologous",
            m.timing.steps, p.timing.steps
        ));
    }
    let f = &setup.factors;
    if let Some(noise) = &setup.noise
        && let Err(e) = attach_noise(noise, f, &setup.prototype.scenario, &mut p, &mut m)
    {
        return PairResult::invalid(format!("noise: {e}"));
    }
    let mut acc = Accumulator::new([
        f.length(),
        f.length(),
        f.angle(),
        f.tm_length(),
        f.tm_length(),
        f.force(),
    ]);
    let steps = p.timing.steps;
    let mut traj = setup.recording.map(|r| {
        let n = (steps / r.every.max(1) + 2) as usize;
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
    });
    let every = setup.recording.map_or(u64::MAX, |r| r.every.max(1));
    let bound = setup.divergence_bound;
    let model_bound = bound * f.length().max(f.tm_length()).max(1.0);
    let mut status = Status::Ok;
    let mut message = None;
    let mut done = 0;
    for k in 0..steps {
        p.step(k);
        m.step(k);
        let (cp, cm) = (p.coords(), m.coords());
        acc.add_state(&cp, &cm);
        acc.add_thrusts(&p.thrust, &m.thrust);
        done = k + 1;
        if let Some(t) = traj.as_mut()
            && (done % every == 0 || done == steps)
        {
            t.t_s.push(done as f64 * p.h);
            t.model_t_s.push(done as f64 * m.h);
            t.prototype.push(cp);
            t.model.push(cm);
        }
        // Health checks once per prototype control period keep them out of the hot path.
        if done % p.timing.steps_per_control == 0 || done == steps {
            let finite = p.x.iter().chain(&m.x).all(|v| v.is_finite());
            if !finite {
                status = Status::NonFinite;
                message = Some(format!(
                    "non-finite state at prototype time {} s",
                    done as f64 * p.h
                ));
                break;
            }
            let big_p = cp.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let big_m = cm.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            if big_p > bound || big_m > model_bound {
                status = Status::Diverged;
                message = Some(format!(
                    "|state| exceeded the divergence bound {bound} at prototype time {} s",
                    done as f64 * p.h
                ));
                break;
            }
            if let Some(limit) = setup.time_limit
                && started.elapsed() > limit
            {
                status = Status::Timeout;
                message = Some(format!(
                    "exceeded the time limit of {} s",
                    limit.as_secs_f64()
                ));
                break;
            }
        }
    }
    let noise = setup.noise.as_ref().map(|n| {
        let scale = [
            f.length(),
            f.length(),
            f.angle(),
            f.tm_length(),
            f.tm_length(),
        ];
        noise_metrics(
            SampleView::rows(&p.samples),
            SampleView::rows(&m.samples),
            scale,
            1.0 / setup.prototype.scenario.control_period_s,
            &n.config,
        )
    });
    PairResult {
        status,
        message,
        noise,
        metrics: acc.finish(),
        stats: RunStats {
            steps: done,
            control_updates: done.div_ceil(p.timing.steps_per_control),
            saturation_hits_prototype: p.clipped as u64,
            saturation_hits_model: m.clipped as u64,
            wall_time_s: started.elapsed().as_secs_f64(),
        },
        trajectory: traj,
    }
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

/// Attaches one run's noise sources to both runners and turns on the control-instant
/// samples the spectral metrics need.
fn attach_noise(
    n: &NoiseSetup,
    f: &Factors,
    prototype: &Scenario,
    p: &mut Runner,
    m: &mut Runner,
) -> Result<(), crate::noise::NoiseError> {
    let (np, nm) = noise_sources(n, f, 1.0 / prototype.control_period_s, p.thrust.len())?;
    (p.thrust_noise, p.sensor_noise) = (np.thrust, np.sensor);
    (m.thrust_noise, m.sensor_noise) = (nm.thrust, nm.sensor);
    let n_ctrl = p.timing.steps.div_ceil(p.timing.steps_per_control) as usize;
    for r in [p, m] {
        r.record_samples = true;
        r.samples.reserve_exact(n_ctrl);
    }
    Ok(())
}

//! Lanes of paired runs advanced in lock-step through one generic kernel.
//!
//! A lane is one paired run; a lane value ([`Real`]) holds the same quantity of `T::LANES`
//! runs, each with its own parameters (plant, gains, allocator, scale factors), noise
//! streams and status. The kernel (`Group`) is written once over `T`: `T = f64` is the
//! scalar path, and the SIMD types of `real::simd` run 4 (AVX2) or 8 (AVX-512)
//! runs per instruction. Every lane performs the operations of the scalar path in the same
//! order, so lane k's result is bit for bit the result of that run computed alone
//! (`tests/lanes.rs`).
//!
//! Per step k of each side, as in [`super::run_pair`]:
//! 1. at the side's control instants: sample (x1, x2, φ) plus sensor noise, PID (eq. 54),
//!    allocate (eq. 60), add thruster noise; the wrench is held until the next instant;
//! 2. add the disturbance pulse where it is on;
//! 3. advance the plant by the held-input map x ← Φ x + Γ w ([`crate::discretize`]): the
//!    folded RK4 step at the scenario's step, or the exact map over one control period; a
//!    physical testbed (the model side with `testbed.fidelity = "physical"`) instead takes
//!    one RK4 step of its nonlinear equations, stage by stage ([`crate::testbed`]);
//! 4. feed the homologous sample to the per-lane metric sums.
//!
//! Noise: each source draws its lanes from their own streams (one by one for ChaCha8, as one
//! vector for MRG32k3a, see [`crate::noise::stream`]) and shapes them with one filter cascade
//! in lane arithmetic; under homologous pairing the model replays the prototype's draws of
//! the same instant.
//!
//! Branches are taken on timing only (control instants, pulse edges), which all lanes of a
//! group share: [`run_pairs`] groups runs by timing. A lane that turns non-finite, diverges
//! or times out is finished at that instant (its metrics frozen, its status set) and masked
//! for the rest of the group; the other lanes go on.
//!
//! A group whose lanes all run one noise-free prototype that earlier groups ran too reads it
//! from a trace instead of stepping it (the `sim::trace` module), and steps only the models.
//!
//! Dispatch: [`LaneWidth::detect`] picks AVX-512 or AVX2 (with FMA) once by
//! `is_x86_feature_detected!`, and the generic kernel is instantiated inside
//! `#[target_feature]` wrappers, so one binary stays portable; the scalar path is compiled
//! with FMA where the CPU has it. Everything the loop calls is `#[inline(always)]` so that
//! it inherits the wrapper's instruction set. The loop allocates nothing
//! (`tests/alloc_free.rs`).

use super::trace::{self, Plan, PrototypeTrace};
use super::{PairResult, PairSetup, RunStats, Status, Trajectory};
use crate::allocation::{AllocationKernel, Allocator};
use crate::controller::{Controller, PidState, sensor_inverse};
use crate::discretize::{Integrator, NW, StepMap};
use crate::metrics::{ChannelMetrics, SampleView, noise_metrics};
use crate::noise::{
    MrgNormal, NoiseConfig, NoiseGenerator, NoiseSource, Pairing, Stream, standard_normal,
};
use crate::plant::{Input, NX, idx};
use crate::real::Real;
use crate::scenario::{Scenario, Timing};
use crate::testbed::lagrangian::Model;
use crate::testbed::{PhysicalTestbed, Readout};
use rand_chacha::ChaCha8Rng;
use std::rc::Rc;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The widest lane type of this build, and the size of per-lane scratch buffers.
const MAX_LANES: usize = 8;

/// How many runs one instruction advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LaneWidth {
    /// One run at a time in `f64`: the reference path, on any CPU.
    Scalar,
    /// Four runs per AVX register (needs AVX2 and FMA).
    Avx2,
    /// Eight runs per AVX-512 register (needs AVX-512F); also the one with 32 registers.
    Avx512,
}

impl LaneWidth {
    /// The widest width this CPU supports, detected at run time.
    pub fn detect() -> Self {
        [LaneWidth::Avx512, LaneWidth::Avx2]
            .into_iter()
            .find(|w| w.is_available())
            .unwrap_or(LaneWidth::Scalar)
    }

    /// True when this CPU can run the width.
    pub fn is_available(self) -> bool {
        match self {
            LaneWidth::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            LaneWidth::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            LaneWidth::Avx512 => is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Runs per lane value.
    pub fn lanes(self) -> usize {
        match self {
            LaneWidth::Scalar => 1,
            LaneWidth::Avx2 => 4,
            LaneWidth::Avx512 => 8,
        }
    }

    /// Name for reports (`scalar`, `avx2`, `avx512`).
    pub fn as_str(self) -> &'static str {
        match self {
            LaneWidth::Scalar => "scalar",
            LaneWidth::Avx2 => "avx2",
            LaneWidth::Avx512 => "avx512",
        }
    }
}

/// One side of one run, prepared in `f64` outside the loop.
struct SidePrep {
    /// Timing in plant updates: RK4 steps, or control periods for the exact map.
    timing: Timing,
    /// Length of one plant update (s).
    dt_s: f64,
    map: StepMap<f64>,
    ctrl: Controller<f64>,
    allocator: Arc<Allocator>,
    pulse: [f64; 3],
    thrust_noise: Vec<NoiseSource>,
    sensor_noise: [Option<NoiseSource>; 3],
    /// The model side under homologous pairing with the prototype's control instants: its
    /// sources read the prototype's streams, so it replays the prototype's draws instead of
    /// drawing them a second time (the same numbers, half the draws).
    replays_prototype: bool,
    /// The physical testbed this side simulates instead of its ideal plant (the model side
    /// of a run with `testbed.fidelity = "physical"`).
    physical: Option<Box<PhysicalTestbed>>,
}

/// One run prepared in `f64`.
struct Prep {
    /// Boxed: a prepared side is about a kilobyte, and a run's preparation is moved several
    /// times on its way into a group.
    sides: Box<[SidePrep; 2]>,
    /// λ_c per metric channel (x, y, φ, x1, x2, thrust).
    scale: [f64; 6],
    bound: f64,
    model_bound: f64,
    time_limit: Option<Duration>,
    record_every: Option<u64>,
    noise: Option<(Arc<NoiseConfig>, f64)>,
}

impl Prep {
    /// What lanes of one group must share: the branch structure of the loop.
    fn key(&self) -> [u64; 16] {
        let side = |s: &SidePrep, out: &mut [u64]| {
            out[0] = s.timing.steps;
            out[1] = s.timing.steps_per_control;
            out[2] = s.timing.pulse_start_step;
            out[3] = s.timing.pulse_end_step;
            out[4] = s.allocator.thruster_count() as u64;
            out[5] = (s.thrust_noise.len() as u64) << 3
                | s.sensor_noise
                    .iter()
                    .enumerate()
                    .map(|(i, n)| u64::from(n.is_some()) << i)
                    .sum::<u64>();
        };
        let mut k = [0; 16];
        side(&self.sides[0], &mut k[0..6]);
        side(&self.sides[1], &mut k[6..12]);
        // Noise, and which generator: its lanes draw by one method.
        k[12] = self
            .noise
            .as_ref()
            .map_or(0, |(config, _)| match config.decl.generator {
                crate::noise::Generator::Chacha8 => 1,
                crate::noise::Generator::Mrg32k3a => 2,
            });
        // A source's lanes share one filter cascade, so its section count is structure too
        // (the model's filter is the prototype's).
        let p = &self.sides[0];
        k[13] = p
            .thrust_noise
            .iter()
            .map(|n| n.sections() as u64)
            .max()
            .unwrap_or(0);
        k[14] = p.sensor_noise.iter().enumerate().fold(0, |a, (i, n)| {
            a | n.as_ref().map_or(0, |n| n.sections() as u64 + 1) << (16 * i)
        });
        // Lanes of physical testbeds share the loop (stage-by-stage RK4), the force frame
        // and the monitor convention.
        k[15] = self.sides[1].physical.as_ref().map_or(0, |t| {
            1 | (t.force_frame() as u64) << 1 | (t.monitor() as u64) << 3
        });
        k
    }

    /// The bits of everything the prototype side's trajectory depends on, or `None` when it
    /// is not traced (noise, or too long): its timing, step map, controller, allocator,
    /// pulse and divergence bound. Equal keys step to equal bits.
    fn prototype_key(&self) -> Option<Vec<u64>> {
        let p = &self.sides[0];
        let noisy = self.noise.is_some()
            || !p.thrust_noise.is_empty()
            || p.sensor_noise.iter().any(Option::is_some);
        if noisy || p.timing.steps > trace::MAX_TRACE_STEPS {
            return None;
        }
        let t = &p.timing;
        let mut key = vec![
            t.steps,
            t.steps_per_control,
            t.pulse_start_step,
            t.pulse_end_step,
            self.bound.to_bits(),
        ];
        key.extend(p.pulse.map(f64::to_bits));
        p.map.fingerprint(&mut key);
        p.ctrl.fingerprint(&mut key);
        p.allocator.fingerprint(&mut key);
        Some(key)
    }
}

/// Effective timing of a side under `integrator`, or why it cannot run.
fn side_timing(s: &Scenario, integrator: Integrator) -> Result<(Timing, f64), String> {
    let t = s.timing().map_err(|e| e.to_string())?;
    match integrator {
        Integrator::Rk4 => Ok((t, s.step_s)),
        Integrator::Exact => {
            let n = t.steps_per_control;
            let on_instant = |what: &str, step: u64| {
                if step % n == 0 {
                    Ok(step / n)
                } else {
                    Err(format!(
                        "the exact integrator holds the input over whole control periods, but \
                         {what} ({} s) is not a control instant; make it a multiple of the \
                         control period {} s or use integrator \"rk4\"",
                        step as f64 * s.step_s,
                        s.control_period_s
                    ))
                }
            };
            Ok((
                Timing {
                    steps: on_instant("the duration", t.steps)?,
                    steps_per_control: 1,
                    pulse_start_step: on_instant("the disturbance start", t.pulse_start_step)?,
                    pulse_end_step: on_instant("the disturbance end", t.pulse_end_step)?,
                },
                s.control_period_s,
            ))
        }
    }
}

fn prepare_side(side: &super::SideSetup, integrator: Integrator) -> Result<SidePrep, String> {
    let s = &side.scenario;
    let (timing, dt_s) = side_timing(s, integrator)?;
    let n_inv = sensor_inverse(&s.plant.test_masses).map_err(|e| e.to_string())?;
    let h_s = match integrator {
        Integrator::Rk4 => s.step_s,
        Integrator::Exact => s.control_period_s,
    };
    let map = StepMap::of(integrator, &s.plant, h_s)
        .ok_or("the plant's step map couples coordinate pairs; it is not the ideal plant")?;
    Ok(SidePrep {
        timing,
        dt_s,
        map,
        ctrl: Controller::new(&s.gains, s.control_period_s, &n_inv, s.setpoint),
        allocator: side.allocator.clone(),
        pulse: s.disturbance.wrench,
        thrust_noise: Vec::new(),
        sensor_noise: [None, None, None],
        replays_prototype: false,
        physical: None,
    })
}

/// Prepares one run, or the result that says why it cannot start (as [`super::run_pair`]).
fn prepare(setup: &PairSetup, integrator: Integrator) -> Result<Prep, Box<PairResult>> {
    let physical = setup
        .testbed
        .as_ref()
        .filter(|t| t.fidelity == crate::testbed::Fidelity::Physical)
        .map(|t| &t.testbed);
    // The physical testbed is nonlinear and has no step map: it runs RK4 stage by stage
    // whatever the integrator, and its prototype with it so that the samples stay
    // homologous.
    let integrator = if physical.is_some() {
        Integrator::Rk4
    } else {
        integrator
    };
    let (mut p, mut m) = match (
        prepare_side(&setup.prototype, integrator),
        prepare_side(&setup.model, integrator),
    ) {
        (Ok(p), Ok(m)) => (p, m),
        (Err(e), _) => return Err(Box::new(PairResult::invalid(format!("prototype: {e}")))),
        (_, Err(e)) => return Err(Box::new(PairResult::invalid(format!("model: {e}")))),
    };
    if p.timing.steps != m.timing.steps {
        return Err(Box::new(PairResult::invalid(format!(
            "the model runs {} steps and the prototype {}: the model's duration and step must be \
             λ_t times the prototype's for samples to be homologous",
            m.timing.steps, p.timing.steps
        ))));
    }
    m.physical = physical.map(|t| Box::new(t.clone()));
    let f = &setup.factors;
    let fs = 1.0 / setup.prototype.scenario.control_period_s;
    if let Some(n) = &setup.noise {
        attach_noise(n, f, fs, &mut p, &mut m)
            .map_err(|e| Box::new(PairResult::invalid(format!("noise: {e}"))))?;
    }
    Ok(Prep {
        sides: Box::new([p, m]),
        scale: [
            f.length(),
            f.length(),
            f.angle(),
            f.tm_length(),
            f.tm_length(),
            f.force(),
        ],
        bound: setup.divergence_bound,
        model_bound: setup.divergence_bound * f.length().max(f.tm_length()).max(1.0),
        time_limit: setup.time_limit,
        record_every: setup.recording.map(|r| r.every.max(1)),
        noise: setup.noise.as_ref().map(|n| (n.config.clone(), fs)),
    })
}

/// Both sides' noise sources ([`super::noise_sources`]), attached to the lane preparations.
fn attach_noise(
    n: &super::NoiseSetup,
    f: &crate::scaling::Factors,
    fs: f64,
    p: &mut SidePrep,
    m: &mut SidePrep,
) -> Result<(), crate::noise::NoiseError> {
    let (np, nm) = super::noise_sources(n, f, fs, p.allocator.thruster_count())?;
    (p.thrust_noise, p.sensor_noise) = (np.thrust, np.sensor);
    (m.thrust_noise, m.sensor_noise) = (nm.thrust, nm.sensor);
    m.replays_prototype = n.pairing == Pairing::Homologous
        && p.timing.steps_per_control == m.timing.steps_per_control;
    Ok(())
}

/// One noise source across the lanes: each lane's own stream and one shaping cascade in
/// lane arithmetic.
///
/// A control instant first draws every source ([`LaneSource::draw`]) and then shapes them
/// ([`LaneSource::shape`]): ChaCha8 lanes are drawn one by one, stored and loaded as one
/// vector, and loading them right after the stores would stall on store forwarding.
///
/// When every lane replays the prototype (homologous pairing), the model's source would
/// filter the prototype's numbers from rest through the prototype's filter: its cascade
/// outputs are the prototype's, bit for bit, and only its gain differs. It then neither
/// draws nor filters, and scales the prototype's cascade output.
struct LaneSource<T: Real> {
    draws: LaneDraws<T>,
    generator: NoiseGenerator<T>,
    /// This control instant's N(0, 1) draws, per lane; the model side may replay them.
    white: [f64; MAX_LANES],
    /// This control instant's cascade output (before the gain), for a replaying model.
    cascaded: T,
    /// Every lane replays the prototype's source.
    all_replay: bool,
}

/// Where a [`LaneSource`]'s draws come from.
enum LaneDraws<T: Real> {
    /// Per lane: its ChaCha8 stream (scalar ziggurat draws), or `None` when the lane
    /// replays the prototype's draws ([`SidePrep::replays_prototype`]).
    Chacha8(Vec<Option<ChaCha8Rng>>),
    /// Every lane's MRG32k3a stream, drawn as one vector. A replaying lane's stream is the
    /// prototype's (homologous pairing), so drawing it gives the prototype's values; when
    /// every lane replays, nothing is drawn (see [`LaneSource`]).
    Mrg32k3a(MrgNormal<T>),
}

impl<T: Real> LaneSource<T> {
    /// Gathers one source of `T::LANES` runs, which all use one generator.
    fn from_lanes(sources: Vec<NoiseSource>, replays: &[bool]) -> Self {
        let (streams, generators): (Vec<_>, Vec<_>) =
            sources.into_iter().map(NoiseSource::into_parts).unzip();
        let draws = match &streams[0] {
            Stream::Chacha8(_) => LaneDraws::Chacha8(
                streams
                    .into_iter()
                    .zip(replays)
                    .map(|(stream, &replay)| match stream {
                        Stream::Chacha8(rng) => (!replay).then_some(rng),
                        Stream::Mrg32k3a(_) => unreachable!("lanes of a group share a generator"),
                    })
                    .collect(),
            ),
            Stream::Mrg32k3a(_) => {
                let normals: Vec<MrgNormal<f64>> = streams
                    .into_iter()
                    .map(|stream| match stream {
                        Stream::Mrg32k3a(n) => n,
                        Stream::Chacha8(_) => unreachable!("lanes of a group share a generator"),
                    })
                    .collect();
                LaneDraws::Mrg32k3a(MrgNormal::from_lanes(&normals))
            }
        };
        Self {
            draws,
            generator: NoiseGenerator::from_lanes(&generators),
            white: [0.0; MAX_LANES],
            cascaded: T::zero(),
            all_replay: replays.iter().all(|&r| r),
        }
    }

    /// Draws this instant's N(0, 1) values: lane `l` from its stream, or lane `l` of
    /// `replay` (the prototype's draws of the same source and instant). A source whose
    /// every lane replays draws nothing: [`LaneSource::shape`] takes the prototype's
    /// cascade output instead.
    #[inline(always)]
    fn draw(&mut self, replay: Option<&[f64; MAX_LANES]>) {
        if self.all_replay && replay.is_some() {
            return;
        }
        match &mut self.draws {
            LaneDraws::Chacha8(streams) => {
                for (l, (w, stream)) in self.white.iter_mut().zip(streams).enumerate() {
                    *w = match stream {
                        Some(rng) => standard_normal(rng),
                        None => replay.expect("a replaying lane is given the prototype's draws")[l],
                    };
                }
            }
            LaneDraws::Mrg32k3a(normals) => normals.sample().write_lanes(&mut self.white),
        }
    }

    /// The shaped sample of the last draw, in the source's units: `replay` is the
    /// prototype's source of this instant, already shaped.
    #[inline(always)]
    fn shape(&mut self, replay: Option<&LaneSource<T>>) -> T {
        self.cascaded = match replay {
            Some(p) if self.all_replay => p.cascaded,
            _ => self.generator.cascade(T::read_lanes(&self.white)),
        };
        self.generator.gain() * self.cascaded
    }
}

/// One side of a group in the loop.
struct Side<T: Real> {
    timing: Timing,
    map: StepMap<T>,
    ctrl: Controller<T>,
    pid: PidState<T>,
    alloc: AllocationKernel<T>,
    x: [T; NX],
    thrust: Vec<T>,
    control_wrench: [T; 3],
    pulse: [T; 3],
    clipped: T,
    /// Steps until the next control instant (0: this step is one).
    to_control: u64,
    /// The input term Γ w of the held step map, recomputed only when w changes.
    input_term: [T; NX],
    /// The held wrench w (control plus disturbance), for the physical testbed.
    wrench: [T; NW],
    /// Columns of A per thruster, to add the thrust noise's wrench.
    wrench_cols: Vec<[T; 3]>,
    /// One per thruster, or empty.
    thrust_noise: Vec<LaneSource<T>>,
    /// (x1, x2, φ); `None` where the channel has no noise.
    sensor_noise: [Option<LaneSource<T>>; 3],
    /// (x, y, φ, x1, x2) at each control instant, when spectra are wanted:
    /// `[instant][coordinate][lane]`, `n_ctrl × 5 × LANES` values from [`Recordings`].
    samples: Vec<f64>,
    /// Instants recorded in `samples`.
    recorded: usize,
    /// Per lane, the instants recorded while it was active: a lane's series is the first
    /// `lane_samples[l]` instants (a masked lane stays masked).
    lane_samples: [usize; MAX_LANES],
    /// The physical testbed of each lane, in place of the step map.
    physical: Option<PhysicalLanes<T>>,
}

/// A lane of physical testbeds: the equations of motion, the monitoring points and the
/// RK4 step length.
struct PhysicalLanes<T: Real> {
    model: Model<T>,
    readout: Readout<T>,
    h: T,
}

impl<T: Real> Side<T> {
    fn new(preps: &mut [Prep], s: usize) -> Self {
        let lanes = T::LANES;
        let n_thr = preps[0].sides[s].allocator.thruster_count();
        let mut thrust_noise: Vec<Vec<NoiseSource>> = (0..n_thr).map(|_| Vec::new()).collect();
        let mut sensor_noise: [Vec<NoiseSource>; 3] = Default::default();
        let replays: Vec<bool> = (0..lanes)
            .map(|l| preps[l].sides[s].replays_prototype)
            .collect();
        for prep in preps.iter_mut().take(lanes) {
            let side = &mut prep.sides[s];
            for (j, src) in side.thrust_noise.drain(..).enumerate() {
                thrust_noise[j].push(src);
            }
            for (i, src) in side.sensor_noise.iter_mut().enumerate() {
                if let Some(src) = src.take() {
                    sensor_noise[i].push(src);
                }
            }
        }
        let sp = |l: usize| &preps[l].sides[s];
        let allocators: Vec<&Allocator> = (0..lanes).map(|l| &*sp(l).allocator).collect();
        let maps: Vec<StepMap<f64>> = (0..lanes).map(|l| sp(l).map).collect();
        let ctrls: Vec<Controller<f64>> = (0..lanes).map(|l| sp(l).ctrl).collect();
        let wrench_cols = (0..n_thr)
            .map(|j| core::array::from_fn(|a| T::from_fn(|l| sp(l).allocator.a()[(a, j)])))
            .collect();
        let pulse = core::array::from_fn(|a| T::from_fn(|l| sp(l).pulse[a]));
        let timing = sp(0).timing;
        let physical = sp(0).physical.is_some().then(|| {
            let testbeds: Vec<&PhysicalTestbed> = (0..lanes)
                .map(|l| {
                    &**sp(l)
                        .physical
                        .as_ref()
                        .expect("the key groups physical runs")
                })
                .collect();
            PhysicalLanes {
                model: Model::gather(&testbeds).expect("the key groups force frames"),
                readout: Readout::try_gather(&testbeds).expect("the key groups monitors"),
                h: T::from_fn(|l| sp(l).dt_s),
            }
        });
        let with_spectra = preps[0].noise.is_some();
        let n_ctrl = timing.steps.div_ceil(timing.steps_per_control) as usize;
        thrust_noise.retain(|v| !v.is_empty());
        let thrust_noise = thrust_noise
            .into_iter()
            .map(|v| LaneSource::from_lanes(v, &replays))
            .collect();
        let sensor_noise =
            sensor_noise.map(|v| (!v.is_empty()).then(|| LaneSource::from_lanes(v, &replays)));
        Self {
            timing,
            map: StepMap::from_lanes(&maps),
            ctrl: Controller::from_lanes(&ctrls),
            pid: PidState::new(),
            alloc: AllocationKernel::from_lanes(&allocators),
            x: [T::zero(); NX],
            thrust: vec![T::zero(); n_thr],
            control_wrench: [T::zero(); 3],
            pulse,
            clipped: T::zero(),
            to_control: 0,
            input_term: [T::zero(); NX],
            wrench: [T::zero(); NW],
            wrench_cols,
            thrust_noise,
            sensor_noise,
            samples: if with_spectra {
                Recordings::take(n_ctrl * 5 * lanes)
            } else {
                Vec::new()
            },
            recorded: 0,
            lane_samples: [0; MAX_LANES],
            physical,
        }
    }

    /// The recording as `[lane][coordinate][instant]` series of `stride` instants each (the
    /// first `self.recorded` filled) in `out`, which holds `T::LANES · 5 · stride` values.
    fn columns_into(&self, stride: usize, out: &mut [f64]) {
        let lanes = T::LANES;
        for (k, row) in self
            .samples
            .chunks_exact(5 * lanes)
            .take(self.recorded)
            .enumerate()
        {
            for (c, values) in row.chunks_exact(lanes).enumerate() {
                for (l, v) in values.iter().enumerate() {
                    out[(l * 5 + c) * stride + k] = *v;
                }
            }
        }
    }

    /// (x, y, φ, x1, x2), the compared quantities: for the physical testbed x_i is the
    /// monitoring point's displacement (not θ_i), so both models compare alike.
    #[inline(always)]
    fn coords(&self) -> [T; 5] {
        if self.physical.is_some() {
            self.coords_as::<true>()
        } else {
            self.coords_as::<false>()
        }
    }

    /// [`Side::coords`] for a side known to be physical (`PHYS`) or ideal.
    #[inline(always)]
    fn coords_as<const PHYS: bool>(&self) -> [T; 5] {
        let mut c = [self.x[0], self.x[1], self.x[2], self.x[3], self.x[4]];
        if PHYS && let Some(ph) = &self.physical {
            let [x1, x2] = ph.readout.read(&self.x);
            (c[3], c[4]) = (x1, x2);
        }
        c
    }

    /// Lane values of (x, y, φ, x1, x2), `[coordinate][lane]`.
    #[inline(always)]
    fn coords_lanes(&self) -> [[f64; MAX_LANES]; 5] {
        let mut out = [[0.0; MAX_LANES]; 5];
        for (v, o) in self.coords().iter().zip(out.iter_mut()) {
            v.write_lanes(o);
        }
        out
    }

    /// Steps from k to k+1 (plant updates, see [`SidePrep::timing`]). `replay` is the
    /// prototype side, whose draws of this instant replaying lanes reuse. `PHYS` says
    /// whether this side is the physical testbed, so that each loop is compiled with only
    /// its own dynamics.
    #[inline(always)]
    fn step<const PHYS: bool>(
        &mut self,
        k: u64,
        active: &[bool; MAX_LANES],
        spectra: bool,
        replay: Option<&Side<T>>,
    ) {
        let control = self.to_control == 0;
        if control {
            self.to_control = self.timing.steps_per_control;
            if spectra {
                // One vector store per coordinate; the buffer holds every control instant.
                let row = 5 * T::LANES;
                let at = self.recorded * row;
                let c = self.coords();
                if let Some(out) = self.samples.get_mut(at..at + row) {
                    for (v, o) in c.iter().zip(out.chunks_exact_mut(T::LANES)) {
                        v.write_lanes(o);
                    }
                    self.recorded += 1;
                    for (n, &a) in self.lane_samples.iter_mut().zip(active) {
                        *n += usize::from(a);
                    }
                }
            }
            // Every draw of the instant first, then the shaping (see [`LaneSource`]).
            for (i, src) in self.sensor_noise.iter_mut().enumerate() {
                if let Some(src) = src {
                    src.draw(
                        replay
                            .and_then(|p| p.sensor_noise[i].as_ref())
                            .map(|p| &p.white),
                    );
                }
            }
            for (j, src) in self.thrust_noise.iter_mut().enumerate() {
                src.draw(replay.map(|p| &p.thrust_noise[j].white));
            }
            let c = self.coords_as::<PHYS>();
            let mut measured = [c[idx::X1], c[idx::X2], c[idx::PHI]];
            for (i, (m, src)) in measured.iter_mut().zip(&mut self.sensor_noise).enumerate() {
                if let Some(src) = src {
                    *m += src.shape(replay.and_then(|p| p.sensor_noise[i].as_ref()));
                }
            }
            let u = self.ctrl.update(&mut self.pid, measured);
            let out = self.alloc.allocate(u, &mut self.thrust);
            self.control_wrench = out.applied;
            self.clipped += out.clipped;
            // Thruster noise perturbs each delivered thrust, held with it until the next
            // instant; its wrench adds to the commanded one through A.
            for (j, ((t, src), col)) in self
                .thrust
                .iter_mut()
                .zip(&mut self.thrust_noise)
                .zip(&self.wrench_cols)
                .enumerate()
            {
                let n = src.shape(replay.map(|p| &p.thrust_noise[j]));
                *t += n;
                for (w, c) in self.control_wrench.iter_mut().zip(col) {
                    *w += *c * n;
                }
            }
        }
        self.to_control -= 1;
        // The input is held between control instants and pulse edges, and so is Γ w.
        if control || k == self.timing.pulse_start_step || k == self.timing.pulse_end_step {
            let on = k >= self.timing.pulse_start_step && k < self.timing.pulse_end_step;
            let mut w = [T::zero(); NW];
            for ((w, c), p) in w.iter_mut().zip(&self.control_wrench).zip(&self.pulse) {
                *w = *c + if on { *p } else { T::zero() };
            }
            if PHYS {
                self.wrench = w;
            } else if self.timing.steps_per_control == 1 {
                // Every step is a control instant (the exact map): nothing is held.
                self.map.apply(&mut self.x, &w);
                return;
            } else {
                self.input_term = self.map.input_term(&w);
            }
        }
        if PHYS && let Some(ph) = &self.physical {
            let u = Input {
                wrench: self.wrench,
                tm_force_n: [T::zero(); 2],
            };
            ph.model.rk4_step(&mut self.x, &u, ph.h);
        } else {
            self.map.apply_held(&mut self.x, &self.input_term);
        }
    }
}

/// Streaming sums of one metric channel, per lane: the quantities of
/// [`crate::metrics::Accumulator`]. The running maxima use [`Real::max_acc`], equal to
/// `f64::max` for accumulators that start at 0.
#[derive(Clone, Copy)]
struct LaneSums<T> {
    sum_sq_err: T,
    max_abs_err: T,
    max_abs_proto: T,
    max_abs_model: T,
}

impl<T: Real> LaneSums<T> {
    #[inline(always)]
    fn add(&mut self, proto: T, model: T, inv_scale: T) {
        self.add_traced(proto, model, inv_scale);
        self.max_abs_proto = self.max_abs_proto.max_acc(proto.abs());
    }

    /// [`LaneSums::add`] without the prototype's peak, which a traced prototype's trace
    /// holds already ([`PrototypeTrace::peaks_after`]).
    #[inline(always)]
    fn add_traced(&mut self, proto: T, model: T, inv_scale: T) {
        let e = model.mul_add(inv_scale, -proto);
        self.sum_sq_err = e.mul_add(e, self.sum_sq_err);
        self.max_abs_err = self.max_abs_err.max_acc(e.abs());
        self.max_abs_model = self.max_abs_model.max_acc(model.abs());
    }

    /// A sample held for `count` steps: the same as `count` calls of [`LaneSums::add`] in
    /// exact arithmetic (the maxima are idempotent, the squares add up to count·e²), with
    /// two roundings (count·e, then the fused add) instead of `count` roundings of the sum.
    #[inline(always)]
    fn add_held(&mut self, proto: T, model: T, inv_scale: T, count: T) {
        let e = model.mul_add(inv_scale, -proto);
        self.sum_sq_err = (count * e).mul_add(e, self.sum_sq_err);
        self.max_abs_err = self.max_abs_err.max_acc(e.abs());
        self.max_abs_proto = self.max_abs_proto.max_acc(proto.abs());
        self.max_abs_model = self.max_abs_model.max_acc(model.abs());
    }

    /// [`LaneSums::add_held`] for values known to be ≥ 0 (or −0): |p| = p and |m| = m, so
    /// the maxima skip the absolute values and get the same bits (an accumulator starts
    /// at +0 and max(−0, +0) keeps +0). A count of 1 is [`LaneSums::add`] exactly, so the
    /// count's product is skipped then.
    #[inline(always)]
    fn add_held_nonneg(&mut self, proto: T, model: T, inv_scale: T, count: T, once: bool) {
        self.add_held_nonneg_traced(proto, model, inv_scale, count, once);
        self.max_abs_proto = self.max_abs_proto.max_acc(proto);
    }

    /// [`LaneSums::add_held_nonneg`] without the prototype's peak (see
    /// [`LaneSums::add_traced`]).
    #[inline(always)]
    fn add_held_nonneg_traced(&mut self, proto: T, model: T, inv_scale: T, count: T, once: bool) {
        let e = model.mul_add(inv_scale, -proto);
        let ce = if once { e } else { count * e };
        self.sum_sq_err = ce.mul_add(e, self.sum_sq_err);
        self.max_abs_err = self.max_abs_err.max_acc(e.abs());
        self.max_abs_model = self.max_abs_model.max_acc(model);
    }

    ///
    /// The scaled peak max |m·s| is max |m| times s: rounding is monotone, so for s > 0 the
    /// largest rounded product is the rounded product of the largest |m|, to the bit, and
    /// the loop need not track it.
    ///
    /// `proto_peak` is the prototype's peak when a trace holds it instead of these sums.
    fn finish(&self, l: usize, n: u64, inv_scale: f64, proto_peak: Option<f64>) -> ChannelMetrics {
        let max_abs_model = self.max_abs_model.lane(l);
        ChannelMetrics::from_sums(
            [
                self.sum_sq_err.lane(l),
                self.max_abs_err.lane(l),
                proto_peak.unwrap_or_else(|| self.max_abs_proto.lane(l)),
                max_abs_model,
                max_abs_model * inv_scale,
            ],
            n,
        )
    }
}

/// How a lane ended, captured the moment it did.
struct Ended {
    status: Status,
    message: Option<String>,
    done: u64,
    metrics: [ChannelMetrics; 6],
    clipped: [f64; 2],
    wall_time_s: f64,
}

/// `T::LANES` runs in lock-step: the kernel.
pub(crate) struct Group<T: Real> {
    sides: [Side<T>; 2],
    sums: [LaneSums<T>; 6],
    inv_scale: [T; 6],
    /// State samples added so far (the same for every active lane).
    n: u64,
    /// Thrust samples added so far: steps × thrusters, pooled.
    n_thrust: u64,
    bound_v: T,
    model_bound_v: T,
    active: [bool; MAX_LANES],
    ended: Vec<Option<Ended>>,
    traj: Vec<Option<Trajectory>>,
    record_every: Vec<u64>,
    bound: [f64; MAX_LANES],
    model_bound: [f64; MAX_LANES],
    time_limit: Vec<Option<Duration>>,
    noise: Vec<Option<(Arc<NoiseConfig>, f64)>>,
    scale: Vec<[f64; 6]>,
    dt_s: Vec<[f64; 2]>,
    started: Instant,
    /// The prototype every lane runs, read instead of stepped (see [`super::trace`]).
    trace: Option<Rc<PrototypeTrace>>,
}

impl<T: Real> Group<T> {
    /// Gathers `preps` (exactly `T::LANES`, sharing [`Prep::key`]) into lane values.
    #[inline(always)]
    fn new(mut preps: Vec<Prep>) -> Self {
        let lanes = T::LANES;
        assert_eq!(preps.len(), lanes, "one run per lane");
        let sides = [Side::new(&mut preps, 0), Side::new(&mut preps, 1)];
        let zero = LaneSums {
            sum_sq_err: T::zero(),
            max_abs_err: T::zero(),
            max_abs_proto: T::zero(),
            max_abs_model: T::zero(),
        };
        let steps = sides[0].timing.steps;
        let traj = preps
            .iter()
            .map(|p| {
                p.record_every.map(|every| {
                    let n = (steps / every + 2) as usize;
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
                })
            })
            .collect();
        let mut bound = [0.0; MAX_LANES];
        let mut model_bound = [0.0; MAX_LANES];
        for (l, p) in preps.iter().enumerate() {
            bound[l] = p.bound;
            model_bound[l] = p.model_bound;
        }
        let mut active = [false; MAX_LANES];
        active[..lanes].fill(true);
        Self {
            sides,
            sums: [zero; 6],
            inv_scale: core::array::from_fn(|c| T::from_fn(|l| 1.0 / preps[l].scale[c])),
            n: 0,
            n_thrust: 0,
            bound_v: T::from_fn(|l| bound[l]),
            model_bound_v: T::from_fn(|l| model_bound[l]),
            active,
            ended: (0..lanes).map(|_| None).collect(),
            traj,
            record_every: preps
                .iter()
                .map(|p| p.record_every.unwrap_or(u64::MAX))
                .collect(),
            bound,
            model_bound,
            time_limit: preps.iter().map(|p| p.time_limit).collect(),
            noise: preps.iter_mut().map(|p| p.noise.take()).collect(),
            scale: preps.iter().map(|p| p.scale).collect(),
            dt_s: preps
                .iter()
                .map(|p| [p.sides[0].dt_s, p.sides[1].dt_s])
                .collect(),
            started: Instant::now(),
            trace: None,
        }
    }

    /// The stepping loop: every plant update of both sides, metrics after each. Allocates
    /// nothing. `plan` says whether the prototype side is stepped, stepped and recorded,
    /// or read from a trace.
    #[inline(always)]
    fn run(&mut self, plan: &mut Plan) {
        let phys = self.sides[1].physical.is_some();
        match plan {
            Plan::Replay(t) => {
                self.trace = Some(t.clone());
                if phys {
                    self.run_as::<true, true>(None)
                } else {
                    self.run_as::<false, true>(None)
                }
            }
            Plan::Record(_, t) if phys => self.run_as::<true, false>(Some(t)),
            Plan::Record(_, t) => self.run_as::<false, false>(Some(t)),
            Plan::Step if phys => self.run_as::<true, false>(None),
            Plan::Step => self.run_as::<false, false>(None),
        }
    }

    /// [`Group::run`] with the model side's dynamics fixed at compile time, and with the
    /// prototype read from `self.trace` (`TRACED`) or stepped, and then recorded from lane 0
    /// into `recording` when given.
    #[inline(always)]
    fn run_as<const PHYS: bool, const TRACED: bool>(
        &mut self,
        mut recording: Option<&mut PrototypeTrace>,
    ) {
        let trace = self.trace.clone().filter(|_| TRACED);
        let steps = self.sides[0].timing.steps;
        let spc = self.sides[0].timing.steps_per_control;
        let spectra = self.noise[0].is_some();
        let traj_recording = self.traj.iter().any(Option::is_some);
        let spc_m = self.sides[1].timing.steps_per_control;
        let n_thr = self.sides[0].thrust.len().min(self.sides[1].thrust.len()) as u64;
        let min_limit = self.time_limit.iter().flatten().min().copied();
        // Eq. (60) makes every thrust ≥ 0; only thruster noise makes one negative.
        let thrust_nonneg = self.sides.iter().all(|s| s.thrust_noise.is_empty());
        debug_assert!(!TRACED || thrust_nonneg, "a traced prototype is noise-free");
        // The next step at which either side's thrusts change (a control instant).
        let mut next_change = 0;
        // Steps left until the next health check (one per prototype control period).
        let mut to_check = spc;
        for k in 0..steps {
            let active = self.active;
            let [p, m] = &mut self.sides;
            if TRACED {
                m.step::<PHYS>(k, &active, spectra, None);
            } else {
                p.step::<false>(k, &active, spectra, None);
                m.step::<PHYS>(k, &active, spectra, Some(p));
            }
            let [p, m] = &self.sides;
            let cp = match &trace {
                // Written out: a lane operation inside `map`'s closure would be an outlined call.
                Some(t) if TRACED => {
                    let c = t.coords(k);
                    [
                        T::splat(c[0]),
                        T::splat(c[1]),
                        T::splat(c[2]),
                        T::splat(c[3]),
                        T::splat(c[4]),
                    ]
                }
                _ => p.coords_as::<false>(),
            };
            let cm = m.coords_as::<PHYS>();
            for c in 0..5 {
                if TRACED {
                    self.sums[c].add_traced(cp[c], cm[c], self.inv_scale[c]);
                } else {
                    self.sums[c].add(cp[c], cm[c], self.inv_scale[c]);
                }
            }
            self.n += 1;
            // Thrusts are held between control instants, so each held sample is added once
            // with the number of steps it stays (metrics over every step, in one go).
            if k == next_change {
                next_change = (k / spc + 1) * spc;
                next_change = next_change.min((k / spc_m + 1) * spc_m).min(steps);
                let held = next_change - k;
                let count = T::splat(held as f64);
                if let Some(t) = trace.as_ref().filter(|_| TRACED) {
                    for (tp, tm) in t.thrust_n(k).iter().zip(&m.thrust) {
                        let tp = T::splat(*tp);
                        let once = held == 1;
                        self.sums[5].add_held_nonneg_traced(
                            tp,
                            *tm,
                            self.inv_scale[5],
                            count,
                            once,
                        );
                    }
                } else if thrust_nonneg {
                    for (tp, tm) in p.thrust.iter().zip(&m.thrust) {
                        self.sums[5].add_held_nonneg(*tp, *tm, self.inv_scale[5], count, held == 1);
                    }
                } else {
                    for (tp, tm) in p.thrust.iter().zip(&m.thrust) {
                        self.sums[5].add_held(*tp, *tm, self.inv_scale[5], count);
                    }
                }
                self.n_thrust += held * n_thr;
            }
            if let Some(r) = recording.as_deref_mut() {
                r.push(k, &cp, &p.thrust, p.clipped);
            }
            let done = k + 1;
            if traj_recording {
                self.record(done, steps, &cp);
            }
            // Health checks once per prototype control period keep them out of the hot path;
            // the lane-wise screen goes to the per-lane check only when a lane may fail.
            to_check -= 1;
            if to_check == 0 || done == steps {
                to_check = spc;
                if let Some(r) = recording.as_deref_mut()
                    && !self.prototype_lane0_healthy()
                {
                    r.mark_unhealthy();
                }
                let timed_out = min_limit.is_some_and(|l| self.started.elapsed() > l);
                if (timed_out || self.suspicious::<TRACED>()) && self.check(done, timed_out) {
                    break;
                }
            }
        }
        for l in 0..T::LANES {
            if self.active[l] {
                self.end(l, Status::Ok, None, steps);
            }
        }
    }

    /// False when no lane can fail [`Group::check`]: every state finite and within its
    /// bound. Conservative: a lane already masked keeps it true, which only costs time.
    /// A `TRACED` prototype passed every check when it was recorded, so only the model
    /// side is screened then.
    #[inline(always)]
    fn suspicious<const TRACED: bool>(&self) -> bool {
        let zero = T::zero();
        let inf = T::splat(f64::INFINITY);
        // Σ |x| is finite when every state is finite (an overflow only makes the screen
        // more cautious), and (Σ |x|)·0 is then 0, NaN otherwise. Four partial sums keep
        // the chain of dependent additions short: with the exact map this runs every step.
        let first = usize::from(TRACED);
        let mut parts = [zero; 4];
        for side in &self.sides[first..] {
            for (i, v) in side.x.iter().enumerate() {
                parts[i % 4] += v.abs();
            }
        }
        let fin = ((parts[0] + parts[1]) + (parts[2] + parts[3])) * zero;
        // Plain loops, not closures: a closure is compiled without the kernel's instruction
        // set, and every lane operation in it would be an outlined call.
        let mut big = [zero; 2];
        for (b, side) in big[first..].iter_mut().zip(&self.sides[first..]) {
            for v in side.coords() {
                *b = b.max_acc(v.abs());
            }
        }
        let bad = big[0].select_gt(self.bound_v, inf, fin)
            + big[1].select_gt(self.model_bound_v, inf, zero);
        !bad.all_finite()
    }

    /// Lane 0's prototype is finite and within its bound: the prototype part of
    /// [`Group::check`], for a recording of it.
    fn prototype_lane0_healthy(&self) -> bool {
        let p = &self.sides[0];
        let finite = p.x.iter().all(|v| v.lane(0).is_finite());
        let big = p
            .coords()
            .iter()
            .fold(0.0_f64, |a, v| a.max(v.lane(0).abs()));
        finite && big <= self.bound[0]
    }

    /// Appends the trajectory sample after `done` updates to each recording lane; `proto`
    /// is the prototype's (x, y, φ, x1, x2), stepped or traced.
    fn record(&mut self, done: u64, steps: u64, proto: &[T; 5]) {
        let mut cp = [[0.0; MAX_LANES]; 5];
        for (v, o) in proto.iter().zip(cp.iter_mut()) {
            v.write_lanes(o);
        }
        let cm = self.sides[1].coords_lanes();
        for (l, t) in self.traj.iter_mut().enumerate() {
            if let Some(t) = t
                && self.active[l]
                && (done % self.record_every[l] == 0 || done == steps)
            {
                t.t_s.push(done as f64 * self.dt_s[l][0]);
                t.model_t_s.push(done as f64 * self.dt_s[l][1]);
                t.prototype.push(core::array::from_fn(|c| cp[c][l]));
                t.model.push(core::array::from_fn(|c| cm[c][l]));
            }
        }
    }

    /// Finishes every lane that failed a check; true when no lane is left.
    fn check(&mut self, done: u64, timed_out: bool) -> bool {
        // A traced prototype is not stepped (its state stays at rest) and passed every check.
        let first = usize::from(self.trace.is_some());
        let mut xs = [[[0.0; MAX_LANES]; NX]; 2];
        for (s, side) in self.sides.iter().enumerate().skip(first) {
            for (j, v) in side.x.iter().enumerate() {
                v.write_lanes(&mut xs[s][j]);
            }
        }
        // The bound applies to the compared quantities, as in `run_pair_staged`.
        let cs = [self.sides[0].coords_lanes(), self.sides[1].coords_lanes()];
        let elapsed = timed_out.then(|| self.started.elapsed());
        for l in 0..T::LANES {
            if !self.active[l] {
                continue;
            }
            let t_s = done as f64 * self.dt_s[l][0];
            let finite = xs.iter().flatten().all(|v| v[l].is_finite());
            let big = |s: usize| cs[s].iter().fold(0.0_f64, |a, v| a.max(v[l].abs()));
            let failed = if !finite {
                Some((
                    Status::NonFinite,
                    format!("non-finite state at prototype time {t_s} s"),
                ))
            } else if big(0) > self.bound[l] || big(1) > self.model_bound[l] {
                Some((
                    Status::Diverged,
                    format!(
                        "|state| exceeded the divergence bound {} at prototype time {t_s} s",
                        self.bound[l]
                    ),
                ))
            } else if let (Some(limit), Some(e)) = (self.time_limit[l], elapsed)
                && e > limit
            {
                Some((
                    Status::Timeout,
                    format!("exceeded the time limit of {} s", limit.as_secs_f64()),
                ))
            } else {
                None
            };
            if let Some((status, message)) = failed {
                self.end(l, status, Some(message), done);
            }
        }
        !self.active[..T::LANES].iter().any(|a| *a)
    }

    /// Freezes lane `l`'s outcome now and masks it.
    fn end(&mut self, l: usize, status: Status, message: Option<String>, done: u64) {
        self.active[l] = false;
        // A traced prototype's peaks are the trace's, not accumulated in the sums.
        let peaks = self.trace.as_ref().map(|t| t.peaks_after(done));
        self.ended[l] = Some(Ended {
            status,
            message,
            done,
            metrics: core::array::from_fn(|c| {
                let n = if c == 5 { self.n_thrust } else { self.n };
                self.sums[c].finish(l, n, self.inv_scale[c].lane(l), peaks.map(|p| p[c]))
            }),
            clipped: [
                match &self.trace {
                    Some(t) => t.clipped_after(done),
                    None => self.sides[0].clipped.lane(l),
                },
                self.sides[1].clipped.lane(l),
            ],
            wall_time_s: self.started.elapsed().as_secs_f64() / T::LANES as f64,
        });
    }

    /// Per-lane results, in lane order.
    fn finish(mut self) -> Vec<PairResult> {
        let spc = self.sides[0].timing.steps_per_control;
        let [p, m] = self.sides;
        // Each lane's series contiguous, `[side][lane][coordinate][instant]`: the Welch
        // estimates then read slices, and the lane-major recording is read once, in order.
        let transposing = Instant::now();
        let rec = p.recorded.max(m.recorded);
        let mut columns = Recordings::take(2 * T::LANES * 5 * rec);
        if rec > 0 {
            let (cp, cm) = columns.split_at_mut(T::LANES * 5 * rec);
            p.columns_into(rec, cp);
            m.columns_into(rec, cm);
        }
        let transpose_share_s = transposing.elapsed().as_secs_f64() / T::LANES as f64;
        let view = |s: usize, l: usize| {
            let block = 5 * rec;
            let at = (s * T::LANES + l) * block;
            let len = [&p, &m][s].lane_samples[l];
            SampleView::columns(&columns[at..at + block], rec, len)
        };
        let results = (0..T::LANES)
            .map(|l| {
                let e = self.ended[l].take().expect("every lane ends in run()");
                // A run's wall time is its share of the stepping and of the transpose, plus
                // its own spectral metrics, as on the single-run path.
                let metrics_started = Instant::now();
                let noise = self.noise[l].as_ref().map(|(config, fs)| {
                    let s = self.scale[l];
                    noise_metrics(
                        view(0, l),
                        view(1, l),
                        [s[0], s[1], s[2], s[3], s[4]],
                        *fs,
                        config,
                    )
                });
                PairResult {
                    status: e.status,
                    message: e.message,
                    metrics: e.metrics,
                    stats: RunStats {
                        steps: e.done,
                        control_updates: e.done.div_ceil(spc),
                        saturation_hits_prototype: e.clipped[0] as u64,
                        saturation_hits_model: e.clipped[1] as u64,
                        wall_time_s: e.wall_time_s
                            + transpose_share_s
                            + metrics_started.elapsed().as_secs_f64(),
                    },
                    trajectory: self.traj[l].take(),
                    noise,
                }
            })
            .collect();
        Recordings::give(columns);
        Recordings::give(p.samples);
        Recordings::give(m.samples);
        results
    }
}

/// Sample buffers kept per thread between groups, so that a group's recording neither
/// allocates nor touches fresh pages (a 10⁵-run campaign would otherwise map and fault
/// in 0.6 MB per group of 8 noisy runs).
struct Recordings;

thread_local! {
    static RECORDINGS: core::cell::RefCell<Vec<Vec<f64>>> = const { core::cell::RefCell::new(Vec::new()) };
}

impl Recordings {
    /// A buffer of `len` values (their contents are overwritten before they are read).
    fn take(len: usize) -> Vec<f64> {
        let mut buf = RECORDINGS
            .with(|r| r.borrow_mut().pop())
            .unwrap_or_default();
        buf.resize(len, 0.0);
        buf
    }

    /// Returns a buffer for the next group; the three a group uses are kept.
    fn give(buf: Vec<f64>) {
        if buf.capacity() > 0 {
            RECORDINGS.with(|r| {
                let mut r = r.borrow_mut();
                if r.len() < 3 {
                    r.push(buf);
                }
            });
        }
    }
}

/// Runs one group of `T::LANES` prepared runs: gather, loop, scatter. `plan` is what to do
/// with the prototype side ([`super::trace`]).
#[inline(always)]
fn run_group<T: Real>(preps: Vec<Prep>, plan: &mut Plan) -> Vec<PairResult> {
    let mut g = Group::<T>::new(preps);
    g.run(plan);
    g.finish()
}

crate::real::fma_dispatch! {
    /// [`run_group`] on the scalar path: compiled with FMA where the CPU has it, so that
    /// [`Real::mul_add`] is one instruction instead of a call into libm. Both give the
    /// same correctly rounded result.
    fn run_group_scalar(preps: Vec<Prep>, plan: &mut Plan) -> Vec<PairResult> {
        run_group::<f64>(preps, plan)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_group_avx2(preps: Vec<Prep>, plan: &mut Plan) -> Vec<PairResult> {
    run_group::<crate::real::simd::F64x4>(preps, plan)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn run_group_avx512(preps: Vec<Prep>, plan: &mut Plan) -> Vec<PairResult> {
    run_group::<crate::real::simd::F64x8>(preps, plan)
}

/// What a group of `preps` does with its prototype side: step it unless every lane runs
/// one traceable prototype, and then what [`trace::plan`] says.
fn plan(preps: &[Prep], prototypes: Prototypes) -> Plan {
    if prototypes == Prototypes::Stepped {
        return Plan::Step;
    }
    let Some(key) = preps[0].prototype_key() else {
        return Plan::Step;
    };
    if preps[1..]
        .iter()
        .any(|p| p.prototype_key().as_ref() != Some(&key))
    {
        return Plan::Step;
    }
    let p = &preps[0].sides[0];
    let t = p.timing;
    trace::plan(
        key,
        t.steps,
        t.steps_per_control,
        p.allocator.thruster_count(),
    )
}

/// Runs one group at `width` under `plan`.
///
/// # Panics
/// If this CPU lacks `width`.
fn run_at(width: LaneWidth, preps: Vec<Prep>, plan: &mut Plan) -> Vec<PairResult> {
    assert!(width.is_available(), "{} is not available", width.as_str());
    match width {
        LaneWidth::Scalar => run_group_scalar(preps, plan),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: checked above.
        LaneWidth::Avx2 => unsafe { run_group_avx2(preps, plan) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: checked above.
        LaneWidth::Avx512 => unsafe { run_group_avx512(preps, plan) },
        #[cfg(not(target_arch = "x86_64"))]
        _ => unreachable!("no SIMD width is available off x86_64"),
    }
}

/// Runs one group at `width`, tracing its prototype as [`trace::plan`] says.
fn dispatch(width: LaneWidth, preps: Vec<Prep>, prototypes: Prototypes) -> Vec<PairResult> {
    let mut plan = plan(&preps, prototypes);
    let results = run_at(width, preps, &mut plan);
    if let Plan::Record(key, trace) = plan {
        trace::keep(key, trace);
    }
    results
}

/// Whether groups may read a prototype that earlier groups ran from a trace
/// (the `sim::trace` module) instead of stepping it. Both give the same results, bit for
/// bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Prototypes {
    /// Trace a noise-free prototype shared by every lane of a group and read it in later
    /// groups (what campaigns run).
    #[default]
    Traced,
    /// Step every prototype (the reference, and the cost of campaigns whose prototypes
    /// never repeat).
    Stepped,
}

/// True when the model side runs on the physical testbed, which is nonlinear and so has no
/// step map: its lanes step it by RK4 stage by stage, whatever the integrator.
pub fn is_physical(setup: &PairSetup) -> bool {
    setup
        .testbed
        .as_ref()
        .is_some_and(|t| t.fidelity == crate::testbed::Fidelity::Physical)
}

/// Runs one paired run alone on the scalar path (`T = f64`, one lane).
pub fn run_pair_with(setup: &PairSetup, integrator: Integrator) -> PairResult {
    match prepare(setup, integrator) {
        Ok(p) => run_group_scalar(vec![p], &mut Plan::Step)
            .pop()
            .expect("one lane"),
        Err(invalid) => *invalid,
    }
}

/// Runs every setup at the widest lane width of this CPU; results in input order.
pub fn run_pairs(setups: &[PairSetup], integrator: Integrator) -> Vec<PairResult> {
    run_pairs_with(setups, integrator, LaneWidth::detect()).expect("detected width is available")
}

/// Runs sharing one [`Prep::key`], with their input positions.
type KeyedGroup = ([u64; 16], Vec<(usize, Prep)>);

/// Runs every setup at `width`, or `None` when this CPU lacks it; results in input order.
/// Shared prototypes are traced ([`Prototypes::Traced`]).
pub fn run_pairs_with(
    setups: &[PairSetup],
    integrator: Integrator,
    width: LaneWidth,
) -> Option<Vec<PairResult>> {
    run_pairs_as(setups, integrator, width, Prototypes::Traced)
}

/// Runs every setup at `width` with `prototypes` traced or stepped, or `None` when this
/// CPU lacks the width; results in input order.
///
/// Runs that cannot start are reported as [`Status::Invalid`] without entering a lane.
/// The others are grouped by their loop structure (timing, thruster count, noise sources),
/// in input order, and each group runs in chunks of `width.lanes()`; a short last chunk is
/// padded with copies of its first run, whose results are dropped. A lane's result does not
/// depend on its neighbours, so grouping and padding change no result.
pub fn run_pairs_as(
    setups: &[PairSetup],
    integrator: Integrator,
    width: LaneWidth,
    prototypes: Prototypes,
) -> Option<Vec<PairResult>> {
    if !width.is_available() {
        return None;
    }
    let lanes = width.lanes();
    let mut out: Vec<Option<PairResult>> = (0..setups.len()).map(|_| None).collect();
    let mut groups: Vec<KeyedGroup> = Vec::new();
    for (i, s) in setups.iter().enumerate() {
        match prepare(s, integrator) {
            Err(invalid) => out[i] = Some(*invalid),
            Ok(p) => {
                let key = p.key();
                match groups.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, g)) => g.push((i, p)),
                    None => groups.push((key, vec![(i, p)])),
                }
            }
        }
    }
    for (_, members) in groups {
        let mut members = members.into_iter().peekable();
        while members.peek().is_some() {
            let chunk: Vec<(usize, Prep)> = members.by_ref().take(lanes).collect();
            let ids: Vec<usize> = chunk.iter().map(|(i, _)| *i).collect();
            let mut preps: Vec<Prep> = chunk.into_iter().map(|(_, p)| p).collect();
            while preps.len() < lanes {
                // Preparing is deterministic, so a fresh copy runs the same, independently.
                preps.push(prepare(&setups[ids[0]], integrator).expect("prepared once"));
            }
            for (i, r) in ids.iter().zip(dispatch(width, preps, prototypes)) {
                out[*i] = Some(r);
            }
        }
    }
    Some(
        out.into_iter()
            .map(|r| r.expect("every run has a result"))
            .collect(),
    )
}

/// A scalar run split into its phases, so a test can watch the stepping loop alone.
pub struct SteppingProbe {
    group: Group<f64>,
    plan: Plan,
}

impl SteppingProbe {
    /// Sets the run up (this allocates), or says why it cannot start.
    pub fn new(setup: &PairSetup, integrator: Integrator) -> Result<Self, Box<PairResult>> {
        Self::with_plan(setup, integrator, |_| Plan::Step)
    }

    /// [`SteppingProbe::new`], with the loop recording the prototype into a trace (when it
    /// can be traced: noise-free).
    pub fn recording(setup: &PairSetup, integrator: Integrator) -> Result<Self, Box<PairResult>> {
        Self::with_plan(setup, integrator, Self::recording_plan)
    }

    /// [`SteppingProbe::new`], with the prototype read from a trace that a first run of the
    /// same setup recorded here, outside the probed loop (when it can be traced).
    pub fn traced(setup: &PairSetup, integrator: Integrator) -> Result<Self, Box<PairResult>> {
        let mut plan = Self::recording_plan(&prepare(setup, integrator)?);
        if let Plan::Record(..) = plan {
            run_group_scalar(vec![prepare(setup, integrator)?], &mut plan);
        }
        Self::with_plan(setup, integrator, |_| match plan {
            Plan::Record(_, t) if t.is_complete() => Plan::Replay(Rc::new(t)),
            _ => Plan::Step,
        })
    }

    /// True when the probed loop records or reads a trace.
    pub fn uses_trace(&self) -> bool {
        !matches!(self.plan, Plan::Step)
    }

    fn recording_plan(p: &Prep) -> Plan {
        match p.prototype_key() {
            Some(key) => {
                let s = &p.sides[0];
                let (t, n) = (s.timing, s.allocator.thruster_count());
                Plan::Record(
                    key,
                    PrototypeTrace::with_capacity(t.steps, t.steps_per_control, n),
                )
            }
            None => Plan::Step,
        }
    }

    fn with_plan(
        setup: &PairSetup,
        integrator: Integrator,
        plan: impl FnOnce(&Prep) -> Plan,
    ) -> Result<Self, Box<PairResult>> {
        let p = prepare(setup, integrator)?;
        let plan = plan(&p);
        Ok(Self {
            group: Group::new(vec![p]),
            plan,
        })
    }

    /// The stepping loop, the part that must not allocate. (A lane that fails formats its
    /// status message when it fails; a run that ends `ok` allocates nothing here.)
    pub fn run(&mut self) {
        self.group.run(&mut self.plan);
    }

    /// The result.
    pub fn finish(self) -> PairResult {
        self.group.finish().pop().expect("one lane")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::Campaign;
    use crate::engine::CampaignSetup;

    /// The scalar path compiled with hardware FMA and the one that calls libm's `fma` give
    /// the same bits: both are the correctly rounded fused operation. Covers both
    /// integrators, noise and the physical testbed, where every `mul_add` of the kernel
    /// runs.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn hardware_and_library_fma_agree_bit_for_bit() {
        if !is_x86_feature_detected!("fma") {
            return;
        }
        let noise = Campaign::from_toml(include_str!("../../campaigns/noise.toml"), "noise.toml")
            .expect("the shipped campaign loads");
        let paper = Campaign::from_toml(include_str!("../../campaigns/paper.toml"), "paper.toml")
            .expect("the shipped campaign loads");
        let testbed =
            Campaign::from_toml(include_str!("../../campaigns/testbed.toml"), "testbed.toml")
                .expect("the shipped campaign loads");
        let physical = (0..testbed.len())
            .find(|&id| is_physical(&testbed.setup(&testbed.run(id)).expect("setup")))
            .expect("testbed.toml has physical runs");
        let mut compared = 0;
        for (c, ids, integrators) in [
            (&paper, 0..2, &[Integrator::Rk4, Integrator::Exact][..]),
            (&noise, 0..4, &[Integrator::Rk4][..]),
            (&testbed, physical..physical + 1, &[Integrator::Rk4][..]),
        ] {
            for id in ids {
                let setup = c.setup(&c.run(id)).expect("setup");
                for &integrator in integrators {
                    let prep = || prepare(&setup, integrator).expect("prepares");
                    let library = run_group::<f64>(vec![prep()], &mut Plan::Step)
                        .pop()
                        .expect("one lane");
                    // FMA was detected above, so the scalar path takes its FMA build.
                    let hardware = run_group_scalar(vec![prep()], &mut Plan::Step)
                        .pop()
                        .expect("one lane");
                    assert_eq!(library.status, Status::Ok);
                    for (x, y) in library.metrics.iter().zip(&hardware.metrics) {
                        assert_eq!(x.nrmse.to_bits(), y.nrmse.to_bits());
                        assert_eq!(x.max_err.to_bits(), y.max_err.to_bits());
                        assert_eq!(x.peak_model.to_bits(), y.peak_model.to_bits());
                    }
                    assert_eq!(
                        format!("{:?}", library.noise),
                        format!("{:?}", hardware.noise)
                    );
                    compared += 1;
                }
            }
        }
        assert_eq!(compared, 9);
    }

    /// Replaying the prototype's draws on the model side (homologous pairing) is drawing the
    /// same stream a second time: the result is the same to the bit, for every channel and
    /// every noise metric.
    #[test]
    fn replaying_the_prototypes_draws_is_drawing_them_again() {
        let c = Campaign::from_toml(include_str!("../../campaigns/noise.toml"), "noise.toml")
            .expect("the shipped campaign loads");
        let mut checked = 0;
        for id in 0..c.len() {
            let setup = c.setup(&c.run(id)).expect("setup");
            let pairing = setup.noise.as_ref().expect("noise campaign").pairing;
            let replaying = prepare(&setup, Integrator::Rk4).expect("prepares");
            assert_eq!(
                replaying.sides[1].replays_prototype,
                pairing == Pairing::Homologous
            );
            if pairing != Pairing::Homologous {
                continue;
            }
            let mut drawing = prepare(&setup, Integrator::Rk4).expect("prepares");
            drawing.sides[1].replays_prototype = false;
            let a = run_group::<f64>(vec![replaying], &mut Plan::Step)
                .pop()
                .expect("one lane");
            let b = run_group::<f64>(vec![drawing], &mut Plan::Step)
                .pop()
                .expect("one lane");
            assert_eq!(a.status, Status::Ok);
            for (x, y) in a.metrics.iter().zip(&b.metrics) {
                assert_eq!(x.nrmse.to_bits(), y.nrmse.to_bits());
                assert_eq!(x.max_err.to_bits(), y.max_err.to_bits());
                assert_eq!(x.peak_model.to_bits(), y.peak_model.to_bits());
            }
            assert_eq!(format!("{:?}", a.noise), format!("{:?}", b.noise));
            checked += 1;
            if checked == 3 {
                break;
            }
        }
        assert_eq!(checked, 3, "noise.toml has homologous runs");
    }

    /// The shortcut for non-negative thrusts gives [`LaneSums::add_held`]'s bits: on ±0,
    /// subnormals, ordinary and huge values, ∞ and NaN, with a count of 1 and of 10.
    #[test]
    fn non_negative_held_sums_are_the_general_sums() {
        let values = [
            0.0,
            -0.0,
            f64::MIN_POSITIVE / 8.0,
            1e-300,
            0.3,
            1.0,
            7.25,
            1e300,
            f64::INFINITY,
            f64::NAN,
        ];
        let bits = |s: &LaneSums<f64>| {
            [
                s.sum_sq_err,
                s.max_abs_err,
                s.max_abs_proto,
                s.max_abs_model,
            ]
            .map(f64::to_bits)
        };
        for count in [1.0, 10.0] {
            for inv_scale in [0.5, 3.0] {
                let zero = LaneSums {
                    sum_sq_err: 0.0,
                    max_abs_err: 0.0,
                    max_abs_proto: 0.0,
                    max_abs_model: 0.0,
                };
                let (mut general, mut shortcut) = (zero, zero);
                for &p in &values {
                    for &m in &values {
                        general.add_held(p, m, inv_scale, count);
                        shortcut.add_held_nonneg(p, m, inv_scale, count, count == 1.0);
                        assert_eq!(bits(&general), bits(&shortcut), "p = {p}, m = {m}");
                        // Start again after a NaN or ∞ so that later values still count.
                        if !general.sum_sq_err.is_finite() {
                            (general, shortcut) = (zero, zero);
                        }
                    }
                }
            }
        }
    }

    /// Runs that share the paper's prototype and differ in their models (λ_M, λ_t, the
    /// model's own gains), and one model whose gains make it diverge. With `max_thrust_n`
    /// the thrusts saturate on both sides.
    fn shared_prototype(max_thrust_n: Option<f64>) -> Vec<PairSetup> {
        let c = Campaign::from_toml(include_str!("../../campaigns/paper.toml"), "paper.toml")
            .expect("the shipped campaign loads");
        let mut out = Vec::new();
        for i in 0..17 {
            let mut p = c.base().clone();
            // Saturation declared on the prototype's thrusters, so that it is one prototype.
            p.max_thrust_n = max_thrust_n;
            p.thrusters_on_model = max_thrust_n.is_none();
            p.lambda[0] = [0.2, 0.5, 1.0, 2.0][i % 4];
            p.lambda[3] = [1.0, 0.1, 0.5][i % 3];
            if i % 5 == 2 {
                p.model.gains[0][0] = Some(1e3 * (i + 1) as f64);
            }
            if i == 9 {
                p.model.gains[2] = [Some(-5e4); 3];
            }
            out.push(c.setup_params(&p).expect("valid parameters"));
        }
        out
    }

    /// A result with its wall time cleared, as text: `Debug` prints each float's shortest
    /// round-trip form, so equal text is equal bits.
    fn bits(r: &PairResult) -> String {
        let mut r = r.clone();
        r.stats.wall_time_s = 0.0;
        format!("{r:?}")
    }

    /// A group that records its prototype, and a group that reads the recording instead of
    /// stepping it, give the stepped group's results bit for bit: at every lane width, under
    /// both integrators, with trajectories recorded, with saturation, and with a model lane
    /// that diverges (its metrics and saturation counts frozen mid-run).
    #[test]
    fn a_traced_prototype_gives_the_stepped_results() {
        let (mut traced, mut saturated, mut diverged) = (0, false, false);
        for max_thrust_n in [None, Some(5e-5)] {
            let mut setups = shared_prototype(max_thrust_n);
            for s in &mut setups[..8] {
                s.recording = Some(crate::sim::Recording { every: 3 });
            }
            for width in [LaneWidth::Scalar, LaneWidth::Avx2, LaneWidth::Avx512] {
                if !width.is_available() {
                    continue;
                }
                for integrator in [Integrator::Rk4, Integrator::Exact] {
                    for chunk in setups.chunks_exact(width.lanes()) {
                        let preps = || -> Vec<Prep> {
                            chunk
                                .iter()
                                .map(|s| prepare(s, integrator).expect("prepares"))
                                .collect()
                        };
                        let first = preps();
                        let key = first[0].prototype_key().expect("noise-free");
                        assert!(
                            first
                                .iter()
                                .all(|p| p.prototype_key().as_ref() == Some(&key))
                        );
                        let p = &first[0].sides[0];
                        let (t, n) = (p.timing, p.allocator.thruster_count());
                        let stepped = run_at(width, first, &mut Plan::Step);
                        let mut plan = Plan::Record(
                            key,
                            PrototypeTrace::with_capacity(t.steps, t.steps_per_control, n),
                        );
                        let recorded = run_at(width, preps(), &mut plan);
                        for (l, s) in stepped.iter().enumerate() {
                            let what = format!("{} {integrator:?} lane {l}", width.as_str());
                            assert_eq!(bits(s), bits(&recorded[l]), "{what}, recording");
                        }
                        let Plan::Record(_, trace) = plan else {
                            unreachable!()
                        };
                        // A group stops when its last lane fails: the recording is cut short.
                        if stepped.iter().all(|r| r.status != Status::Ok) {
                            assert!(!trace.is_complete());
                            continue;
                        }
                        assert!(trace.is_complete());
                        let mut plan = Plan::Replay(Rc::new(trace));
                        let replayed = run_at(width, preps(), &mut plan);
                        for (l, s) in stepped.iter().enumerate() {
                            let what = format!("{} {integrator:?} lane {l}", width.as_str());
                            assert_eq!(bits(s), bits(&replayed[l]), "{what}, replayed");
                            saturated |= s.stats.saturation_hits_prototype > 0;
                            diverged |= s.status == Status::Diverged;
                        }
                        traced += 1;
                    }
                }
            }
        }
        assert!(traced >= 4 * 2, "{traced} groups compared");
        assert!(saturated && diverged, "the cases are covered");
    }

    /// A prototype that first exceeds its divergence bound at the last check fails its lanes
    /// there, and its recording is not kept: a group reading it would skip that check.
    #[test]
    fn a_prototype_failing_its_last_check_is_not_kept() {
        // 1 s into the disturbance pulse, which starts from rest: the displacement grows.
        let c = Campaign::from_toml(include_str!("../../campaigns/paper.toml"), "paper.toml")
            .expect("the shipped campaign loads");
        let mut p = c.base().clone();
        p.duration_s = 1.0;
        let mut setup = c.setup_params(&p).expect("valid parameters");
        setup.recording = Some(crate::sim::Recording { every: 1 });
        let integrator = Integrator::Rk4;
        let free = run_pair_with(&setup, integrator);
        assert_eq!(free.status, Status::Ok);
        let traj = free.trajectory.expect("recorded");
        let spc = prepare(&setup, integrator).expect("prepares").sides[0]
            .timing
            .steps_per_control;
        let big = |k: usize| {
            traj.prototype[k]
                .iter()
                .fold(0.0_f64, |a, v| a.max(v.abs()))
        };
        let last = traj.prototype.len() - 1;
        let before = (1..last)
            .filter(|k| *k as u64 % spc == 0)
            .map(big)
            .fold(0.0, f64::max);
        assert!(
            big(last) > before,
            "the response grows into the last control period"
        );
        setup.divergence_bound = 0.5 * (before + big(last));
        setup.recording = None;
        let prep = prepare(&setup, integrator).expect("prepares");
        let mut plan = SteppingProbe::recording_plan(&prep);
        let r = run_at(LaneWidth::Scalar, vec![prep], &mut plan).remove(0);
        assert_eq!(r.status, Status::Diverged, "{:?}", r.message);
        assert_eq!(r.stats.steps, last as u64, "it fails at the last check");
        let Plan::Record(_, trace) = plan else {
            panic!("a noise-free prototype is recorded")
        };
        assert!(!trace.is_complete());
    }
}

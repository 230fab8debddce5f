//! Preparing a run for the lanes: each side's timing, step map, controller and noise
//! sources in `f64`, outside the loop, and the key of what lanes of one group must share.

use super::super::trace;
use crate::allocation::Allocator;
use crate::controller::{Controller, sensor_inverse};
use crate::discretize::{Integrator, StepMap, StepMaps};
use crate::noise::NoiseConfig;
use crate::noise::{NoiseSource, Pairing};
use crate::scenario::{Scenario, Timing};
use crate::sim::{PairResult, PairSetup};
use crate::testbed::{Fidelity, PhysicalTestbed};
use std::sync::Arc;
use std::time::Duration;

/// One side of one run, prepared in `f64` outside the loop.
pub(super) struct SidePrep {
    /// Timing in plant updates: RK4 steps, or control periods for the exact map.
    pub(super) timing: Timing,
    /// Length of one plant update (s).
    pub(super) dt_s: f64,
    pub(super) map: StepMap<f64>,
    pub(super) ctrl: Controller<f64>,
    pub(super) allocator: Arc<Allocator>,
    pub(super) pulse: [f64; 3],
    pub(super) thrust_noise: Vec<NoiseSource>,
    pub(super) sensor_noise: [Option<NoiseSource>; 3],
    /// The model side under homologous pairing with the prototype's control instants: its
    /// sources read the prototype's streams, so it replays the prototype's draws instead of
    /// drawing them a second time (the same numbers, half the draws).
    pub(super) replays_prototype: bool,
    /// The physical testbed this side simulates instead of its ideal plant (the model side
    /// of a run with `testbed.fidelity = "physical"`).
    pub(super) physical: Option<Box<PhysicalTestbed>>,
    /// η, delivered over commanded thrust (1 but on a model side built otherwise).
    pub(super) thrust_efficiency: f64,
    /// The sensor delay in plant updates (0 but on a model side built otherwise).
    pub(super) sensor_delay_updates: f64,
}

/// One run prepared in `f64`.
pub(super) struct Prep {
    /// Boxed: a prepared side is about a kilobyte, and a run's preparation is moved several
    /// times on its way into a group.
    pub(super) sides: Box<[SidePrep; 2]>,
    /// λ_c per metric channel (x, y, φ, x1, x2, thrust).
    pub(super) scale: [f64; 6],
    pub(super) bound: f64,
    pub(super) model_bound: f64,
    pub(super) time_limit: Option<Duration>,
    pub(super) record_every: Option<u64>,
    pub(super) noise: Option<(Arc<NoiseConfig>, f64)>,
}

impl Prep {
    /// What lanes of one group must share: the branch structure of the loop.
    pub(super) fn key(&self) -> [u64; 16] {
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
    pub(super) fn prototype_key(&self) -> Option<Vec<u64>> {
        let p = &self.sides[0];
        let noisy = self.noise.is_some()
            || !p.thrust_noise.is_empty()
            || p.sensor_noise.iter().any(Option::is_some);
        if noisy || p.timing.steps > trace::MAX_TRACE_STEPS {
            return None;
        }
        let t = &p.timing;
        // Room for the paper's layout (eight thrusters: about 150 words), so that the key
        // is one allocation rather than a few growths.
        let mut key = Vec::with_capacity(192);
        key.extend([
            t.steps,
            t.steps_per_control,
            t.pulse_start_step,
            t.pulse_end_step,
            self.bound.to_bits(),
        ]);
        key.extend(p.pulse.map(f64::to_bits));
        p.map.fingerprint(&mut key);
        p.ctrl.fingerprint(&mut key);
        p.allocator.fingerprint(&mut key);
        Some(key)
    }
}

/// Effective timing of a side under `integrator`, or why it cannot run.
pub(super) fn side_timing(s: &Scenario, integrator: Integrator) -> Result<(Timing, f64), String> {
    let t = s.timing().map_err(|e| e.to_string())?;
    match integrator {
        Integrator::Rk4 => Ok((t, s.step_s)),
        Integrator::Exact => {
            let n = t.steps_per_control;
            let on_instant = |what: &str, step: u64| {
                if step.is_multiple_of(n) {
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

pub(super) fn prepare_side(
    side: &crate::sim::SideSetup,
    integrator: Integrator,
    maps: &mut StepMaps,
) -> Result<SidePrep, String> {
    let s = &side.scenario;
    let (timing, dt_s) = side_timing(s, integrator)?;
    let n_inv = sensor_inverse(&s.plant.test_masses).map_err(|e| e.to_string())?;
    let h_s = match integrator {
        Integrator::Rk4 => s.step_s,
        Integrator::Exact => s.control_period_s,
    };
    let map = maps
        .of(integrator, &s.plant, h_s)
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
        thrust_efficiency: 1.0,
        sensor_delay_updates: 0.0,
    })
}

/// Prepares one run, or the result that says why it cannot start (as [`super::run_pair`] reports).
pub(super) fn prepare(
    setup: &PairSetup,
    integrator: Integrator,
    maps: &mut StepMaps,
) -> Result<Prep, Box<PairResult>> {
    // The physical testbed is nonlinear and has no step map: it runs RK4 stage by stage
    // whatever the integrator, and its prototype with it so that the samples stay
    // homologous.
    let (physical, integrator) = match setup.fidelity() {
        Fidelity::Ideal => (None, integrator),
        Fidelity::Physical => (setup.testbed.as_ref().map(|t| &t.testbed), Integrator::Rk4),
    };
    let (mut p, mut m) = match (
        prepare_side(&setup.prototype, integrator, maps),
        prepare_side(&setup.model, integrator, maps),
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
    if let Some(t) = &setup.testbed {
        m.thrust_efficiency = t.thrust_efficiency;
        m.sensor_delay_updates = t.sensor_delay_s / m.dt_s;
        if m.sensor_delay_updates > m.timing.steps as f64 {
            return Err(Box::new(PairResult::invalid(format!(
                "model: the sensor delay of {} s is longer than the run; give a                  testbed.sensor_delay_s below the model's duration",
                t.sensor_delay_s
            ))));
        }
    }
    let f = &setup.factors;
    let fs = 1.0 / setup.prototype.scenario.control_period_s;
    if let Some(n) = &setup.noise {
        attach_noise(n, f, fs, &mut p, &mut m)
            .map_err(|e| Box::new(PairResult::invalid(format!("noise: {e}"))))?;
    }
    Ok(Prep {
        sides: Box::new([p, m]),
        scale: crate::sim::channel_scale(f),
        bound: setup.divergence_bound,
        model_bound: setup.divergence_bound * f.length().max(f.tm_length()).max(1.0),
        time_limit: setup.time_limit,
        record_every: setup.recording.map(|r| r.every.max(1)),
        noise: setup.noise.as_ref().map(|n| (n.config.clone(), fs)),
    })
}

/// Both sides' noise sources ([`crate::sim::noise_sources`]), attached to the lane preparations.
pub(super) fn attach_noise(
    n: &crate::sim::NoiseSetup,
    f: &crate::scaling::Factors,
    fs: f64,
    p: &mut SidePrep,
    m: &mut SidePrep,
) -> Result<(), crate::noise::NoiseError> {
    let (np, nm) = crate::sim::noise_sources(n, f, fs, p.allocator.thruster_count())?;
    (p.thrust_noise, p.sensor_noise) = (np.thrust, np.sensor);
    (m.thrust_noise, m.sensor_noise) = (nm.thrust, nm.sensor);
    m.replays_prototype = n.pairing == Pairing::Homologous
        && p.timing.steps_per_control == m.timing.steps_per_control;
    Ok(())
}

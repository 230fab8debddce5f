//! The stage-by-stage reference loop: one paired run, RK4 stages as written, metrics at
//! every step through [`Accumulator`]. It is the reference the lane kernel
//! ([`super::lanes`]) is tested against, for the ideal plant and the physical testbed;
//! campaigns never run it.

use super::{
    NoiseSetup, PairResult, PairSetup, RunStats, SideSetup, Status, Trajectory, channel_scale,
    noise_sources,
};
use crate::allocation::AllocationKernel;
use crate::controller::{Controller, PidState, sensor_inverse};
use crate::metrics::{Accumulator, SampleView, noise_metrics};
use crate::noise::NoiseSource;
use crate::noise::welch::WelchPlans;
use crate::plant::{Input, NX, idx};
use crate::scaling::Factors;
use crate::scenario::{Scenario, Timing};
use crate::testbed::Fidelity;
use std::time::{Duration, Instant};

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
        if k.is_multiple_of(self.timing.steps_per_control) {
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
    let physical = match setup.fidelity() {
        Fidelity::Ideal => None,
        Fidelity::Physical => setup.testbed.as_ref().map(|t| &t.testbed),
    };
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
    let scale = channel_scale(f);
    let mut acc = Accumulator::new(scale);
    let steps = p.timing.steps;
    let mut traj = setup
        .recording
        .map(|r| Trajectory::starting_at_rest(steps / r.every.max(1) + 2));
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
            let t_s = done as f64 * p.h;
            let elapsed = started.elapsed();
            if let Some((s, msg)) = health(&p.x, &m.x, [&cp, &cm], [bound, model_bound], t_s)
                .or_else(|| timed_out(setup.time_limit, elapsed))
            {
                (status, message) = (s, Some(msg));
                break;
            }
        }
    }
    let noise = setup.noise.as_ref().map(|n| {
        noise_metrics(
            SampleView::rows(&p.samples),
            SampleView::rows(&m.samples),
            [scale[0], scale[1], scale[2], scale[3], scale[4]],
            1.0 / setup.prototype.scenario.control_period_s,
            &n.config,
            &mut WelchPlans::default(),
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
            control_updates_model: done.div_ceil(m.timing.steps_per_control),
            saturation_hits_prototype: p.clipped as u64,
            saturation_hits_model: m.clipped as u64,
            wall_time_s: started.elapsed().as_secs_f64(),
        },
        trajectory: traj,
    }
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

/// Why a run fails its health check after `t_s` prototype seconds, if it does: a
/// non-finite state of either side, or compared coordinates (`coords`, prototype then
/// model) past their bounds.
fn health(
    x_p: &[f64; NX],
    x_m: &[f64; NX],
    coords: [&[f64; 5]; 2],
    bounds: [f64; 2],
    t_s: f64,
) -> Option<(Status, String)> {
    if !x_p.iter().chain(x_m).all(|v| v.is_finite()) {
        return Some((
            Status::NonFinite,
            format!("non-finite state at prototype time {t_s} s"),
        ));
    }
    let big = |c: &[f64; 5]| c.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    (big(coords[0]) > bounds[0] || big(coords[1]) > bounds[1]).then(|| {
        (
            Status::Diverged,
            format!(
                "|state| exceeded the divergence bound {} at prototype time {t_s} s",
                bounds[0]
            ),
        )
    })
}

/// The time-out status once `elapsed` exceeds `limit`.
fn timed_out(limit: Option<Duration>, elapsed: Duration) -> Option<(Status, String)> {
    limit.filter(|l| elapsed > *l).map(|l| {
        (
            Status::Timeout,
            format!("exceeded the time limit of {} s", l.as_secs_f64()),
        )
    })
}

//! One side (prototype or model) of a lane group: its state, and one plant update with
//! the control instant's sampling, PID, allocation and noise.

use super::MAX_LANES;
use super::delay::Delay;
use super::noise::LaneSource;
use super::prep::Prep;
use crate::allocation::{Allocated, AllocationKernel, Allocator};
use crate::controller::{Controller, PidState};
use crate::discretize::{NW, StepMap};
use crate::noise::NoiseSource;
use crate::plant::{Input, NX, idx};
use crate::real::Real;
use crate::scenario::Timing;
use crate::sim::Workspace;
use crate::testbed::lagrangian::Model;
use crate::testbed::{PhysicalTestbed, Readout};

/// One side of a group in the loop.
pub(super) struct Side<T: Real> {
    pub(super) timing: Timing,
    pub(super) map: StepMap<T>,
    pub(super) ctrl: Controller<T>,
    pub(super) pid: PidState<T>,
    pub(super) alloc: AllocationKernel<T>,
    pub(super) x: [T; NX],
    pub(super) thrust: Vec<T>,
    pub(super) control_wrench: [T; 3],
    pub(super) pulse: [T; 3],
    pub(super) clipped: T,
    /// Steps until the next control instant (0: this step is one).
    pub(super) to_control: u64,
    /// The input term Γ w of the held step map, recomputed only when w changes.
    pub(super) input_term: [T; NX],
    /// The held wrench w (control plus disturbance), for the physical testbed.
    pub(super) wrench: [T; NW],
    /// One per thruster, or empty.
    pub(super) thrust_noise: Vec<LaneSource<T>>,
    /// (x1, x2, φ); `None` where the channel has no noise. Boxed, like `physical`, so
    /// that a noise-free side is small to build and to move.
    pub(super) sensor_noise: [Option<Box<LaneSource<T>>>; 3],
    /// (x, y, φ, x1, x2) at each control instant, when spectra are wanted:
    /// `[instant][coordinate][lane]`, `n_ctrl × 5 × LANES` values from the [`Workspace`].
    pub(super) samples: Vec<f64>,
    /// Instants recorded in `samples`.
    pub(super) recorded: usize,
    /// Per lane, the instants recorded while it was active: a lane's series is the first
    /// `lane_samples[l]` instants (a masked lane stays masked).
    pub(super) lane_samples: [usize; MAX_LANES],
    /// The physical testbed of each lane, in place of the step map. Boxed: it is most of
    /// a side's size, and an ideal side, which has none, was copied with it.
    pub(super) physical: Option<Box<PhysicalLanes<T>>>,
    /// η per lane, when some lane's delivered thrust differs from its command.
    pub(super) efficiency: Option<T>,
    /// The sensors' delay, when some lane's is nonzero.
    pub(super) delay: Option<Delay<T>>,
}

/// A lane of physical testbeds: the equations of motion, the monitoring points and the
/// RK4 step length.
pub(super) struct PhysicalLanes<T: Real> {
    pub(super) model: Model<T>,
    pub(super) readout: Readout<T>,
    pub(super) h: T,
}

impl<T: Real> Side<T> {
    // `always`: see [`crate::discretize::StepMap::from_lanes`].
    #[inline(always)]
    pub(super) fn new(preps: &mut [Prep], s: usize, ws: &mut Workspace) -> Self {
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
            Box::new(PhysicalLanes {
                model: Model::gather(&testbeds).expect("the key groups force frames"),
                readout: Readout::try_gather(&testbeds).expect("the key groups monitors"),
                h: T::from_fn(|l| sp(l).dt_s),
            })
        });
        let etas: Vec<f64> = (0..lanes).map(|l| sp(l).thrust_efficiency).collect();
        let efficiency = etas
            .iter()
            .any(|&e| e != 1.0)
            .then(|| T::from_fn(|l| etas[l]));
        let delays: Vec<f64> = (0..lanes).map(|l| sp(l).sensor_delay_updates).collect();
        let delay = Delay::new(&delays);
        let with_spectra = preps[0].noise.is_some();
        let n_ctrl = timing.steps.div_ceil(timing.steps_per_control) as usize;
        thrust_noise.retain(|v| !v.is_empty());
        let thrust_noise = thrust_noise
            .into_iter()
            .map(|v| LaneSource::from_lanes(v, &replays))
            .collect();
        let sensor_noise = sensor_noise
            .map(|v| (!v.is_empty()).then(|| Box::new(LaneSource::from_lanes(v, &replays))));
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
            thrust_noise,
            sensor_noise,
            samples: if with_spectra {
                ws.take_buffer(n_ctrl * 5 * lanes)
            } else {
                Vec::new()
            },
            recorded: 0,
            lane_samples: [0; MAX_LANES],
            physical,
            efficiency,
            delay,
        }
    }

    /// The recording as `[lane][coordinate][instant]` series of `stride` instants each (the
    /// first `self.recorded` filled) in `out`, which holds `T::LANES · 5 · stride` values.
    pub(super) fn columns_into(&self, stride: usize, out: &mut [f64]) {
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
    pub(super) fn coords(&self) -> [T; 5] {
        if self.physical.is_some() {
            self.coords_as::<true>()
        } else {
            self.coords_as::<false>()
        }
    }

    /// [`Side::coords`] for a side known to be physical (`PHYS`) or ideal.
    #[inline(always)]
    pub(super) fn coords_as<const PHYS: bool>(&self) -> [T; 5] {
        let mut c = [self.x[0], self.x[1], self.x[2], self.x[3], self.x[4]];
        if PHYS && let Some(ph) = &self.physical {
            let [x1, x2] = ph.readout.read(&self.x);
            (c[3], c[4]) = (x1, x2);
        }
        c
    }

    /// Lane values of (x, y, φ, x1, x2), `[coordinate][lane]`.
    #[inline(always)]
    pub(super) fn coords_lanes(&self) -> [[f64; MAX_LANES]; 5] {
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
    pub(super) fn step<const PHYS: bool>(
        &mut self,
        k: u64,
        active: &[bool; MAX_LANES],
        spectra: bool,
        replay: Option<&Side<T>>,
    ) {
        self.advance::<PHYS>(k, active, spectra, replay);
        self.push_delayed::<PHYS>();
    }

    /// Records the sample a sensor delay reads later, after the step.
    #[inline(always)]
    fn push_delayed<const PHYS: bool>(&mut self) {
        if self.delay.is_some() {
            let c = self.coords_as::<PHYS>();
            if let Some(d) = &mut self.delay {
                d.push([c[idx::X1], c[idx::X2], c[idx::PHI]]);
            }
        }
    }

    /// [`Side::step`] without recording the sample a sensor delay reads later.
    #[inline(always)]
    fn advance<const PHYS: bool>(
        &mut self,
        k: u64,
        active: &[bool; MAX_LANES],
        spectra: bool,
        replay: Option<&Side<T>>,
    ) {
        let control = self.to_control == 0;
        if control {
            let measured = self.control_measure::<PHYS>(active, spectra, replay);
            let u = self.ctrl.update(&mut self.pid, measured);
            let out = self.alloc.allocate(u, &mut self.thrust);
            self.control_command(out, replay);
        }
        self.hold::<PHYS>(k, control);
    }

    /// Both sides' steps from k to k+1 when both have a control instant at k: the same
    /// operations as [`Side::step`] of `p` then of `m`, with the two sides' phases
    /// interleaved (both measurements, both PIDs, both allocations, both commands), so that
    /// their chains of dependent operations overlap. Each side's own operations keep their
    /// order, and `m` reads of `p` (the replayed draws) only what `p` has already produced,
    /// so the bits are those of the two steps in turn.
    #[inline(always)]
    pub(super) fn step_both<const PHYS: bool>(
        p: &mut Side<T>,
        m: &mut Side<T>,
        k: u64,
        active: &[bool; MAX_LANES],
        spectra: bool,
    ) {
        debug_assert!(p.to_control == 0 && m.to_control == 0);
        let mp = p.control_measure::<false>(active, spectra, None);
        let mm = m.control_measure::<PHYS>(active, spectra, Some(p));
        let up = p.ctrl.update(&mut p.pid, mp);
        let um = m.ctrl.update(&mut m.pid, mm);
        let op = p.alloc.allocate(up, &mut p.thrust);
        let om = m.alloc.allocate(um, &mut m.thrust);
        p.control_command(op, None);
        m.control_command(om, Some(p));
        p.hold::<false>(k, true);
        p.push_delayed::<false>();
        m.hold::<PHYS>(k, true);
        m.push_delayed::<PHYS>();
    }

    /// A control instant's first phase: the spectral sample, every draw of the instant,
    /// and the (delayed, noisy) sensor readings the PID takes.
    #[inline(always)]
    fn control_measure<const PHYS: bool>(
        &mut self,
        active: &[bool; MAX_LANES],
        spectra: bool,
        replay: Option<&Side<T>>,
    ) -> [T; 3] {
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
        let mut measured = match &self.delay {
            None => [c[idx::X1], c[idx::X2], c[idx::PHI]],
            Some(d) => d.read(),
        };
        for (i, (m, src)) in measured.iter_mut().zip(&mut self.sensor_noise).enumerate() {
            if let Some(src) = src {
                *m += src.shape(replay.and_then(|p| p.sensor_noise[i].as_deref()));
            }
        }
        measured
    }

    /// A control instant's last phase: the allocation's wrench and clipping, with the
    /// thruster noise and the efficiency applied.
    #[inline(always)]
    fn control_command(&mut self, out: Allocated<T>, replay: Option<&Side<T>>) {
        self.control_wrench = out.applied;
        self.clipped += out.clipped;
        // Thruster noise perturbs each delivered thrust, held with it until the next
        // instant; its wrench adds to the commanded one through A's column, which the
        // allocation kernel holds.
        for (j, (t, src)) in self
            .thrust
            .iter_mut()
            .zip(&mut self.thrust_noise)
            .enumerate()
        {
            let n = src.shape(replay.map(|p| &p.thrust_noise[j]));
            *t += n;
            let col = self.alloc.wrench_column(j);
            for (w, c) in self.control_wrench.iter_mut().zip(&col) {
                *w += *c * n;
            }
        }
        // The testbed as built delivers η times the thrust it is commanded.
        if let Some(eta) = self.efficiency {
            for w in &mut self.control_wrench {
                *w *= eta;
            }
        }
    }

    /// The plant update from k to k+1 under the held input, `control` when k is this
    /// side's control instant.
    #[inline(always)]
    fn hold<const PHYS: bool>(&mut self, k: u64, control: bool) {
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

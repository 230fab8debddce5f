//! A group of `T::LANES` runs in lock-step: the stepping loop, the metric sums, the
//! health checks and each lane's result.

use super::super::trace::{Plan, PrototypeTrace};
use super::MAX_LANES;
use super::prep::Prep;
use super::side::Side;
use crate::metrics::{ChannelMetrics, SampleView, Sums, noise_metrics};
use crate::noise::NoiseConfig;
use crate::plant::{NQ, NX};
use crate::real::Real;
use crate::sim::{PairResult, RunStats, Status, Trajectory, Workspace};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Steps between two polls of the cancellation flag and the time limit, besides the
/// health check of every control period: a power of two (the test is a mask), and a few
/// milliseconds of work for a group of the slowest lanes, so that a stop takes effect
/// within a second whatever the control period.
pub const POLL_STEPS: u64 = 4096;

#[cfg(test)]
thread_local! {
    /// Off: a control instant of both sides runs their two steps in turn, as before
    /// [`Side::step_both`], for the test that compares the two.
    pub(super) static INTERLEAVE: std::cell::Cell<bool> = const { std::cell::Cell::new(true) };
}

/// Whether a control instant of both sides interleaves their phases ([`Side::step_both`]).
#[inline(always)]
fn interleave() -> bool {
    #[cfg(test)]
    return INTERLEAVE.get();
    #[cfg(not(test))]
    true
}

/// How a lane ended, captured the moment it did.
pub(super) struct Ended {
    status: Status,
    message: Option<String>,
    done: u64,
    metrics: [ChannelMetrics; 6],
    clipped: [f64; 2],
    wall_time_s: f64,
}

/// The loop's constants that [`Group::step_end`] reads.
struct StepEnds<'a> {
    steps: u64,
    /// Steps per prototype control period: the health checks' interval.
    spc: u64,
    /// The smallest time limit of the group's lanes.
    min_limit: Option<Duration>,
    cancel: &'a AtomicBool,
}

impl StepEnds<'_> {
    /// Whether some lane's time limit has passed since `started`.
    #[inline(always)]
    fn timed_out(&self, started: Instant) -> bool {
        self.min_limit.is_some_and(|l| started.elapsed() > l)
    }
}

/// `T::LANES` runs in lock-step: the kernel.
pub(crate) struct Group<T: Real> {
    sides: [Side<T>; 2],
    sums: [Sums<T>; 6],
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
    /// The prototype every lane runs, read instead of stepped (see [`crate::sim::trace`]).
    trace: Option<Arc<PrototypeTrace>>,
}

impl<T: Real> Group<T> {
    /// Gathers `preps` (exactly `T::LANES`, sharing [`Prep::key`]) into lane values, with
    /// sample buffers from `ws`.
    #[inline(always)]
    pub(super) fn new(mut preps: Vec<Prep>, ws: &mut Workspace) -> Self {
        let lanes = T::LANES;
        assert_eq!(preps.len(), lanes, "one run per lane");
        // The prototype side's timing, which `Side::new` takes from lane 0.
        let steps = preps[0].sides[0].timing.steps;
        let traj = preps
            .iter()
            .map(|p| {
                p.record_every
                    .map(|every| Trajectory::starting_at_rest(steps / every + 2))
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
            // Built in place (a side is some 7 kB at the AVX2 width), and before `noise` is
            // taken from `preps`: a side reads whether the run records spectra.
            sides: [Side::new(&mut preps, 0, ws), Side::new(&mut preps, 1, ws)],
            sums: [Sums::zero(); 6],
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
    pub(super) fn run(&mut self, plan: &mut Plan, cancel: &AtomicBool) {
        let phys = self.sides[1].physical.is_some();
        match plan {
            Plan::Replay(t) => {
                self.trace = Some(t.clone());
                if phys {
                    self.run_as::<true, true>(None, cancel)
                } else {
                    self.run_as::<false, true>(None, cancel)
                }
            }
            Plan::Record(_, t) if phys => self.run_as::<true, false>(Some(t), cancel),
            Plan::Record(_, t) => self.run_as::<false, false>(Some(t), cancel),
            Plan::Step if phys => self.run_as::<true, false>(None, cancel),
            Plan::Step => self.run_as::<false, false>(None, cancel),
        }
    }

    /// [`Group::run`] with the model side's dynamics fixed at compile time, and with the
    /// prototype read from `self.trace` (`TRACED`) or stepped, and then recorded from lane 0
    /// into `recording` when given. `cancel` and the time limits are polled every
    /// [`POLL_STEPS`] steps as well as at each health check.
    #[inline(always)]
    pub(super) fn run_as<const PHYS: bool, const TRACED: bool>(
        &mut self,
        mut recording: Option<&mut PrototypeTrace>,
        cancel: &AtomicBool,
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
        // Runs of held steps go pair by pair (`Group::held_run`) where nothing else
        // happens in them: not for a physical testbed, a recording, or a sensor delay (whose
        // ring takes a sample after every step).
        let held_runs = !PHYS
            && recording.is_none()
            && !traj_recording
            && self.sides.iter().all(|s| s.delay.is_none());
        let interleave = interleave();
        let ends = StepEnds {
            steps,
            spc,
            min_limit,
            cancel,
        };
        let mut k = 0;
        while k < steps {
            // Borrowed, not copied: a copy of the mask was rebuilt in vector registers at
            // every step although only the control instants' recording reads it.
            let active = &self.active;
            let [p, m] = &mut self.sides;
            if TRACED {
                m.step::<PHYS>(k, active, spectra, None);
            } else if interleave && p.to_control == 0 && m.to_control == 0 {
                Side::step_both::<PHYS>(p, m, k, active, spectra);
            } else {
                p.step::<false>(k, active, spectra, None);
                m.step::<PHYS>(k, active, spectra, Some(p));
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
                    self.sums[c].add::<false, false>(cp[c], cm[c], self.inv_scale[c], None);
                } else {
                    self.sums[c].add::<false, true>(cp[c], cm[c], self.inv_scale[c], None);
                }
            }
            self.n += 1;
            // Thrusts are held between control instants, so each held sample is added once
            // with the number of steps it stays (metrics over every step, in one go).
            if k == next_change {
                next_change = (k / spc + 1) * spc;
                next_change = next_change.min((k / spc_m + 1) * spc_m).min(steps);
                let held = next_change - k;
                self.add_held_thrusts::<TRACED>(k, held, trace.as_deref(), thrust_nonneg);
                self.n_thrust += held * n_thr;
            }
            if let Some(r) = recording.as_deref_mut() {
                let p = &self.sides[0];
                r.push(k, &cp, &p.thrust, p.clipped);
            }
            k += 1;
            if traj_recording {
                self.record(k, steps, &cp);
            }
            to_check -= 1;
            if self.step_end::<TRACED>(k, &mut to_check, recording.as_deref_mut(), &ends) {
                break;
            }
            if held_runs {
                // The run may end on a health check, a poll or the last step: those follow it
                // as they follow the step-by-step body, at the same `done`.
                let quiet = self.quiet_steps::<TRACED>(k, next_change, to_check, steps);
                if quiet > 0 {
                    self.held_run::<TRACED>(k, quiet, trace.as_deref());
                    to_check -= quiet;
                    k += quiet;
                    if self.step_end::<TRACED>(k, &mut to_check, None, &ends) {
                        break;
                    }
                }
            }
        }
        for l in 0..T::LANES {
            if self.active[l] {
                self.end(l, Status::Ok, None, steps);
            }
        }
    }

    /// What follows the step that leaves `done` updates taken, `to_check` of them before
    /// the next health check: the check (one per prototype control period, and after the
    /// last step) and every [`POLL_STEPS`] steps the poll of `cancel` and the time
    /// limits. True when no lane is left.
    #[inline(always)]
    fn step_end<const TRACED: bool>(
        &mut self,
        done: u64,
        to_check: &mut u64,
        recording: Option<&mut PrototypeTrace>,
        ends: &StepEnds,
    ) -> bool {
        // Health checks once per prototype control period keep them out of the hot path;
        // the lane-wise screen goes to the per-lane check only when a lane may fail.
        if *to_check == 0 || done == ends.steps {
            *to_check = ends.spc;
            if let Some(r) = recording
                && !self.prototype_lane0_healthy()
            {
                r.mark_unhealthy();
            }
            let timed_out = ends.timed_out(self.started);
            if (timed_out || self.suspicious::<TRACED>()) && self.check(done, timed_out) {
                return true;
            }
        }
        // A control period can be many steps: a poll between health checks bounds the
        // time to stop without moving the checks, whose instants the results depend on.
        if done.is_multiple_of(POLL_STEPS) {
            if ends.cancel.load(Ordering::Relaxed) {
                self.cancel_active(done);
                return true;
            }
            if ends.timed_out(self.started) && self.check(done, true) {
                return true;
            }
        }
        false
    }

    /// How many steps from `k` on do nothing but advance the held maps and add the five
    /// state channels: no control instant of a stepped side (`next_change` is the next of
    /// either side) and no pulse edge, up to and including the next health check
    /// (`to_check`), poll or last step, which [`Group::step_end`] then follows as it
    /// follows the loop's body. The other steps go through the body.
    #[inline(always)]
    fn quiet_steps<const TRACED: bool>(
        &self,
        k: u64,
        next_change: u64,
        to_check: u64,
        steps: u64,
    ) -> u64 {
        if k >= steps {
            return 0;
        }
        // The step after which `done` is a multiple of POLL_STEPS polls.
        let to_poll = POLL_STEPS - k % POLL_STEPS;
        let mut quiet = (next_change.max(k) - k)
            .min(to_check)
            .min(steps - k)
            .min(to_poll);
        // A traced prototype is not stepped: its countdown stays put.
        for side in &self.sides[usize::from(TRACED)..] {
            let t = &side.timing;
            quiet = quiet.min(side.to_control);
            for edge in [t.pulse_start_step, t.pulse_end_step] {
                if edge >= k {
                    quiet = quiet.min(edge - k);
                }
            }
        }
        quiet
    }

    /// `quiet` held steps from step `k` on ([`Group::quiet_steps`]), pair by pair: a pair
    /// of each side and its channel's sums stay in registers over the run. The pairs and
    /// the channels are independent and each sum adds its samples in step order, so the
    /// bits are those of stepping both sides whole, step by step.
    #[inline(always)]
    fn held_run<const TRACED: bool>(&mut self, k: u64, quiet: u64, trace: Option<&PrototypeTrace>) {
        if quiet == 0 {
            return;
        }
        let [p, m] = &mut self.sides;
        for b in 0..NQ {
            let inv_scale = self.inv_scale[b];
            let mut sums = self.sums[b];
            let (mut mq, mut mv) = (m.x[b], m.x[b + NQ]);
            let mg = [m.input_term[b], m.input_term[b + NQ]];
            match trace {
                Some(t) if TRACED => {
                    for j in k..k + quiet {
                        m.map.apply_pair_held(b, &mut mq, &mut mv, mg);
                        let cp = T::splat(t.coords(j)[b]);
                        sums.add::<false, false>(cp, mq, inv_scale, None);
                    }
                }
                _ => {
                    let (mut pq, mut pv) = (p.x[b], p.x[b + NQ]);
                    let pg = [p.input_term[b], p.input_term[b + NQ]];
                    for _ in 0..quiet {
                        p.map.apply_pair_held(b, &mut pq, &mut pv, pg);
                        m.map.apply_pair_held(b, &mut mq, &mut mv, mg);
                        sums.add::<false, true>(pq, mq, inv_scale, None);
                    }
                    (p.x[b], p.x[b + NQ]) = (pq, pv);
                }
            }
            (m.x[b], m.x[b + NQ]) = (mq, mv);
            self.sums[b] = sums;
        }
        for side in &mut self.sides[usize::from(TRACED)..] {
            side.to_control -= quiet;
        }
        self.n += quiet;
    }

    /// Adds the thrusts set at step `k`, held for `held` steps, to the thrust channel's sums:
    /// the prototype's from `trace` when `TRACED`, else stepped; `nonneg` when no thruster
    /// noise can make a thrust negative.
    #[inline(always)]
    fn add_held_thrusts<const TRACED: bool>(
        &mut self,
        k: u64,
        held: u64,
        trace: Option<&PrototypeTrace>,
        nonneg: bool,
    ) {
        let [p, m] = &self.sides;
        let count = T::splat(held as f64);
        // A count of 1 is a single sample: the shortcuts skip its product.
        let held_count = (held != 1).then_some(count);
        let inv_scale = self.inv_scale[5];
        // In registers over the thrusters: stored back through `self` at each one, the
        // sums were four stores a thruster.
        let mut sums = self.sums[5];
        if let Some(t) = trace.filter(|_| TRACED) {
            for (tp, tm) in t.thrust_n(k).iter().zip(&m.thrust) {
                sums.add::<true, false>(T::splat(*tp), *tm, inv_scale, held_count);
            }
        } else if nonneg {
            for (tp, tm) in p.thrust.iter().zip(&m.thrust) {
                sums.add::<true, true>(*tp, *tm, inv_scale, held_count);
            }
        } else {
            for (tp, tm) in p.thrust.iter().zip(&m.thrust) {
                sums.add::<false, true>(*tp, *tm, inv_scale, Some(count));
            }
        }
        self.sums[5] = sums;
    }

    /// False when no lane can fail [`Group::check`]: every state finite and within its
    /// bound. Conservative: a lane already masked keeps it true, which only costs time.
    /// A `TRACED` prototype passed every check when it was recorded, so only the model
    /// side is screened then.
    #[inline(always)]
    pub(super) fn suspicious<const TRACED: bool>(&self) -> bool {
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
    pub(super) fn prototype_lane0_healthy(&self) -> bool {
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
    pub(super) fn record(&mut self, done: u64, steps: u64, proto: &[T; 5]) {
        let mut cp = [[0.0; MAX_LANES]; 5];
        for (v, o) in proto.iter().zip(cp.iter_mut()) {
            v.write_lanes(o);
        }
        let cm = self.sides[1].coords_lanes();
        for (l, t) in self.traj.iter_mut().enumerate() {
            if let Some(t) = t
                && self.active[l]
                && (done.is_multiple_of(self.record_every[l]) || done == steps)
            {
                t.t_s.push(done as f64 * self.dt_s[l][0]);
                t.model_t_s.push(done as f64 * self.dt_s[l][1]);
                t.prototype.push(core::array::from_fn(|c| cp[c][l]));
                t.model.push(core::array::from_fn(|c| cm[c][l]));
            }
        }
    }

    /// Finishes every lane that failed a check; true when no lane is left.
    pub(super) fn check(&mut self, done: u64, timed_out: bool) -> bool {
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

    /// Ends every active lane as cancelled after `done` steps.
    fn cancel_active(&mut self, done: u64) {
        for l in 0..T::LANES {
            if self.active[l] {
                let message = format!("cancelled after {done} steps");
                self.end(l, Status::Cancelled, Some(message), done);
            }
        }
    }

    /// Freezes lane `l`'s outcome now and masks it. `always`, so that its lane reads are
    /// compiled with the kernel's instruction set (see [`crate::discretize::StepMap::from_lanes`]).
    #[inline(always)]
    pub(super) fn end(&mut self, l: usize, status: Status, message: Option<String>, done: u64) {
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

    /// Per-lane results, in lane order. By reference: the group is some 14 kB at the
    /// AVX2 width, and moving it here was a copy per group.
    pub(super) fn finish(&mut self, ws: &mut Workspace) -> Vec<PairResult> {
        let spc = self.sides[0].timing.steps_per_control;
        let spc_m = self.sides[1].timing.steps_per_control;
        let [p, m] = &mut self.sides;
        // Each lane's series contiguous, `[side][lane][coordinate][instant]`: the Welch
        // estimates then read slices, and the lane-major recording is read once, in order.
        let transposing = Instant::now();
        let rec = p.recorded.max(m.recorded);
        let mut columns = ws.take_buffer(2 * T::LANES * 5 * rec);
        if rec > 0 {
            let (cp, cm) = columns.split_at_mut(T::LANES * 5 * rec);
            p.columns_into(rec, cp);
            m.columns_into(rec, cm);
        }
        let transpose_share_s = transposing.elapsed().as_secs_f64() / T::LANES as f64;
        let view = |s: usize, l: usize| {
            let block = 5 * rec;
            let at = (s * T::LANES + l) * block;
            let len = [&*p, &*m][s].lane_samples[l];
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
                        &mut ws.welch,
                    )
                });
                PairResult {
                    status: e.status,
                    message: e.message,
                    metrics: e.metrics,
                    stats: RunStats {
                        steps: e.done,
                        control_updates: e.done.div_ceil(spc),
                        control_updates_model: e.done.div_ceil(spc_m),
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
        ws.give_buffer(columns);
        ws.give_buffer(std::mem::take(&mut p.samples));
        ws.give_buffer(std::mem::take(&mut m.samples));
        results
    }
}

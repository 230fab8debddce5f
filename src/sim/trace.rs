//! A prototype's trajectory, recorded once and read by every lane group that runs it.
//!
//! The two sides of a paired run are independent dynamical systems: the prototype never
//! reads the model. Campaigns that grid or disperse the model's factors (λ_t, λ_M, the
//! testbed as built) therefore run one prototype many times; the paper's scenario runs one
//! prototype against every model. When every lane of a group runs the same noise-free
//! prototype, the group reads that prototype's compared coordinates, thrusts and
//! saturation count from a [`PrototypeTrace`] instead of stepping it, and steps only the
//! model.
//!
//! These are the numbers the lanes would compute: a lane's prototype is bit for bit the
//! prototype computed alone, and a trace is keyed by the bits of everything its
//! trajectory depends on ([`super::lanes`] builds the key). A trace is kept only when its
//! prototype stayed finite and within its divergence bound at every health check, so a
//! group that reads it has nothing to check on that side.
//!
//! Noisy prototypes are not traced: each run draws its own streams, and a model under
//! homologous pairing reads the prototype's draws, which a trace would have to carry too.

use crate::real::Real;
use std::collections::VecDeque;
use std::sync::Arc;

/// Longest prototype traced (plant updates): 2.6 MB of coordinates. Longer runs step
/// their prototype as usual, so that a worker's traces stay within about 11 MB.
pub(crate) const MAX_TRACE_STEPS: u64 = 1 << 16;

/// Traces a worker keeps.
const CACHED_TRACES: usize = 4;

/// Keys a worker remembers having seen once: a key is traced the second time a group
/// brings it, so that a campaign whose prototypes never repeat records nothing.
const SEEN_KEYS: usize = 16;

/// A noise-free prototype's compared quantities over a whole run.
#[derive(Debug)]
pub(crate) struct PrototypeTrace {
    steps: u64,
    /// Plant updates per control period.
    steps_per_control: u64,
    /// Thrusters per control instant.
    thrusters: usize,
    /// (x, y, φ, x1, x2) after each plant update k.
    coords: Vec<[f64; 5]>,
    /// The thrusts set at control instant c, held over updates c·spc … (c + 1)·spc − 1:
    /// `thrusters` values per instant.
    thrust_n: Vec<f64>,
    /// Saturation hits summed over control instants 0 … c.
    clipped: Vec<f64>,
    /// max |c'| of (x, y, φ, x1, x2) and max T' over the updates recorded so far.
    peaks: [f64; 6],
    /// False once the prototype failed a health check while recorded.
    healthy: bool,
}

impl PrototypeTrace {
    /// An empty trace with room for a whole run, so that recording allocates nothing in
    /// the stepping loop.
    pub(crate) fn with_capacity(steps: u64, steps_per_control: u64, thrusters: usize) -> Self {
        let instants = steps.div_ceil(steps_per_control) as usize;
        Self {
            steps,
            steps_per_control,
            thrusters,
            coords: Vec::with_capacity(steps as usize),
            thrust_n: Vec::with_capacity(instants * thrusters),
            clipped: Vec::with_capacity(instants),
            peaks: [0.0; 6],
            healthy: true,
        }
    }

    /// (x, y, φ, x1, x2) after plant update `k`.
    #[inline(always)]
    pub(crate) fn coords(&self, k: u64) -> &[f64; 5] {
        &self.coords[k as usize]
    }

    /// The thrusts held during plant update `k` (N).
    #[inline(always)]
    pub(crate) fn thrust_n(&self, k: u64) -> &[f64] {
        let at = (k / self.steps_per_control) as usize * self.thrusters;
        &self.thrust_n[at..at + self.thrusters]
    }

    /// Saturation hits after `done` plant updates: those of the control instants among
    /// updates 0 … done − 1.
    pub(crate) fn clipped_after(&self, done: u64) -> f64 {
        match done {
            0 => 0.0,
            d => self.clipped[((d - 1) / self.steps_per_control) as usize],
        }
    }

    /// The prototype's peaks after `done` plant updates, channels (x, y, φ, x1, x2,
    /// thrust): what a group stepping this prototype would hold in its metric sums then,
    /// max |c'| over the updates and max T' over the control instants among them (thrusts
    /// without noise are ≥ 0). The sums take the same maxima in another order, with the
    /// held thrusts repeated, and a running maximum that starts at +0 has the same bits in
    /// any order: the values are finite, and only ±0 compare equal with different bits,
    /// which never displace the starting +0.
    ///
    /// A whole run's peaks are kept as it is recorded; a lane that ended early (its model
    /// failed) scans the updates it ran.
    pub(crate) fn peaks_after(&self, done: u64) -> [f64; 6] {
        if done == self.steps {
            return self.peaks;
        }
        let mut p = [0.0; 6];
        for c in &self.coords[..done as usize] {
            Self::add_coords(&mut p, c);
        }
        let instants = done.div_ceil(self.steps_per_control) as usize;
        for t in &self.thrust_n[..instants * self.thrusters] {
            p[5] = p[5].max_acc(*t);
        }
        p
    }

    /// max |c| per coordinate into `p`, as the metric sums take it.
    fn add_coords(p: &mut [f64; 6], c: &[f64; 5]) {
        for (p, v) in p.iter_mut().zip(c) {
            *p = p.max_acc(v.abs());
        }
    }

    /// Records lane 0 of update `k`'s coordinates, and of `thrust_n` and the running
    /// saturation count when `k` is a control instant (they are ignored otherwise).
    #[inline(always)]
    pub(crate) fn push<T: Real>(&mut self, k: u64, coords: &[T; 5], thrust_n: &[T], clipped: T) {
        let mut c = [0.0; 5];
        for (c, v) in c.iter_mut().zip(coords) {
            *c = v.lane(0);
        }
        Self::add_coords(&mut self.peaks, &c);
        self.coords.push(c);
        if k.is_multiple_of(self.steps_per_control) {
            for t in thrust_n {
                let t = t.lane(0);
                self.peaks[5] = self.peaks[5].max_acc(t);
                self.thrust_n.push(t);
            }
            self.clipped.push(clipped.lane(0));
        }
    }

    /// The recorded prototype failed a health check: the trace will not be kept.
    pub(crate) fn mark_unhealthy(&mut self) {
        self.healthy = false;
    }

    /// Every update recorded and every health check passed.
    pub(crate) fn is_complete(&self) -> bool {
        self.healthy && self.coords.len() as u64 == self.steps
    }
}

/// What a group does with its prototype side.
pub(crate) enum Plan {
    /// Step it in the lanes: its lanes' prototypes differ or are noisy, or the key is new.
    Step,
    /// Step it and record lane 0 (every lane is the same prototype) under this key.
    Record(Vec<u64>, PrototypeTrace),
    /// Read it from this trace.
    Replay(Arc<PrototypeTrace>),
}

/// A worker's traces, oldest overwritten first, and the keys seen once, oldest first.
#[derive(Debug, Default)]
pub(crate) struct Traces {
    traces: Vec<(Vec<u64>, Arc<PrototypeTrace>)>,
    next: usize,
    seen: VecDeque<Vec<u64>>,
}

impl Traces {
    /// The plan for a group whose every lane runs the prototype keyed `key`: replay a kept
    /// trace, record one if this key came before (a recording that is not kept starts the
    /// count again), or step and remember the key.
    pub(crate) fn plan(
        &mut self,
        key: Vec<u64>,
        steps: u64,
        steps_per_control: u64,
        thrusters: usize,
    ) -> Plan {
        // Room for every key and trace at the first group: the cache allocates once per
        // worker (`tests/it/sim/alloc_free.rs` counts a campaign's allocations).
        if self.seen.capacity() < SEEN_KEYS {
            self.seen.reserve_exact(SEEN_KEYS);
            self.traces.reserve_exact(CACHED_TRACES);
        }
        if let Some((_, t)) = self.traces.iter().find(|(k, _)| *k == key) {
            return Plan::Replay(t.clone());
        }
        if let Some(at) = self.seen.iter().position(|k| *k == key) {
            self.seen.remove(at);
            let trace = PrototypeTrace::with_capacity(steps, steps_per_control, thrusters);
            return Plan::Record(key, trace);
        }
        if self.seen.len() == SEEN_KEYS {
            self.seen.pop_front();
        }
        self.seen.push_back(key);
        Plan::Step
    }

    /// Keeps `trace` for later groups, when it is complete.
    pub(crate) fn keep(&mut self, key: Vec<u64>, trace: PrototypeTrace) {
        if !trace.is_complete() {
            return;
        }
        let entry = (key, Arc::new(trace));
        if self.traces.len() < CACHED_TRACES {
            self.traces.push(entry);
        } else {
            self.traces[self.next] = entry;
            self.next = (self.next + 1) % CACHED_TRACES;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Thrusts and saturation counts are indexed by control instant, coordinates by update.
    #[test]
    fn a_trace_is_read_back_by_update_and_by_control_instant() {
        let mut t = PrototypeTrace::with_capacity(7, 3, 2);
        for k in 0..7u64 {
            let c = [k as f64, 0.0, 0.0, 0.0, -(k as f64)];
            let instant = (k / 3) as f64;
            t.push(k, &c, &[instant, 10.0 + instant], 2.0 * instant + 1.0);
        }
        assert!(t.is_complete());
        assert_eq!(t.coords(4)[0], 4.0);
        assert_eq!(t.coords(6)[4], -6.0);
        // Instants at updates 0, 3, 6; update 5 holds instant 1's thrusts.
        assert_eq!(t.thrust_n(5), &[1.0, 11.0]);
        assert_eq!(t.thrust_n(6), &[2.0, 12.0]);
        // After 3 updates only instant 0 has run; after 4, instants 0 and 1.
        assert_eq!(t.clipped_after(0), 0.0);
        assert_eq!(t.clipped_after(3), 1.0);
        assert_eq!(t.clipped_after(4), 3.0);
        assert_eq!(t.clipped_after(7), 5.0);
        // Peaks: the coordinates' up to the last update, the thrusts' up to its instant;
        // the whole run's kept as recorded, the others scanned.
        assert_eq!(t.peaks_after(0), [0.0; 6]);
        assert_eq!(t.peaks_after(3), [2.0, 0.0, 0.0, 0.0, 2.0, 10.0]);
        assert_eq!(t.peaks_after(4), [3.0, 0.0, 0.0, 0.0, 3.0, 11.0]);
        assert_eq!(t.peaks_after(7), [6.0, 0.0, 0.0, 0.0, 6.0, 12.0]);
        t.mark_unhealthy();
        assert!(!t.is_complete());
    }

    /// A key is stepped the first time, recorded the second, replayed once kept; an
    /// incomplete trace is not kept.
    #[test]
    fn a_key_is_recorded_on_its_second_group_and_replayed_after() {
        let mut traces = Traces::default();
        let key = vec![u64::MAX - 7, 42];
        assert!(matches!(traces.plan(key.clone(), 2, 1, 1), Plan::Step));
        let Plan::Record(k, mut t) = traces.plan(key.clone(), 2, 1, 1) else {
            panic!("the second group records");
        };
        t.push(0, &[1.0; 5], &[0.5], 0.0);
        traces.keep(k, t);
        assert!(
            matches!(traces.plan(key.clone(), 2, 1, 1), Plan::Step),
            "an incomplete trace is not kept, and the key counts from the start"
        );
        let Plan::Record(k, mut t) = traces.plan(key.clone(), 2, 1, 1) else {
            panic!("the key's next group records again");
        };
        t.push(0, &[1.0; 5], &[0.5], 0.0);
        t.push(1, &[2.0; 5], &[0.25], 1.0);
        traces.keep(k, t);
        let Plan::Replay(t) = traces.plan(key, 2, 1, 1) else {
            panic!("a kept trace is replayed");
        };
        assert_eq!(t.coords(1), &[2.0; 5]);
        assert_eq!(t.thrust_n(1), &[0.25]);
    }
}

//! Lanes of paired runs advanced in lock-step through one generic kernel.
//!
//! A lane is one paired run; a lane value ([`Real`]) holds the same quantity of `T::LANES`
//! runs, each with its own parameters (plant, gains, allocator, scale factors), noise
//! streams and status. The kernel (`Group`) is written once over `T`: `T = f64` is the
//! scalar path, and the SIMD types of `real::simd` run 4 (AVX2) or 8 (AVX-512)
//! runs per instruction. Every lane performs the operations of the scalar path in the same
//! order, so lane k's result is bit for bit the result of that run computed alone
//! (`tests/it/sim/lanes.rs`).
//!
//! Per step k of each side, as in the reference loop ([`super::reference`]):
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
//! (`tests/it/sim/alloc_free.rs`).

mod delay;
mod group;
mod noise;
mod prep;
mod probe;
mod side;
#[cfg(test)]
mod tests;

pub use probe::SteppingProbe;

use super::trace::{self, Plan};
use super::{PairResult, PairSetup, Workspace};
use crate::discretize::Integrator;
use crate::real::Real;
use group::Group;
use prep::{Prep, prepare};
use std::sync::atomic::AtomicBool;

/// A flag that is never raised, for runs that cannot be cancelled.
static NEVER: AtomicBool = AtomicBool::new(false);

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

/// Runs one group of `T::LANES` prepared runs: gather, loop, scatter. `plan` is what to do
/// with the prototype side ([`super::trace`]); `cancel` raised ends the group's active
/// lanes as [`super::Status::Cancelled`].
#[inline(always)]
fn run_group<T: Real>(
    preps: Vec<Prep>,
    plan: &mut Plan,
    ws: &mut Workspace,
    cancel: &AtomicBool,
) -> Vec<PairResult> {
    let mut g = Group::<T>::new(preps, ws);
    g.run(plan, cancel);
    g.finish(ws)
}

crate::real::fma_dispatch! {
    /// [`run_group`] on the scalar path: compiled with FMA where the CPU has it, so that
    /// [`Real::mul_add`] is one instruction instead of a call into libm. Both give the
    /// same correctly rounded result.
    fn run_group_scalar(
        preps: Vec<Prep>,
        plan: &mut Plan,
        ws: &mut Workspace,
        cancel: &AtomicBool,
    ) -> Vec<PairResult> {
        run_group::<f64>(preps, plan, ws, cancel)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_group_avx2(
    preps: Vec<Prep>,
    plan: &mut Plan,
    ws: &mut Workspace,
    cancel: &AtomicBool,
) -> Vec<PairResult> {
    run_group::<crate::real::simd::F64x4>(preps, plan, ws, cancel)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn run_group_avx512(
    preps: Vec<Prep>,
    plan: &mut Plan,
    ws: &mut Workspace,
    cancel: &AtomicBool,
) -> Vec<PairResult> {
    run_group::<crate::real::simd::F64x8>(preps, plan, ws, cancel)
}

/// What a group of `preps` does with its prototype side: step it unless every lane runs
/// one traceable prototype, and then what the worker's traces say
/// ([`trace::Traces::plan`]).
fn plan(preps: &[Prep], prototypes: Prototypes, traces: &mut trace::Traces) -> Plan {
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
    traces.plan(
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
fn run_at(
    width: LaneWidth,
    preps: Vec<Prep>,
    plan: &mut Plan,
    ws: &mut Workspace,
    cancel: &AtomicBool,
) -> Vec<PairResult> {
    assert!(width.is_available(), "{} is not available", width.as_str());
    match width {
        LaneWidth::Scalar => run_group_scalar(preps, plan, ws, cancel),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: checked above.
        LaneWidth::Avx2 => unsafe { run_group_avx2(preps, plan, ws, cancel) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: checked above.
        LaneWidth::Avx512 => unsafe { run_group_avx512(preps, plan, ws, cancel) },
        #[cfg(not(target_arch = "x86_64"))]
        _ => unreachable!("no SIMD width is available off x86_64"),
    }
}

/// Runs one group at `width`, tracing its prototype as the worker's traces say.
fn dispatch(
    width: LaneWidth,
    preps: Vec<Prep>,
    prototypes: Prototypes,
    ws: &mut Workspace,
    cancel: &AtomicBool,
) -> Vec<PairResult> {
    let mut plan = plan(&preps, prototypes, &mut ws.traces);
    let results = run_at(width, preps, &mut plan, ws, cancel);
    if let Plan::Record(key, trace) = plan {
        ws.traces.keep(key, trace);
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

/// Runs one paired run alone: the lane kernel at width 1 (`T = f64`), its prototype
/// stepped, with a workspace of its own. The same run in a SIMD lane gives the same bits.
pub fn run_pair(setup: &PairSetup, integrator: Integrator) -> PairResult {
    let ws = &mut Workspace::default();
    match prepare(setup, integrator, &mut ws.maps) {
        Ok(p) => run_group_scalar(vec![p], &mut Plan::Step, ws, &NEVER)
            .pop()
            .expect("one lane"),
        Err(invalid) => *invalid,
    }
}

/// Runs every setup at the widest lane width of this CPU with this thread's workspace,
/// tracing shared prototypes ([`Prototypes::Traced`]); results in input order.
pub fn run_pairs(setups: &[PairSetup], integrator: Integrator) -> Vec<PairResult> {
    run_pairs_until(setups, integrator, &NEVER)
}

/// [`run_pairs`], stopping when `cancel` is raised: the runs then unfinished end as
/// [`super::Status::Cancelled`] within [`POLL_STEPS`] steps.
pub fn run_pairs_until(
    setups: &[PairSetup],
    integrator: Integrator,
    cancel: &AtomicBool,
) -> Vec<PairResult> {
    Workspace::with_thread(|ws| {
        let (width, prototypes) = (LaneWidth::detect(), Prototypes::Traced);
        run_pairs_in(ws, setups, integrator, width, prototypes, cancel)
    })
    .expect("detected width is available")
}

pub use group::POLL_STEPS;

/// Runs sharing one [`Prep::key`], with their input positions.
type KeyedGroup = ([u64; 16], Vec<(usize, Prep)>);

/// Runs every setup at `width` with `prototypes` traced or stepped, using the worker's
/// `ws`, or `None` when this CPU lacks the width; results in input order.
///
/// Runs that cannot start are reported as [`super::Status::Invalid`] without entering a
/// lane. The others are grouped by their loop structure (timing, thruster count, noise
/// sources), in input order, and each group runs in chunks of `width.lanes()`; a short last
/// chunk is padded with copies of its first run, whose results are dropped. A lane's result
/// does not depend on its neighbours, so grouping and padding change no result.
pub fn run_pairs_at(
    ws: &mut Workspace,
    setups: &[PairSetup],
    integrator: Integrator,
    width: LaneWidth,
    prototypes: Prototypes,
) -> Option<Vec<PairResult>> {
    run_pairs_in(ws, setups, integrator, width, prototypes, &NEVER)
}

/// [`run_pairs_at`], stopping when `cancel` is raised (see [`run_pairs_until`]).
fn run_pairs_in(
    ws: &mut Workspace,
    setups: &[PairSetup],
    integrator: Integrator,
    width: LaneWidth,
    prototypes: Prototypes,
    cancel: &AtomicBool,
) -> Option<Vec<PairResult>> {
    if !width.is_available() {
        return None;
    }
    let lanes = width.lanes();
    let mut out: Vec<Option<PairResult>> = (0..setups.len()).map(|_| None).collect();
    let mut groups: Vec<KeyedGroup> = Vec::new();
    for (i, s) in setups.iter().enumerate() {
        match prepare(s, integrator, &mut ws.maps) {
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
                let copy = prepare(&setups[ids[0]], integrator, &mut ws.maps);
                preps.push(copy.expect("prepared once"));
            }
            for (i, r) in ids
                .iter()
                .zip(dispatch(width, preps, prototypes, ws, cancel))
            {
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

//! A scalar run split into its phases, so that a test can watch the stepping loop alone.

use super::group::Group;
use super::prep::{Prep, prepare};
use super::run_group_scalar;
use crate::discretize::Integrator;
use crate::sim::trace::{Plan, PrototypeTrace};
use crate::sim::{PairResult, PairSetup, Workspace};
use std::sync::Arc;

/// A scalar run split into its phases, with a workspace of its own.
pub struct SteppingProbe {
    group: Group<f64>,
    plan: Plan,
    ws: Workspace,
}

impl SteppingProbe {
    /// Sets the run up (this allocates), or says why it cannot start.
    pub fn new(setup: &PairSetup, integrator: Integrator) -> Result<Self, Box<PairResult>> {
        Self::with_plan(setup, integrator, Workspace::default(), |_| Plan::Step)
    }

    /// [`SteppingProbe::new`], with the loop recording the prototype into a trace (when it
    /// can be traced: noise-free).
    pub fn recording(setup: &PairSetup, integrator: Integrator) -> Result<Self, Box<PairResult>> {
        Self::with_plan(
            setup,
            integrator,
            Workspace::default(),
            Self::recording_plan,
        )
    }

    /// [`SteppingProbe::new`], with the prototype read from a trace that a first run of the
    /// same setup recorded here, outside the probed loop (when it can be traced).
    pub fn traced(setup: &PairSetup, integrator: Integrator) -> Result<Self, Box<PairResult>> {
        let mut ws = Workspace::default();
        let mut plan = Self::recording_plan(&prepare(setup, integrator, &mut ws.maps)?);
        if let Plan::Record(..) = plan {
            let first = prepare(setup, integrator, &mut ws.maps)?;
            run_group_scalar(vec![first], &mut plan, &mut ws, &super::NEVER);
        }
        Self::with_plan(setup, integrator, ws, |_| match plan {
            Plan::Record(_, t) if t.is_complete() => Plan::Replay(Arc::new(t)),
            _ => Plan::Step,
        })
    }

    /// True when the probed loop records or reads a trace.
    pub fn uses_trace(&self) -> bool {
        !matches!(self.plan, Plan::Step)
    }

    /// The plan that records `p`'s prototype, when it can be traced.
    pub(super) fn recording_plan(p: &Prep) -> Plan {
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
        mut ws: Workspace,
        plan: impl FnOnce(&Prep) -> Plan,
    ) -> Result<Self, Box<PairResult>> {
        let p = prepare(setup, integrator, &mut ws.maps)?;
        let plan = plan(&p);
        Ok(Self {
            group: Group::new(vec![p], &mut ws),
            plan,
            ws,
        })
    }

    /// The stepping loop, the part that must not allocate. (A lane that fails formats its
    /// status message when it fails; a run that ends `ok` allocates nothing here.)
    pub fn run(&mut self) {
        self.group.run(&mut self.plan, &super::NEVER);
    }

    /// The result.
    pub fn finish(mut self) -> PairResult {
        self.group.finish(&mut self.ws).pop().expect("one lane")
    }
}

//! A finished run, what was asked and what came out, and the [`Sink`] such records go to.
//!
//! The engine builds records and hands them to a sink; [`crate::dataset`] turns them into
//! rows. This module sits between the two so that neither imports the other's caller.

use crate::campaign::RunSpec;
use crate::sim::PairResult;

/// One finished run: what was asked and what came out.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// The run.
    pub run: RunSpec,
    /// λ_M, λ_x, λ_x1, λ_t of the run (after axis values).
    pub lambda: [f64; 4],
    /// The run's noise seed.
    pub noise_seed: u64,
    /// The run's noise pairing.
    pub noise_pairing: crate::noise::Pairing,
    /// The run's designed testbed, when the campaign declares one.
    pub testbed: Option<crate::testbed::TestbedSetup>,
    /// Largest relative departure of the model from the laws (see
    /// [`crate::audit::pi_max_rel_error`]); NaN when the run could not be set up.
    pub pi_max_rel_error: f64,
    /// Its result.
    pub result: PairResult,
}

/// Where finished runs go. A sink runs on the writer thread, hence `Send`.
pub trait Sink: Send {
    /// Receives finished runs in run_id order.
    fn accept(
        &mut self,
        records: &[RunRecord],
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>>;
}

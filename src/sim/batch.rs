//! Running a whole campaign: runs in parallel on a rayon pool, results handed in run_id
//! order to one [`Sink`] on its own writer thread.
//!
//! Runs are processed in chunks: a chunk is computed in parallel, then sent through a
//! bounded channel to the writer thread, which hands it to the sink while the next chunk
//! is computed. Memory is bounded by the chunk size times the channel capacity, the output
//! is ordered and identical for any thread count, and the sink (the only place that
//! writes) never runs concurrently.

use super::{PairResult, Status, run_pair};
use crate::campaign::{Campaign, RunSpec};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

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
    pub testbed: Option<crate::campaign::TestbedSetup>,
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

/// Options of a campaign run.
#[derive(Debug, Clone, Copy)]
pub struct BatchOptions {
    /// Runs per chunk (bounded memory between workers and the sink).
    pub chunk: usize,
    /// Stop after the first chunk that holds a failed run.
    pub fail_fast: bool,
    /// Wall-time limit per run, overriding the campaign's `run_time_limit_s`.
    pub time_limit: Option<std::time::Duration>,
    /// Chunks that may wait for the writer (default: 2). With the chunk being computed,
    /// at most `queue + 2` chunks are in memory.
    pub queue: usize,
}

impl Default for BatchOptions {
    fn default() -> Self {
        Self {
            chunk: 1024,
            fail_fast: false,
            time_limit: None,
            queue: 2,
        }
    }
}

/// What a campaign run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    /// Runs finished, per status.
    pub per_status: BTreeMap<Status, u64>,
    /// Runs finished in all.
    pub runs: u64,
    /// True when the run stopped early (fail-fast or cancellation).
    pub stopped_early: bool,
}

impl Summary {
    /// True when every run is `ok`.
    pub fn all_ok(&self) -> bool {
        self.per_status
            .iter()
            .all(|(s, n)| *s == Status::Ok || *n == 0)
    }
}

/// Error from a campaign run: only the sink can fail it.
#[derive(Debug, thiserror::Error)]
#[error("writing results failed: {0}")]
pub struct SinkFailed(#[source] pub Box<dyn std::error::Error + Send + Sync>);

/// Computes one run.
pub fn run_one(campaign: &Campaign, run: RunSpec) -> RunRecord {
    run_one_with(campaign, run, None)
}

/// Computes one run; `time_limit` overrides the campaign's limit when given.
pub fn run_one_with(
    campaign: &Campaign,
    run: RunSpec,
    time_limit: Option<std::time::Duration>,
) -> RunRecord {
    let params = campaign.params(&run);
    let (result, testbed, pi) = match campaign.setup(&run) {
        Ok(mut setup) => {
            if time_limit.is_some() {
                setup.time_limit = time_limit;
            }
            let pi = crate::audit::pi_max_rel_error(&setup);
            (run_pair(&setup), setup.testbed, pi)
        }
        Err(e) => (PairResult::invalid(e.to_string()), None, f64::NAN),
    };
    RunRecord {
        run,
        lambda: params.lambda,
        noise_seed: params.noise_seed,
        noise_pairing: params.noise_pairing,
        testbed,
        pi_max_rel_error: pi,
        result,
    }
}

/// Runs per parallel task: two AVX-512 groups of 8, so lanes fill and tasks stay small.
const LANE_BLOCK: usize = 16;

/// Computes consecutive runs together on the lane kernel ([`super::lanes::run_pairs`]).
///
/// A run's result does not depend on which runs share its lanes, so this gives exactly
/// [`run_one`]'s records.
///
/// `time_limit` overrides the campaign's per-run limit when given.
pub fn run_block(
    campaign: &Campaign,
    ids: &[u64],
    time_limit: Option<std::time::Duration>,
) -> Vec<RunRecord> {
    let runs: Vec<RunSpec> = ids.iter().map(|&id| campaign.run(id)).collect();
    let setups: Vec<_> = runs
        .iter()
        .map(|r| {
            campaign.setup(r).map(|mut s| {
                if time_limit.is_some() {
                    s.time_limit = time_limit;
                }
                s
            })
        })
        .collect();
    let ok: Vec<super::PairSetup> = setups
        .iter()
        .filter_map(|s| s.as_ref().ok().cloned())
        .collect();
    let mut results = super::lanes::run_pairs(&ok, campaign.integrator).into_iter();
    runs.into_iter()
        .zip(setups)
        .map(|(run, setup)| {
            let params = campaign.params(&run);
            let (result, testbed, pi) = match setup {
                Ok(setup) => {
                    let pi = crate::audit::pi_max_rel_error(&setup);
                    let r = results.next().expect("one result per valid setup");
                    (r, setup.testbed, pi)
                }
                Err(e) => (PairResult::invalid(e.to_string()), None, f64::NAN),
            };
            RunRecord {
                run,
                lambda: params.lambda,
                noise_seed: params.noise_seed,
                noise_pairing: params.noise_pairing,
                testbed,
                pi_max_rel_error: pi,
                result,
            }
        })
        .collect()
}

/// Runs the given run_ids (ascending) of `campaign` on the current rayon pool.
///
/// `progress` is called from the caller's thread after each chunk with the number of runs
/// computed so far; `cancel` stops the run between chunks. Every chunk computed before
/// the stop reaches the sink, so a graceful stop loses no finished run. The sink is not
/// finished here: the caller commits it, which lets it decide what a stop means.
pub fn run_campaign(
    campaign: &Campaign,
    run_ids: &[u64],
    options: &BatchOptions,
    sink: &mut dyn Sink,
    progress: &mut dyn FnMut(u64),
    cancel: &AtomicBool,
) -> Result<Summary, SinkFailed> {
    let mut summary = Summary::default();
    let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<RunRecord>>(options.queue);
    std::thread::scope(|scope| {
        let writer = scope.spawn(move || -> Result<(), SinkFailed> {
            for records in rx {
                sink.accept(&records).map_err(SinkFailed)?;
            }
            Ok(())
        });
        for chunk in run_ids.chunks(options.chunk.max(1)) {
            if cancel.load(Ordering::Relaxed) {
                summary.stopped_early = true;
                break;
            }
            let records: Vec<RunRecord> = chunk
                .par_chunks(LANE_BLOCK)
                .flat_map_iter(|ids| run_block(campaign, ids, options.time_limit))
                .collect();
            let mut failed = false;
            for r in &records {
                *summary.per_status.entry(r.result.status).or_default() += 1;
                failed |= r.result.status != Status::Ok;
            }
            summary.runs += records.len() as u64;
            if tx.send(records).is_err() {
                // The writer stopped on an error, which `join` reports below.
                break;
            }
            progress(summary.runs);
            if failed && options.fail_fast {
                summary.stopped_early = summary.runs < run_ids.len() as u64;
                break;
            }
        }
        drop(tx);
        writer.join().expect("the writer thread does not panic")
    })?;
    Ok(summary)
}

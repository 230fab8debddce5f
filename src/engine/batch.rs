//! Running a whole campaign: runs in parallel on a rayon pool, results handed in run_id
//! order to one [`Sink`] on its own writer thread.
//!
//! A run's parameters are derived once: its setup and its record both come from them,
//! and its departure from the laws ([`crate::audit::pi_max_rel_error`]) is measured here,
//! so the simulation knows neither campaigns nor the audit.
//!
//! Runs are processed in chunks: a chunk is computed in parallel, then sent through a
//! bounded channel to the writer thread, which hands it to the sink while the next chunk
//! is computed. Memory is bounded by the chunk size times the channel capacity, the output
//! is ordered and identical for any thread count, and the sink (the only place that
//! writes) never runs concurrently.

use super::setup::CampaignSetup;
use crate::campaign::{Campaign, ParamError, Params, RunSpec};
pub use crate::record::{RunRecord, Sink};
use crate::sim::{PairResult, PairSetup, Status, run_pair};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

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
    let prepared = Prepared::new(campaign, run, time_limit);
    let result = (prepared.setup.as_ref().ok()).map(|s| run_pair(s, campaign.integrator));
    prepared.record(result)
}

/// A run with its setup (or why it has none), derived once from its parameters, and the
/// few of them its record shows.
struct Prepared {
    run: RunSpec,
    lambda: [f64; 4],
    noise_seed: u64,
    noise_pairing: crate::noise::Pairing,
    setup: Result<PairSetup, ParamError>,
}

impl Prepared {
    fn new(campaign: &Campaign, run: RunSpec, time_limit: Option<std::time::Duration>) -> Self {
        let params = campaign.params(&run);
        Self::with_params(campaign, run, params, time_limit)
    }

    fn with_params(
        campaign: &Campaign,
        run: RunSpec,
        params: Params,
        time_limit: Option<std::time::Duration>,
    ) -> Self {
        let setup = campaign.setup_params(&params).map(|mut s| {
            if time_limit.is_some() {
                s.time_limit = time_limit;
            }
            s
        });
        Self {
            run,
            lambda: params.lambda,
            noise_seed: params.noise_seed,
            noise_pairing: params.noise_pairing,
            setup,
        }
    }

    /// The record of this run, given its result (`None` exactly when it has no setup).
    fn record(self, result: Option<PairResult>) -> RunRecord {
        self.audit().0.record(result)
    }

    /// What the record needs, with the setup's departure from the laws
    /// ([`crate::audit::pi_max_rel_error`]) measured, and the setup itself: it can then go
    /// to the kernel by value.
    fn audit(self) -> (Audited, Option<PairSetup>) {
        let (outcome, setup) = match self.setup {
            Ok(s) => {
                let pi = crate::audit::pi_max_rel_error(
                    &s.prototype.scenario,
                    &s.model.scenario,
                    &s.factors,
                );
                (Ok((pi, s.testbed.clone())), Some(s))
            }
            Err(e) => (Err(e.to_string()), None),
        };
        let head = Audited {
            run: self.run,
            lambda: self.lambda,
            noise_seed: self.noise_seed,
            noise_pairing: self.noise_pairing,
            outcome,
        };
        (head, setup)
    }
}

/// What a run's record keeps of its parameters and its audited setup.
struct Audited {
    run: RunSpec,
    lambda: [f64; 4],
    noise_seed: u64,
    noise_pairing: crate::noise::Pairing,
    /// π_max_rel_error and the testbed, or why the run has no setup.
    outcome: Result<(f64, Option<crate::testbed::TestbedSetup>), String>,
}

impl Audited {
    /// The record, given the result (`None` exactly when the run has no setup).
    fn record(self, result: Option<PairResult>) -> RunRecord {
        let (result, testbed, pi) = match self.outcome {
            Ok((pi, testbed)) => (result.expect("one result per valid setup"), testbed, pi),
            Err(e) => (PairResult::invalid(e), None, f64::NAN),
        };
        let result = flag_non_finite(result, pi);
        RunRecord {
            run: self.run,
            lambda: self.lambda,
            noise_seed: self.noise_seed,
            noise_pairing: self.noise_pairing,
            testbed,
            pi_max_rel_error: pi,
            result,
        }
    }
}

/// `r`, or, when it finished `ok` with a metric that is NaN or ±∞, `r` as
/// [`Status::NonFinite`] with a message naming the first such column: the last line of
/// defence of the invariant that an `ok` row has only finite metrics
/// (`schemas/metrics.md`), behind the checks at load.
fn flag_non_finite(mut r: PairResult, pi_max_rel_error: f64) -> PairResult {
    if r.status != Status::Ok {
        return r;
    }
    let pi =
        (!pi_max_rel_error.is_finite()).then(|| ("pi_max_rel_error".to_string(), pi_max_rel_error));
    let bad = pi.or_else(|| crate::metrics::first_non_finite(&r.metrics, r.noise.as_ref()));
    if let Some((column, value)) = bad {
        r.status = Status::NonFinite;
        r.message = Some(format!(
            "the run finished but its metric {column} = {value} is not finite: the inputs \
             leave it undefined (e.g. a channel the prototype never moves while the model \
             does); change the run's parameters"
        ));
    }
    r
}

/// Runs per parallel task: two AVX-512 groups of 8, so lanes fill and tasks stay small.
const LANE_BLOCK: usize = 16;

/// Computes consecutive runs together on the lane kernel ([`crate::sim::lanes::run_pairs`]).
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
    run_block_until(campaign, ids, time_limit, &AtomicBool::new(false))
}

/// [`run_block`], stopping when `cancel` is raised: a run cancelled before its end (or
/// not started) has no record, since it is not done and a resume computes it again.
pub fn run_block_until(
    campaign: &Campaign,
    ids: &[u64],
    time_limit: Option<std::time::Duration>,
    cancel: &AtomicBool,
) -> Vec<RunRecord> {
    if cancel.load(Ordering::Relaxed) {
        return Vec::new();
    }
    let prepared: Vec<Prepared> = ids
        .iter()
        .map(|&id| Prepared::new(campaign, campaign.run(id), time_limit))
        .collect();
    run_prepared(campaign, prepared, cancel)
}

/// Computes runs whose parameters the caller built (a tolerance probe: a run's parameters
/// with some values moved), together on the lane kernel as [`run_block`] computes a
/// campaign's own runs. `run` gives each record its id and axis values.
pub fn run_params_block(campaign: &Campaign, runs: Vec<(RunSpec, Params)>) -> Vec<RunRecord> {
    let prepared = runs
        .into_iter()
        .map(|(run, params)| Prepared::with_params(campaign, run, params, None))
        .collect();
    run_prepared(campaign, prepared, &AtomicBool::new(false))
}

/// The records of `prepared`, stepped together; those cancelled before their end are left out.
fn run_prepared(
    campaign: &Campaign,
    prepared: Vec<Prepared>,
    cancel: &AtomicBool,
) -> Vec<RunRecord> {
    // Moved, not cloned: each record keeps only its parameters' few values, its audit
    // and its testbed.
    let mut ok = Vec::with_capacity(prepared.len());
    let heads: Vec<Audited> = prepared
        .into_iter()
        .map(|p| {
            let (head, setup) = p.audit();
            ok.extend(setup);
            head
        })
        .collect();
    let mut results = crate::sim::run_pairs_until(&ok, campaign.integrator, cancel).into_iter();
    heads
        .into_iter()
        .map(|h| {
            let result = h.outcome.is_ok().then(|| results.next()).flatten();
            h.record(result)
        })
        .filter(|r| r.result.status != Status::Cancelled)
        .collect()
}

/// `chunk`'s run ids with the runs that likely share a prototype made adjacent (stably,
/// by [`crate::campaign::Params::prototype_hash`]), or `None` when the order stays.
///
/// A lane group reads a prototype from a trace only when all its lanes run it
/// (`sim::lanes`), so a campaign whose model factors vary fastest would otherwise never
/// trace. Noisy prototypes are never traced, so a noisy campaign keeps its order. The
/// results do not depend on which runs share a group, and the caller restores run_id
/// order before the sink sees them.
fn by_prototype(campaign: &Campaign, chunk: &[u64]) -> Option<Vec<u64>> {
    if campaign.noise.is_some() {
        return None;
    }
    let mut keyed: Vec<(u64, u64)> = chunk
        .iter()
        .map(|&id| (campaign.params(&campaign.run(id)).prototype_hash(), id))
        .collect();
    // Stable: runs of one prototype keep their run_id order.
    keyed.sort_by_key(|&(hash, _)| hash);
    // Only a prototype with a block's worth of runs can fill lane groups; without one the
    // order stays, and with it the runs that share plants, and so step maps.
    let fills = keyed
        .chunk_by(|a, b| a.0 == b.0)
        .any(|runs| runs.len() >= LANE_BLOCK);
    let ids: Vec<u64> = keyed.into_iter().map(|(_, id)| id).collect();
    (fills && ids != chunk).then_some(ids)
}

/// Runs the given run_ids (ascending) of `campaign` on the current rayon pool.
///
/// `progress` is called from the caller's thread after each chunk with the number of runs
/// computed so far; `cancel` stops the run within [`crate::sim::lanes::POLL_STEPS`] steps
/// of each worker's current group. Every run finished before the stop reaches the sink,
/// so a graceful stop loses no finished run; the runs it cut short have no record. The sink is not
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
            let reordered = by_prototype(campaign, chunk);
            let blocks: Vec<Vec<RunRecord>> = reordered
                .as_deref()
                .unwrap_or(chunk)
                .par_chunks(LANE_BLOCK)
                .map(|ids| run_block_until(campaign, ids, options.time_limit, cancel))
                .collect();
            // Into one vector of the chunk's size: each record moves once, where a collect
            // of unknown length grew and copied it.
            let mut records = Vec::with_capacity(chunk.len());
            for block in blocks {
                records.extend(block);
            }
            let cancelled = cancel.load(Ordering::Relaxed);
            if reordered.is_some() {
                records.sort_unstable_by_key(|r| r.run.run_id);
            }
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
            if cancelled {
                summary.stopped_early = summary.runs < run_ids.len() as u64;
                break;
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's scenario with the prototype's gain factor as the fastest axis: every
    /// run's neighbours have other prototypes.
    fn interleaved() -> Campaign {
        let text = include_str!("../../campaigns/paper.toml");
        let axes = text.find("[[axis]]").expect("paper.toml has an axis");
        let text = format!(
            "{}{}",
            &text[..axes],
            r#"[[axis]]
param = "scaling.lambda_m"
linspace = { start = 0.1, stop = 2.0, num = 20 }

[[axis]]
param = "controller.gain_scale"
values = [0.8, 1.0, 1.25]
"#
        );
        Campaign::from_toml(&text, "interleaved.toml").expect("valid campaign")
    }

    struct Collect(Vec<RunRecord>);

    impl Sink for Collect {
        fn accept(
            &mut self,
            records: &[RunRecord],
        ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
            self.0.extend_from_slice(records);
            Ok(())
        }
    }

    /// The last line of defence: an ok result with a NaN or infinite metric becomes
    /// non_finite, naming the first such column in column order; other results pass.
    #[test]
    fn an_ok_run_with_a_non_finite_metric_is_not_ok() {
        let c = interleaved();
        let ok = run_one(&c, c.run(0)).result;
        assert_eq!(ok.status, Status::Ok);
        assert_eq!(flag_non_finite(ok.clone(), 0.0), ok, "finite metrics pass");
        let mut r = ok.clone();
        r.metrics[2].max_err = f64::NAN;
        r.metrics[4].nrmse = f64::INFINITY;
        let flagged = flag_non_finite(r, 0.0);
        assert_eq!(flagged.status, Status::NonFinite);
        let message = flagged.message.expect("a message");
        // nrmse_* come before max_err_* in the table.
        assert!(message.contains("nrmse_x2 = inf"), "{message}");
        let mut r = ok.clone();
        r.noise = Some(crate::metrics::NoiseMetrics {
            rms_prototype: [1.0; 5],
            rms_model: [1.0; 5],
            asd_ratio: vec![[1.0; 5], [1.0, f64::NAN, 1.0, 1.0, 1.0]],
        });
        let m = flag_non_finite(r, 0.0).message.expect("a message");
        assert!(m.contains("asd_ratio_y_band1 = NaN"), "{m}");
        let m = flag_non_finite(ok.clone(), f64::NAN)
            .message
            .expect("a message");
        assert!(m.contains("pi_max_rel_error"), "{m}");
        // A run that already failed keeps its status and message.
        let invalid = PairResult::invalid("bad".into());
        let kept = flag_non_finite(invalid, f64::NAN);
        assert_eq!(
            (kept.status, kept.message.as_deref()),
            (Status::Invalid, Some("bad"))
        );
    }

    /// A raised cancel flag stops a block before it starts, and no record is made.
    #[test]
    fn a_cancelled_block_makes_no_record() {
        let c = interleaved();
        let ids: Vec<u64> = (0..4).collect();
        assert!(run_block_until(&c, &ids, None, &AtomicBool::new(true)).is_empty());
        assert_eq!(
            run_block_until(&c, &ids, None, &AtomicBool::new(false)).len(),
            4
        );
    }

    /// Prototypes that differ in one value hash apart: the hash's steps are bijections, so
    /// 10⁴ gain factors, the first 100 of them adjacent floats, give 10⁴ hashes; and a
    /// model-only value does not move the hash.
    #[test]
    fn prototype_hashes_separate_one_value() {
        let c = interleaved();
        let base = c.params(&c.run(0));
        let mut hashes = std::collections::HashSet::new();
        let mut g = 0.9_f64;
        for i in 0..10_000 {
            let mut p = base.clone();
            // Mostly spaced values, and a run of adjacent floats.
            g = if i < 100 {
                f64::from_bits(g.to_bits() + 1)
            } else {
                0.9 + 2e-5 * f64::from(i)
            };
            assert!(p.set("controller.gain_scale", g));
            assert!(
                hashes.insert(p.prototype_hash()),
                "gain_scale = {g} collides"
            );
        }
        let mut m = base.clone();
        assert!(m.set("model.kp_x", 3.0));
        assert_eq!(m.prototype_hash(), base.prototype_hash());
    }

    /// Runs of one prototype are made adjacent, in run_id order; a chunk whose prototypes
    /// cannot fill a block, or a noisy campaign, keeps its order.
    #[test]
    fn runs_are_scheduled_by_prototype() {
        let c = interleaved();
        let ids: Vec<u64> = (0..c.len()).collect();
        let hash = |id: u64| c.params(&c.run(id)).prototype_hash();
        let order = by_prototype(&c, &ids).expect("the order changes");
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, ids, "every run once");
        let groups: Vec<&[u64]> = order.chunk_by(|a, b| hash(*a) == hash(*b)).collect();
        assert_eq!(groups.len(), 3, "one group per gain factor");
        for g in groups {
            assert_eq!(g.len(), 20);
            assert!(
                g.windows(2).all(|w| w[0] < w[1]),
                "run_id order within a group"
            );
        }
        // 3 runs per prototype cannot fill a block of 16.
        assert_eq!(by_prototype(&c, &ids[..9]), None);
        let noise = Campaign::from_toml(include_str!("../../campaigns/noise.toml"), "noise.toml")
            .expect("valid campaign");
        let ids: Vec<u64> = (0..noise.len()).collect();
        assert_eq!(by_prototype(&noise, &ids), None);
    }

    /// Scheduled by prototype, the sink still receives every run once, in run_id order, and
    /// each result is the run computed alone.
    #[test]
    fn scheduling_by_prototype_changes_no_record() {
        let c = interleaved();
        let ids: Vec<u64> = (0..c.len()).collect();
        let mut sink = Collect(Vec::new());
        let options = BatchOptions {
            chunk: 48,
            ..BatchOptions::default()
        };
        let summary = run_campaign(
            &c,
            &ids,
            &options,
            &mut sink,
            &mut |_| {},
            &AtomicBool::new(false),
        )
        .expect("the sink does not fail");
        assert_eq!(summary.runs, c.len());
        let got: Vec<u64> = sink.0.iter().map(|r| r.run.run_id).collect();
        assert_eq!(got, ids);
        let text = |r: &RunRecord| {
            let mut r = r.result.clone();
            r.stats.wall_time_s = 0.0;
            format!("{r:?}")
        };
        for r in &sink.0 {
            assert_eq!(
                text(r),
                text(&run_one(&c, r.run.clone())),
                "run {}",
                r.run.run_id
            );
        }
    }
}

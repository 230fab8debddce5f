//! One shard of a campaign into an output folder, under the folder's resume policy.
//!
//! [`Job::prepare`] decides what to run: it clears the folder (`--force`), checks that the
//! folder holds this campaign, keeps the first writer's choice of trajectories, recovers
//! parts a stopped writer left staged, drops failed rows to run again (`--retry-failed`),
//! and writes the manifest on first use. [`Job::run`] runs the chosen run_ids into the
//! folder's sink and refreshes the manifest with the counts it finds afterwards.

use super::batch::{BatchOptions, Summary, run_campaign};
use super::{EngineError, pool, provenance};
use crate::campaign::Campaign;
use crate::campaign::sample::{SampleRule, SampleSize};
use crate::dataset::{ParquetSink, PartPolicy, metrics_layout, trajectories_layout};
use crate::lock::{FolderLock, ShardLock, WriterLock};
use crate::resume::{self, Manifest, ResumeError, RunState, SampleRecord, Scan};
use crate::scenario::Recording;
use crate::shard::Shard;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Which runs of the shard a job does, beside those that have no row yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resume {
    /// None: the shard must not have started (`run` without flags).
    No,
    /// Only the runs without a row (`--resume`).
    Missing,
    /// Also the runs whose status is not ok, after removing their rows (`--retry-failed`).
    RetryFailed,
}

/// What `dfsim run` asks of one shard.
#[derive(Debug, Clone)]
pub struct RunRequest {
    /// The output folder.
    pub out: PathBuf,
    /// The campaign file as given, for the manifest.
    pub campaign_file: String,
    /// The campaign text (before overrides), kept in the folder as its campaign copy.
    pub campaign_text: String,
    /// The `--set` overrides as given, for the manifest.
    pub overrides: Vec<(String, String)>,
    /// The `--sweep` axes as given, for the manifest.
    pub sweeps: Vec<(String, String)>,
    /// Run only these run_ids (ascending, each < the campaign's runs): a `rerun`.
    pub run_ids: Option<Vec<u64>>,
    /// The shard to run.
    pub shard: Shard,
    /// Write trajectories even when the campaign does not ask for them.
    pub trajectories: bool,
    /// Delete what the folder holds first, whatever campaign it belongs to.
    pub force: bool,
    /// Whether the shard may have started, and what to run again.
    pub resume: Resume,
    /// Run only this stratified sample of the campaign.
    pub sample: Option<SampleSize>,
    /// When the sink commits a part.
    pub parts: PartPolicy,
    /// Stop at the first chunk with a failed run.
    pub fail_fast: bool,
    /// Wall-time limit per run, over the campaign's.
    pub time_limit: Option<Duration>,
    /// Worker threads (0: all cores).
    pub threads: usize,
}

impl RunRequest {
    /// Every missing run of `source`'s campaign into `out`: the whole campaign as one
    /// shard, nothing forced, retried or sampled, default parts, no time limit, all cores.
    /// The commands built on `run` (`rerun`, `sensitivity`) change only what their flags set.
    pub fn missing_runs(out: PathBuf, source: resume::RecordedCampaign) -> Self {
        RunRequest {
            out,
            campaign_file: source.file,
            campaign_text: source.text,
            overrides: source.overrides,
            sweeps: source.sweeps,
            run_ids: None,
            shard: Shard::new(0, 1).expect("0 < 1"),
            trajectories: false,
            force: false,
            resume: Resume::Missing,
            sample: None,
            parts: PartPolicy::default(),
            fail_fast: false,
            time_limit: None,
            threads: 0,
        }
    }
}

/// A shard ready to run: its run_ids chosen, its manifest written, its sink and pool built.
pub struct Job {
    campaign: Campaign,
    out: PathBuf,
    shard: Shard,
    /// The sample's run_ids (ascending), when the job runs a sample.
    chosen: Option<Vec<u64>>,
    ids: Vec<u64>,
    options: BatchOptions,
    sink: ParquetSink,
    pool: rayon::ThreadPool,
    /// Staged parts of a stopped writer that were removed: their runs run again.
    pub orphans: Vec<PathBuf>,
    /// With [`Resume::RetryFailed`], how many failed runs run again.
    pub retried: Option<usize>,
    /// Held until the job is dropped: no other writer of the shard runs meanwhile.
    _lock: WriterLock,
}

/// What a job did, and where its shard stands afterwards.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The runs this job computed.
    pub summary: Summary,
    /// Runs of the shard (of the sample, with one) that are ok.
    pub done: u64,
    /// True when the counts are over a sample's runs.
    pub sampled: bool,
    /// Runs of the shard that failed.
    pub failed: u64,
    /// Runs of the shard that have no row.
    pub missing: u64,
}

impl Job {
    /// Applies the folder's resume policy to `request` and makes the job ready to run.
    pub fn prepare(mut campaign: Campaign, request: &RunRequest) -> Result<Self, EngineError> {
        let (out, shard) = (request.out.as_path(), request.shard);
        // The shard's lock comes before anything in the folder is read or written.
        let lock = ShardLock::try_acquire(out, shard.index).map_err(ResumeError::from)?;
        if request.force {
            lock.try_folder_exclusive("--force")
                .map_err(ResumeError::from)
                .and_then(|folder| resume::clear(&folder))
                .map_err(|source| EngineError::Clear {
                    dir: out.to_path_buf(),
                    source: Box::new(source),
                })?;
        }
        let lock = lock.join().map_err(ResumeError::from)?;
        let manifest = resume::check_campaign(out, &campaign.source_hash)?;
        let own_parts = crate::output::list_parts(&out.join("metrics"))?
            .iter()
            .any(|p| p.index == shard.index);
        if own_parts && request.resume == Resume::No {
            return Err(EngineError::ShardStarted {
                metrics: out.join("metrics"),
                shard,
            });
        }
        let trajectories = trajectories(&campaign, request, manifest.as_ref(), own_parts)?;
        if trajectories && campaign.recording.is_none() {
            campaign.set_recording(Some(Recording { every: 1 }));
        }
        let (next_seq, orphans) = resume::recover(&lock)?;
        let n = campaign.len();
        let record = request.sample.map(|s| SampleRecord {
            size: s.to_string(),
            runs: s.count(n),
            rule: SampleRule::of(&campaign),
        });
        let chosen = request
            .run_ids
            .clone()
            .or_else(|| record.as_ref().map(SampleRecord::ids));
        let retried = match request.resume {
            // Only the sample's failed runs are dropped and run again; the others keep
            // their rows.
            Resume::RetryFailed => Some(
                resume::drop_failed(
                    &lock,
                    shard,
                    &metrics_layout(&campaign),
                    &trajectories_layout(),
                    |id| in_sample(chosen.as_deref(), id),
                )?
                .len(),
            ),
            _ => None,
        };
        let scan = resume::scan(out, n)?;
        let ids = match &chosen {
            Some(c) => c
                .iter()
                .copied()
                .filter(|&id| shard.owns(id) && scan.state(id) == RunState::Missing)
                .collect(),
            None => scan.ids(shard, &[RunState::Missing]),
        };
        drop(scan);
        let started_at = utc_now();
        // The hash matched, so the text is this folder's: an older folder gets its copy now.
        let copy = Some(resume::keep_campaign_copy(out, &request.campaign_text)?);
        match manifest {
            None => {
                let mut first = first_manifest(&campaign, request, trajectories, &started_at);
                (first.sample, first.campaign_text) = (record, copy);
                resume::write_manifest(out, &first)?;
            }
            // The folder now aims at this run's sample (or list), or at the whole campaign.
            Some(mut m)
                if m.sample != record
                    || m.run_ids != request.run_ids
                    || m.campaign_text != copy =>
            {
                (m.sample, m.run_ids, m.campaign_text) = (record, request.run_ids.clone(), copy);
                resume::write_manifest(out, &m)?;
            }
            Some(_) => {}
        }
        let mut kv = provenance(&campaign);
        kv.push(("start_time".to_string(), started_at));
        kv.push(("shard".to_string(), shard.to_string()));
        if let Some(noise) = &campaign.noise {
            // Which random streams made the noise: rows of the two generators differ draw by draw.
            let name = noise.decl.generator.name().to_string();
            kv.push(("noise_generator".to_string(), name));
        }
        let sink = ParquetSink::create(
            out,
            shard.index,
            next_seq,
            &campaign,
            kv,
            trajectories,
            request.parts,
        );
        let options = BatchOptions {
            fail_fast: request.fail_fast,
            time_limit: request.time_limit,
            chunk: BatchOptions::default()
                .chunk
                .min(request.parts.max_runs as usize),
            ..BatchOptions::default()
        };
        Ok(Self {
            pool: pool(request.threads)?,
            campaign,
            out: out.to_path_buf(),
            shard,
            chosen,
            ids,
            options,
            sink,
            orphans,
            retried,
            _lock: lock,
        })
    }

    /// The campaign, with the recording the folder asks for.
    pub fn campaign(&self) -> &Campaign {
        &self.campaign
    }

    /// Runs this job computes.
    pub fn todo(&self) -> u64 {
        self.ids.len() as u64
    }

    /// With a sample, how many of its runs the shard owns (done or not).
    pub fn sampled(&self) -> Option<u64> {
        let shard = self.shard;
        let owned = |c: &Vec<u64>| c.iter().filter(|&&id| shard.owns(id)).count() as u64;
        self.chosen.as_ref().map(owned)
    }

    /// Worker threads of the pool.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Runs the job; `progress` and `cancel` as in [`run_campaign`]. What finished before a
    /// stop is committed, and the manifest gets the folder's counts.
    pub fn run(
        mut self,
        progress: &mut (dyn FnMut(u64) + Send),
        cancel: &AtomicBool,
    ) -> Result<Outcome, EngineError> {
        let (campaign, ids, options, sink) =
            (&self.campaign, &self.ids, &self.options, &mut self.sink);
        let summary = self
            .pool
            .install(|| run_campaign(campaign, ids, options, sink, progress, cancel))?;
        self.sink.finish().map_err(EngineError::Commit)?;
        let out = self.out.as_path();
        let after = resume::scan(out, self.campaign.len())?;
        let mut manifest = resume::read_manifest(out)?.ok_or(EngineError::ManifestVanished)?;
        manifest.runs = after.rows();
        manifest.per_status = after.per_status.clone();
        resume::write_manifest(out, &manifest)?;
        let (done, failed, missing) = shard_counts(&after, self.shard, self.chosen.as_deref());
        let sampled = self.chosen.is_some();
        // Without other writers, nothing can be creating a part in `.staging` any more.
        drop(self._lock);
        if let Ok(folder) = FolderLock::try_exclusive(out, "tidy") {
            resume::remove_empty_staging(&folder);
        }
        Ok(Outcome {
            summary,
            done,
            sampled,
            failed,
            missing,
        })
    }
}

/// The closing summary of `dfsim run` (and `rerun`): what `--format json` prints.
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct RunReport {
    /// Campaign name.
    pub campaign: String,
    /// The results folder.
    pub out: String,
    /// The shard run, `I/N`.
    pub shard: String,
    /// Runs this invocation computed.
    pub runs: u64,
    /// Of those, per status.
    pub per_status: std::collections::BTreeMap<String, u64>,
    /// Wall time of the runs, seconds.
    pub wall_time_s: f64,
    /// Runs per second of wall time.
    pub runs_per_s: f64,
    /// True when Ctrl-C or SIGTERM stopped the run (finished runs are committed).
    pub interrupted: bool,
    /// Runs of the shard (of its sample or rerun list, with one) that are ok now.
    pub done: u64,
    /// Runs of the shard that failed.
    pub failed: u64,
    /// Runs of the shard without a row (`--resume` runs them).
    pub missing: u64,
    /// True when the counts are over a sample's or a rerun's runs.
    pub sampled: bool,
}

impl RunReport {
    /// The report of `outcome`, a job of `request` on `campaign` that took `wall_time_s`.
    pub fn new(
        campaign: &str,
        request: &RunRequest,
        outcome: &Outcome,
        wall_time_s: f64,
        interrupted: bool,
    ) -> Self {
        let summary = &outcome.summary;
        Self {
            campaign: campaign.to_string(),
            out: request.out.display().to_string(),
            shard: request.shard.to_string(),
            runs: summary.runs,
            per_status: (summary.per_status.iter())
                .map(|(s, &c)| (s.as_str().to_string(), c))
                .collect(),
            wall_time_s,
            runs_per_s: summary.runs as f64 / wall_time_s.max(1e-9),
            interrupted,
            done: outcome.done,
            failed: outcome.failed,
            missing: outcome.missing,
            sampled: outcome.sampled,
        }
    }
}

/// Whether the job writes trajectories: a resume keeps the first writer's choice, so every
/// run has them or none does.
fn trajectories(
    campaign: &Campaign,
    request: &RunRequest,
    manifest: Option<&Manifest>,
    own_parts: bool,
) -> Result<bool, EngineError> {
    let asked = request.trajectories || campaign.recording.is_some();
    match manifest {
        Some(m) if m.trajectories => Ok(true),
        Some(_) if asked && own_parts => Err(EngineError::NoTrajectories {
            dir: request.out.clone(),
        }),
        _ => Ok(asked),
    }
}

/// The manifest of a folder's first writer, before any run.
fn first_manifest(
    campaign: &Campaign,
    request: &RunRequest,
    trajectories: bool,
    started_at: &str,
) -> Manifest {
    Manifest {
        campaign: campaign.name.clone(),
        campaign_file: request.campaign_file.clone(),
        campaign_hash: campaign.source_hash.clone(),
        dfsim_version: env!("CARGO_PKG_VERSION").to_string(),
        seed: campaign.seed,
        start_time: started_at.to_string(),
        runs_total: campaign.len(),
        shards: request.shard.count,
        partition: "interleaved".into(),
        trajectories,
        runs: 0,
        per_status: Default::default(),
        overrides: joined(&request.overrides),
        sample: None,
        sweeps: joined(&request.sweeps),
        campaign_text: None,
        run_ids: request.run_ids.clone(),
    }
}

/// `PATH=VALUE` entries, as the manifest records them.
fn joined(pairs: &[(String, String)]) -> Vec<String> {
    pairs.iter().map(|(k, v)| format!("{k}={v}")).collect()
}

fn in_sample(chosen: Option<&[u64]>, id: u64) -> bool {
    chosen.is_none_or(|c| c.binary_search(&id).is_ok())
}

/// (ok, failed, missing) runs of `shard`, counting only the sample's runs when there is one.
fn shard_counts(after: &Scan, shard: Shard, chosen: Option<&[u64]>) -> (u64, u64, u64) {
    match chosen {
        Some(c) => after.counts_among(shard, c),
        None => after.counts(shard),
    }
}

/// The current UTC time as RFC 3339 to the second (`2026-12-17T12:42:09Z`), for
/// manifests and footers.
pub fn utc_now() -> String {
    let now = jiff::Timestamp::now();
    // Whole seconds: a time stamp within jiff's range stays within it when truncated.
    jiff::Timestamp::from_second(now.as_second())
        .unwrap_or(now)
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn smoke() -> Campaign {
        Campaign::from_toml(include_str!("../../campaigns/smoke.toml"), "smoke.toml")
            .expect("the shipped campaign loads")
    }

    fn request(trajectories: bool) -> RunRequest {
        RunRequest {
            out: PathBuf::from("out"),
            campaign_file: "smoke.toml".into(),
            campaign_text: String::new(),
            overrides: vec![("campaign.seed".into(), "7".into())],
            sweeps: Vec::new(),
            run_ids: None,
            shard: Shard::new(1, 4).expect("1 < 4"),
            trajectories,
            force: false,
            resume: Resume::Missing,
            sample: None,
            parts: PartPolicy::default(),
            fail_fast: false,
            time_limit: None,
            threads: 1,
        }
    }

    /// A folder keeps its first writer's choice: trajectories stay on once started with
    /// them, and cannot be turned on for a shard that already wrote parts without them.
    #[test]
    fn a_resume_keeps_the_first_choice_of_trajectories() {
        let mut c = smoke();
        c.set_recording(None);
        let with = first_manifest(&c, &request(true), true, "t");
        let without = first_manifest(&c, &request(false), false, "t");
        assert!(!trajectories(&c, &request(false), None, false).unwrap());
        assert!(trajectories(&c, &request(true), None, true).unwrap());
        assert!(trajectories(&c, &request(false), Some(&with), true).unwrap());
        assert!(!trajectories(&c, &request(false), Some(&without), true).unwrap());
        // Another shard of the folder has not written yet: it may still choose.
        assert!(trajectories(&c, &request(true), Some(&without), false).unwrap());
        let e = trajectories(&c, &request(true), Some(&without), true).unwrap_err();
        assert!(matches!(e, EngineError::NoTrajectories { .. }), "{e}");
        c.set_recording(Some(Recording { every: 5 }));
        assert!(trajectories(&c, &request(false), None, false).unwrap());
    }

    /// The first manifest names the campaign, the shard count and the overrides as given.
    #[test]
    fn the_first_manifest_records_the_request() {
        let c = smoke();
        let m = first_manifest(&c, &request(false), false, "2026-01-01T00:00:00Z");
        assert_eq!(m.campaign, c.name);
        assert_eq!(m.campaign_hash, c.source_hash);
        assert_eq!(m.runs_total, c.len());
        assert_eq!(m.shards, 4);
        assert_eq!(m.overrides, ["campaign.seed=7"]);
        assert_eq!(m.start_time, "2026-01-01T00:00:00Z");
        assert_eq!((m.runs, m.trajectories), (0, false));
    }

    #[test]
    fn utc_now_is_rfc3339() {
        let t = utc_now();
        assert_eq!(t.len(), 20, "{t}");
        assert!(
            t.starts_with("20") && t.ends_with('Z') && &t[10..11] == "T",
            "{t}"
        );
    }
}

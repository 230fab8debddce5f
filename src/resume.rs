//! What an output folder already holds, and how to continue it: the manifest, the done,
//! failed and missing run_ids, orphan parts left by a crash, and the rows a retry drops.
//!
//! This module belongs to the edge with [`crate::output`]: it reads and rewrites part
//! files on behalf of the binary, and the core never calls it. It relies on two
//! invariants the writer keeps:
//! - a part is in a dataset folder only when complete (staged, then renamed);
//! - a part pair is committed trajectories first and metrics last, so the metrics
//!   dataset is the authority on which runs are done.
//!
//! Whatever rewrites the folder holds a [lock](crate::lock) that proves it may: cleaning
//! up after a crash of a shard, or dropping its failed rows, needs the shard's
//! [`WriterLock`]; clearing the folder needs the exclusive [`FolderLock`].
//!
//! It must not run simulations or choose which runs a shard owns beyond asking
//! [`Shard::owns`].

use crate::campaign::sample::SampleRule;
use crate::lock::{FolderLock, LockError, WriterLock};
use crate::output::{
    OutputError, PartFile, PartOptions, PartWriter, TableLayout, list_parts, read_part,
    read_run_status, staged_prefix,
};
use crate::shard::Shard;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

/// File name of the manifest, beside the dataset folders (never inside them).
pub const MANIFEST: &str = "manifest.json";

/// The campaign an output folder belongs to, written once when the folder is first used
/// and refreshed with counts at the end of each run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Campaign name.
    pub campaign: String,
    /// The campaign file as given on the command line.
    pub campaign_file: String,
    /// SHA-256 of the campaign text; a folder holds one campaign.
    pub campaign_hash: String,
    /// dfsim version that first wrote the folder.
    pub dfsim_version: String,
    /// Campaign seed.
    pub seed: u64,
    /// When the folder was first written (UTC, RFC 3339).
    pub start_time: String,
    /// Runs in the campaign.
    pub runs_total: u64,
    /// Shard count of the first writer; `status` reports per shard of this count.
    pub shards: u32,
    /// How run_ids are split over shards: always `interleaved` (r mod N = I).
    pub partition: String,
    /// Whether trajectories are written; resume keeps the first choice.
    pub trajectories: bool,
    /// Rows in `metrics/` when the manifest was last refreshed.
    #[serde(default)]
    pub runs: u64,
    /// Rows per status when the manifest was last refreshed.
    #[serde(default)]
    pub per_status: BTreeMap<String, u64>,
    /// The first writer's `--set` overrides, `PATH=VALUE` in the order given. They are part
    /// of the campaign hash, so a resume or another shard must repeat them.
    #[serde(default)]
    pub overrides: Vec<String>,
    /// The sample the latest `run` asked for (`--sample`), absent for the whole campaign:
    /// `status` counts only the sampled runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample: Option<SampleRecord>,
    /// The `--sweep` axes of the first writer, `PATH=SPEC` in the order given; part of the
    /// campaign hash like [`Manifest::overrides`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sweeps: Vec<String>,
    /// The copy of the campaign text kept in the folder ([`CAMPAIGN_COPY`]), absent in
    /// folders written before dfsim kept one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub campaign_text: Option<CampaignText>,
    /// The run_ids a `rerun` asked for, ascending; absent for a whole campaign or a sample.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_ids: Option<Vec<u64>>,
}

/// File name of the campaign text a folder keeps, beside the manifest.
pub const CAMPAIGN_COPY: &str = "campaign.toml";

/// Where the folder's copy of the campaign text is, and its SHA-256: with the manifest's
/// overrides and sweeps it is the whole definition of the runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignText {
    /// Path relative to the folder: [`CAMPAIGN_COPY`].
    pub path: String,
    /// SHA-256 of the file's bytes, hex.
    pub sha256: String,
}

/// A campaign as a folder records it: the text and what was applied over it.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedCampaign {
    /// The campaign text.
    pub text: String,
    /// Where the text came from, for error messages.
    pub file: String,
    /// The `--set` overrides, in order.
    pub overrides: Vec<(String, String)>,
    /// The `--sweep` axes, in order.
    pub sweeps: Vec<(String, String)>,
    /// False when the folder predates its campaign copy and the text was read from the
    /// campaign file the manifest names, which may have been edited since.
    pub from_copy: bool,
}

/// A `run --sample`, by definition rather than as a list of ids: the size asked for, the
/// runs it selects, and the rule that names them ([`SampleRule::ids`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleRecord {
    /// The size as given: `6` or `1%`.
    pub size: String,
    /// Runs in the sample.
    pub runs: u64,
    /// How the sampled ids follow from the campaign's shape and seed.
    #[serde(flatten)]
    pub rule: SampleRule,
}

impl SampleRecord {
    /// The sampled ids, sorted.
    pub fn ids(&self) -> Vec<u64> {
        self.rule.ids(self.runs)
    }
}

/// The most runs a manifest may claim; more means the file is damaged or not ours. No
/// folder reaches it (2⁴⁸ runs at 10⁵ runs/s take 89 years), and nothing is allocated by
/// the claimed count, but a cap keeps every count of `status` meaningful.
pub const MAX_RUNS_TOTAL: u64 = 1 << 48;

/// The most sampled runs a manifest may record: naming them takes 8 bytes a run.
pub const MAX_SAMPLE_RUNS: u64 = 1 << 22;

impl Manifest {
    /// The overrides and sweeps as command-line arguments: `--set A=1 --sweep B=1,2`.
    pub fn override_args(&self) -> String {
        let set = self.overrides.iter().map(|o| format!("--set {o}"));
        let sweep = self.sweeps.iter().map(|o| format!("--sweep {o}"));
        set.chain(sweep).collect::<Vec<_>>().join(" ")
    }

    /// The run_ids the folder aims at, ascending: a rerun's list, a sample's ids, or
    /// `None` for every run of the campaign.
    pub fn chosen_ids(&self) -> Option<Vec<u64>> {
        match (&self.run_ids, &self.sample) {
            (Some(ids), _) => Some(ids.clone()),
            (None, Some(s)) => Some(s.ids()),
            (None, None) => None,
        }
    }
}

/// Why an output folder cannot be continued; each message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    /// Reading or writing a part failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Another process holds a lock this one needs.
    #[error(transparent)]
    Lock(#[from] LockError),
    /// Reading or writing the manifest failed.
    #[error("cannot {action} {path}: {source}")]
    Io {
        /// What was being done.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The manifest is not valid JSON of the expected shape.
    #[error("{path} is not a dfsim manifest ({reason}); remove it or choose another --out")]
    BadManifest {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        reason: String,
    },
    /// The manifest claims more runs than any folder holds.
    #[error(
        "{path} claims {claimed} {what}, above the cap of {cap}; the file is damaged or was \
         not written by dfsim: restore it, or run the campaign again into another --out"
    )]
    ImplausibleCount {
        /// The file.
        path: PathBuf,
        /// What is counted: `runs` or `sampled runs`.
        what: &'static str,
        /// The count claimed.
        claimed: u64,
        /// The cap.
        cap: u64,
    },
    /// The folder holds another campaign.
    #[error(
        "{dir} holds results of campaign '{found_name}' (hash {found}{found_overrides}), not of \
         this campaign (hash {expected}); choose another --out, or pass --force to delete those \
         results and start over"
    )]
    DifferentCampaign {
        /// The folder.
        dir: PathBuf,
        /// Name in the manifest.
        found_name: String,
        /// Hash in the manifest.
        found: String,
        /// The manifest's overrides as they would be given again (` written with --set
        /// …`), or empty.
        found_overrides: String,
        /// Hash of the campaign being run.
        expected: String,
    },
    /// The folder has no manifest and its parts no campaign hash: another tool wrote them.
    #[error(
        "{part} carries no campaign hash (another tool, such as pandas, Polars or DuckDB, \
         rewrote it) and {dir} has no manifest.json, so dfsim cannot tell which campaign its \
         rows belong to; run into a new --out, or put back the manifest.json of the folder \
         the rows came from"
    )]
    UnknownCampaign {
        /// The folder.
        dir: PathBuf,
        /// The part without a hash.
        part: PathBuf,
    },
    /// The folder's campaign copy differs from the text being run.
    #[error(
        "{path} holds another campaign text than this run's; it was edited by hand: restore \
         it, or start over with --force"
    )]
    CopyDiffers {
        /// The copy.
        path: PathBuf,
    },
    /// The folder's campaign copy no longer has the hash its manifest records.
    #[error(
        "{path} has SHA-256 {found}, but the manifest records {expected}; it was edited or \
         damaged: restore it, or pass the campaign file and its --set options again"
    )]
    CopyDamaged {
        /// The copy.
        path: PathBuf,
        /// Hash in the manifest.
        expected: String,
        /// Hash of the file.
        found: String,
    },
    /// The folder has no manifest, so nothing says which campaign made it.
    #[error("{} has no {MANIFEST}: it is not a folder `dfsim run` wrote", dir.display())]
    NoManifest {
        /// The folder.
        dir: PathBuf,
    },
    /// A recorded override or sweep is not `PATH=VALUE`.
    #[error("{path} records '{entry}', which is not PATH=VALUE; restore the manifest")]
    BadEntry {
        /// The manifest.
        path: PathBuf,
        /// The entry.
        entry: String,
    },
    /// A run_id appears in more than one row.
    #[error(
        "run_id {run_id} appears {count} times in {dir}; the folder was written by overlapping \
         runs: remove the duplicated parts or start over with --force"
    )]
    Duplicate {
        /// The folder.
        dir: PathBuf,
        /// One duplicated run_id.
        run_id: u64,
        /// How often it appears.
        count: u32,
    },
    /// A run_id beyond the campaign's size.
    #[error(
        "{path} holds run_id {run_id}, but the campaign has {runs} runs; it belongs to another campaign"
    )]
    OutOfRange {
        /// The part.
        path: PathBuf,
        /// The run_id.
        run_id: u64,
        /// Runs in the campaign.
        runs: u64,
    },
}

fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> ResumeError {
    let path = path.to_path_buf();
    move |source| ResumeError::Io {
        action,
        path,
        source,
    }
}

/// Reads `DIR/manifest.json`, if there is one.
pub fn read_manifest(dir: &Path) -> Result<Option<Manifest>, ResumeError> {
    let path = dir.join(MANIFEST);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io("read", &path)(e)),
    };
    let m: Manifest = serde_json::from_str(&text).map_err(|e| ResumeError::BadManifest {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    check_counts(&m, &path)?;
    Ok(Some(m))
}

/// Refuses counts no folder can hold, before anything is sized by them.
fn check_counts(m: &Manifest, path: &Path) -> Result<(), ResumeError> {
    let implausible = |what, claimed, cap| ResumeError::ImplausibleCount {
        path: path.to_path_buf(),
        what,
        claimed,
        cap,
    };
    if m.runs_total > MAX_RUNS_TOTAL {
        return Err(implausible("runs", m.runs_total, MAX_RUNS_TOTAL));
    }
    if let Some(s) = &m.sample {
        if s.runs > MAX_SAMPLE_RUNS.min(m.runs_total) {
            return Err(implausible(
                "sampled runs",
                s.runs,
                MAX_SAMPLE_RUNS.min(m.runs_total),
            ));
        }
        // The rule must cover exactly the campaign's runs, or its ids would fall outside.
        // (A rerun's explicit list is checked below.)
        let covered = s.rule.covered_runs().unwrap_or(u64::MAX);
        if covered != m.runs_total || covered == 0 {
            return Err(implausible(
                "runs in its sample rule",
                covered,
                m.runs_total,
            ));
        }
    }
    if let Some(ids) = &m.run_ids {
        let cap = MAX_SAMPLE_RUNS.min(m.runs_total);
        if ids.len() as u64 > cap {
            return Err(implausible("chosen runs", ids.len() as u64, cap));
        }
        let ascending = ids.windows(2).all(|w| w[0] < w[1]);
        if let Some(&bad) = ids.iter().find(|&&id| id >= m.runs_total)
            && ascending
        {
            return Err(implausible("as a chosen run_id", bad, m.runs_total));
        }
        if !ascending {
            return Err(implausible("chosen runs out of order", ids.len() as u64, 0));
        }
    }
    Ok(())
}

/// Writes `DIR/manifest.json` atomically, so concurrent shards and crashes never leave half
/// a manifest.
pub fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<(), ResumeError> {
    let text = serde_json::to_string_pretty(manifest).expect("a manifest serialises") + "\n";
    write_atomic(dir, MANIFEST, text.as_bytes())
}

/// Writes `DIR/name` atomically: staged in `DIR` itself under a hidden name no other
/// process shares, then renamed, so no staging folder is left behind.
fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), ResumeError> {
    use std::io::Write;
    let mut staged = crate::output::stage_file(dir, &format!(".{name}-"), ".tmp")
        .map_err(io("create a staged file in", dir))?;
    let at = staged.path().to_path_buf();
    staged.write_all(bytes).map_err(io("write", &at))?;
    let path = dir.join(name);
    staged
        .persist(&path)
        .map(drop)
        .map_err(|e| io("rename into place", &path)(e.error))
}

/// SHA-256 of `bytes`, hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Keeps `text` as the folder's campaign copy ([`CAMPAIGN_COPY`]), written once and
/// never rewritten differently: a copy that exists must hold the same text.
pub fn keep_campaign_copy(dir: &Path, text: &str) -> Result<CampaignText, ResumeError> {
    let path = dir.join(CAMPAIGN_COPY);
    match std::fs::read(&path) {
        Ok(found) if found == text.as_bytes() => {}
        Ok(_) => return Err(ResumeError::CopyDiffers { path }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            write_atomic(dir, CAMPAIGN_COPY, text.as_bytes())?;
        }
        Err(e) => return Err(io("read", &path)(e)),
    }
    Ok(CampaignText {
        path: CAMPAIGN_COPY.to_string(),
        sha256: sha256_hex(text.as_bytes()),
    })
}

/// The campaign a folder records: its copy of the text (checked against the manifest's
/// hash) with the manifest's overrides and sweeps; for a folder older than its copy, the
/// campaign file the manifest names ([`RecordedCampaign::from_copy`] is then false).
pub fn recorded_campaign(dir: &Path) -> Result<(Manifest, RecordedCampaign), ResumeError> {
    let m = read_manifest(dir)?.ok_or_else(|| ResumeError::NoManifest {
        dir: dir.to_path_buf(),
    })?;
    let (path, from_copy) = match &m.campaign_text {
        Some(c) => (dir.join(&c.path), true),
        None => (PathBuf::from(&m.campaign_file), false),
    };
    let text = std::fs::read_to_string(&path).map_err(io("read", &path))?;
    if let Some(c) = &m.campaign_text {
        let found = sha256_hex(text.as_bytes());
        if found != c.sha256 {
            return Err(ResumeError::CopyDamaged {
                path,
                expected: c.sha256.clone(),
                found,
            });
        }
    }
    let manifest_path = dir.join(MANIFEST);
    let split = |list: &[String]| -> Result<Vec<(String, String)>, ResumeError> {
        list.iter()
            .map(|e| {
                crate::campaign::parse_override(e).map_err(|_| ResumeError::BadEntry {
                    path: manifest_path.clone(),
                    entry: e.clone(),
                })
            })
            .collect()
    };
    let record = RecordedCampaign {
        text,
        file: path.display().to_string(),
        overrides: split(&m.overrides)?,
        sweeps: split(&m.sweeps)?,
        from_copy,
    };
    Ok((m, record))
}

/// Checks that `dir` holds nothing, or results of the campaign with hash `hash`.
/// Returns the manifest found, if any.
pub fn check_campaign(dir: &Path, hash: &str) -> Result<Option<Manifest>, ResumeError> {
    let manifest = read_manifest(dir)?;
    if let Some(m) = &manifest
        && m.campaign_hash != hash
    {
        let found_overrides = if m.overrides.is_empty() && m.sweeps.is_empty() {
            String::new()
        } else {
            format!(", written with {}", m.override_args())
        };
        return Err(ResumeError::DifferentCampaign {
            dir: dir.to_path_buf(),
            found_name: m.campaign.clone(),
            found: m.campaign_hash.clone(),
            found_overrides,
            expected: hash.to_string(),
        });
    }
    // Parts without a manifest (e.g. copied in): their footers carry the hash.
    if manifest.is_none()
        && let Some(part) = list_parts(&dir.join("metrics"))?.first()
    {
        let (_, kv) = read_part(&part.path)?;
        let Some(found) = kv
            .iter()
            .find(|(k, _)| k == "campaign_hash")
            .map(|(_, v)| v.clone())
        else {
            return Err(ResumeError::UnknownCampaign {
                dir: dir.to_path_buf(),
                part: part.path.clone(),
            });
        };
        if found != hash {
            return Err(ResumeError::DifferentCampaign {
                dir: dir.to_path_buf(),
                found_name: "unknown".into(),
                found_overrides: String::new(),
                found,
                expected: hash.to_string(),
            });
        }
    }
    Ok(manifest)
}

/// Deletes what a previous campaign left in the locked folder: the datasets, the staging
/// folder, the default merged copy and report, the campaign copy and the manifest. Other
/// files (the lock files, anything the user put there) are left alone. This is `--force`;
/// the exclusive lock means no writer is running there.
pub fn clear(lock: &FolderLock) -> Result<(), ResumeError> {
    let dir = lock.dir();
    for sub in ["metrics", "trajectories", ".staging", "merged"] {
        let p = dir.join(sub);
        match std::fs::remove_dir_all(&p) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(io("remove", &p)(e));
            }
            _ => {}
        }
    }
    for name in ["report.html", CAMPAIGN_COPY, MANIFEST] {
        let p = dir.join(name);
        match std::fs::remove_file(&p) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io("remove", &p)(e)),
            _ => {}
        }
    }
    Ok(())
}

/// Removes `DIR/.staging` and its per-dataset folders when they are empty. Call it only
/// under the exclusive [`FolderLock`]: a writer of another shard may be creating a part
/// there otherwise. A folder that is not empty is left as it is.
pub fn remove_empty_staging(lock: &FolderLock) {
    let staging = lock.dir().join(".staging");
    for sub in ["metrics", "trajectories"] {
        let _ = std::fs::remove_dir(staging.join(sub));
    }
    let _ = std::fs::remove_dir(&staging);
}

/// Done, failed and missing runs of one shard, or of the whole folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct Counts {
    /// Runs with status ok.
    pub done: u64,
    /// Runs with another status.
    pub failed: u64,
    /// Runs without a row.
    pub missing: u64,
}

/// One shard's counts in a [`StatusReport`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct ShardStatus {
    /// The shard, `I/N`.
    pub shard: String,
    /// Its runs.
    #[serde(flatten)]
    pub counts: Counts,
}

/// Where a results folder stands (`dfsim status`): what `status --format json` prints.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct StatusReport {
    /// Campaign name.
    pub campaign: String,
    /// SHA-256 of the campaign text and its overrides, hex.
    pub campaign_hash: String,
    /// Runs in the campaign.
    pub runs_total: u64,
    /// The `--set` overrides, `PATH=VALUE`.
    pub overrides: Vec<String>,
    /// The `--sweep` axes, `PATH=SPEC`.
    pub sweeps: Vec<String>,
    /// The sample size asked for (`6`, `1%`), when the folder aims at a sample.
    pub sample: Option<String>,
    /// Runs the folder aims at: a sample's or a rerun's, else every run.
    pub chosen_runs: u64,
    /// True when the folder aims at a rerun's run_ids.
    pub rerun: bool,
    /// Per shard of the count asked for (default: the first writer's).
    pub shards: Vec<ShardStatus>,
    /// Over the shards.
    pub total: Counts,
    /// Rows per status string.
    pub per_status: BTreeMap<String, u64>,
}

/// The status of the folder `dir`, per shard of `shards` shards (default: the manifest's).
pub fn status_report(dir: &Path, shards: Option<u32>) -> Result<StatusReport, ResumeError> {
    let m = read_manifest(dir)?.ok_or_else(|| ResumeError::NoManifest {
        dir: dir.to_path_buf(),
    })?;
    let scan = scan(dir, m.runs_total)?;
    let count = shards.unwrap_or(m.shards).max(1);
    let chosen = m.chosen_ids();
    let mut total = Counts {
        done: 0,
        failed: 0,
        missing: 0,
    };
    let mut per_shard = Vec::with_capacity(count as usize);
    for i in 0..count {
        let s = Shard::new(i, count).expect("i < count");
        let (done, failed, missing) = match &chosen {
            Some(c) => scan.counts_among(s, c),
            None => scan.counts(s),
        };
        total.done += done;
        total.failed += failed;
        total.missing += missing;
        per_shard.push(ShardStatus {
            shard: s.to_string(),
            counts: Counts {
                done,
                failed,
                missing,
            },
        });
    }
    Ok(StatusReport {
        chosen_runs: chosen.as_ref().map_or(m.runs_total, |c| c.len() as u64),
        rerun: m.run_ids.is_some(),
        sample: m.sample.as_ref().map(|s| s.size.clone()),
        campaign: m.campaign,
        campaign_hash: m.campaign_hash,
        runs_total: m.runs_total,
        overrides: m.overrides,
        sweeps: m.sweeps,
        shards: per_shard,
        total,
        per_status: scan.per_status,
    })
}

/// State of one run_id in the metrics dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum RunState {
    /// No row.
    Missing = 0,
    /// A row with status `ok`.
    Ok = 1,
    /// A row with any other status.
    Failed = 2,
}

/// Run_ids in one page of [`States`].
const PAGE_RUNS: u64 = 1 << 16;

/// The state of each run_id, two bits a run in pages of [`PAGE_RUNS`] run_ids, a page
/// allocated only where a row is: 10⁶ runs cost 250 KB when all are done, and a folder
/// claiming 10¹⁵ runs with none done costs nothing.
#[derive(Debug, Clone, Default)]
struct States {
    pages: BTreeMap<u64, Box<[u64]>>,
}

impl States {
    const WORDS: usize = (PAGE_RUNS / 32) as usize;

    fn get(&self, id: u64) -> RunState {
        let Some(page) = self.pages.get(&(id / PAGE_RUNS)) else {
            return RunState::Missing;
        };
        let bit = (id % PAGE_RUNS) * 2;
        match (page[(bit / 64) as usize] >> (bit % 64)) & 3 {
            0 => RunState::Missing,
            1 => RunState::Ok,
            _ => RunState::Failed,
        }
    }

    /// Sets a run that has no state yet.
    fn set(&mut self, id: u64, state: RunState) {
        let page = self
            .pages
            .entry(id / PAGE_RUNS)
            .or_insert_with(|| vec![0u64; Self::WORDS].into_boxed_slice());
        let bit = (id % PAGE_RUNS) * 2;
        page[(bit / 64) as usize] |= (state as u64) << (bit % 64);
    }

    /// Every run with a row, ascending, with its state.
    fn present(&self) -> impl Iterator<Item = (u64, RunState)> + '_ {
        self.pages.iter().flat_map(|(&p, words)| {
            words.iter().enumerate().flat_map(move |(w, &word)| {
                let mut rest = word;
                std::iter::from_fn(move || {
                    if rest == 0 {
                        return None;
                    }
                    let bit = u64::from(rest.trailing_zeros()) & !1;
                    let state = if (rest >> bit) & 3 == 1 {
                        RunState::Ok
                    } else {
                        RunState::Failed
                    };
                    rest &= !(3 << bit);
                    Some((p * PAGE_RUNS + w as u64 * 32 + bit / 2, state))
                })
            })
        })
    }
}

/// What the metrics dataset of a folder holds: the state of each run_id, two bits a run in
/// pages allocated only where rows are, so the cost follows the rows, not the run count.
#[derive(Debug, Clone)]
pub struct Scan {
    runs: u64,
    states: States,
    /// The metrics parts, sorted by shard and sequence.
    pub parts: Vec<PartFile>,
    /// Rows per status string.
    pub per_status: BTreeMap<String, u64>,
}

impl Scan {
    /// The state of `run_id` (< the campaign's runs).
    pub fn state(&self, run_id: u64) -> RunState {
        assert!(
            run_id < self.runs,
            "run_id {run_id} out of 0..{}",
            self.runs
        );
        self.states.get(run_id)
    }

    /// Rows present.
    pub fn rows(&self) -> u64 {
        self.per_status.values().sum()
    }

    /// Of the runs `shard` owns: (ok, failed, missing), each run counted once, so the
    /// three add up to the shard's runs.
    pub fn counts(&self, shard: Shard) -> (u64, u64, u64) {
        let (mut ok, mut failed) = (0, 0);
        for (_, state) in self.states.present().filter(|(id, _)| shard.owns(*id)) {
            match state {
                RunState::Failed => failed += 1,
                _ => ok += 1,
            }
        }
        (ok, failed, shard.len_of(self.runs) - ok - failed)
    }

    /// Like [`Scan::counts`], over the runs of `ids` (ascending) that `shard` owns.
    pub fn counts_among(&self, shard: Shard, ids: &[u64]) -> (u64, u64, u64) {
        let (mut ok, mut failed, mut missing) = (0, 0, 0);
        for &id in ids.iter().filter(|&&id| shard.owns(id)) {
            match self.state(id) {
                RunState::Ok => ok += 1,
                RunState::Failed => failed += 1,
                RunState::Missing => missing += 1,
            }
        }
        (ok, failed, missing)
    }

    /// The run_ids `shard` owns that are in state `wanted`, ascending.
    pub fn ids(&self, shard: Shard, wanted: &[RunState]) -> Vec<u64> {
        shard
            .run_ids(self.runs)
            .filter(|&id| wanted.contains(&self.states.get(id)))
            .collect()
    }
}

/// Reads the run_id and status of every row of `DIR/metrics`, for a campaign of `runs`
/// runs, and checks that each run_id appears at most once.
pub fn scan(dir: &Path, runs: u64) -> Result<Scan, ResumeError> {
    let metrics = dir.join("metrics");
    let parts = list_parts(&metrics)?;
    let mut states = States::default();
    let mut per_status = BTreeMap::new();
    for part in &parts {
        for (id, status) in read_run_status(&part.path)? {
            if id >= runs {
                return Err(ResumeError::OutOfRange {
                    path: part.path.clone(),
                    run_id: id,
                    runs,
                });
            }
            if states.get(id) != RunState::Missing {
                return Err(ResumeError::Duplicate {
                    dir: metrics,
                    run_id: id,
                    count: 2,
                });
            }
            states.set(
                id,
                if status == "ok" {
                    RunState::Ok
                } else {
                    RunState::Failed
                },
            );
            *per_status.entry(status).or_default() += 1;
        }
    }
    Ok(Scan {
        runs,
        states,
        parts,
        per_status,
    })
}

/// Cleans up after a crash of the locked shard's writer and returns the next free part
/// sequence number of that shard, and the orphan parts removed.
///
/// A trajectories part of this shard whose metrics twin is absent was committed just
/// before a crash; its runs are not done, so it is removed and they run again.
///
/// Staged files of this shard are removed too, and only they. This is safe because the
/// caller holds the shard's lock, so no other live process writes this shard, and every
/// staged name begins with its writer's shard ([`staged_prefix`]): a staged file with
/// this shard's prefix was left by a writer that is gone. Other shards' files are left
/// alone: they may belong to a writer that is running right now.
pub fn recover(lock: &WriterLock) -> Result<(u32, Vec<PathBuf>), ResumeError> {
    let (dir, shard) = (lock.dir(), lock.shard());
    let metrics = list_parts(&dir.join("metrics"))?;
    let trajectories = list_parts(&dir.join("trajectories"))?;
    let names: HashSet<_> = metrics.iter().map(|p| p.path.file_name()).collect();
    let mut removed = Vec::new();
    for t in trajectories.iter().filter(|t| t.index == shard) {
        if !names.contains(&t.path.file_name()) {
            std::fs::remove_file(&t.path).map_err(io("remove the orphan part", &t.path))?;
            removed.push(t.path.clone());
        }
    }
    let prefix = staged_prefix(shard);
    for sub in ["metrics", "trajectories"] {
        let staging = dir.join(".staging").join(sub);
        if let Ok(entries) = std::fs::read_dir(&staging) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
    let next = metrics
        .iter()
        .chain(&trajectories)
        .filter(|p| p.index == shard)
        .filter_map(|p| p.seq)
        .max()
        .map_or(0, |s| s + 1);
    Ok((next, removed))
}

/// Removes the rows of failed runs that `shard` owns and `retry` accepts from every part
/// that holds them, so that `--retry-failed` can run them again and each run_id stays once.
/// `retry` keeps a sampled retry to its sample: a failed row outside it is a finished
/// result that this retry would not compute again, so it stays.
///
/// Each affected part is rewritten without those rows and renamed over the old one (or
/// deleted when nothing is left), trajectories before metrics. A crash midway leaves every
/// part whole: the runs already dropped count as missing, the others as still failed, and
/// the next `--retry-failed` finishes the job. Returns the run_ids dropped.
///
/// `lock` is the lock of `shard`'s writer: it keeps a second writer of the shard from
/// rewriting the same parts, and a merge or a clear from reading them meanwhile.
pub fn drop_failed(
    lock: &WriterLock,
    shard: Shard,
    metrics_layout: &TableLayout,
    trajectories_layout: &TableLayout,
    retry: impl Fn(u64) -> bool,
) -> Result<Vec<u64>, ResumeError> {
    assert_eq!(
        lock.shard(),
        shard.index,
        "drop_failed needs the shard's own lock"
    );
    let dir = lock.dir();
    let mut dropped = Vec::new();
    for part in list_parts(&dir.join("metrics"))? {
        let drop: HashSet<u64> = read_run_status(&part.path)?
            .into_iter()
            .filter(|(id, s)| s != "ok" && shard.owns(*id) && retry(*id))
            .map(|(id, _)| id)
            .collect();
        if drop.is_empty() {
            continue;
        }
        let name = part
            .path
            .file_name()
            .expect("a listed part has a file name")
            .to_string_lossy()
            .into_owned();
        let twin = dir.join("trajectories").join(&name);
        if twin.exists() {
            rewrite_without(&twin, &name, shard.index, trajectories_layout, &drop)?;
        }
        rewrite_without(&part.path, &name, shard.index, metrics_layout, &drop)?;
        dropped.extend(drop);
    }
    dropped.sort_unstable();
    Ok(dropped)
}

/// Rewrites the part at `path` without the rows whose run_id is in `drop`, keeping its
/// footer metadata; deletes it when no row is left.
fn rewrite_without(
    path: &Path,
    name: &str,
    shard: u32,
    layout: &TableLayout,
    drop: &HashSet<u64>,
) -> Result<(), ResumeError> {
    let (batches, kv) = read_part(path)?;
    let dataset = path.parent().expect("a part lives in a dataset folder");
    let options = PartOptions {
        key_value: kv
            .into_iter()
            .filter(|(k, _)| !k.starts_with("ARROW:"))
            .collect(),
        ..PartOptions::default()
    };
    let mut kept_rows = 0;
    let mut kept = Vec::with_capacity(batches.len());
    for b in batches {
        let ids = b
            .column_by_name("run_id")
            .and_then(|c| c.as_any().downcast_ref::<arrow_array::UInt64Array>())
            .ok_or_else(|| OutputError::ColumnNotFound {
                path: path.to_path_buf(),
                column: "run_id".into(),
            })?;
        let mask: arrow_array::BooleanArray = ids
            .values()
            .iter()
            .map(|id| Some(!drop.contains(id)))
            .collect();
        let f = arrow_select::filter::filter_record_batch(&b, &mask)
            .map_err(|e| OutputError::parquet(path, e.into()))?;
        kept_rows += f.num_rows();
        kept.push(f);
    }
    if kept_rows == 0 {
        return std::fs::remove_file(path).map_err(io("remove", path));
    }
    let mut w = PartWriter::rewrite(dataset, name, shard, layout, &options)?;
    for b in &kept {
        w.write_record_batch(b)?;
    }
    w.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan_of(runs: u64, rows: &[(u64, RunState)]) -> Scan {
        let mut states = States::default();
        for &(id, s) in rows {
            states.set(id, s);
        }
        Scan {
            runs,
            states,
            parts: Vec::new(),
            per_status: BTreeMap::new(),
        }
    }

    /// Runs straddling pages read back in order; a shard's counts add up to its runs, each
    /// run once: of 0..200 000, shard 1/3 owns 66 667 runs.
    #[test]
    fn states_read_back_and_counts_add_up() {
        let rows = [
            (1, RunState::Ok),
            (4, RunState::Failed),
            (65_535, RunState::Ok),
            (65_536, RunState::Failed),
            (199_999, RunState::Ok),
        ];
        let s = scan_of(200_000, &rows);
        assert_eq!(s.states.present().collect::<Vec<_>>(), rows);
        assert_eq!(s.state(2), RunState::Missing);
        assert_eq!(s.states.pages.len(), 3);
        let shard = Shard::new(1, 3).unwrap();
        // Owned: 1 (ok), 4 (failed), 65 536 (failed), 199 999 (ok); 65 535 is shard 0's, 2 shard 2's.
        assert_eq!(s.counts(shard), (2, 2, 66_667 - 4));
        assert_eq!(s.counts_among(shard, &[1, 2, 4, 7, 65_535]), (1, 1, 1));
        assert_eq!(s.ids(shard, &[RunState::Failed]), [4, 65_536]);
    }

    /// A folder claiming 10¹⁵ runs, none done, costs no page.
    #[test]
    fn a_huge_run_count_allocates_nothing() {
        let s = scan_of(1_000_000_000_000_000, &[]);
        assert!(s.states.pages.is_empty());
        let whole = Shard::new(0, 1).unwrap();
        assert_eq!(s.counts(whole), (0, 0, 1_000_000_000_000_000));
    }
}

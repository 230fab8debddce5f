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
}

impl Manifest {
    /// The overrides as command-line arguments: `--set A=1 --set B=2`.
    pub fn override_args(&self) -> String {
        let set: Vec<String> = self
            .overrides
            .iter()
            .map(|o| format!("--set {o}"))
            .collect();
        set.join(" ")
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
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| ResumeError::BadManifest {
            path,
            reason: e.to_string(),
        })
}

/// Writes `DIR/manifest.json` atomically (staged under `DIR/.staging` under a name no
/// other process shares, then renamed), so concurrent shards and crashes never leave half
/// a manifest.
pub fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<(), ResumeError> {
    use std::io::Write;
    let staging = dir.join(".staging");
    std::fs::create_dir_all(&staging).map_err(io("create", &staging))?;
    let mut staged = crate::output::stage_file(&staging, "manifest-", ".json")
        .map_err(io("create a staged manifest in", &staging))?;
    let text = serde_json::to_string_pretty(manifest).expect("a manifest serialises") + "\n";
    let at = staged.path().to_path_buf();
    staged
        .write_all(text.as_bytes())
        .map_err(io("write", &at))?;
    let path = dir.join(MANIFEST);
    staged
        .persist(&path)
        .map(drop)
        .map_err(|e| io("rename into place", &path)(e.error))
}

/// Checks that `dir` holds nothing, or results of the campaign with hash `hash`.
/// Returns the manifest found, if any.
pub fn check_campaign(dir: &Path, hash: &str) -> Result<Option<Manifest>, ResumeError> {
    let manifest = read_manifest(dir)?;
    if let Some(m) = &manifest
        && m.campaign_hash != hash
    {
        let found_overrides = if m.overrides.is_empty() {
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
        let found = kv
            .iter()
            .find(|(k, _)| k == "campaign_hash")
            .map_or_else(String::new, |(_, v)| v.clone());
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
/// folder and the manifest. Other files (a report, a merged copy, the lock files) are left
/// alone. This is `--force`; the exclusive lock means no writer is running there.
pub fn clear(lock: &FolderLock) -> Result<(), ResumeError> {
    let dir = lock.dir();
    for sub in ["metrics", "trajectories", ".staging"] {
        let p = dir.join(sub);
        match std::fs::remove_dir_all(&p) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(io("remove", &p)(e));
            }
            _ => {}
        }
    }
    match std::fs::remove_file(dir.join(MANIFEST)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(io("remove", &dir.join(MANIFEST))(e))
        }
        _ => Ok(()),
    }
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

/// What the metrics dataset of a folder holds: one byte per run_id, so a 10⁶-run
/// campaign costs 1 MB to scan.
#[derive(Debug, Clone)]
pub struct Scan {
    state: Vec<RunState>,
    /// The metrics parts, sorted by shard and sequence.
    pub parts: Vec<PartFile>,
    /// Rows per status string.
    pub per_status: BTreeMap<String, u64>,
}

impl Scan {
    /// The state of `run_id`.
    pub fn state(&self, run_id: u64) -> RunState {
        self.state[run_id as usize]
    }

    /// Rows present.
    pub fn rows(&self) -> u64 {
        self.per_status.values().sum()
    }

    /// Of the runs `shard` owns: (done, failed, missing), where done counts every row,
    /// failed or not.
    pub fn counts(&self, shard: Shard) -> (u64, u64, u64) {
        let (mut done, mut failed, mut missing) = (0, 0, 0);
        for id in shard.run_ids(self.state.len() as u64) {
            match self.state(id) {
                RunState::Missing => missing += 1,
                RunState::Ok => done += 1,
                RunState::Failed => {
                    done += 1;
                    failed += 1
                }
            }
        }
        (done, failed, missing)
    }

    /// The run_ids `shard` owns that are in state `wanted`, ascending.
    pub fn ids(&self, shard: Shard, wanted: &[RunState]) -> Vec<u64> {
        shard
            .run_ids(self.state.len() as u64)
            .filter(|&id| wanted.contains(&self.state(id)))
            .collect()
    }
}

/// Reads the run_id and status of every row of `DIR/metrics`, for a campaign of `runs`
/// runs, and checks that each run_id appears at most once.
pub fn scan(dir: &Path, runs: u64) -> Result<Scan, ResumeError> {
    let metrics = dir.join("metrics");
    let parts = list_parts(&metrics)?;
    let mut state = vec![RunState::Missing; runs as usize];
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
            let slot = &mut state[id as usize];
            if *slot != RunState::Missing {
                return Err(ResumeError::Duplicate {
                    dir: metrics,
                    run_id: id,
                    count: 2,
                });
            }
            *slot = if status == "ok" {
                RunState::Ok
            } else {
                RunState::Failed
            };
            *per_status.entry(status).or_default() += 1;
        }
    }
    Ok(Scan {
        state,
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

/// Removes the rows of failed runs that `shard` owns from every part that holds them, so
/// that `--retry-failed` can run them again and each run_id stays once.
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
            .filter(|(id, s)| s != "ok" && shard.owns(*id))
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

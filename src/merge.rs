//! Merging an output folder's parts into one part per dataset, rows sorted by run_id,
//! after checking that every part belongs to one campaign and holds each run_id once.
//!
//! The folder itself is already a readable dataset; merging is for handing over one file
//! per table. The merge reads each dataset into memory (about the size of its Arrow
//! arrays), which suits metrics; a large trajectories dataset is better read as a folder.
//! Like every writer here it builds its output in a staging folder and renames it into
//! place, and it never changes the folder it reads.
//!
//! It holds the folder's lock exclusively while it runs ([`FolderLock`]): a merge refuses
//! a folder whose writers are still running, and a writer that starts meanwhile waits for
//! the merge, so the merged files are one consistent state of the folder, never a part
//! being rewritten by `--retry-failed` or deleted by `--force`.

use crate::lock::{FolderLock, LockError};
use crate::output::{
    ColumnKind, ColumnSpec, OutputError, PartOptions, PartWriter, TableLayout, list_parts,
    read_part,
};
use arrow_array::{Array, RecordBatch, UInt64Array};
use arrow_schema::DataType;
use std::path::{Path, PathBuf};

/// Why a folder cannot be merged; each message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// Reading or writing a part failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Writers are running in the folder.
    #[error(transparent)]
    Lock(#[from] LockError),
    /// The folder has no metrics parts.
    #[error("{0} holds no metrics parts; run a campaign into it first")]
    Empty(PathBuf),
    /// Two parts carry different campaign hashes.
    #[error(
        "{path} belongs to campaign hash {found}, but the other parts to {expected}; \
         the folder mixes campaigns: remove the foreign parts"
    )]
    MixedCampaigns {
        /// The odd part.
        path: PathBuf,
        /// Its hash.
        found: String,
        /// The others' hash.
        expected: String,
    },
    /// A run_id appears twice.
    #[error(
        "run_id {run_id} appears more than once in {dataset}; remove the duplicated part before merging"
    )]
    Duplicate {
        /// The dataset.
        dataset: PathBuf,
        /// The run_id.
        run_id: u64,
    },
    /// The output exists already.
    #[error("{0} already exists; choose another --out or remove it")]
    OutputExists(PathBuf),
    /// A file operation failed.
    #[error("cannot {action} {path}: {source}")]
    Io {
        /// What was being done.
        action: &'static str,
        /// The path.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A column type outside the layouts dfsim writes.
    #[error("{path}: column '{column}' has type {found}, which dfsim does not write")]
    UnknownType {
        /// The part.
        path: PathBuf,
        /// The column.
        column: String,
        /// Its type.
        found: String,
    },
}

/// What a merge wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeSummary {
    /// Metrics rows, one per run_id.
    pub metrics_rows: u64,
    /// The merged files, metrics first.
    pub files: Vec<PathBuf>,
}

/// Merges `dir`'s datasets into `out`: `out/metrics/part-00000.parquet` and, when `dir`
/// has trajectories, `out/trajectories/part-00000.parquet`; or, when `out` ends in
/// `.parquet`, the metrics alone into that one file.
pub fn merge(dir: &Path, out: &Path) -> Result<MergeSummary, MergeError> {
    let single_file = out.extension().is_some_and(|e| e == "parquet");
    // An earlier merge's output is replaced; anything else (a results folder) is refused.
    if !single_file && out.join("metrics").exists() && !is_merged(out)? {
        return Err(MergeError::OutputExists(out.to_path_buf()));
    }
    let metrics_dir = dir.join("metrics");
    // No folder, nothing to lock: `load` reports it empty.
    let _lock = if dir.is_dir() {
        lock_to_read(dir)?
    } else {
        None
    };
    let (metrics, kv, hash) = load(&metrics_dir, None)?;
    let Some(metrics) = metrics else {
        return Err(MergeError::Empty(metrics_dir));
    };
    let metrics = sort_by_run_id(&metrics_dir, &metrics, true)?;
    let metrics_rows = metrics.num_rows() as u64;
    let mut files = Vec::new();
    if single_file {
        let parent = out.parent().unwrap_or(Path::new("."));
        let tmp = parent.join(format!(".dfsim-merge-{}", std::process::id()));
        let part = write_one(&tmp, &metrics, &kv)?;
        std::fs::rename(&part, out).map_err(|source| MergeError::Io {
            action: "rename into place",
            path: out.to_path_buf(),
            source,
        })?;
        let _ = std::fs::remove_dir_all(&tmp);
        let _ = std::fs::remove_dir_all(parent.join(".staging").join(tmp.file_name().unwrap()));
        files.push(out.to_path_buf());
        return Ok(MergeSummary {
            metrics_rows,
            files,
        });
    }
    // Built beside `out`, then swapped in, so an earlier merge stays whole until replaced.
    let name = out
        .file_name()
        .map_or("merged".into(), |n| n.to_string_lossy().into_owned());
    let fresh = out.with_file_name(format!(".{name}-new-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&fresh);
    write_one(&fresh.join("metrics"), &metrics, &kv)?;
    files.push(out.join("metrics").join(PART));
    drop(metrics);
    let traj_dir = dir.join("trajectories");
    if let (Some(t), kv, _) = load(&traj_dir, Some(&hash))? {
        let t = sort_by_run_id(&traj_dir, &t, false)?;
        write_one(&fresh.join("trajectories"), &t, &kv)?;
        files.push(out.join("trajectories").join(PART));
    }
    let _ = std::fs::remove_dir_all(fresh.join(".staging"));
    let manifest = dir.join(crate::resume::MANIFEST);
    if manifest.exists() {
        let _ = std::fs::copy(&manifest, fresh.join(crate::resume::MANIFEST));
    }
    swap_in(&fresh, out)?;
    Ok(MergeSummary {
        metrics_rows,
        files,
    })
}

/// File name of a merged dataset's one part.
const PART: &str = "part-00000.parquet";

/// Whether `out` holds what a merge writes: one `part-00000.parquet` per dataset and no
/// lock folder, never a results folder's parts.
fn is_merged(out: &Path) -> Result<bool, MergeError> {
    if out.join(crate::lock::LOCKS).exists() {
        return Ok(false);
    }
    for ds in ["metrics", "trajectories"] {
        let parts = crate::output::list_parts(&out.join(ds))?;
        if parts.iter().any(|p| p.seq.is_some() || p.index != 0) {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Replaces `out` (if any) by the folder `fresh`: the old one is renamed aside, the new
/// one into place, then the old one removed.
fn swap_in(fresh: &Path, out: &Path) -> Result<(), MergeError> {
    let io = |action, path: &Path| {
        let path = path.to_path_buf();
        move |source| MergeError::Io {
            action,
            path,
            source,
        }
    };
    let old = fresh.with_extension("old");
    if out.exists() {
        std::fs::rename(out, &old).map_err(io("move aside", out))?;
    }
    std::fs::rename(fresh, out).map_err(io("rename into place", out))?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// The folder's lock, exclusively; `None` when the folder is read-only to this user, where
/// no writer of this user can run either.
fn lock_to_read(dir: &Path) -> Result<Option<FolderLock>, MergeError> {
    match FolderLock::try_exclusive(dir, "merge") {
        Ok(lock) => Ok(Some(lock)),
        Err(LockError::Io { source, .. })
            if matches!(
                source.kind(),
                std::io::ErrorKind::PermissionDenied | std::io::ErrorKind::ReadOnlyFilesystem
            ) =>
        {
            Ok(None)
        }
        Err(e) => Err(e.into()),
    }
}

type Loaded = (Option<RecordBatch>, Vec<(String, String)>, String);

/// Every part of `dataset` concatenated, the first part's footer metadata, and the
/// campaign hash all parts share (checked against `expected` when given).
fn load(dataset: &Path, expected: Option<&str>) -> Result<Loaded, MergeError> {
    let mut batches = Vec::new();
    let mut first_kv = None;
    let mut hash: Option<String> = expected.map(str::to_string);
    for part in list_parts(dataset)? {
        let (b, kv) = read_part(&part.path)?;
        let found = kv
            .iter()
            .find(|(k, _)| k == "campaign_hash")
            .map_or_else(String::new, |(_, v)| v.clone());
        match &hash {
            Some(h) if *h != found => {
                return Err(MergeError::MixedCampaigns {
                    path: part.path,
                    found,
                    expected: h.clone(),
                });
            }
            _ => hash = Some(found),
        }
        first_kv.get_or_insert(kv);
        batches.extend(b);
    }
    let Some(first) = batches.first() else {
        return Ok((None, Vec::new(), hash.unwrap_or_default()));
    };
    let all = arrow_select::concat::concat_batches(&first.schema(), &batches)
        .map_err(|e| OutputError::parquet(dataset, e.into()))?;
    let kv = first_kv
        .unwrap_or_default()
        .into_iter()
        .filter(|(k, _)| !k.starts_with("ARROW:"))
        .collect();
    Ok((Some(all), kv, hash.unwrap_or_default()))
}

/// The rows stably sorted by run_id; with `unique`, a repeated run_id is an error.
fn sort_by_run_id(
    dataset: &Path,
    batch: &RecordBatch,
    unique: bool,
) -> Result<RecordBatch, MergeError> {
    let ids = batch
        .column_by_name("run_id")
        .and_then(|c| c.as_any().downcast_ref::<UInt64Array>())
        .ok_or_else(|| OutputError::ColumnNotFound {
            path: dataset.to_path_buf(),
            column: "run_id".into(),
        })?;
    let mut order: Vec<u32> = (0..ids.len() as u32).collect();
    order.sort_by_key(|&i| ids.value(i as usize));
    if unique
        && let Some(w) = order
            .windows(2)
            .find(|w| ids.value(w[0] as usize) == ids.value(w[1] as usize))
    {
        return Err(MergeError::Duplicate {
            dataset: dataset.to_path_buf(),
            run_id: ids.value(w[0] as usize),
        });
    }
    let indices = arrow_array::UInt32Array::from(order);
    arrow_select::take::take_record_batch(batch, &indices)
        .map_err(|e| OutputError::parquet(dataset, e.into()).into())
}

/// The layout of a batch dfsim wrote, recovered from its Arrow schema.
fn layout_of(dataset: &Path, batch: &RecordBatch) -> Result<TableLayout, MergeError> {
    let mut columns = Vec::new();
    for f in batch.schema().fields() {
        let kind = match f.data_type() {
            DataType::UInt64 => ColumnKind::U64,
            DataType::Float64 => ColumnKind::F64,
            DataType::Utf8 => ColumnKind::Utf8,
            DataType::Boolean => ColumnKind::Bool,
            DataType::Dictionary(..) => ColumnKind::Utf8Dict,
            other => {
                return Err(MergeError::UnknownType {
                    path: dataset.to_path_buf(),
                    column: f.name().clone(),
                    found: other.to_string(),
                });
            }
        };
        let c = ColumnSpec::new(f.name().clone(), kind, "");
        columns.push(if f.is_nullable() { c.nullable() } else { c });
    }
    Ok(TableLayout::new(columns)?)
}

/// Writes `batch` as `dataset/part-00000.parquet`, staged then renamed.
fn write_one(
    dataset: &Path,
    batch: &RecordBatch,
    kv: &[(String, String)],
) -> Result<PathBuf, MergeError> {
    let layout = layout_of(dataset, batch)?;
    let options = PartOptions {
        key_value: kv.to_vec(),
        ..PartOptions::default()
    };
    let mut w = PartWriter::create(dataset, 0, &layout, &options)?;
    // Slices keep the encoder's buffers to one row group at a time.
    let step = options.max_row_group_rows;
    let mut at = 0;
    while at < batch.num_rows() {
        let n = step.min(batch.num_rows() - at);
        w.write_record_batch(&batch.slice(at, n))?;
        at += n;
    }
    Ok(w.finish()?.path)
}

//! The metrics dataset a comparison reads: the output layer's [`MetricsTable`], shared
//! with the report, and where to find it.

use std::path::{Path, PathBuf};

pub use crate::output::{Column, MetricsTable};

/// The metrics dataset of `dir`: `dir/metrics` when it exists, else `dir` itself, so both
/// a run folder and its `metrics` folder are accepted.
pub fn metrics_dir(dir: &Path) -> PathBuf {
    let m = dir.join("metrics");
    if m.is_dir() { m } else { dir.to_path_buf() }
}

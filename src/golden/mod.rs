//! Golden data and regression checks: record a sampled campaign's metrics once, then
//! compare later results with it, column by column, under per-column tolerances.
//!
//! - [`table`] finds a metrics dataset, read whole as the output layer's
//!   [`MetricsTable`] (and written back);
//! - [`manifest`] is the `golden.json` beside a golden dataset: campaign hash, dfsim
//!   version, sample, tolerances;
//! - [`tolerance`] parses rules (`nrmse_*: rel 1e-6, abs 1e-12`) and holds the defaults;
//! - [`mod@compare`] matches rows by `run_id` and judges every value, returning data;
//! - [`text`] and [`junit`] render that data for people and for CI.
//!
//! Choosing which runs to record is [`crate::campaign::sample`]'s job; running them is
//! [`crate::engine`]'s. This module never runs a simulation.

pub mod compare;
pub mod junit;
pub mod manifest;
pub mod table;
pub mod text;
pub mod tolerance;

pub use compare::{Comparison, compare};
pub use manifest::GoldenManifest;
pub use table::{MetricsTable, metrics_dir};
pub use tolerance::{Rule, Tolerance, Tolerances};

use std::path::PathBuf;

use crate::config::ConfigError;
use crate::output::OutputError;

/// Why golden data or results cannot be used; every variant is "unusable input" (exit 2).
#[derive(Debug, thiserror::Error)]
pub enum GoldenError {
    /// Reading or writing a Parquet dataset failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A file could not be read or written.
    #[error("cannot access {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// `golden.json` does not parse.
    #[error("{path} is not a golden manifest: {source}")]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// A tolerance rule does not parse.
    #[error(transparent)]
    Tolerance(#[from] ConfigError),
}

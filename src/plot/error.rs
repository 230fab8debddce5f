//! What can go wrong while reading a campaign back and drawing it.

use std::path::PathBuf;

use crate::output::OutputError;

/// An error of the plot layer; each message says what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Reading a dataset failed in the output layer.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A file could not be read or written.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done: "read", "write".
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The dataset folder holds no part.
    #[error("no Parquet part in {}; run the campaign first (`dfsim run CAMPAIGN --out DIR`{hint})", dataset.display())]
    EmptyDataset {
        /// The dataset folder.
        dataset: PathBuf,
        /// A hint on the flag that writes this dataset, or "".
        hint: &'static str,
    },
    /// The requested run is not in the dataset.
    #[error("run {run_id} is not in {} ({runs} runs there); pick a run_id from the metrics", dataset.display())]
    NoSuchRun {
        /// The requested run.
        run_id: u64,
        /// The dataset searched.
        dataset: PathBuf,
        /// Number of runs found there.
        runs: usize,
    },
    /// A column the figure needs is missing or not of a usable type.
    #[error("no usable column '{column}' in {table}; expected one of: {}", known.join(", "))]
    Column {
        /// The requested column.
        column: String,
        /// "metrics" or "trajectories".
        table: &'static str,
        /// The columns that would do.
        known: Vec<String>,
    },
    /// The output file's extension names no supported format.
    #[error("cannot tell the image format of {}; name the file .png or .svg", path.display())]
    UnknownFormat {
        /// The output path.
        path: PathBuf,
    },
    /// plotters failed while drawing.
    #[error("drawing failed: {message}")]
    Draw {
        /// plotters' message.
        message: String,
    },
}

impl PlotError {
    pub(crate) fn draw(e: impl std::fmt::Display) -> Self {
        PlotError::Draw {
            message: e.to_string(),
        }
    }
}

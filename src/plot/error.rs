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
    /// An ASD figure was asked of a run whose campaign declares no noise.
    #[error(
        "run {run_id} of campaign '{campaign}' has no noise (its metrics have no noise_seed column); the ASD figure needs a campaign that declares [noise]"
    )]
    NotANoiseRun {
        /// The requested run.
        run_id: u64,
        /// Its campaign.
        campaign: String,
    },
    /// A run's trajectories are too short for the ASD figure's Welch estimate.
    #[error(
        "run {run_id} has {samples} trajectory samples per system; the ASD figure needs at least {needed} (8 Welch averages of the shortest segment); run a longer [sim] duration_s"
    )]
    TooFewSamples {
        /// The run.
        run_id: u64,
        /// Samples per system found.
        samples: usize,
        /// Samples needed.
        needed: usize,
    },
    /// A run's trajectories are not one uniform time grid shared by both systems.
    #[error(
        "the trajectories of run {run_id} are not sampled on one uniform grid shared by prototype and model ({detail}); the ASD figure needs the per-step rows of `dfsim run --trajectories`"
    )]
    UnevenSampling {
        /// The run.
        run_id: u64,
        /// What differs.
        detail: String,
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

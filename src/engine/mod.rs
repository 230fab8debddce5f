//! Running a campaign: from a validated [`Campaign`] to records in a sink, with the resume
//! policy of an output folder.
//!
//! The engine sits above [`crate::campaign`] and [`crate::sim`], which know nothing of
//! each other: [`setup`] turns a run's parameters into a [`crate::sim::PairSetup`],
//! [`batch`] runs them in parallel and hands [`crate::record::RunRecord`]s to one sink on a
//! writer thread, [`run`] applies an output folder's resume policy around it, and
//! [`golden`] records golden data with the same pieces. It returns data and prints
//! nothing; the binary reports.

pub mod batch;
pub mod golden;
pub mod rerun;
pub mod run;
pub mod setup;

pub use batch::{BatchOptions, SinkFailed, Summary, run_campaign};
pub use run::{Job, Outcome, Resume, RunReport, RunRequest};
pub use setup::CampaignSetup;

use crate::campaign::Campaign;
use crate::golden::GoldenError;
use crate::output::OutputError;
use crate::resume::ResumeError;
use crate::shard::Shard;
use std::path::PathBuf;

/// Why a campaign could not be run into its folder; each message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The folder's manifest or parts forbid the run, or cannot be read.
    #[error(transparent)]
    Resume(Box<ResumeError>),
    /// A dataset folder cannot be listed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// `--force` could not delete the folder's results.
    #[error("cannot clear {}", dir.display())]
    Clear {
        /// The output folder.
        dir: PathBuf,
        /// The cause.
        #[source]
        source: Box<ResumeError>,
    },
    /// The shard has parts, and the request neither resumes nor forces.
    #[error(
        "{} already holds results of shard {shard}; pass --resume to run only the missing runs, \
         --retry-failed to also rerun the failed ones, or --force to start over",
        metrics.display()
    )]
    ShardStarted {
        /// The metrics folder.
        metrics: PathBuf,
        /// The shard.
        shard: Shard,
    },
    /// Trajectories asked for on a folder started without them.
    #[error(
        "{} was started without trajectories; resume it without --trajectories, or start over with --force",
        dir.display()
    )]
    NoTrajectories {
        /// The output folder.
        dir: PathBuf,
    },
    /// The worker pool could not start.
    #[error("cannot start worker threads")]
    Threads(#[source] rayon::ThreadPoolBuildError),
    /// The sink failed while the runs went on.
    #[error(transparent)]
    Sink(#[from] SinkFailed),
    /// The last part of a run could not be committed.
    #[error("cannot commit the last Parquet part")]
    Commit(#[source] OutputError),
    /// The manifest was deleted while the runs went on.
    #[error("the manifest vanished during the run")]
    ManifestVanished,
    /// The golden folder already holds golden data.
    #[error("{} already holds golden data; remove it to record again", dir.display())]
    GoldenExists {
        /// The golden folder.
        dir: PathBuf,
    },
    /// The golden part could not be committed.
    #[error("cannot finish the Parquet part")]
    FinishGolden(#[source] OutputError),
    /// `golden.json` could not be written.
    #[error(transparent)]
    Golden(#[from] GoldenError),
}

impl From<ResumeError> for EngineError {
    fn from(e: ResumeError) -> Self {
        Self::Resume(Box::new(e))
    }
}

/// A rayon pool of `threads` workers (0: all cores); runs go on it, never on the global pool.
pub fn pool(threads: usize) -> Result<rayon::ThreadPool, EngineError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(EngineError::Threads)
}

/// The provenance every part's footer starts with: dfsim version and the campaign's name,
/// hash and seed.
pub fn provenance(campaign: &Campaign) -> Vec<(String, String)> {
    vec![
        (
            "dfsim_version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        ("campaign_name".to_string(), campaign.name.clone()),
        ("campaign_hash".to_string(), campaign.source_hash.clone()),
        ("campaign_seed".to_string(), campaign.seed.to_string()),
    ]
}

//! `dfsim sensitivity`: a campaign's `[montecarlo]` parameters run as a Saltelli or Morris
//! design into an ordinary results folder, then ranked by their indices on the metrics.

use anyhow::Result;
use dfsim::engine::{Job, RunRequest};
use dfsim::output::MetricsTable;
use dfsim::sensitivity::study::{self, Method, Study};
use dfsim::shard::Shard;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;

/// Arguments of `dfsim sensitivity`.
#[derive(clap::Args)]
pub(crate) struct SensitivityArgs {
    /// The campaign file (TOML) with a [montecarlo] block: its parameters and their
    /// distributions are what is ranked, at the campaign's one grid point.
    pub campaign: PathBuf,
    /// The results folder: DIR/metrics, DIR/manifest.json like any run, and
    /// DIR/sensitivity.parquet. Run the same command again to finish an interrupted study.
    #[arg(long)]
    pub out: PathBuf,
    /// sobol: S1 and ST with bootstrap intervals from N·(d + 2) runs; morris: μ* and σ
    /// of the elementary effects from r·(d + 1) runs.
    #[arg(long, default_value = "sobol", value_parser = ["sobol", "morris"])]
    pub method: String,
    /// Saltelli rows N (sobol, default 64) or trajectories r (morris, default 10); ≥ 2.
    #[arg(long, value_name = "N")]
    pub samples: Option<u64>,
    /// Grid levels of the Morris design: even, ≥ 2 (default 4).
    #[arg(long, value_name = "P")]
    pub levels: Option<u64>,
    /// The metrics columns to analyse, as globs like the compare rules (repeatable;
    /// default nrmse_*).
    #[arg(long = "metric", value_name = "PATTERN")]
    pub metric: Vec<String>,
    /// Override a scalar of the file, as for `run` (repeatable; part of the hash).
    #[arg(long = "set", value_name = "PATH=VALUE", num_args = 1, action = clap::ArgAction::Append, value_parser = dfsim::campaign::parse_override)]
    pub set: Vec<(String, String)>,
    /// Worker threads (default: SLURM_CPUS_PER_TASK when set, else all cores; the data do
    /// not depend on it).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run shard I of N only (as for `run`); the indices are computed once every shard is done.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// No progress bar and no log lines (the table is still printed).
    #[arg(long, short)]
    pub quiet: bool,
}

/// `dfsim sensitivity`: check, run the design's missing runs, then compute and print the
/// indices when every run has a row.
pub(crate) fn sensitivity(args: &SensitivityArgs) -> Result<ExitCode> {
    let study = Study::new(
        Method::parse(&args.method)?,
        args.samples,
        args.levels,
        args.metric.clone(),
    )?;
    let mut source = crate::read_source(&args.campaign, &args.set, &[])?;
    study::check_campaign(&crate::build(&source)?)?;
    source.overrides.extend(study.overrides());
    let campaign = crate::build(&source)?;
    let metrics = study::select_metrics(&campaign, &study.metrics)?;
    let (shard, _) = Shard::detect(args.shard.as_deref(), None, &crate::env)?;
    let request = RunRequest {
        shard,
        threads: args
            .threads
            .or_else(|| dfsim::shard::slurm_threads(&crate::env))
            .unwrap_or(0),
        ..RunRequest::missing_runs(args.out.clone(), source)
    };
    let job = Job::prepare(campaign.clone(), &request)?;
    crate::install_cancel("the same dfsim sensitivity command".into(), args.quiet)?;
    let (name, total) = (campaign.name.clone(), campaign.len());
    let outcome = crate::with_progress(job, args.quiet, |todo, threads| {
        format!(
            "dfsim: sensitivity of '{name}' ({}, N = {}): {todo} of {total} runs to do, shard {shard}, on {threads} threads",
            study.method.name(),
            study.samples
        )
    })?;
    let interrupted = crate::CANCEL.load(Ordering::SeqCst);
    let missing = dfsim::resume::status_report(&args.out, None)?.total.missing;
    if interrupted || missing > 0 {
        if !args.quiet {
            eprintln!(
                "dfsim: {missing} runs of the design have no row yet; run the same command \
                 again (without --shard once every shard is done) to finish and compute the indices"
            );
        }
        return Ok(crate::run_exit(&outcome, interrupted));
    }
    let table = MetricsTable::read(&args.out.join("metrics"))?;
    let rows = study::analyse(&campaign, &table, &metrics, &args.out)?;
    let path = study::write(&campaign, &rows, &args.out)?;
    print!("{}", study::table_text(&rows));
    if !args.quiet {
        eprintln!(
            "dfsim: {} runs ({} failed); indices in {}",
            total,
            outcome.failed,
            path.display()
        );
    }
    Ok(crate::run_exit(&outcome, false))
}

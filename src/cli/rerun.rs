//! `dfsim rerun`: chosen runs of a results folder computed again from its own record.

use anyhow::Result;
use dfsim::engine::{Job, RunRequest};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::Ordering;

/// Arguments of `dfsim rerun`.
#[derive(clap::Args)]
#[command(group = clap::ArgGroup::new("which").required(true).args(["runs", "worst"]))]
pub(crate) struct RerunArgs {
    /// The folder a `run` wrote; it is read, never changed.
    pub dir: PathBuf,
    /// The run_ids to compute again, separated by commas: `--runs 3,17,42`.
    #[arg(long, value_name = "ID,ID,...")]
    pub runs: Option<String>,
    /// The K ok runs with the largest METRIC (ties by the smaller run_id): `--worst nrmse_x:5`.
    #[arg(long, value_name = "METRIC:K")]
    pub worst: Option<String>,
    /// Also write the runs' trajectories (for `dfsim plot`).
    #[arg(long)]
    pub trajectories: bool,
    /// The new folder (run again with the same arguments to finish an interrupted rerun).
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads (default: all cores; the data do not depend on it).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar and no log lines.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `dfsim rerun`: the chosen runs of DIR from DIR's own record, into a new folder.
pub(crate) fn rerun(args: &RerunArgs) -> Result<ExitCode> {
    use dfsim::engine::rerun::{self, Selection};
    let selection = match (&args.runs, &args.worst) {
        (Some(list), _) => Selection::runs(list)?,
        (None, Some(worst)) => Selection::worst(worst)?,
        (None, None) => anyhow::bail!("give --runs ID,ID,... or --worst METRIC:K"),
    };
    let same = |a: &Path, b: &Path| {
        a.canonicalize()
            .ok()
            .is_some_and(|a| b.canonicalize().ok() == Some(a))
    };
    if same(&args.dir, &args.out) {
        anyhow::bail!(
            "--out must be a new folder, not {} itself",
            args.dir.display()
        );
    }
    let (manifest, source) = crate::folder_source(&args.dir, args.quiet)?;
    let campaign = crate::build(&source)?;
    let ids = rerun::choose(&args.dir, &selection, campaign.len())?;
    let request = RunRequest {
        campaign_file: manifest.campaign_file,
        run_ids: Some(ids.clone()),
        trajectories: args.trajectories,
        threads: args.threads.unwrap_or(0),
        ..RunRequest::missing_runs(args.out.clone(), source)
    };
    let job = Job::prepare(campaign, &request)?;
    // The rerun's request resumes what is missing in --out, so the same command finishes it.
    crate::install_cancel("the same dfsim rerun command".to_string(), args.quiet)?;
    let from = args.dir.display().to_string();
    let outcome = crate::with_progress(job, args.quiet, |todo, threads| {
        format!(
            "dfsim: rerun of {} runs of {from}: {todo} to do, on {threads} threads",
            ids.len()
        )
    })?;
    let interrupted = crate::CANCEL.load(Ordering::SeqCst);
    if !args.quiet {
        eprintln!(
            "dfsim: run_ids {ids:?} of {from}: {} done, {} failed, {} missing; results in {}",
            outcome.done,
            outcome.failed,
            outcome.missing,
            args.out.join("metrics").display()
        );
    }
    Ok(crate::run_exit(&outcome, interrupted))
}

//! The `dfsim` command line: parse, load, run, report, exit with a status.
//!
//! Exit status: 0 when every run is ok, 1 when some runs failed (or, for `run`, `status`
//! and `merge`, some are still missing), 2 for unusable input or an I/O failure, 130 when
//! Ctrl-C or SIGTERM stopped a run (its finished runs are committed). `audit` and `design` exit 1 when they find a distortion or a factor
//! outside the facility's range.

mod cli;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dfsim::campaign::Campaign;
use dfsim::campaign::sample::SampleSize;
use dfsim::dataset::PartPolicy;
use dfsim::engine::golden::{GoldenRequest, Recorded};
use dfsim::engine::{Job, Resume, RunRequest, Summary};
use dfsim::progress;
use dfsim::resume;
use dfsim::shard::{Shard, ShardSource};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(
    name = "dfsim",
    version,
    about = "Similarity campaigns for drag-free satellite ground simulators"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a campaign (or one shard of it) and write its metrics and trajectories as
    /// Parquet under DIR.
    Run(RunArgs),
    /// Report done, failed and missing runs per shard of the campaign under DIR.
    Status {
        /// The folder a `run` wrote.
        dir: PathBuf,
        /// Report per shard of this count (default: the count in DIR/manifest.json).
        #[arg(long)]
        shards: Option<u32>,
        /// text, or json: one object (schemas/status.schema.json) on stdout.
        #[arg(long, default_value = "text", value_parser = ["text", "json"])]
        format: String,
    },
    /// Merge DIR's parts into one part per dataset, rows sorted by run_id.
    Merge {
        /// The folder a `run` wrote; it is read, never changed.
        dir: PathBuf,
        /// A new folder (OUT/metrics/part-00000.parquet, OUT/trajectories/...), or a
        /// file ending in .parquet for the metrics alone (default: DIR/merged).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run a stratified sample of a campaign and record it as golden data under DIR.
    Golden {
        /// The campaign file (TOML).
        campaign: PathBuf,
        /// How many runs: N or P% (e.g. 6 or 1%).
        #[arg(long, value_name = "N|P%")]
        sample: SampleSize,
        /// Output folder: DIR/metrics/part-00000.parquet and DIR/golden.json.
        #[arg(long)]
        out: PathBuf,
        /// Override a scalar of the file, as for `run` (repeatable; part of the hash).
        #[arg(long = "set", value_name = "PATH=VALUE", num_args = 1, action = clap::ArgAction::Append, value_parser = dfsim::campaign::parse_override)]
        set: Vec<(String, String)>,
        /// Worker threads (default: all cores; the data do not depend on it).
        #[arg(long)]
        threads: Option<usize>,
        /// No log lines.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Compare results with golden data by run_id; exit 0 within tolerance, 1 on a regression.
    Compare {
        /// A folder written by `run` (or its metrics folder).
        results: PathBuf,
        /// A folder written by `golden` (or by `run`).
        golden: PathBuf,
        /// A rule 'PATTERN: exact | ignore | rel X[, abs Y]', tried before the others (repeatable).
        #[arg(long = "tolerance", value_name = "RULE")]
        tolerance: Vec<String>,
        /// A TOML file (e.g. the campaign) whose [compare] tolerances come next.
        #[arg(long, value_name = "FILE")]
        tolerances: Option<PathBuf>,
        /// Report format; json: one object (schemas/compare.schema.json).
        #[arg(long, default_value = "text", value_parser = ["text", "junit", "json"])]
        format: String,
        /// Write the report here instead of stdout (the verdict still goes to stderr).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Offenders listed.
        #[arg(long, default_value_t = 20)]
        top: usize,
    },
    /// Print the number of runs and the axes of a campaign, or write its run table, without running it.
    Plan {
        /// The campaign file (TOML).
        campaign: PathBuf,
        /// Override a scalar of the file: `--set scaling.lambda_t=0.5` (repeatable).
        #[arg(long = "set", value_name = "PATH=VALUE", num_args = 1, action = clap::ArgAction::Append, value_parser = dfsim::campaign::parse_override)]
        set: Vec<(String, String)>,
        /// Add a grid axis, or replace the file's axis over PATH: `--sweep
        /// scaling.lambda_t=0.1,0.5,1` or `PATH=linspace(a,b,n)` / `logspace(a,b,n)`
        /// (repeatable; part of the campaign hash, like --set).
        #[arg(long = "sweep", value_name = "PATH=SPEC", num_args = 1, action = clap::ArgAction::Append, value_parser = dfsim::campaign::parse_override)]
        sweep: Vec<(String, String)>,
        /// text: a summary; json: the summary as one object (schemas/plan.schema.json); csv:
        /// the run table (to --out, or stdout); parquet: the run table as DIR/part-00000.parquet.
        #[arg(long, default_value = "text", value_parser = ["text", "json", "csv", "parquet"])]
        format: String,
        /// Output file (csv) or dataset folder (parquet).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print every variable's scale factor, its law and its value (eqs. 39, 56); exit 1
    /// when a constraint of the governing equations (λ_x1 = λ_x, eq. 7) is violated.
    Scaling {
        /// λ_M, mass factor (model over prototype).
        #[arg(long, allow_negative_numbers = true)]
        lambda_m: f64,
        /// λ_x, body-frame length factor.
        #[arg(long, allow_negative_numbers = true)]
        lambda_x: f64,
        /// λ_x1, test-mass-frame length factor.
        #[arg(long, allow_negative_numbers = true)]
        lambda_x1: f64,
        /// λ_t, time factor.
        #[arg(long, allow_negative_numbers = true)]
        lambda_t: f64,
        /// Output format.
        #[arg(long, default_value = "text", value_parser = ["text", "json", "csv"])]
        format: String,
    },
    /// Check a campaign's model values against the scaling laws; exit 1 on any distortion.
    Audit {
        /// The campaign file (TOML).
        campaign: PathBuf,
        /// Override a scalar of the file, as for `run` (repeatable).
        #[arg(long = "set", value_name = "PATH=VALUE", num_args = 1, action = clap::ArgAction::Append, value_parser = dfsim::campaign::parse_override)]
        set: Vec<(String, String)>,
        /// text, or json: one object (schemas/audit.schema.json).
        #[arg(long, default_value = "text", value_parser = ["text", "json"])]
        format: String,
    },
    /// Print the basic factors a facility admits (eqs. 40-47); exit 1 if a campaign's fall outside.
    Design {
        /// The design file (TOML with [facility] and [prototype]).
        facility: PathBuf,
        /// A campaign whose factors to check.
        #[arg(long)]
        campaign: Option<PathBuf>,
        /// Output format.
        #[arg(long, default_value = "text", value_parser = ["text", "json"])]
        format: String,
    },
    /// Draw one run's prototype/model comparison (x, y, φ, x1, x2 against time) from DIR.
    ///
    /// A run of a campaign that declares [noise] also gets its ASD comparison (Welch ASD
    /// of the prototype and the scaled-up model, log-log) beside OUT as STEM-asd.EXT:
    /// `--out run0.png` writes run0.png and run0-asd.png.
    Plot {
        /// The folder a `run --trajectories` wrote.
        dir: PathBuf,
        /// The run to draw (the run_id column of the metrics).
        #[arg(long)]
        run: u64,
        /// Output image, .png or .svg; a noise run's ASD figure goes to STEM-asd.EXT.
        #[arg(long, default_value = "comparison.png")]
        out: PathBuf,
        /// raw: the model as it ran; scaled: the model scaled up; both: two columns.
        #[arg(long, default_value = "both")]
        mode: dfsim::plot::ComparisonMode,
        /// Print nothing but errors.
        #[arg(long)]
        quiet: bool,
    },
    /// Write one self-contained HTML report of the campaign under DIR.
    Report {
        /// The folder a `run` wrote.
        dir: PathBuf,
        /// Output file (default: DIR/report.html).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Heat-map columns, horizontal then vertical (e.g. axis_controller_gain_scale).
        #[arg(long, num_args = 2, value_names = ["X", "Y"], default_values = ["lambda_t", "lambda_m"])]
        heat: Vec<String>,
        /// The metric of the heat map and of the best/worst tables.
        #[arg(long, default_value = "nrmse_x")]
        metric: String,
        /// Print nothing but errors.
        #[arg(long)]
        quiet: bool,
    },
    /// Compute chosen runs of DIR again, from DIR's own record (its campaign copy, --set
    /// options and seed), into a new folder: their metrics rows equal DIR's (wall time
    /// aside), and with --trajectories `dfsim plot OUT --run ID` draws them.
    Rerun(cli::rerun::RerunArgs),
    /// Compare measured runs of the built testbed with the simulated prototype: each run
    /// scaled up by the campaign's laws, at homologous times, one metrics row per run
    /// (source = measured) under DIR, as `run --trajectories` writes them, so that
    /// `dfsim plot DIR --run I` draws run I. The file format is schemas/measured.md.
    Replay(cli::replay::ReplayArgs),
    /// Rank a campaign's [montecarlo] parameters by their Sobol' indices (or Morris
    /// effects) on the metrics: the design runs as an ordinary, resumable campaign in DIR,
    /// the indices go to DIR/sensitivity.parquet and a table on stdout.
    Sensitivity(cli::sensitivity::SensitivityArgs),
    /// Find how far each built quantity may be off its nominal before a similarity budget
    /// breaks, and the yield of all of them together.
    Tolerance(cli::tolerance::ToleranceArgs),
    /// Fit the built testbed's parameters (stiffness errors, damping, pendulum mass and
    /// CoM offset, thrust efficiency, sensor delay) to measured runs by least squares on the
    /// simulated model side; writes DIR/calibration.toml and prints each estimate with its
    /// 95 % interval, the residual against the sensor noise and what cannot be identified.
    Calibrate(cli::calibrate::CalibrateArgs),
    /// From a calibration, the change that restores similarity (a trim of each pendulum,
    /// or with --fixed-hardware the λ_t, control period and gains that fit the testbed as
    /// built), written as a complete campaign NEW.toml; prints the residual distortion
    /// and the nrmse of the campaign as built and corrected, simulated.
    Rescale(cli::rescale::RescaleArgs),
}

/// Arguments of `dfsim run`.
#[derive(clap::Args)]
struct RunArgs {
    /// The campaign file (TOML). With --resume or --retry-failed it may be left out: the
    /// folder's own copy (DIR/campaign.toml) and its recorded --set options are run.
    campaign: Option<PathBuf>,
    /// Output folder: DIR/metrics/part-{shard:05}-{seq:05}.parquet, DIR/trajectories/...,
    /// DIR/manifest.json.
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (default: SLURM_CPUS_PER_TASK when set, else all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Also write trajectories (same as [output] trajectories = true).
    #[arg(long)]
    trajectories: bool,
    /// No progress bar and no log lines.
    #[arg(long, short)]
    quiet: bool,
    /// Stop at the first failed run (after committing the runs finished so far).
    #[arg(long)]
    fail_fast: bool,
    /// Continue an interrupted DIR: run only the run_ids that have no row yet.
    #[arg(long)]
    resume: bool,
    /// Run again the run_ids whose status is not ok (implies --resume); their old rows
    /// are removed, so each run_id stays once.
    #[arg(long)]
    retry_failed: bool,
    /// Delete the results DIR holds (metrics, trajectories, manifest) and start over,
    /// even when they belong to another campaign. Never use it in an array job.
    #[arg(long)]
    force: bool,
    /// Wall-time limit per run, in seconds (overrides [campaign] run_time_limit_s).
    #[arg(long, value_name = "SECONDS")]
    run_time_limit: Option<f64>,
    /// Run shard I of N: the run_ids r with r mod N = I (default: from SLURM_ARRAY_TASK_*,
    /// JOB_COMPLETION_INDEX or AWS_BATCH_JOB_ARRAY_*, else the whole campaign).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Number of shards of a Kubernetes Indexed Job (its spec.completions).
    #[arg(long, value_name = "N")]
    shard_count: Option<u32>,
    /// Override a scalar of the file: `--set controller.kp_x=180` (repeatable); the
    /// overrides are part of the campaign hash, so resume and shards must repeat them.
    #[arg(long = "set", value_name = "PATH=VALUE", num_args = 1, action = clap::ArgAction::Append, value_parser = dfsim::campaign::parse_override)]
    set: Vec<(String, String)>,
    /// Add a grid axis, or replace the file's axis over PATH: `--sweep
    /// scaling.lambda_t=0.1,0.5,1` or `PATH=linspace(a,b,n)` / `logspace(a,b,n)`
    /// (repeatable; part of the campaign hash, like --set).
    #[arg(long = "sweep", value_name = "PATH=SPEC", num_args = 1, action = clap::ArgAction::Append, value_parser = dfsim::campaign::parse_override)]
    sweep: Vec<(String, String)>,
    /// Run only a stratified sample: N runs or P% of them (the same run_ids and rows as
    /// in the full campaign); combines with --shard and --resume.
    #[arg(long, value_name = "N|P%")]
    sample: Option<SampleSize>,
    /// Commit a part every this many runs.
    #[arg(long, default_value_t = 4096, value_name = "RUNS")]
    part_runs: u64,
    /// Commit a part at least this often, in seconds.
    #[arg(long, default_value_t = 30.0, value_name = "SECONDS")]
    part_seconds: f64,
    /// text, or json: the closing summary also as one object (schemas/run.schema.json)
    /// on stdout.
    #[arg(long, default_value = "text", value_parser = ["text", "json"])]
    format: String,
}

/// Set by Ctrl-C or SIGTERM: the run stops after the current chunk and commits it.
static CANCEL: AtomicBool = AtomicBool::new(false);

/// Exit status of a run stopped by Ctrl-C or SIGTERM, as a shell reports SIGINT.
const EXIT_INTERRUPTED: u8 = 130;

/// A campaign file with `--set` overrides applied.
fn load_with(path: &Path, set: &[(String, String)]) -> Result<Campaign> {
    build(&read_source(path, set, &[])?)
}

/// A campaign file's text with the overrides and sweeps to apply over it.
fn read_source(
    path: &Path,
    set: &[(String, String)],
    sweep: &[(String, String)],
) -> Result<resume::RecordedCampaign> {
    let bytes = std::fs::read(path)
        .with_context(|| format!("cannot read campaign file {}", path.display()))?;
    let file = path.display().to_string();
    let text = dfsim::config::utf8(&bytes, &file)?.to_string();
    Ok(resume::RecordedCampaign {
        text,
        file,
        overrides: set.to_vec(),
        sweeps: sweep.to_vec(),
        from_copy: false,
    })
}

/// The campaign a results folder records, with a note when the folder predates its copy.
fn folder_source(dir: &Path, quiet: bool) -> Result<(resume::Manifest, resume::RecordedCampaign)> {
    let (manifest, source) = resume::recorded_campaign(dir)?;
    if !quiet && !source.from_copy {
        eprintln!(
            "dfsim: note: {} predates its campaign copy; using {}, as its manifest names it",
            dir.display(),
            source.file
        );
    }
    Ok((manifest, source))
}

/// The campaign of `source`, overrides applied.
fn build(source: &resume::RecordedCampaign) -> Result<Campaign> {
    Ok(Campaign::from_toml_with_sweeps(
        &source.text,
        &source.file,
        &source.overrides,
        &source.sweeps,
    )?)
}

/// An error that means the input or the environment is unusable (exit status 2).
fn load(path: &Path) -> Result<Campaign> {
    load_with(path, &[])
}

/// Refuses a `--run ID` that `campaign` (read from `path`) does not have.
fn check_run(path: &Path, campaign: &Campaign, run: u64) -> Result<()> {
    anyhow::ensure!(
        run < campaign.len(),
        "--run {run} is not a run of {} (it has {} runs, 0 to {})",
        path.display(),
        campaign.len(),
        campaign.len().saturating_sub(1)
    );
    Ok(())
}

fn env(k: &str) -> Option<String> {
    std::env::var(k).ok()
}

/// `dfsim run`: warn about a distorted model, prepare the shard under the folder's resume
/// policy, run it with a progress bar, report.
fn run(args: &RunArgs) -> Result<ExitCode> {
    let source = match (&args.campaign, args.resume || args.retry_failed) {
        (Some(path), _) => read_source(path, &args.set, &args.sweep)?,
        (None, true) if !args.set.is_empty() || !args.sweep.is_empty() => anyhow::bail!(
            "--set and --sweep need the campaign file: without one, {} is resumed as it was started",
            args.out.display()
        ),
        (None, true) => folder_source(&args.out, args.quiet)?.1,
        (None, false) => anyhow::bail!(
            "give the campaign file to run, or pass --resume to continue {} from its own record",
            args.out.display()
        ),
    };
    // The load checks every value of a long axis on the run's own threads.
    let campaign = dfsim::engine::pool(run_threads(args))?.install(|| build(&source))?;
    let audit = dfsim::audit::audit(&campaign);
    if !args.quiet && !audit.is_consistent() {
        eprintln!(
            "dfsim: warning: distorted model; the runs go on\n{}",
            audit.to_text()
        );
    }
    let (request, source) = run_request(args, source)?;
    let job = Job::prepare(campaign, &request)?;
    if !args.quiet {
        for o in &job.orphans {
            eprintln!(
                "dfsim: removed {}: its metrics part was never committed, so its runs run again",
                o.display()
            );
        }
        if let Some(n) = job.retried {
            eprintln!("dfsim: {n} failed runs to run again");
        }
    }
    install_cancel(
        progress::resume_command(args.campaign.as_deref(), &args.out),
        args.quiet,
    )?;
    let (name, total) = (job.campaign().name.clone(), job.campaign().len());
    let of = match job.sampled() {
        Some(n) => format!("{n} sampled runs (a sample of the campaign's {total})"),
        None => format!("{total} paired runs"),
    };
    let t0 = Instant::now();
    let outcome = with_progress(job, args.quiet, |todo, threads| {
        let from = match source {
            ShardSource::Whole => String::new(),
            s => format!(", shard {} ({s:?})", request.shard),
        };
        format!("dfsim: campaign '{name}': {todo} of {of} to do{from}, on {threads} threads")
    })?;
    let interrupted = CANCEL.load(Ordering::SeqCst);
    let secs = t0.elapsed().as_secs_f64();
    if !args.quiet {
        report_run(&outcome, &request, secs, interrupted);
    }
    if args.format == "json" {
        let report = dfsim::engine::RunReport::new(&name, &request, &outcome, secs, interrupted);
        println!("{}", json(&report));
    }
    Ok(run_exit(&outcome, interrupted))
}

/// Ctrl-C and SIGTERM set [`CANCEL`]; a second one exits at once, and what is committed
/// stays committed.
fn install_cancel(resume: String, quiet: bool) -> Result<()> {
    // A second Ctrl-C exits at once; what is committed stays committed.
    ctrlc::set_handler(move || {
        let second = CANCEL.swap(true, Ordering::SeqCst);
        if !quiet {
            eprintln!("{}", progress::interrupt_message(second, &resume));
        }
        if second {
            std::process::exit(i32::from(EXIT_INTERRUPTED));
        }
    })
    .context("cannot install the Ctrl-C handler")
}

/// 130 when interrupted, 1 when runs failed or are missing, else 0.
fn run_exit(outcome: &dfsim::engine::Outcome, interrupted: bool) -> ExitCode {
    if interrupted {
        ExitCode::from(EXIT_INTERRUPTED)
    } else if outcome.failed > 0 || outcome.missing > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// The engine's request for `args` and the campaign `source`, and where the shard came from.
fn run_request(
    args: &RunArgs,
    campaign: resume::RecordedCampaign,
) -> Result<(RunRequest, ShardSource)> {
    let (shard, source) = Shard::detect(args.shard.as_deref(), args.shard_count, &env)?;
    let time_limit = args
        .run_time_limit
        .map(|s| {
            Duration::try_from_secs_f64(s)
                .ok()
                .filter(|d| !d.is_zero())
                .with_context(|| format!("--run-time-limit {s}: expected seconds > 0"))
        })
        .transpose()?;
    let max_age = Duration::try_from_secs_f64(args.part_seconds).with_context(|| {
        format!(
            "--part-seconds {}: expected seconds >= 0",
            args.part_seconds
        )
    })?;
    let resume = match (args.retry_failed, args.resume) {
        (true, _) => Resume::RetryFailed,
        (false, true) => Resume::Missing,
        (false, false) => Resume::No,
    };
    let request = RunRequest {
        out: args.out.clone(),
        campaign_file: campaign.file,
        campaign_text: campaign.text,
        overrides: campaign.overrides,
        sweeps: campaign.sweeps,
        run_ids: None,
        shard,
        trajectories: args.trajectories,
        force: args.force,
        resume,
        sample: args.sample,
        parts: PartPolicy {
            max_runs: args.part_runs.max(1),
            max_age,
        },
        fail_fast: args.fail_fast,
        time_limit,
        threads: run_threads(args),
    };
    Ok((request, source))
}

/// `--threads`, else SLURM_CPUS_PER_TASK, else 0 (all cores).
fn run_threads(args: &RunArgs) -> usize {
    args.threads
        .or_else(|| dfsim::shard::slurm_threads(&env))
        .unwrap_or(0)
}

/// Runs `job` after a start line (`start(todo, threads)`), under a progress bar with rate
/// and ETA on a terminal, or with a log line every 10 s or 5 % otherwise
/// ([`dfsim::progress::Throttle`]); nothing when `quiet`.
fn with_progress(
    job: Job,
    quiet: bool,
    start: impl FnOnce(u64, usize) -> String,
) -> Result<dfsim::engine::Outcome> {
    let todo = job.todo();
    let show_bar = !quiet && std::io::stderr().is_terminal();
    if !quiet {
        eprintln!("{}", start(todo, job.threads()));
    }
    let bar = if show_bar {
        let b = ProgressBar::new(todo);
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} runs, {rate}, ETA {eta}",
            )
            .expect("static template")
            .with_key(
                "rate",
                |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                    let _ = write!(w, "{}", progress::rate_text(s.per_sec()));
                },
            )
            .progress_chars("=> "),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let t0 = Instant::now();
    let mut throttle = progress::Throttle::new(todo);
    let outcome = job.run(
        &mut |done| {
            bar.set_position(done);
            let elapsed_s = t0.elapsed().as_secs_f64();
            if !quiet && !show_bar && throttle.due(done, elapsed_s) {
                eprintln!("{}", progress::line(done, todo, elapsed_s));
            }
        },
        &CANCEL,
    )?;
    bar.finish_and_clear();
    Ok(outcome)
}

/// The closing lines of `dfsim run`: what this run did, then where the shard stands.
fn report_run(
    outcome: &dfsim::engine::Outcome,
    request: &RunRequest,
    secs: f64,
    interrupted: bool,
) {
    let summary = &outcome.summary;
    let counts = status_counts(summary);
    eprintln!(
        "dfsim: {} runs in {secs:.2} s ({:.0} runs/s): {}{}",
        summary.runs,
        summary.runs as f64 / secs.max(1e-9),
        if counts.is_empty() {
            "none".to_string()
        } else {
            counts.join(", ")
        },
        if interrupted {
            "; interrupted, finished runs committed"
        } else {
            ""
        },
    );
    let (done, failed, missing) = (outcome.done, outcome.failed, outcome.missing);
    eprintln!(
        "dfsim: shard {}: {done} of {} {}runs done, {failed} failed, {missing} missing; results in {}",
        request.shard,
        done + failed + missing,
        if outcome.sampled { "sampled " } else { "" },
        request.out.join("metrics").display()
    );
    if missing > 0 {
        eprintln!("dfsim: run again with --resume to finish");
    }
    if failed > 0 {
        eprintln!("dfsim: --retry-failed runs the failed ones again");
    }
}

/// `ok 3, invalid 1`: a summary's runs per status.
fn status_counts(summary: &Summary) -> Vec<String> {
    summary
        .per_status
        .iter()
        .map(|(s, c)| format!("{} {c}", s.as_str()))
        .collect()
}

/// Records golden data: the sampled runs' metrics plus `golden.json` beside them.
fn golden(
    campaign_path: &Path,
    set: &[(String, String)],
    sample: SampleSize,
    out: &Path,
    threads: Option<usize>,
    quiet: bool,
) -> Result<ExitCode> {
    let source = read_source(campaign_path, set, &[])?;
    let campaign = build(&source)?;
    let file = source.file;
    let rules = dfsim::golden::tolerance::rules_from_toml(&source.text, &file)?;
    let request = GoldenRequest {
        campaign_file: &file,
        rules: &rules,
        sample,
        out,
        threads: threads.unwrap_or(0),
    };
    let Recorded { summary, manifest } = dfsim::engine::golden::record(&campaign, &request)?;
    if !quiet {
        eprintln!(
            "dfsim: golden '{}': {} of {} runs ({}), run_ids {:?}; in {}",
            campaign.name,
            summary.runs,
            campaign.len(),
            status_counts(&summary).join(", "),
            manifest.run_ids,
            out.display()
        );
    }
    Ok(if summary.all_ok() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Compares results with golden data; 0 within tolerance, 1 on a regression.
fn compare(
    results: &Path,
    golden: &Path,
    rules: &[String],
    file: Option<&Path>,
    format: &str,
    out: Option<&Path>,
    top: usize,
) -> Result<ExitCode> {
    use dfsim::golden::{self, GoldenManifest, MetricsTable, Rule, Tolerances, tolerance};
    let mut user = tolerance::rules_from_args(rules)?;
    if let Some(f) = file {
        let text = std::fs::read_to_string(f)
            .with_context(|| format!("cannot read tolerances file {}", f.display()))?;
        user.extend(tolerance::rules_from_toml(&text, &f.display().to_string())?);
    }
    let manifest = GoldenManifest::read(golden)?;
    if let Some(m) = &manifest {
        for t in &m.tolerances {
            let origin = golden
                .join(golden::manifest::MANIFEST)
                .display()
                .to_string();
            user.push(
                Rule::parse(t, origin.clone())
                    .map_err(|e| anyhow::anyhow!("{origin}: tolerance '{t}': {}", e.message))?,
            );
        }
    }
    let (gdir, rdir) = (golden::metrics_dir(golden), golden::metrics_dir(results));
    let g = MetricsTable::read(&gdir)?;
    let r = MetricsTable::read(&rdir)?;
    let (gids, rids) = (g.unique_run_ids(&gdir)?, r.unique_run_ids(&rdir)?);
    let hash = |t: &MetricsTable| t.key_value("campaign_hash").map(str::to_string);
    let golden_hash = manifest
        .as_ref()
        .map(|m| m.campaign_hash.clone())
        .or_else(|| hash(&g));
    if let (Some(a), Some(b)) = (&golden_hash, hash(&r))
        && *a != b
    {
        eprintln!(
            "dfsim: note: the campaign changed since the golden data were recorded (hash {} → {})",
            &a[..a.len().min(12)],
            &b[..b.len().min(12)]
        );
    }
    let c = golden::compare(&g, &gids, &r, &rids, &Tolerances::new(user));
    let report = match format {
        "junit" => golden::junit::render(&c, &format!("dfsim compare {}", golden.display()), top),
        "json" => json(&c.report(top)) + "\n",
        _ => golden::text::render(&c, top),
    };
    match out {
        Some(path) => {
            std::fs::write(path, &report)
                .with_context(|| format!("cannot write {}", path.display()))?;
            let verdict = golden::text::render(&c, 0);
            eprint!("dfsim: {}", verdict.lines().last().unwrap_or_default());
            eprintln!(" (report in {})", path.display());
        }
        None => print!("{report}"),
    }
    Ok(ExitCode::from(u8::from(!c.passed())))
}

fn status(dir: &Path, shards: Option<u32>, format: &str) -> Result<ExitCode> {
    let r = resume::status_report(dir, shards)?;
    let exit = ExitCode::from(u8::from(r.total.failed > 0 || r.total.missing > 0));
    if format == "json" {
        println!("{}", json(&r));
        return Ok(exit);
    }
    println!(
        "campaign {} ({} runs, hash {}), {} shard(s), interleaved",
        r.campaign,
        r.runs_total,
        &r.campaign_hash[..r.campaign_hash.len().min(12)],
        r.shards.len()
    );
    let set = r.overrides.iter().map(|o| format!("--set {o}"));
    let args: Vec<String> = set
        .chain(r.sweeps.iter().map(|o| format!("--sweep {o}")))
        .collect();
    if !args.is_empty() {
        println!("written with {}", args.join(" "));
    }
    if r.rerun {
        println!(
            "rerun of {} runs; the others are not counted",
            r.chosen_runs
        );
    }
    if let Some(size) = &r.sample {
        println!(
            "sample: {} runs (run --sample {size}); the others are not counted",
            r.chosen_runs
        );
    }
    for s in &r.shards {
        let c = s.counts;
        println!(
            "shard {}: done {}, failed {}, missing {}",
            s.shard, c.done, c.failed, c.missing
        );
    }
    let of = match (r.rerun, &r.sample) {
        (true, _) => format!(" of {} chosen runs", r.chosen_runs),
        (false, Some(_)) => format!(" of {} sampled runs", r.chosen_runs),
        (false, None) => String::new(),
    };
    let t = r.total;
    println!(
        "total: done {}, failed {}, missing {}{of}",
        t.done, t.failed, t.missing
    );
    let per: Vec<String> = r
        .per_status
        .iter()
        .map(|(s, c)| format!("{s} {c}"))
        .collect();
    if !per.is_empty() {
        println!("per status: {}", per.join(", "));
    }
    Ok(exit)
}

/// One JSON object, pretty-printed: what `--format json` prints on stdout.
fn json(value: &impl serde::Serialize) -> String {
    serde_json::to_string_pretty(value).expect("reports serialise")
}

fn merge(dir: &Path, out: Option<&Path>) -> Result<ExitCode> {
    let out = out.map_or_else(|| dir.join("merged"), Path::to_path_buf);
    let summary = dfsim::merge::merge(dir, &out)?;
    let missing = match resume::read_manifest(dir)? {
        // After `run --sample` or a `rerun`, only the chosen runs are expected.
        Some(m) if m.chosen_ids().is_some() => {
            let scan = resume::scan(dir, m.runs_total)?;
            let whole = Shard::new(0, 1).expect("0 < 1");
            let (_, _, missing) = scan.counts_among(whole, &m.chosen_ids().unwrap_or_default());
            missing
        }
        Some(m) => m.runs_total.saturating_sub(summary.metrics_rows),
        None => 0,
    };
    for f in &summary.files {
        eprintln!("dfsim: wrote {}", f.display());
    }
    eprintln!(
        "dfsim: {} runs merged, each once{}",
        summary.metrics_rows,
        if missing > 0 {
            format!("; {missing} runs are missing")
        } else {
            String::new()
        }
    );
    Ok(ExitCode::from(u8::from(missing > 0)))
}

fn plan(
    path: &Path,
    set: &[(String, String)],
    sweep: &[(String, String)],
    format: &str,
    out: Option<&Path>,
) -> Result<ExitCode> {
    use dfsim::campaign::plan;
    let c = build(&read_source(path, set, sweep)?)?;
    match (format, out) {
        ("csv", None) => {
            let mut w = std::io::BufWriter::new(std::io::stdout().lock());
            match plan::write_csv(&c, &mut w).and_then(|()| std::io::Write::flush(&mut w)) {
                // A reader such as `head` closing the pipe early is not a failure.
                Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => return Err(e.into()),
                _ => {}
            }
        }
        ("csv", Some(file)) => {
            let f = std::fs::File::create(file)
                .with_context(|| format!("cannot create {}", file.display()))?;
            let mut w = std::io::BufWriter::new(f);
            plan::write_csv(&c, &mut w)
                .and_then(|()| std::io::Write::flush(&mut w))
                .with_context(|| format!("cannot write {}", file.display()))?;
        }
        ("parquet", None) => anyhow::bail!("--format parquet needs --out DIR"),
        ("parquet", Some(dir)) => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let part = plan::write_parquet(&c, dir)
                .with_context(|| format!("cannot write the plan under {}", dir.display()))?;
            eprintln!(
                "dfsim: {} runs planned in {}",
                part.rows,
                part.path.display()
            );
        }
        ("json", _) => println!("{}", json(&plan::report(&c))),
        _ => print!("{}", plan::summary(&c)),
    }
    Ok(ExitCode::SUCCESS)
}

fn scaling(lambda: [f64; 4], format: &str) -> Result<ExitCode> {
    let factors = dfsim::scaling::Factors::new(lambda[0], lambda[1], lambda[2], lambda[3])?;
    let table = dfsim::dimensions::ScalingTable::new(&factors);
    print!("{}", table.render(format.parse()?));
    Ok(ExitCode::from(u8::from(!table.all_hold())))
}

fn audit(path: &Path, set: &[(String, String)], format: &str) -> Result<ExitCode> {
    let report = dfsim::audit::audit(&load_with(path, set)?);
    match format {
        "json" => println!("{}", report.to_json()),
        _ => print!("{}", report.to_text()),
    }
    Ok(ExitCode::from(u8::from(!report.is_consistent())))
}

fn design(path: &Path, campaign: Option<&Path>, format: &str) -> Result<ExitCode> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read design file {}", path.display()))?;
    let spec = dfsim::audit::design::DesignSpec::from_toml(&text, &path.display().to_string())?;
    let campaign = campaign.map(load).transpose()?;
    let report = dfsim::audit::design::DesignReport::new(&spec, campaign.as_ref());
    match format {
        "json" => println!("{}", report.to_json()),
        _ => print!("{}", report.to_text()),
    }
    Ok(ExitCode::from(u8::from(!report.is_ok())))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run(&args),
        Command::Golden {
            campaign,
            sample,
            out,
            set,
            threads,
            quiet,
        } => golden(&campaign, &set, sample, &out, threads, quiet),
        Command::Compare {
            results,
            golden,
            tolerance,
            tolerances,
            format,
            out,
            top,
        } => compare(
            &results,
            &golden,
            &tolerance,
            tolerances.as_deref(),
            &format,
            out.as_deref(),
            top,
        ),
        Command::Status {
            dir,
            shards,
            format,
        } => status(&dir, shards, &format),
        Command::Merge { dir, out } => merge(&dir, out.as_deref()),
        Command::Plan {
            campaign,
            set,
            sweep,
            format,
            out,
        } => plan(&campaign, &set, &sweep, &format, out.as_deref()),
        Command::Scaling {
            lambda_m,
            lambda_x,
            lambda_x1,
            lambda_t,
            format,
        } => scaling([lambda_m, lambda_x, lambda_x1, lambda_t], &format),
        Command::Audit {
            campaign,
            set,
            format,
        } => audit(&campaign, &set, &format),
        Command::Design {
            facility,
            campaign,
            format,
        } => design(&facility, campaign.as_deref(), &format),
        Command::Plot {
            dir,
            run,
            out,
            mode,
            quiet,
        } => {
            let options = dfsim::plot::ComparisonOptions { mode, size: None };
            dfsim::plot::plot_run(&dir, run, &out, &options)
                .map(|written| {
                    let names: Vec<String> =
                        written.iter().map(|p| p.display().to_string()).collect();
                    if !quiet {
                        eprintln!("dfsim: wrote {}", names.join(", "));
                    }
                    ExitCode::SUCCESS
                })
                .map_err(Into::into)
        }
        Command::Report {
            dir,
            out,
            heat,
            metric,
            quiet,
        } => {
            let options = dfsim::plot::ReportOptions {
                heat_x: heat[0].clone(),
                heat_y: heat[1].clone(),
                metric,
                ..Default::default()
            };
            dfsim::plot::write_report(&dir, out.as_deref(), &options)
                .map(|path| {
                    if !quiet {
                        eprintln!("dfsim: report in {}", path.display());
                    }
                    ExitCode::SUCCESS
                })
                .map_err(Into::into)
        }
        Command::Rerun(args) => cli::rerun::rerun(&args),
        Command::Replay(args) => cli::replay::replay(&args),
        Command::Sensitivity(args) => cli::sensitivity::sensitivity(&args),
        Command::Tolerance(args) => cli::tolerance::tolerance(&args),
        Command::Calibrate(args) => cli::calibrate::calibrate(&args),
        Command::Rescale(args) => cli::rescale::rescale(&args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("dfsim: error: {}", error_text(&e));
            ExitCode::from(2)
        }
    }
}

/// `e` and its causes, joined by ": ", each cause once: the library's messages already
/// quote their operating-system cause, which the chain would otherwise print again.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain().map(|c| c.to_string()) {
        if !text.contains(&cause) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&cause);
        }
    }
    text
}

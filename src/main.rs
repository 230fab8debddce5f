//! The `dfsim` command line: parse, load, run, report, exit with a status.
//!
//! Exit status: 0 when every run is ok, 1 when some runs failed, 2 for unusable input or
//! an I/O failure. `audit` and `design` exit 1 when they find a distortion or a factor
//! outside the facility's range.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dfsim::campaign::Campaign;
use dfsim::dataset::ParquetSink;
use dfsim::sim::Recording;
use dfsim::sim::batch::{BatchOptions, run_campaign};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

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
    /// Run a campaign and write its metrics (and trajectories) as Parquet under DIR.
    Run {
        /// The campaign file (TOML).
        campaign: PathBuf,
        /// Output folder: DIR/metrics/part-00000.parquet, DIR/trajectories/..., DIR/manifest.json.
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Also write trajectories (same as [output] trajectories = true).
        #[arg(long)]
        trajectories: bool,
        /// No progress bar and no log lines.
        #[arg(long, short)]
        quiet: bool,
        /// Stop at the first failed run.
        #[arg(long)]
        fail_fast: bool,
    },
    /// Print the number of runs and the axes of a campaign, without running it.
    Plan {
        /// The campaign file (TOML).
        campaign: PathBuf,
    },
    /// Print every variable's scale factor, its law and its value (eqs. 39, 56).
    Scaling {
        /// λ_M, mass factor (model over prototype).
        #[arg(long)]
        lambda_m: f64,
        /// λ_x, body-frame length factor.
        #[arg(long)]
        lambda_x: f64,
        /// λ_x1, test-mass-frame length factor.
        #[arg(long)]
        lambda_x1: f64,
        /// λ_t, time factor.
        #[arg(long)]
        lambda_t: f64,
        /// Output format.
        #[arg(long, default_value = "text", value_parser = ["text", "json", "csv"])]
        format: String,
    },
    /// Check a campaign's model values against the scaling laws; exit 1 on any distortion.
    Audit {
        /// The campaign file (TOML).
        campaign: PathBuf,
        /// Output format.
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
    },
}

/// An error that means the input or the environment is unusable (exit status 2).
fn load(path: &Path) -> Result<Campaign> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read campaign file {}", path.display()))?;
    Ok(Campaign::from_toml(&text, &path.display().to_string())?)
}

fn utc_now() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

fn run(
    campaign_path: &Path,
    out: &Path,
    threads: Option<usize>,
    trajectories: bool,
    quiet: bool,
    fail_fast: bool,
) -> Result<ExitCode> {
    let mut campaign = load(campaign_path)?;
    let audit = dfsim::audit::audit(&campaign);
    if !quiet && !audit.is_consistent() {
        eprintln!(
            "dfsim: warning: distorted model; the runs go on\n{}",
            audit.to_text()
        );
    }
    if trajectories && campaign.recording.is_none() {
        campaign.set_recording(Some(Recording { every: 1 }));
    }
    let threads = threads.unwrap_or(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start worker threads")?;
    let started_at = utc_now();
    let kv = vec![
        (
            "dfsim_version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        ("campaign_name".to_string(), campaign.name.clone()),
        ("campaign_hash".to_string(), campaign.source_hash.clone()),
        ("campaign_seed".to_string(), campaign.seed.to_string()),
        ("start_time".to_string(), started_at.clone()),
    ];
    if dfsim::output::list_parts(&out.join("metrics")).is_ok_and(|p| !p.is_empty()) {
        anyhow::bail!(
            "{} already holds results; choose another --out or remove that folder",
            out.join("metrics").display()
        );
    }
    let mut sink = ParquetSink::create(out, 0, &campaign, kv, campaign.recording.is_some())
        .with_context(|| format!("cannot write results under {}", out.display()))?;
    let n = campaign.len();
    let ids: Vec<u64> = (0..n).collect();
    let show_bar = !quiet && std::io::stderr().is_terminal();
    let bar = if show_bar {
        let b = ProgressBar::new(n);
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} runs, ETA {eta}",
            )
            .expect("static template")
            .progress_chars("=> "),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    if !quiet && !show_bar {
        eprintln!(
            "dfsim: campaign '{}': {n} paired runs on {} threads",
            campaign.name,
            pool.current_num_threads()
        );
    }
    let t0 = Instant::now();
    let cancel = AtomicBool::new(false);
    let mut last_log = Instant::now();
    let summary = pool.install(|| {
        run_campaign(
            &campaign,
            &ids,
            &BatchOptions {
                fail_fast,
                ..BatchOptions::default()
            },
            &mut sink,
            &mut |done| {
                bar.set_position(done);
                if !quiet && !show_bar && (last_log.elapsed().as_secs() >= 10 || done == n) {
                    eprintln!("dfsim: {done}/{n} runs");
                    last_log = Instant::now();
                }
            },
            &cancel,
        )
    })?;
    bar.finish_and_clear();
    let parts = sink.finish().context("cannot finish the Parquet parts")?;
    let secs = t0.elapsed().as_secs_f64();
    let counts: Vec<String> = summary
        .per_status
        .iter()
        .map(|(s, c)| format!("{} {c}", s.as_str()))
        .collect();
    let manifest = serde_json::json!({
        "campaign": campaign.name,
        "campaign_file": campaign_path.display().to_string(),
        "campaign_hash": campaign.source_hash,
        "dfsim_version": env!("CARGO_PKG_VERSION"),
        "seed": campaign.seed,
        "start_time": started_at,
        "runs": summary.runs,
        "per_status": summary.per_status.iter().map(|(s, c)| (s.as_str(), c)).collect::<std::collections::BTreeMap<_, _>>(),
        "parts": parts.iter().map(|p| p.path.strip_prefix(out).unwrap_or(&p.path).display().to_string()).collect::<Vec<_>>(),
    });
    std::fs::write(
        out.join("manifest.json"),
        serde_json::to_string_pretty(&manifest)? + "\n",
    )
    .with_context(|| format!("cannot write {}", out.join("manifest.json").display()))?;
    if !quiet {
        eprintln!(
            "dfsim: {} runs in {secs:.2} s ({:.0} runs/s): {}; results in {}",
            summary.runs,
            summary.runs as f64 / secs.max(1e-9),
            counts.join(", "),
            out.join("metrics").display()
        );
    }
    Ok(if summary.all_ok() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn plan(path: &Path) -> Result<ExitCode> {
    let c = load(path)?;
    println!("campaign {}: {} runs", c.name, c.len());
    for a in c.axes() {
        let vals: Vec<String> = a.values.iter().map(|v| v.to_string()).collect();
        println!(
            "  {} ({} values): {}",
            a.param,
            a.values.len(),
            vals.join(", ")
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn scaling(lambda: [f64; 4], format: &str) -> Result<ExitCode> {
    let factors = dfsim::scaling::Factors::new(lambda[0], lambda[1], lambda[2], lambda[3])?;
    let table = dfsim::dimensions::ScalingTable::new(&factors);
    print!("{}", table.render(format.parse()?));
    Ok(ExitCode::SUCCESS)
}

fn audit(path: &Path, format: &str) -> Result<ExitCode> {
    let report = dfsim::audit::audit(&load(path)?);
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
        Command::Run {
            campaign,
            out,
            threads,
            trajectories,
            quiet,
            fail_fast,
        } => run(&campaign, &out, threads, trajectories, quiet, fail_fast),
        Command::Plan { campaign } => plan(&campaign),
        Command::Scaling {
            lambda_m,
            lambda_x,
            lambda_x1,
            lambda_t,
            format,
        } => scaling([lambda_m, lambda_x, lambda_x1, lambda_t], &format),
        Command::Audit { campaign, format } => audit(&campaign, &format),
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
        } => {
            let options = dfsim::plot::ComparisonOptions { mode, size: None };
            dfsim::plot::plot_run(&dir, run, &out, &options)
                .map(|written| {
                    let names: Vec<String> =
                        written.iter().map(|p| p.display().to_string()).collect();
                    eprintln!("dfsim: wrote {}", names.join(", "));
                    ExitCode::SUCCESS
                })
                .map_err(Into::into)
        }
        Command::Report {
            dir,
            out,
            heat,
            metric,
        } => {
            let options = dfsim::plot::ReportOptions {
                heat_x: heat[0].clone(),
                heat_y: heat[1].clone(),
                metric,
                ..Default::default()
            };
            dfsim::plot::write_report(&dir, out.as_deref(), &options)
                .map(|path| {
                    eprintln!("dfsim: report in {}", path.display());
                    ExitCode::SUCCESS
                })
                .map_err(Into::into)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("dfsim: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

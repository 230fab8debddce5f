//! The `dfsim` command line: parse, load, run, report, exit with a status.
//!
//! Exit status: 0 when every run is ok, 1 when some runs failed, 2 for unusable input or
//! an I/O failure. `audit` and `design` exit 1 when they find a distortion or a factor
//! outside the facility's range.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dfsim::campaign::Campaign;
use dfsim::campaign::sample::{SampleSize, sample as sample_runs};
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
        /// Run only a stratified sample: N runs or P% of them (same run_ids and rows as
        /// the full campaign).
        #[arg(long, value_name = "N|P%")]
        sample: Option<SampleSize>,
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
        /// Report format.
        #[arg(long, default_value = "text", value_parser = ["text", "junit"])]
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
        /// text: a summary; csv: the run table (to --out, or stdout); parquet: the run table as DIR/part-00000.parquet.
        #[arg(long, default_value = "text", value_parser = ["text", "csv", "parquet"])]
        format: String,
        /// Output file (csv) or dataset folder (parquet).
        #[arg(long)]
        out: Option<PathBuf>,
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
    sample: Option<SampleSize>,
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
    let ids: Vec<u64> = match sample {
        Some(s) => sample_runs(&campaign, s.count(campaign.len())),
        None => (0..campaign.len()).collect(),
    };
    let n = ids.len() as u64;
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
        "sample": sample.map(|s| s.to_string()),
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

/// Records golden data: the sampled runs' metrics plus `golden.json` beside them.
fn golden(
    campaign_path: &Path,
    sample: SampleSize,
    out: &Path,
    threads: Option<usize>,
    quiet: bool,
) -> Result<ExitCode> {
    use dfsim::golden::{GoldenManifest, manifest::FORMAT, tolerance};
    let file = campaign_path.display().to_string();
    let text = std::fs::read_to_string(campaign_path)
        .with_context(|| format!("cannot read campaign file {file}"))?;
    let campaign = Campaign::from_toml(&text, &file)?;
    let rules = tolerance::rules_from_toml(&text, &file)?;
    if out.join(dfsim::golden::manifest::MANIFEST).exists()
        || dfsim::output::list_parts(&out.join("metrics")).is_ok_and(|p| !p.is_empty())
    {
        anyhow::bail!(
            "{} already holds golden data; remove it to record again",
            out.display()
        );
    }
    let ids = sample_runs(&campaign, sample.count(campaign.len()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .context("cannot start worker threads")?;
    // No start time in the footer: the same code records the same bytes.
    let kv = vec![
        ("dfsim_version".into(), env!("CARGO_PKG_VERSION").into()),
        ("campaign_name".into(), campaign.name.clone()),
        ("campaign_hash".into(), campaign.source_hash.clone()),
        ("campaign_seed".into(), campaign.seed.to_string()),
        ("sample".into(), sample.to_string()),
    ];
    let mut sink = ParquetSink::create(out, 0, &campaign, kv, false)
        .with_context(|| format!("cannot write golden data under {}", out.display()))?;
    let summary = pool.install(|| {
        run_campaign(
            &campaign,
            &ids,
            &BatchOptions::default(),
            &mut sink,
            &mut |_| {},
            &AtomicBool::new(false),
        )
    })?;
    sink.finish().context("cannot finish the Parquet part")?;
    // The staging folders are empty now; remove_dir leaves them if they are not.
    if let Ok(staging) = dfsim::output::staging_dir(&out.join("metrics")) {
        let _ = std::fs::remove_dir(&staging);
        staging.parent().map(std::fs::remove_dir);
    }
    let manifest = GoldenManifest {
        format: FORMAT,
        campaign: campaign.name.clone(),
        campaign_file: file,
        campaign_hash: campaign.source_hash.clone(),
        campaign_seed: campaign.seed,
        campaign_runs: campaign.len(),
        dfsim_version: env!("CARGO_PKG_VERSION").into(),
        sample: sample.to_string(),
        run_ids: ids,
        tolerances: rules.iter().map(ToString::to_string).collect(),
        default_tolerances: tolerance::default_rules()
            .iter()
            .map(ToString::to_string)
            .collect(),
    };
    manifest.write(out)?;
    if !quiet {
        let counts: Vec<String> = summary
            .per_status
            .iter()
            .map(|(s, c)| format!("{} {c}", s.as_str()))
            .collect();
        eprintln!(
            "dfsim: golden '{}': {} of {} runs ({}), run_ids {:?}; in {}",
            campaign.name,
            summary.runs,
            campaign.len(),
            counts.join(", "),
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
    let (gids, rids) = (g.run_ids(&gdir)?, r.run_ids(&rdir)?);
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

fn plan(
    path: &Path,
    set: &[(String, String)],
    format: &str,
    out: Option<&Path>,
) -> Result<ExitCode> {
    use dfsim::campaign::plan;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read campaign file {}", path.display()))?;
    let c = Campaign::from_toml_with_overrides(&text, &path.display().to_string(), set)?;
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
        _ => print!("{}", plan::summary(&c)),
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
            sample,
        } => run(
            &campaign,
            &out,
            threads,
            trajectories,
            quiet,
            fail_fast,
            sample,
        ),
        Command::Golden {
            campaign,
            sample,
            out,
            threads,
            quiet,
        } => golden(&campaign, sample, &out, threads, quiet),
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
        Command::Plan {
            campaign,
            set,
            format,
            out,
        } => plan(&campaign, &set, &format, out.as_deref()),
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

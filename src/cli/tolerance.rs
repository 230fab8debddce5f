//! `dfsim tolerance`: how far each built quantity may be off its nominal before a
//! similarity budget breaks, one at a time and all together.

use anyhow::Result;
use dfsim::budget::{self, Budget, BudgetError, Request, Spread, journal::Journal};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Arguments of `dfsim tolerance`.
#[derive(clap::Args)]
pub(crate) struct ToleranceArgs {
    /// The campaign file (TOML); each of its runs (grid points, at most 16) is a nominal
    /// design, solved on its own.
    pub campaign: PathBuf,
    /// A budget over metric columns, `PATTERN<=VALUE` with `*` globs:
    /// `--budget 'nrmse_x*<=1e-2'` (repeatable; every matching column must hold).
    #[arg(long = "budget", value_name = "PATTERN<=VALUE")]
    pub budget: Vec<String>,
    /// A built parameter to tolerance (repeatable): `--param testbed.stiffness_error_ppm_1`.
    /// A nominal of 0 starts the search at 1 unit.
    #[arg(long = "param", value_name = "PATH")]
    pub param: Vec<String>,
    /// Shrink the tolerances jointly (root-sum-square, weighted by sensitivity) until the
    /// yield's 95% Wilson lower bound reaches P, 0 < P < 1.
    #[arg(long = "yield", value_name = "P")]
    pub target_yield: Option<f64>,
    /// How the joint Monte Carlo spreads each parameter: uniform within ± tolerance, or
    /// normal with the tolerance as k·σ.
    #[arg(long, default_value = "uniform", value_parser = ["uniform", "normal"])]
    pub distribution: String,
    /// k of `--distribution normal`: the tolerance is k standard deviations.
    #[arg(long, default_value_t = 3.0, value_name = "K")]
    pub k_sigma: f64,
    /// Relative precision of each tolerance.
    #[arg(long, default_value_t = 0.01, value_name = "REL")]
    pub precision: f64,
    /// Joint Monte Carlo samples per design and estimate.
    #[arg(long, default_value_t = 256, value_name = "N")]
    pub samples: u64,
    /// Override a scalar of the file, as for `run` (repeatable; part of the hash).
    #[arg(long = "set", value_name = "PATH=VALUE", num_args = 1, action = clap::ArgAction::Append, value_parser = dfsim::campaign::parse_override)]
    pub set: Vec<(String, String)>,
    /// Output folder: tolerances.md, .csv, .parquet and the probe journal probes.jsonl
    /// (run the same command again to resume an interrupted solve).
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads (default: all cores; the results do not depend on it).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No log lines and no printed table.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `dfsim tolerance`: checks the input, solves, writes the table into --out and prints it.
pub(crate) fn tolerance(args: &ToleranceArgs) -> Result<ExitCode> {
    let started = Instant::now();
    let campaign = crate::load_with(&args.campaign, &args.set)?;
    let budgets = (args.budget.iter())
        .map(|b| b.parse::<Budget>())
        .collect::<Result<Vec<_>, _>>()?;
    let spread = match args.distribution.as_str() {
        "normal" => Spread::Normal {
            k_sigma: args.k_sigma,
        },
        _ => Spread::Uniform,
    };
    let request = Request {
        budgets,
        params: args.param.clone(),
        target_yield: args.target_yield,
        spread,
        precision: args.precision,
        samples: args.samples,
    };
    let mut plan = budget::prepare(&campaign, request)?;
    crate::install_cancel("the same dfsim tolerance command".into(), args.quiet)?;
    plan.cancel_on(&crate::CANCEL);
    let nominal = match plan.check_nominal() {
        Err(BudgetError::Interrupted) => return Ok(interrupted(args, 0)),
        nominal => nominal?,
    };
    let journal = Journal::open(&args.out, &plan.header())?;
    let quiet = args.quiet;
    if !quiet && !journal.is_empty() {
        eprintln!(
            "dfsim: resuming: {} probes already in the journal",
            journal.len()
        );
    }
    let log = move |line: String| {
        if !quiet {
            eprintln!("dfsim: {line}");
        }
    };
    let solved = match budget::solve(&plan, &nominal, &journal, args.threads.unwrap_or(0), &log) {
        Err(BudgetError::Interrupted) => return Ok(interrupted(args, journal.len())),
        solved => solved?,
    };
    budget::table::write_all(&args.out, &plan, &campaign, &solved.rows)?;
    if !quiet {
        print!(
            "{}",
            budget::table::markdown(&plan, &campaign.name, &solved.rows)
        );
        eprintln!(
            "dfsim: {} paired runs in {:.1} s; table in {}",
            solved.runs,
            started.elapsed().as_secs_f64(),
            args.out.join("tolerances.md").display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Exit 130 after a Ctrl-C, saying where the `probes` finished so far are kept.
fn interrupted(args: &ToleranceArgs, probes: usize) -> ExitCode {
    if !args.quiet {
        eprintln!(
            "dfsim: interrupted: {probes} probes are kept in {}; run the same command again to \
             resume from them",
            args.out.join(budget::journal::FILE).display()
        );
    }
    ExitCode::from(crate::EXIT_INTERRUPTED)
}

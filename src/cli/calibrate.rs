//! `dfsim calibrate`: the built testbed's parameters fitted to its measured runs.

use anyhow::{Context, Result};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `dfsim calibrate`.
#[derive(clap::Args)]
pub(crate) struct CalibrateArgs {
    /// The campaign file (TOML) with a physical [testbed]; its [measured] table maps the
    /// runs' columns and units.
    pub campaign: PathBuf,
    /// Measured runs, CSV or .parquet, of the model side (schemas/measured.md).
    #[arg(required = true)]
    pub measured: Vec<PathBuf>,
    /// A testbed parameter to fit (repeatable), e.g. testbed.stiffness_error_ppm_1,
    /// testbed.damping_n_s_per_m, testbed.sensor_delay_s.
    #[arg(long = "param", required = true)]
    pub params: Vec<String>,
    /// The output folder: DIR/calibration.toml.
    #[arg(long)]
    pub out: PathBuf,
    /// The campaign run the measurements reproduce.
    #[arg(long, default_value_t = 0)]
    pub run: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
}

/// `dfsim calibrate`: fit, write DIR/calibration.toml, print the table.
pub(crate) fn calibrate(args: &CalibrateArgs) -> Result<ExitCode> {
    use dfsim::{calibrate, measured};
    let (campaign, spec) = super::replay::load_measured(&args.campaign)?;
    crate::check_run(&args.campaign, &campaign, args.run)?;
    calibrate::check_params(&args.params)?;
    calibrate::check_campaigns(&campaign, &args.campaign, &args.measured)?;
    let runs = args
        .measured
        .iter()
        .map(|f| measured::read_run(f, &spec))
        .collect::<Result<Vec<_>, _>>()?;
    let pool = dfsim::engine::pool(args.threads.unwrap_or(0))?;
    let cal =
        pool.install(|| calibrate::calibrate(&campaign, &spec, &runs, &args.params, args.run))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let file = args.out.join("calibration.toml");
    std::fs::write(&file, cal.to_toml())
        .with_context(|| format!("cannot write {}", file.display()))?;
    if !args.quiet {
        print!("{}", cal.to_text());
        eprintln!("dfsim: calibration in {}", file.display());
    }
    Ok(ExitCode::SUCCESS)
}

//! `dfsim replay`: measured runs of the built testbed read back against the prototype.

use anyhow::{Context, Result};
use dfsim::campaign::Campaign;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `dfsim replay`.
#[derive(clap::Args)]
pub(crate) struct ReplayArgs {
    /// The campaign file (TOML); its [measured] table maps columns and units.
    pub campaign: PathBuf,
    /// Measured runs, CSV or .parquet, of the model side.
    #[arg(required = true)]
    pub measured: Vec<PathBuf>,
    /// A new output folder: DIR/metrics, DIR/trajectories, DIR/replay.csv.
    #[arg(long)]
    pub out: PathBuf,
    /// The campaign run the measurements reproduce (its parameters and prototype).
    #[arg(long, default_value_t = 0)]
    pub run: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
}

/// The campaign at `path` and its `[measured]` table.
pub(crate) fn load_measured(path: &Path) -> Result<(Campaign, dfsim::measured::MeasuredSpec)> {
    let campaign = crate::load(path)?;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let spec =
        dfsim::measured::MeasuredSpec::from_campaign_toml(&text, &path.display().to_string())?;
    Ok((campaign, spec))
}

/// `dfsim replay`: measured runs against the simulated prototype.
pub(crate) fn replay(args: &ReplayArgs) -> Result<ExitCode> {
    let (path, out, run) = (args.campaign.as_path(), args.out.as_path(), args.run);
    use dfsim::measured;
    let (campaign, spec) = load_measured(path)?;
    crate::check_run(path, &campaign, run)?;
    let runs = args
        .measured
        .iter()
        .map(|f| measured::read_run(f, &spec))
        .collect::<Result<Vec<_>, _>>()?;
    let pool = dfsim::engine::pool(args.threads.unwrap_or(0))?;
    let rows = pool.install(|| measured::replay(&campaign, &spec, &runs, run))?;
    measured::replay::write(out, &campaign, &rows)?;
    if !args.quiet {
        println!(
            "{:>6}  {:<28} {:>10} {:>10} {:>10} {:>10} {:>10}  interp. bound (max)",
            "run_id", "file", "nrmse_x", "nrmse_y", "nrmse_phi", "nrmse_x1", "nrmse_x2"
        );
        for r in &rows {
            let m = &r.record.result.metrics;
            let bound = r.interp_bound.iter().copied().fold(0.0f64, f64::max);
            let name = r
                .file
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
            println!(
                "{:>6}  {:<28} {:>10.3e} {:>10.3e} {:>10.3e} {:>10.3e} {:>10.3e}  {:.3e}",
                r.record.run.run_id,
                name,
                m[0].nrmse,
                m[1].nrmse,
                m[2].nrmse,
                m[3].nrmse,
                m[4].nrmse,
                bound
            );
        }
        eprintln!(
            "dfsim: {} measured run(s) replayed into {}",
            rows.len(),
            out.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

//! `dfsim rescale`: the change of the campaign that restores similarity for the testbed as
//! calibrated, its residual distortion and the nrmse it predicts.

use anyhow::{Context, Result};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `dfsim rescale`.
#[derive(clap::Args)]
pub(crate) struct RescaleArgs {
    /// The campaign file (TOML) the calibration was made for.
    pub campaign: PathBuf,
    /// The calibration.toml that `dfsim calibrate` wrote.
    #[arg(long)]
    pub calibration: PathBuf,
    /// The corrected campaign to write: a complete file `dfsim run` takes, the campaign
    /// edited in place (its comments and layout kept, the values set listed at its top).
    #[arg(long)]
    pub out: PathBuf,
    /// The hardware cannot change: fit λ_t (and with it the control period and the model
    /// gains) to the pendulums as built, instead of trimming them.
    #[arg(long)]
    pub fixed_hardware: bool,
    /// The campaign run to correct and predict.
    #[arg(long, default_value_t = 0)]
    pub run: u64,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
}

/// `dfsim rescale`: derive the change, write NEW.toml, print the change, the audit of the
/// new campaign and the nrmse of both campaigns, simulated.
pub(crate) fn rescale(args: &RescaleArgs) -> Result<ExitCode> {
    use dfsim::calibrate::{output, rescale};
    let campaign = crate::load(&args.campaign)?;
    crate::check_run(&args.campaign, &campaign, args.run)?;
    let text = std::fs::read_to_string(&args.campaign)
        .with_context(|| format!("cannot read {}", args.campaign.display()))?;
    let cal = output::read_calibration(&args.calibration)?;
    let mode = if args.fixed_hardware {
        rescale::Mode::FixedHardware
    } else {
        rescale::Mode::Trim
    };
    let change = rescale::rescale(&campaign, &text, &cal, args.run, mode)?;
    let name = args.out.display().to_string();
    let corrected = dfsim::campaign::Campaign::from_toml(&change.corrected_toml, &name)?;
    std::fs::write(&args.out, &change.corrected_toml)
        .with_context(|| format!("cannot write {name}"))?;
    let before = rescale::predicted_nrmse(&change.as_built_toml, "as built", args.run)?;
    let after = rescale::predicted_nrmse(&change.corrected_toml, &name, args.run)?;
    if !args.quiet {
        print!("{}", change.to_text());
        println!("\nresidual distortion (audit of {name}):");
        print!("{}", dfsim::audit::audit(&corrected).to_text());
        let row = |m: [f64; 5]| m.map(|v| format!("{v:>10.3e}")).join(" ");
        println!(
            "\n{:<12} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "nrmse", "x", "y", "phi", "x1", "x2"
        );
        println!("{:<12} {}", "as built", row(before));
        println!("{:<12} {}", "corrected", row(after));
        eprintln!("dfsim: corrected campaign in {name}");
    }
    Ok(ExitCode::SUCCESS)
}

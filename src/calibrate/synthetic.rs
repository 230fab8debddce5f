//! Synthetic measured runs: the model side as dfsim simulates it, plus white sensor noise at
//! the levels [`super::sigma`] assumes, in the measured format (`schemas/measured.md`).
//!
//! They are the known answers of the calibration's tests and examples: the parameters that
//! made a run are the ones a fit must recover.

use super::{CalibrateError, sigma};
use crate::campaign::{Campaign, Params};
use crate::measured::replay;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The CSV text of the model side of `params` (a run of `campaign`), every `every`-th
/// integration step, with N(0, σ_c²) added to each channel when `noise_seed` is given (one
/// ChaCha8 stream from that seed, drawn sample by sample, channel by channel). Its first
/// line declares the campaign (`# campaign = NAME`), which `calibrate` checks.
pub fn measurement(
    campaign: &Campaign,
    params: &Params,
    every: usize,
    noise_seed: Option<u64>,
) -> Result<String, CalibrateError> {
    assert!(every >= 1, "every is a whole number of steps ≥ 1");
    let (_, traj) = replay::simulate(campaign, params).map_err(|e| CalibrateError::Setup {
        at: "the synthetic run's values".into(),
        message: e.to_string(),
    })?;
    let h = traj.model_t_s[1] - traj.model_t_s[0];
    let s = sigma(campaign, params.lambda, 1.0 / (every as f64 * h));
    let mut rng = noise_seed.map(ChaCha8Rng::seed_from_u64);
    let mut csv = format!(
        "# campaign = {}\n# made by dfsim's own model; sensor noise: {}\nt_s,x_m,y_m,phi_rad,x1_m,x2_m\n",
        campaign.name,
        match noise_seed {
            Some(seed) => format!("white, seed {seed}, sigma per sample {:?}", s.map(|s| s.0)),
            None => "none".into(),
        }
    );
    for k in (0..traj.model_t_s.len()).step_by(every) {
        // `{}` prints the shortest text that reads back to the same f64.
        csv += &traj.model_t_s[k].to_string();
        for (c, z) in traj.model[k].iter().enumerate() {
            let noise = rng
                .as_mut()
                .map_or(0.0, |r| s[c].0 * crate::noise::standard_normal(r));
            csv += &format!(",{}", z + noise);
        }
        csv.push('\n');
    }
    Ok(csv)
}

//! A calibration as text: `calibration.toml` (a `[testbed]` fragment a campaign or `--set`
//! takes, and a `[calibration]` table of intervals, residuals and warnings), the printed
//! table, and the reading of the file back for `rescale`.

use super::{CalibrateError, Calibration};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// A TOML float: Rust's shortest round-trip text, with TOML's `inf`/`nan`.
fn num(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v:?}")
    }
}

/// A TOML basic string.
fn string(s: &str) -> String {
    serde_json::to_string(s).expect("a string serialises")
}

impl Calibration {
    /// The `calibration.toml` text.
    pub fn to_toml(&self) -> String {
        let key = |path: &str| path.trim_start_matches("testbed.").to_string();
        let mut t = String::from(
            "# The built testbed, calibrated by `dfsim calibrate`. [testbed] holds the estimates:\n\
             # merge its keys into a campaign's [testbed] table, or give each one as\n\
             # --set testbed.KEY=VALUE. [calibration] says how well each is known.\n\n[testbed]\n",
        );
        for e in &self.estimates {
            t += &format!("{} = {}\n", key(e.path), num(e.value));
        }
        t += &format!(
            "\n[calibration]\ncampaign = {}\nrun_id = {}\nfiles = [{}]\nsamples = {}\n\
             rms_over_sigma = {}\ncondition_number = {}\nevaluations = {}\ntermination = {}\n\
             warnings = [{}]\n",
            string(&self.campaign),
            self.run_id,
            (self.files.iter())
                .map(|f| string(&f.display().to_string()))
                .collect::<Vec<_>>()
                .join(", "),
            self.samples,
            num(self.rms_over_sigma),
            num(self.condition_number),
            self.evaluations,
            string(&self.termination),
            (self.warnings.iter().map(|w| string(w)))
                .collect::<Vec<_>>()
                .join(", "),
        );
        let table = |name: &str, f: &dyn Fn(&super::Estimate) -> f64| {
            let mut s = format!("\n[calibration.{name}]\n");
            for e in &self.estimates {
                s += &format!("{} = {}\n", key(e.path), num(f(e)));
            }
            s
        };
        t += &table("initial", &|e| e.initial);
        t += &table("interval_95", &|e| e.half_width_95);
        t += &table("std_error", &|e| e.std_error);
        for c in &self.channels {
            t += &format!(
                "\n[[calibration.channel]]\nchannel = {}\nsigma = {}\nsigma_source = {}\n\
                 samples = {}\nrms = {}\nrms_over_sigma = {}\n",
                string(c.channel),
                num(c.sigma),
                string(c.sigma_source),
                c.samples,
                num(c.rms),
                num(c.rms_over_sigma)
            );
        }
        t
    }

    /// The printed table: estimates with their 95 % intervals, the channels' residuals
    /// against σ, the fit's condition and its warnings.
    pub fn to_text(&self) -> String {
        let mut t = format!(
            "{:<36} {:>12} {:>14} {:>12}  unit\n",
            "parameter", "initial", "estimate", "± 95 %"
        );
        for e in &self.estimates {
            t += &format!(
                "{:<36} {:>12.5e} {:>14.7e} {:>12.3e}  {}\n",
                e.path, e.initial, e.value, e.half_width_95, e.unit
            );
        }
        t += &format!(
            "\n{:<8} {:>12}  {:<18} {:>8} {:>12} {:>10}\n",
            "channel", "sigma", "sigma from", "samples", "rms resid.", "rms/sigma"
        );
        for c in &self.channels {
            t += &format!(
                "{:<8} {:>12.3e}  {:<18} {:>8} {:>12.3e} {:>10.3}\n",
                c.channel, c.sigma, c.sigma_source, c.samples, c.rms, c.rms_over_sigma
            );
        }
        t += &format!(
            "\nrms/sigma {:.3} over {} residuals of {} run(s); condition number {:.3e}; {} \
             evaluations ({})\n",
            self.rms_over_sigma,
            self.samples,
            self.files.len(),
            self.condition_number,
            self.evaluations,
            self.termination
        );
        for w in &self.warnings {
            t += &format!("warning: {w}\n");
        }
        t
    }
}

/// `calibration.toml` as `rescale` reads it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CalibrationFile {
    /// The estimates, by `[testbed]` key.
    pub testbed: BTreeMap<String, f64>,
    /// Where they came from.
    pub calibration: CalibrationInfo,
}

/// The part of `[calibration]` that `rescale` uses.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CalibrationInfo {
    /// The campaign calibrated.
    pub campaign: String,
    /// Half-widths of the 95 % intervals, by `[testbed]` key.
    #[serde(default)]
    pub interval_95: BTreeMap<String, f64>,
}

/// Reads `calibration.toml` at `file`.
pub fn read_calibration(file: &Path) -> Result<CalibrationFile, CalibrateError> {
    let fail = |message: String| CalibrateError::CalibrationFile {
        file: file.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(file).map_err(|e| fail(format!("{e}")))?;
    let parsed: CalibrationFile = toml::from_str(&text).map_err(|e| {
        let at = crate::config::Locator {
            file: &file.display().to_string(),
            text: &text,
        }
        .error(e.span(), e.message().to_string());
        fail(format!(
            "{at}; give the calibration.toml that `dfsim calibrate` wrote"
        ))
    })?;
    for key in parsed.testbed.keys() {
        let path = format!("testbed.{key}");
        if super::find(&path).is_none() {
            return Err(fail(format!(
                "[testbed] {key} is not a calibrated parameter; expected keys of {}",
                super::calibratable_list()
            )));
        }
    }
    Ok(parsed)
}

//! Calibration of the built testbed: its uncertain parameters fitted to measured runs, and
//! the change of the campaign that restores similarity ([`rescale`]).
//!
//! The fit is nonlinear weighted least squares on the simulated **model** side: for each
//! measured run r, channel c and sample k inside the homologous window,
//! ```text
//! ρ_rck(p) = (z_c(t_k; p) − z̃_rck) / σ_c,      p̂ = argmin Σ ρ²      (Levenberg–Marquardt)
//! ```
//! with z(t; p) the model trajectory dfsim simulates for parameters p (linearly interpolated
//! from its integration steps to the measured times), z̃ the measurement and σ_c the sensor
//! noise of channel c per sample ([`sigma`]). The Jacobian is central finite differences,
//! each column a pair of real simulations run in parallel. At p̂ the covariance is
//! σ̂² (JᵀJ)⁻¹ with σ̂² = Σρ²/(n − p), so that an error in the assumed σ_c cancels, and each
//! estimate gets the 95 % interval ±1.96 √C_jj ([`Estimate`]).
//!
//! This module simulates and computes; it reads measured runs through [`crate::measured`]
//! and writes nothing but the text it returns ([`output`]).

pub mod fit;
pub mod output;
pub mod rescale;
pub mod stats;
pub mod synthetic;

pub use fit::{Calibration, ChannelFit, Estimate, calibrate};

use crate::campaign::{Campaign, Params, Value};
use crate::measured::{MeasuredError, MeasuredRun};
use std::path::PathBuf;
use thiserror::Error;

/// Where a parameter may go: the fit never tries a value outside it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Domain {
    /// Any real number.
    Any,
    /// ≥ 0 (a damping, a delay).
    NonNegative,
    /// > 0 (a mass, a length, an efficiency).
    Positive,
}

impl Domain {
    /// The nearest value to `v` in the domain; a positive parameter of scale `scale`
    /// stays at least 1e-6 of it.
    pub fn project(self, v: f64, scale: f64) -> f64 {
        match self {
            Domain::Any => v,
            Domain::NonNegative => v.max(0.0),
            Domain::Positive => v.max(1e-6 * scale),
        }
    }

    /// True when `v` is in the domain.
    pub fn contains(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Domain::Any => true,
                Domain::NonNegative => v >= 0.0,
                Domain::Positive => v > 0.0,
            }
    }
}

/// A parameter `calibrate` can fit: a registry path of the testbed as built.
#[derive(Debug, Clone, Copy)]
pub struct Calibratable {
    /// The registry path (`testbed.*`).
    pub path: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// A typical size of its uncertainty: the parameter's scale is the larger of this and
    /// its design value, and the finite-difference step is [`FD_STEP`] of that scale.
    pub typical: f64,
    /// Where it may go.
    pub domain: Domain,
}

/// Relative finite-difference step, in units of a parameter's scale.
pub const FD_STEP: f64 = 1e-3;

/// Every calibratable parameter, in the order tables list them.
pub const CALIBRATABLE: &[Calibratable] = &[
    cal("testbed.stiffness_error_ppm", "ppm", 1.0, Domain::Any),
    cal("testbed.stiffness_error_ppm_1", "ppm", 1.0, Domain::Any),
    cal("testbed.stiffness_error_ppm_2", "ppm", 1.0, Domain::Any),
    cal(
        "testbed.damping_n_s_per_m",
        "N·s/m",
        1.0,
        Domain::NonNegative,
    ),
    cal(
        "testbed.damping_rot_n_m_s_per_rad",
        "N·m·s/rad",
        0.1,
        Domain::NonNegative,
    ),
    cal("testbed.pendulum_mass_kg", "kg", 1e-2, Domain::Positive),
    cal("testbed.com_distance_m", "m", 1e-3, Domain::Positive),
    cal("testbed.thrust_efficiency", "1", 1.0, Domain::Positive),
    cal("testbed.sensor_delay_s", "s", 1e-2, Domain::NonNegative),
];

const fn cal(path: &'static str, unit: &'static str, typical: f64, domain: Domain) -> Calibratable {
    Calibratable {
        path,
        unit,
        typical,
        domain,
    }
}

/// The calibratable parameter at `path`.
pub fn find(path: &str) -> Option<&'static Calibratable> {
    CALIBRATABLE.iter().find(|c| c.path == path)
}

/// The paths `calibrate` takes, comma-separated.
pub fn calibratable_list() -> String {
    CALIBRATABLE
        .iter()
        .map(|c| c.path)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The paper's sensor noise levels (section 5), prototype side, for a campaign without
/// `[noise]` sensor levels: 1 nm/√Hz on x, y, x1, x2 and 1 nrad/√Hz on φ.
pub const PAPER_SENSOR_ASD: [f64; 5] = [1e-9; 5];

/// The per-sample sensor noise σ (model units, m or rad) of each channel (x, y, φ, x1, x2)
/// of a run sampled at `fs_hz`, and where its level came from.
///
/// The level A' is the campaign's `[noise.x1]`, `[noise.x2]`, `[noise.phi]` (prototype side;
/// x and y take `[noise.x1]`'s, as the paper gives x, y, x1, x2 one level), or the paper's
/// ([`PAPER_SENSOR_ASD`]) where the campaign declares none. The model's level follows the
/// laws, A = λ_q √λ_t A' (λ_q = λ_x for x, y; λ_x1 for x1, x2; 1 for φ), and white noise of
/// one-sided ASD A sampled at f_s has σ = A √(f_s/2) (`noise::white_sigma`).
pub fn sigma(campaign: &Campaign, lambda: [f64; 4], fs_hz: f64) -> [(f64, &'static str); 5] {
    let decl = campaign.noise.as_ref().map(|n| &n.decl);
    let level = |spec: Option<&crate::noise::NoiseSpec>, name: &'static str, c: usize| match spec {
        Some(s) => (s.level, name),
        None => (PAPER_SENSOR_ASD[c], "paper, section 5"),
    };
    let x1 = decl.and_then(|d| d.x1.as_ref());
    let levels = [
        level(x1, "[noise.x1]", 0),
        level(x1, "[noise.x1]", 1),
        level(decl.and_then(|d| d.phi.as_ref()), "[noise.phi]", 2),
        level(x1, "[noise.x1]", 3),
        level(decl.and_then(|d| d.x2.as_ref()), "[noise.x2]", 4),
    ];
    let [_, lx, lx1, lt] = lambda;
    let lq = [lx, lx, 1.0, lx1, lx1];
    core::array::from_fn(|c| {
        let (a, src) = levels[c];
        let a_model = lq[c] * lt.sqrt() * a;
        (crate::noise::white_sigma(a_model, fs_hz), src)
    })
}

/// The mean sample rate of a measured run (Hz), from its first and last time.
pub fn sample_rate_hz(run: &MeasuredRun) -> f64 {
    let n = run.t_s.len();
    (n - 1) as f64 / (run.t_s[n - 1] - run.t_s[0])
}

/// Why a calibration or a rescale cannot be made from its inputs.
#[derive(Debug, Error)]
pub enum CalibrateError {
    /// A measured run, or the `[measured]` table, is unusable.
    #[error(transparent)]
    Measured(#[from] MeasuredError),
    /// A path that is not calibratable.
    #[error("cannot calibrate '{path}'{hint}; the calibratable parameters are: {known}")]
    UnknownParam {
        /// The path given.
        path: String,
        /// " (did you mean …?)" or "".
        hint: String,
        /// Every calibratable path.
        known: String,
    },
    /// The same path twice.
    #[error("--param {path} is given twice; give each parameter once")]
    DuplicateParam {
        /// The path.
        path: String,
    },
    /// No parameter to fit.
    #[error("no --param given; name one or more of: {known}")]
    NoParams {
        /// Every calibratable path.
        known: String,
    },
    /// No measured run.
    #[error("no measured run given; pass one or more CSV or .parquet files")]
    NoMeasured,
    /// The campaign has no physical testbed whose parameters could be fitted.
    #[error(
        "{campaign}: calibrate fits the physical testbed, but the campaign's run {run_id} {why}; \
         declare [testbed] with fidelity = \"physical\""
    )]
    NotPhysical {
        /// Campaign name.
        campaign: String,
        /// The run.
        run_id: u64,
        /// What it has instead.
        why: &'static str,
    },
    /// Measured runs that say they come from different campaigns.
    #[error(
        "{}: it is a run of campaign '{declared}', but {} is of '{expected}'; calibrate runs of \
         one campaign together",
        file.display(), against.display()
    )]
    DifferentCampaigns {
        /// The file.
        file: PathBuf,
        /// The campaign it declares.
        declared: String,
        /// The campaign it is compared with.
        expected: String,
        /// The campaign file or the measured file that declares `expected`.
        against: PathBuf,
    },
    /// The simulation at the starting values cannot be run.
    #[error("the campaign run cannot be simulated at {at}: {message}")]
    Setup {
        /// Which parameter values.
        at: String,
        /// Why.
        message: String,
    },
    /// A calibration file is unusable.
    #[error("{}: {message}", file.display())]
    CalibrationFile {
        /// The file.
        file: PathBuf,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// The testbed as built cannot be made similar by the requested change.
    #[error("{0}")]
    NoRescale(String),
}

/// Checks `paths` against [`CALIBRATABLE`]: each known, none twice, at least one.
pub fn check_params(paths: &[String]) -> Result<Vec<&'static Calibratable>, CalibrateError> {
    if paths.is_empty() {
        return Err(CalibrateError::NoParams {
            known: calibratable_list(),
        });
    }
    let mut out: Vec<&'static Calibratable> = Vec::new();
    for p in paths {
        let Some(c) = find(p) else {
            return Err(CalibrateError::UnknownParam {
                path: p.clone(),
                hint: crate::campaign::registry::did_you_mean(
                    p,
                    CALIBRATABLE.iter().map(|c| c.path),
                ),
                known: calibratable_list(),
            });
        };
        if out.iter().any(|o| o.path == c.path) {
            return Err(CalibrateError::DuplicateParam { path: p.clone() });
        }
        out.push(c);
    }
    Ok(out)
}

/// `params` with each of `paths` set to `values`.
pub fn with_values(params: &Params, paths: &[&Calibratable], values: &[f64]) -> Params {
    let mut p = params.clone();
    for (c, &v) in paths.iter().zip(values) {
        p.set_value(c.path, &Value::Num(v))
            .expect("a calibratable path is a testbed number");
    }
    p
}

/// The campaign a measured CSV declares in a leading comment `# campaign = NAME` (the
/// writer of [`synthetic`] adds it), or a Parquet file in its `dfsim.campaign` key-value
/// metadata; `None` when it declares none.
pub fn declared_campaign(file: &std::path::Path) -> Option<String> {
    if file.extension().is_some_and(|e| e == "parquet") {
        let f = std::fs::File::open(file).ok()?;
        let reader = parquet::file::reader::SerializedFileReader::new(f).ok()?;
        let meta = parquet::file::reader::FileReader::metadata(&reader);
        let kv = meta.file_metadata().key_value_metadata()?;
        return kv
            .iter()
            .find(|k| k.key == "dfsim.campaign")
            .and_then(|k| k.value.clone());
    }
    let text = std::fs::read_to_string(file).ok()?;
    text.lines()
        .take_while(|l| l.starts_with('#'))
        .find_map(|l| {
            let (k, v) = l.trim_start_matches('#').split_once('=')?;
            (k.trim() == "campaign").then(|| v.trim().trim_matches('"').to_string())
        })
}

/// Refuses runs that declare a campaign other than `campaign` (read from `campaign_file`):
/// runs of two campaigns then differ from it, at least one of them.
pub fn check_campaigns(
    campaign: &Campaign,
    campaign_file: &std::path::Path,
    files: &[PathBuf],
) -> Result<(), CalibrateError> {
    for f in files {
        if let Some(declared) = declared_campaign(f)
            && declared != campaign.name
        {
            return Err(CalibrateError::DifferentCampaigns {
                file: f.clone(),
                declared,
                expected: campaign.name.clone(),
                against: campaign_file.to_path_buf(),
            });
        }
    }
    Ok(())
}

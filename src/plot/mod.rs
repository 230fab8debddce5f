//! Figures and reports drawn from a finished campaign's datasets.
//!
//! This module reads `DIR/metrics` and `DIR/trajectories` back into plain structs
//! ([`data`]), draws the paper-style comparison of one run ([`comparison`], Figs. 8-11)
//! and, for a noise run, its ASD comparison ([`spectrum`], Figs. 12-13 as spectra), draws
//! campaign-wide plots ([`campaign`]: heat maps and CDFs of the metrics), and assembles
//! them into one self-contained HTML file ([`report`]).
//!
//! Everything is drawn with plotters and a bundled font (DejaVu Sans, registered once
//! through [`register_font`]), so a fresh machine needs no system font library. Like
//! [`crate::output`], this is an edge of the crate: it reads and writes files, and
//! nothing upstream depends on it. It must not simulate, and it must not recompute
//! metrics that the dataset already holds.
//!
//! Adding a figure kind means one [`FigureKind`] variant (with its file name in
//! [`FigureKind::path`]), one arm in [`figure_kinds`] and one file.

pub mod bins;
pub mod campaign;
pub mod comparison;
pub mod data;
mod error;
pub mod report;
pub mod sensitivity;
pub mod spectrum;
mod text;
mod units;

pub use comparison::{ComparisonMode, ComparisonOptions};
pub use data::{
    MetricsExt, MetricsTable, RunInfo, RunNoise, RunTrajectory, read_metrics, read_trajectory,
};
pub use error::PlotError;
pub use report::{ReportOptions, write_report};

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::style::FontStyle;

/// The bundled TTF; its licence is `assets/fonts/LICENSE-DejaVu.txt`.
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the bundled font as plotters' `sans-serif`, once per process.
///
/// Every drawing function calls it, so callers never need to; it is public for code that
/// draws its own plotters figures with dfsim's font.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS).is_err() {
            panic!("the bundled DejaVu Sans font must parse");
        }
    });
}

/// An image format, chosen from the output file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    /// Raster, text drawn with the bundled font.
    Png,
    /// Vector, text left to the viewer's `sans-serif`.
    Svg,
}

impl ImageFormat {
    /// The format named by `path`'s extension (`.png` or `.svg`, any case).
    pub fn from_path(path: &Path) -> Result<Self, PlotError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(ImageFormat::Png),
            Some("svg") => Ok(ImageFormat::Svg),
            _ => Err(PlotError::UnknownFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// A figure a run can get; [`figure_kinds`] says which ones a run gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FigureKind {
    /// Five stacked panels (x, y, φ, x1, x2) against time: [`comparison`].
    TimeDomain,
    /// Five stacked log-log panels of the ASD, prototype against the model scaled up:
    /// [`spectrum`]. Noise runs only.
    Asd,
}

impl FigureKind {
    /// The file this kind is written to when `out` is asked for: `out` itself for the
    /// time domain, `STEM-asd.EXT` beside it for the ASD (`run7.png` → `run7-asd.png`).
    pub fn path(self, out: &Path) -> PathBuf {
        match self {
            FigureKind::TimeDomain => out.to_path_buf(),
            FigureKind::Asd => {
                let stem = out.file_stem().unwrap_or_default().to_string_lossy();
                let mut name = format!("{stem}-asd");
                if let Some(ext) = out.extension() {
                    name.push('.');
                    name.push_str(&ext.to_string_lossy());
                }
                out.with_file_name(name)
            }
        }
    }
}

/// The figures the run described by `info` gets, in drawing order: the time-domain
/// comparison always, and the ASD comparison when its campaign declares noise.
pub fn figure_kinds(info: &RunInfo) -> Vec<FigureKind> {
    let mut kinds = vec![FigureKind::TimeDomain];
    if info.noise.is_some() {
        kinds.push(FigureKind::Asd);
    }
    kinds
}

/// Draws every figure of run `run_id` of the campaign written under `dir` (the
/// [`figure_kinds`] of its metrics row), each to its [`FigureKind::path`] of `out`
/// (`.png` or `.svg`); the library side of `dfsim plot`. Returns the files written.
pub fn plot_run(
    dir: &Path,
    run_id: u64,
    out: &Path,
    options: &ComparisonOptions,
) -> Result<Vec<PathBuf>, PlotError> {
    ImageFormat::from_path(out)?;
    let info = load_info(dir, run_id)?;
    let run = read_trajectory(&dir.join("trajectories"), run_id)?;
    let mut written = Vec::new();
    for kind in figure_kinds(&info) {
        let path = kind.path(out);
        draw_figure(dir, kind, &path, &run, &info, options)?;
        written.push(path);
    }
    Ok(written)
}

/// Draws one figure of kind `kind` of run `run_id` to exactly `out`.
///
/// Asking a run that is not a noise run for [`FigureKind::Asd`] is
/// [`PlotError::NotANoiseRun`].
pub fn plot_figure(
    dir: &Path,
    run_id: u64,
    kind: FigureKind,
    out: &Path,
    options: &ComparisonOptions,
) -> Result<(), PlotError> {
    ImageFormat::from_path(out)?;
    let info = load_info(dir, run_id)?;
    if kind == FigureKind::Asd && info.noise.is_none() {
        return Err(PlotError::NotANoiseRun {
            run_id,
            campaign: info.campaign,
        });
    }
    let run = read_trajectory(&dir.join("trajectories"), run_id)?;
    draw_figure(dir, kind, out, &run, &info, options)
}

fn load_info(dir: &Path, run_id: u64) -> Result<RunInfo, PlotError> {
    let metrics = read_metrics(&dir.join("metrics"))?;
    metrics
        .run_info(run_id)
        .ok_or_else(|| PlotError::NoSuchRun {
            run_id,
            dataset: dir.join("metrics"),
            runs: metrics.rows(),
        })
}

/// The duration (prototype seconds) of the Welch segment the run's band metrics used:
/// `welch_segment` of its prototype's control periods Ts'. `None` when the folder's
/// campaign cannot be read back or declares no noise.
fn metrics_segment_s(dir: &Path, run_id: u64) -> Option<f64> {
    let (_, source) = crate::resume::recorded_campaign(dir).ok()?;
    let campaign = crate::campaign::Campaign::from_toml_with_sweeps(
        &source.text,
        &source.file,
        &source.overrides,
        &source.sweeps,
    )
    .ok()?;
    let noise = campaign.noise.as_ref()?;
    let run = (run_id < campaign.len()).then(|| campaign.run(run_id))?;
    let (prototype, _, _) = campaign.params(&run).scenarios().ok()?;
    Some(noise.welch_segment as f64 * prototype.control_period_s)
}

fn draw_figure(
    dir: &Path,
    kind: FigureKind,
    out: &Path,
    run: &RunTrajectory,
    info: &RunInfo,
    options: &ComparisonOptions,
) -> Result<(), PlotError> {
    let format = ImageFormat::from_path(out)?;
    match kind {
        FigureKind::TimeDomain => comparison::write(out, format, run, info, options),
        FigureKind::Asd => {
            let segment_s = metrics_segment_s(dir, run.run_id);
            spectrum::write(out, format, &spectrum::spectra(run, segment_s)?, info)
        }
    }
}

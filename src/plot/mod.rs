//! Figures and reports drawn from a finished campaign's datasets.
//!
//! This module reads `DIR/metrics` and `DIR/trajectories` back into plain structs
//! ([`data`]), draws the paper-style comparison of one run ([`comparison`], Figs. 8-11),
//! draws campaign-wide plots ([`campaign`]: heat maps and CDFs of the metrics), and
//! assembles them into one self-contained HTML file ([`report`]).
//!
//! Everything is drawn with plotters and a bundled font (DejaVu Sans, registered once
//! through [`register_font`]), so a fresh machine needs no system font library. Like
//! [`crate::output`], this is an edge of the crate: it reads and writes files, and
//! nothing upstream depends on it. It must not simulate, and it must not recompute
//! metrics that the dataset already holds.
//!
//! Adding a figure kind (the ASD comparison of noise runs, once a noise module writes
//! spectra) means one [`FigureKind`] variant, one arm in [`figure_kind`] and one file.

pub mod campaign;
pub mod comparison;
pub mod data;
mod error;
pub mod report;
mod units;

pub use comparison::{ComparisonMode, ComparisonOptions};
pub use data::{MetricsTable, RunInfo, RunTrajectory, read_metrics, read_trajectory};
pub use error::PlotError;
pub use report::{ReportOptions, write_report};

use std::path::Path;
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

/// Which figure a run gets, decided from its metrics row.
///
/// Only the time-domain comparison exists today. Noise runs will get an ASD comparison
/// (the paper's Figs. 12-13 in the frequency domain) as a second variant once a noise
/// module writes spectra; [`figure_kind`] is where that choice goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FigureKind {
    /// Five stacked panels (x, y, φ, x1, x2) against time: [`comparison`].
    TimeDomain,
}

/// The figure kind for the run described by `info`.
pub fn figure_kind(_info: &RunInfo) -> FigureKind {
    FigureKind::TimeDomain
}

/// Draws the figure of run `run_id` of the campaign written under `dir` into `out`
/// (`.png` or `.svg`); the library side of `dfsim plot`.
pub fn plot_run(
    dir: &Path,
    run_id: u64,
    out: &Path,
    options: &ComparisonOptions,
) -> Result<(), PlotError> {
    let format = ImageFormat::from_path(out)?;
    let metrics = read_metrics(&dir.join("metrics"))?;
    let info = metrics
        .run_info(run_id)
        .ok_or_else(|| PlotError::NoSuchRun {
            run_id,
            dataset: dir.join("metrics"),
            runs: metrics.len(),
        })?;
    match figure_kind(&info) {
        FigureKind::TimeDomain => {
            let run = read_trajectory(&dir.join("trajectories"), run_id)?;
            comparison::write(out, format, &run, &info, options)
        }
    }
}

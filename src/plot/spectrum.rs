//! The ASD comparison of a noise run (the paper's Figs. 12-13 in the frequency domain):
//! five stacked log-log panels, x, y, φ, x1 and x2, the amplitude spectral density of the
//! prototype (blue, solid) against that of the model scaled up (red, dashed).
//!
//! Both spectra come from the trajectories: the prototype-unit columns `x` … `x2` against
//! `t_s`, written at every integration step of the prototype. The model's rows are scaled
//! up and sit at the homologous times t' = t/λ_t, so both series share one time grid,
//! fs = 1/Δt', and one frequency axis f' (prototype frequencies); similarity shows as
//! coinciding curves.
//!
//! The estimate is [`crate::noise::welch_asd`] (Hann, 50 % overlap, segment means
//! removed). Its segment lasts as long as the one the run's band metrics used, the
//! campaign's `welch_segment` control periods Ts', so the figure has the metrics'
//! frequency resolution Δf = 1/(welch_segment·Ts'): at Δt' = h' that is
//! welch_segment·Ts'/Δt' samples. When the folder's campaign cannot be read back, or the
//! trajectories' Δt' does not divide that duration, the segment is [`segment_len`]'s: the
//! largest power of two that still gives [`MIN_AVERAGES`] averages (a relative scatter of
//! roughly 1/(2√8) ≈ 18 % per bin). Bins run from fs/N to Nyquist fs/2.
//!
//! Each panel's caption quotes the band ASD ratios of the metrics row
//! (`asd_ratio_*_band*`), which the run computed on its control-instant samples at 1/Ts'.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::comparison::{MODEL, PROTOTYPE};
use super::data::{QUANTITIES, RunInfo, RunTrajectory};
use super::error::PlotError;
use super::units::{compact, prefix_for};
use super::{ImageFormat, register_font};
use crate::noise::{welch_asd, welch_averages};

/// The fewest Welch averages a spectrum is estimated with.
pub const MIN_AVERAGES: usize = 8;

/// The shortest segment [`segment_len`] accepts (16 samples: 8 frequency bins).
const MIN_SEGMENT: usize = 16;

/// The image size of the ASD figure in pixels, width × height.
pub const SIZE: (u32, u32) = (1000, 1300);

const TITLE_H: u32 = 84;
const HEADER_H: u32 = 34;

/// The Welch segment length for `samples` samples: the largest power of two N ≥ 16 whose
/// segments, at 50 % overlap, give at least [`MIN_AVERAGES`] averages; `None` when even
/// N = 16 does not (fewer than 72 samples).
///
/// For the 10 001 samples of 100 s at Δt' = 0.01 s this is 2048 (8 averages, Δf = 0.049 Hz).
pub fn segment_len(samples: usize) -> Option<usize> {
    if welch_averages(samples, MIN_SEGMENT) < MIN_AVERAGES {
        return None;
    }
    let mut n = MIN_SEGMENT;
    while welch_averages(samples, 2 * n) >= MIN_AVERAGES {
        n *= 2;
    }
    Some(n)
}

/// The samples of a segment of `duration_s` at spacing `dt_s`, when that is a whole, even
/// number (to the stored times' rounding) of at least [`MIN_SEGMENT`] and `samples` hold one
/// segment; the run's metrics had as many averages on their control-instant samples.
fn samples_in(duration_s: f64, dt_s: f64, samples: usize) -> Option<usize> {
    let ratio = duration_s / dt_s;
    let len = ratio.round();
    let whole = (ratio - len).abs() <= 1e-6 * len && len >= MIN_SEGMENT as f64;
    let len = len as usize;
    (whole && len.is_multiple_of(2) && welch_averages(samples, len) >= 1).then_some(len)
}

/// The two ASDs of one quantity on their shared frequency grid.
#[derive(Debug, Clone, PartialEq)]
pub struct QuantitySpectrum {
    /// Prototype frequencies f' (Hz), from the first nonzero bin fs/N to Nyquist fs/2.
    pub freqs_hz: Vec<f64>,
    /// The prototype's ASD at `freqs_hz`, in the quantity's SI unit per √Hz.
    pub prototype: Vec<f64>,
    /// The scaled-up model's ASD at `freqs_hz`, in the same unit.
    pub model: Vec<f64>,
}

/// The spectra of one run and how they were estimated.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpectra {
    /// The run id.
    pub run_id: u64,
    /// Sample rate fs = 1/Δt' of the trajectories (Hz).
    pub fs_hz: f64,
    /// Welch segment length N (samples).
    pub segment_len: usize,
    /// Whether N spans the metrics' segment (`welch_segment` control periods); otherwise
    /// it is [`segment_len`]'s.
    pub metrics_segment: bool,
    /// Number of segments averaged.
    pub averages: usize,
    /// x, y, φ, x1, x2, in the order of [`QUANTITIES`].
    pub quantities: [QuantitySpectrum; 5],
}

/// The Welch ASDs of both systems of `run`, from its prototype-unit trajectories, over
/// segments of `segment_s` prototype seconds (the metrics' segment) where the samples
/// allow, else of [`segment_len`] samples.
///
/// Fails when the two systems are not sampled on one uniform grid, or when the run is too
/// short for [`MIN_AVERAGES`] averages and `segment_s` gives no segment either.
pub fn spectra(run: &RunTrajectory, segment_s: Option<f64>) -> Result<RunSpectra, PlotError> {
    let (p, m) = (&run.prototype, &run.model);
    let uneven = |detail: String| PlotError::UnevenSampling {
        run_id: run.run_id,
        detail,
    };
    if p.len() != m.len() {
        return Err(uneven(format!(
            "{} prototype rows, {} model rows",
            p.len(),
            m.len()
        )));
    }
    let n = p.len();
    let dt = (p.t_s[n - 1] - p.t_s[0]) / (n - 1) as f64;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(uneven(format!("time step Δt' = {dt} s")));
    }
    // Stored times are sums of steps in floating point: allow rounding, not jitter.
    let tol = 1e-6 * dt;
    if let Some(k) = (1..n).find(|&k| ((p.t_s[k] - p.t_s[k - 1]) - dt).abs() > tol) {
        return Err(uneven(format!(
            "prototype step {k} is {} s, the mean is {dt} s",
            p.t_s[k] - p.t_s[k - 1]
        )));
    }
    if let Some(k) = (0..n).find(|&k| (m.t_s[k] - p.t_s[k]).abs() > tol) {
        return Err(uneven(format!(
            "sample {k} is at t' = {} s in the prototype, {} s in the model",
            p.t_s[k], m.t_s[k]
        )));
    }
    let metrics_len = segment_s.and_then(|d| samples_in(d, dt, n));
    let needed = MIN_SEGMENT + (MIN_AVERAGES - 1) * MIN_SEGMENT / 2;
    let segment = metrics_len
        .or_else(|| segment_len(n))
        .ok_or(PlotError::TooFewSamples {
            run_id: run.run_id,
            samples: n,
            needed,
        })?;
    let fs = 1.0 / dt;
    let quantities = std::array::from_fn(|q| {
        let (freqs, ap) = welch_asd(&p.scaled[q], fs, segment);
        let (_, am) = welch_asd(&m.scaled[q], fs, segment);
        // Bin 0 is the (removed) mean and has no place on a log axis.
        QuantitySpectrum {
            freqs_hz: freqs[1..].to_vec(),
            prototype: ap[1..].to_vec(),
            model: am[1..].to_vec(),
        }
    });
    Ok(RunSpectra {
        run_id: run.run_id,
        fs_hz: fs,
        segment_len: segment,
        metrics_segment: metrics_len.is_some(),
        averages: welch_averages(n, segment),
        quantities,
    })
}

/// Writes the ASD figure of `spectra` to `out` in `format`, at [`SIZE`].
///
/// `info` must describe a noise run ([`RunInfo::noise`] set); otherwise this is
/// [`PlotError::NotANoiseRun`].
pub fn write(
    out: &Path,
    format: ImageFormat,
    spectra: &RunSpectra,
    info: &RunInfo,
) -> Result<(), PlotError> {
    register_font();
    match format {
        ImageFormat::Png => {
            let root = BitMapBackend::new(out, SIZE).into_drawing_area();
            draw(&root, spectra, info)?;
            root.present().map_err(PlotError::draw)
        }
        ImageFormat::Svg => {
            let svg = to_svg(spectra, info)?;
            std::fs::write(out, svg).map_err(|source| PlotError::Io {
                action: "write",
                path: out.to_path_buf(),
                source,
            })
        }
    }
}

/// The ASD figure of `spectra` as an SVG document, for embedding or writing.
pub fn to_svg(spectra: &RunSpectra, info: &RunInfo) -> Result<String, PlotError> {
    register_font();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        draw(&root, spectra, info)?;
        root.present().map_err(PlotError::draw)?;
    }
    Ok(svg)
}

/// A log-axis tick label in one style on both axes: a power of ten at every decade
/// (`10⁻³`, `10⁰`, `10²`), nothing between decades.
fn log_tick(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    let e = v.log10().round();
    if (v.log10() - e).abs() > 1e-9 {
        return String::new();
    }
    let e = e as i32;
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("10");
    if e < 0 {
        s.push('⁻');
    }
    for d in e.unsigned_abs().to_string().bytes() {
        s.push(SUP[usize::from(d - b'0')]);
    }
    s
}

/// The decade-aligned range of the positive finite values of `series`, spanning at least
/// one decade; `None` when there is no such value.
fn decade_range(series: &[&[f64]]) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
    for &v in series
        .iter()
        .flat_map(|s| s.iter())
        .filter(|v| v.is_finite() && **v > 0.0)
    {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if hi == 0.0 {
        return None;
    }
    let top = hi.log10().ceil();
    let bottom = lo.log10().floor().min(top - 1.0);
    Some((10f64.powf(bottom), 10f64.powf(top)))
}

/// The caption of panel `q`: its label and the band ASD ratios of the metrics row.
fn caption(info: &RunInfo, q: usize) -> String {
    let label = QUANTITIES[q].1;
    let ratios: Vec<String> = info
        .noise
        .iter()
        .flat_map(|n| n.asd_ratio.iter().enumerate())
        .filter(|(_, r)| r[q].is_finite())
        .map(|(b, r)| format!("band {b}: {:.3}", r[q]))
        .collect();
    if ratios.is_empty() {
        format!("{label}: no band ASD ratio in the metrics")
    } else {
        format!(
            "{label}: band ASD ratio model/prototype (metrics) {}",
            ratios.join(", ")
        )
    }
}

/// The title lines: the run, the Welch parameters and the frequency convention.
fn draw_title<DB: DrawingBackend>(
    title: &DrawingArea<DB, Shift>,
    spectra: &RunSpectra,
    info: &RunInfo,
) -> Result<(), PlotError> {
    let centre = |s: &str, size: u32, y: i32| super::text::centre(title, s, size, y);
    super::text::title(title, &info.title(), 20, 8).map_err(PlotError::draw)?;
    let n = spectra.segment_len;
    let df = spectra.fs_hz / n as f64;
    centre(
        &format!(
            "Welch ASD of the trajectories: fs = 1/Δt' = {} Hz, Hann, 50 % overlap, N = {n}{} (Δf = {} Hz), {} averages",
            compact(spectra.fs_hz),
            if spectra.metrics_segment { ", the metrics' segment" } else { "" },
            compact(df),
            spectra.averages
        ),
        15,
        38,
    )
    .map_err(PlotError::draw)?;
    centre(
        "prototype frequency f'; the model scaled up to prototype units at t' = t/λ_t",
        15,
        60,
    )
    .map_err(PlotError::draw)?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    spectra: &RunSpectra,
    info: &RunInfo,
) -> Result<(), PlotError> {
    if info.noise.is_none() {
        return Err(PlotError::NotANoiseRun {
            run_id: info.run_id,
            campaign: info.campaign.clone(),
        });
    }
    root.fill(&WHITE).map_err(PlotError::draw)?;
    let (title, body) = root.split_vertically(TITLE_H);
    draw_title(&title, spectra, info)?;
    let df = spectra.fs_hz / spectra.segment_len as f64;

    let (header, panels) = body.split_vertically(HEADER_H);
    draw_legend(&header)?;

    let f_lo = spectra.quantities[0]
        .freqs_hz
        .first()
        .copied()
        .unwrap_or(df);
    let f_hi = spectra.fs_hz / 2.0;
    let rows = panels.split_evenly((QUANTITIES.len(), 1));
    for (q, panel) in rows.iter().enumerate() {
        let s = &spectra.quantities[q];
        let unit = QUANTITIES[q].2;
        let last = q + 1 == QUANTITIES.len();
        let max = s
            .prototype
            .iter()
            .chain(&s.model)
            .filter(|v| v.is_finite())
            .fold(0.0_f64, |m, v| m.max(*v));
        let prefix = prefix_for(max);
        let scale = |v: &[f64]| -> Vec<(f64, f64)> {
            s.freqs_hz
                .iter()
                .zip(v)
                .filter(|(_, a)| a.is_finite() && **a > 0.0)
                .map(|(f, a)| (*f, a / prefix.factor))
                .collect()
        };
        let (sp, sm) = (scale(&s.prototype), scale(&s.model));
        let ys: Vec<f64> = sp.iter().chain(&sm).map(|p| p.1).collect();
        let Some((y_lo, y_hi)) = decade_range(&[&ys]) else {
            let font = ("sans-serif", 16).into_font().color(&BLACK);
            panel
                .draw_text(
                    &format!("{}: no finite nonzero spectrum", QUANTITIES[q].1),
                    &font,
                    (100, 40),
                )
                .map_err(PlotError::draw)?;
            continue;
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(caption(info, q), ("sans-serif", 15))
            .margin_top(4)
            .margin_bottom(4)
            .margin_right(24)
            .margin_left(8)
            .x_label_area_size(if last { 48 } else { 24 })
            .y_label_area_size(92)
            .build_cartesian_2d((f_lo..f_hi).log_scale(), (y_lo..y_hi).log_scale())
            .map_err(PlotError::draw)?;
        let y_desc = format!("{} ASD ({}{unit}/√Hz)", QUANTITIES[q].1, prefix.symbol);
        let fmt = |v: &f64| log_tick(*v);
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(200, 200, 200))
            .x_labels(10)
            .y_labels(6)
            .x_label_formatter(&fmt)
            .y_label_formatter(&fmt)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .y_desc(y_desc);
        if last {
            mesh.x_desc("frequency f' (Hz)");
        }
        mesh.draw().map_err(PlotError::draw)?;
        chart
            .draw_series(LineSeries::new(sp, PROTOTYPE.stroke_width(2)))
            .map_err(PlotError::draw)?;
        chart
            .draw_series(DashedLineSeries::new(sm, 8, 5, MODEL.stroke_width(2)))
            .map_err(PlotError::draw)?;
    }
    Ok(())
}

/// The legend, in the header above the panels so it never hides a curve.
fn draw_legend<DB: DrawingBackend>(header: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
    let (hw, _) = header.dim_in_pixel();
    let legend = ("sans-serif", 16).into_font().color(&BLACK);
    let lx = hw as i32 / 2 - 200;
    header
        .draw(&PathElement::new(
            vec![(lx, 17), (lx + 36, 17)],
            PROTOTYPE.stroke_width(2),
        ))
        .map_err(PlotError::draw)?;
    header
        .draw_text("prototype", &legend, (lx + 44, 8))
        .map_err(PlotError::draw)?;
    let mx = lx + 170;
    for k in 0..3 {
        let x0 = mx + k * 13;
        header
            .draw(&PathElement::new(
                vec![(x0, 17), (x0 + 8, 17)],
                MODEL.stroke_width(2),
            ))
            .map_err(PlotError::draw)?;
    }
    header
        .draw_text("model scaled up", &legend, (mx + 44, 8))
        .map_err(PlotError::draw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_are_the_longest_power_of_two_with_eight_averages() {
        assert_eq!(segment_len(10_001), Some(2048));
        assert_eq!(welch_averages(10_001, 2048), 8);
        assert_eq!(segment_len(1001), Some(128));
        assert_eq!(segment_len(72), Some(16));
        assert_eq!(segment_len(71), None);
        for len in [72, 100, 1000, 4097, 10_001, 100_001] {
            let n = segment_len(len).unwrap();
            assert!(n.is_power_of_two());
            assert!(welch_averages(len, n) >= MIN_AVERAGES);
            assert!(welch_averages(len, 2 * n) < MIN_AVERAGES);
        }
    }

    #[test]
    fn log_ticks_are_powers_of_ten_at_decades_only() {
        assert_eq!(log_tick(1.0), "10⁰");
        assert_eq!(log_tick(0.01), "10⁻²");
        assert_eq!(log_tick(1_000.000_000_1), "10³");
        assert_eq!(log_tick(1e-5), "10⁻⁵");
        assert_eq!(log_tick(1e12), "10¹²");
        assert_eq!(log_tick(2.0), "");
        assert_eq!(log_tick(0.0), "");
    }

    #[test]
    fn decade_ranges_enclose_the_positive_values() {
        assert_eq!(decade_range(&[&[0.0, -1.0, f64::NAN]]), None);
        let (lo, hi) = decade_range(&[&[0.02, 0.0], &[35.0]]).unwrap();
        assert!((lo - 0.01).abs() < 1e-15 && (hi - 100.0).abs() < 1e-12);
        let (lo, hi) = decade_range(&[&[3.0, 3.0]]).unwrap();
        assert!((lo - 1.0).abs() < 1e-15 && (hi - 10.0).abs() < 1e-12);
    }
}

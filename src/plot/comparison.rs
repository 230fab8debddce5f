//! The paper-style comparison of one run (Figs. 8-11): five stacked panels, x, y, φ, x1
//! and x2 against time, prototype (blue, solid) against model (red, dashed).
//!
//! Two modes, drawn as two columns of one figure by default ([`ComparisonMode::Both`]):
//! - **raw** (Figs. 8 and 10): the model as it ran, in its own units and on its own clock;
//! - **scaled** (Figs. 9 and 11): the model scaled up to prototype units, x/λ_x and
//!   x1/λ_x1, at the homologous time t' = t/λ_t.
//!
//! When λ_t ≠ 1 the two systems run for different durations, so both columns use the
//! normalized time t/T of each system, as the paper does for Group 2 (Figs. 10-11); with
//! λ_t = 1 they share t in seconds. Each panel picks an SI prefix from its largest value
//! (nm, µrad, ...), so nanometre motion gets readable ticks.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::{QUANTITIES, RunInfo, RunTrajectory, SystemTrace};
use super::error::PlotError;
use super::units::{decimals_for, prefix_for, tick};
use super::{ImageFormat, register_font};

/// Which comparison(s) a figure shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ComparisonMode {
    /// Prototype against the model as it ran (Figs. 8, 10).
    Raw,
    /// Prototype against the model scaled up (Figs. 9, 11).
    Scaled,
    /// Both, as two columns: raw on the left, scaled on the right.
    #[default]
    Both,
}

impl ComparisonMode {
    fn columns(self) -> &'static [Side] {
        match self {
            ComparisonMode::Raw => &[Side::Raw],
            ComparisonMode::Scaled => &[Side::Scaled],
            ComparisonMode::Both => &[Side::Raw, Side::Scaled],
        }
    }
}

impl std::str::FromStr for ComparisonMode {
    type Err = String;

    /// `raw`, `scaled` or `both`, as the command line spells them.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "raw" => Ok(ComparisonMode::Raw),
            "scaled" => Ok(ComparisonMode::Scaled),
            "both" => Ok(ComparisonMode::Both),
            _ => Err(format!(
                "unknown comparison mode '{s}'; expected one of raw, scaled, both"
            )),
        }
    }
}

/// How to draw a comparison figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ComparisonOptions {
    /// Which comparison(s) to show (default: both, as two columns).
    pub mode: ComparisonMode,
    /// Image size in pixels; `None` picks 900×1100 for one column, 1600×1100 for two.
    pub size: Option<(u32, u32)>,
}

impl ComparisonOptions {
    /// The image size these options give.
    pub fn size(&self) -> (u32, u32) {
        self.size.unwrap_or(match self.mode {
            ComparisonMode::Both => (1600, 1100),
            _ => (900, 1100),
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Raw,
    Scaled,
}

pub(super) const PROTOTYPE: RGBColor = RGBColor(31, 86, 180);
pub(super) const MODEL: RGBColor = RGBColor(214, 39, 40);
const TITLE_H: u32 = 70;
const HEADER_H: u32 = 36;

/// Writes the comparison of `run` to `out` in `format`.
pub fn write(
    out: &Path,
    format: ImageFormat,
    run: &RunTrajectory,
    info: &RunInfo,
    options: &ComparisonOptions,
) -> Result<(), PlotError> {
    register_font();
    let size = options.size();
    match format {
        ImageFormat::Png => {
            let root = BitMapBackend::new(out, size).into_drawing_area();
            draw(&root, run, info, options.mode)?;
            root.present().map_err(PlotError::draw)
        }
        ImageFormat::Svg => {
            let svg = to_svg(run, info, options)?;
            std::fs::write(out, svg).map_err(|source| PlotError::Io {
                action: "write",
                path: out.to_path_buf(),
                source,
            })
        }
    }
}

/// The comparison of `run` as an SVG document, for embedding or writing.
pub fn to_svg(
    run: &RunTrajectory,
    info: &RunInfo,
    options: &ComparisonOptions,
) -> Result<String, PlotError> {
    register_font();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, options.size()).into_drawing_area();
        draw(&root, run, info, options.mode)?;
        root.present().map_err(PlotError::draw)?;
    }
    Ok(svg)
}

/// The time axis of one system: seconds, or t/T when λ_t ≠ 1.
fn times(s: &SystemTrace, side: Side, normalized: bool, is_model: bool) -> Vec<f64> {
    // The model's own clock in raw mode; prototype-equivalent time t' otherwise.
    let t = if side == Side::Raw && is_model {
        &s.raw_t_s
    } else {
        &s.t_s
    };
    if !normalized {
        return t.clone();
    }
    let end = t.iter().copied().fold(0.0_f64, f64::max);
    let end = if end > 0.0 { end } else { 1.0 };
    t.iter().map(|v| v / end).collect()
}

/// At most `2·buckets` points: the first, min and max of each bucket, so a line keeps
/// its envelope while an SVG stays small.
fn decimate(t: &[f64], v: &[f64], buckets: usize) -> Vec<(f64, f64)> {
    let n = t.len().min(v.len());
    if n <= 2 * buckets || buckets == 0 {
        return (0..n).map(|i| (t[i], v[i])).collect();
    }
    let mut out = Vec::with_capacity(2 * buckets + 1);
    let per = n.div_ceil(buckets);
    for start in (0..n).step_by(per) {
        let end = (start + per).min(n);
        let (mut lo, mut hi) = (start, start);
        for i in start..end {
            if v[i] < v[lo] {
                lo = i;
            }
            if v[i] > v[hi] {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push((t[a], v[a]));
        if b != a {
            out.push((t[b], v[b]));
        }
    }
    out.push((t[n - 1], v[n - 1]));
    out
}

fn finite_range(series: &[&[f64]]) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in series {
        for &v in s.iter().filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        return (-1.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()).max(f64::MIN_POSITIVE) {
        let d = if hi == 0.0 { 1.0 } else { hi.abs() * 0.1 };
        return (lo - d, hi + d);
    }
    let pad = 0.06 * (hi - lo);
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &RunTrajectory,
    info: &RunInfo,
    mode: ComparisonMode,
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(PlotError::draw)?;
    let normalized = (info.lambda_t - 1.0).abs() > 1e-12;
    let (title, body) = root.split_vertically(TITLE_H);
    super::text::title(&title, &info.title(), 24, 10).map_err(PlotError::draw)?;
    let t_proto = run.prototype.t_s.iter().copied().fold(0.0_f64, f64::max);
    let t_model = run.model.raw_t_s.iter().copied().fold(0.0_f64, f64::max);
    let note = if normalized {
        format!(
            "time normalized by each system's duration: t'/T' (prototype, T' = {} s), t/T (model, T = {} s)",
            super::units::compact(t_proto),
            super::units::compact(t_model)
        )
    } else {
        "prototype time t' = model time t (λ_t = 1)".to_string()
    };
    super::text::centre(&title, &note, 16, 42).map_err(PlotError::draw)?;

    let sides = mode.columns();
    let columns = body.split_evenly((1, sides.len()));
    for (area, &side) in columns.iter().zip(sides) {
        draw_column(area, run, side, normalized)?;
    }
    Ok(())
}

/// The heading of one column, with the legend beside it so it never hides a curve.
fn draw_header<DB: DrawingBackend>(
    header: &DrawingArea<DB, Shift>,
    side: Side,
) -> Result<(), PlotError> {
    let (heading, model_label) = match side {
        Side::Raw => ("Prototype and model as it ran", "model (as it ran)"),
        Side::Scaled => ("Prototype and model scaled up", "model scaled up"),
    };
    let font = ("sans-serif", 18).into_font().color(&BLACK);
    header
        .draw_text(heading, &font, (80, 8))
        .map_err(PlotError::draw)?;
    let (hw, _) = header.dim_in_pixel();
    let lx = hw as i32 - 390;
    let legend = ("sans-serif", 16).into_font().color(&BLACK);
    header
        .draw(&PathElement::new(
            vec![(lx, 18), (lx + 36, 18)],
            PROTOTYPE.stroke_width(2),
        ))
        .map_err(PlotError::draw)?;
    header
        .draw_text("prototype", &legend, (lx + 44, 9))
        .map_err(PlotError::draw)?;
    let mx = lx + 150;
    for k in 0..3 {
        let x0 = mx + k * 13;
        header
            .draw(&PathElement::new(
                vec![(x0, 18), (x0 + 8, 18)],
                MODEL.stroke_width(2),
            ))
            .map_err(PlotError::draw)?;
    }
    header
        .draw_text(model_label, &legend, (mx + 44, 9))
        .map_err(PlotError::draw)?;
    Ok(())
}

fn draw_column<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    run: &RunTrajectory,
    side: Side,
    normalized: bool,
) -> Result<(), PlotError> {
    let (header, panels) = area.split_vertically(HEADER_H);
    draw_header(&header, side)?;

    let (pw, _) = panels.dim_in_pixel();
    let buckets = pw as usize;
    let tp = times(&run.prototype, side, normalized, false);
    let tm = times(&run.model, side, normalized, true);
    let t_end = tp
        .iter()
        .chain(&tm)
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    let t_end = if t_end > 0.0 { t_end } else { 1.0 };
    let x_desc = if normalized {
        "normalized time t/T"
    } else {
        "time t (s)"
    };
    let x_dec = decimals_for(t_end);
    let rows = panels.split_evenly((QUANTITIES.len(), 1));
    for (q, panel) in rows.iter().enumerate() {
        let (_, label, unit) = QUANTITIES[q];
        let (vp, vm) = match side {
            Side::Raw => (&run.prototype.raw[q], &run.model.raw[q]),
            Side::Scaled => (&run.prototype.scaled[q], &run.model.scaled[q]),
        };
        let max_abs = vp
            .iter()
            .chain(vm)
            .filter(|v| v.is_finite())
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        let prefix = prefix_for(max_abs);
        let sp: Vec<f64> = vp.iter().map(|v| v / prefix.factor).collect();
        let sm: Vec<f64> = vm.iter().map(|v| v / prefix.factor).collect();
        let (lo, hi) = finite_range(&[&sp, &sm]);
        let y_dec = decimals_for(hi - lo);
        let last = q + 1 == QUANTITIES.len();
        let mut chart = ChartBuilder::on(panel)
            .margin_top(6)
            .margin_bottom(4)
            .margin_right(24)
            .margin_left(8)
            .x_label_area_size(if last { 48 } else { 24 })
            .y_label_area_size(92)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(PlotError::draw)?;
        let y_desc = format!("{label} ({}{unit})", prefix.symbol);
        let x_fmt = |v: &f64| tick(*v, x_dec);
        let y_fmt = |v: &f64| tick(*v, y_dec);
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .x_labels(10)
            .y_labels(5)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .y_desc(y_desc);
        if last {
            mesh.x_desc(x_desc);
        }
        mesh.draw().map_err(PlotError::draw)?;
        chart
            .draw_series(LineSeries::new(
                decimate(&tp, &sp, buckets),
                PROTOTYPE.stroke_width(2),
            ))
            .map_err(PlotError::draw)?;
        chart
            .draw_series(DashedLineSeries::new(
                decimate(&tm, &sm, buckets),
                8,
                5,
                MODEL.stroke_width(2),
            ))
            .map_err(PlotError::draw)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_the_envelope_and_the_ends() {
        let t: Vec<f64> = (0..10_000).map(f64::from).collect();
        let v: Vec<f64> = t.iter().map(|x| (x / 300.0).sin()).collect();
        let d = decimate(&t, &v, 100);
        assert!(d.len() <= 201);
        assert_eq!(d.first(), Some(&(0.0, 0.0)));
        assert_eq!(d.last().map(|p| p.0), Some(9999.0));
        let max = d.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        assert!(max > 0.999);
    }

    #[test]
    fn flat_and_empty_series_get_a_usable_range() {
        assert_eq!(finite_range(&[&[]]), (-1.0, 1.0));
        let (lo, hi) = finite_range(&[&[2.0, 2.0]]);
        assert!(lo < 2.0 && hi > 2.0);
    }
}

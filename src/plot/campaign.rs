//! Campaign-wide plots: a heat map of one metric over two columns, and the empirical CDFs
//! of metrics over the runs.
//!
//! Both are drawn as SVG strings, which the HTML report inlines. Only runs with status
//! `ok` and a finite value enter them: a failed run has no meaningful metric, and the
//! report lists failed runs separately.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::bins::{CellAxis, cdf_points};
use super::data::{MetricsExt, MetricsTable};
use super::error::PlotError;
use super::register_font;
use super::units::significant;

/// How runs that share a heat-map cell (differing on other axes) are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Aggregate {
    /// The mean over the cell's runs.
    Mean,
    /// The worst (largest) value of the cell's runs.
    #[default]
    Max,
}

impl Aggregate {
    /// Lower-case name, for captions.
    pub fn name(self) -> &'static str {
        match self {
            Aggregate::Mean => "mean",
            Aggregate::Max => "max",
        }
    }
}

/// A metric aggregated over the cells of two columns: their distinct values or words, or
/// bins of their range when they hold more than [`HEAT_CELLS_MAX`](super::bins::HEAT_CELLS_MAX)
/// distinct values, so the map's size does not grow with the runs.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    /// The column along the horizontal axis.
    pub x: String,
    /// The column along the vertical axis.
    pub y: String,
    /// The aggregated metric.
    pub metric: String,
    /// How a cell combines its runs.
    pub aggregate: Aggregate,
    /// The cells along `x`.
    pub x_axis: CellAxis,
    /// The cells along `y`.
    pub y_axis: CellAxis,
    /// Cell values, row-major (`cells[iy * x_axis.len() + ix]`); `None` where no ok run
    /// fell.
    pub cells: Vec<Option<f64>>,
    /// Number of ok runs per cell.
    pub counts: Vec<usize>,
}

impl HeatMap {
    /// Aggregates `metric` over the cells of columns `x` and `y` of `table` (numeric or
    /// word columns).
    pub fn compute(
        table: &MetricsTable,
        x: &str,
        y: &str,
        metric: &str,
        aggregate: Aggregate,
    ) -> Result<Self, PlotError> {
        let (x_axis, x_cell) = CellAxis::of(table, x)?;
        let (y_axis, y_cell) = CellAxis::of(table, y)?;
        let mv = table.numeric(metric)?;
        let n = x_axis.len() * y_axis.len();
        let mut sum = vec![0.0; n];
        let mut max = vec![f64::NEG_INFINITY; n];
        let mut counts = vec![0usize; n];
        for row in 0..table.rows() {
            if !table.is_ok(row) || !mv[row].is_finite() {
                continue;
            }
            let (Some(ix), Some(iy)) = (x_cell[row], y_cell[row]) else {
                continue;
            };
            let k = iy * x_axis.len() + ix;
            sum[k] += mv[row];
            max[k] = max[k].max(mv[row]);
            counts[k] += 1;
        }
        let cells = (0..n)
            .map(|k| {
                (counts[k] > 0).then(|| match aggregate {
                    Aggregate::Mean => sum[k] / counts[k] as f64,
                    Aggregate::Max => max[k],
                })
            })
            .collect();
        Ok(HeatMap {
            x: x.to_string(),
            y: y.to_string(),
            metric: metric.to_string(),
            aggregate,
            x_axis,
            y_axis,
            cells,
            counts,
        })
    }

    /// The cell at column `ix`, row `iy`.
    pub fn get(&self, ix: usize, iy: usize) -> Option<f64> {
        self.cells[iy * self.x_axis.len() + ix]
    }
}

/// Relative width below which a colour scale's values count as equal: they get one
/// colour, and the bar one tick, rather than a spread stretched over round-off.
const EQUAL_REL: f64 = 1e-9;

/// A colour scale over [lo, hi], logarithmic when the values span more than two decades.
#[derive(Debug, Clone, Copy)]
struct Scale {
    lo: f64,
    hi: f64,
    log: bool,
    /// All values equal (to [`EQUAL_REL`]): every one maps to the middle colour.
    equal: bool,
    /// Significant digits that tell ticks about a fifth of the range apart.
    digits: usize,
}

impl Scale {
    fn over(values: impl Iterator<Item = f64>) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        let linear = |lo, hi, equal, digits| Scale {
            lo,
            hi,
            log: false,
            equal,
            digits,
        };
        if lo > hi {
            return linear(0.0, 1.0, false, 3);
        }
        let magnitude = lo.abs().max(hi.abs());
        if hi - lo <= EQUAL_REL * magnitude {
            return linear(lo, lo + magnitude.max(1e-300), true, 3);
        }
        if lo > 0.0 && hi / lo > 100.0 {
            return Scale {
                log: true,
                ..linear(lo.log10(), hi.log10(), false, 3)
            };
        }
        // Ticks ≈ (hi − lo)/5 apart need the digits from the magnitude down to the step.
        let step = (hi - lo) / 5.0;
        let digits = (magnitude.log10().floor() - step.log10().floor() + 1.0).clamp(3.0, 17.0);
        linear(lo, hi, false, digits as usize)
    }

    fn fraction(&self, v: f64) -> f64 {
        if self.equal {
            return 0.5;
        }
        let v = if self.log { v.log10() } else { v };
        ((v - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
    }

    /// A value (a cell's, a tick's) with the digits this scale needs.
    fn text(&self, v: f64) -> String {
        significant(v, self.digits)
    }

    fn label(&self, axis_value: f64) -> String {
        // A tick at zero computed as lo + k·step can come out as ±1e-31.
        let axis_value = if axis_value.abs() < 1e-9 * (self.hi - self.lo) {
            0.0
        } else {
            axis_value
        };
        self.text(if self.log {
            10f64.powf(axis_value)
        } else {
            axis_value
        })
    }
}

/// Viridis, sampled at nine points and interpolated linearly: perceptually ordered and
/// readable in grey and by colour-blind readers.
fn viridis(f: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let x = f.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let t = x - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * t).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn svg(
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<String, PlotError> {
    register_font();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(PlotError::draw)?;
        draw(&root)?;
        root.present().map_err(PlotError::draw)?;
    }
    Ok(out)
}

/// The heat map as an SVG document of `size` pixels, with a colour bar and, when the grid
/// is small enough to read, each cell's value.
pub fn heat_map_svg(map: &HeatMap, size: (u32, u32)) -> Result<String, PlotError> {
    svg(size, |root| {
        let (w, _) = root.dim_in_pixel();
        let (main, bar) = root.split_horizontally(w.saturating_sub(150));
        let scale = Scale::over(map.cells.iter().flatten().copied());
        let (nx, ny) = (map.x_axis.len() as u32, map.y_axis.len() as u32);
        let (x_desc, y_desc) = (
            format!("{}{}", map.x, map.x_axis.note()),
            format!("{}{}", map.y, map.y_axis.note()),
        );
        let caption = format!(
            "{} ({} over the other axes, ok runs)",
            map.metric,
            map.aggregate.name()
        );
        let mut chart = ChartBuilder::on(&main)
            .caption(caption, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..f64::from(nx.max(1)), 0.0..f64::from(ny.max(1)))
            .map_err(PlotError::draw)?;
        // No automatic ticks: cells are categories, labelled at their centres below.
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(0)
            .y_labels(0)
            .x_desc(x_desc)
            .y_desc(y_desc)
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(PlotError::draw)?;
        let tick_style = |h: HPos, v: VPos| {
            TextStyle::from(("sans-serif", 14).into_font())
                .pos(Pos::new(h, v))
                .color(&BLACK)
        };
        for (ix, v) in map.x_axis.labels().iter().enumerate() {
            let (px, py) = chart.backend_coord(&(ix as f64 + 0.5, 0.0));
            main.draw_text(v, &tick_style(HPos::Center, VPos::Top), (px, py + 8))
                .map_err(PlotError::draw)?;
        }
        for (iy, v) in map.y_axis.labels().iter().enumerate() {
            let (px, py) = chart.backend_coord(&(0.0, iy as f64 + 0.5));
            main.draw_text(v, &tick_style(HPos::Right, VPos::Center), (px - 8, py))
                .map_err(PlotError::draw)?;
        }
        let show_values = map.cells.len() <= 150;
        for iy in 0..map.y_axis.len() {
            for ix in 0..map.x_axis.len() {
                let cell = map.get(ix, iy);
                let fill = match cell {
                    Some(v) => viridis(scale.fraction(v)),
                    None => RGBColor(230, 230, 230),
                };
                let (x0, y0) = (ix as f64, iy as f64);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x0, y0), (x0 + 1.0, y0 + 1.0)],
                        fill.filled(),
                    )))
                    .map_err(PlotError::draw)?;
                if show_values {
                    let text = cell.map_or("no ok run".to_string(), |v| scale.text(v));
                    let light = cell.is_some_and(|v| scale.fraction(v) < 0.6);
                    let style = TextStyle::from(("sans-serif", 14).into_font())
                        .pos(Pos::new(HPos::Center, VPos::Center))
                        .color(if light { &WHITE } else { &BLACK });
                    chart
                        .draw_series(std::iter::once(Text::new(
                            text,
                            (x0 + 0.5, y0 + 0.5),
                            style,
                        )))
                        .map_err(PlotError::draw)?;
                }
            }
        }
        colour_bar(&bar, &scale)
    })
}

fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scale: &Scale,
) -> Result<(), PlotError> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(44)
        .margin_bottom(62)
        .margin_right(8)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..1.0, scale.lo..scale.hi)
        .map_err(PlotError::draw)?;
    let s = *scale;
    let fy = move |v: &f64| s.label(*v);
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(if scale.equal { 0 } else { 6 })
        .y_label_formatter(&fy)
        .y_desc(match (scale.equal, scale.log) {
            (true, _) => "every cell equal",
            (_, true) => "log scale",
            _ => "linear scale",
        })
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(PlotError::draw)?;
    if scale.equal {
        // One colour and one tick: the value every cell holds.
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(0.0, scale.lo), (1.0, scale.hi)],
                viridis(0.5).filled(),
            )))
            .map_err(PlotError::draw)?;
        let (px, py) = chart.backend_coord(&(0.0, (scale.lo + scale.hi) / 2.0));
        let style = TextStyle::from(("sans-serif", 13).into_font())
            .pos(Pos::new(HPos::Right, VPos::Center))
            .color(&BLACK);
        area.draw_text(&scale.text(scale.lo), &style, (px - 6, py))
            .map_err(PlotError::draw)?;
        return Ok(());
    }
    let steps = 100;
    let h = (scale.hi - scale.lo) / steps as f64;
    chart
        .draw_series((0..steps).map(|k| {
            let y0 = scale.lo + k as f64 * h;
            Rectangle::new(
                [(0.0, y0), (1.0, y0 + h)],
                viridis((k as f64 + 0.5) / steps as f64).filled(),
            )
        }))
        .map_err(PlotError::draw)?;
    Ok(())
}

const LINE_COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// The empirical CDFs of `metrics` over the ok runs, one line each, as an SVG document;
/// each line has at most [`CDF_POINTS`](super::bins::CDF_POINTS) points ([`cdf_points`]).
///
/// The horizontal axis is logarithmic when every plotted value is positive and they span
/// more than two decades (similarity errors range from 1e-16 to 1), linear otherwise.
pub fn cdf_svg(
    table: &MetricsTable,
    metrics: &[String],
    title: &str,
    size: (u32, u32),
) -> Result<String, PlotError> {
    let mut lines = Vec::new();
    for m in metrics {
        let v = table.numeric(m)?;
        let mut v: Vec<f64> = (0..table.rows())
            .filter(|&r| table.is_ok(r) && v[r].is_finite())
            .map(|r| v[r])
            .collect();
        v.sort_by(f64::total_cmp);
        lines.push((m.clone(), v));
    }
    let scale = Scale::over(lines.iter().flat_map(|(_, v)| v.iter().copied()));
    let map = move |v: f64| if scale.log { v.log10() } else { v };
    let (lo, hi) = (scale.lo, scale.hi);
    let pad = 0.03 * (hi - lo);
    svg(size, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .margin_right(24)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d((lo - pad)..(hi + pad), 0.0..1.02)
            .map_err(PlotError::draw)?;
        let fx = move |v: &f64| scale.label(*v);
        chart
            .configure_mesh()
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(215, 215, 215))
            .x_labels(8)
            .x_label_formatter(&fx)
            .y_labels(6)
            .x_desc(if scale.log {
                "value (log scale)"
            } else {
                "value"
            })
            .y_desc("fraction of ok runs ≤ value")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(PlotError::draw)?;
        for (k, (name, v)) in lines.iter().enumerate() {
            let colour = LINE_COLOURS[k % LINE_COLOURS.len()];
            let pts = cdf_points(v, map, lo - pad, hi + pad);
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(PlotError::draw)?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(PlotError::draw)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_is_log_only_for_positive_values_over_two_decades() {
        assert!(Scale::over([1e-15, 1e-3].into_iter()).log);
        assert!(!Scale::over([0.0, 1e-3].into_iter()).log);
        assert!(!Scale::over([1.0, 50.0].into_iter()).log);
        let s = Scale::over([2.0, 2.0].into_iter());
        assert!(s.hi > s.lo);
    }

    /// The case: two cells of 0.00217 that differ in their last bits.
    #[test]
    fn equal_cells_get_one_colour_and_close_ones_distinct_ticks() {
        let (a, b) = (0.00217, 0.00217 * (1.0 + 4.0 * f64::EPSILON));
        let s = Scale::over([a, b].into_iter());
        assert!(s.equal);
        assert_eq!(s.fraction(a), s.fraction(b));
        assert_eq!(s.text(a), "0.00217");
        // 0.00217 … 0.00218 in five steps of 2e-6: four digits tell them apart.
        let s = Scale::over([0.00217, 0.00218].into_iter());
        assert!(!s.equal && s.digits == 4, "{s:?}");
        let ticks: Vec<String> = (0..=5)
            .map(|k| s.label(0.00217 + f64::from(k) * 2e-6))
            .collect();
        assert_eq!(
            ticks,
            [
                "0.002170", "0.002172", "0.002174", "0.002176", "0.002178", "0.002180"
            ]
        );
        assert_eq!((s.fraction(0.00217), s.fraction(0.00218)), (0.0, 1.0));
    }

    #[test]
    fn viridis_runs_from_purple_to_yellow() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
    }
}

//! Campaign-wide plots: a heat map of one metric over two columns, and the empirical CDFs
//! of metrics over the runs.
//!
//! Both are drawn as SVG strings, which the HTML report inlines. Only runs with status
//! `ok` and a finite value enter them: a failed run has no meaningful metric, and the
//! report lists failed runs separately.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::data::{MetricsExt, MetricsTable};
use super::error::PlotError;
use super::register_font;
use super::units::compact;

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

/// A metric aggregated over the distinct values of two columns.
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
    /// Distinct values of `x`, ascending.
    pub xs: Vec<f64>,
    /// Distinct values of `y`, ascending.
    pub ys: Vec<f64>,
    /// Cell values, row-major (`cells[iy * xs.len() + ix]`); `None` where no ok run fell.
    pub cells: Vec<Option<f64>>,
    /// Number of ok runs per cell.
    pub counts: Vec<usize>,
}

fn distinct(values: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

impl HeatMap {
    /// Aggregates `metric` over the distinct values of columns `x` and `y` of `table`.
    pub fn compute(
        table: &MetricsTable,
        x: &str,
        y: &str,
        metric: &str,
        aggregate: Aggregate,
    ) -> Result<Self, PlotError> {
        let xv = table.numeric(x)?;
        let yv = table.numeric(y)?;
        let mv = table.numeric(metric)?;
        let (xs, ys) = (distinct(&xv), distinct(&yv));
        let n = xs.len() * ys.len();
        let mut sum = vec![0.0; n];
        let mut max = vec![f64::NEG_INFINITY; n];
        let mut counts = vec![0usize; n];
        for row in 0..table.rows() {
            if !table.is_ok(row) || !mv[row].is_finite() {
                continue;
            }
            let (Ok(ix), Ok(iy)) = (
                xs.binary_search_by(|v| v.total_cmp(&xv[row])),
                ys.binary_search_by(|v| v.total_cmp(&yv[row])),
            ) else {
                continue;
            };
            let k = iy * xs.len() + ix;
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
            xs,
            ys,
            cells,
            counts,
        })
    }

    /// The cell at column `ix`, row `iy`.
    pub fn get(&self, ix: usize, iy: usize) -> Option<f64> {
        self.cells[iy * self.xs.len() + ix]
    }
}

/// A colour scale over [lo, hi], logarithmic when the values span more than two decades.
#[derive(Debug, Clone, Copy)]
struct Scale {
    lo: f64,
    hi: f64,
    log: bool,
}

impl Scale {
    fn over(values: impl Iterator<Item = f64>) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if lo > hi {
            return Scale {
                lo: 0.0,
                hi: 1.0,
                log: false,
            };
        }
        let log = lo > 0.0 && hi / lo > 100.0;
        let (lo, hi) = if log {
            (lo.log10(), hi.log10())
        } else {
            (lo, hi)
        };
        let hi = if hi > lo {
            hi
        } else {
            lo + lo.abs().max(1e-300)
        };
        Scale { lo, hi, log }
    }

    fn fraction(&self, v: f64) -> f64 {
        let v = if self.log { v.log10() } else { v };
        ((v - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
    }

    fn label(&self, axis_value: f64) -> String {
        // A tick at zero computed as lo + k·step can come out as ±1e-31.
        let axis_value = if axis_value.abs() < 1e-9 * (self.hi - self.lo) {
            0.0
        } else {
            axis_value
        };
        compact(if self.log {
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
        let (nx, ny) = (map.xs.len() as u32, map.ys.len() as u32);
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
            .x_desc(map.x.as_str())
            .y_desc(map.y.as_str())
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(PlotError::draw)?;
        let tick_style = |h: HPos, v: VPos| {
            TextStyle::from(("sans-serif", 14).into_font())
                .pos(Pos::new(h, v))
                .color(&BLACK)
        };
        for (ix, v) in map.xs.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(ix as f64 + 0.5, 0.0));
            main.draw_text(
                &compact(*v),
                &tick_style(HPos::Center, VPos::Top),
                (px, py + 8),
            )
            .map_err(PlotError::draw)?;
        }
        for (iy, v) in map.ys.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(0.0, iy as f64 + 0.5));
            main.draw_text(
                &compact(*v),
                &tick_style(HPos::Right, VPos::Center),
                (px - 8, py),
            )
            .map_err(PlotError::draw)?;
        }
        let show_values = map.cells.len() <= 150;
        for iy in 0..map.ys.len() {
            for ix in 0..map.xs.len() {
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
                    let text = cell.map_or("no ok run".to_string(), compact);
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
        .y_labels(6)
        .y_label_formatter(&fy)
        .y_desc(if scale.log {
            "log scale"
        } else {
            "linear scale"
        })
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(PlotError::draw)?;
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

/// The empirical CDFs of `metrics` over the ok runs, one line each, as an SVG document.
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
            let n = v.len().max(1) as f64;
            // A staircase: the fraction jumps by 1/n at each sorted value.
            let mut pts = vec![(lo - pad, 0.0)];
            for (i, &x) in v.iter().enumerate() {
                let x = map(x);
                pts.push((x, i as f64 / n));
                pts.push((x, (i + 1) as f64 / n));
            }
            if !v.is_empty() {
                pts.push((hi + pad, 1.0));
            }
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

    #[test]
    fn viridis_runs_from_purple_to_yellow() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
    }
}

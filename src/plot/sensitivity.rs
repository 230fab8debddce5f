//! The report's sensitivity section: the indices of `DIR/sensitivity.parquet` (written by
//! `dfsim sensitivity`) as horizontal bars, one figure per metric, each parameter's
//! first- and total-order Sobol' index with its bootstrap interval as a whisker, or its
//! Morris μ* and σ. The section is left out when the folder has no such file.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;

use super::error::PlotError;
use super::register_font;
use super::report::ReportContext;
use crate::output::MetricsTable;
use crate::sensitivity::study::FILE;

/// At most this many metrics get a figure, in file order (the report stays bounded).
pub const MAX_FIGURES: usize = 12;

/// One bar: its value and, for a Sobol' index, its interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bar {
    /// The estimate.
    pub value: f64,
    /// The interval, when the method gives one.
    pub interval: Option<(f64, f64)>,
}

/// The bars of one metric: per parameter (ranked as in the file), two bars.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricBars {
    /// The metrics column.
    pub metric: String,
    /// `sobol` or `morris`.
    pub method: String,
    /// Parameter path, then (S1, ST) or (μ*, σ).
    pub rows: Vec<(String, Bar, Bar)>,
}

/// The bars of every metric in the indices table `t`, in file order.
pub fn bars(t: &MetricsTable) -> Vec<MetricBars> {
    let text = |n: &str| t.text(n).unwrap_or(&[]).to_vec();
    let (metric, parameter, method) = (text("metric"), text("parameter"), text("method"));
    let col = |n: &str| t.f64s(n).unwrap_or_else(|| vec![f64::NAN; t.rows()]);
    let [s1, s1l, s1h, st, stl, sth, mu, sigma] = [
        "s1", "s1_low", "s1_high", "st", "st_low", "st_high", "mu_star", "sigma",
    ]
    .map(col);
    let mut out: Vec<MetricBars> = Vec::new();
    for r in 0..t.rows() {
        let name = metric.get(r).cloned().flatten().unwrap_or_default();
        let how = method.get(r).cloned().flatten().unwrap_or_default();
        let (a, b) = if how == "morris" {
            let bar = |v: f64| Bar {
                value: v,
                interval: None,
            };
            (bar(mu[r]), bar(sigma[r]))
        } else {
            let bar = |v: f64, lo: f64, hi: f64| Bar {
                value: v,
                interval: Some((lo, hi)),
            };
            (bar(s1[r], s1l[r], s1h[r]), bar(st[r], stl[r], sth[r]))
        };
        let p = parameter.get(r).cloned().flatten().unwrap_or_default();
        match out.iter_mut().find(|m| m.metric == name) {
            Some(m) => m.rows.push((p, a, b)),
            None => out.push(MetricBars {
                metric: name,
                method: how,
                rows: vec![(p, a, b)],
            }),
        }
    }
    out
}

const FIRST: RGBColor = RGBColor(59, 81, 139);
const TOTAL: RGBColor = RGBColor(230, 140, 40);

/// One metric's bars as an SVG document of `width` pixels.
pub fn bars_svg(m: &MetricBars, width: u32) -> Result<String, PlotError> {
    register_font();
    let sobol = m.method != "morris";
    let n = m.rows.len();
    let ends = m.rows.iter().flat_map(|(_, a, b)| {
        [a, b]
            .into_iter()
            .flat_map(|x| {
                [
                    Some(x.value),
                    x.interval.map(|i| i.0),
                    x.interval.map(|i| i.1),
                ]
            })
            .flatten()
    });
    let finite: Vec<f64> = ends.filter(|v| v.is_finite()).collect();
    let lo = finite.iter().copied().fold(0.0, f64::min);
    let hi = finite
        .iter()
        .copied()
        .fold(if sobol { 1.0 } else { 0.0 }, f64::max);
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let pad = 0.04 * (hi - lo);
    let names: Vec<String> = m.rows.iter().map(|r| r.0.clone()).collect();
    let (l1, l2) = if sobol {
        ("S1 (first order)", "ST (total order)")
    } else {
        ("μ*", "σ")
    };
    let title = if sobol {
        format!(
            "Sobol' indices of {} (whiskers: 95 % bootstrap interval)",
            m.metric
        )
    } else {
        format!("Morris elementary effects of {}", m.metric)
    };
    let mut out = String::new();
    {
        let size = (width, 110 + 70 * n as u32);
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(PlotError::draw)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .margin_right(24)
            .x_label_area_size(40)
            .y_label_area_size(260)
            .build_cartesian_2d((lo - pad)..(hi + pad), -0.5..(n as f64 - 0.5))
            .map_err(PlotError::draw)?;
        let label = |y: &f64| {
            let k = y.round();
            if (y - k).abs() < 1e-9 && k >= 0.0 && (k as usize) < names.len() {
                names[n - 1 - k as usize].clone()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_y_mesh()
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(215, 215, 215))
            .y_labels(2 * n + 1)
            .y_label_formatter(&label)
            .x_labels(8)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(PlotError::draw)?;
        for (k, colour, name) in [(0usize, FIRST, l1), (1, TOTAL, l2)] {
            let mut shapes: Vec<(f64, f64, Bar)> = Vec::new();
            for (i, row) in m.rows.iter().enumerate() {
                let y = (n - 1 - i) as f64 + if k == 0 { 0.17 } else { -0.17 };
                shapes.push((y, 0.15, if k == 0 { row.1 } else { row.2 }));
            }
            let bars = shapes
                .iter()
                .filter(|(_, _, b)| b.value.is_finite())
                .map(|&(y, h, b)| {
                    Rectangle::new([(0.0, y - h), (b.value, y + h)], colour.filled())
                });
            chart
                .draw_series(bars)
                .map_err(PlotError::draw)?
                .label(name)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 18, y + 5)], colour.filled())
                });
            let whiskers = shapes.iter().filter_map(|&(y, h, b)| {
                let (a, z) = b.interval.filter(|(a, z)| a.is_finite() && z.is_finite())?;
                let w = 0.6 * h;
                Some(PathElement::new(
                    vec![
                        (a, y - w),
                        (a, y + w),
                        (a, y),
                        (z, y),
                        (z, y - w),
                        (z, y + w),
                    ],
                    BLACK.stroke_width(2),
                ))
            });
            chart.draw_series(whiskers).map_err(PlotError::draw)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(PlotError::draw)?;
        root.present().map_err(PlotError::draw)?;
    }
    Ok(out)
}

/// The report section, when `DIR/sensitivity.parquet` exists.
pub fn section(c: &ReportContext<'_>, h: &mut String) -> Result<(), PlotError> {
    let Some(path) = c.dir.map(|d| d.join(FILE)).filter(|p| p.is_file()) else {
        return Ok(());
    };
    let table = MetricsTable::read_files(std::slice::from_ref(&path))?;
    let all = bars(&table);
    h.push_str(
        "<h2 id=\"sensitivity\">Sensitivity of the metrics to the dispersed parameters</h2>\n",
    );
    let _ = writeln!(
        h,
        "<p class=\"note\">From {} ({} metrics{}): parameters ranked by ST (or μ*), largest first.</p>",
        file_name(&path),
        all.len(),
        if all.len() > MAX_FIGURES {
            format!(", the first {MAX_FIGURES} drawn")
        } else {
            String::new()
        }
    );
    for m in all.iter().take(MAX_FIGURES) {
        let _ = writeln!(h, "<div class=\"fig\">{}</div>", bars_svg(m, 1100)?);
    }
    Ok(())
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

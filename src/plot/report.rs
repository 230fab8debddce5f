//! One self-contained HTML file that summarizes a campaign: the campaign and its status
//! counts, the best and worst runs, a heat map of a metric over two columns, and the CDFs
//! of the similarity metrics, in the order of [`SECTIONS`].
//!
//! The report's size is bounded whatever the number of runs (about 0.3 MB for 10⁵ or 10⁶):
//! dispersed parameters are summarised, and figures are drawn from binned data
//! ([`super::bins`]).
//!
//! The figures are inline SVG, so the file needs no network, no script and no side file:
//! it can be mailed, attached to a CI run or opened years later. Text in the figures uses
//! the viewer's `sans-serif`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::bins::{LISTED_VALUES_MAX, QUANTILES, Summary};
use super::campaign::{Aggregate, HeatMap, cdf_svg, heat_map_svg};
use super::data::{MetricsExt, MetricsTable, read_metrics};
use super::error::PlotError;
use super::units::{short, significant};
use crate::metrics::Channel;

/// What the report shows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportOptions {
    /// Column along the heat map's horizontal axis (default `lambda_t`); any numeric
    /// column, typically an `axis_*` one.
    pub heat_x: String,
    /// Column along the heat map's vertical axis (default `lambda_m`).
    pub heat_y: String,
    /// The metric of the heat map and of the best/worst ranking (default `nrmse_x`).
    pub metric: String,
    /// How runs sharing a heat-map cell are combined (default: the worst).
    pub aggregate: Aggregate,
    /// Rows in each of the best and worst tables (default 10).
    pub top: usize,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            heat_x: "lambda_t".into(),
            heat_y: "lambda_m".into(),
            metric: "nrmse_x".into(),
            aggregate: Aggregate::Max,
            top: 10,
        }
    }
}

/// Reads the campaign under `dir` and writes its report to `out` (default
/// `DIR/report.html`, beside the dataset folders, never inside one); returns the path
/// written. The library side of `dfsim report`.
pub fn write_report(
    dir: &Path,
    out: Option<&Path>,
    options: &ReportOptions,
) -> Result<PathBuf, PlotError> {
    let table = read_metrics(&dir.join("metrics"))?;
    let manifest_path = dir.join("manifest.json");
    // The manifest only adds provenance; a campaign written without one still reports.
    let manifest = std::fs::read_to_string(&manifest_path)
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
    let html = render_in(Some(dir), &table, manifest.as_ref(), options)?;
    let out = out.map_or_else(|| dir.join("report.html"), Path::to_path_buf);
    std::fs::write(&out, html).map_err(|source| PlotError::Io {
        action: "write",
        path: out.clone(),
        source,
    })?;
    Ok(out)
}

fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em auto;max-width:1200px;color:#222;padding:0 1em}\
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:.5em 0}th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right}\
th{background:#f3f3f3}td.l,th.l{text-align:left}.fig svg{max-width:100%;height:auto}\
.note{color:#666;font-size:.9em}.wide{overflow-x:auto}.wide table{font-size:.85em}\
.hist{display:inline-flex;align-items:flex-end;height:24px;gap:1px;vertical-align:middle;margin-left:.5em}\
.hist i{display:block;width:5px;background:#3b518b}";

/// What every section of the report reads.
#[derive(Debug, Clone, Copy)]
pub struct ReportContext<'a> {
    /// The metrics, one row per run.
    pub table: &'a MetricsTable,
    /// The campaign's `manifest.json`, when any.
    pub manifest: Option<&'a serde_json::Value>,
    /// What the report shows.
    pub options: &'a ReportOptions,
    /// The results folder, when the report is of one: where side files such as
    /// `sensitivity.parquet` are looked for.
    pub dir: Option<&'a Path>,
}

/// Writes one section, its `<h2 id=…>` heading included, into the document.
pub type SectionFn = fn(&ReportContext<'_>, &mut String) -> Result<(), PlotError>;

/// The report's sections in page order: a new section is one function and one line here.
/// Each writes a bounded amount of HTML, whatever the number of runs.
pub const SECTIONS: &[(&str, SectionFn)] = &[
    ("campaign", section_campaign),
    ("status", section_status),
    ("ranking", section_ranking),
    ("heatmap", section_heat_map),
    ("distributions", section_distributions),
    ("sensitivity", super::sensitivity::section),
];

/// The report as an HTML document; `manifest` is the campaign's `manifest.json`, when any.
pub fn render(
    table: &MetricsTable,
    manifest: Option<&serde_json::Value>,
    options: &ReportOptions,
) -> Result<String, PlotError> {
    render_in(None, table, manifest, options)
}

/// [`render`] of the results folder `dir`, whose side files some sections read.
pub fn render_in(
    dir: Option<&Path>,
    table: &MetricsTable,
    manifest: Option<&serde_json::Value>,
    options: &ReportOptions,
) -> Result<String, PlotError> {
    let campaign = table
        .key_value("campaign_name")
        .map(str::to_string)
        .or_else(|| {
            table
                .text("campaign")
                .and_then(|c| c.first().cloned().flatten())
        })
        .unwrap_or_else(|| "campaign".into());
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>dfsim report: {c}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n\
         <h1>Campaign <em>{c}</em></h1>\n",
        c = escape(&campaign)
    );
    let context = ReportContext {
        table,
        manifest,
        options,
        dir,
    };
    for (_, section) in SECTIONS {
        section(&context, &mut h)?;
    }
    let _ = writeln!(
        h,
        "<p class=\"note\">Written by dfsim {} from the metrics dataset.</p>\n</body>\n</html>",
        escape(env!("CARGO_PKG_VERSION"))
    );
    Ok(h)
}

fn section_heat_map(c: &ReportContext<'_>, h: &mut String) -> Result<(), PlotError> {
    let options = c.options;
    h.push_str("<h2 id=\"heatmap\">Heat map</h2>\n");
    let map = HeatMap::compute(
        c.table,
        &options.heat_x,
        &options.heat_y,
        &options.metric,
        options.aggregate,
    )?;
    let (nx, ny) = (map.x_axis.len() as u32, map.y_axis.len() as u32);
    let size = (
        (300 + 110 * nx).clamp(820, 1150),
        (220 + 70 * ny).clamp(480, 900),
    );
    let _ = writeln!(
        h,
        "<p class=\"note\">{} of the ok runs per cell of {} × {}; grey cells hold no ok run.</p>",
        escape(&options.metric),
        escape(&options.heat_x),
        escape(&options.heat_y)
    );
    let _ = writeln!(h, "<div class=\"fig\">{}</div>", heat_map_svg(&map, size)?);
    Ok(())
}

fn section_distributions(c: &ReportContext<'_>, h: &mut String) -> Result<(), PlotError> {
    h.push_str("<h2 id=\"distributions\">Distributions over the runs</h2>\n");
    for column in crate::dataset::metrics::distributions() {
        let metrics: Vec<String> = Channel::ALL
            .iter()
            .map(|&ch| column.name_for(ch))
            .filter(|m| c.table.column(m).is_some())
            .collect();
        if metrics.is_empty() {
            continue;
        }
        let what = column.report.unwrap_or(column.name);
        let title = format!("CDF of the {what} per channel ({})", column.pattern());
        let _ = writeln!(
            h,
            "<div class=\"fig\">{}</div>",
            cdf_svg(c.table, &metrics, &title, (1100, 480))?
        );
    }
    Ok(())
}

/// One axis of the campaign table: its values when few, its words with their counts, or
/// a summary (range, quantiles, histogram) of a dispersed parameter.
fn axis_cell(table: &MetricsTable, axis: &str) -> String {
    if let Some(words) = table.text(axis) {
        let mut counts: Vec<(&str, usize)> = Vec::new();
        for w in words.iter().flatten() {
            match counts.iter_mut().find(|(k, _)| *k == w.as_str()) {
                Some((_, n)) => *n += 1,
                None => counts.push((w.as_str(), 1)),
            }
        }
        counts.sort();
        let list: Vec<String> = (counts.iter())
            .map(|(w, n)| format!("{} ({n} runs)", escape(w)))
            .collect();
        return format!("{} words: {}", counts.len(), list.join(", "));
    }
    let values = table.numeric(axis).unwrap_or_default();
    let Some(s) = Summary::of(&values) else {
        return "no finite value".into();
    };
    if s.distinct <= LISTED_VALUES_MAX {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        let list: Vec<String> = v.iter().map(|&x| short(x, 6)).collect();
        return format!("{} values: {}", v.len(), list.join(", "));
    }
    let quantiles: Vec<String> = (QUANTILES.iter().zip(s.quantiles))
        .map(|(p, q)| format!("q{:02} {}", (p * 100.0).round(), significant(q, 4)))
        .collect();
    format!(
        "{} distinct values in [{}, {}]; {} {}",
        s.distinct,
        significant(s.min, 4),
        significant(s.max, 4),
        quantiles.join(", "),
        histogram_html(&s.histogram)
    )
}

/// A histogram as a row of CSS bars (no figure: the page's `<svg>` count stays that of
/// its plots), the tallest 24 px high.
fn histogram_html(counts: &[usize]) -> String {
    let top = counts.iter().copied().max().unwrap_or(0).max(1);
    let bars: String = (counts.iter())
        .map(|&n| {
            format!(
                "<i style=\"height:{}px\" title=\"{n}\"></i>",
                1 + 23 * n / top
            )
        })
        .collect();
    format!(
        "<span class=\"hist\" title=\"histogram, {} equal bars\">{bars}</span>",
        counts.len()
    )
}

fn section_campaign(c: &ReportContext<'_>, h: &mut String) -> Result<(), PlotError> {
    let table = c.table;
    h.push_str("<h2 id=\"campaign\">Campaign</h2>\n<table>\n");
    let mut row = |k: &str, v: &str| {
        let _ = writeln!(
            h,
            "<tr><th class=\"l\">{}</th><td class=\"l\">{}</td></tr>",
            escape(k),
            v
        );
    };
    row("runs", &table.rows().to_string());
    // ARROW:schema is the writer's serialized schema, not provenance.
    for (k, v) in table
        .key_value
        .iter()
        .filter(|(k, _)| !k.starts_with("ARROW:"))
    {
        row(k, &escape(v));
    }
    if let Some(m) = c.manifest
        && let Some(f) = m.get("campaign_file").and_then(|v| v.as_str())
    {
        row("campaign_file", &escape(f));
    }
    for axis in table.axis_columns() {
        row(&axis, &axis_cell(table, &axis));
    }
    h.push_str("</table>\n");
    Ok(())
}

fn section_status(c: &ReportContext<'_>, h: &mut String) -> Result<(), PlotError> {
    let table = c.table;
    h.push_str("<h2 id=\"status\">Runs per status</h2>\n<table>\n<tr><th class=\"l\">status</th><th>runs</th></tr>\n");
    let mut counts: Vec<(String, usize)> = Vec::new();
    for s in table.text("status").unwrap_or(&[]) {
        let s = s.clone().unwrap_or_else(|| "null".into());
        match counts.iter_mut().find(|(k, _)| *k == s) {
            Some((_, n)) => *n += 1,
            None => counts.push((s, 1)),
        }
    }
    counts.sort();
    for (s, n) in counts {
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td>{n}</td></tr>",
            escape(&s)
        );
    }
    h.push_str("</table>\n");
    Ok(())
}

/// A table cell of column `name` at `row`: the word of a word column, the value with
/// as written (or six significant digits) for an axis, three for a metric.
fn cell_text(table: &MetricsTable, name: &str, row: usize) -> String {
    if let Some(words) = table.text(name) {
        return words[row].clone().unwrap_or_default();
    }
    let v = table.value(name, row);
    if name.starts_with("axis_") {
        short(v, 6)
    } else {
        significant(v, 3)
    }
}

fn section_ranking(c: &ReportContext<'_>, h: &mut String) -> Result<(), PlotError> {
    let (table, options) = (c.table, c.options);
    let metric = table.numeric(&options.metric)?;
    let ids = table.run_ids();
    let axes = table.axis_columns();
    let channels: Vec<String> = Channel::ALL
        .iter()
        .map(|c| format!("nrmse_{}", c.name()))
        .filter(|m| table.column(m).is_some() && *m != options.metric)
        .collect();
    let mut ok: Vec<usize> = (0..table.rows())
        .filter(|&r| table.is_ok(r) && metric[r].is_finite())
        .collect();
    ok.sort_by(|&a, &b| metric[a].total_cmp(&metric[b]).then(ids[a].cmp(&ids[b])));
    let mut cols: Vec<String> = vec!["run_id".into()];
    cols.extend(axes.iter().cloned());
    cols.push(options.metric.clone());
    cols.extend(channels.iter().cloned());
    let table_of = |h: &mut String, title: &str, rows: &[usize]| {
        let _ = writeln!(
            h,
            "<h3>{}</h3>\n<div class=\"wide\"><table>\n<tr>",
            escape(title)
        );
        for c in &cols {
            let _ = write!(h, "<th>{}</th>", escape(c));
        }
        h.push_str("</tr>\n");
        for &r in rows {
            h.push_str("<tr>");
            let _ = write!(h, "<td>{}</td>", ids[r]);
            for c in cols.iter().skip(1) {
                let _ = write!(h, "<td>{}</td>", escape(&cell_text(table, c, r)));
            }
            h.push_str("</tr>\n");
        }
        h.push_str("</table></div>\n");
    };
    let _ = writeln!(
        h,
        "<h2 id=\"ranking\">Best and worst runs by {}</h2>",
        escape(&options.metric)
    );
    if ok.is_empty() {
        h.push_str("<p>No run with status ok and a finite value.</p>\n");
    } else {
        let n = options.top.min(ok.len());
        table_of(h, &format!("Best {n} (smallest)"), &ok[..n]);
        let worst: Vec<usize> = ok.iter().rev().take(n).copied().collect();
        table_of(h, &format!("Worst {n} (largest)"), &worst);
    }
    let failed: Vec<usize> = (0..table.rows()).filter(|&r| !table.is_ok(r)).collect();
    if !failed.is_empty() {
        let _ = writeln!(
            h,
            "<h3>Runs that did not finish ok ({}, first {} shown)</h3>\n<table>\n\
             <tr><th>run_id</th><th class=\"l\">status</th><th class=\"l\">message</th></tr>",
            failed.len(),
            options.top.min(failed.len())
        );
        let status = table.text("status").unwrap_or(&[]);
        let message = table.text("message");
        for &r in failed.iter().take(options.top) {
            let s = status.get(r).cloned().flatten().unwrap_or_default();
            let m = message
                .and_then(|m| m.get(r).cloned().flatten())
                .unwrap_or_default();
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
                ids[r],
                escape(&s),
                escape(&m)
            );
        }
        h.push_str("</table>\n");
    }
    Ok(())
}

//! The planned run table, without running anything: `run_id` and one column per axis,
//! streamed row by row so that a 10⁶-run plan is never held in memory.
//!
//! The columns carry the metrics table's names and types (`axis_*`), so a plan can be
//! joined with the metrics a run later writes.

use super::montecarlo::{Design, Sequence};
use super::{Axis, Campaign, Value, Values};
use crate::output::{
    Cell, ColumnKind, ColumnSpec, OutputError, PartOptions, PartSummary, PartWriter, TableLayout,
};
use std::io::Write;
use std::path::Path;

/// The plan's layout: `run_id`, then one `axis_*` column per [`Campaign::axes`].
pub fn layout(c: &Campaign) -> TableLayout {
    let mut cols = vec![ColumnSpec::new(
        "run_id",
        ColumnKind::U64,
        "Stable run id (grids concatenated, Monte Carlo sample innermost).",
    )];
    for a in c.axes() {
        cols.push(ColumnSpec::new(
            a.column(),
            if a.is_word() {
                ColumnKind::Utf8Dict
            } else {
                ColumnKind::F64
            },
            format!(
                "{} of '{}' on this run.",
                if a.is_drawn() { "Drawn value" } else { "Value" },
                a.param
            ),
        ));
    }
    TableLayout::new(cols).expect("axis columns are unique: axis paths are")
}

/// Writes the plan as one Parquet part, `dir/part-00000.parquet` (a dataset folder, like
/// `metrics/`), through the output layer: zstd, bounded row groups, staged then renamed.
pub fn write_parquet(c: &Campaign, dir: &Path) -> Result<PartSummary, OutputError> {
    let layout = layout(c);
    let options = PartOptions {
        key_value: vec![
            ("dfsim_version".into(), env!("CARGO_PKG_VERSION").into()),
            ("campaign_name".into(), c.name.clone()),
            ("campaign_hash".into(), c.source_hash.clone()),
            ("campaign_seed".into(), c.seed.to_string()),
        ],
        ..PartOptions::default()
    };
    let mut part = PartWriter::create(dir, 0, &layout, &options)?;
    for id in 0..c.len() {
        let run = c.run(id);
        let mut row: Vec<Cell<'_>> = Vec::with_capacity(layout.len());
        row.push(Cell::U64(id));
        row.extend(run.values.iter().map(|v| match v {
            Value::Num(x) => Cell::F64(*x),
            Value::Word(w) => Cell::Str(w),
        }));
        part.push_row(&row)?;
    }
    part.finish()
}

/// Writes the plan as CSV: a header of column names, then one line per run.
pub fn write_csv(c: &Campaign, out: &mut dyn Write) -> std::io::Result<()> {
    let header: Vec<String> = std::iter::once("run_id".to_string())
        .chain(c.axes().iter().map(Axis::column))
        .collect();
    writeln!(out, "{}", header.join(","))?;
    let mut line = String::new();
    for id in 0..c.len() {
        line.clear();
        line.push_str(&id.to_string());
        for v in c.run(id).values {
            line.push(',');
            match v {
                // Shortest representation that reads back to the same f64.
                Value::Num(x) => line.push_str(&format!("{x:?}")),
                Value::Word(w) if w.contains([',', '"', '\n']) => {
                    line.push_str(&format!("\"{}\"", w.replace('"', "\"\"")));
                }
                Value::Word(w) => line.push_str(&w),
            }
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// A campaign's plan as `plan --format json` prints it: its size, grids and axes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct PlanReport {
    /// Campaign name.
    pub campaign: String,
    /// SHA-256 of the campaign text and its overrides, hex.
    pub campaign_hash: String,
    /// Runs in the campaign.
    pub runs: u64,
    /// Runs per grid point (1 without `[montecarlo]`; a sensitivity design's rows or
    /// trajectories times their runs).
    pub samples: u64,
    /// The grids, in file order.
    pub grids: Vec<PlanGrid>,
    /// The columns of the run table (`axis_*`), grid axes then drawn parameters.
    pub axes: Vec<PlanAxis>,
}

/// One grid of a [`PlanReport`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct PlanGrid {
    /// `product` or `zip`.
    pub mode: String,
    /// Points of the grid.
    pub points: u64,
    /// Its run_ids: `first_run .. first_run + points × samples`.
    pub first_run: u64,
    /// Its axes' parameter paths, in order.
    pub axes: Vec<String>,
}

/// One column of a [`PlanReport`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct PlanAxis {
    /// The parameter path.
    pub param: String,
    /// The metrics column, `axis_*`.
    pub column: String,
    /// Values the column takes over the grids; null for a drawn parameter.
    pub values: Option<u64>,
    /// True for a Monte Carlo parameter, drawn per run.
    pub drawn: bool,
}

/// The plan of `c` as data.
pub fn report(c: &Campaign) -> PlanReport {
    PlanReport {
        campaign: c.name.clone(),
        campaign_hash: c.source_hash.clone(),
        runs: c.len(),
        samples: c.samples(),
        grids: (c.grids().iter())
            .map(|g| PlanGrid {
                mode: match g.mode {
                    super::GridMode::Product => "product",
                    super::GridMode::Zip => "zip",
                }
                .to_string(),
                points: g.points,
                first_run: g.first_run,
                axes: g.axes.iter().map(|&p| c.axes()[p].param.clone()).collect(),
            })
            .collect(),
        axes: (c.axes().iter())
            .map(|a| PlanAxis {
                param: a.param.clone(),
                column: a.column(),
                values: (!a.is_drawn()).then(|| a.values.len()),
                drawn: a.is_drawn(),
            })
            .collect(),
    }
}

/// A human-readable summary: the run count, each grid and its axes, the draws and the
/// derived parameters. Long axes show their first and last values only.
pub fn summary(c: &Campaign) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let list = |v: &Values| -> String {
        let n = v.len();
        let shown: Vec<String> = if n > 8 {
            let mut head: Vec<String> = (0..3).map(|i| v.get(i).to_string()).collect();
            head.push("…".into());
            head.extend((n - 2..n).map(|i| v.get(i).to_string()));
            head
        } else {
            v.iter().map(|x| x.to_string()).collect()
        };
        shown.join(", ")
    };
    let _ = writeln!(s, "campaign {}: {} runs", c.name, c.len());
    let many = c.grids().len() > 1;
    for (g, grid) in c.grids().iter().enumerate() {
        let indent = if many {
            let _ = writeln!(
                s,
                "  grid {g} ({}, {} points × {} samples): runs {}..{}",
                match grid.mode {
                    super::GridMode::Product => "product",
                    super::GridMode::Zip => "zip",
                },
                grid.points,
                c.samples(),
                grid.first_run,
                grid.first_run + grid.points * c.samples()
            );
            "    "
        } else {
            "  "
        };
        for (&pos, values) in grid.axes.iter().zip(&grid.values) {
            let _ = writeln!(
                s,
                "{indent}{} ({} values): {}",
                c.axes()[pos].param,
                values.len(),
                list(values)
            );
        }
    }
    if let Some(m) = c.montecarlo() {
        let _ = writeln!(
            s,
            "  montecarlo: {}{}",
            match m.design {
                Design::Plain => format!("{} samples per point", m.samples),
                Design::Saltelli => format!(
                    "Saltelli design, {} rows × {} = {} runs per point",
                    m.samples,
                    m.params.len() + 2,
                    m.runs_per_point()
                ),
                Design::Morris => format!(
                    "Morris design, {} trajectories × {} = {} runs per point, {} levels",
                    m.samples,
                    m.params.len() + 1,
                    m.runs_per_point(),
                    m.levels
                ),
            },
            match (m.design, m.sequence) {
                (Design::Morris, _) | (_, Sequence::Random) => "",
                (_, Sequence::Lhs) => ", Latin hypercube",
                (_, Sequence::Sobol) => ", scrambled Sobol'",
                (_, Sequence::Halton) => ", scrambled Halton",
            }
        );
        for d in &m.params {
            let _ = writeln!(s, "    {} ~ {:?}", d.param, d.dist);
        }
    }
    for d in c.derived() {
        let src = match &d.source {
            super::DerivedSource::Param(p) => p.clone(),
            super::DerivedSource::Law => "its scaling-law value".into(),
        };
        let _ = writeln!(s, "  derived: {} = {} × {src}", d.param, d.times);
    }
    s
}

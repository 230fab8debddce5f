//! The tolerance table a lab hands to its workshop: `tolerances.md` (also printed),
//! `tolerances.csv` and `tolerances.parquet`, one row per design and parameter, columns
//! declared once in [`layout`] (documented in `schemas/tolerances.md`, drift-tested).

use super::solve::{Plan, Row};
use crate::output::{
    Cell, ColumnKind, ColumnSpec, OutputError, PartOptions, PartWriter, TableLayout,
};
use std::fmt::Write as _;
use std::path::Path;

/// The table's columns, in file order.
pub fn layout() -> TableLayout {
    use ColumnKind::{Bool, F64, U64, Utf8};
    let c = |name: &str, kind, doc: &str| ColumnSpec::new(name, kind, doc);
    let yields = |name: &str, what: &str| {
        [
            c(
                name,
                F64,
                &format!("Fraction of the joint Monte Carlo samples meeting the budget at {what}."),
            ),
            c(
                &format!("{name}_low"),
                F64,
                &format!("Lower end of the 95% Wilson interval of `{name}`."),
            ),
            c(
                &format!("{name}_high"),
                F64,
                &format!("Upper end of the 95% Wilson interval of `{name}`."),
            ),
        ]
    };
    let mut cols = vec![
        c(
            "design",
            Utf8,
            "The nominal design: the run's grid axis values (`scaling.lambda_t=0.1`), or `nominal` for a one-run campaign.",
        ),
        c(
            "parameter",
            Utf8,
            "The built parameter's path (`testbed.stiffness_error_ppm_1`).",
        ),
        c(
            "unit",
            Utf8,
            "Its unit, as the parameter registry gives it.",
        ),
        c("nominal", F64, "Its value in the design (unit of `unit`)."),
        c(
            "tolerance",
            F64,
            "± tolerance, one parameter at a time: the largest deviation seen to keep every budget column within its limit at both nominal + δ and nominal − δ (unit of `unit`); the first crossing when the response is non-monotone.",
        ),
        c(
            "failed_at",
            F64,
            "The smallest deviation seen to break the budget; NaN when none did within 10¹² of the start (unbounded).",
        ),
        c(
            "binding_metric",
            Utf8,
            "The budget column that breaks first at `failed_at` (largest relative excess), `out of range (the run cannot be set up)` when the deviation leaves the parameter's range, `status S` for a run that ended S (e.g. diverged), empty when unbounded.",
        ),
        c(
            "monotone",
            Bool,
            "False when a check found the pass/fail response non-monotone in δ.",
        ),
        c(
            "one_sided",
            Bool,
            "True when the nominal sits on the edge of the parameter's range (a delay of 0): only nominal + δ is probed and drawn.",
        ),
        c(
            "probes",
            U64,
            "Distinct deviations probed (each one or two paired runs).",
        ),
        c(
            "joint_tolerance",
            F64,
            "The tolerance in the joint allocation: shrunk to `--yield` (root-sum-square, weighted by sensitivity), else equal to `tolerance`; NaN for a parameter left out of the joint draw (unbounded or zero tolerance).",
        ),
    ];
    cols.extend(yields(
        "yield_found",
        "the one-at-a-time tolerances, all drawn at once",
    ));
    cols.extend(yields("yield", "the joint tolerances"));
    cols.push(c(
        "samples",
        U64,
        "Joint Monte Carlo samples per yield estimate (Owen-scrambled Sobol' points).",
    ));
    let unitless = ["tolerance", "nominal", "failed_at", "joint_tolerance"];
    let cols = cols
        .into_iter()
        .map(|c| {
            if c.name.starts_with("yield") {
                c.unit("1")
            } else if unitless.contains(&c.name.as_str()) {
                c.unit("of `unit`")
            } else {
                c
            }
        })
        .collect();
    TableLayout::new(cols).expect("the tolerance columns are unique")
}

/// `schemas/tolerances.md`: the columns of [`layout`], for people.
pub fn schema_markdown() -> String {
    let mut text = String::from(
        "# Table `tolerances`\n\n`DIR/tolerances.parquet`, written by `dfsim tolerance`: one \
         row per design and parameter, designs in run order, parameters in the order of \
         `--param`. `DIR/tolerances.csv` has the same columns (numbers in full precision, \
         NaN as `NaN`).\n\n| column | Arrow type | unit | description |\n|---|---|---|---|\n",
    );
    for c in layout().columns() {
        let _ = writeln!(
            text,
            "| `{}` | {} | {} | {} |",
            c.name,
            c.kind.arrow_type(),
            c.unit.as_deref().unwrap_or("–"),
            c.doc.replace('|', "\\|")
        );
    }
    text
}

fn cells(r: &Row) -> Vec<Cell<'_>> {
    let mut v = vec![
        Cell::Str(&r.design),
        Cell::Str(&r.parameter),
        Cell::Str(&r.unit),
        Cell::F64(r.nominal),
        Cell::F64(r.tolerance),
        Cell::F64(r.failed_at),
        Cell::Str(&r.binding),
        Cell::Bool(r.monotone),
        Cell::Bool(r.one_sided),
        Cell::U64(r.probes),
        Cell::F64(r.joint_tolerance),
    ];
    v.extend(
        r.yield_found
            .iter()
            .chain(&r.yield_joint)
            .map(|&y| Cell::F64(y)),
    );
    v.push(Cell::U64(r.samples));
    v
}

/// The rows as CSV: a header of column names, then one line per row.
pub fn csv(rows: &[Row]) -> String {
    let layout = layout();
    let names: Vec<&str> = layout.columns().iter().map(|c| c.name.as_str()).collect();
    let mut text = names.join(",") + "\n";
    for r in rows {
        let fields: Vec<String> = cells(r)
            .iter()
            .map(|c| match c {
                Cell::Str(s) if s.contains([',', '"']) => format!("\"{}\"", s.replace('"', "\"\"")),
                Cell::Str(s) => s.to_string(),
                Cell::F64(x) => x.to_string(),
                Cell::U64(n) => n.to_string(),
                Cell::Bool(b) => b.to_string(),
                Cell::Null => String::new(),
            })
            .collect();
        text += &(fields.join(",") + "\n");
    }
    text
}

/// `x` to 4 significant digits, plainly between 10⁻³ and 10⁵; `—` for NaN.
pub fn sig(x: f64) -> String {
    if x.is_nan() {
        return "—".into();
    }
    if x == 0.0 || x.is_infinite() {
        return x.to_string();
    }
    let e = x.abs().log10().floor();
    if (-3.0..5.0).contains(&e) {
        format!("{:.*}", (3.0 - e).max(0.0) as usize, x)
    } else {
        format!("{x:.3e}")
    }
}

/// The Markdown report: what was asked, then one table per design with its yields.
pub fn markdown(plan: &Plan, campaign: &str, rows: &[Row]) -> String {
    let r = plan.request();
    let budgets: Vec<String> = r.budgets.iter().map(ToString::to_string).collect();
    let columns: Vec<&str> = plan.limits().iter().map(|l| l.column.as_str()).collect();
    let spread = match r.spread {
        super::joint::Spread::Uniform => "uniform within ± tolerance".to_string(),
        super::joint::Spread::Normal { k_sigma } => format!("normal, tolerance = {k_sigma}σ"),
    };
    let mut t = format!(
        "# Tolerances: {campaign}\n\nBudget {} (columns {}); each tolerance to {}% relative. \
         Joint Monte Carlo: {} Sobol' samples per design, {spread}",
        budgets.join(", "),
        columns.join(", "),
        r.precision * 100.0,
        r.samples
    );
    match r.target_yield {
        Some(p) => {
            let _ = writeln!(
                t,
                "; tolerances shrunk until the yield's 95% Wilson lower bound reaches {p}."
            );
        }
        None => t.push_str(".\n"),
    }
    let mut designs: Vec<&str> = rows.iter().map(|r| r.design.as_str()).collect();
    designs.dedup();
    for d in designs {
        let rows: Vec<&Row> = rows.iter().filter(|r| r.design == d).collect();
        let _ = write!(
            t,
            "\n## {d}\n\n| parameter | unit | nominal | ± tolerance | binding metric | monotone | joint ± tolerance |\n|---|---|---|---|---|---|---|\n"
        );
        for r in &rows {
            let tol = match (r.failed_at.is_nan(), r.one_sided) {
                (true, _) => format!("≥ {} (unbounded)", sig(r.tolerance)),
                (false, true) => format!("+{} (one-sided)", sig(r.tolerance)),
                (false, false) => sig(r.tolerance),
            };
            let monotone = if r.monotone {
                "yes"
            } else {
                "no: first crossing"
            };
            let _ = writeln!(
                t,
                "| {} | {} | {} | {tol} | {} | {monotone} | {} |",
                r.parameter,
                r.unit,
                sig(r.nominal),
                if r.binding.is_empty() {
                    "—"
                } else {
                    &r.binding
                },
                sig(r.joint_tolerance)
            );
        }
        let [y, lo, hi] = rows[0].yield_found;
        let _ = write!(
            t,
            "\nYield with every parameter drawn within its tolerance: {} [{}, {}]",
            sig(y),
            sig(lo),
            sig(hi)
        );
        if r.target_yield.is_some() {
            let [y, lo, hi] = rows[0].yield_joint;
            let _ = write!(
                t,
                "; at the joint tolerances: {} [{}, {}]",
                sig(y),
                sig(lo),
                sig(hi)
            );
        }
        t.push_str(" (95% Wilson).\n");
    }
    t
}

/// Writes `tolerances.parquet` into `dir`: as the one part of a hidden dataset folder in
/// `dir` (staged, synced, renamed: the output layer's guarantees), then renamed over any
/// older table.
pub fn write_parquet(
    dir: &Path,
    rows: &[Row],
    key_value: Vec<(String, String)>,
) -> Result<(), OutputError> {
    let layout = layout();
    let options = PartOptions {
        key_value,
        ..PartOptions::default()
    };
    let dataset = dir.join(".tolerances");
    // A part left by a solve killed between its two renames.
    let _ = std::fs::remove_dir_all(&dataset);
    let mut part = PartWriter::create(&dataset, 0, &layout, &options)?;
    for r in rows {
        part.push_row(&cells(r))?;
    }
    let written = part.finish()?;
    let path = dir.join("tolerances.parquet");
    std::fs::rename(&written.path, &path)
        .map_err(|e| OutputError::io("rename into place", &path, e))?;
    // The folders are empty now; remove_dir leaves one that is not.
    let _ = std::fs::remove_dir(&dataset);
    if let Ok(staging) = crate::output::staging_dir(&dataset) {
        let _ = std::fs::remove_dir(&staging);
        staging.parent().map(std::fs::remove_dir);
    }
    Ok(())
}

/// Writes `tolerances.md`, `.csv` (each written beside, then renamed) and `.parquet`
/// into `dir`.
pub fn write_all(
    dir: &Path,
    plan: &Plan,
    campaign: &crate::campaign::Campaign,
    rows: &[Row],
) -> Result<(), OutputError> {
    for (name, text) in [
        ("tolerances.md", markdown(plan, &campaign.name, rows)),
        ("tolerances.csv", csv(rows)),
    ] {
        let path = dir.join(name);
        let staged = dir.join(format!(".{name}.tmp"));
        std::fs::write(&staged, text)
            .and_then(|()| std::fs::rename(&staged, &path))
            .map_err(|e| OutputError::io("write", &path, e))?;
    }
    write_parquet(dir, rows, crate::engine::provenance(campaign))
}

//! The plain-text report of a [`Comparison`]: worst offenders, missing and extra runs,
//! status changes, and one summary line.

use std::fmt::Write;

use super::compare::{ColumnOutcome, Comparison};

/// Most ids listed on one line before the rest are counted.
const MAX_IDS: usize = 20;

fn ids(v: &[u64]) -> String {
    let mut s: Vec<String> = v.iter().take(MAX_IDS).map(u64::to_string).collect();
    if v.len() > MAX_IDS {
        s.push(format!("… ({} more)", v.len() - MAX_IDS));
    }
    s.join(", ")
}

/// Renders `c` with at most `top` offender rows; the last line starts `PASS` or `FAIL`.
pub fn render(c: &Comparison, top: usize) -> String {
    let mut o = String::new();
    let ignored = c
        .columns
        .iter()
        .filter(|k| k.tolerance == super::Tolerance::Ignore)
        .count();
    let _ = writeln!(
        o,
        "compare: {} golden runs, {} matched, {} missing, {} extra; {} columns ({} ignored)",
        c.golden_runs,
        c.matched_runs,
        c.missing_runs.len(),
        c.extra_runs.len(),
        c.columns.len(),
        ignored
    );
    if !c.offenders.is_empty() {
        offenders(&mut o, c, top);
    }
    let failing: Vec<&ColumnOutcome> = c.columns.iter().filter(|k| k.failed()).collect();
    lists(&mut o, c, &failing);
    verdict(&mut o, c, &failing);
    o
}

/// The table of the worst `top` offenders.
fn offenders(o: &mut String, c: &Comparison, top: usize) {
    let shown = &c.offenders[..c.offenders.len().min(top)];
    let _ = writeln!(
        o,
        "\nworst offenders ({} of {}):",
        shown.len(),
        c.offenders.len()
    );
    let header = [
        "run_id",
        "parameters",
        "column",
        "golden",
        "new",
        "|diff|",
        "allowed",
        "excess",
    ];
    let rows: Vec<[String; 8]> = shown
        .iter()
        .map(|f| {
            [
                f.run_id.to_string(),
                f.params.clone(),
                f.column.clone(),
                f.golden.to_string(),
                f.new.to_string(),
                format!("{:.3e}", f.diff),
                format!("{:.3e}", f.allowed),
                if f.excess.is_finite() {
                    format!("{:.3e}×", f.excess)
                } else {
                    "∞".into()
                },
            ]
        })
        .collect();
    let mut width = header.map(|h| h.chars().count());
    for r in &rows {
        for (w, cell) in width.iter_mut().zip(r) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let line = |cells: &[String]| {
        let mut l = String::from(" ");
        for (w, cell) in width.iter().zip(cells) {
            let pad = w - cell.chars().count();
            let _ = write!(l, " {cell}{}", " ".repeat(pad));
        }
        l.trim_end().to_string()
    };
    let _ = writeln!(o, "{}", line(&header.map(String::from)));
    for r in &rows {
        let _ = writeln!(o, "{}", line(r));
    }
}

/// Columns that could not be compared, missing and extra runs, status changes and extra
/// columns, each a paragraph when not empty.
fn lists(o: &mut String, c: &Comparison, failing: &[&ColumnOutcome]) {
    for k in failing.iter().filter(|k| k.problem.is_some()) {
        let _ = writeln!(
            o,
            "\ncolumn {}: {}",
            k.name,
            k.problem.as_deref().unwrap_or("")
        );
    }
    if !c.missing_runs.is_empty() {
        let _ = writeln!(
            o,
            "\nmissing run_ids ({}): {}",
            c.missing_runs.len(),
            ids(&c.missing_runs)
        );
    }
    if !c.extra_runs.is_empty() {
        let _ = writeln!(
            o,
            "\nextra run_ids, not in the golden data ({}): {}",
            c.extra_runs.len(),
            ids(&c.extra_runs)
        );
    }
    if !c.status_changes.is_empty() {
        let _ = writeln!(o, "\nstatus changes ({}):", c.status_changes.len());
        for s in &c.status_changes {
            let _ = write!(
                o,
                "  run_id {} ({}): {} -> {}",
                s.run_id, s.params, s.golden, s.new
            );
            match &s.message {
                Some(m) => {
                    let _ = writeln!(o, ": {m}");
                }
                None => o.push('\n'),
            }
        }
    }
    if !c.extra_columns.is_empty() {
        let _ = writeln!(
            o,
            "\nextra columns, not in the golden data: {}",
            c.extra_columns.join(", ")
        );
    }
}

/// The last line: `PASS` with the values compared, or `FAIL` with every reason.
fn verdict(o: &mut String, c: &Comparison, failing: &[&ColumnOutcome]) {
    let mut why = Vec::new();
    if !c.offenders.is_empty() {
        let cols = failing.iter().filter(|k| k.failures > 0).count();
        why.push(format!(
            "{} values out of tolerance in {cols} columns ({})",
            c.offenders.len(),
            failing
                .iter()
                .filter(|k| k.failures > 0)
                .map(|k| k.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let broken = failing.iter().filter(|k| k.problem.is_some()).count();
    if broken > 0 {
        why.push(format!("{broken} columns not comparable"));
    }
    if !c.missing_runs.is_empty() {
        why.push(format!("{} missing runs", c.missing_runs.len()));
    }
    if !c.status_changes.is_empty() {
        why.push(format!("{} status changes", c.status_changes.len()));
    }
    let compared: usize = c.columns.iter().map(|k| k.compared).sum();
    if why.is_empty() {
        let _ = writeln!(
            o,
            "\nPASS: {compared} values in {} runs within tolerance",
            c.matched_runs
        );
    } else {
        let _ = writeln!(o, "\nFAIL: {}", why.join("; "));
    }
}

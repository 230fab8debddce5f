//! JUnit XML for CI systems: one test case per golden column, plus one for the run_ids
//! and one for the statuses, so a CI page lists e.g. `nrmse_x` as the failing test.
//!
//! Layout: `<testsuites>` → one `<testsuite name="dfsim compare">` → `<testcase
//! classname="dfsim.compare.columns" name=COLUMN>` with a `<failure message=... type=...>`
//! whose text lists the worst offenders of that column; ignored columns are `<skipped/>`.

use std::fmt::Write;

use super::compare::{ColumnOutcome, Comparison, Offender};

fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\t' | '\r') => {}
            c => o.push(c),
        }
    }
    o
}

fn offender_line(f: &Offender) -> String {
    format!(
        "run_id {} ({}): golden {} new {} |diff| {:.3e} allowed {:.3e}",
        f.run_id, f.params, f.golden, f.new, f.diff, f.allowed
    )
}

struct Case {
    class: &'static str,
    name: String,
    /// `(type, message, body)` of a failure.
    failure: Option<(&'static str, String, String)>,
    skipped: Option<String>,
}

/// Renders `c` as JUnit XML; each failing column lists at most `top` offenders.
pub fn render(c: &Comparison, suite: &str, top: usize) -> String {
    let mut cases = Vec::from(run_cases(c));
    cases.extend(c.columns.iter().map(|k| column_case(c, k, top)));
    xml(&cases, suite)
}

/// The two cases about runs: every golden run_id present, and no status changed.
fn run_cases(c: &Comparison) -> [Case; 2] {
    let ids = |v: &[u64]| v.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    let present = Case {
        class: "dfsim.compare.runs",
        name: "run_ids present".into(),
        failure: (!c.missing_runs.is_empty()).then(|| {
            (
                "missing_runs",
                format!(
                    "{} golden runs missing from the results",
                    c.missing_runs.len()
                ),
                ids(&c.missing_runs),
            )
        }),
        skipped: None,
    };
    let status = Case {
        class: "dfsim.compare.runs",
        name: "status".into(),
        failure: (!c.status_changes.is_empty()).then(|| {
            let body = c
                .status_changes
                .iter()
                .map(|s| {
                    format!(
                        "run_id {} ({}): {} -> {}{}",
                        s.run_id,
                        s.params,
                        s.golden,
                        s.new,
                        s.message
                            .as_deref()
                            .map(|m| format!(": {m}"))
                            .unwrap_or_default()
                    )
                })
                .collect::<Vec<_>>()
                .join("\n");
            (
                "status_change",
                format!("{} runs changed status", c.status_changes.len()),
                body,
            )
        }),
        skipped: None,
    };
    [present, status]
}

/// The case of one golden column: skipped when ignored, failed with its worst `top`
/// offenders.
fn column_case(c: &Comparison, k: &ColumnOutcome, top: usize) -> Case {
    let skipped = (k.tolerance == super::Tolerance::Ignore)
        .then(|| format!("ignored by rule '{}' ({})", k.rule, k.origin));
    let failure = if let Some(p) = &k.problem {
        Some(("column", format!("column {} {p}", k.name), String::new()))
    } else if k.failures > 0 {
        let worst: Vec<&Offender> = c
            .offenders
            .iter()
            .filter(|f| f.column == k.name)
            .take(top)
            .collect();
        let head = worst.first().map(|f| offender_line(f)).unwrap_or_default();
        let body = worst
            .iter()
            .map(|f| offender_line(f))
            .collect::<Vec<_>>()
            .join("\n");
        Some((
            "tolerance",
            format!(
                "{} of {} values out of tolerance '{}' ({}); worst: {head}",
                k.failures, k.compared, k.rule, k.origin
            ),
            body,
        ))
    } else {
        None
    };
    Case {
        class: "dfsim.compare.columns",
        name: k.name.clone(),
        failure,
        skipped,
    }
}

/// The XML document of `cases`.
fn xml(cases: &[Case], suite: &str) -> String {
    let failures = cases.iter().filter(|c| c.failure.is_some()).count();
    let skipped = cases.iter().filter(|c| c.skipped.is_some()).count();
    let mut o = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        o,
        "<testsuites name=\"dfsim compare\" tests=\"{}\" failures=\"{failures}\" errors=\"0\" skipped=\"{skipped}\">",
        cases.len()
    );
    let _ = writeln!(
        o,
        "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"0\" skipped=\"{skipped}\">",
        esc(suite),
        cases.len()
    );
    for case in cases {
        let open = format!(
            "    <testcase classname=\"{}\" name=\"{}\"",
            case.class,
            esc(&case.name)
        );
        match (&case.failure, &case.skipped) {
            (Some((kind, msg, body)), _) => {
                let _ = writeln!(
                    o,
                    "{open}>\n      <failure type=\"{kind}\" message=\"{}\">{}</failure>\n    </testcase>",
                    esc(msg),
                    esc(body)
                );
            }
            (None, Some(why)) => {
                let _ = writeln!(
                    o,
                    "{open}>\n      <skipped message=\"{}\"/>\n    </testcase>",
                    esc(why)
                );
            }
            (None, None) => {
                let _ = writeln!(o, "{open}/>");
            }
        }
    }
    o.push_str("  </testsuite>\n</testsuites>\n");
    o
}

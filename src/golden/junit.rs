//! JUnit XML for CI systems: one test case per golden column, plus one for the run_ids
//! and one for the statuses, so a CI page lists e.g. `nrmse_x` as the failing test.
//!
//! Layout: `<testsuites>` → one `<testsuite name="dfsim compare">` → `<testcase
//! classname="dfsim.compare.columns" name=COLUMN>` with a `<failure message=... type=...>`
//! whose text lists the worst offenders of that column; ignored columns are `<skipped/>`.

use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};

use super::compare::{ColumnOutcome, Comparison, Offender};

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

/// The XML document of `cases`, serialised by `quick-junit` (which escapes text and
/// attributes and drops the control characters XML 1.0 cannot hold).
fn xml(cases: &[Case], suite: &str) -> String {
    let mut ts = TestSuite::new(suite);
    ts.add_test_cases(cases.iter().map(|case| {
        let status = match (&case.failure, &case.skipped) {
            (Some((kind, msg, body)), _) => {
                let mut st = TestCaseStatus::non_success(NonSuccessKind::Failure);
                st.set_type(*kind).set_message(msg.as_str());
                if !body.is_empty() {
                    st.set_description(body.as_str());
                }
                st
            }
            (None, Some(why)) => {
                let mut st = TestCaseStatus::skipped();
                st.set_message(why.as_str());
                st
            }
            (None, None) => TestCaseStatus::success(),
        };
        let mut tc = TestCase::new(case.name.as_str(), status);
        tc.set_classname(case.class);
        tc
    }));
    let mut report = Report::new("dfsim compare");
    report.add_test_suite(ts);
    // Serialising owned strings into a `Vec` cannot fail: the error type covers I/O only.
    report
        .to_string()
        .expect("JUnit XML of in-memory strings serialises")
}

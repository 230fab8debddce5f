//! Text and JSON renderings of an [`AuditReport`], as strings.

use core::fmt::Write as _;

use super::{AuditReport, Finding};

/// A value to 6 significant digits: enough to read a distortion, short enough for a table.
pub(crate) fn num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let rounded: f64 = format!("{v:.5e}").parse().unwrap_or(v);
    let a = rounded.abs();
    if a != 0.0 && !(1e-4..1e7).contains(&a) {
        format!("{rounded:e}")
    } else {
        format!("{rounded}")
    }
}

/// Terminal columns of a string: combining marks (the dot of `φ̇`) take none.
pub(crate) fn width(s: &str) -> usize {
    s.chars()
        .filter(|c| !('\u{300}'..='\u{36f}').contains(c))
        .count()
}

/// Left-aligned columns separated by two spaces; the last column is not padded.
pub(crate) fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut widths: Vec<usize> = header.iter().map(|h| width(h)).collect();
    for r in rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(width(c));
        }
    }
    let mut out = String::new();
    let head: Vec<String> = header.iter().map(|h| h.to_string()).collect();
    for r in std::iter::once(&head).chain(rows) {
        let mut line = String::new();
        for (i, (c, w)) in r.iter().zip(&widths).enumerate() {
            line.push_str(c);
            if i + 1 < r.len() {
                line.extend(std::iter::repeat_n(' ', w - width(c) + 2));
            }
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

fn runs_cell(f: &Finding) -> String {
    let ids: Vec<String> = f.first_runs.iter().map(|r| r.run_id.to_string()).collect();
    let more = if f.runs > f.first_runs.len() {
        ", …"
    } else {
        ""
    };
    format!("{} probed: {}{more}", f.runs, ids.join(", "))
}

impl AuditReport {
    /// A summary line, a table of findings, and where each finding's first runs sit in the
    /// grid.
    pub fn to_text(&self) -> String {
        let mut out = format!(
            "similarity audit of campaign '{}': {} run{}, {} probed (run 0 and each axis value \
             alone), {} model quantities each, relative tolerance {:e}\n",
            self.campaign,
            self.runs,
            if self.runs == 1 { "" } else { "s" },
            self.probed,
            self.quantities,
            self.tolerance
        );
        if self.is_consistent() {
            out.push_str(
                "consistent: every model value follows the scaling laws of eqs. (39) and (56), \
                 and the factors meet the constraints of the governing equations\n",
            );
        } else {
            let _ = writeln!(
                out,
                "{} distortion{} (the model is not an exact scale model of the prototype):\n",
                self.findings.len(),
                if self.findings.len() == 1 { "" } else { "s" }
            );
            let rows: Vec<Vec<String>> = self
                .findings
                .iter()
                .map(|f| {
                    vec![
                        f.parameter.clone(),
                        f.variable.clone(),
                        num(f.expected),
                        num(f.actual),
                        f.ratio.map_or("-".into(), num),
                        f.breaks.clone(),
                        f.cause.clone(),
                        runs_cell(f),
                    ]
                })
                .collect();
            out.push_str(&table(
                &[
                    "parameter",
                    "variable",
                    "expected",
                    "actual",
                    "ratio",
                    "breaks",
                    "cause",
                    "runs",
                ],
                &rows,
            ));
            out.push('\n');
            let mut seen: Vec<u64> = Vec::new();
            for r in self.findings.iter().flat_map(|f| &f.first_runs) {
                if !seen.contains(&r.run_id) {
                    seen.push(r.run_id);
                    let _ = writeln!(out, "run {}: {}", r.run_id, r.at);
                }
            }
            for f in &self.findings {
                if let Some([lo, hi]) = f.ratio_range
                    && lo != hi
                {
                    let _ = writeln!(
                        out,
                        "{}: ratio ranges from {} to {} over the probed runs",
                        f.parameter,
                        num(lo),
                        num(hi)
                    );
                }
            }
        }
        for s in &self.skipped {
            let _ = writeln!(
                out,
                "run {} ({}) was not audited: {}",
                s.run.run_id, s.run.at, s.error
            );
        }
        out
    }

    /// The whole report as pretty JSON; a ratio with a zero expected value is `null`.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("an audit report always serialises")
    }
}

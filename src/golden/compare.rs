//! Comparing a results table with a golden one: rows matched by `run_id`, every column
//! checked under its [rule](super::tolerance), and the outcome kept as data.
//!
//! Nothing here prints or reads files; [`super::text`] and [`super::junit`] render a
//! [`Comparison`].

use std::collections::HashMap;
use std::fmt;

use super::table::{Column, MetricsTable};
use super::tolerance::{Tolerance, Tolerances};

/// One cell's value, for reports.
#[derive(Debug, Clone, PartialEq)]
pub enum Scalar {
    /// An integer.
    U64(u64),
    /// A float.
    F64(f64),
    /// A string.
    Str(String),
    /// A flag.
    Bool(bool),
    /// A null.
    Null,
}

impl fmt::Display for Scalar {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Scalar::U64(v) => write!(f, "{v}"),
            // Shortest text that reads back to the same bits.
            Scalar::F64(v) => write!(f, "{v:e}"),
            Scalar::Str(v) => f.write_str(v),
            Scalar::Bool(v) => write!(f, "{v}"),
            Scalar::Null => f.write_str("null"),
        }
    }
}

fn scalar(c: &Column, row: usize) -> Scalar {
    match c {
        Column::U64(v) => v[row].map_or(Scalar::Null, Scalar::U64),
        Column::F64(v) => v[row].map_or(Scalar::Null, Scalar::F64),
        Column::Str { values, .. } => values[row].clone().map_or(Scalar::Null, Scalar::Str),
        Column::Bool(v) => v[row].map_or(Scalar::Null, Scalar::Bool),
    }
}

/// A value out of tolerance.
#[derive(Debug, Clone, PartialEq)]
pub struct Offender {
    /// The run.
    pub run_id: u64,
    /// The run's parameters, `name=value` from the golden row's `axis_*` columns.
    pub params: String,
    /// The column.
    pub column: String,
    /// The golden value.
    pub golden: Scalar,
    /// The new value.
    pub new: Scalar,
    /// `|new − golden|` (NaN when not numeric or one side is NaN).
    pub diff: f64,
    /// The allowed `abs + rel·|golden|` (0 for exact).
    pub allowed: f64,
    /// `diff / allowed`: how many times the bound is exceeded (∞ for an exact rule or a
    /// change of kind), so offenders of different columns rank on one scale.
    pub excess: f64,
}

/// A run whose status differs; its other columns are not compared, since they describe
/// another outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusChange {
    /// The run.
    pub run_id: u64,
    /// Its parameters, as in [`Offender::params`].
    pub params: String,
    /// Golden status.
    pub golden: String,
    /// New status.
    pub new: String,
    /// The new run's message, if any.
    pub message: Option<String>,
}

/// What happened to one golden column.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnOutcome {
    /// The column.
    pub name: String,
    /// The rule that applied, as text (`nrmse_*: rel 1e-9, abs 1e-12`).
    pub rule: String,
    /// Where that rule came from.
    pub origin: String,
    /// The tolerance.
    pub tolerance: Tolerance,
    /// Values compared.
    pub compared: usize,
    /// Values out of tolerance.
    pub failures: usize,
    /// Why the column could not be compared at all: missing from the results, or stored
    /// as another type.
    pub problem: Option<String>,
}

impl ColumnOutcome {
    /// Whether this column fails the comparison.
    pub fn failed(&self) -> bool {
        self.failures > 0 || self.problem.is_some()
    }
}

/// The full outcome of a comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Rows in the golden table.
    pub golden_runs: usize,
    /// Golden runs found in the results.
    pub matched_runs: usize,
    /// Golden run_ids absent from the results (a regression).
    pub missing_runs: Vec<u64>,
    /// Result run_ids absent from the golden table (reported only: a full run may be
    /// compared with a sampled golden).
    pub extra_runs: Vec<u64>,
    /// Runs whose status changed (a regression).
    pub status_changes: Vec<StatusChange>,
    /// One entry per golden column, in golden order.
    pub columns: Vec<ColumnOutcome>,
    /// Result columns that the golden table lacks (reported only).
    pub extra_columns: Vec<String>,
    /// Every value out of tolerance, worst first.
    pub offenders: Vec<Offender>,
}

impl Comparison {
    /// True when the results are within tolerance: no missing run, no status change, no
    /// failing column.
    pub fn passed(&self) -> bool {
        self.missing_runs.is_empty()
            && self.status_changes.is_empty()
            && self.columns.iter().all(|c| !c.failed())
    }
}

/// A finite number, else `None`: JSON has no NaN or infinity.
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// A [`Comparison`] as `compare --format json` prints it: the verdict, the counts, every
/// column's outcome and the worst offenders, numbers that are not finite as null.
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct ComparisonReport {
    /// True when the results are within tolerance.
    pub passed: bool,
    /// Rows in the golden table.
    pub golden_runs: usize,
    /// Golden runs found in the results.
    pub matched_runs: usize,
    /// Golden run_ids absent from the results.
    pub missing_runs: Vec<u64>,
    /// Result run_ids absent from the golden table.
    pub extra_runs: Vec<u64>,
    /// Runs whose status changed.
    pub status_changes: Vec<StatusChangeReport>,
    /// One entry per golden column, in golden order.
    pub columns: Vec<ColumnReport>,
    /// Result columns the golden table lacks.
    pub extra_columns: Vec<String>,
    /// Values out of tolerance in all.
    pub offenders_total: usize,
    /// The worst of them (`--top`), worst first.
    pub offenders: Vec<OffenderReport>,
}

/// A [`StatusChange`] in a [`ComparisonReport`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct StatusChangeReport {
    /// The run.
    pub run_id: u64,
    /// Its parameters.
    pub params: String,
    /// Golden status.
    pub golden: String,
    /// New status.
    pub new: String,
    /// The new run's message.
    pub message: Option<String>,
}

/// A [`ColumnOutcome`] in a [`ComparisonReport`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct ColumnReport {
    /// The column.
    pub name: String,
    /// The rule that applied.
    pub rule: String,
    /// Where the rule came from.
    pub origin: String,
    /// Values compared.
    pub compared: usize,
    /// Values out of tolerance.
    pub failures: usize,
    /// Why the column could not be compared.
    pub problem: Option<String>,
}

/// An [`Offender`] in a [`ComparisonReport`]; values as text that reads back to the
/// same bits.
#[derive(Debug, Clone, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct OffenderReport {
    /// The run.
    pub run_id: u64,
    /// Its parameters.
    pub params: String,
    /// The column.
    pub column: String,
    /// The golden value.
    pub golden: String,
    /// The new value.
    pub new: String,
    /// `|new − golden|`, null when not a finite number.
    pub diff: Option<f64>,
    /// The allowed difference, null when not finite.
    pub allowed: Option<f64>,
    /// `diff / allowed`, null when not finite (an exact rule, a change of kind).
    pub excess: Option<f64>,
}

impl Comparison {
    /// The report with the `top` worst offenders.
    pub fn report(&self, top: usize) -> ComparisonReport {
        ComparisonReport {
            passed: self.passed(),
            golden_runs: self.golden_runs,
            matched_runs: self.matched_runs,
            missing_runs: self.missing_runs.clone(),
            extra_runs: self.extra_runs.clone(),
            status_changes: (self.status_changes.iter())
                .map(|c| StatusChangeReport {
                    run_id: c.run_id,
                    params: c.params.clone(),
                    golden: c.golden.clone(),
                    new: c.new.clone(),
                    message: c.message.clone(),
                })
                .collect(),
            columns: (self.columns.iter())
                .map(|c| ColumnReport {
                    name: c.name.clone(),
                    rule: c.rule.clone(),
                    origin: c.origin.clone(),
                    compared: c.compared,
                    failures: c.failures,
                    problem: c.problem.clone(),
                })
                .collect(),
            extra_columns: self.extra_columns.clone(),
            offenders_total: self.offenders.len(),
            offenders: (self.offenders.iter().take(top))
                .map(|o| OffenderReport {
                    run_id: o.run_id,
                    params: o.params.clone(),
                    column: o.column.clone(),
                    golden: o.golden.to_string(),
                    new: o.new.to_string(),
                    diff: finite(o.diff),
                    allowed: finite(o.allowed),
                    excess: finite(o.excess),
                })
                .collect(),
        }
    }
}

fn params_of(golden: &MetricsTable, row: usize) -> String {
    golden
        .names
        .iter()
        .zip(&golden.columns)
        .filter_map(|(n, c)| {
            // Parameters read as written in the campaign (0.5), not in exponent form.
            n.strip_prefix("axis_").map(|p| match scalar(c, row) {
                Scalar::F64(v) => format!("{p}={v}"),
                other => format!("{p}={other}"),
            })
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Judges one pair of values; `None` when it passes.
fn judge(t: Tolerance, g: &Scalar, n: &Scalar) -> Option<(f64, f64, f64)> {
    let numeric = |s: &Scalar| match *s {
        Scalar::U64(v) => Some(v as f64),
        Scalar::F64(v) => Some(v),
        _ => None,
    };
    match (numeric(g), numeric(n)) {
        (Some(gv), Some(nv)) => {
            let ok = match (t, g, n) {
                // Integers are compared as integers, so large counts stay exact.
                (Tolerance::Exact, Scalar::U64(a), Scalar::U64(b)) => a == b,
                _ => t.accepts(gv, nv),
            };
            if ok {
                return None;
            }
            let diff = (nv - gv).abs();
            let allowed = t.allowed(gv);
            let excess = if allowed > 0.0 && diff.is_finite() {
                diff / allowed
            } else {
                f64::INFINITY
            };
            Some((diff, allowed, excess))
        }
        _ => (g != n).then_some((f64::NAN, 0.0, f64::INFINITY)),
    }
}

/// Golden rows matched to result rows by run_id.
struct Matching {
    /// (run_id, golden row, new row) of the runs whose status is unchanged.
    pairs: Vec<(u64, usize, usize)>,
    missing_runs: Vec<u64>,
    extra_runs: Vec<u64>,
    status_changes: Vec<StatusChange>,
}

fn match_rows(
    golden: &MetricsTable,
    golden_ids: &[u64],
    new: &MetricsTable,
    new_ids: &[u64],
) -> Matching {
    let new_row: HashMap<u64, usize> = new_ids.iter().enumerate().map(|(r, &id)| (id, r)).collect();
    let golden_set: std::collections::HashSet<u64> = golden_ids.iter().copied().collect();
    let mut missing_runs = Vec::new();
    let mut pairs = Vec::with_capacity(golden_ids.len());
    let mut status_changes = Vec::new();
    let status = |t: &MetricsTable, r: usize| t.column("status").map(|c| scalar(c, r));
    for (gr, &id) in golden_ids.iter().enumerate() {
        let Some(&nr) = new_row.get(&id) else {
            missing_runs.push(id);
            continue;
        };
        let (gs, ns) = (status(golden, gr), status(new, nr));
        if gs.is_some() && ns.is_some() && gs != ns {
            status_changes.push(StatusChange {
                run_id: id,
                params: params_of(golden, gr),
                golden: gs.map(|s| s.to_string()).unwrap_or_default(),
                new: ns.map(|s| s.to_string()).unwrap_or_default(),
                message: new.column("message").and_then(|c| match scalar(c, nr) {
                    Scalar::Str(s) => Some(s),
                    _ => None,
                }),
            });
            continue;
        }
        pairs.push((id, gr, nr));
    }
    missing_runs.sort_unstable();
    status_changes.sort_by_key(|s| s.run_id);
    let mut extra_runs: Vec<u64> = new_ids
        .iter()
        .copied()
        .filter(|id| !golden_set.contains(id))
        .collect();
    extra_runs.sort_unstable();
    Matching {
        pairs,
        missing_runs,
        extra_runs,
        status_changes,
    }
}

/// Judges golden column `name` (`gc`) against the same column of `new` over the matched
/// `pairs`, pushing every value out of tolerance onto `offenders`.
fn compare_column(
    golden: &MetricsTable,
    new: &MetricsTable,
    (name, gc): (&String, &Column),
    pairs: &[(u64, usize, usize)],
    tolerances: &Tolerances,
    offenders: &mut Vec<Offender>,
) -> ColumnOutcome {
    let rule = tolerances.rule_for(name);
    let mut outcome = ColumnOutcome {
        name: name.clone(),
        rule: rule.to_string(),
        origin: rule.origin.clone(),
        tolerance: rule.tolerance,
        compared: 0,
        failures: 0,
        problem: None,
    };
    if rule.tolerance == Tolerance::Ignore {
        return outcome;
    }
    match new.column(name) {
        None => outcome.problem = Some("missing from the results".into()),
        Some(nc)
            if nc.kind() != gc.kind()
                && !(matches!(gc, Column::Str { .. }) && matches!(nc, Column::Str { .. })) =>
        {
            outcome.problem = Some(format!(
                "stored as {} in the results, {} in the golden data",
                nc.kind().name(),
                gc.kind().name()
            ));
        }
        Some(nc) => {
            for &(id, gr, nr) in pairs {
                outcome.compared += 1;
                let (g, n) = (scalar(gc, gr), scalar(nc, nr));
                if let Some((diff, allowed, excess)) = judge(rule.tolerance, &g, &n) {
                    outcome.failures += 1;
                    offenders.push(Offender {
                        run_id: id,
                        params: params_of(golden, gr),
                        column: name.clone(),
                        golden: g,
                        new: n,
                        diff,
                        allowed,
                        excess,
                    });
                }
            }
        }
    }
    outcome
}

/// Compares `new` with `golden` under `tolerances`. `run_id` must be unique in both
/// (see [`MetricsTable::run_ids`]); pass the ids read from each.
pub fn compare(
    golden: &MetricsTable,
    golden_ids: &[u64],
    new: &MetricsTable,
    new_ids: &[u64],
    tolerances: &Tolerances,
) -> Comparison {
    let m = match_rows(golden, golden_ids, new, new_ids);
    let mut offenders = Vec::new();
    let columns = (golden.names.iter().zip(&golden.columns))
        .map(|column| compare_column(golden, new, column, &m.pairs, tolerances, &mut offenders))
        .collect();
    offenders.sort_by(|a, b| {
        b.excess
            .total_cmp(&a.excess)
            .then(b.diff.total_cmp(&a.diff))
            .then(a.run_id.cmp(&b.run_id))
            .then(a.column.cmp(&b.column))
    });
    let extra_columns = new
        .names
        .iter()
        .filter(|n| golden.position(n).is_none())
        .cloned()
        .collect();
    Comparison {
        golden_runs: golden_ids.len(),
        matched_runs: golden_ids.len() - m.missing_runs.len(),
        missing_runs: m.missing_runs,
        extra_runs: m.extra_runs,
        status_changes: m.status_changes,
        columns,
        extra_columns,
        offenders,
    }
}

//! The similarity audit: where a campaign's model departs from the scaling laws.
//!
//! The model a run simulates is the prototype scaled by the laws of eqs. (39) and (56),
//! then any explicit model-side value (`[model]` keys, `model.*` axes, `unscaled_gains`).
//! Explicit values are legitimate experiments on distorted models, so they are reported,
//! not refused: for each one that disagrees with the law, the audit names the parameter,
//! the registry variable, the expected and actual values, their ratio, and the Pi group
//! that no longer matches the prototype's. A basic-factor set with `λ_x1 ≠ λ_x` breaks the
//! constraint the homogeneity of eq. (7) imposes, and is reported the same way.
//!
//! This module computes; it prints nothing. [`AuditReport::to_text`] and
//! [`AuditReport::to_json`] return strings for the binary. [`design`] holds the facility
//! constraints of section 3.3.1 (eqs. 40–47) on the basic factors.
//!
//! Which runs are probed: run 0 (every axis at its first value), then each further value
//! of each axis with the other axes at their first values, `1 + Σ (n_a − 1)` runs rather
//! than `Π n_a`. This finds every distortion of the grid: each model value is a product of
//! per-axis contributions (a monomial law of the factors, times a prototype value, or an
//! override value), so if run 0 and every single-axis variation of it are consistent,
//! every combination is too. The run lists of a finding are therefore over the probed runs.
//! A zip grid moves its axes together, so each of its points is probed once. An axis
//! longer than [`MAX_PROBED_VALUES`] is probed at that many values spread evenly over it
//! (ends included), so the audit costs the same for a 10⁶-value axis as for a short one;
//! only its run lists and counts are over fewer runs.

pub mod design;
mod quantities;
mod render;

pub use quantities::{QUANTITIES, Quantity};

use std::sync::OnceLock;

use serde::Serialize;

use crate::campaign::{Campaign, GridMode, ParamError, Params};
use crate::dimensions::{Analysis, Constraint, basic_values, paper_equations};
use crate::scaling::Factors;
use crate::scenario::Scenario;

/// Relative tolerance for a model value to count as following its law.
///
/// The laws are applied as a handful of multiplications, so a consistent value agrees to a
/// few ulp; 1e-12 leaves room for that and for a prototype value that the campaign loader
/// divided by a factor (a model-side thrust limit) and the laws multiplied back.
pub const REL_TOL: f64 = 1e-12;

/// How many run ids a finding lists before it only counts.
pub const MAX_LISTED_RUNS: usize = 5;

/// `|actual/expected − 1|`: 0 when both are 0, infinite when only `expected` is.
pub fn rel_error(expected: f64, actual: f64) -> f64 {
    if expected == 0.0 {
        if actual == 0.0 { 0.0 } else { f64::INFINITY }
    } else {
        (actual / expected - 1.0).abs()
    }
}

/// The constraints the governing equations impose on the basic factors (eq. 7 gives
/// `λ_x1 = λ_x`), derived once: the homogeneity check is exact rational elimination and
/// far too slow to repeat for each of 10⁶ runs.
fn constraints() -> &'static [Constraint] {
    static C: OnceLock<Vec<Constraint>> = OnceLock::new();
    C.get_or_init(|| {
        let a = Analysis::standard();
        paper_equations()
            .iter()
            .filter_map(|eq| eq.check(&a).ok())
            .flat_map(|r| r.constraints)
            .collect()
    })
}

fn analysis() -> &'static Analysis {
    static A: OnceLock<Analysis> = OnceLock::new();
    A.get_or_init(Analysis::standard)
}

/// The largest relative departure from similarity of one paired run.
///
/// Defined as the maximum of `|actual/expected − 1|` over
/// - every model-side quantity of [`QUANTITIES`] (plant, gains, control period, setpoints,
///   thrust limit, disturbance, duration, step), with `actual` the value in
///   `model` and `expected` the same value of `prototype.scaled(factors)`, the model the
///   laws give; a quantity
///   whose expected value is 0 counts 0 when the actual value is 0 too and `+∞` otherwise;
///   a thrust limit present on one side only counts `+∞`;
/// - every constraint the governing equations put on the basic factors, with `actual` and
///   `expected` its two sides: for eq. (7), `λ_x1` and `λ_x`.
///
/// It is 0 (up to round-off, below [`REL_TOL`]) for a model with complete similarity, and
/// for a distorted one it is the size of the worst distortion: 0.5 for a gain 50 % high.
pub fn pi_max_rel_error(prototype: &Scenario, model: &Scenario, factors: &Factors) -> f64 {
    let expected = prototype.scaled(factors);
    let actual = model;
    let mut worst = 0.0f64;
    for q in QUANTITIES {
        let e = match ((q.get)(&expected), (q.get)(actual)) {
            (Some(e), Some(a)) => rel_error(e, a),
            (None, None) => 0.0,
            _ => f64::INFINITY,
        };
        worst = worst.max(e);
    }
    let values = basic_values(factors);
    for c in constraints() {
        let (lhs, rhs) = c.sides(&values);
        worst = worst.max(rel_error(rhs, lhs));
    }
    worst
}

/// What a finding is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FindingKind {
    /// A model-side value that differs from its scaling law.
    Quantity,
    /// Basic factors that break a constraint of the governing equations.
    Constraint,
}

/// A probed run, by id and by its axis values.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct RunRef {
    /// The run id, as in the metrics table.
    pub run_id: u64,
    /// Its place in the grid, e.g. `scaling.lambda_t = 0.1 (other axes at their first
    /// values)`.
    pub at: String,
}

/// One distortion, merged over the probed runs where it shows.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Finding {
    /// Quantity or factor constraint.
    pub kind: FindingKind,
    /// The model-side parameter, e.g. `model.kp_x`, or `scaling.lambda_x1`.
    pub parameter: String,
    /// The registry variable, e.g. `gain_p_x_n_per_m`, or the constraint `λ_x1 = λ_x`.
    pub variable: String,
    /// The Pi group that no longer matches the prototype's, e.g.
    /// `π_Kpx = M'^-1·t'^2·K'_px`, and for a constraint the equation term forcing it.
    pub breaks: String,
    /// Where the actual value comes from, e.g. `[model] kp_x` or `axis model.period_s`.
    pub cause: String,
    /// The law's value at the first run listed.
    pub expected: f64,
    /// The simulated value at the first run listed.
    pub actual: f64,
    /// `actual / expected` at the first run listed; `None` when `expected` is 0.
    pub ratio: Option<f64>,
    /// Smallest and largest ratio over the probed runs where it shows.
    pub ratio_range: Option<[f64; 2]>,
    /// Number of probed runs where it shows.
    pub runs: usize,
    /// The first [`MAX_LISTED_RUNS`] of them.
    pub first_runs: Vec<RunRef>,
}

/// A probed run whose parameters do not make a scenario (its run would fail too).
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct SkippedRun {
    /// The run.
    pub run: RunRef,
    /// Why it cannot be set up.
    pub error: String,
}

/// The audit of a whole campaign.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct AuditReport {
    /// Campaign name.
    pub campaign: String,
    /// Runs in the grid.
    pub runs: u64,
    /// Runs probed (see the module documentation for which).
    pub probed: usize,
    /// Model-side quantities compared in each probed run.
    pub quantities: usize,
    /// The relative tolerance used, [`REL_TOL`].
    pub tolerance: f64,
    /// Every distortion, in the order of [`QUANTITIES`], constraints last.
    pub findings: Vec<Finding>,
    /// Probed runs that could not be set up.
    pub skipped: Vec<SkippedRun>,
}

impl AuditReport {
    /// True when no distortion was found (the campaign's models are exact scale models).
    pub fn is_consistent(&self) -> bool {
        self.findings.is_empty()
    }
}

/// Values of one axis probed at most: a longer axis is probed at this many values spread
/// evenly over it, both ends included, so the audit sets up a bounded number of runs
/// whatever the axis length.
pub const MAX_PROBED_VALUES: u64 = 1000;

/// One probed run, labelled only when a finding or a skip reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Probe {
    run_id: u64,
    grid: usize,
    /// For a product grid, the axis moved and its value index; for a zip, `(0, point)`.
    moved: Option<(usize, u64)>,
}

/// The value indices `1..n` probed on an axis of `n` values: all of them up to
/// [`MAX_PROBED_VALUES`], else that many spread evenly, the last included.
fn probed_indices(n: u64) -> impl Iterator<Item = u64> {
    let m = MAX_PROBED_VALUES;
    let (shown, n1) = (n.min(m), n.saturating_sub(1));
    (1..shown).map(move |k| {
        if n <= m {
            k
        } else {
            // k·(n−1)/(m−1), exact in u128: strictly increasing since n > m.
            (u128::from(k) * u128::from(n1) / u128::from(m - 1)) as u64
        }
    })
}

/// The probed runs: run 0, then each further value of each axis alone (a zip moves
/// every axis together, so its points are probed once each).
fn probes(c: &Campaign) -> Vec<Probe> {
    let mut out = vec![Probe {
        run_id: 0,
        grid: 0,
        moved: None,
    }];
    // One axis at a time within each grid (the campaign knows the run-id rule).
    for (g, grid) in c.grids().iter().enumerate() {
        if g > 0 {
            out.push(Probe {
                run_id: grid.first_run,
                grid: g,
                moved: None,
            });
        }
        let moved = match grid.mode {
            GridMode::Zip => grid.values.len().min(1),
            GridMode::Product => grid.values.len(),
        };
        for (j, values) in grid.values.iter().enumerate().take(moved) {
            out.extend(probed_indices(values.len()).map(|i| Probe {
                run_id: c.star_run(g, j, i),
                grid: g,
                moved: Some((j, i)),
            }));
        }
    }
    out
}

/// Where a probed run sits in its grid, e.g. `scaling.lambda_t = 0.1 (other axes at their
/// first values)`.
fn label(c: &Campaign, p: &Probe) -> RunRef {
    let axes = c.axes();
    let grid = &c.grids()[p.grid];
    let name = |j: usize| &axes[grid.axes[j]].param;
    let at = match (p.moved, grid.mode) {
        (None, _) if axes.is_empty() => "the only run".into(),
        (None, _) if p.grid == 0 => "every axis at its first value".into(),
        (None, _) => format!("grid {}, every axis at its first value", p.grid),
        (Some((_, i)), GridMode::Zip) => {
            let values: Vec<String> = (0..grid.values.len())
                .map(|j| format!("{} = {}", name(j), grid.values[j].get(i)))
                .collect();
            format!("{} (zip point {i})", values.join(", "))
        }
        (Some((j, i)), GridMode::Product) => format!(
            "{} = {} (other axes at their first values)",
            name(j),
            grid.values[j].get(i)
        ),
    };
    RunRef {
        run_id: p.run_id,
        at,
    }
}

/// Where an explicit model value for `path` comes from, if the campaign sets one.
fn cause(c: &Campaign, path: &str) -> String {
    if c.axes().iter().any(|a| a.param == path) {
        return format!("axis {path}");
    }
    let base: &Params = c.base();
    let m = &base.model;
    if path == "model.period_s" && m.period_s.is_some() {
        return "[model] period_s".into();
    }
    let gains = ["kp", "ki", "kd"];
    let axes = ["x", "y", "phi"];
    for (k, g) in gains.iter().enumerate() {
        for (a, ax) in axes.iter().enumerate() {
            if path == format!("model.{g}_{ax}") {
                if m.gains[k][a].is_some() {
                    return format!("[model] {g}_{ax}");
                }
                if m.unscaled_gains {
                    return "[model] unscaled_gains = true".into();
                }
            }
        }
    }
    "derived by the laws; a mismatch here is a defect of dfsim, please report it".into()
}

/// The Pi group of a variable as `π_Kpx = M'^-1·t'^2·K'_px`; a basic variable has none,
/// and its law is its own factor.
fn pi_text(id: &str) -> String {
    let a = analysis();
    match (a.pi_group(id), a.variable(id)) {
        (Some(pi), Some(v)) => {
            let name = v.lambda.strip_prefix("λ_").unwrap_or(v.lambda);
            format!("π_{name} = {pi}")
        }
        (None, Some(v)) => format!("{} = {}/{} (basic factor)", v.lambda, v.symbol, v.symbol),
        _ => format!("unknown variable {id}"),
    }
}

impl Finding {
    /// Counts one more probed run where it shows; `run` labels it only if it is listed.
    fn add(&mut self, run: &dyn Fn() -> RunRef, ratio: Option<f64>) {
        let f = self;
        f.runs += 1;
        if f.first_runs.len() < MAX_LISTED_RUNS {
            f.first_runs.push(run());
        }
        if let Some(r) = ratio {
            f.ratio_range = Some(match f.ratio_range {
                Some([lo, hi]) => [lo.min(r), hi.max(r)],
                None => [r, r],
            });
        }
    }
}

fn ratio(expected: f64, actual: f64) -> Option<f64> {
    (expected != 0.0).then(|| actual / expected)
}

/// Audits every explicit model-side value of a campaign against the scaling laws.
///
/// Pure: it sets up the probed runs (see the module documentation), compares each model
/// quantity with the prototype scaled by the run's factors, and checks the factors against
/// the constraints of the governing equations.
pub fn audit(campaign: &Campaign) -> AuditReport {
    let probes = probes(campaign);
    let mut found: Vec<(usize, Finding)> = Vec::new();
    let mut skipped = Vec::new();
    for probe in &probes {
        let run = || label(campaign, probe);
        let pair = match pair_of(&campaign.params(&campaign.run(probe.run_id))) {
            Ok(s) => s,
            Err(e) => {
                skipped.push(SkippedRun {
                    run: run(),
                    error: e.to_string(),
                });
                continue;
            }
        };
        scan(campaign, &pair, &run, &mut found);
    }
    found.sort_by_key(|(i, _)| *i);
    AuditReport {
        campaign: campaign.name.clone(),
        runs: campaign.len(),
        probed: probes.len(),
        quantities: QUANTITIES.len(),
        tolerance: REL_TOL,
        findings: found.into_iter().map(|(_, f)| f).collect(),
        skipped,
    }
}

/// A run's prototype, model and factors, or why the run cannot be set up (its scenarios
/// or its testbed design are invalid: such a run is skipped, as the engine marks it invalid).
fn pair_of(p: &Params) -> Result<(Scenario, Scenario, Factors), ParamError> {
    let (prototype, model, factors) = p.scenarios()?;
    p.testbed_setup(&prototype, &model, &factors)?;
    Ok((prototype, model, factors))
}

/// Compares one run's model with the law-derived model and its factors with the
/// constraints, adding each mismatch to `found`.
fn scan(
    campaign: &Campaign,
    (prototype, actual, factors): &(Scenario, Scenario, Factors),
    run: &dyn Fn() -> RunRef,
    found: &mut Vec<(usize, Finding)>,
) {
    let expected: Scenario = prototype.scaled(factors);
    for (i, q) in QUANTITIES.iter().enumerate() {
        let (e, a) = match ((q.get)(&expected), (q.get)(actual)) {
            (None, None) => continue,
            (e, a) => (e.unwrap_or(f64::NAN), a.unwrap_or(f64::NAN)),
        };
        if rel_error(e, a) <= REL_TOL {
            continue;
        }
        record(found, i, || Finding {
            kind: FindingKind::Quantity,
            parameter: q.path.into(),
            variable: q.variable.into(),
            breaks: pi_text(q.variable),
            cause: cause(campaign, q.path),
            expected: e,
            actual: a,
            ratio: ratio(e, a),
            ratio_range: None,
            runs: 0,
            first_runs: Vec::new(),
        })
        .add(run, ratio(e, a));
    }
    let values = basic_values(factors);
    for (j, c) in constraints().iter().enumerate() {
        if c.holds(&values, REL_TOL) {
            continue;
        }
        let (lhs, rhs) = c.sides(&values);
        // The left side is the factor the constraint ties: λ_x1 in `λ_x1 = λ_x`.
        let lhs_factor = c.law.as_equality().0.formula();
        let parameter = match lhs_factor.as_str() {
            "λ_M" => "scaling.lambda_m".to_string(),
            "λ_x" => "scaling.lambda_x".to_string(),
            "λ_x1" => "scaling.lambda_x1".to_string(),
            "λ_t" => "scaling.lambda_t".to_string(),
            other => other.to_string(),
        };
        record(found, QUANTITIES.len() + j, || Finding {
            kind: FindingKind::Constraint,
            parameter,
            variable: c.statement(),
            breaks: format!(
                "{} = 1, forced by {}",
                analysis().monomial(&c.law),
                c.source()
            ),
            cause: "[scaling] or a scaling.* axis".into(),
            expected: rhs,
            actual: lhs,
            ratio: ratio(rhs, lhs),
            ratio_range: None,
            runs: 0,
            first_runs: Vec::new(),
        })
        .add(run, ratio(rhs, lhs));
    }
}

/// The accumulator of finding `key`, created by `make` on its first occurrence.
fn record(
    found: &mut Vec<(usize, Finding)>,
    key: usize,
    make: impl FnOnce() -> Finding,
) -> &mut Finding {
    let pos = match found.iter().position(|(k, _)| *k == key) {
        Some(p) => p,
        None => {
            found.push((key, make()));
            found.len() - 1
        }
    };
    &mut found[pos].1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dimensions::Registry;

    /// Each quantity's variable exists, and the law it names is the one `Scenario::scaled`
    /// applies to that quantity: a wrong row would make the audit compare against the wrong
    /// Pi group.
    #[test]
    fn quantity_rows_name_the_law_that_scaled_applies() {
        let reg = Registry::standard();
        let text = include_str!("../../campaigns/paper.toml");
        let c = Campaign::from_toml(text, "paper.toml").unwrap();
        let (proto, _, _) = c.params(&c.run(0)).scenarios().unwrap();
        let proto = &proto;
        let f = Factors::new(0.3, 0.7, 1.9, 0.45).unwrap();
        let model = proto.scaled(&f);
        let g = basic_values(&f);
        for q in QUANTITIES {
            let v = reg
                .get(q.variable)
                .unwrap_or_else(|| panic!("{}", q.variable));
            let law = analysis().law(v.id).unwrap().eval(&g);
            let (p, m) = ((q.get)(proto), (q.get)(&model));
            if let (Some(p), Some(m)) = (p, m)
                && p != 0.0
            {
                assert!(
                    rel_error(law, m / p) < 1e-12,
                    "{}: {} vs {law}",
                    q.path,
                    m / p
                );
            }
        }
        let ids: Vec<_> = QUANTITIES.iter().map(|q| q.path).collect();
        for (i, p) in ids.iter().enumerate() {
            assert!(!ids[..i].contains(p), "{p} twice");
        }
    }

    #[test]
    fn rel_error_edges() {
        assert_eq!(rel_error(0.0, 0.0), 0.0);
        assert_eq!(rel_error(0.0, 1.0), f64::INFINITY);
        assert!((rel_error(2.0, 3.0) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn probes_are_run_zero_and_a_star() {
        let text = include_str!("../../campaigns/smoke.toml");
        let c = Campaign::from_toml(text, "smoke.toml").unwrap();
        let ids: Vec<u64> = probes(&c).iter().map(|r| r.run_id).collect();
        // Axes of 3, 2, 3 values: strides 6, 3, 1.
        assert_eq!(ids, [0, 6, 12, 3, 1, 2]);
        for id in ids {
            let run = c.run(id);
            let differing = run
                .values
                .iter()
                .zip(c.axes())
                .filter(|(v, a)| **v != a.values.get(0))
                .count();
            assert!(differing <= 1);
        }
    }
}

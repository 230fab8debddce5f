//! A tolerance solve on a campaign: the input checks, the one-at-a-time searches (in
//! parallel over designs and parameters) and the joint Monte Carlo, every probe a paired
//! run of the engine.
//!
//! Each run of the campaign is a nominal design (a grid point: e.g. Group 1 and Group 2).
//! A probe moves one or more built parameters of a design and runs it; it passes when the
//! run ends `ok` and every budget column stays within its limit. A tolerance δ passes
//! when both `nominal + δ` and `nominal − δ` pass. The bracketing starts at 10⁻³ of the
//! nominal, or at 1 unit of the registry's unit when the nominal is 0 (1 ppm, 1 s, 1 m:
//! the start only changes how many probes the search takes, not where it ends). A nominal
//! on the edge of its range (a sensor delay of 0, which cannot be negative) makes the
//! parameter one-sided: only `nominal + δ` is probed and drawn, and the table says so.
//!
//! Results depend only on the probes' outcomes, which depend only on the campaign and the
//! values: not on thread count or scheduling, nor on a resume from the journal.

use super::BudgetError;
use super::joint::{self, Member, Spread, wilson};
use super::journal::{Header, Journal, Key, Outcome};
use super::rule::{Budget, Limit, resolve};
use super::search::{Found, SearchOptions, search};
use crate::campaign::registry::{self, ParamDef};
use crate::campaign::{Campaign, Params, RunSpec, Value, derived};
use crate::dataset::columns::Index;
use crate::dataset::{MetricValue, MetricsSource, TIMING_COLUMNS};
use crate::output::{Cell, ColumnKind};
use crate::record::RunRecord;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// The most runs (nominal designs) a solved campaign may have.
pub const MAX_DESIGNS: u64 = 16;

/// The largest `--samples` (the Sobol' design's limit).
pub const MAX_SAMPLES: u64 = crate::campaign::montecarlo::SOBOL_MAX_SAMPLES;

/// What to solve.
#[derive(Debug, Clone)]
pub struct Request {
    /// The budgets; every matching column must stay within its limit.
    pub budgets: Vec<Budget>,
    /// The built parameter paths to tolerance.
    pub params: Vec<String>,
    /// Shrink the tolerances until the yield's 95% lower bound reaches this.
    pub target_yield: Option<f64>,
    /// How the joint Monte Carlo spreads each parameter over its tolerance.
    pub spread: Spread,
    /// Relative precision of each tolerance (and of the shrink's scale).
    pub precision: f64,
    /// Joint Monte Carlo samples per design.
    pub samples: u64,
}

/// A nominal design: a run of the campaign and its parameters.
#[derive(Debug, Clone)]
struct Design {
    run: RunSpec,
    params: Params,
    label: String,
}

/// A validated solve, ready to run.
pub struct Plan<'c> {
    campaign: &'c Campaign,
    request: Request,
    designs: Vec<Design>,
    limits: Vec<Limit>,
    readers: Vec<(MetricValue, Index)>,
    params: Vec<&'static ParamDef>,
    runs: AtomicU64,
    /// Set from outside to stop: no batch of probes starts once it is.
    cancel: Option<&'c AtomicBool>,
}

/// One row of the table: a parameter of a design.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The design: its grid axis values (`scaling.lambda_t=0.1`), or `nominal`.
    pub design: String,
    /// The parameter path.
    pub parameter: String,
    /// Its unit (the registry's).
    pub unit: String,
    /// Its nominal value.
    pub nominal: f64,
    /// ± tolerance, one at a time: the largest deviation seen to keep the budget.
    pub tolerance: f64,
    /// The smallest deviation seen to break it (NaN when none did: unbounded).
    pub failed_at: f64,
    /// What breaks first at `failed_at`: a column, or `status <s>` for a run that did not
    /// end ok (`out of range ...` for one that cannot be set up); empty when unbounded.
    pub binding: String,
    /// False when the response was found non-monotone (the tolerance is the first crossing).
    pub monotone: bool,
    /// Only `+δ` is admissible (the nominal is on the edge of its range).
    pub one_sided: bool,
    /// Distinct deviations probed (each one or two runs).
    pub probes: u64,
    /// The tolerance in the joint allocation (`--yield`), else the one-at-a-time one;
    /// NaN for a parameter left out of the joint draw (unbounded).
    pub joint_tolerance: f64,
    /// Yield at the one-at-a-time tolerances, all drawn at once.
    pub yield_found: [f64; 3],
    /// Yield at the joint tolerances, with its 95% Wilson interval.
    pub yield_joint: [f64; 3],
    /// Joint Monte Carlo samples per estimate.
    pub samples: u64,
}

/// A finished solve.
#[derive(Debug, Clone)]
pub struct Solved {
    /// The table, designs in run order, parameters in the order given.
    pub rows: Vec<Row>,
    /// Paired runs computed by this call (the journal's are not counted).
    pub runs: u64,
}

/// One parameter of one design, solved alone.
#[derive(Debug, Clone)]
struct Single {
    found: Found,
    nominal: f64,
    one_sided: bool,
    binding: String,
    /// `M/S`: the tolerance the binding metric's slope extrapolates.
    linear: f64,
}

fn option(option: &'static str, value: f64, expected: &'static str) -> BudgetError {
    BudgetError::Option {
        option,
        value,
        expected,
    }
}

fn check_request(r: &Request) -> Result<(), BudgetError> {
    if !(r.precision > 0.0 && r.precision <= 0.5) {
        return Err(option("--precision", r.precision, "must lie in (0, 0.5]"));
    }
    if !(1..=MAX_SAMPLES).contains(&r.samples) {
        return Err(option(
            "--samples",
            r.samples as f64,
            "must lie in 1..=65536",
        ));
    }
    if let Spread::Normal { k_sigma } = r.spread
        && !(k_sigma.is_finite() && k_sigma > 0.0)
    {
        return Err(option("--k-sigma", k_sigma, "must be finite and > 0"));
    }
    if let Some(p) = r.target_yield {
        if !(p > 0.0 && p < 1.0) {
            return Err(option("--yield", p, "must lie strictly between 0 and 1"));
        }
        let needed = joint::samples_for(p);
        if r.samples < needed {
            let n = r.samples as f64;
            return Err(BudgetError::YieldSamples {
                target: p,
                samples: r.samples,
                best: n / (n + joint::z95().powi(2)),
                needed,
            });
        }
    }
    Ok(())
}

fn check_params(c: &Campaign, paths: &[String]) -> Result<Vec<&'static ParamDef>, BudgetError> {
    let built = || registry::built_paths().map(String::from).collect();
    if paths.is_empty() {
        return Err(BudgetError::NoParam { built: built() });
    }
    let mut defs: Vec<&'static ParamDef> = Vec::new();
    for path in paths {
        let def = registry::find(path).ok_or_else(|| BudgetError::UnknownParam {
            message: registry::unknown_path(path),
        })?;
        let path = path.clone();
        if !def.built {
            return Err(BudgetError::NotBuilt {
                path,
                built: built(),
            });
        }
        if defs.iter().any(|d| d.path == path) {
            return Err(BudgetError::Duplicate { path });
        }
        if c.axes().iter().any(|a| a.param == path) {
            return Err(BudgetError::IsAxis { path });
        }
        if c.derived().iter().any(|r| r.param == path) {
            return Err(BudgetError::Derived { path });
        }
        match c.base().get(&path) {
            Some(Value::Num(v)) if v.is_finite() => defs.push(def),
            _ => return Err(BudgetError::NoNominal { path }),
        }
    }
    Ok(defs)
}

/// The name of a design: its axis values, or `nominal` for a one-run campaign.
fn label(c: &Campaign, run: &RunSpec) -> String {
    let parts: Vec<String> = (c.axes().iter().zip(&run.values))
        .map(|(a, v)| match v {
            Value::Num(x) => format!("{}={x}", a.param),
            Value::Word(w) => format!("{}={w}", a.param),
        })
        .collect();
    if parts.is_empty() {
        "nominal".into()
    } else {
        parts.join(" ")
    }
}

/// Checks `request` against `campaign` without running anything.
pub fn prepare(campaign: &Campaign, request: Request) -> Result<Plan<'_>, BudgetError> {
    check_request(&request)?;
    if campaign.montecarlo().is_some() {
        return Err(BudgetError::MonteCarlo);
    }
    if campaign.len() > MAX_DESIGNS {
        return Err(BudgetError::TooManyDesigns {
            runs: campaign.len(),
            max: MAX_DESIGNS,
        });
    }
    let params = check_params(campaign, &request.params)?;
    let axes: Vec<(&str, bool)> = (campaign.axes().iter())
        .map(|a| (a.param.as_str(), a.is_word()))
        .collect();
    let expanded = crate::dataset::metrics_columns_for(
        &axes,
        campaign.noise.as_ref().map(|n| n.bands_hz.as_slice()),
        campaign.base().testbed.is_some(),
    );
    let (names, positions): (Vec<String>, Vec<usize>) = (expanded.layout.columns().iter())
        .enumerate()
        .filter(|(_, c)| {
            c.kind == ColumnKind::F64
                && !c.name.starts_with("axis_")
                && !TIMING_COLUMNS.contains(&c.name.as_str())
        })
        .map(|(i, c)| (c.name.clone(), i))
        .unzip();
    let limits = resolve(&request.budgets, &names)?;
    let readers = (limits.iter())
        .map(|l| expanded.readers[positions[l.index]])
        .collect();
    let designs = (0..campaign.len())
        .map(|id| {
            let run = campaign.run(id);
            Design {
                params: campaign.params(&run),
                label: label(campaign, &run),
                run,
            }
        })
        .collect();
    Ok(Plan {
        campaign,
        request,
        designs,
        limits,
        readers,
        params,
        runs: AtomicU64::new(0),
        cancel: None,
    })
}

/// A probe: a design and the values it sets.
type Probe = (usize, Vec<(&'static str, f64)>);

impl<'c> Plan<'c> {
    /// Stops the solve once `flag` is set (a Ctrl-C): the batches of probes in flight
    /// finish and are journaled, no other starts, and the solve returns
    /// [`BudgetError::Interrupted`]. Run again, it resumes from the journal.
    pub fn cancel_on(&mut self, flag: &'c AtomicBool) {
        self.cancel = Some(flag);
    }

    /// The budget columns with their limits, in column order.
    pub fn limits(&self) -> &[Limit] {
        &self.limits
    }

    /// The first line of this solve's journal.
    pub fn header(&self) -> Header {
        Header {
            format: "dfsim-tolerance-probes/1".into(),
            campaign_hash: self.campaign.source_hash.clone(),
            columns: self.limits.iter().map(|l| l.column.clone()).collect(),
        }
    }

    /// What the request asked for.
    pub fn request(&self) -> &Request {
        &self.request
    }

    fn params_of(&self, design: usize, set: &[(&'static str, f64)]) -> Params {
        let mut p = self.designs[design].params.clone();
        for &(path, v) in set {
            p.set_value(path, &Value::Num(v))
                .expect("a built scalar takes any number; range checks come at setup");
        }
        derived::apply(self.campaign.derived(), &mut p);
        p
    }

    fn outcome(&self, record: &RunRecord) -> Outcome {
        let source = MetricsSource {
            record,
            campaign: &self.campaign.name,
        };
        let metrics = (self.readers.iter())
            .map(|&(read, index)| match read(source, index) {
                Cell::F64(v) => v,
                _ => f64::NAN,
            })
            .collect();
        Outcome {
            status: record.result.status.as_str().to_string(),
            metrics,
        }
    }

    /// True when `o` ended ok within every limit (a NaN is outside).
    fn passes(&self, o: &Outcome) -> bool {
        o.status == "ok" && (o.metrics.iter().zip(&self.limits)).all(|(v, l)| *v <= l.max)
    }

    /// The outcomes of `probes`, from the journal or run (16 to a lane block, in parallel)
    /// and journaled.
    fn run(
        &self,
        journal: Option<&Journal>,
        probes: &[Probe],
    ) -> Result<Vec<Outcome>, BudgetError> {
        let keys: Vec<Key> = (probes.iter())
            .map(|(d, set)| Key::new(self.designs[*d].run.run_id, set))
            .collect();
        let mut out: Vec<Option<Outcome>> = keys
            .iter()
            .map(|k| journal.and_then(|j| j.get(k)))
            .collect();
        let todo: Vec<usize> = (0..probes.len()).filter(|&i| out[i].is_none()).collect();
        // A block that has not started when the flag is set is skipped; the finished ones
        // are journaled first, so that nothing computed is lost.
        let cancelled = || self.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
        let computed: Vec<Option<Vec<(usize, Outcome)>>> = todo
            .par_chunks(16)
            .map(|chunk| {
                if cancelled() {
                    return None;
                }
                let runs = (chunk.iter())
                    .map(|&i| {
                        let (d, set) = &probes[i];
                        (self.designs[*d].run.clone(), self.params_of(*d, set))
                    })
                    .collect();
                let records = crate::engine::batch::run_params_block(self.campaign, runs);
                let outcomes = (chunk.iter().zip(&records))
                    .map(|(&i, r)| (i, self.outcome(r)))
                    .collect();
                Some(outcomes)
            })
            .collect();
        let interrupted = computed.iter().any(Option::is_none);
        let computed: Vec<(usize, Outcome)> = computed.into_iter().flatten().flatten().collect();
        self.runs
            .fetch_add(computed.len() as u64, Ordering::Relaxed);
        if let Some(j) = journal {
            let lines: Vec<(Key, Outcome)> = (computed.iter())
                .map(|(i, o)| (keys[*i].clone(), o.clone()))
                .collect();
            j.record(&lines)?;
        }
        if interrupted {
            return Err(BudgetError::Interrupted);
        }
        for (i, o) in computed {
            out[i] = Some(o);
        }
        Ok(out
            .into_iter()
            .map(|o| o.expect("every probe has an outcome"))
            .collect())
    }

    /// Runs every design at its nominal; an error when one already breaks the budget.
    pub fn check_nominal(&self) -> Result<Vec<Outcome>, BudgetError> {
        let probes: Vec<Probe> = (0..self.designs.len()).map(|d| (d, vec![])).collect();
        let outcomes = self.run(None, &probes)?;
        let mut bad = Vec::new();
        for (d, o) in outcomes.iter().enumerate() {
            let name = &self.designs[d].label;
            if o.status != "ok" {
                bad.push(format!("{name}: the run ended '{}'", o.status));
            }
            for (v, l) in o.metrics.iter().zip(&self.limits) {
                if v.is_nan() || *v > l.max {
                    bad.push(format!("{name}: {} = {v} > {}", l.column, l.max));
                }
            }
        }
        if bad.is_empty() {
            Ok(outcomes)
        } else {
            Err(BudgetError::ViolatedAtNominal {
                details: bad.join("; "),
            })
        }
    }
}

/// Which column breaks first among `outcomes` (largest relative excess), or `status <s>`;
/// with the column's index when it is one.
fn binding(plan: &Plan, outcomes: &[Outcome]) -> (String, Option<usize>) {
    let mut worst: Option<(f64, usize)> = None;
    for o in outcomes {
        if o.status == "invalid" {
            return ("out of range (the run cannot be set up)".into(), None);
        }
        if o.status != "ok" {
            return (format!("status {}", o.status), None);
        }
        for (i, (v, l)) in o.metrics.iter().zip(&plan.limits).enumerate() {
            let excess = if v.is_nan() {
                f64::INFINITY
            } else {
                (v - l.max) / l.max.abs().max(f64::MIN_POSITIVE)
            };
            if excess > 0.0 && worst.is_none_or(|(w, _)| excess > w) {
                worst = Some((excess, i));
            }
        }
    }
    match worst {
        Some((_, i)) => (plan.limits[i].column.clone(), Some(i)),
        None => (String::new(), None),
    }
}

impl Plan<'_> {
    /// The deviations probed for δ: `+δ`, and `−δ` unless one-sided.
    fn sides(&self, d: usize, j: usize, v0: f64, delta: f64, one_sided: bool) -> Vec<Probe> {
        let path = self.params[j].path;
        let mut p = vec![(d, vec![(path, v0 + delta)])];
        if !one_sided {
            p.push((d, vec![(path, v0 - delta)]));
        }
        p
    }

    /// Parameter `j` of design `d`, alone.
    fn solve_one(
        &self,
        d: usize,
        j: usize,
        nominal: &Outcome,
        journal: &Journal,
    ) -> Result<Single, BudgetError> {
        let def = self.params[j];
        let v0 = match self.designs[d].params.get(def.path) {
            Some(Value::Num(v)) => v,
            _ => unreachable!("checked: every parameter has a numeric nominal"),
        };
        let start = if v0 == 0.0 { 1.0 } else { v0.abs() * 1e-3 };
        let one_sided = self
            .params_of(d, &[(def.path, v0 - start * 1e-6)])
            .check()
            .is_err();
        let mut error = None;
        let mut pass = |delta: f64| {
            if error.is_some() {
                return false;
            }
            match self.run(Some(journal), &self.sides(d, j, v0, delta, one_sided)) {
                Ok(outs) => outs.iter().all(|o| self.passes(o)),
                Err(e) => {
                    error = Some(e);
                    false
                }
            }
        };
        let found = search(
            &SearchOptions::new(start, self.request.precision),
            &mut pass,
        );
        if let Some(e) = error {
            return Err(e);
        }
        let Some(hi) = found.failed_at else {
            return Ok(Single {
                found,
                nominal: v0,
                one_sided,
                binding: String::new(),
                linear: found.tolerance,
            });
        };
        let at_hi = self.run(Some(journal), &self.sides(d, j, v0, hi, one_sided))?;
        let (name, column) = binding(self, &at_hi);
        let lo = found.tolerance;
        let linear = match column {
            Some(b) if lo > 0.0 => {
                let at_lo = self.run(Some(journal), &self.sides(d, j, v0, lo, one_sided))?;
                let m_lo = at_lo.iter().map(|o| o.metrics[b]).fold(f64::MIN, f64::max);
                let slope = (m_lo - nominal.metrics[b]) / lo;
                let margin = self.limits[b].max - nominal.metrics[b];
                if slope > 0.0 { margin / slope } else { lo }
            }
            _ => lo,
        };
        Ok(Single {
            found,
            nominal: v0,
            one_sided,
            binding: name,
            linear,
        })
    }

    /// Passes of the joint draw of `members` on design `d`, out of the samples.
    fn joint_yield(
        &self,
        d: usize,
        members: &[Member],
        journal: &Journal,
    ) -> Result<u64, BudgetError> {
        let n = self.request.samples;
        let mc = joint::design(members, self.request.spread, n);
        let run0 = self.designs[d].run.run_id * n;
        let probes: Vec<Probe> = (0..n)
            .map(|i| {
                let set = (members.iter().enumerate())
                    .map(|(k, m)| (m.path, mc.draw(self.campaign.seed, run0 + i, i, k)))
                    .collect();
                (d, set)
            })
            .collect();
        let outs = self.run(Some(journal), &probes)?;
        Ok(outs.iter().filter(|o| self.passes(o)).count() as u64)
    }

    /// The shrink's scale `s ≤ 1`: the largest (to the precision) whose Wilson lower bound
    /// reaches `target`, starting from the RSS share `1/√n`.
    fn shrink(
        &self,
        d: usize,
        members: &[Member],
        w: &[f64],
        target: f64,
        journal: &Journal,
    ) -> Result<f64, BudgetError> {
        let n = self.request.samples;
        let lower_at = |s: f64| -> Result<bool, BudgetError> {
            let scaled: Vec<Member> = (members.iter().zip(w))
                .map(|(m, w)| Member {
                    delta: s * w,
                    ..m.clone()
                })
                .collect();
            Ok(wilson(self.joint_yield(d, &scaled, journal)?, n).0 >= target)
        };
        if lower_at(1.0)? {
            return Ok(1.0);
        }
        let s0 = (members.len() as f64).sqrt().recip();
        let (mut lo, mut hi) = (0.0, 1.0f64);
        let mut s = s0;
        for _ in 0..40 {
            if s < 1.0 && lower_at(s)? {
                lo = s;
                break;
            }
            hi = hi.min(s);
            s = hi / 2.0;
        }
        while lo > 0.0 && hi - lo > self.request.precision * lo {
            let mid = 0.5 * (lo + hi);
            if lower_at(mid)? {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(lo)
    }

    /// The joint stage of design `d`: the yield at the found tolerances, and with a target
    /// the shrunk tolerances and their yield. `None` in `joint` for a parameter not drawn.
    fn joint(&self, d: usize, singles: &[Single], journal: &Journal) -> Result<Joint, BudgetError> {
        let n = self.request.samples;
        let drawn: Vec<usize> = (0..singles.len())
            .filter(|&j| singles[j].found.failed_at.is_some() && singles[j].found.tolerance > 0.0)
            .collect();
        let member = |j: usize, delta: f64| Member {
            path: self.params[j].path,
            nominal: singles[j].nominal,
            delta,
            one_sided: singles[j].one_sided,
        };
        let mut joint = vec![None; singles.len()];
        if drawn.is_empty() {
            return Ok(Joint {
                joint,
                found: [f64::NAN; 3],
                shrunk: [f64::NAN; 3],
            });
        }
        let members: Vec<Member> = drawn
            .iter()
            .map(|&j| member(j, singles[j].found.tolerance))
            .collect();
        let k = self.joint_yield(d, &members, journal)?;
        let interval = |k: u64| {
            let (lo, hi) = wilson(k, n);
            [k as f64 / n as f64, lo, hi]
        };
        let found = interval(k);
        let Some(target) = self.request.target_yield else {
            for &j in &drawn {
                joint[j] = Some(singles[j].found.tolerance);
            }
            return Ok(Joint {
                joint,
                found,
                shrunk: found,
            });
        };
        let linear: Vec<f64> = drawn.iter().map(|&j| singles[j].linear).collect();
        let deltas: Vec<f64> = members.iter().map(|m| m.delta).collect();
        let w = joint::weights(&linear, &deltas);
        let s = self.shrink(d, &members, &w, target, journal)?;
        let shrunk: Vec<Member> = (drawn.iter().zip(&w))
            .map(|(&j, w)| member(j, s * w))
            .collect();
        for (&j, m) in drawn.iter().zip(&shrunk) {
            joint[j] = Some(m.delta);
        }
        let k = if s > 0.0 {
            self.joint_yield(d, &shrunk, journal)?
        } else {
            n
        };
        Ok(Joint {
            joint,
            found,
            shrunk: interval(k),
        })
    }
}

/// The joint stage's result for one design.
struct Joint {
    joint: Vec<Option<f64>>,
    found: [f64; 3],
    shrunk: [f64; 3],
}

/// Solves `plan` on `threads` workers (0: all cores), its probes journaled in `journal`;
/// `nominal` is [`Plan::check_nominal`]'s. `log` hears one line per solved parameter.
pub fn solve(
    plan: &Plan,
    nominal: &[Outcome],
    journal: &Journal,
    threads: usize,
    log: &(dyn Fn(String) + Sync),
) -> Result<Solved, BudgetError> {
    let pool = crate::engine::pool(threads)?;
    pool.install(|| {
        let tasks: Vec<(usize, usize)> = (0..plan.designs.len())
            .flat_map(|d| (0..plan.params.len()).map(move |j| (d, j)))
            .collect();
        let singles: Vec<Single> = tasks
            .par_iter()
            .map(|&(d, j)| {
                let s = plan.solve_one(d, j, &nominal[d], journal)?;
                log(format!(
                    "{} {}: ±{} {} ({} probes)",
                    plan.designs[d].label,
                    plan.params[j].path,
                    s.found.tolerance,
                    plan.params[j].unit,
                    s.found.probes
                ));
                Ok(s)
            })
            .collect::<Result<_, BudgetError>>()?;
        let mut rows = Vec::new();
        for (d, singles) in singles.chunks(plan.params.len()).enumerate() {
            let joint = plan.joint(d, singles, journal)?;
            for (j, s) in singles.iter().enumerate() {
                let def = plan.params[j];
                rows.push(Row {
                    design: plan.designs[d].label.clone(),
                    parameter: def.path.to_string(),
                    unit: def.unit.to_string(),
                    nominal: s.nominal,
                    tolerance: s.found.tolerance,
                    failed_at: s.found.failed_at.unwrap_or(f64::NAN),
                    binding: s.binding.clone(),
                    monotone: s.found.monotone,
                    one_sided: s.one_sided,
                    probes: s.found.probes as u64,
                    joint_tolerance: joint.joint[j].unwrap_or(f64::NAN),
                    yield_found: joint.found,
                    yield_joint: joint.shrunk,
                    samples: plan.request.samples,
                });
            }
            log(format!(
                "{}: joint yield {:.4} [{:.4}, {:.4}]",
                plan.designs[d].label, joint.shrunk[0], joint.shrunk[1], joint.shrunk[2]
            ));
        }
        Ok(Solved {
            rows,
            runs: plan.runs.load(Ordering::Relaxed),
        })
    })
}

//! Grids: axes given as lists, ranges, linspaces or logspaces, combined as a product or a
//! zip. Axis lengths are known from the file before any value is generated, so a campaign
//! can be counted and capped before it is expanded.

use super::Value;
use super::spec::{AxisSpec, AxisValueSpec};
use std::ops::Range;

/// How the axes of a grid combine (`[[grid]] mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum GridMode {
    /// Every combination (Cartesian product), first axis slowest (mixed radix).
    #[default]
    Product,
    /// The i-th value of every axis together; all axes have the same length.
    Zip,
}

/// One grid of a campaign: its axes and where its runs sit in the run-id space.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Product or zip.
    pub mode: GridMode,
    /// For each of the grid's axes, its position in [`super::Campaign::axes`].
    pub axes: Vec<usize>,
    /// For each of the grid's axes, its values in file order.
    pub values: Vec<Vec<Value>>,
    /// Number of grid points (product of the lengths, or the common length of a zip).
    pub points: u64,
    /// Run id of the grid's first run; its runs are `first_run..first_run + points × samples`.
    pub first_run: u64,
}

impl Grid {
    /// The value index of each of the grid's axes at `point` (< `points`).
    pub fn indices(&self, point: u64) -> Vec<usize> {
        match self.mode {
            GridMode::Zip => vec![point as usize; self.values.len()],
            GridMode::Product => {
                let mut rest = point;
                let mut index = vec![0usize; self.values.len()];
                for (a, v) in self.values.iter().enumerate().rev() {
                    let n = v.len() as u64;
                    index[a] = (rest % n) as usize;
                    rest /= n;
                }
                index
            }
        }
    }

    /// The point whose axis `j` is at value `i` and every other axis at its first value
    /// (in a zip, every axis moves with it).
    pub fn point_with(&self, j: usize, i: usize) -> u64 {
        match self.mode {
            GridMode::Zip => i as u64,
            GridMode::Product => {
                let stride: u64 = self.values[j + 1..]
                    .iter()
                    .map(|v| v.len() as u64)
                    .product();
                i as u64 * stride
            }
        }
    }
}

/// Which form an axis is given in, with its span.
pub(crate) enum Source<'a> {
    List(&'a [toml::Spanned<AxisValueSpec>]),
    Range(super::spec::RangeSpec),
    Linspace(super::spec::SpaceSpec),
    Logspace(super::spec::SpaceSpec),
}

/// The form of `a` and the span of its value key, or why it has none or several.
pub(crate) fn source(a: &AxisSpec) -> Result<(Source<'_>, Range<usize>), String> {
    let mut found = Vec::new();
    if let Some(v) = &a.values {
        found.push((Source::List(v.get_ref()), v.span()));
    }
    if let Some(r) = &a.range {
        found.push((Source::Range(*r.get_ref()), r.span()));
    }
    if let Some(l) = &a.linspace {
        found.push((Source::Linspace(*l.get_ref()), l.span()));
    }
    if let Some(l) = &a.logspace {
        found.push((Source::Logspace(*l.get_ref()), l.span()));
    }
    match found.len() {
        1 => Ok(found.pop().expect("one")),
        n => Err(format!(
            "axis '{}' gives {n} of `values`, `range`, `linspace`, `logspace`; give exactly one",
            a.param.get_ref()
        )),
    }
}

/// The number of values of an axis, computed without generating them; or what is wrong.
pub(crate) fn count(s: &Source<'_>) -> Result<u64, String> {
    let finite = |what: &str, v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(format!("{what} must be finite, got {v}"))
        }
    };
    match s {
        Source::List(v) => Ok(v.len() as u64),
        Source::Range(r) => {
            finite("range start", r.start)?;
            finite("range stop", r.stop)?;
            finite("range step", r.step)?;
            if r.step <= 0.0 {
                return Err(format!(
                    "range step = {} must be > 0; for a descending axis give `values` in that order",
                    r.step
                ));
            }
            let steps = (r.stop - r.start) / r.step;
            if steps < -0.5 {
                return Err(format!(
                    "range from {} with step {} never reaches stop = {}; stop must be ≥ start",
                    r.start, r.step, r.stop
                ));
            }
            // Inclusive stop, within half a step; saturates for absurd step counts,
            // which the cap then refuses.
            Ok(((steps + 0.5).floor() as u64).saturating_add(1))
        }
        Source::Linspace(l) => {
            finite("linspace start", l.start)?;
            finite("linspace stop", l.stop)?;
            Ok(l.num)
        }
        Source::Logspace(l) => {
            if !(l.start.is_finite() && l.start > 0.0 && l.stop.is_finite() && l.stop > 0.0) {
                return Err(format!(
                    "logspace start = {} and stop = {} must be finite and > 0: they are the end values themselves, not exponents",
                    l.start, l.stop
                ));
            }
            Ok(l.num)
        }
    }
}

/// The values of an axis whose [`count`] is `n` (already checked against the cap).
pub(crate) fn values(s: &Source<'_>, n: u64) -> Vec<(Value, Option<Range<usize>>)> {
    let n = n as usize;
    let last = n.saturating_sub(1).max(1) as f64;
    let num = |x: f64| (Value::Num(x), None);
    match s {
        Source::List(v) => v
            .iter()
            .map(|x| {
                let value = match x.get_ref() {
                    AxisValueSpec::Num(x) => Value::Num(*x),
                    AxisValueSpec::Word(w) => Value::Word(w.clone()),
                };
                (value, Some(x.span()))
            })
            .collect(),
        // Multiplication, not accumulation: no drift over long ranges.
        Source::Range(r) => (0..n).map(|i| num(r.start + i as f64 * r.step)).collect(),
        Source::Linspace(l) => (0..n)
            .map(|i| {
                if i + 1 == n && n > 1 {
                    num(l.stop)
                } else {
                    // One division last: exact at the ends and for decimal grids.
                    let i = i as f64;
                    num((l.start * (last - i) + l.stop * i) / last)
                }
            })
            .collect(),
        Source::Logspace(l) => (0..n)
            .map(|i| {
                if i + 1 == n && n > 1 {
                    num(l.stop)
                } else {
                    num(l.start * (l.stop / l.start).powf(i as f64 / last))
                }
            })
            .collect(),
    }
}

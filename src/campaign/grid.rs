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
    pub values: Vec<Values>,
    /// Number of grid points (product of the lengths, or the common length of a zip).
    pub points: u64,
    /// Run id of the grid's first run; its runs are `first_run..first_run + points × samples`.
    pub first_run: u64,
}

impl Grid {
    /// The value index of each of the grid's axes at `point` (< `points`).
    pub fn indices(&self, point: u64) -> Vec<u64> {
        match self.mode {
            GridMode::Zip => vec![point; self.values.len()],
            GridMode::Product => {
                let mut rest = point;
                let mut index = vec![0u64; self.values.len()];
                for (a, v) in self.values.iter().enumerate().rev() {
                    let n = v.len();
                    index[a] = rest % n;
                    rest /= n;
                }
                index
            }
        }
    }

    /// The point whose axis `j` is at value `i` and every other axis at its first value
    /// (in a zip, every axis moves with it).
    pub fn point_with(&self, j: usize, i: u64) -> u64 {
        match self.mode {
            GridMode::Zip => i,
            GridMode::Product => {
                let stride: u64 = self.values[j + 1..].iter().map(Values::len).product();
                i * stride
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

/// The values of an axis, stored by their definition and evaluated per index, so that an
/// axis of 2³² values costs a few words. A list written in the file is kept as given.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// Values listed in the file (or the union of an axis over several grids).
    List(Vec<Value>),
    /// `start + i·step`, `i < n`.
    Range {
        /// First value.
        start: f64,
        /// Increment.
        step: f64,
        /// Number of values.
        n: u64,
    },
    /// `n` evenly spaced values from `start` to `stop`, both included.
    Linspace {
        /// First value.
        start: f64,
        /// Last value.
        stop: f64,
        /// Number of values.
        n: u64,
    },
    /// `n` geometrically spaced values from `start` to `stop`, both included.
    Logspace {
        /// First value (> 0).
        start: f64,
        /// Last value (> 0).
        stop: f64,
        /// Number of values.
        n: u64,
    },
}

impl Values {
    /// Number of values.
    pub fn len(&self) -> u64 {
        match self {
            Values::List(v) => v.len() as u64,
            Values::Range { n, .. } | Values::Linspace { n, .. } | Values::Logspace { n, .. } => *n,
        }
    }

    /// True when there is no value (never for a built campaign: empty axes are refused).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Value `i` (< [`Values::len`]).
    pub fn get(&self, i: u64) -> Value {
        assert!(
            i < self.len(),
            "axis value {i} out of range 0..{}",
            self.len()
        );
        match self {
            Values::List(v) => v[i as usize].clone(),
            Values::Range { start, step, .. } => Value::Num(range_at(*start, *step, i)),
            Values::Linspace { start, stop, n } => Value::Num(linspace_at(*start, *stop, *n, i)),
            Values::Logspace { start, stop, n } => Value::Num(logspace_at(*start, *stop, *n, i)),
        }
    }

    /// The values in order, evaluated one at a time.
    pub fn iter(&self) -> impl Iterator<Item = Value> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }

    /// True for a list (its values came from the file, each with its own span).
    pub fn is_list(&self) -> bool {
        matches!(self, Values::List(_))
    }
}

/// `(n - 1)` as the divisor of a space, 1 for a one-value space.
fn last(n: u64) -> f64 {
    n.saturating_sub(1).max(1) as f64
}

/// Multiplication, not accumulation: no drift over long ranges.
fn range_at(start: f64, step: f64, i: u64) -> f64 {
    start + i as f64 * step
}

/// One division last: exact at the ends and for decimal grids.
fn linspace_at(start: f64, stop: f64, n: u64, i: u64) -> f64 {
    if i + 1 == n && n > 1 {
        stop
    } else {
        let (last, i) = (last(n), i as f64);
        (start * (last - i) + stop * i) / last
    }
}

fn logspace_at(start: f64, stop: f64, n: u64, i: u64) -> f64 {
    if i + 1 == n && n > 1 {
        stop
    } else {
        start * (stop / start).powf(i as f64 / last(n))
    }
}

/// The values of an axis whose [`count`] is `n` (already checked against the cap).
pub(crate) fn values(s: &Source<'_>, n: u64) -> Values {
    match s {
        Source::List(v) => Values::List(
            v.iter()
                .map(|x| match x.get_ref() {
                    AxisValueSpec::Num(x) => Value::Num(*x),
                    AxisValueSpec::Word(w) => Value::Word(w.clone()),
                })
                .collect(),
        ),
        Source::Range(r) => Values::Range {
            start: r.start,
            step: r.step,
            n,
        },
        Source::Linspace(l) => Values::Linspace {
            start: l.start,
            stop: l.stop,
            n,
        },
        Source::Logspace(l) => Values::Logspace {
            start: l.start,
            stop: l.stop,
            n,
        },
    }
}

/// The span of list value `i` of `s`, when `s` is a list.
pub(crate) fn value_span(s: &Source<'_>, i: u64) -> Option<Range<usize>> {
    match s {
        Source::List(v) => v.get(i as usize).map(toml::Spanned::span),
        _ => None,
    }
}

/// Whether neighbouring values of a generated axis are far enough apart that rounding
/// cannot make two of them equal: each value is within a few ulp of its exact position,
/// so a spacing of more than 8 ulp of the largest magnitude keeps them distinct. Lists are
/// checked value by value instead, and always pass here.
pub(crate) fn resolvable(v: &Values) -> bool {
    let ulps = |spacing: f64, magnitude: f64| spacing.abs() > 8.0 * f64::EPSILON * magnitude;
    match *v {
        Values::List(_) => true,
        Values::Range { start, step, n } => {
            let end = range_at(start, step, n - 1);
            ulps(step, start.abs().max(end.abs()))
        }
        Values::Linspace { start, stop, n } => {
            ulps((stop - start) / last(n), start.abs().max(stop.abs()))
        }
        // Neighbours differ by the factor (stop/start)^(1/(n-1)).
        Values::Logspace { start, stop, n } => ulps((stop / start).ln() / last(n), 1.0),
    }
}

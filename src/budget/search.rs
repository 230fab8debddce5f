//! The first crossing of a pass/fail response in δ ≥ 0: geometric bracketing from a start
//! scale, bisection to a relative precision, then checks that the response is monotone.
//!
//! `pass(δ)` is assumed true at δ = 0 (the caller checks the nominal). Checks: a few points
//! inside `(0, lo]` (a failure there means the bracket jumped over an earlier crossing:
//! the search goes back to it, so the result is the first crossing found), and two points
//! past the failure (a pass there means the budget holds again beyond it). Either makes
//! [`Found::monotone`] false. The search knows nothing of runs; every `pass` call is one
//! probe, and a value is never probed twice.

/// How the search moves.
#[derive(Debug, Clone, Copy)]
pub struct SearchOptions {
    /// The first δ probed (> 0).
    pub start: f64,
    /// Bracketing factor (> 1).
    pub growth: f64,
    /// Bisection stops when `hi − lo ≤ precision · lo`.
    pub precision: f64,
    /// Growth (or shrink) steps before giving up: the response never fails (or never
    /// passes) within `start · growth^±steps`.
    pub max_steps: u32,
    /// Points checked inside `(0, lo]`.
    pub checks: usize,
}

impl SearchOptions {
    /// Factor 2, 40 steps (about 10¹² either way), 4 interior checks.
    pub fn new(start: f64, precision: f64) -> Self {
        Self {
            start,
            growth: 2.0,
            precision,
            max_steps: 40,
            checks: 4,
        }
    }
}

/// What the search found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Found {
    /// The largest δ seen to pass below the first crossing (0 when none passes).
    pub tolerance: f64,
    /// The smallest δ seen to fail above it; `None` when nothing failed (unbounded).
    pub failed_at: Option<f64>,
    /// False when a check found the response non-monotone.
    pub monotone: bool,
    /// Distinct δ probed.
    pub probes: usize,
}

/// The probes made so far, each δ once.
struct Probes<'a> {
    pass: &'a mut dyn FnMut(f64) -> bool,
    seen: Vec<(f64, bool)>,
}

impl Probes<'_> {
    fn at(&mut self, d: f64) -> bool {
        if let Some(&(_, p)) = self.seen.iter().find(|(x, _)| *x == d) {
            return p;
        }
        let p = (self.pass)(d);
        self.seen.push((d, p));
        p
    }

    fn largest_pass_below(&self, d: f64) -> Option<f64> {
        (self.seen.iter())
            .filter(|&&(x, p)| p && x < d)
            .map(|&(x, _)| x)
            .reduce(f64::max)
    }
}

/// Why there is no bracket.
enum NoBracket {
    /// Everything up to this δ passed.
    Unbounded(f64),
    /// Everything down to this δ failed.
    NoPass(f64),
}

fn shrink_from(o: &SearchOptions, pr: &mut Probes, mut hi: f64) -> Result<(f64, f64), NoBracket> {
    for _ in 0..o.max_steps {
        let d = hi / o.growth;
        if pr.at(d) {
            return Ok((d, hi));
        }
        hi = d;
    }
    Err(NoBracket::NoPass(hi))
}

fn bracket(o: &SearchOptions, pr: &mut Probes) -> Result<(f64, f64), NoBracket> {
    if !pr.at(o.start) {
        return shrink_from(o, pr, o.start);
    }
    let mut lo = o.start;
    for _ in 0..o.max_steps {
        let d = lo * o.growth;
        if !pr.at(d) {
            return Ok((lo, d));
        }
        lo = d;
    }
    Err(NoBracket::Unbounded(lo))
}

fn bisect(o: &SearchOptions, pr: &mut Probes, mut lo: f64, mut hi: f64) -> (f64, f64) {
    while hi - lo > o.precision * lo {
        let mid = 0.5 * (lo + hi);
        if pr.at(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo, hi)
}

/// The first crossing of `pass` (see the [module docs](self)).
pub fn search(o: &SearchOptions, pass: &mut dyn FnMut(f64) -> bool) -> Found {
    let mut pr = Probes {
        pass,
        seen: Vec::new(),
    };
    let done = |pr: &Probes, tolerance, failed_at, monotone| Found {
        tolerance,
        failed_at,
        monotone,
        probes: pr.seen.len(),
    };
    let (mut lo, mut hi) = match bracket(o, &mut pr) {
        Ok(b) => b,
        Err(NoBracket::Unbounded(lo)) => return done(&pr, lo, None, true),
        Err(NoBracket::NoPass(hi)) => return done(&pr, 0.0, Some(hi), true),
    };
    let mut monotone = true;
    for _round in 0..3 {
        (lo, hi) = bisect(o, &mut pr, lo, hi);
        let n = o.checks + 1;
        let inside = (1..n).map(|k| lo * k as f64 / n as f64);
        let Some(fail) = inside.into_iter().find(|&d| !pr.at(d)) else {
            break;
        };
        monotone = false;
        match pr.largest_pass_below(fail) {
            Some(p) => (lo, hi) = (p, fail),
            None => match shrink_from(o, &mut pr, fail) {
                Ok(b) => (lo, hi) = b,
                Err(_) => return done(&pr, 0.0, Some(fail), false),
            },
        }
    }
    for k in 1..=2 {
        if pr.at(hi * o.growth.powi(k)) {
            monotone = false;
        }
    }
    done(&pr, lo, Some(hi), monotone)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_monotone_step_is_found_within_the_precision() {
        let mut pass = |d: f64| d <= 0.37;
        let f = search(&SearchOptions::new(1e-3, 1e-3), &mut pass);
        assert!(f.monotone);
        assert!(
            f.tolerance <= 0.37 && f.tolerance >= 0.37 * (1.0 - 1e-3),
            "{f:?}"
        );
        assert!(f.failed_at.unwrap() > 0.37);
        // From above: the bracket shrinks instead.
        let f = search(&SearchOptions::new(10.0, 1e-3), &mut pass);
        assert!((f.tolerance - 0.37).abs() <= 0.37e-3, "{f:?}");
    }

    #[test]
    fn a_pass_past_the_first_crossing_is_flagged_and_the_first_crossing_kept() {
        let mut pass = |d: f64| !(0.15..0.3).contains(&d) && d < 1.0;
        let f = search(&SearchOptions::new(1e-3, 1e-3), &mut pass);
        assert!(!f.monotone);
        assert!((f.tolerance - 0.15).abs() <= 0.15e-3, "{f:?}");
    }

    #[test]
    fn a_crossing_the_bracket_jumped_over_is_found_by_the_interior_checks() {
        // 0.25 and 0.5 pass, 1.0 fails: the hole (0.3, 0.45) lies inside the bracket.
        let mut pass = |d: f64| !(0.3..0.45).contains(&d) && d < 0.9;
        let f = search(&SearchOptions::new(0.25, 1e-3), &mut pass);
        assert!(!f.monotone);
        assert!((f.tolerance - 0.3).abs() <= 0.3e-3, "{f:?}");
    }

    #[test]
    fn no_failure_is_unbounded_and_no_pass_is_zero() {
        let f = search(&SearchOptions::new(1.0, 1e-2), &mut |_| true);
        assert_eq!(f.failed_at, None);
        let f = search(&SearchOptions::new(1.0, 1e-2), &mut |_| false);
        assert_eq!(f.tolerance, 0.0);
    }
}

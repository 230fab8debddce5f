//! Default tolerances: the rule each metrics column gets when no user rule matches it.
//!
//! The rule language (patterns, `exact | ignore | rel X[, abs Y]`, `[compare]` tables) is
//! [`crate::tolerance`], below both the campaign and the golden data; what the defaults
//! are depends on the column registry, so they live here, above [`crate::dataset`].

pub use crate::tolerance::*;

use crate::dataset::columns::declarations;
use crate::dataset::{METRICS, ToleranceClass};

/// The rule text of a default tolerance class.
///
/// - Timing and free text are ignored (`status` carries the outcome, not `message`).
/// - Similarity errors (`nrmse_*`, `max_err_*`, `asd_ratio_*`) sit at round-off (~1e-14)
///   for a similar model, where only an absolute bound makes sense, and are O(1) for a
///   distorted one, where a relative bound does: `abs 1e-12, rel 1e-9`.
/// - Identifiers, inputs, words, counters and flags are exact.
/// - Physical values (peaks, rms, ...) have any magnitude: `rel 1e-9`, far above the
///   1e-15 that reordered floating-point sums cause, far below any modelling change.
pub fn class_rule(class: ToleranceClass) -> &'static str {
    match class {
        ToleranceClass::Timing | ToleranceClass::Ignore => "ignore",
        ToleranceClass::Similarity => "rel 1e-9, abs 1e-12",
        ToleranceClass::Exact => "exact",
        ToleranceClass::Physical => "rel 1e-9",
    }
}

/// The built-in rules, tried after every user rule: one per column the metrics registry
/// ([`METRICS`]) declares, its pattern with the tolerance of its class, timing columns
/// first, then `*: rel 1e-9` for columns of older datasets.
pub fn default_rules() -> Vec<Rule> {
    let declared = declarations(METRICS).map(|c| (c.tolerance, c.pattern()));
    let (timing, rest): (Vec<_>, Vec<_>) =
        declared.partition(|(class, _)| *class == ToleranceClass::Timing);
    let mut text: Vec<String> = Vec::new();
    for (class, pattern) in timing.into_iter().chain(rest) {
        let rule = format!("{pattern}: {}", class_rule(class));
        if !text.contains(&rule) {
            text.push(rule);
        }
    }
    text.push(format!("*: {}", class_rule(ToleranceClass::Physical)));
    // A default `rel` rule means abs 0: nothing after it could lend an abs.
    text.iter()
        .map(|t| Rule {
            abs_inherited: false,
            ..Rule::parse(t, "default").expect("built-in rules parse")
        })
        .collect()
}

/// An ordered list of rules; the first that matches a column decides.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerances {
    /// User rules first, then [`default_rules`].
    pub rules: Vec<Rule>,
}

impl Tolerances {
    /// `user` rules in order, followed by the defaults.
    pub fn new(user: Vec<Rule>) -> Self {
        let mut rules = user;
        rules.extend(default_rules());
        Self { rules }
    }

    /// The rule for column `name` (the final default `*` matches everything). A `rel X`
    /// rule without `abs` takes the absolute part of the next rule that matches.
    pub fn rule_for(&self, name: &str) -> Rule {
        let mut matching = self.rules.iter().filter(|r| r.matches(name));
        let first = matching.next().expect("the default rules end with '*'");
        let mut rule = first.clone();
        if let Tolerance::Within { abs, .. } = &mut rule.tolerance
            && first.abs_inherited
        {
            *abs = matching
                .find_map(|r| match r.tolerance {
                    Tolerance::Within { abs, .. } if !r.abs_inherited => Some(abs),
                    _ => None,
                })
                .unwrap_or(0.0);
            rule.abs_inherited = false;
        }
        rule
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_the_metric_families() {
        let t = Tolerances::new(vec![
            Rule::parse("nrmse_phi: rel 1e-3", "t").unwrap(),
            Rule::parse("nrmse_x2: rel 1e-3, abs 0", "t").unwrap(),
        ]);
        // `rel` alone keeps the default abs 1e-12 of nrmse_* (class Similarity); `abs 0`
        // drops it.
        assert_eq!(
            t.rule_for("nrmse_phi").tolerance,
            Tolerance::Within {
                abs: 1e-12,
                rel: 1e-3
            }
        );
        assert_eq!(
            t.rule_for("nrmse_x2").tolerance,
            Tolerance::Within {
                abs: 0.0,
                rel: 1e-3
            }
        );
        assert_eq!(
            t.rule_for("nrmse_x").tolerance,
            Tolerance::Within {
                abs: 1e-12,
                rel: 1e-9
            }
        );
        assert_eq!(t.rule_for("wall_time_s").tolerance, Tolerance::Ignore);
        assert_eq!(t.rule_for("steps").tolerance, Tolerance::Exact);
        assert_eq!(
            t.rule_for("peak_model_x").tolerance,
            Tolerance::Within {
                abs: 0.0,
                rel: 1e-9
            }
        );
    }
}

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
    text.iter()
        .map(|t| Rule::parse(t, "default").expect("built-in rules parse"))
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

    /// The rule for column `name` (the final default `*` matches everything).
    pub fn rule_for(&self, name: &str) -> &Rule {
        self.rules
            .iter()
            .find(|r| r.matches(name))
            .expect("the default rules end with '*'")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_the_metric_families() {
        let t = Tolerances::new(vec![Rule::parse("nrmse_phi: rel 1e-3", "t").unwrap()]);
        assert_eq!(
            t.rule_for("nrmse_phi").tolerance,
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

//! Derived parameters: a parameter set on every run as a multiple of another one, or of
//! the value the scaling laws give a `model.*` parameter.
//!
//! Sources are never themselves derived (the campaign refuses it), so the rules do not
//! depend on their order. Rules with `of` are applied first, after the axes and draws;
//! `law` rules follow, so a law value sees the derived prototype gains.

use super::Params;

/// Where a derived parameter takes its value from.
#[derive(Debug, Clone, PartialEq)]
pub enum DerivedSource {
    /// Another parameter path, after the run's axes and draws are applied.
    Param(String),
    /// The scaling-law value of the derived `model.*` parameter itself.
    Law,
}

/// One `[derived]` rule: `param = times × source`.
#[derive(Debug, Clone, PartialEq)]
pub struct Derived {
    /// The parameter that is set.
    pub param: String,
    /// What it is a multiple of.
    pub source: DerivedSource,
    /// The factor.
    pub times: f64,
}

/// Applies `rules` to `p` in place.
pub fn apply(rules: &[Derived], p: &mut Params) {
    let of: Vec<Option<f64>> = rules
        .iter()
        .map(|r| match &r.source {
            DerivedSource::Param(s) => match p.get(s) {
                Some(super::Value::Num(v)) => Some(v),
                _ => None,
            },
            DerivedSource::Law => None,
        })
        .collect();
    for (r, v) in rules.iter().zip(of) {
        if let Some(v) = v {
            p.set(&r.param, r.times * v);
        }
    }
    for r in rules.iter().filter(|r| r.source == DerivedSource::Law) {
        // No law value means the parameters make no scenario; setup will say why.
        if let Some(v) = p.law_value(&r.param) {
            p.set(&r.param, r.times * v);
        }
    }
}

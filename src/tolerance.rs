//! Tolerances: which columns are compared, and how closely.
//!
//! A rule is one line of text, the same on the command line and in a file:
//!
//! ```text
//! PATTERN: exact | ignore | rel X[, abs Y]
//! nrmse_*: rel 1e-6, abs 1e-12
//! ```
//!
//! `rel X` alone keeps the absolute part of the rule the column would fall to otherwise
//! (`nrmse_*: rel 0.5` is `rel 0.5, abs 1e-12`, the default abs of `nrmse_*`); write
//! `abs 0` to drop it.
//!
//! `PATTERN` is a column name in which `*` matches any run of characters. Rules are tried
//! in order and the first match wins: command-line rules, then a tolerances file, then
//! the rules recorded with the golden data, then the defaults each column declares
//! (`golden::tolerance::default_rules`). In a TOML file (a
//! campaign or a separate file) the rules are a `[compare]` table:
//!
//! ```toml
//! [compare]
//! tolerances = ["nrmse_*: rel 1e-6, abs 1e-12", "peak_*: rel 1e-6"]
//! ```
//!
//! Errors point at `file:line:col`, inside the rule string where the mistake is.

use serde::Deserialize;
use std::fmt;
use toml::Spanned;

use crate::config::{ConfigError, Locator};

/// How one column is compared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tolerance {
    /// Not compared (timing, free text).
    Ignore,
    /// Equal bit for bit (NaN equals NaN).
    Exact,
    /// `|new − golden| ≤ abs + rel·|golden|`; NaN equals NaN, ±inf must match exactly.
    Within {
        /// Absolute part, in the column's unit, ≥ 0.
        abs: f64,
        /// Relative part, ≥ 0.
        rel: f64,
    },
}

impl Tolerance {
    /// The allowed |new − golden| for a golden value `golden` (0 for [`Tolerance::Exact`]).
    pub fn allowed(&self, golden: f64) -> f64 {
        match *self {
            Tolerance::Within { abs, rel } => abs + rel * golden.abs(),
            _ => 0.0,
        }
    }

    /// Whether `new` passes against `golden`.
    pub fn accepts(&self, golden: f64, new: f64) -> bool {
        match *self {
            Tolerance::Ignore => true,
            Tolerance::Exact => {
                golden.to_bits() == new.to_bits() || golden.is_nan() && new.is_nan()
            }
            Tolerance::Within { .. } => {
                if golden.is_nan() || new.is_nan() {
                    golden.is_nan() && new.is_nan()
                } else if golden.is_infinite() || new.is_infinite() {
                    golden == new
                } else {
                    (new - golden).abs() <= self.allowed(golden)
                }
            }
        }
    }
}

impl fmt::Display for Tolerance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Tolerance::Ignore => f.write_str("ignore"),
            Tolerance::Exact => f.write_str("exact"),
            Tolerance::Within { abs, rel } => match (rel > 0.0, abs > 0.0) {
                (true, true) => write!(f, "rel {rel:e}, abs {abs:e}"),
                (false, true) => write!(f, "abs {abs:e}"),
                _ => write!(f, "rel {rel:e}"),
            },
        }
    }
}

/// One rule: a column pattern and its tolerance.
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    /// Column name with `*` globs.
    pub pattern: String,
    /// How matching columns are compared.
    pub tolerance: Tolerance,
    /// Where the rule came from (`file:line:col`, `--tolerance`, `golden.json`, `default`),
    /// so a report can say why a column was held to a bound.
    pub origin: String,
    /// True for `rel X` without `abs`: the absolute part is that of the rule the column
    /// would fall to otherwise (e.g. the default `abs 1e-12` of `nrmse_*`), not 0.
    pub abs_inherited: bool,
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.pattern, self.tolerance)
    }
}

/// A rule that does not parse: the byte offset in the rule text and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RuleError {
    /// Byte offset of the mistake in the rule text.
    pub offset: usize,
    /// What is wrong and how to write it.
    pub message: String,
}

const SYNTAX: &str =
    "write PATTERN: exact | ignore | rel X[, abs Y], e.g. 'nrmse_*: rel 1e-6, abs 1e-12'";

fn err(offset: usize, message: String) -> RuleError {
    RuleError { offset, message }
}

/// Checks the column pattern `raw` (the text before the colon) and returns it trimmed.
fn parse_pattern(raw: &str) -> Result<&str, RuleError> {
    let pattern = raw.trim();
    let p_at = raw.len() - raw.trim_start().len();
    if pattern.is_empty() {
        return Err(err(p_at, format!("empty column pattern; {SYNTAX}")));
    }
    if let Some(i) = pattern.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '*')) {
        return Err(err(
            p_at + i,
            format!(
                "'{}' cannot appear in a column pattern: use letters, digits, '_' and '*'",
                &pattern[i..].chars().next().unwrap_or(' ')
            ),
        ));
    }
    Ok(pattern)
}

/// The tolerance words of a rule as they are read, before they become a [`Tolerance`].
#[derive(Default)]
struct Spec {
    abs: Option<f64>,
    rel: Option<f64>,
    word: Option<Tolerance>,
}

impl Spec {
    /// Reads one comma-separated item of `text`, which starts at byte `base`.
    fn read_item(&mut self, text: &str, item: &str, base: usize) -> Result<(), RuleError> {
        // Each word with its byte offset in `text`.
        let words: Vec<(usize, &str)> = item
            .split_whitespace()
            .map(|w| (base + (w.as_ptr() as usize - item.as_ptr() as usize), w))
            .collect();
        let end = base + item.len();
        let Some(&(start, key)) = words.first() else {
            return Err(err(end, format!("empty tolerance; {SYNTAX}")));
        };
        match (key, words.get(1), words.get(2)) {
            ("exact" | "ignore", None, _) => {
                if self.word.is_some() || self.abs.is_some() || self.rel.is_some() {
                    return Err(err(start, format!("'{key}' stands alone; {SYNTAX}")));
                }
                self.word = Some(if key == "exact" {
                    Tolerance::Exact
                } else {
                    Tolerance::Ignore
                });
                Ok(())
            }
            ("rel" | "abs", value, extra) => self.read_bound(start, end, key, value, extra),
            _ => Err(err(
                start,
                format!(
                    "unknown tolerance '{}'; {SYNTAX}",
                    &text[start..end].trim_end()
                ),
            )),
        }
    }

    /// Reads `rel X` or `abs X` (`key` at `start`, the item ending at `end`).
    fn read_bound(
        &mut self,
        start: usize,
        end: usize,
        key: &str,
        value: Option<&(usize, &str)>,
        extra: Option<&(usize, &str)>,
    ) -> Result<(), RuleError> {
        if self.word.is_some() {
            return Err(err(
                start,
                format!("'{key}' cannot follow exact or ignore; {SYNTAX}"),
            ));
        }
        let Some(&(v_at, v)) = value else {
            return Err(err(
                end,
                format!("'{key}' needs a number, e.g. '{key} 1e-9'"),
            ));
        };
        let x = v
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x >= 0.0)
            .ok_or_else(|| {
                err(
                    v_at,
                    format!("'{v}' is not a tolerance; give a finite number ≥ 0, e.g. 1e-9"),
                )
            })?;
        if let Some(&(e_at, e)) = extra {
            return Err(err(
                e_at,
                format!("unexpected '{e}'; separate tolerances with ','"),
            ));
        }
        let slot = if key == "rel" {
            &mut self.rel
        } else {
            &mut self.abs
        };
        if slot.replace(x).is_some() {
            return Err(err(start, format!("'{key}' is given twice")));
        }
        Ok(())
    }

    fn tolerance(self) -> Tolerance {
        match self.word {
            Some(t) => t,
            None => Tolerance::Within {
                abs: self.abs.unwrap_or(0.0),
                rel: self.rel.unwrap_or(0.0),
            },
        }
    }
}

impl Rule {
    /// Parses `PATTERN: SPEC` (see the [module](self)); `origin` is kept for reports.
    pub fn parse(text: &str, origin: impl Into<String>) -> Result<Self, RuleError> {
        let Some(colon) = text.find(':') else {
            return Err(err(
                text.len(),
                format!("missing ':' after the column pattern; {SYNTAX}"),
            ));
        };
        let pattern = parse_pattern(&text[..colon])?;
        let mut spec = Spec::default();
        let mut base = colon + 1;
        for item in text[colon + 1..].split(',') {
            spec.read_item(text, item, base)?;
            base += item.len() + 1;
        }
        let abs_inherited = spec.word.is_none() && spec.abs.is_none() && spec.rel.is_some();
        Ok(Rule {
            pattern: pattern.to_string(),
            tolerance: spec.tolerance(),
            origin: origin.into(),
            abs_inherited,
        })
    }

    /// Whether the rule applies to column `name`.
    pub fn matches(&self, name: &str) -> bool {
        glob_match(&self.pattern, name)
    }
}

/// `*`-glob match of a whole name: `*` matches any run of characters, including none.
pub fn glob_match(pattern: &str, name: &str) -> bool {
    let (p, n) = (pattern.as_bytes(), name.as_bytes());
    let (mut i, mut j) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while j < n.len() {
        if i < p.len() && p[i] == b'*' {
            star = Some((i, j));
            i += 1;
        } else if i < p.len() && p[i] == n[j] {
            i += 1;
            j += 1;
        } else if let Some((si, sj)) = star {
            // Let the last star swallow one more character and retry.
            i = si + 1;
            j = sj + 1;
            star = Some((si, sj + 1));
        } else {
            return false;
        }
    }
    p[i..].iter().all(|&c| c == b'*')
}

/// The `[compare]` table of a campaign or tolerances file. Other tables are skipped, so
/// a campaign file can be read as it is.
#[derive(Debug, Deserialize)]
struct CompareFile {
    compare: Option<CompareSpec>,
}

/// `[compare]`: how `dfsim compare` judges this campaign's metrics.
#[derive(Debug, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CompareSpec {
    /// Rules in order, first match wins: `["nrmse_*: rel 1e-6, abs 1e-12", ...]`.
    #[schemars(with = "Vec<String>")]
    pub tolerances: Vec<Spanned<String>>,
}

/// The rules of the `[compare]` table in TOML `text` (none without the table); `file`
/// names the file in errors, which point at `file:line:col` inside the rule.
pub fn rules_from_toml(text: &str, file: &str) -> Result<Vec<Rule>, ConfigError> {
    let loc = Locator { file, text };
    let spec: CompareFile = toml::from_str(text)
        .map_err(|e| loc.error(e.span(), e.message().trim_end().to_string()))?;
    let Some(spec) = spec.compare else {
        return Ok(Vec::new());
    };
    let mut rules = Vec::with_capacity(spec.tolerances.len());
    for s in &spec.tolerances {
        let span = s.span();
        // Inside a plain quoted string the rule's bytes are the file's, one past the quote.
        let raw = &text[span.clone()];
        let inner = raw.len() >= 2 && &raw[1..raw.len() - 1] == s.get_ref();
        let origin = loc.error(Some(span.clone()), "");
        let origin = format!("{}:{}:{}", origin.file, origin.line, origin.col);
        let rule = Rule::parse(s.get_ref(), origin).map_err(|e| {
            let at = if inner {
                span.start + 1 + e.offset
            } else {
                span.start
            };
            loc.error(Some(at..at), e.message)
        })?;
        rules.push(rule);
    }
    Ok(rules)
}

/// Rules given on the command line, one per `--tolerance`; errors read
/// `--tolerance:N:COL` for the N-th flag.
pub fn rules_from_args(args: &[String]) -> Result<Vec<Rule>, ConfigError> {
    args.iter()
        .enumerate()
        .map(|(i, a)| {
            Rule::parse(a, "--tolerance").map_err(|e| ConfigError {
                file: "--tolerance".into(),
                line: i + 1,
                col: a[..e.offset.min(a.len())].chars().count() + 1,
                message: e.message,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs_match_whole_names() {
        assert!(glob_match("nrmse_*", "nrmse_x"));
        assert!(glob_match("nrmse_*", "nrmse_"));
        assert!(!glob_match("nrmse_*", "max_err_x"));
        assert!(glob_match("*_x", "peak_model_x"));
        assert!(!glob_match("*_x", "peak_x1"));
        assert!(glob_match("a*b*c", "aXbYbZc"));
        assert!(!glob_match("a*b*c", "aXbYbZ"));
        assert!(glob_match("*", ""));
        assert!(glob_match("steps", "steps"));
        assert!(!glob_match("steps", "steps_s"));
        assert!(glob_match("**x", "x"));
    }

    #[test]
    fn rules_parse() {
        let r = Rule::parse("nrmse_*: rel 1e-6, abs 1e-12", "t").unwrap();
        assert_eq!(r.pattern, "nrmse_*");
        assert_eq!(
            r.tolerance,
            Tolerance::Within {
                abs: 1e-12,
                rel: 1e-6
            }
        );
        assert_eq!(
            Rule::parse(" steps :exact", "t").unwrap().tolerance,
            Tolerance::Exact
        );
        assert_eq!(
            Rule::parse("x: ignore", "t").unwrap().tolerance,
            Tolerance::Ignore
        );
        assert_eq!(
            Rule::parse("x: abs 0.5", "t").unwrap().tolerance,
            Tolerance::Within { abs: 0.5, rel: 0.0 }
        );
    }

    #[test]
    fn malformed_rules_point_at_the_mistake() {
        let at = |t: &str| Rule::parse(t, "t").unwrap_err().offset;
        assert_eq!(at("nrmse_x rel 1"), 13); // no colon: at the end
        assert_eq!(at(": rel 1"), 0);
        assert_eq!(at("nrmse.x: rel 1"), 5);
        assert_eq!(at("x: rel"), 6);
        assert_eq!(at("x: rel -1"), 7);
        assert_eq!(at("x: rel 1, rel 2"), 10);
        assert_eq!(at("x: exactly"), 3);
        assert_eq!(at("x: exact, rel 1"), 10);
        assert_eq!(at("x: rel 1,"), 9);
        assert_eq!(at("x: rel 1 abs 2"), 9);
    }

    #[test]
    fn values_pass_within_abs_plus_rel() {
        let t = Tolerance::Within {
            abs: 1e-12,
            rel: 1e-9,
        };
        assert!(t.accepts(1.0, 1.0 + 1e-10));
        assert!(!t.accepts(1.0, 1.0 + 1e-8));
        assert!(t.accepts(0.0, 5e-13));
        assert!(t.accepts(f64::NAN, f64::NAN));
        assert!(!t.accepts(f64::NAN, 0.0));
        assert!(t.accepts(f64::INFINITY, f64::INFINITY));
        assert!(!t.accepts(f64::INFINITY, f64::NEG_INFINITY));
        assert!(!t.accepts(1.0, f64::INFINITY));
        assert!(Tolerance::Exact.accepts(f64::NAN, f64::NAN));
        assert!(!Tolerance::Exact.accepts(0.0, -0.0));
    }

    #[test]
    fn toml_errors_point_inside_the_rule() {
        let text = "[campaign]\nname = \"x\"\n\n[compare]\ntolerances = [\n  \"nrmse_*: rel 1e-6\",\n  \"peak_*: rel x\",\n]\n";
        let e = rules_from_toml(text, "c.toml").unwrap_err();
        assert_eq!((e.line, e.col), (7, 16), "{e}");
        assert_eq!(e.file, "c.toml");
        let e = rules_from_toml("[compare]\ntolerances = 3\n", "c.toml").unwrap_err();
        assert_eq!(e.line, 2, "{e}");
        let e = rules_from_toml("[compare]\ntolerance = []\n", "c.toml").unwrap_err();
        assert!(e.message.contains("unknown field"), "{e}");
        let ok = rules_from_toml(text.replace("rel x", "rel 2").as_str(), "c.toml").unwrap();
        assert_eq!(ok[1].origin, "c.toml:7:3");
        assert!(
            rules_from_toml("[campaign]\n", "c.toml")
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn command_line_errors_name_the_flag() {
        let e = rules_from_args(&["x: exact".into(), "y: rel".into()]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--tolerance:2:7: 'rel' needs a number, e.g. 'rel 1e-9'"
        );
    }
}

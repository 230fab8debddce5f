//! The scale-factor table of `dfsim scaling`: every variable's law and value.
//!
//! Rows are data; the text, JSON and CSV renderers return `String`s.

use core::fmt::Write as _;
use core::str::FromStr;

use num_rational::Rational64;
use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};

use super::DimensionError;
use super::analysis::Analysis;
use super::basic_values;
use super::dimension::Dimension;
use super::equations::paper_equations;
use crate::scaling::Factors;

/// Relative tolerance for a constraint such as `λ_x1 = λ_x` to count as met.
const CONSTRAINT_REL_TOL: f64 = 1e-12;

/// A basic factor and its value, as shown in the table's header.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FactorValue {
    /// Factor symbol, e.g. `λ_M`.
    pub symbol: &'static str,
    /// Id of the basic variable it scales.
    pub basic: &'static str,
    /// Symbol of that variable, e.g. `M'`.
    pub basic_symbol: &'static str,
    /// Its value.
    pub value: f64,
}

/// One variable's scale factor.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScalingRow {
    /// Variable id.
    pub id: &'static str,
    /// Variable symbol, e.g. `F'_x`.
    pub variable: &'static str,
    /// Scale factor symbol, e.g. `λ_Fx`.
    pub symbol: &'static str,
    /// Dimension of the variable.
    pub dimension: Dimension,
    /// SI unit of the variable.
    pub unit: &'static str,
    /// The law, e.g. `λ_M·λ_x·λ_t^-2`.
    pub formula: String,
    /// Exponent of each basic factor, as exact rationals.
    #[serde(serialize_with = "serialize_exponents")]
    pub exponents: Vec<(&'static str, Rational64)>,
    /// The law's value for the given factors.
    pub value: f64,
}

/// Exponents as a JSON object `{"λ_M": "1", "λ_t": "-1/2"}`, keeping the basics' order.
fn serialize_exponents<S: Serializer>(
    e: &[(&'static str, Rational64)],
    s: S,
) -> Result<S::Ok, S::Error> {
    let mut map = s.serialize_map(Some(e.len()))?;
    for (k, v) in e {
        map.serialize_entry(k, &v.to_string())?;
    }
    map.end()
}

/// A constraint from the governing equations, evaluated at the table's factors.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConstraintCheck {
    /// E.g. `λ_x1 = λ_x`.
    pub statement: String,
    /// E.g. `eq. (7) term cos φ'_1·ẍ' vs ẍ'_1`.
    pub source: String,
    /// Value of the left side.
    pub lhs: f64,
    /// Value of the right side.
    pub rhs: f64,
    /// Whether the sides agree to a relative 1e-12.
    pub holds: bool,
}

/// How to render a [`ScalingTable`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum OutputFormat {
    /// Aligned columns for a terminal.
    #[default]
    Text,
    /// Pretty-printed JSON.
    Json,
    /// Comma-separated values with a header row.
    Csv,
}

impl FromStr for OutputFormat {
    type Err = DimensionError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "text" => Ok(OutputFormat::Text),
            "json" => Ok(OutputFormat::Json),
            "csv" => Ok(OutputFormat::Csv),
            _ => Err(DimensionError::UnknownFormat {
                name: s.to_string(),
            }),
        }
    }
}

/// Every variable's scale factor for one set of basic factor values.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScalingTable {
    /// The basic factors.
    pub factors: Vec<FactorValue>,
    /// One row per variable, in registry order.
    pub rows: Vec<ScalingRow>,
    /// Constraints the governing equations impose (eq. 7 gives `λ_x1 = λ_x`).
    pub constraints: Vec<ConstraintCheck>,
}

impl ScalingTable {
    /// The table of the standard registry for the paper's four basic factors.
    pub fn new(factors: &Factors) -> Self {
        ScalingTable::with_analysis(&Analysis::standard(), &basic_values(factors))
    }

    /// Whether every constraint of the governing equations holds: a model at factors that
    /// break one is not similar to its prototype, whatever the other factors.
    pub fn all_hold(&self) -> bool {
        self.constraints.iter().all(|c| c.holds)
    }

    /// The table of any analysis; `values` holds one positive value per basic, in order.
    ///
    /// Constraints come from checking [`paper_equations`] with this analysis; equations
    /// whose variables it lacks are skipped.
    pub fn with_analysis(analysis: &Analysis, values: &[f64]) -> Self {
        assert_eq!(
            values.len(),
            analysis.basics().len(),
            "one value per basic factor"
        );
        assert!(
            values.iter().all(|v| v.is_finite() && *v > 0.0),
            "scale factors must be finite and positive"
        );
        let factors = analysis
            .basics()
            .iter()
            .zip(values)
            .map(|(b, v)| FactorValue {
                symbol: b.lambda,
                basic: b.id,
                basic_symbol: b.symbol,
                value: *v,
            })
            .collect();
        let rows = analysis
            .laws()
            .map(|(v, law)| ScalingRow {
                id: v.id,
                variable: v.symbol,
                symbol: v.lambda,
                dimension: v.dimension,
                unit: v.unit,
                formula: law.formula(),
                exponents: law
                    .factors()
                    .iter()
                    .copied()
                    .zip(law.exponents().iter().copied())
                    .collect(),
                value: law.eval(values),
            })
            .collect();
        let constraints = paper_equations()
            .iter()
            .filter_map(|eq| eq.check(analysis).ok())
            .flat_map(|report| report.constraints)
            .map(|c| {
                let (lhs, rhs) = c.sides(values);
                ConstraintCheck {
                    statement: c.statement(),
                    source: c.source(),
                    lhs,
                    rhs,
                    holds: c.holds(values, CONSTRAINT_REL_TOL),
                }
            })
            .collect();
        ScalingTable {
            factors,
            rows,
            constraints,
        }
    }

    /// The row of one variable.
    pub fn row(&self, id: &str) -> Option<&ScalingRow> {
        self.rows.iter().find(|r| r.id == id)
    }

    /// Renders in the chosen format.
    pub fn render(&self, format: OutputFormat) -> String {
        match format {
            OutputFormat::Text => self.to_text(),
            OutputFormat::Json => self.to_json(),
            OutputFormat::Csv => self.to_csv(),
        }
    }

    /// Aligned columns, a header naming the basic factors, and the constraints.
    pub fn to_text(&self) -> String {
        let mut out = String::from("scale factors λ_P = P/P' (model over prototype, eq. (38))\n");
        let basics: Vec<String> = self
            .factors
            .iter()
            .map(|f| {
                format!(
                    "{} = {} ({})",
                    f.symbol,
                    format_value(f.value),
                    f.basic_symbol
                )
            })
            .collect();
        let _ = writeln!(out, "basic factors: {}\n", basics.join(", "));
        let header = ["id", "variable", "factor", "dimension", "law", "value"];
        let cells: Vec<[String; 6]> = self
            .rows
            .iter()
            .map(|r| {
                [
                    r.id.to_string(),
                    r.variable.to_string(),
                    r.symbol.to_string(),
                    r.dimension.to_string(),
                    r.formula.clone(),
                    format_value(r.value),
                ]
            })
            .collect();
        let mut widths = header.map(display_width);
        for row in &cells {
            for (w, c) in widths.iter_mut().zip(row) {
                *w = (*w).max(display_width(c));
            }
        }
        let line = |out: &mut String, row: &[&str]| {
            let mut s = String::new();
            for (i, (c, w)) in row.iter().zip(widths).enumerate() {
                s.push_str(c);
                if i + 1 < row.len() {
                    s.extend(std::iter::repeat_n(' ', w - display_width(c) + 2));
                }
            }
            out.push_str(&s);
            out.push('\n');
        };
        line(&mut out, &header);
        for row in &cells {
            line(&mut out, &row.each_ref().map(String::as_str));
        }
        if !self.constraints.is_empty() {
            out.push_str("\nconstraints from the governing equations:\n");
            for c in &self.constraints {
                let verdict = if c.holds { "holds" } else { "VIOLATED" };
                let _ = writeln!(
                    out,
                    "  {}  ({}): {} vs {}, {}",
                    c.statement,
                    c.source,
                    format_value(c.lhs),
                    format_value(c.rhs),
                    verdict
                );
            }
        }
        out
    }

    /// Pretty JSON of the whole table: factors, rows (exponents as rational strings)
    /// and constraints.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a scaling table always serialises")
    }

    /// CSV, one row per variable, one exponent column per basic factor.
    ///
    /// Constraints are not part of the CSV, which stays one rectangular table.
    pub fn to_csv(&self) -> String {
        let mut head = vec![
            "id",
            "variable",
            "factor",
            "dimension",
            "unit",
            "law",
            "value",
        ];
        head.extend(self.factors.iter().map(|f| f.symbol));
        let mut out = head
            .iter()
            .map(|h| csv_field(h))
            .collect::<Vec<_>>()
            .join(",");
        out.push('\n');
        for r in &self.rows {
            let mut fields = vec![
                csv_field(r.id),
                csv_field(r.variable),
                csv_field(r.symbol),
                csv_field(&r.dimension.to_string()),
                csv_field(r.unit),
                csv_field(&r.formula),
                format!("{:e}", r.value),
            ];
            fields.extend(r.exponents.iter().map(|(_, e)| e.to_string()));
            out.push_str(&fields.join(","));
            out.push('\n');
        }
        out
    }
}

/// Quotes a CSV field when it holds a comma, a quote or a line break (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Columns on a terminal: combining marks (the dot of `φ̇`) take none.
fn display_width(s: &str) -> usize {
    s.chars()
        .filter(|c| !('\u{300}'..='\u{36f}').contains(c))
        .count()
}

/// A value rounded to 12 significant digits, so `0.012500000000000002` reads `0.0125`.
fn format_value(v: f64) -> String {
    let rounded: f64 = format!("{v:.11e}").parse().unwrap_or(v);
    let a = rounded.abs();
    if a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{rounded:e}")
    } else {
        format!("{rounded}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_read_without_round_off() {
        assert_eq!(format_value(0.012500000000000002), "0.0125");
        assert_eq!(format_value(20.000000000000004), "20");
        assert_eq!(format_value(1.5e-6), "1.5e-6");
        assert_eq!(format_value(0.0), "0");
    }

    #[test]
    fn csv_quoting() {
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("x\"y"), "\"x\"\"y\"");
        assert_eq!(csv_field("f'_1x"), "f'_1x");
    }

    #[test]
    fn combining_marks_have_no_width() {
        assert_eq!(display_width("φ̇'"), 2);
        assert_eq!(display_width("ẍ'"), 2);
    }

    #[test]
    fn format_names_parse() {
        assert_eq!("csv".parse::<OutputFormat>(), Ok(OutputFormat::Csv));
        assert!(matches!(
            "xml".parse::<OutputFormat>(),
            Err(DimensionError::UnknownFormat { .. })
        ));
    }
}

//! Budgets: `PATTERN<=VALUE`, a `*`-glob over metric column names and the largest value
//! each matching column may take, resolved once against a campaign's columns.

use super::BudgetError;
use crate::tolerance::glob_match;

/// One `--budget PATTERN<=VALUE`.
#[derive(Debug, Clone, PartialEq)]
pub struct Budget {
    /// A `*`-glob over metric column names (`nrmse_x*`).
    pub pattern: String,
    /// The largest value a matching column may take, in the column's unit.
    pub max: f64,
}

impl std::str::FromStr for Budget {
    type Err = BudgetError;

    fn from_str(text: &str) -> Result<Self, BudgetError> {
        let bad = |reason: &str| BudgetError::Malformed {
            text: text.to_string(),
            reason: reason.to_string(),
        };
        let (pattern, value) = text.split_once("<=").ok_or_else(|| bad("no '<='"))?;
        let pattern = pattern.trim();
        if pattern.is_empty() {
            return Err(bad("the column pattern before '<=' is empty"));
        }
        let max: f64 = value
            .trim()
            .parse()
            .map_err(|_| bad(&format!("'{}' is not a number", value.trim())))?;
        if !max.is_finite() {
            return Err(bad("the limit must be a finite number"));
        }
        Ok(Budget {
            pattern: pattern.to_string(),
            max,
        })
    }
}

impl std::fmt::Display for Budget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}<={}", self.pattern, self.max)
    }
}

/// A column under a budget: its name, its place among the candidates, and its limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    /// The column name.
    pub column: String,
    /// Its index in the candidate list given to [`resolve`].
    pub index: usize,
    /// The largest value it may take (the smallest of the budgets that match it).
    pub max: f64,
}

/// The columns of `candidates` each budget names, in candidate order; a column several
/// budgets match takes the tightest. A budget that matches nothing is an error listing
/// the candidates.
pub fn resolve(budgets: &[Budget], candidates: &[String]) -> Result<Vec<Limit>, BudgetError> {
    if budgets.is_empty() {
        return Err(BudgetError::NoBudget);
    }
    let mut max: Vec<Option<f64>> = vec![None; candidates.len()];
    for b in budgets {
        let mut any = false;
        for (m, c) in max.iter_mut().zip(candidates) {
            if glob_match(&b.pattern, c) {
                any = true;
                *m = Some(m.map_or(b.max, |m| m.min(b.max)));
            }
        }
        if !any {
            return Err(BudgetError::NoColumn {
                pattern: b.pattern.clone(),
                columns: candidates.to_vec(),
            });
        }
    }
    Ok((max.into_iter().enumerate())
        .filter_map(|(index, m)| {
            m.map(|max| Limit {
                column: candidates[index].clone(),
                index,
                max,
            })
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_refuses() {
        let b: Budget = " nrmse_x* <= 1e-2".parse().unwrap();
        assert_eq!((b.pattern.as_str(), b.max), ("nrmse_x*", 1e-2));
        for bad in ["nrmse_x 1e-2", "<=1", "nrmse_x<=one", "nrmse_x<=inf"] {
            assert!(
                matches!(bad.parse::<Budget>(), Err(BudgetError::Malformed { .. })),
                "{bad}"
            );
        }
    }

    #[test]
    fn the_tightest_budget_wins_and_an_empty_match_lists_the_columns() {
        let cols: Vec<String> = ["nrmse_x", "nrmse_x1", "nrmse_y"]
            .map(String::from)
            .to_vec();
        let b = |s: &str| s.parse::<Budget>().unwrap();
        let limits = resolve(&[b("nrmse_x*<=0.1"), b("nrmse_x1<=0.01")], &cols).unwrap();
        let got: Vec<(&str, f64)> = limits.iter().map(|l| (l.column.as_str(), l.max)).collect();
        assert_eq!(got, [("nrmse_x", 0.1), ("nrmse_x1", 0.01)]);
        match resolve(&[b("peak_*<=1")], &cols) {
            Err(BudgetError::NoColumn { columns, .. }) => assert_eq!(columns, cols),
            other => panic!("{other:?}"),
        }
    }
}

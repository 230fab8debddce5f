//! Which runs of a results folder to compute again (`dfsim rerun`): an explicit list, or
//! the K ok rows with the largest value of a metric.
//!
//! The runs themselves go through [`super::Job`] with [`super::RunRequest::run_ids`], from
//! the folder's own record ([`crate::resume::recorded_campaign`]): a run's row depends only
//! on the campaign, its seed and its run_id, so the new rows equal the old ones.

use crate::output::{MetricsTable, OutputError};
use std::path::{Path, PathBuf};

/// The runs a rerun computes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Selection {
    /// These run_ids (`--runs 3,7`).
    Runs(Vec<u64>),
    /// The `k` ok rows with the largest `metric` (`--worst nrmse_x:5`), ties by run_id.
    Worst {
        /// The metric column.
        metric: String,
        /// How many runs.
        k: usize,
    },
}

/// Why the runs to compute again cannot be chosen; each message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum RerunError {
    /// The folder's metrics cannot be read.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// `--runs` is not a list of run_ids.
    #[error("--runs '{given}': expected run_ids separated by commas, e.g. --runs 3,17,42")]
    BadRuns {
        /// The argument.
        given: String,
    },
    /// `--worst` is not `METRIC:K`.
    #[error("--worst '{given}': expected METRIC:K with K ≥ 1, e.g. --worst nrmse_x:5")]
    BadWorst {
        /// The argument.
        given: String,
    },
    /// A run_id beyond the campaign.
    #[error("run_id {run_id} is not in the campaign, whose run_ids are 0..{runs}")]
    OutOfRange {
        /// The run_id asked for.
        run_id: u64,
        /// Runs in the campaign.
        runs: u64,
    },
    /// The metric is not a numeric column of the folder's metrics.
    #[error("{dir} has no numeric column '{metric}'{hint}; numeric columns: {known}")]
    UnknownMetric {
        /// The metrics folder.
        dir: PathBuf,
        /// The metric asked for.
        metric: String,
        /// ` (did you mean 'x'?)`, or empty.
        hint: String,
        /// The numeric columns, comma-separated.
        known: String,
    },
}

impl Selection {
    /// Parses `--runs 3,7,7`: the ids, sorted, each once.
    pub fn runs(given: &str) -> Result<Self, RerunError> {
        let bad = || RerunError::BadRuns {
            given: given.to_string(),
        };
        let mut ids = given
            .split(',')
            .map(|t| t.trim().parse::<u64>().map_err(|_| bad()))
            .collect::<Result<Vec<_>, _>>()?;
        ids.sort_unstable();
        ids.dedup();
        Ok(Self::Runs(ids))
    }

    /// Parses `--worst nrmse_x:5`.
    pub fn worst(given: &str) -> Result<Self, RerunError> {
        let bad = || RerunError::BadWorst {
            given: given.to_string(),
        };
        let (metric, k) = given.rsplit_once(':').ok_or_else(bad)?;
        let k = k.trim().parse::<usize>().ok().filter(|&k| k >= 1);
        match (metric.trim(), k) {
            (m, Some(k)) if !m.is_empty() => Ok(Self::Worst {
                metric: m.to_string(),
                k,
            }),
            _ => Err(bad()),
        }
    }
}

/// The run_ids `selection` names in the results folder `dir` of a campaign of `runs` runs,
/// ascending.
pub fn choose(dir: &Path, selection: &Selection, runs: u64) -> Result<Vec<u64>, RerunError> {
    let ids = match selection {
        Selection::Runs(ids) => ids.clone(),
        Selection::Worst { metric, k } => worst(&dir.join("metrics"), metric, *k)?,
    };
    if let Some(&run_id) = ids.iter().find(|&&id| id >= runs) {
        return Err(RerunError::OutOfRange { run_id, runs });
    }
    Ok(ids)
}

/// The `k` ok rows of `metrics` with the largest `metric` (NaN never counts as large),
/// ties by the smaller run_id; their run_ids ascending.
fn worst(metrics: &Path, metric: &str, k: usize) -> Result<Vec<u64>, RerunError> {
    let table = MetricsTable::read(metrics)?;
    let mut numeric = table.numeric_columns();
    numeric.retain(|n| n != "run_id");
    let Some(values) = table
        .f64s(metric)
        .filter(|_| numeric.iter().any(|n| n == metric))
    else {
        let known = numeric.iter().map(String::as_str);
        return Err(RerunError::UnknownMetric {
            dir: metrics.to_path_buf(),
            metric: metric.to_string(),
            hint: crate::campaign::registry::did_you_mean(metric, known),
            known: numeric.join(", "),
        });
    };
    let ids = table.run_ids();
    let mut rows: Vec<(f64, u64)> = (0..table.rows())
        .filter(|&r| table.is_ok(r) && !values[r].is_nan())
        .map(|r| (values[r], ids[r]))
        .collect();
    rows.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut chosen: Vec<u64> = rows.iter().take(k).map(|&(_, id)| id).collect();
    chosen.sort_unstable();
    Ok(chosen)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_and_worst_specs_parse_or_say_how_to_fix_them() {
        assert_eq!(
            Selection::runs("7, 3,7").unwrap(),
            Selection::Runs(vec![3, 7])
        );
        assert!(matches!(
            Selection::runs("3,x"),
            Err(RerunError::BadRuns { .. })
        ));
        assert_eq!(
            Selection::worst("nrmse_x:5").unwrap(),
            Selection::Worst {
                metric: "nrmse_x".into(),
                k: 5
            }
        );
        for bad in ["nrmse_x", "nrmse_x:0", ":3", "nrmse_x:-1"] {
            let e = Selection::worst(bad).unwrap_err();
            assert!(e.to_string().contains("METRIC:K"), "{bad}: {e}");
        }
    }
}

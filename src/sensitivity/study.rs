//! A sensitivity study of a campaign: its `[montecarlo]` parameters run as a Saltelli or
//! Morris design, and the indices of its metrics computed from the rows.
//!
//! The design is part of the campaign itself: [`Study::overrides`] are `--set` overrides
//! (`montecarlo.design`, `montecarlo.samples`, `montecarlo.levels`), so the results folder's
//! manifest records them beside the campaign copy, the campaign hash covers them, and
//! `dfsim run --resume --out DIR` rebuilds exactly the same runs. A campaign without them
//! keeps its runs, bits and hash. Here live the checks made before any run and the reading
//! of the finished rows; the estimators ([`super::sobol`], [`super::morris`]) stay pure.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::campaign::{Campaign, Design};
use crate::output::{
    Cell, ColumnKind, ColumnSpec, MetricsTable, OutputError, PartOptions, PartWriter, TableLayout,
};
use crate::tolerance::glob_match;

use super::{MorrisDesign, morris_effects, sobol_indices};

/// Which indices a study computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// First- and total-order Sobol' indices from a Saltelli design.
    Sobol,
    /// Morris elementary effects (μ*, σ).
    Morris,
}

impl Method {
    /// The word of `--method` and of the `method` column.
    pub fn name(self) -> &'static str {
        match self {
            Method::Sobol => "sobol",
            Method::Morris => "morris",
        }
    }

    /// The method of `word` (`sobol` or `morris`).
    pub fn parse(word: &str) -> Result<Self, SensitivityError> {
        match word {
            "sobol" => Ok(Method::Sobol),
            "morris" => Ok(Method::Morris),
            _ => Err(SensitivityError::UnknownMethod { word: word.into() }),
        }
    }

    fn design(self) -> Design {
        match self {
            Method::Sobol => Design::Saltelli,
            Method::Morris => Design::Morris,
        }
    }
}

/// Default Saltelli rows (`--samples` for `sobol`): 64·(d + 2) runs.
pub const DEFAULT_SOBOL_ROWS: u64 = 64;
/// Default Morris trajectories (`--samples` for `morris`): 10·(d + 1) runs.
pub const DEFAULT_MORRIS_TRAJECTORIES: u64 = 10;
/// Bootstrap resamples of the Sobol' intervals.
pub const BOOTSTRAP_RESAMPLES: usize = 1000;
/// Level of the Sobol' intervals.
pub const CONFIDENCE: f64 = 0.95;
/// The metrics of a study when no `--metric` is given.
pub const DEFAULT_METRICS: &str = "nrmse_*";
/// The file of the indices, in the results folder.
pub const FILE: &str = "sensitivity.parquet";

/// Why a study cannot start or finish; each message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum SensitivityError {
    /// `--method` is neither `sobol` nor `morris`.
    #[error("unknown method '{word}'; expected sobol or morris")]
    UnknownMethod {
        /// The word given.
        word: String,
    },
    /// Fewer than two rows or trajectories.
    #[error(
        "--samples {samples}: a {method} design needs at least 2 {what}; give --samples 2 or more"
    )]
    TooFewSamples {
        /// The count given.
        samples: u64,
        /// `sobol` or `morris`.
        method: &'static str,
        /// `rows` or `trajectories`.
        what: &'static str,
    },
    /// `--levels` is not even ≥ 2, or given to a Sobol' study.
    #[error("--levels {levels}: {why}")]
    BadLevels {
        /// The count given.
        levels: u64,
        /// What is wrong.
        why: &'static str,
    },
    /// The campaign disperses nothing.
    #[error(
        "campaign '{campaign}' has no [montecarlo] parameters to rank; add a [montecarlo] block \
         with samples and one [montecarlo.param.\"PATH\"] per built quantity, e.g. \
         [montecarlo.param.\"testbed.damping_n_s_per_m\"] with dist = \"uniform\", low = 0.0, high = 0.1"
    )]
    NoParameters {
        /// The campaign name.
        campaign: String,
    },
    /// The campaign has grid axes: the indices are of one point.
    #[error(
        "campaign '{campaign}' has {points} grid points; a sensitivity study ranks the \
         [montecarlo] parameters at one point: fix each [[axis]] with --set PATH=VALUE or \
         remove the axes"
    )]
    GridPoints {
        /// The campaign name.
        campaign: String,
        /// Its grid points.
        points: u64,
    },
    /// A `--metric` pattern names no metrics column.
    #[error("--metric '{pattern}' matches no metrics column; the columns are: {}", columns.join(", "))]
    NoMetric {
        /// The pattern.
        pattern: String,
        /// The metrics columns of the campaign.
        columns: Vec<String>,
    },
    /// The folder's campaign is not a design of this method.
    #[error("{} holds no {method} design: run it with dfsim sensitivity", dir.display())]
    NotADesign {
        /// The results folder.
        dir: PathBuf,
        /// `sobol` or `morris`.
        method: &'static str,
    },
    /// The metrics or the indices file cannot be read or written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// What `dfsim sensitivity` asks for, before the campaign is read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Study {
    /// The indices to compute.
    pub method: Method,
    /// Saltelli rows or Morris trajectories.
    pub samples: u64,
    /// Morris grid levels.
    pub levels: u64,
    /// Glob patterns of the metrics columns to analyse.
    pub metrics: Vec<String>,
}

impl Study {
    /// Checks the arguments; `None` takes the method's default.
    pub fn new(
        method: Method,
        samples: Option<u64>,
        levels: Option<u64>,
        metrics: Vec<String>,
    ) -> Result<Self, SensitivityError> {
        let (default, what) = match method {
            Method::Sobol => (DEFAULT_SOBOL_ROWS, "rows"),
            Method::Morris => (DEFAULT_MORRIS_TRAJECTORIES, "trajectories"),
        };
        let samples = samples.unwrap_or(default);
        if samples < 2 {
            return Err(SensitivityError::TooFewSamples {
                samples,
                method: method.name(),
                what,
            });
        }
        let why = match (method, levels) {
            (Method::Sobol, Some(_)) => Some("--levels is for --method morris; leave it out"),
            (_, Some(l)) if l < 2 || !l.is_multiple_of(2) => {
                Some("a Morris grid takes an even number of levels, ≥ 2 (e.g. 4)")
            }
            _ => None,
        };
        if let (Some(why), Some(levels)) = (why, levels) {
            return Err(SensitivityError::BadLevels { levels, why });
        }
        let levels = levels.unwrap_or(crate::campaign::montecarlo::MORRIS_DEFAULT_LEVELS);
        let metrics = if metrics.is_empty() {
            vec![DEFAULT_METRICS.into()]
        } else {
            metrics
        };
        Ok(Self {
            method,
            samples,
            levels,
            metrics,
        })
    }

    /// The `--set` overrides that make a campaign this study's design; they go after the
    /// user's, and the manifest records them like any override.
    pub fn overrides(&self) -> Vec<(String, String)> {
        let word = match self.method.design() {
            Design::Saltelli => "saltelli",
            _ => "morris",
        };
        let mut o = vec![
            ("montecarlo.design".to_string(), word.to_string()),
            ("montecarlo.samples".to_string(), self.samples.to_string()),
        ];
        if self.method == Method::Morris {
            o.push(("montecarlo.levels".into(), self.levels.to_string()));
        }
        o
    }
}

/// Checks that `plain` (the campaign without the study's overrides) has parameters to
/// rank and a single grid point.
pub fn check_campaign(plain: &Campaign) -> Result<(), SensitivityError> {
    if plain.montecarlo().is_none_or(|m| m.params.is_empty()) {
        return Err(SensitivityError::NoParameters {
            campaign: plain.name.clone(),
        });
    }
    let points = plain.len() / plain.samples();
    if points > 1 {
        return Err(SensitivityError::GridPoints {
            campaign: plain.name.clone(),
            points,
        });
    }
    Ok(())
}

/// The metrics columns a study may analyse: the campaign's Float64 columns, without the
/// axes and the timings.
pub fn metric_columns(campaign: &Campaign) -> Vec<String> {
    let layout = crate::dataset::metrics_layout(campaign);
    layout
        .columns()
        .iter()
        .filter(|c| c.kind == ColumnKind::F64)
        .filter(|c| !c.name.starts_with("axis_"))
        .filter(|c| !crate::dataset::TIMING_COLUMNS.contains(&c.name.as_str()))
        .map(|c| c.name.clone())
        .collect()
}

/// The columns matching `patterns`, in layout order; a pattern that matches none is
/// refused with the list of columns.
pub fn select_metrics(
    campaign: &Campaign,
    patterns: &[String],
) -> Result<Vec<String>, SensitivityError> {
    let columns = metric_columns(campaign);
    for p in patterns {
        if !columns.iter().any(|c| glob_match(p, c)) {
            return Err(SensitivityError::NoMetric {
                pattern: p.clone(),
                columns,
            });
        }
    }
    Ok(columns
        .into_iter()
        .filter(|c| patterns.iter().any(|p| glob_match(p, c)))
        .collect())
}

/// The indices of one parameter for one metric: Sobol' (with intervals) or Morris.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexRow {
    /// The metrics column.
    pub metric: String,
    /// The parameter path.
    pub parameter: String,
    /// `sobol` or `morris`.
    pub method: Method,
    /// Sobol' indices, for `sobol`.
    pub sobol: Option<super::SobolIndex>,
    /// Elementary effects, for `morris`.
    pub morris: Option<super::MorrisEffect>,
    /// Saltelli rows or Morris trajectories whose runs all have a finite value.
    pub used: u64,
}

impl IndexRow {
    /// What the table is ranked by: ST for Sobol', μ* for Morris (NaN last).
    pub fn rank_key(&self) -> f64 {
        let k = match (&self.sobol, &self.morris) {
            (Some(s), _) => s.st,
            (_, Some(m)) => m.mu_star,
            _ => f64::NAN,
        };
        if k.is_nan() { f64::NEG_INFINITY } else { k }
    }
}

/// The output of each run in run order: the metric of an ok row, NaN for a failed or
/// missing run.
fn outputs(table: &MetricsTable, metric: &str, runs: u64) -> Vec<f64> {
    let mut y = vec![f64::NAN; runs as usize];
    let values = table.f64s(metric).unwrap_or_default();
    for (row, id) in table.run_ids().into_iter().enumerate() {
        if id < runs && table.is_ok(row) {
            y[id as usize] = values[row];
        }
    }
    y
}

/// The indices of every metric in `metrics` for every parameter of `campaign` (a study's
/// design) from its rows `table`, ranked by [`IndexRow::rank_key`] within each metric.
pub fn analyse(
    campaign: &Campaign,
    table: &MetricsTable,
    metrics: &[String],
    dir: &Path,
) -> Result<Vec<IndexRow>, SensitivityError> {
    let m = campaign
        .montecarlo()
        .filter(|m| m.design != Design::Plain)
        .ok_or_else(|| SensitivityError::NotADesign {
            dir: dir.to_path_buf(),
            method: "sobol or morris",
        })?;
    let d = m.params.len();
    let method = match m.design {
        Design::Saltelli => Method::Sobol,
        _ => Method::Morris,
    };
    let mut rows = Vec::new();
    for metric in metrics {
        let y = outputs(table, metric, campaign.len());
        let per = match method {
            Method::Sobol => d + 2,
            Method::Morris => d + 1,
        };
        let used = y
            .chunks_exact(per)
            .filter(|r| r.iter().all(|v| v.is_finite()))
            .count() as u64;
        let mut of_metric: Vec<IndexRow> = match method {
            Method::Sobol => sobol_indices(&y, d, BOOTSTRAP_RESAMPLES, CONFIDENCE, campaign.seed)
                .into_iter()
                .zip(&m.params)
                .map(|(s, p)| IndexRow {
                    metric: metric.clone(),
                    parameter: p.param.clone(),
                    method,
                    sobol: Some(s),
                    morris: None,
                    used,
                })
                .collect(),
            Method::Morris => {
                let design: MorrisDesign = m.morris(campaign.seed);
                let moved: Vec<Vec<usize>> = (0..m.samples).map(|t| design.order(t)).collect();
                morris_effects(&y, &moved, d, MorrisDesign::DELTA)
                    .into_iter()
                    .zip(&m.params)
                    .map(|(e, p)| IndexRow {
                        metric: metric.clone(),
                        parameter: p.param.clone(),
                        method,
                        sobol: None,
                        morris: Some(e),
                        used,
                    })
                    .collect()
            }
        };
        of_metric.sort_by(|a, b| b.rank_key().total_cmp(&a.rank_key()));
        rows.extend(of_metric);
    }
    Ok(rows)
}

/// The columns of `sensitivity.parquet`, as `schemas/sensitivity.md` documents them.
pub fn layout() -> TableLayout {
    let f = |name: &str, doc: &str| {
        ColumnSpec::new(name, ColumnKind::F64, doc)
            .nullable()
            .unit("1")
    };
    let interval = "Bootstrap percentile interval at 95 % over the Saltelli rows";
    TableLayout::new(vec![
        ColumnSpec::new(
            "metric",
            ColumnKind::Utf8Dict,
            "The metrics column analysed.",
        ),
        ColumnSpec::new(
            "parameter",
            ColumnKind::Utf8Dict,
            "The [montecarlo] parameter path.",
        ),
        ColumnSpec::new("method", ColumnKind::Utf8Dict, "sobol or morris."),
        f(
            "s1",
            "First-order Sobol' index S_i (Saltelli 2010): the share of the metric's variance \
             due to this parameter alone; null for morris.",
        ),
        f("s1_low", &format!("{interval}: lower end of S_i.")),
        f("s1_high", &format!("{interval}: upper end of S_i.")),
        f(
            "st",
            "Total-order Sobol' index ST_i (Jansen 1999): the share due to this parameter \
             with all its interactions; null for morris.",
        ),
        f("st_low", &format!("{interval}: lower end of ST_i.")),
        f("st_high", &format!("{interval}: upper end of ST_i.")),
        ColumnSpec::new(
            "mu_star",
            ColumnKind::F64,
            "Morris μ*: mean |elementary effect|, in the metric's unit per unit of the \
             parameter's probability (a step of ½ in quantile); null for sobol.",
        )
        .nullable(),
        ColumnSpec::new(
            "sigma",
            ColumnKind::F64,
            "Morris σ: standard deviation of the elementary effects (interactions and \
             non-linearity), same unit as mu_star; null for sobol.",
        )
        .nullable(),
        ColumnSpec::new(
            "used",
            ColumnKind::U64,
            "Saltelli rows or Morris trajectories whose runs all have an ok, finite value.",
        ),
    ])
    .expect("static layout")
}

/// Writes `rows` as `dir/sensitivity.parquet` (staged, then renamed over any earlier one),
/// with the campaign's provenance in the footer; returns the path.
pub fn write(campaign: &Campaign, rows: &[IndexRow], dir: &Path) -> Result<PathBuf, OutputError> {
    let layout = layout();
    let options = PartOptions {
        key_value: vec![
            ("dfsim_version".into(), env!("CARGO_PKG_VERSION").into()),
            ("campaign_name".into(), campaign.name.clone()),
            ("campaign_hash".into(), campaign.source_hash.clone()),
            ("campaign_seed".into(), campaign.seed.to_string()),
        ],
        ..PartOptions::default()
    };
    let tmp = dir.join(format!(".dfsim-sensitivity-{}", std::process::id()));
    let mut part = PartWriter::create(&tmp, 0, &layout, &options)?;
    let opt = |v: Option<f64>| v.map_or(Cell::Null, Cell::F64);
    for r in rows {
        let s = r.sobol.as_ref();
        let m = r.morris.as_ref();
        part.push_row(&[
            Cell::Str(&r.metric),
            Cell::Str(&r.parameter),
            Cell::Str(r.method.name()),
            opt(s.map(|s| s.s1)),
            opt(s.map(|s| s.s1_low)),
            opt(s.map(|s| s.s1_high)),
            opt(s.map(|s| s.st)),
            opt(s.map(|s| s.st_low)),
            opt(s.map(|s| s.st_high)),
            opt(m.map(|m| m.mu_star)),
            opt(m.map(|m| m.sigma)),
            Cell::U64(r.used),
        ])?;
    }
    let written = part.finish()?.path;
    let out = dir.join(FILE);
    std::fs::rename(&written, &out).map_err(|e| OutputError::io("rename into place", &out, e))?;
    let _ = std::fs::remove_dir_all(&tmp);
    if let Some(name) = tmp.file_name() {
        let _ = std::fs::remove_dir(dir.join(".staging").join(name));
    }
    Ok(out)
}

/// The indices as a text table, each metric's parameters ranked (ST or μ*, largest first).
pub fn table_text(rows: &[IndexRow]) -> String {
    let width = rows
        .iter()
        .map(|r| r.parameter.len())
        .max()
        .unwrap_or(9)
        .max(9);
    let mwidth = rows
        .iter()
        .map(|r| r.metric.len())
        .max()
        .unwrap_or(6)
        .max(6);
    let mut s = String::new();
    let sobol = rows.first().is_some_and(|r| r.sobol.is_some());
    if sobol {
        let _ = writeln!(
            s,
            "{:mwidth$}  {:width$}  {:>24}  {:>24}  rows",
            "metric", "parameter", "S1 [95% interval]", "ST [95% interval]"
        );
    } else {
        let _ = writeln!(
            s,
            "{:mwidth$}  {:width$}  {:>10}  {:>10}  trajectories",
            "metric", "parameter", "mu*", "sigma"
        );
    }
    // Indices are shares of a variance: three decimals; μ* and σ carry the metric's scale.
    let g = |x: f64| format!("{x:.3}");
    let e3 = |x: f64| format!("{x:.3e}");
    for r in rows {
        let _ = match (&r.sobol, &r.morris) {
            (Some(i), _) => writeln!(
                s,
                "{:mwidth$}  {:width$}  {:>24}  {:>24}  {}",
                r.metric,
                r.parameter,
                format!("{} [{}, {}]", g(i.s1), g(i.s1_low), g(i.s1_high)),
                format!("{} [{}, {}]", g(i.st), g(i.st_low), g(i.st_high)),
                r.used
            ),
            (_, Some(e)) => writeln!(
                s,
                "{:mwidth$}  {:width$}  {:>10}  {:>10}  {}",
                r.metric,
                r.parameter,
                e3(e.mu_star),
                e3(e.sigma),
                r.used
            ),
            _ => Ok(()),
        };
    }
    s
}

/// `schemas/sensitivity.json`: the columns of `sensitivity.parquet`.
pub fn schema_json() -> String {
    crate::output::layout_json(&layout(), "sensitivity")
}

/// `schemas/sensitivity.md`: the columns and how the indices are computed.
pub fn schema_markdown() -> String {
    let table = crate::output::layout_markdown(&layout(), "sensitivity").replace(
        "One Parquet dataset folder of `part-NNNNN.parquet` files; columns in file order.",
        "One Parquet file, `DIR/sensitivity.parquet`, written by `dfsim sensitivity` once \
         every run of its design has a row; one row per (metric, parameter), each metric's \
         parameters ranked by `st` (sobol) or `mu_star` (morris), largest first; columns in \
         file order.",
    );
    format!(
        "{table}\nThe design's runs are an ordinary campaign in `DIR` (`DIR/metrics`, \
         `DIR/manifest.json`); its manifest records the design as the overrides \
         `montecarlo.design`, `montecarlo.samples` and (morris) `montecarlo.levels`.\n\n\
         - `sobol`: `N` Saltelli rows of `d + 2` runs (`A`, `B`, then `AB^(i)` for each \
         parameter in path order); `f̄` and `V` are the mean and variance of the `A` and `B` \
         outputs; `S_i = mean (f(B) − f̄)(f(AB^(i)) − f(A)) / V` (Saltelli et al. 2010, \
         centred so that an offset common to every output does not add to its noise), \
         `ST_i = mean (f(A) − f(AB^(i)))² / (2V)` (Jansen 1999); intervals are percentile \
         bootstraps over the rows ({BOOTSTRAP_RESAMPLES} resamples, seeded by the campaign \
         seed). Rows with a failed run are left out (`used`).\n\
         - `morris`: `r` trajectories of `d + 1` runs on a `p`-level grid of the \
         parameters' quantiles, each step moving one parameter by ½ in probability; `μ*` \
         and `σ` of `(f(x_s) − f(x_{{s−1}})) / ½` (Campolongo, Cariboni & Saltelli 2007).\n"
    )
}

//! Reading the metrics and trajectories datasets back into plain structs.
//!
//! The figures never see Arrow types: a run's trajectory becomes two [`SystemTrace`]s,
//! and the metrics become the output layer's [`MetricsTable`] of named columns, which
//! golden comparisons read too. Column names and meaning are those of [`crate::dataset`].

use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::{Array, ArrayRef, BooleanArray, RecordBatch};
use arrow_schema::DataType;
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::{ArrowPredicateFn, ParquetRecordBatchReaderBuilder, RowFilter};

use super::error::PlotError;
use super::units::short;
pub use crate::output::{Column, MetricsTable};
use crate::output::{OutputError, list_parts, strings};

/// The five plotted quantities, in panel order: (column, label, SI unit).
pub const QUANTITIES: [(&str, &str, &str); 5] = [
    ("x", "x", "m"),
    ("y", "y", "m"),
    ("phi", "φ", "rad"),
    ("x1", "x1", "m"),
    ("x2", "x2", "m"),
];

/// One system's samples of one run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SystemTrace {
    /// Prototype-equivalent time t' = t/λ_t (s), column `t_s`.
    pub t_s: Vec<f64>,
    /// The system's own time (s), column `raw_t_s`.
    pub raw_t_s: Vec<f64>,
    /// x, y, φ, x1, x2 in prototype units (the model's scaled up), columns `x` … `x2`.
    pub scaled: [Vec<f64>; 5],
    /// x, y, φ, x1, x2 as the system ran, columns `raw_x` … `raw_x2`.
    pub raw: [Vec<f64>; 5],
}

impl SystemTrace {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether no sample was recorded.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

/// Both sides of one paired run, sorted by time.
#[derive(Debug, Clone, PartialEq)]
pub struct RunTrajectory {
    /// The run id.
    pub run_id: u64,
    /// The space prototype.
    pub prototype: SystemTrace,
    /// The ground model.
    pub model: SystemTrace,
}

fn open(path: &Path) -> Result<ParquetRecordBatchReaderBuilder<File>, PlotError> {
    Ok(crate::output::open_reader(path)?)
}

fn parts(dataset: &Path, hint: &'static str) -> Result<Vec<PathBuf>, PlotError> {
    let parts = list_parts(dataset)?;
    if parts.is_empty() {
        return Err(PlotError::EmptyDataset {
            dataset: dataset.to_path_buf(),
            hint,
        });
    }
    Ok(parts.into_iter().map(|p| p.path).collect())
}

fn column<'a>(
    batch: &'a RecordBatch,
    name: &str,
    table: &'static str,
) -> Result<&'a ArrayRef, PlotError> {
    batch.column_by_name(name).ok_or_else(|| PlotError::Column {
        column: name.to_string(),
        table,
        known: batch
            .schema()
            .fields()
            .iter()
            .map(|f| f.name().clone())
            .collect(),
    })
}

fn f64s(batch: &RecordBatch, name: &str) -> Result<Vec<f64>, PlotError> {
    let c = column(batch, name, "trajectories")?;
    let a = c
        .as_primitive_opt::<arrow_array::types::Float64Type>()
        .ok_or_else(|| PlotError::Column {
            column: name.to_string(),
            table: "trajectories",
            known: vec![format!("{name} as Float64")],
        })?;
    Ok((0..a.len())
        .map(|i| if a.is_null(i) { f64::NAN } else { a.value(i) })
        .collect())
}

/// Reads both sides of run `run_id` from the trajectories dataset folder `dataset`
/// (`DIR/trajectories`), reading only the rows of that run.
pub fn read_trajectory(dataset: &Path, run_id: u64) -> Result<RunTrajectory, PlotError> {
    let mut run = RunTrajectory {
        run_id,
        prototype: SystemTrace::default(),
        model: SystemTrace::default(),
    };
    for path in parts(dataset, " --trajectories")? {
        let builder = open(&path)?;
        let Some(pos) = builder
            .schema()
            .fields()
            .iter()
            .position(|f| f.name() == "run_id" && *f.data_type() == DataType::UInt64)
        else {
            return Err(PlotError::Column {
                column: "run_id".into(),
                table: "trajectories",
                known: vec!["run_id as UInt64".into()],
            });
        };
        // Push the run_id test down, so other runs' rows are never decoded.
        let mask = ProjectionMask::roots(builder.parquet_schema(), [pos]);
        let predicate = ArrowPredicateFn::new(mask, move |batch: RecordBatch| {
            let ids = batch
                .column(0)
                .as_primitive::<arrow_array::types::UInt64Type>();
            Ok(ids
                .iter()
                .map(|v| Some(v == Some(run_id)))
                .collect::<BooleanArray>())
        });
        let reader = builder
            .with_row_filter(RowFilter::new(vec![Box::new(predicate)]))
            .build()
            .map_err(|e| OutputError::parquet(&path, e))?;
        for batch in reader {
            let batch = batch.map_err(|e| OutputError::parquet(&path, e.into()))?;
            let systems = strings(column(&batch, "system", "trajectories")?).ok_or_else(|| {
                PlotError::Column {
                    column: "system".into(),
                    table: "trajectories",
                    known: vec!["system as Utf8".into()],
                }
            })?;
            let t = f64s(&batch, "t_s")?;
            let raw_t = f64s(&batch, "raw_t_s")?;
            let mut scaled = Vec::with_capacity(5);
            let mut raw = Vec::with_capacity(5);
            for (name, _, _) in QUANTITIES {
                scaled.push(f64s(&batch, name)?);
                raw.push(f64s(&batch, &format!("raw_{name}"))?);
            }
            for (i, system) in systems.iter().enumerate() {
                let side = match system.as_deref() {
                    Some("prototype") => &mut run.prototype,
                    Some("model") => &mut run.model,
                    _ => continue,
                };
                side.t_s.push(t[i]);
                side.raw_t_s.push(raw_t[i]);
                for q in 0..5 {
                    side.scaled[q].push(scaled[q][i]);
                    side.raw[q].push(raw[q][i]);
                }
            }
        }
    }
    if run.prototype.is_empty() && run.model.is_empty() {
        return Err(PlotError::NoSuchRun {
            run_id,
            dataset: dataset.to_path_buf(),
            runs: 0,
        });
    }
    sort_by_time(&mut run.prototype);
    sort_by_time(&mut run.model);
    Ok(run)
}

/// Row groups of parallel workers may interleave; a line needs its samples in order.
fn sort_by_time(s: &mut SystemTrace) {
    if s.t_s.windows(2).all(|w| w[0] <= w[1]) {
        return;
    }
    let mut idx: Vec<usize> = (0..s.len()).collect();
    idx.sort_by(|&a, &b| s.t_s[a].total_cmp(&s.t_s[b]));
    let pick = |v: &[f64]| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
    s.t_s = pick(&s.t_s);
    s.raw_t_s = pick(&s.raw_t_s);
    for q in 0..5 {
        s.scaled[q] = pick(&s.scaled[q]);
        s.raw[q] = pick(&s.raw[q]);
    }
}

/// Reads every part of the metrics dataset folder `dataset` (`DIR/metrics`).
pub fn read_metrics(dataset: &Path) -> Result<MetricsTable, PlotError> {
    MetricsTable::read(dataset).map_err(|e| match e {
        OutputError::EmptyDataset { path } => PlotError::EmptyDataset {
            dataset: path,
            hint: "",
        },
        e => e.into(),
    })
}

/// What the figures read from a metrics table beyond its columns.
pub trait MetricsExt {
    /// A numeric column as f64 (UInt64 converted, nulls as NaN), or an error listing the
    /// numeric ones.
    fn numeric(&self, name: &str) -> Result<Vec<f64>, PlotError>;

    /// What a figure's title needs to know about run `run_id`; `None` if it is absent.
    fn run_info(&self, run_id: u64) -> Option<RunInfo>;
}

impl MetricsExt for MetricsTable {
    fn numeric(&self, name: &str) -> Result<Vec<f64>, PlotError> {
        self.f64s(name).ok_or_else(|| PlotError::Column {
            column: name.to_string(),
            table: "metrics",
            known: self.numeric_columns(),
        })
    }

    fn run_info(&self, run_id: u64) -> Option<RunInfo> {
        let row = self.run_ids().iter().position(|&id| id == run_id)?;
        let text = |name: &str| {
            self.text(name)
                .and_then(|v| v[row].clone())
                .unwrap_or_default()
        };
        Some(RunInfo {
            run_id,
            campaign: text("campaign"),
            status: text("status"),
            lambda_t: self.value("lambda_t", row),
            lambda_m: self.value("lambda_m", row),
            lambda_x: self.value("lambda_x", row),
            lambda_x1: self.value("lambda_x1", row),
            axes: self
                .axis_columns()
                .into_iter()
                .map(|c| {
                    let text = self.text(&c).map_or_else(
                        || short(self.value(&c, row), 4),
                        |w| w[row].clone().unwrap_or_default(),
                    );
                    let dispersed = is_dispersed(self, &c);
                    (c, text, dispersed)
                })
                .collect(),
            noise: run_noise(self, row),
        })
    }
}

/// Whether column `name` is a dispersed (Monte Carlo) parameter rather than a grid axis:
/// more than a few runs, and most runs with a value of their own.
fn is_dispersed(table: &MetricsTable, name: &str) -> bool {
    let Some(mut v) = table.f64s(name) else {
        return false;
    };
    v.sort_by(f64::total_cmp);
    v.dedup();
    table.rows() > super::bins::LISTED_VALUES_MAX && 2 * v.len() > table.rows()
}

/// The noise columns of row `row`; `None` when the campaign declares no noise (no
/// `noise_seed` column).
fn run_noise(table: &MetricsTable, row: usize) -> Option<RunNoise> {
    let seed = match table.column("noise_seed")? {
        Column::U64(v) => v[row].unwrap_or_default(),
        _ => return None,
    };
    let pairing = table
        .text("noise_pairing")
        .and_then(|v| v[row].clone())
        .unwrap_or_default();
    let mut asd_ratio = Vec::new();
    for band in 0.. {
        let names = QUANTITIES.map(|(q, _, _)| format!("asd_ratio_{q}_band{band}"));
        if names.iter().any(|n| table.column(n).is_none()) {
            break;
        }
        asd_ratio.push(names.map(|n| table.value(&n, row)));
    }
    Some(RunNoise {
        seed,
        pairing,
        asd_ratio,
    })
}

/// A noise run's seed, pairing and band ASD ratios, from its metrics row.
#[derive(Debug, Clone, PartialEq)]
pub struct RunNoise {
    /// The noise seed, column `noise_seed`.
    pub seed: u64,
    /// `homologous` or `independent`, column `noise_pairing`.
    pub pairing: String,
    /// Per declared band, in band order, the ASD ratio scaled model / prototype of x, y,
    /// φ, x1 and x2 (columns `asd_ratio_{x,y,phi,x1,x2}_band{b}`; NaN where not computed).
    pub asd_ratio: Vec<[f64; 5]>,
}

/// A run's identity and parameters, as a figure's title shows them.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// The run id.
    pub run_id: u64,
    /// The campaign name.
    pub campaign: String,
    /// The run's status (`ok`, `diverged`, ...).
    pub status: String,
    /// Time scale factor λ_t = t/t'.
    pub lambda_t: f64,
    /// Mass scale factor λ_M.
    pub lambda_m: f64,
    /// Satellite-frame length scale factor λ_x.
    pub lambda_x: f64,
    /// Test-mass length scale factor λ_x1.
    pub lambda_x1: f64,
    /// The `axis_*` columns, their values for this run as a title shows them (four
    /// significant digits, or the word), and whether each is a dispersed parameter.
    pub axes: Vec<(String, String, bool)>,
    /// The noise seed, pairing and band ASD ratios; `None` when the campaign declares no
    /// `[noise]`.
    pub noise: Option<RunNoise>,
}

/// Dispersed parameters a title lists by value; with more, it gives their count.
const TITLE_DISPERSED_MAX: usize = 2;

impl RunInfo {
    /// The run's parameters, for a figure's title, short enough for one line, e.g.
    /// `paper, run 1: λ_t = 0.1, λ_M = 0.2, λ_x = 0.25, λ_x1 = 0.25`; values have four
    /// significant digits, a noise run ends with its pairing and seed (`…, noise
    /// homologous, seed 3`), and more than two dispersed (Monte Carlo) parameters are
    /// counted rather than listed (`…, 4 dispersed parameters`).
    pub fn title(&self) -> String {
        let g = |v: f64| short(v, 4);
        let mut s = format!(
            "{}, run {}: λ_t = {}, λ_M = {}, λ_x = {}, λ_x1 = {}",
            self.campaign,
            self.run_id,
            g(self.lambda_t),
            g(self.lambda_m),
            g(self.lambda_x),
            g(self.lambda_x1)
        );
        let shown = |name: &String| {
            let stem = name.strip_prefix("axis_").unwrap_or(name).to_string();
            // The λ's are shown above and the noise below.
            let skip = stem.starts_with("scaling_lambda")
                || (self.noise.is_some() && stem.starts_with("noise_"));
            (!skip).then_some(stem)
        };
        let dispersed: Vec<_> = (self.axes.iter()).filter(|(_, _, d)| *d).collect();
        for (name, text, _) in self.axes.iter().filter(|(_, _, d)| !*d) {
            if let Some(stem) = shown(name) {
                s.push_str(&format!(", {stem} = {text}"));
            }
        }
        if let Some(n) = &self.noise {
            s.push_str(&format!(", noise {}, seed {}", n.pairing, n.seed));
        }
        if dispersed.len() > TITLE_DISPERSED_MAX {
            s.push_str(&format!(", {} dispersed parameters", dispersed.len()));
        } else {
            for (name, text, _) in dispersed {
                if let Some(stem) = shown(name) {
                    s.push_str(&format!(", {stem} = {text}"));
                }
            }
        }
        if self.status != "ok" {
            s.push_str(&format!(" [{}]", self.status));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(axes: &[(&str, &str, bool)]) -> RunInfo {
        RunInfo {
            run_id: 7,
            campaign: "overnight".into(),
            status: "ok".into(),
            lambda_t: 0.31622776601683794,
            lambda_m: 0.2,
            lambda_x: 0.25,
            lambda_x1: 0.25,
            axes: (axes.iter())
                .map(|&(n, v, d)| (n.to_string(), v.to_string(), d))
                .collect(),
            noise: None,
        }
    }

    #[test]
    fn a_monte_carlo_title_counts_its_dispersed_parameters() {
        let t = info(&[
            ("axis_scaling_lambda_t", "0.3162", false),
            ("axis_controller_gain_scale", "0.8", false),
            ("axis_testbed_damping_n_s_per_m", "0.001234", true),
            ("axis_testbed_pendulum_mass_kg", "0.5012", true),
            ("axis_testbed_stiffness_error_ppm", "-3.1", true),
        ])
        .title();
        assert_eq!(
            t,
            "overnight, run 7: λ_t = 0.3162, λ_M = 0.2, λ_x = 0.25, λ_x1 = 0.25, \
             controller_gain_scale = 0.8, 3 dispersed parameters"
        );
        let t = info(&[("axis_testbed_damping_n_s_per_m", "0.001234", true)]).title();
        assert!(t.ends_with(", testbed_damping_n_s_per_m = 0.001234"), "{t}");
    }
}

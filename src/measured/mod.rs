//! Measured runs of a built testbed: what the model side recorded, read into model units,
//! and compared with the simulated prototype ([`replay()`]).
//!
//! A measured run is one CSV or Parquet file of the model side: `t_s` and any of `x_m`,
//! `y_m`, `phi_rad`, `x1_m`, `x2_m` (SI, model units) and optional thrust columns
//! `thrust_<j>_n`. A campaign's `[measured]` table maps other column names and units and
//! says where the run starts in the file's time and which parameters (its disturbance) it
//! was run with (`schemas/measured.md`). This module reads and checks; it prints nothing,
//! and it knows nothing of the plots or the command line.

pub mod read;
pub mod replay;

pub use read::{MeasuredRun, read_run};
pub use replay::{Replayed, replay};

use crate::config::{ConfigError, Locator};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use thiserror::Error;

/// The quantities a measured run may hold, in the order of the state (x, y, φ, x1, x2),
/// with their dimension.
pub const QUANTITIES: [(&str, Dim); 5] = [
    ("x_m", Dim::Length),
    ("y_m", Dim::Length),
    ("phi_rad", Dim::Angle),
    ("x1_m", Dim::Length),
    ("x2_m", Dim::Length),
];

/// The time column's default name.
pub const TIME: &str = "t_s";

/// What a column measures, and so which units it may be given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dim {
    /// Seconds.
    Time,
    /// Metres.
    Length,
    /// Radians.
    Angle,
    /// Newtons.
    Force,
}

impl Dim {
    /// The units this dimension accepts and their factor to SI.
    pub fn units(self) -> &'static [(&'static str, f64)] {
        match self {
            Dim::Time => &[("s", 1.0), ("ms", 1e-3), ("us", 1e-6)],
            Dim::Length => &[("m", 1.0), ("mm", 1e-3), ("um", 1e-6), ("nm", 1e-9)],
            Dim::Angle => &[
                ("rad", 1.0),
                ("mrad", 1e-3),
                ("urad", 1e-6),
                ("nrad", 1e-9),
                ("deg", std::f64::consts::PI / 180.0),
            ],
            Dim::Force => &[("N", 1.0), ("mN", 1e-3), ("uN", 1e-6)],
        }
    }

    /// The SI factor of `unit`, or `None` when this dimension has no such unit.
    pub fn factor(self, unit: &str) -> Option<f64> {
        self.units()
            .iter()
            .find(|(u, _)| *u == unit)
            .map(|(_, f)| *f)
    }

    fn unit_list(self) -> String {
        let u: Vec<&str> = self.units().iter().map(|(u, _)| *u).collect();
        u.join(", ")
    }
}

/// The dimension of a quantity key (`x_m`, `thrust_3_n`, `t_s`), or `None` if unknown.
pub fn dim_of(key: &str) -> Option<Dim> {
    if key == TIME {
        return Some(Dim::Time);
    }
    if let Some((_, d)) = QUANTITIES.iter().find(|(q, _)| *q == key) {
        return Some(*d);
    }
    thrust_index(key).map(|_| Dim::Force)
}

/// j of `thrust_<j>_n` (1-based, as the key says).
pub fn thrust_index(key: &str) -> Option<usize> {
    let j = key.strip_prefix("thrust_")?.strip_suffix("_n")?;
    j.parse::<usize>().ok().filter(|&j| j >= 1)
}

/// Where a quantity is in the file, and in which unit.
#[derive(Debug, Clone, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ColumnMap {
    /// The column's name in the file (default: the quantity's key).
    #[serde(default)]
    pub column: Option<String>,
    /// Its unit (default: the SI unit of the quantity).
    #[serde(default)]
    pub unit: Option<String>,
}

/// A `[measured.set]` value: a number or a word, as `--set` takes them.
#[derive(Debug, Clone, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum SetValue {
    /// A number.
    Num(f64),
    /// A word.
    Word(String),
}

/// `[measured]` of a campaign: how its measured runs are laid out and run.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MeasuredSpec {
    /// The file time at which the run's t = 0 is (in the time column's unit, default 0):
    /// the testbed is at rest then and the disturbance's times count from it.
    #[serde(default)]
    pub start: Option<f64>,
    /// Per quantity key (`t_s`, `x_m`, …, `thrust_<j>_n`), its column and unit.
    #[serde(default)]
    pub columns: BTreeMap<String, ColumnMap>,
    /// Parameters of the campaign run the measurement was made with (its disturbance,
    /// say), in the campaign's declared units, as `--set` would give them.
    #[serde(default)]
    pub set: BTreeMap<String, SetValue>,
}

/// The `[measured]` table of a campaign file, ignoring every other table.
#[derive(Debug, Deserialize)]
struct MeasuredFile {
    #[serde(default)]
    measured: Option<toml::Spanned<MeasuredSpec>>,
}

/// Why a measured run, or the table describing it, cannot be used.
#[derive(Debug, Error)]
pub enum MeasuredError {
    /// The `[measured]` table is malformed.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The file cannot be read.
    #[error("{}: {source}; give a readable CSV or Parquet file", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is neither well-formed CSV nor readable Parquet.
    #[error("{}: row {row}, column {column}: {message}", file.display())]
    Malformed {
        /// The file.
        file: PathBuf,
        /// 1-based data row (0: the header or the file as a whole).
        row: usize,
        /// The column, or "-" when the problem is not in one.
        column: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A column the `[measured]` table names, or the time column, is absent.
    #[error(
        "{}: no column '{column}' (for {key}); the file has: {found}; name it in \
         [measured.columns] {key} = {{ column = \"...\" }}",
        file.display()
    )]
    MissingColumn {
        /// The file.
        file: PathBuf,
        /// The quantity key.
        key: String,
        /// The column looked for.
        column: String,
        /// The columns the file has, comma-separated.
        found: String,
    },
    /// A column's name says a quantity in a unit other than the one it is read in.
    #[error(
        "{}: column {column} looks like {key} in {unit}, but unmapped columns are read in SI \
         units; map it with [measured.columns] {key} = {{ column = \"{column}\", unit = \
         \"{unit}\" }}",
        file.display()
    )]
    WrongUnit {
        /// The file.
        file: PathBuf,
        /// The column.
        column: String,
        /// The quantity it looks like.
        key: String,
        /// The unit its name says.
        unit: String,
    },
    /// The file holds none of the five coordinates.
    #[error(
        "{}: none of the columns {} is present; name yours in [measured.columns]",
        file.display(),
        QUANTITIES.map(|q| q.0).join(", ")
    )]
    NoCoordinates {
        /// The file.
        file: PathBuf,
    },
    /// A value is NaN or infinite.
    #[error("{}: row {row}, column {column}: {value} is not finite; remove or fill the sample", file.display())]
    NotFinite {
        /// The file.
        file: PathBuf,
        /// 1-based data row.
        row: usize,
        /// The column.
        column: String,
        /// The value.
        value: f64,
    },
    /// Time does not strictly increase.
    #[error(
        "{}: row {row}, column {column}: time {value} does not come after the previous \
         row's {previous}; sort the rows by time and drop duplicates",
        file.display()
    )]
    NotMonotone {
        /// The file.
        file: PathBuf,
        /// 1-based data row.
        row: usize,
        /// The time column.
        column: String,
        /// The previous time.
        previous: f64,
        /// This row's time.
        value: f64,
    },
    /// The run does not cover the campaign's homologous window.
    #[error(
        "{}: column {column}: the run covers model time {first_s} s to {last_s} s after \
         its start, but the campaign compares 0 to {needed_s} s (λ_t times the prototype's \
         duration); record a longer run, or set [measured] start to where the run begins",
        file.display()
    )]
    TooShort {
        /// The file.
        file: PathBuf,
        /// The time column.
        column: String,
        /// First time after the start (s).
        first_s: f64,
        /// Last time after the start (s).
        last_s: f64,
        /// The model duration to cover (s).
        needed_s: f64,
    },
    /// The results cannot be written.
    #[error("{}: {message}", dir.display())]
    Write {
        /// The output folder.
        dir: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The campaign run the measurement follows cannot be set up.
    #[error("the campaign run cannot be set up: {0}")]
    Setup(String),
}

impl MeasuredSpec {
    /// The `[measured]` table of campaign file `file` with text `text` (the default when
    /// the file has none); errors point at `file:line:col`.
    pub fn from_campaign_toml(text: &str, file: &str) -> Result<Self, ConfigError> {
        let loc = Locator { file, text };
        let parsed: MeasuredFile =
            toml::from_str(text).map_err(|e| loc.error(e.span(), e.message().to_string()))?;
        let Some(spec) = parsed.measured else {
            return Ok(Self::default());
        };
        let span = spec.span();
        let spec = spec.into_inner();
        for (key, map) in &spec.columns {
            let Some(dim) = dim_of(key) else {
                return Err(loc.error(
                    Some(span.clone()),
                    format!(
                        "[measured.columns] has no quantity '{key}'; expected {TIME}, {} or \
                         thrust_<j>_n",
                        QUANTITIES.map(|q| q.0).join(", ")
                    ),
                ));
            };
            if let Some(u) = &map.unit
                && dim.factor(u).is_none()
            {
                return Err(loc.error(
                    Some(span.clone()),
                    format!(
                        "[measured.columns] {key}: unknown unit '{u}' for a {dim:?}; expected \
                         one of {}",
                        dim.unit_list()
                    ),
                ));
            }
        }
        if let Some(s) = spec.start
            && !s.is_finite()
        {
            return Err(loc.error(Some(span), "[measured] start must be finite"));
        }
        Ok(spec)
    }

    /// The column name and SI factor of quantity `key`.
    pub fn column_of(&self, key: &str) -> (String, f64) {
        let map = self.columns.get(key);
        let name = map
            .and_then(|m| m.column.clone())
            .unwrap_or_else(|| key.to_string());
        let factor = map
            .and_then(|m| m.unit.as_deref())
            .and_then(|u| dim_of(key).and_then(|d| d.factor(u)))
            .unwrap_or(1.0);
        (name, factor)
    }
}

/// The JSON Schema of the `[measured]` table, as committed in
/// `schemas/measured.schema.json`.
pub fn json_schema() -> String {
    let schema = schemars::schema_for!(MeasuredSpec);
    serde_json::to_string_pretty(&schema).expect("a schema serialises") + "\n"
}

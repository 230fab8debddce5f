//! A dataset read back whole into named columns, one `Option` per cell, and written out
//! again.
//!
//! Golden comparisons and the report both need every column, whatever the campaign's
//! axes, so the table is generic: it keeps the Arrow kind of each column and nothing of
//! its meaning (that is [`crate::dataset`]'s). Metrics datasets are small (one row per
//! run), so reading them whole is fine.

use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt64Type};
use arrow_array::{Array, ArrayRef};
use arrow_schema::DataType;

use super::batch::Cell;
use super::error::OutputError;
use super::layout::{ColumnKind, ColumnSpec, TableLayout};
use super::part::{PartOptions, PartSummary, PartWriter};
use super::read::{footer_key_values, list_parts, normalize_batch, normalized_type, open_reader};

/// One column's values, one `Option` per row (`None` is a null).
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// A `UInt64` column.
    U64(Vec<Option<u64>>),
    /// A `Float64` column; NaN and infinities are kept bit for bit.
    F64(Vec<Option<f64>>),
    /// A `Utf8` column, or a dictionary of `Utf8` when `dict` is true.
    Str {
        /// The values.
        values: Vec<Option<String>>,
        /// Whether the file stores it dictionary-encoded (kept when written back).
        dict: bool,
    },
    /// A `Boolean` column.
    Bool(Vec<Option<bool>>),
}

impl Column {
    /// An empty column for a file column stored as `found`, after
    /// [`normalized_type`](super::read::normalized_type).
    fn empty(found: &DataType) -> Option<Self> {
        Some(match normalized_type(found) {
            DataType::UInt64 => Column::U64(Vec::new()),
            DataType::Float64 => Column::F64(Vec::new()),
            DataType::Boolean => Column::Bool(Vec::new()),
            DataType::Utf8 => Column::Str {
                values: Vec::new(),
                dict: false,
            },
            DataType::Dictionary(k, v) if *k == DataType::Int32 && *v == DataType::Utf8 => {
                Column::Str {
                    values: Vec::new(),
                    dict: true,
                }
            }
            _ => return None,
        })
    }

    /// The output kind that writes this column back.
    pub fn kind(&self) -> ColumnKind {
        match self {
            Column::U64(_) => ColumnKind::U64,
            Column::F64(_) => ColumnKind::F64,
            Column::Str { dict: false, .. } => ColumnKind::Utf8,
            Column::Str { dict: true, .. } => ColumnKind::Utf8Dict,
            Column::Bool(_) => ColumnKind::Bool,
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        match self {
            Column::U64(v) => v.len(),
            Column::F64(v) => v.len(),
            Column::Str { values, .. } => values.len(),
            Column::Bool(v) => v.len(),
        }
    }

    /// Whether the column has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The value in row `row`, as a cell for the output layer.
    pub fn cell(&self, row: usize) -> Cell<'_> {
        match self {
            Column::U64(v) => v[row].map_or(Cell::Null, Cell::U64),
            Column::F64(v) => v[row].map_or(Cell::Null, Cell::F64),
            Column::Str { values, .. } => values[row].as_deref().map_or(Cell::Null, Cell::Str),
            Column::Bool(v) => v[row].map_or(Cell::Null, Cell::Bool),
        }
    }

    /// The rows `rows` of this column, in that order.
    pub fn select(&self, rows: &[usize]) -> Self {
        fn pick<T: Clone>(v: &[T], rows: &[usize]) -> Vec<T> {
            rows.iter().map(|&r| v[r].clone()).collect()
        }
        match self {
            Column::U64(v) => Column::U64(pick(v, rows)),
            Column::F64(v) => Column::F64(pick(v, rows)),
            Column::Str { values, dict } => Column::Str {
                values: pick(values, rows),
                dict: *dict,
            },
            Column::Bool(v) => Column::Bool(pick(v, rows)),
        }
    }

    fn append(&mut self, array: &ArrayRef) {
        let n = array.len();
        let valid = |i: usize| !array.is_null(i);
        match self {
            Column::U64(v) => {
                let a = array.as_primitive::<UInt64Type>();
                v.extend((0..n).map(|i| valid(i).then(|| a.value(i))));
            }
            Column::F64(v) => {
                let a = array.as_primitive::<Float64Type>();
                v.extend((0..n).map(|i| valid(i).then(|| a.value(i))));
            }
            Column::Bool(v) => {
                let a = array.as_boolean();
                v.extend((0..n).map(|i| valid(i).then(|| a.value(i))));
            }
            Column::Str { values, .. } => {
                // A part another tool rewrote may store the words plainly where dfsim's
                // first part used a dictionary, or the other way round.
                let words = super::read::strings(array).expect("a string column");
                values.extend(words);
            }
        }
    }

    /// Whether a part's column of this kind can be appended: the same kind, strings of
    /// either layout counting as one.
    fn accepts(&self, other: &Column) -> bool {
        match (self, other) {
            (Column::Str { .. }, Column::Str { .. }) => true,
            _ => self.kind() == other.kind(),
        }
    }
}

/// A metrics dataset held in memory: named columns in file order, one row per run.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsTable {
    /// Column names, in file order.
    pub names: Vec<String>,
    /// Whether each column is nullable in the file.
    pub nullable: Vec<bool>,
    /// The columns, parallel to `names`.
    pub columns: Vec<Column>,
    /// The first part's footer key-value pairs (campaign hash, dfsim version, ...).
    pub key_value: Vec<(String, String)>,
}

impl MetricsTable {
    /// Reads every part of the dataset folder `dataset` (e.g. `DIR/metrics`).
    ///
    /// Fails when the folder holds no part, when parts disagree on their columns, or when
    /// a column has a type that metrics never use.
    pub fn read(dataset: &Path) -> Result<Self, OutputError> {
        let parts = list_parts(dataset)?;
        if parts.is_empty() {
            return Err(OutputError::EmptyDataset {
                path: dataset.to_path_buf(),
            });
        }
        let paths: Vec<PathBuf> = parts.into_iter().map(|p| p.path).collect();
        Self::read_files(&paths)
    }

    /// Reads the Parquet files `paths` (at least one) as one table: the parts of a
    /// dataset, or a table written as one file such as `DIR/sensitivity.parquet`.
    pub fn read_files(paths: &[PathBuf]) -> Result<Self, OutputError> {
        assert!(!paths.is_empty(), "a table is read from at least one file");
        let mut table: Option<MetricsTable> = None;
        for path in paths {
            let builder = open_reader(path)?;
            let schema = builder.schema().clone();
            let t = match &mut table {
                Some(t) => {
                    let same = schema.fields().len() == t.names.len()
                        && schema.fields().iter().zip(&t.columns).zip(&t.names).all(
                            |((f, c), n)| {
                                f.name() == n
                                    && Column::empty(f.data_type()).is_some_and(|e| c.accepts(&e))
                            },
                        );
                    if !same {
                        return Err(OutputError::PartsDisagree { path: path.clone() });
                    }
                    t
                }
                None => {
                    let mut columns = Vec::with_capacity(schema.fields().len());
                    for f in schema.fields() {
                        columns.push(Column::empty(f.data_type()).ok_or_else(|| {
                            OutputError::UnsupportedColumn {
                                path: path.clone(),
                                column: f.name().clone(),
                                found: f.data_type().to_string(),
                            }
                        })?);
                    }
                    let mut key_value = footer_key_values(builder.metadata());
                    key_value.retain(|(k, _)| !k.starts_with("ARROW:"));
                    table.insert(MetricsTable {
                        names: schema.fields().iter().map(|f| f.name().clone()).collect(),
                        nullable: schema.fields().iter().map(|f| f.is_nullable()).collect(),
                        columns,
                        key_value,
                    })
                }
            };
            let reader = builder.build().map_err(|e| OutputError::parquet(path, e))?;
            for batch in reader {
                let batch = batch.and_then(|b| normalize_batch(&b));
                let batch = batch.map_err(|e| OutputError::parquet(path, e.into()))?;
                for (c, array) in t.columns.iter_mut().zip(batch.columns()) {
                    c.append(array);
                }
            }
        }
        Ok(table.expect("at least one part was read"))
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Column::len)
    }

    /// The position of column `name`.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The column `name`.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.position(name).map(|i| &self.columns[i])
    }

    /// The rows `rows` of the table, in that order (a subset, a reordering).
    pub fn select(&self, rows: &[usize]) -> Self {
        Self {
            columns: self.columns.iter().map(|c| c.select(rows)).collect(),
            ..self.clone()
        }
    }

    /// The footer value of `key`.
    pub fn key_value(&self, key: &str) -> Option<&str> {
        self.key_value
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// The `run_id` column, with its row for each id; fails on a missing column, a null
    /// or a repeated id, which would make matching rows ambiguous.
    pub fn unique_run_ids(&self, dataset: &Path) -> Result<Vec<u64>, OutputError> {
        let Some(Column::U64(ids)) = self.column("run_id") else {
            return Err(OutputError::NoRunId {
                path: dataset.to_path_buf(),
            });
        };
        let mut out = Vec::with_capacity(ids.len());
        let mut seen = std::collections::HashSet::with_capacity(ids.len());
        for id in ids {
            let id = id.ok_or_else(|| OutputError::NoRunId {
                path: dataset.to_path_buf(),
            })?;
            if !seen.insert(id) {
                return Err(OutputError::DuplicateRunId {
                    path: dataset.to_path_buf(),
                    run_id: id,
                });
            }
            out.push(id);
        }
        Ok(out)
    }

    /// Writes the table as part `part` of the dataset folder `dataset` through the output
    /// layer (staged, then renamed), with the same columns, kinds and footer.
    pub fn write(&self, dataset: &Path, part: u32) -> Result<PartSummary, OutputError> {
        let specs = self
            .names
            .iter()
            .zip(&self.columns)
            .zip(&self.nullable)
            .map(|((n, c), &nullable)| {
                let s = ColumnSpec::new(n.clone(), c.kind(), "");
                if nullable { s.nullable() } else { s }
            })
            .collect();
        let layout = TableLayout::new(specs)?;
        let options = PartOptions {
            key_value: self.key_value.clone(),
            ..PartOptions::default()
        };
        let mut writer = PartWriter::create(dataset, part, &layout, &options)?;
        let mut row = Vec::with_capacity(self.columns.len());
        for r in 0..self.rows() {
            row.clear();
            row.extend(self.columns.iter().map(|c| c.cell(r)));
            writer.push_row(&row)?;
        }
        writer.finish()
    }
}

impl MetricsTable {
    /// A numeric column as f64 (UInt64 converted, nulls as NaN); `None` when the column
    /// is absent or not numeric.
    pub fn f64s(&self, name: &str) -> Option<Vec<f64>> {
        match self.column(name)? {
            Column::F64(v) => Some(v.iter().map(|x| x.unwrap_or(f64::NAN)).collect()),
            Column::U64(v) => Some(v.iter().map(|x| x.map_or(f64::NAN, |x| x as f64)).collect()),
            _ => None,
        }
    }

    /// The value of numeric column `name` at `row`, NaN when absent or null.
    pub fn value(&self, name: &str, row: usize) -> f64 {
        match self.column(name) {
            Some(Column::F64(v)) => v[row].unwrap_or(f64::NAN),
            Some(Column::U64(v)) => v[row].map_or(f64::NAN, |x| x as f64),
            _ => f64::NAN,
        }
    }

    /// Names of the Float64 and UInt64 columns, in file order.
    pub fn numeric_columns(&self) -> Vec<String> {
        (self.names.iter().zip(&self.columns))
            .filter(|(_, c)| matches!(c, Column::F64(_) | Column::U64(_)))
            .map(|(n, _)| n.clone())
            .collect()
    }

    /// Names of the grid-axis columns (`axis_*`), in file order.
    pub fn axis_columns(&self) -> Vec<String> {
        (self.names.iter())
            .filter(|n| n.starts_with("axis_"))
            .cloned()
            .collect()
    }

    /// A text column (`status`, `message`, `campaign`); `None` when absent.
    pub fn text(&self, name: &str) -> Option<&[Option<String>]> {
        match self.column(name) {
            Some(Column::Str { values, .. }) => Some(values),
            _ => None,
        }
    }

    /// The run ids in row order, or the row numbers when there is no `run_id` column;
    /// for display, where [`unique_run_ids`](Self::unique_run_ids) would be too strict.
    pub fn run_ids(&self) -> Vec<u64> {
        match self.column("run_id") {
            Some(Column::U64(v)) => v.iter().map(|x| x.unwrap_or(u64::MAX)).collect(),
            _ => (0..self.rows() as u64).collect(),
        }
    }

    /// Whether row `row` has status `ok`.
    pub fn is_ok(&self, row: usize) -> bool {
        self.text("status")
            .is_some_and(|s| s[row].as_deref() == Some("ok"))
    }
}

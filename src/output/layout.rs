//! Column declarations and the table layout they form.

use std::collections::HashMap;
use std::fmt;
use std::sync::Arc;

use arrow_schema::{DataType, Field, Schema, SchemaRef};

use super::error::OutputError;

/// The value type of a column, chosen among those every reader maps to a native type.
///
/// The set is kept small on purpose: `UInt64` survives pyarrow, pandas, Polars and
/// DuckDB unchanged, `Float64` carries NaN and infinities bit for bit, and a dictionary
/// of strings becomes `category`/`Categorical` where a reader has such a type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ColumnKind {
    /// Unsigned 64-bit integer (Arrow `UInt64`): run ids, seeds, counts.
    U64,
    /// IEEE 754 double (Arrow `Float64`): every physical quantity and metric.
    F64,
    /// UTF-8 string (Arrow `Utf8`): free text such as a failure message.
    Utf8,
    /// Boolean (Arrow `Boolean`): flags such as "saturated".
    Bool,
    /// Dictionary-encoded UTF-8 string (Arrow `Dictionary(Int32, Utf8)`), for columns
    /// with few distinct values such as a run status or a noise shape.
    Utf8Dict,
}

impl ColumnKind {
    /// The Arrow type this kind is written as; the single source of that mapping.
    pub fn arrow_type(self) -> DataType {
        match self {
            ColumnKind::U64 => DataType::UInt64,
            ColumnKind::F64 => DataType::Float64,
            ColumnKind::Utf8 => DataType::Utf8,
            ColumnKind::Bool => DataType::Boolean,
            ColumnKind::Utf8Dict => {
                DataType::Dictionary(Box::new(DataType::Int32), Box::new(DataType::Utf8))
            }
        }
    }

    /// Short lower-case name, as used in error messages.
    pub fn name(self) -> &'static str {
        match self {
            ColumnKind::U64 => "u64",
            ColumnKind::F64 => "f64",
            ColumnKind::Utf8 => "utf8",
            ColumnKind::Bool => "bool",
            ColumnKind::Utf8Dict => "utf8 dictionary",
        }
    }
}

impl fmt::Display for ColumnKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One column: its name, value type, nullability, unit and meaning.
///
/// The unit and description are not written into the Parquet file; they feed the column
/// documents rendered by [`layout_json`](super::layout_json) and
/// [`layout_markdown`](super::layout_markdown).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ColumnSpec {
    /// Column name as readers see it, with a unit suffix where the unit is not obvious
    /// (`settle_time_s`).
    pub name: String,
    /// Value type.
    pub kind: ColumnKind,
    /// Whether a row may leave this column null.
    pub nullable: bool,
    /// Physical unit (`"s"`, `"m/s^2"`), or `None` for dimensionless and non-numeric
    /// columns.
    pub unit: Option<String>,
    /// One-sentence description for the column document.
    pub doc: String,
}

impl ColumnSpec {
    /// A non-nullable column without a unit; chain [`nullable`](Self::nullable) and
    /// [`unit`](Self::unit) to refine it.
    pub fn new(name: impl Into<String>, kind: ColumnKind, doc: impl Into<String>) -> Self {
        ColumnSpec {
            name: name.into(),
            kind,
            nullable: false,
            unit: None,
            doc: doc.into(),
        }
    }

    /// Marks the column nullable.
    pub fn nullable(mut self) -> Self {
        self.nullable = true;
        self
    }

    /// Sets the physical unit.
    pub fn unit(mut self, unit: impl Into<String>) -> Self {
        self.unit = Some(unit.into());
        self
    }
}

/// An ordered list of uniquely named columns: the contract between a row producer, the
/// part files and the column documents.
///
/// Built once per table (the metrics layout depends on the campaign's grid axes) and
/// shared by every batch and writer of that table. Cloning is cheap.
#[derive(Debug, Clone)]
pub struct TableLayout {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    columns: Vec<ColumnSpec>,
    schema: SchemaRef,
    index: HashMap<String, usize>,
}

impl TableLayout {
    /// Checks the columns and builds the layout.
    ///
    /// Fails on an empty column list, an empty name or a duplicate name, since each would
    /// give a file that some reader rejects or misreads.
    pub fn new(columns: Vec<ColumnSpec>) -> Result<Self, OutputError> {
        if columns.is_empty() {
            return Err(OutputError::EmptyLayout);
        }
        let mut index = HashMap::with_capacity(columns.len());
        for (position, column) in columns.iter().enumerate() {
            if column.name.is_empty() {
                return Err(OutputError::EmptyColumnName { position });
            }
            if let Some(&first) = index.get(&column.name) {
                return Err(OutputError::DuplicateColumn {
                    name: column.name.clone(),
                    first,
                    second: position,
                });
            }
            index.insert(column.name.clone(), position);
        }
        let fields: Vec<Field> = columns
            .iter()
            .map(|c| Field::new(&c.name, c.kind.arrow_type(), c.nullable))
            .collect();
        let schema = Arc::new(Schema::new(fields));
        Ok(TableLayout {
            inner: Arc::new(Inner {
                columns,
                schema,
                index,
            }),
        })
    }

    /// The columns, in file order.
    pub fn columns(&self) -> &[ColumnSpec] {
        &self.inner.columns
    }

    /// Number of columns.
    pub fn len(&self) -> usize {
        self.inner.columns.len()
    }

    /// Always `false`: a layout has at least one column. Present for API symmetry.
    pub fn is_empty(&self) -> bool {
        self.inner.columns.is_empty()
    }

    /// Position of the column called `name`, so a producer can resolve names once and
    /// fill rows by position.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.inner.index.get(name).copied()
    }

    /// The Arrow schema every part of this table is written with.
    pub fn schema(&self) -> &SchemaRef {
        &self.inner.schema
    }

    /// Whether two layouts describe the same file schema (names, order, types,
    /// nullability); units and descriptions are ignored.
    pub fn same_schema(&self, other: &TableLayout) -> bool {
        Arc::ptr_eq(&self.inner, &other.inner) || self.inner.schema == other.inner.schema
    }
}

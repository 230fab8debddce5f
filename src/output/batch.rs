//! Columnar accumulation of rows, checked against a layout.

use std::sync::Arc;

use arrow_array::builder::{
    BooleanBuilder, Float64Builder, StringBuilder, StringDictionaryBuilder, UInt64Builder,
};
use arrow_array::types::Int32Type;
use arrow_array::{ArrayRef, RecordBatch};

use super::error::OutputError;
use super::layout::{ColumnKind, TableLayout};

/// One value of a row, borrowed from the producer so that appending allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cell<'a> {
    /// Value for a [`ColumnKind::U64`] column.
    U64(u64),
    /// Value for a [`ColumnKind::F64`] column; NaN and infinities are kept bit for bit.
    F64(f64),
    /// Value for a [`ColumnKind::Utf8`] or [`ColumnKind::Utf8Dict`] column.
    Str(&'a str),
    /// Value for a [`ColumnKind::Bool`] column.
    Bool(bool),
    /// No value; only allowed in a nullable column.
    Null,
}

impl Cell<'_> {
    /// What the cell holds, for error messages.
    fn describe(&self) -> &'static str {
        match self {
            Cell::U64(_) => "a u64",
            Cell::F64(_) => "an f64",
            Cell::Str(_) => "a string",
            Cell::Bool(_) => "a bool",
            Cell::Null => "null",
        }
    }

    fn fits(&self, kind: ColumnKind) -> bool {
        matches!(
            (self, kind),
            (Cell::U64(_), ColumnKind::U64)
                | (Cell::F64(_), ColumnKind::F64)
                | (Cell::Str(_), ColumnKind::Utf8 | ColumnKind::Utf8Dict)
                | (Cell::Bool(_), ColumnKind::Bool)
        )
    }
}

enum Builder {
    U64(UInt64Builder),
    F64(Float64Builder),
    Utf8(StringBuilder),
    Bool(BooleanBuilder),
    Utf8Dict(StringDictionaryBuilder<Int32Type>),
}

impl Builder {
    fn new(kind: ColumnKind, capacity: usize) -> Self {
        match kind {
            ColumnKind::U64 => Builder::U64(UInt64Builder::with_capacity(capacity)),
            ColumnKind::F64 => Builder::F64(Float64Builder::with_capacity(capacity)),
            ColumnKind::Utf8 => Builder::Utf8(StringBuilder::with_capacity(capacity, capacity * 8)),
            ColumnKind::Bool => Builder::Bool(BooleanBuilder::with_capacity(capacity)),
            ColumnKind::Utf8Dict => {
                Builder::Utf8Dict(StringDictionaryBuilder::with_capacity(capacity, 16, 256))
            }
        }
    }

    /// Appends a cell already checked by [`RowBatch::check_row`].
    fn append(&mut self, cell: Cell<'_>) -> Result<(), arrow_schema::ArrowError> {
        match (self, cell) {
            (Builder::U64(b), Cell::U64(v)) => b.append_value(v),
            (Builder::F64(b), Cell::F64(v)) => b.append_value(v),
            (Builder::Utf8(b), Cell::Str(v)) => b.append_value(v),
            (Builder::Bool(b), Cell::Bool(v)) => b.append_value(v),
            (Builder::Utf8Dict(b), Cell::Str(v)) => {
                b.append(v)?;
            }
            (Builder::U64(b), Cell::Null) => b.append_null(),
            (Builder::F64(b), Cell::Null) => b.append_null(),
            (Builder::Utf8(b), Cell::Null) => b.append_null(),
            (Builder::Bool(b), Cell::Null) => b.append_null(),
            (Builder::Utf8Dict(b), Cell::Null) => b.append_null(),
            _ => unreachable!("cell kinds are checked before appending"),
        }
        Ok(())
    }

    fn finish(&mut self) -> ArrayRef {
        match self {
            Builder::U64(b) => Arc::new(b.finish()),
            Builder::F64(b) => Arc::new(b.finish()),
            Builder::Utf8(b) => Arc::new(b.finish()),
            Builder::Bool(b) => Arc::new(b.finish()),
            Builder::Utf8Dict(b) => Arc::new(b.finish()),
        }
    }
}

/// Rows accumulated column by column for one layout.
///
/// A producer can fill a batch on its own thread and send it to the single writer, or
/// let [`PartWriter::push_row`](super::PartWriter::push_row) fill one internally.
/// Appending writes into per-column buffers sized up front, so a row allocates nothing
/// until the capacity is reached, and a row that does not fit the layout is refused
/// whole: the batch never holds half a row.
pub struct RowBatch {
    layout: TableLayout,
    builders: Vec<Builder>,
    rows: usize,
}

impl RowBatch {
    /// An empty batch for `layout`, with room for `capacity` rows before any buffer grows.
    pub fn with_capacity(layout: &TableLayout, capacity: usize) -> Self {
        let builders = layout
            .columns()
            .iter()
            .map(|c| Builder::new(c.kind, capacity))
            .collect();
        RowBatch {
            layout: layout.clone(),
            builders,
            rows: 0,
        }
    }

    /// The layout this batch is bound to.
    pub fn layout(&self) -> &TableLayout {
        &self.layout
    }

    /// Number of rows appended since the last [`take`](Self::take).
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Whether no row has been appended since the last [`take`](Self::take).
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Appends one row, given as one cell per column in layout order.
    ///
    /// Fails with [`OutputError::RowLength`], [`OutputError::CellType`] or
    /// [`OutputError::NullNotAllowed`] and leaves the batch unchanged when the row does
    /// not match the layout.
    pub fn push_row(&mut self, row: &[Cell<'_>]) -> Result<(), OutputError> {
        self.check_row(row)?;
        for (position, (builder, &cell)) in self.builders.iter_mut().zip(row).enumerate() {
            if let Err(source) = builder.append(cell) {
                // Only a dictionary with more than 2^31 distinct values gets here.
                return Err(OutputError::Arrow {
                    column: self.layout.columns()[position].name.clone(),
                    source,
                });
            }
        }
        self.rows += 1;
        Ok(())
    }

    fn check_row(&self, row: &[Cell<'_>]) -> Result<(), OutputError> {
        let columns = self.layout.columns();
        if row.len() != columns.len() {
            return Err(OutputError::RowLength {
                expected: columns.len(),
                found: row.len(),
            });
        }
        for (position, (spec, cell)) in columns.iter().zip(row).enumerate() {
            if cell.fits(spec.kind) {
                continue;
            }
            if *cell == Cell::Null {
                if spec.nullable {
                    continue;
                }
                return Err(OutputError::NullNotAllowed {
                    column: spec.name.clone(),
                    position,
                });
            }
            return Err(OutputError::CellType {
                column: spec.name.clone(),
                position,
                expected: spec.kind,
                found: cell.describe(),
            });
        }
        Ok(())
    }

    /// Moves the accumulated rows out as an Arrow record batch and empties this batch for
    /// the next rows (its buffers are handed to the record batch, so they are allocated
    /// afresh, once per batch rather than once per row).
    pub fn take(&mut self) -> RecordBatch {
        let arrays: Vec<ArrayRef> = self.builders.iter_mut().map(Builder::finish).collect();
        self.rows = 0;
        RecordBatch::try_new(Arc::clone(self.layout.schema()), arrays)
            .expect("builders follow the layout's schema and rows are checked before appending")
    }
}

impl std::fmt::Debug for RowBatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RowBatch")
            .field("columns", &self.layout.len())
            .field("rows", &self.rows)
            .finish()
    }
}

//! Errors of the output layer, and the differences between a file and a layout.

use std::fmt;
use std::io;
use std::path::PathBuf;

use arrow_schema::ArrowError;
use parquet::errors::ParquetError;

use super::layout::ColumnKind;

/// Everything that can go wrong while declaring, filling, writing or reading a table.
///
/// Each variant names the file or column involved, and its message says what to change.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// A layout was declared without columns.
    #[error("table layout has no columns; declare at least one column")]
    EmptyLayout,

    /// A column was declared with an empty name.
    #[error("column #{position} has an empty name; give every column a name")]
    EmptyColumnName {
        /// Zero-based position of the column in the layout.
        position: usize,
    },

    /// Two columns share a name, which readers cannot tell apart.
    #[error(
        "column '{name}' is declared twice (positions {first} and {second}); column names must be unique"
    )]
    DuplicateColumn {
        /// The repeated name.
        name: String,
        /// Position of the first declaration.
        first: usize,
        /// Position of the repeated declaration.
        second: usize,
    },

    /// A row has a different number of cells than the layout has columns.
    #[error(
        "row has {found} cells but the layout has {expected} columns; give one cell per column"
    )]
    RowLength {
        /// Number of columns in the layout.
        expected: usize,
        /// Number of cells in the row.
        found: usize,
    },

    /// A cell's type does not match its column.
    #[error("column '{column}' (#{position}) holds {expected} values, but the row gives {found}")]
    CellType {
        /// Column name.
        column: String,
        /// Zero-based column position.
        position: usize,
        /// The column's declared kind.
        expected: ColumnKind,
        /// What the cell held (`"a string"`, `"null"`, ...).
        found: &'static str,
    },

    /// A null was given for a column that is not nullable.
    #[error(
        "column '{column}' (#{position}) is not nullable, but the row gives null; give a value or declare the column nullable"
    )]
    NullNotAllowed {
        /// Column name.
        column: String,
        /// Zero-based column position.
        position: usize,
    },

    /// Arrow refused a value (in practice: a dictionary column ran out of keys).
    #[error("could not append to column '{column}': {source}")]
    Arrow {
        /// Column name.
        column: String,
        /// Arrow's error.
        source: ArrowError,
    },

    /// A batch built for one layout was given to a writer of another.
    #[error(
        "the batch's layout differs from the layout of {path}; build the batch from the writer's layout"
    )]
    BatchLayout {
        /// The part being written.
        path: PathBuf,
    },

    /// A writer option is out of range.
    #[error("invalid output option '{option}': {reason}")]
    InvalidOption {
        /// Option name, as in [`PartOptions`](super::PartOptions).
        option: &'static str,
        /// What is wrong and what is accepted.
        reason: String,
    },

    /// The dataset path cannot hold a dataset (no final component, or no parent).
    #[error("{path} cannot be a dataset folder: {reason}")]
    InvalidDatasetDir {
        /// The path given.
        path: PathBuf,
        /// Why it is unusable.
        reason: &'static str,
    },

    /// The part to be written already exists in the dataset.
    #[error(
        "part {path} already exists; choose an unused part index (list_parts shows the used ones)"
    )]
    PartExists {
        /// The existing part.
        path: PathBuf,
    },

    /// A dataset folder holds something other than `part-NNNNN.parquet` files.
    #[error(
        "{path} is not a part file (expected part-NNNNN.parquet); readers fail on stray files, so move it out of the dataset folder"
    )]
    StrayFile {
        /// The stray entry.
        path: PathBuf,
    },

    /// A file-system operation failed.
    #[error("could not {action} {path}: {source}")]
    Io {
        /// What was being done (`"create"`, `"rename into place"`, ...).
        action: &'static str,
        /// The path it was done to.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },

    /// The Parquet encoder or decoder failed.
    #[error("Parquet error in {path}: {source}")]
    Parquet {
        /// The file being written or read.
        path: PathBuf,
        /// The Parquet library's error.
        source: ParquetError,
    },

    /// A part's bytes do not match its checksum: a page checksum, or the one dfsim keeps
    /// in the footer.
    #[error(
        "{path} is corrupt: {reason}; delete it and run the campaign again with --resume to \
         recompute its runs"
    )]
    Corrupt {
        /// The part.
        path: PathBuf,
        /// Which checksum failed.
        reason: String,
    },

    /// A part lacks a column that was asked for.
    #[error("{path} has no column '{column}'")]
    ColumnNotFound {
        /// The part read.
        path: PathBuf,
        /// The missing column.
        column: String,
    },

    /// A column read back has another type than the reader needs.
    #[error("column '{column}' in {path} is {found}, but {expected} is needed")]
    ColumnType {
        /// The part read.
        path: PathBuf,
        /// Column name.
        column: String,
        /// Arrow type needed.
        expected: String,
        /// Arrow type found.
        found: String,
    },

    /// A column read back holds nulls where the reader needs values.
    #[error("column '{column}' in {path} holds nulls, but every row needs a value")]
    UnexpectedNull {
        /// The part read.
        path: PathBuf,
        /// Column name.
        column: String,
    },

    /// A written file does not match the layout it should follow.
    #[error(transparent)]
    Mismatch(#[from] Mismatch),

    /// A dataset folder read whole holds no part.
    #[error(
        "{path} holds no part-*.parquet; point at a folder written by `dfsim run` or `dfsim golden`"
    )]
    EmptyDataset {
        /// The dataset folder.
        path: PathBuf,
    },

    /// Parts of one dataset have different columns.
    #[error("{path} has other columns than the dataset's first part; a dataset holds one table")]
    PartsDisagree {
        /// The disagreeing part.
        path: PathBuf,
    },

    /// A column has a type that dfsim's tables never use.
    #[error(
        "{path}: column '{column}' is stored as {found}; metrics hold only UInt64, Float64, Utf8 and Boolean"
    )]
    UnsupportedColumn {
        /// The part.
        path: PathBuf,
        /// The column.
        column: String,
        /// Its Arrow type.
        found: String,
    },

    /// No usable `run_id` column.
    #[error("{path} has no run_id column of non-null UInt64 values; rows cannot be matched")]
    NoRunId {
        /// The dataset folder.
        path: PathBuf,
    },

    /// A `run_id` appears twice.
    #[error("{path} holds run_id {run_id} twice; rows cannot be matched")]
    DuplicateRunId {
        /// The dataset folder.
        path: PathBuf,
        /// The repeated id.
        run_id: u64,
    },
}

impl OutputError {
    pub(crate) fn io(action: &'static str, path: impl Into<PathBuf>, source: io::Error) -> Self {
        OutputError::Io {
            action,
            path: path.into(),
            source,
        }
    }

    pub(crate) fn parquet(path: impl Into<PathBuf>, source: ParquetError) -> Self {
        // The reader's only word for a page whose CRC (written by another tool) fails; it
        // may arrive wrapped in an Arrow error.
        if source.to_string().contains("Page CRC checksum mismatch") {
            return OutputError::Corrupt {
                path: path.into(),
                reason: "a page's CRC32 does not match its page header".into(),
            };
        }
        OutputError::Parquet {
            path: path.into(),
            source,
        }
    }
}

/// How a Parquet file departs from a layout: every difference found, not just the first,
/// so one run of a drift test shows the whole change.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{} does not match the layout: {}", path.display(), DisplayList(differences))]
pub struct Mismatch {
    /// The file checked.
    pub path: PathBuf,
    /// The differences: types and nullability, then order, then missing or renamed
    /// columns, then the file's extra columns.
    pub differences: Vec<Difference>,
}

/// One difference between a file's columns and a layout.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Difference {
    /// The layout's column is absent from the file.
    Missing {
        /// Position in the layout.
        position: usize,
        /// Column name.
        column: String,
    },
    /// The file has a column the layout does not declare.
    Unexpected {
        /// Position in the file.
        position: usize,
        /// Column name.
        column: String,
    },
    /// At the same position, the layout and the file name a column differently, and
    /// neither name appears elsewhere.
    Renamed {
        /// Position in both.
        position: usize,
        /// Name in the layout.
        expected: String,
        /// Name in the file.
        found: String,
    },
    /// A column present in both comes in another order relative to the others.
    Moved {
        /// Column name.
        column: String,
        /// Position in the layout.
        expected: usize,
        /// Position in the file.
        found: usize,
    },
    /// A column present in both has another Arrow type.
    Type {
        /// Column name.
        column: String,
        /// Arrow type in the layout.
        expected: String,
        /// Arrow type in the file.
        found: String,
    },
    /// A column present in both differs in nullability.
    Nullability {
        /// Column name.
        column: String,
        /// Nullable in the layout.
        expected: bool,
        /// Nullable in the file.
        found: bool,
    },
}

impl fmt::Display for Difference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn nullability(nullable: bool) -> &'static str {
            if nullable { "nullable" } else { "non-null" }
        }
        match self {
            Difference::Missing { position, column } => {
                write!(f, "column '{column}' (#{position}) is missing")
            }
            Difference::Unexpected { position, column } => {
                write!(f, "column '{column}' (#{position}) is not in the layout")
            }
            Difference::Renamed {
                position,
                expected,
                found,
            } => write!(f, "column #{position} is '{found}', expected '{expected}'"),
            Difference::Moved {
                column,
                expected,
                found,
            } => write!(f, "column '{column}' is at #{found}, expected #{expected}"),
            Difference::Type {
                column,
                expected,
                found,
            } => write!(f, "column '{column}' is {found}, expected {expected}"),
            Difference::Nullability {
                column,
                expected,
                found,
            } => write!(
                f,
                "column '{column}' is {}, expected {}",
                nullability(*found),
                nullability(*expected)
            ),
        }
    }
}

struct DisplayList<'a>(&'a [Difference]);

impl fmt::Display for DisplayList<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

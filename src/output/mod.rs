//! The output layer: table layouts, columnar row batches, Parquet part files, and tables
//! read back whole ([`MetricsTable`]).
//!
//! This module owns every file dfsim writes. Other modules produce rows and hand them
//! over as [`Cell`]s or [`RowBatch`]es; this module turns them into Parquet parts that
//! pyarrow, pandas, Polars and DuckDB all read as one dataset. It is generic over the
//! [`TableLayout`], because the metrics table gains one column per campaign grid axis
//! while the trajectories table is fixed.
//!
//! A dataset is a folder, such as `DIR/metrics/`, that holds nothing but
//! `part-NNNNN.parquet` or `part-NNNNN-MMMMM.parquet` files (shard, then sequence). A [`PartWriter`] builds its part under
//! `DIR/.staging/metrics/`, beside the dataset, under a name unique to that writer, then
//! `fsync`s and renames it into place, so a reader never sees a half-written or stray file,
//! and a writer dropped before [`PartWriter::finish`] leaves the dataset folder untouched.
//! Each part's footer carries the CRC32 of its pages, which every reader here verifies.
//!
//! What it must not do: run simulations, compute metrics, choose part indices, or know
//! what the columns mean. Column meaning comes from the caller's layout, and the part
//! index comes from the caller, which knows the shard and resume state.

mod batch;
mod doc;
mod error;
mod layout;
mod part;
mod read;
mod table;

pub use batch::{Cell, RowBatch};
pub use doc::{layout_json, layout_markdown};
pub use error::{Difference, Mismatch, OutputError};
pub use layout::{ColumnKind, ColumnSpec, TableLayout};
pub(crate) use part::stage_file;
pub use part::{
    DATA_BYTES_KEY, DATA_CRC32_KEY, PartOptions, PartSummary, PartWriter, part_file_name,
    part_file_name_seq, staged_prefix, staging_dir,
};
pub use read::{
    PartContents, PartFile, check_file_against_layout, is_foreign, list_parts, normalize_array,
    normalize_batch, normalize_schema, normalized_type, open_reader, parse_part_name, read_part,
    read_run_status, read_u64_column, strings,
};
pub use table::{Column, MetricsTable};

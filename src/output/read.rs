//! Reading a dataset back: listing its parts, one column across parts, and checking a
//! part's schema against a layout.

use std::collections::HashMap;
use std::fs::{self, File};
use std::io;
use std::path::{Path, PathBuf};

use arrow_array::{Array, UInt64Array};
use arrow_schema::DataType;
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use super::error::{Difference, Mismatch, OutputError};
use super::layout::TableLayout;

/// A part found in a dataset folder.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct PartFile {
    /// The part index parsed from the file name.
    pub index: u32,
    /// Path of the part.
    pub path: PathBuf,
}

/// Parses `part-NNNNN.parquet` (five or more digits) into its index.
fn parse_part_name(name: &str) -> Option<u32> {
    let digits = name.strip_prefix("part-")?.strip_suffix(".parquet")?;
    if digits.len() < 5 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The parts of a dataset, sorted by index, so a resumed campaign can pick the next free
/// index and read back what is already written.
///
/// A missing dataset folder is an empty dataset. Any entry that is not a part file is an
/// [`OutputError::StrayFile`], because it would break the readers of the dataset.
pub fn list_parts(dataset_dir: &Path) -> Result<Vec<PartFile>, OutputError> {
    let entries = match fs::read_dir(dataset_dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(OutputError::io("list", dataset_dir, e)),
    };
    let mut parts = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| OutputError::io("list", dataset_dir, e))?;
        let path = entry.path();
        let is_file = entry
            .file_type()
            .map_err(|e| OutputError::io("inspect", &path, e))?
            .is_file();
        match entry.file_name().to_str().and_then(parse_part_name) {
            Some(index) if is_file => parts.push(PartFile { index, path }),
            _ => return Err(OutputError::StrayFile { path }),
        }
    }
    parts.sort();
    Ok(parts)
}

fn open_reader(path: &Path) -> Result<ParquetRecordBatchReaderBuilder<File>, OutputError> {
    let file = File::open(path).map_err(|e| OutputError::io("open", path, e))?;
    ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| OutputError::parquet(path, e))
}

/// Every value of the `UInt64` column `name`, across all parts of the dataset in part
/// order; resume uses it to learn which `run_id`s are already written.
///
/// Fails if a part lacks the column, stores it as another type, or holds a null in it.
/// A missing dataset folder gives an empty list.
pub fn read_u64_column(dataset_dir: &Path, name: &str) -> Result<Vec<u64>, OutputError> {
    let mut values = Vec::new();
    for part in list_parts(dataset_dir)? {
        let path = &part.path;
        let builder = open_reader(path)?;
        let position = builder
            .schema()
            .fields()
            .iter()
            .position(|f| f.name() == name)
            .ok_or_else(|| OutputError::ColumnNotFound {
                path: path.clone(),
                column: name.to_string(),
            })?;
        let found = builder.schema().field(position).data_type();
        if *found != DataType::UInt64 {
            return Err(OutputError::ColumnType {
                path: path.clone(),
                column: name.to_string(),
                expected: DataType::UInt64.to_string(),
                found: found.to_string(),
            });
        }
        // Flat layouts: the n-th Arrow field is the n-th Parquet root column.
        let mask = ProjectionMask::roots(builder.parquet_schema(), [position]);
        let reader = builder
            .with_projection(mask)
            .build()
            .map_err(|e| OutputError::parquet(path, e))?;
        for batch in reader {
            let batch = batch.map_err(|e| OutputError::parquet(path, e.into()))?;
            let column = batch
                .column(0)
                .as_any()
                .downcast_ref::<UInt64Array>()
                .expect("the column's type was checked to be UInt64");
            if column.null_count() > 0 {
                return Err(OutputError::UnexpectedNull {
                    path: path.clone(),
                    column: name.to_string(),
                });
            }
            values.extend_from_slice(column.values());
        }
    }
    Ok(values)
}

/// Checks that the part at `path` has exactly the layout's columns, in order, with its
/// Arrow types and nullability; the drift test between code and written files.
///
/// Every difference is reported at once in [`OutputError::Mismatch`]. Units and
/// descriptions are not stored in files and are not compared.
pub fn check_file_against_layout(path: &Path, layout: &TableLayout) -> Result<(), OutputError> {
    let builder = open_reader(path)?;
    let found = builder.schema();
    let found_fields = found.fields();
    let expected_fields = layout.schema().fields();

    let mut found_at: HashMap<&str, usize> = HashMap::new();
    for (j, f) in found_fields.iter().enumerate() {
        found_at.entry(f.name().as_str()).or_insert(j);
    }

    let mut differences = Vec::new();
    let mut missing = Vec::new();
    let mut common_expected = Vec::new();
    for (i, e) in expected_fields.iter().enumerate() {
        let Some(&j) = found_at.get(e.name().as_str()) else {
            missing.push((i, e.name().clone()));
            continue;
        };
        common_expected.push((i, j));
        let f = &found_fields[j];
        if f.data_type() != e.data_type() {
            differences.push(Difference::Type {
                column: e.name().clone(),
                expected: e.data_type().to_string(),
                found: f.data_type().to_string(),
            });
        }
        if f.is_nullable() != e.is_nullable() {
            differences.push(Difference::Nullability {
                column: e.name().clone(),
                expected: e.is_nullable(),
                found: f.is_nullable(),
            });
        }
    }

    // A column counts as moved only if the columns both sides share come in another
    // order, so that a missing column does not make every later one look moved.
    let mut common_found = common_expected.clone();
    common_found.sort_by_key(|&(_, j)| j);
    for (rank, &(i, j)) in common_expected.iter().enumerate() {
        if common_found[rank].1 != j {
            differences.push(Difference::Moved {
                column: expected_fields[i].name().clone(),
                expected: i,
                found: j,
            });
        }
    }

    let mut unexpected: Vec<(usize, String)> = found_fields
        .iter()
        .enumerate()
        .filter(|(_, f)| layout.position(f.name()).is_none())
        .map(|(j, f)| (j, f.name().clone()))
        .collect();

    // A missing and an unexpected column at the same position read as a rename.
    for (position, column) in missing {
        if let Some(k) = unexpected.iter().position(|(j, _)| *j == position) {
            let (_, found) = unexpected.remove(k);
            differences.push(Difference::Renamed {
                position,
                expected: column,
                found,
            });
        } else {
            differences.push(Difference::Missing { position, column });
        }
    }
    differences.extend(
        unexpected
            .into_iter()
            .map(|(position, column)| Difference::Unexpected { position, column }),
    );

    if differences.is_empty() {
        Ok(())
    } else {
        Err(Mismatch {
            path: path.to_path_buf(),
            differences,
        }
        .into())
    }
}

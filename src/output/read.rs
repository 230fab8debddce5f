//! Reading a dataset back: listing its parts, one column across parts, and checking a
//! part's schema against a layout.
//!
//! Every part is opened through one function, which verifies the checksum dfsim writes in
//! the footer ([`DATA_CRC32_KEY`]) before anything is decoded, so `status`, `--resume`,
//! `merge` and `compare` all refuse a corrupt part by name ([`OutputError::Corrupt`]).
//!
//! Files that pandas, pyarrow, Polars or DuckDB rewrote are read too: their strings
//! (large, view or dictionary-encoded with any index type) are cast to the types dfsim
//! writes by [`normalize_batch`], and every codec those tools write (snappy, gzip, lz4,
//! zstd) is compiled in. Such a file is *foreign* (see [`is_foreign`]): dfsim's footer
//! checksum, if a tool copied it over, describes the original's bytes, so it is not
//! checked; the Parquet structure, the codecs' own framing and any page checksums the
//! writer emitted still are.

use std::collections::HashMap;
use std::fs::{self, File};
use std::io::{self, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use arrow_array::{Array, ArrayRef, RecordBatch, UInt64Array};
use arrow_schema::{ArrowError, DataType, Field, Schema};
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::file::metadata::ParquetMetaData;

use super::error::{Difference, Mismatch, OutputError};
use super::layout::TableLayout;
use super::part::{DATA_BYTES_KEY, DATA_CRC32_KEY};

/// A part found in a dataset folder.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct PartFile {
    /// The part index parsed from the file name (the shard, for a campaign's parts).
    pub index: u32,
    /// The sequence number of `part-{index}-{seq}.parquet`, or `None` for
    /// `part-{index}.parquet`; a shard that writes several parts numbers them this way.
    pub seq: Option<u32>,
    /// Path of the part.
    pub path: PathBuf,
}

/// Parses five or more ASCII digits.
fn parse_digits(digits: &str) -> Option<u32> {
    if digits.len() < 5 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// Parses `part-NNNNN.parquet` or `part-NNNNN-MMMMM.parquet` (five or more digits each)
/// into its index and sequence number.
pub fn parse_part_name(name: &str) -> Option<(u32, Option<u32>)> {
    let stem = name.strip_prefix("part-")?.strip_suffix(".parquet")?;
    match stem.split_once('-') {
        None => Some((parse_digits(stem)?, None)),
        Some((index, seq)) => Some((parse_digits(index)?, Some(parse_digits(seq)?))),
    }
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
            Some((index, seq)) if is_file => parts.push(PartFile { index, seq, path }),
            _ => return Err(OutputError::StrayFile { path }),
        }
    }
    parts.sort();
    Ok(parts)
}

/// Opens a part for reading, after checking its footer's checksum, if it has one.
///
/// Page checksums written by other tools are verified as the pages are decoded. Every
/// reader of dfsim's datasets opens parts through here, so none reads a corrupt part.
pub fn open_reader(path: &Path) -> Result<ParquetRecordBatchReaderBuilder<File>, OutputError> {
    let file = File::open(path).map_err(|e| OutputError::io("open", path, e))?;
    let for_check = file
        .try_clone()
        .map_err(|e| OutputError::io("open", path, e))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| OutputError::parquet(path, e))?;
    verify_checksum(path, for_check, builder.metadata())?;
    Ok(builder)
}

/// The `created_by` prefix of every file parquet-rs writes, and so of every dfsim part.
const DFSIM_WRITER: &str = "parquet-rs version ";

/// Whether a part was written by another program than dfsim (pyarrow, Polars, DuckDB):
/// its footer names another writer. A file dfsim wrote always names parquet-rs, and so
/// its checksum keys, when present, are its own.
pub fn is_foreign(meta: &ParquetMetaData) -> bool {
    !(meta.file_metadata().created_by()).is_some_and(|w| w.starts_with(DFSIM_WRITER))
}

/// The type dfsim's readers see for a column stored as `found`: strings of any layout
/// (`LargeUtf8`, `Utf8View`, a dictionary with any index and either string type) become
/// the `Utf8` and `Dictionary(Int32, Utf8)` dfsim writes; other types stay as they are.
pub fn normalized_type(found: &DataType) -> DataType {
    let is_text =
        |t: &DataType| matches!(t, DataType::Utf8 | DataType::LargeUtf8 | DataType::Utf8View);
    match found {
        DataType::LargeUtf8 | DataType::Utf8View => DataType::Utf8,
        DataType::Dictionary(_, v) if is_text(v) => {
            DataType::Dictionary(Box::new(DataType::Int32), Box::new(DataType::Utf8))
        }
        other => other.clone(),
    }
}

/// One column cast to its [`normalized_type`]; a column of that type already is returned
/// as it is, without a copy.
pub fn normalize_array(array: &ArrayRef) -> Result<ArrayRef, ArrowError> {
    let to = normalized_type(array.data_type());
    if *array.data_type() == to {
        return Ok(array.clone());
    }
    arrow_cast::cast(array, &to)
}

/// A schema with every field's type replaced by its [`normalized_type`].
pub fn normalize_schema(schema: &Schema) -> Schema {
    let fields: Vec<Field> = (schema.fields().iter())
        .map(|f| {
            f.as_ref()
                .clone()
                .with_data_type(normalized_type(f.data_type()))
        })
        .collect();
    Schema::new_with_metadata(fields, schema.metadata().clone())
}

/// A batch with every column cast to its [`normalized_type`], so that every reader
/// downstream sees the types dfsim writes, whichever tool wrote the file.
pub fn normalize_batch(batch: &RecordBatch) -> Result<RecordBatch, ArrowError> {
    if batch
        .schema()
        .fields()
        .iter()
        .all(|f| normalized_type(f.data_type()) == *f.data_type())
    {
        return Ok(batch.clone());
    }
    let columns = batch
        .columns()
        .iter()
        .map(normalize_array)
        .collect::<Result<Vec<_>, _>>()?;
    RecordBatch::try_new(
        std::sync::Arc::new(normalize_schema(&batch.schema())),
        columns,
    )
}

/// Recomputes the CRC32 of the bytes [`DATA_CRC32_KEY`] covers and compares it with the
/// footer's. A file without the key (an older dfsim) and a [foreign](is_foreign) file
/// pass unchecked: another tool that copied the key over rewrote the bytes it covers.
fn verify_checksum(path: &Path, file: File, meta: &ParquetMetaData) -> Result<(), OutputError> {
    if is_foreign(meta) {
        return Ok(());
    }
    let kv = meta.file_metadata().key_value_metadata();
    let get = |key: &str| {
        kv.and_then(|kv| kv.iter().find(|e| e.key == key))
            .map(|e| e.value.as_deref().unwrap_or_default())
    };
    let corrupt = |reason: String| OutputError::Corrupt {
        path: path.to_path_buf(),
        reason,
    };
    let (expected, covered) = match (get(DATA_CRC32_KEY), get(DATA_BYTES_KEY)) {
        (None, None) => return Ok(()),
        (Some(crc), Some(bytes)) => (
            u32::from_str_radix(crc, 16).ok().filter(|_| crc.len() == 8),
            bytes.parse::<u64>().ok(),
        ),
        _ => (None, None),
    };
    let (Some(expected), Some(covered)) = (expected, covered) else {
        return Err(corrupt(format!(
            "its footer's {DATA_CRC32_KEY} and {DATA_BYTES_KEY} are not a checksum and a length"
        )));
    };
    let mut file = file;
    let read = |e| OutputError::io("read", path, e);
    let len = file.metadata().map_err(read)?.len();
    // The footer is the last 8 + footer_len bytes: metadata, its length (u32 LE), "PAR1".
    let mut tail = [0; 8];
    file.seek(SeekFrom::Start(len.saturating_sub(8)))
        .and_then(|_| file.read_exact(&mut tail))
        .map_err(read)?;
    let footer_len = u64::from(u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]));
    if len
        .checked_sub(8 + footer_len)
        .is_none_or(|data| covered > data)
    {
        return Err(corrupt(format!(
            "its footer says the checksum covers {covered} bytes, more than the {len}-byte file \
             holds before its footer"
        )));
    }
    file.rewind().map_err(read)?;
    let mut hasher = crc32fast::Hasher::new();
    let mut buf = vec![0; 1 << 16];
    let mut data = file.take(covered);
    loop {
        let n = data.read(&mut buf).map_err(read)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    let found = hasher.finalize();
    if found != expected || data.limit() > 0 {
        return Err(corrupt(format!(
            "the CRC32 of its first {covered} bytes is {found:08x}, but its footer records \
             {expected:08x}"
        )));
    }
    Ok(())
}

/// The footer's key-value pairs, without the checksum keys, which describe one file's
/// bytes and must not be copied into another's footer.
pub(super) fn footer_key_values(meta: &ParquetMetaData) -> Vec<(String, String)> {
    meta.file_metadata()
        .key_value_metadata()
        .map(|kv| {
            kv.iter()
                .filter(|e| e.key != DATA_CRC32_KEY && e.key != DATA_BYTES_KEY)
                .map(|e| (e.key.clone(), e.value.clone().unwrap_or_default()))
                .collect()
        })
        .unwrap_or_default()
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

/// A part read back whole: its record batches and its footer key-value metadata.
pub type PartContents = (Vec<arrow_array::RecordBatch>, Vec<(String, String)>);

/// Every record batch of one part file, with all columns, and its footer key-value
/// metadata (without the checksum, which belongs to this file's bytes), with strings
/// normalised ([`normalize_batch`]); merge and retry use it to rewrite parts.
pub fn read_part(path: &Path) -> Result<PartContents, OutputError> {
    let builder = open_reader(path)?;
    let kv = footer_key_values(builder.metadata());
    let reader = builder.build().map_err(|e| OutputError::parquet(path, e))?;
    let mut batches = Vec::new();
    for batch in reader {
        let batch = batch.and_then(|b| normalize_batch(&b));
        batches.push(batch.map_err(|e| OutputError::parquet(path, e.into()))?);
    }
    Ok((batches, kv))
}

/// The `run_id` and `status` columns of one part, row by row, so resume can tell done
/// runs from failed ones without reading the metrics.
pub fn read_run_status(path: &Path) -> Result<Vec<(u64, String)>, OutputError> {
    let builder = open_reader(path)?;
    let find = |name: &str| {
        builder
            .schema()
            .fields()
            .iter()
            .position(|f| f.name() == name)
            .ok_or_else(|| OutputError::ColumnNotFound {
                path: path.to_path_buf(),
                column: name.to_string(),
            })
    };
    let (id_at, status_at) = (find("run_id")?, find("status")?);
    let mask = ProjectionMask::roots(builder.parquet_schema(), [id_at, status_at]);
    let reader = builder
        .with_projection(mask)
        .build()
        .map_err(|e| OutputError::parquet(path, e))?;
    let mut out = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| OutputError::parquet(path, e.into()))?;
        let (ids, status) = (
            batch.column_by_name("run_id"),
            batch.column_by_name("status"),
        );
        let bad = |column: &str| OutputError::ColumnType {
            path: path.to_path_buf(),
            column: column.to_string(),
            expected: "UInt64 run_id and a string status".into(),
            found: "another type".into(),
        };
        let ids = ids
            .and_then(|a| a.as_any().downcast_ref::<UInt64Array>())
            .ok_or_else(|| bad("run_id"))?;
        let status = status.ok_or_else(|| bad("status"))?;
        let status = normalize_array(status).map_err(|_| bad("status"))?;
        let text = strings(&status).ok_or_else(|| bad("status"))?;
        let text = text.into_iter().map(Option::unwrap_or_default);
        out.extend(ids.values().iter().copied().zip(text));
    }
    Ok(out)
}

/// The strings of a column of any string type (normalised first); nulls are `None`.
/// `None` for a column of another type.
pub fn strings(array: &ArrayRef) -> Option<Vec<Option<String>>> {
    let array = normalize_array(array).ok()?;
    let text = |s: Option<&str>| s.map(str::to_string);
    if let Some(s) = array.as_any().downcast_ref::<arrow_array::StringArray>() {
        return Some(s.iter().map(text).collect());
    }
    let d = array
        .as_any()
        .downcast_ref::<arrow_array::DictionaryArray<arrow_array::types::Int32Type>>()?;
    let words = d
        .values()
        .as_any()
        .downcast_ref::<arrow_array::StringArray>()?;
    Some(
        (0..d.len())
            .map(|i| (!d.is_null(i)).then(|| words.value(d.keys().value(i) as usize).to_string()))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use arrow_array::types::{Int8Type, UInt32Type};
    use arrow_array::{DictionaryArray, LargeStringArray, StringArray};

    use super::*;

    fn dict_utf8() -> DataType {
        DataType::Dictionary(Box::new(DataType::Int32), Box::new(DataType::Utf8))
    }

    /// What Polars and pandas write for dfsim's string columns reads as dfsim's own types,
    /// with the same words in the same rows and nulls kept.
    #[test]
    fn foreign_strings_become_dfsims_types() {
        let words = [Some("ok"), None, Some("diverged"), Some("ok")];
        let large: ArrayRef = Arc::new(LargeStringArray::from(words.to_vec()));
        let int8: ArrayRef = Arc::new(words.into_iter().collect::<DictionaryArray<Int8Type>>());
        let u32_large: ArrayRef = Arc::new(DictionaryArray::<UInt32Type>::new(
            arrow_array::UInt32Array::from(vec![Some(1), None, Some(0), Some(1)]),
            Arc::new(LargeStringArray::from(vec!["diverged", "ok"])),
        ));
        let schema = Schema::new(vec![
            Field::new("message", DataType::LargeUtf8, true),
            Field::new("status", int8.data_type().clone(), true),
            Field::new("campaign", u32_large.data_type().clone(), true),
            Field::new("run_id", DataType::UInt64, false),
        ]);
        let ids: ArrayRef = Arc::new(UInt64Array::from(vec![0, 1, 2, 3]));
        let batch = RecordBatch::try_new(
            Arc::new(schema),
            vec![large.clone(), int8.clone(), u32_large.clone(), ids.clone()],
        )
        .unwrap();
        let out = normalize_batch(&batch).unwrap();
        let types: Vec<DataType> = (out.schema().fields().iter())
            .map(|f| f.data_type().clone())
            .collect();
        assert_eq!(
            types,
            [DataType::Utf8, dict_utf8(), dict_utf8(), DataType::UInt64]
        );
        let expected: Vec<Option<String>> = words.iter().map(|w| w.map(str::to_string)).collect();
        for column in [&large, &int8, &u32_large] {
            assert_eq!(strings(column).unwrap(), expected, "{}", column.data_type());
        }
        assert!(
            Arc::ptr_eq(out.column(3), &ids),
            "a UInt64 column is not copied"
        );
        assert!(strings(&ids).is_none(), "numbers are not strings");
        let plain: ArrayRef = Arc::new(StringArray::from(words.to_vec()));
        assert!(Arc::ptr_eq(&normalize_array(&plain).unwrap(), &plain));
    }
}

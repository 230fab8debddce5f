//! Writing one Parquet part: staged beside the dataset under a name no other writer
//! shares, checksummed, synced, then renamed into place.

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::schema::types::ColumnPath;
use tempfile::NamedTempFile;

use super::batch::{Cell, RowBatch};
use super::error::OutputError;
use super::layout::{ColumnKind, TableLayout};

/// Name of the hidden folder, beside the dataset folders, where parts are built.
const STAGING: &str = ".staging";

/// Footer key of the CRC32 (IEEE, 8 lowercase hex digits) of the part's first
/// [`DATA_BYTES_KEY`] bytes: the magic and every page of every row group. parquet-rs does
/// not write page checksums, so dfsim writes this one; readers verify it on open.
pub const DATA_CRC32_KEY: &str = "dfsim.data_crc32";

/// Footer key of how many leading bytes [`DATA_CRC32_KEY`] covers (decimal): everything
/// written before the page indexes and the footer.
pub const DATA_BYTES_KEY: &str = "dfsim.data_bytes";

/// Most rows buffered as Arrow arrays before they are handed to the Parquet encoder.
const BATCH_ROWS: usize = 4096;

/// How a part is encoded, and the provenance stored in its footer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PartOptions {
    /// Most rows per row group (default: `65_536`). The encoder holds one row group in
    /// memory, so this bounds the writer's memory; readers can skip whole row groups.
    pub max_row_group_rows: usize,
    /// zstd compression level, 1 to 22 (default: `1`). Parquet's own default is no
    /// compression, so the level is always explicit. Each column chunk of a part is
    /// compressed by a fresh zstd context, whose tables are cleared first: at level 3
    /// that clearing (768 kB of tables for a chunk of some 32 kB) was most of the writer's
    /// work, some 4 k instructions a row, and level 1 (48 kB of tables) gives files within
    /// 0.3 % of level 3's size on the shipped campaigns. Only string columns are also
    /// dictionary-encoded: numeric metrics rarely repeat, and a dictionary made writing
    /// them 3-4 times slower.
    pub zstd_level: i32,
    /// Key-value pairs written to the file footer, where pyarrow, Polars and DuckDB read
    /// them: campaign hash, dfsim version, seed, start time. Keys must be unique and must
    /// not start with `ARROW:`, which Arrow reserves.
    pub key_value: Vec<(String, String)>,
}

impl Default for PartOptions {
    fn default() -> Self {
        PartOptions {
            max_row_group_rows: 65_536,
            zstd_level: 1,
            key_value: Vec::new(),
        }
    }
}

impl PartOptions {
    fn properties(&self, layout: &TableLayout) -> Result<WriterProperties, OutputError> {
        if self.max_row_group_rows == 0 {
            return Err(OutputError::InvalidOption {
                option: "max_row_group_rows",
                reason: "must be at least 1".into(),
            });
        }
        let level =
            ZstdLevel::try_new(self.zstd_level).map_err(|e| OutputError::InvalidOption {
                option: "zstd_level",
                reason: format!("{} is not a zstd level ({e})", self.zstd_level),
            })?;
        let mut pairs = Vec::with_capacity(self.key_value.len());
        for (i, (key, value)) in self.key_value.iter().enumerate() {
            if key.starts_with("ARROW:") {
                return Err(OutputError::InvalidOption {
                    option: "key_value",
                    reason: format!("key '{key}' is reserved by Arrow; choose another key"),
                });
            }
            if key == DATA_CRC32_KEY || key == DATA_BYTES_KEY {
                return Err(OutputError::InvalidOption {
                    option: "key_value",
                    reason: format!(
                        "key '{key}' is the part's checksum, which the writer adds; drop it"
                    ),
                });
            }
            if self.key_value[..i].iter().any(|(k, _)| k == key) {
                return Err(OutputError::InvalidOption {
                    option: "key_value",
                    reason: format!("key '{key}' is given twice; keys must be unique"),
                });
            }
            pairs.push(KeyValue::new(key.clone(), value.clone()));
        }
        // Parquet dictionary encoding pays off for strings, which repeat; numeric columns
        // are mostly unique metrics, where a dictionary costs 3-4x the write time and
        // grows the file, and zstd already packs the repeating ones (grid axes, counters).
        let mut builder = WriterProperties::builder()
            .set_compression(Compression::ZSTD(level))
            .set_dictionary_enabled(false)
            .set_max_row_group_row_count(Some(self.max_row_group_rows))
            .set_key_value_metadata((!pairs.is_empty()).then_some(pairs));
        for column in layout.columns() {
            if matches!(column.kind, ColumnKind::Utf8 | ColumnKind::Utf8Dict) {
                builder = builder
                    .set_column_dictionary_enabled(ColumnPath::from(column.name.as_str()), true);
            }
        }
        Ok(builder.build())
    }
}

/// What a finished part holds, so the caller can log it or record it in a manifest.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PartSummary {
    /// Final path of the part, inside the dataset folder.
    pub path: PathBuf,
    /// Rows written.
    pub rows: u64,
    /// Row groups written.
    pub row_groups: usize,
    /// File size in bytes.
    pub bytes: u64,
}

/// File name of part `index`: `part-{index:05}.parquet`, so that parts sort by index up
/// to 99 999 and stay distinct beyond.
pub fn part_file_name(index: u32) -> String {
    format!("part-{index:05}.parquet")
}

/// File name of part `seq` of shard `index`: `part-{index:05}-{seq:05}.parquet`. It
/// extends [`part_file_name`] so that a shard's parts sort together, in the order written.
pub fn part_file_name_seq(index: u32, seq: u32) -> String {
    format!("part-{index:05}-{seq:05}.parquet")
}

/// The staging folder for `dataset_dir`: `DIR/.staging/NAME` for a dataset `DIR/NAME`.
///
/// It sits beside the dataset, on the same file system so that the final rename is
/// atomic, and outside it so that readers of the dataset never see it.
pub fn staging_dir(dataset_dir: &Path) -> Result<PathBuf, OutputError> {
    let name = dataset_dir
        .file_name()
        .ok_or_else(|| OutputError::InvalidDatasetDir {
            path: dataset_dir.to_path_buf(),
            reason: "the path has no final folder name (it ends in '..' or is a root)",
        })?;
    let parent = dataset_dir
        .parent()
        .ok_or_else(|| OutputError::InvalidDatasetDir {
            path: dataset_dir.to_path_buf(),
            reason: "the path has no parent folder to hold the staging folder",
        })?;
    Ok(parent.join(STAGING).join(name))
}

/// Writes one part of a dataset, as Parquet with zstd, bounded row groups and provenance
/// in the footer.
///
/// The part is built in the [staging folder](staging_dir) and appears in the dataset
/// folder only when [`finish`](Self::finish) has written, synced and renamed it. The
/// staged file's name is unique to this writer, so `finish` publishes exactly the bytes
/// this writer wrote. Dropping the writer before then removes the staged file and leaves
/// the dataset folder as it was, so an interrupted campaign never leaves a partial part
/// for readers to trip on.
///
/// ```no_run
/// use dfsim::output::{Cell, ColumnKind, ColumnSpec, PartOptions, PartWriter, TableLayout};
/// # fn main() -> Result<(), dfsim::output::OutputError> {
/// let layout = TableLayout::new(vec![
///     ColumnSpec::new("run_id", ColumnKind::U64, "Run identifier"),
///     ColumnSpec::new("settle_time_s", ColumnKind::F64, "Settling time").unit("s"),
/// ])?;
/// let options = PartOptions {
///     key_value: vec![("dfsim_version".into(), "0.1.0".into())],
///     ..PartOptions::default()
/// };
/// let mut part = PartWriter::create("out/metrics".as_ref(), 0, &layout, &options)?;
/// part.push_row(&[Cell::U64(7), Cell::F64(12.5)])?;
/// let summary = part.finish()?; // out/metrics/part-00000.parquet
/// # let _ = summary; Ok(()) }
/// ```
pub struct PartWriter {
    layout: TableLayout,
    writer: Option<ArrowWriter<Staged>>,
    batch: RowBatch,
    batch_rows: usize,
    staged: PathBuf,
    dataset_dir: PathBuf,
    final_path: PathBuf,
    rows: u64,
    /// Replace an existing part of the same name on finish (see [`PartWriter::rewrite`]).
    replace: bool,
}

/// The staged file, wrapped so that every byte the encoder writes is counted and
/// checksummed on its way to disk.
type Staged = Checksummed<NamedTempFile>;

/// Passes bytes through and keeps the CRC32 and the count of all of them, so the footer
/// can carry the checksum of the pages without reading the file back.
struct Checksummed<W> {
    inner: W,
    crc: crc32fast::Hasher,
    bytes: u64,
}

impl<W: Write> Write for Checksummed<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.crc.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// Prefix of every file the writer of shard `shard` stages: `part-NNNNN-`. The staged
/// name continues with the part's (or, for a rewrite, `rewrite-` and the part's) name and
/// a random suffix, so two writers never share a staged file, and a process that holds
/// the shard's lock knows every staged file with this prefix belongs to a writer that is
/// gone.
pub fn staged_prefix(shard: u32) -> String {
    format!("part-{shard:05}-")
}

/// Creates `DIR/PREFIX<random>SUFFIX` with `O_EXCL`, so that no other process opens
/// the same file, with the permissions `File::create` gives (0666 less the umask) rather
/// than tempfile's private 0600: results folders are shared.
pub(crate) fn stage_file(dir: &Path, prefix: &str, suffix: &str) -> io::Result<NamedTempFile> {
    let mut builder = tempfile::Builder::new();
    builder.prefix(prefix).suffix(suffix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(fs::Permissions::from_mode(0o666));
    }
    builder.tempfile_in(dir)
}

impl PartWriter {
    /// Starts part `index` of the dataset in `dataset_dir`.
    ///
    /// Creates the staging folder if needed, but not the dataset folder, which is
    /// created on [`finish`](Self::finish). Fails with [`OutputError::PartExists`] if the
    /// part is already in the dataset: parts are never overwritten.
    pub fn create(
        dataset_dir: &Path,
        index: u32,
        layout: &TableLayout,
        options: &PartOptions,
    ) -> Result<Self, OutputError> {
        Self::create_named(dataset_dir, &part_file_name(index), layout, options)
    }

    /// Starts the part called `file_name` (see [`part_file_name_seq`]) of the dataset in
    /// `dataset_dir`; otherwise as [`create`](Self::create). The staged file is named
    /// after it (see [`staged_prefix`]).
    pub fn create_named(
        dataset_dir: &Path,
        file_name: &str,
        layout: &TableLayout,
        options: &PartOptions,
    ) -> Result<Self, OutputError> {
        let final_path = dataset_dir.join(file_name);
        if final_path.exists() {
            return Err(OutputError::PartExists { path: final_path });
        }
        Self::start(dataset_dir, file_name, file_name, layout, options, false)
    }

    /// Starts a new version of the existing part `file_name`, which
    /// [`finish`](Self::finish) renames over the old one in a single atomic step, so a
    /// reader or a crash sees either the old part or the new one, never both or neither.
    /// Retrying failed runs uses it to drop their rows; `shard` is the rewriting writer's
    /// shard, whose [prefix](staged_prefix) the staged file carries.
    pub fn rewrite(
        dataset_dir: &Path,
        file_name: &str,
        shard: u32,
        layout: &TableLayout,
        options: &PartOptions,
    ) -> Result<Self, OutputError> {
        let staged = format!("{}rewrite-{file_name}", staged_prefix(shard));
        Self::start(dataset_dir, file_name, &staged, layout, options, true)
    }

    fn start(
        dataset_dir: &Path,
        file_name: &str,
        staged_name: &str,
        layout: &TableLayout,
        options: &PartOptions,
        replace: bool,
    ) -> Result<Self, OutputError> {
        assert!(
            super::read::parse_part_name(file_name).is_some(),
            "part names are part-NNNNN.parquet or part-NNNNN-MMMMM.parquet, not {file_name}"
        );
        let props = options.properties(layout)?;
        let staging = staging_dir(dataset_dir)?;
        fs::create_dir_all(&staging)
            .map_err(|e| OutputError::io("create the staging folder", &staging, e))?;
        let file = stage_file(&staging, &format!("{staged_name}."), ".tmp")
            .map_err(|e| OutputError::io("create a staged part in", &staging, e))?;
        let staged = file.path().to_path_buf();
        let sink = Checksummed {
            inner: file,
            crc: crc32fast::Hasher::new(),
            bytes: 0,
        };
        let writer = ArrowWriter::try_new(sink, layout.schema().clone(), Some(props))
            .map_err(|e| OutputError::parquet(&staged, e))?;
        let batch_rows = options.max_row_group_rows.min(BATCH_ROWS);
        Ok(PartWriter {
            layout: layout.clone(),
            writer: Some(writer),
            batch: RowBatch::with_capacity(layout, batch_rows),
            batch_rows,
            staged,
            dataset_dir: dataset_dir.to_path_buf(),
            final_path: dataset_dir.join(file_name),
            rows: 0,
            replace,
        })
    }

    /// The layout this part is written with.
    pub fn layout(&self) -> &TableLayout {
        &self.layout
    }

    /// Where the part will be once finished.
    pub fn path(&self) -> &Path {
        &self.final_path
    }

    /// Where the part is staged until then.
    pub fn staged_path(&self) -> &Path {
        &self.staged
    }

    /// Rows accepted so far.
    pub fn rows(&self) -> u64 {
        self.rows + self.batch.len() as u64
    }

    /// Appends one row, one cell per column in layout order.
    ///
    /// A row that does not match the layout is refused with the specific error and the
    /// part is unchanged; the writer stays usable.
    pub fn push_row(&mut self, row: &[Cell<'_>]) -> Result<(), OutputError> {
        self.batch.push_row(row)?;
        if self.batch.len() >= self.batch_rows {
            self.flush_batch()?;
        }
        Ok(())
    }

    /// Appends every row of `batch` and empties it, for producers that fill batches on
    /// their own threads.
    pub fn write_batch(&mut self, batch: &mut RowBatch) -> Result<(), OutputError> {
        if !batch.layout().same_schema(&self.layout) {
            return Err(OutputError::BatchLayout {
                path: self.final_path.clone(),
            });
        }
        // Rows pushed one by one come first, so the file keeps the order of arrival.
        self.flush_batch()?;
        self.rows += write_rows(&mut self.writer, &self.staged, batch)?;
        Ok(())
    }

    /// Appends an Arrow record batch read back from another part of the same layout, for
    /// merging and rewriting parts without a round trip through [`Cell`]s.
    pub fn write_record_batch(
        &mut self,
        batch: &arrow_array::RecordBatch,
    ) -> Result<(), OutputError> {
        if batch.schema().fields() != self.layout.schema().fields() {
            return Err(OutputError::BatchLayout {
                path: self.final_path.clone(),
            });
        }
        self.flush_batch()?;
        if batch.num_rows() == 0 {
            return Ok(());
        }
        self.writer
            .as_mut()
            .expect("the Arrow writer lives until finish consumes the part")
            .write(batch)
            .map_err(|e| OutputError::parquet(&self.staged, e))?;
        self.rows += batch.num_rows() as u64;
        Ok(())
    }

    fn flush_batch(&mut self) -> Result<(), OutputError> {
        self.rows += write_rows(&mut self.writer, &self.staged, &mut self.batch)?;
        Ok(())
    }

    /// Writes the checksum and the footer, syncs the file, renames exactly this file into
    /// the dataset folder and syncs that folder, so that after a crash the part is either
    /// whole or absent.
    pub fn finish(mut self) -> Result<PartSummary, OutputError> {
        self.flush_batch()?;
        let mut writer = self
            .writer
            .take()
            .expect("the Arrow writer lives until finish consumes the part");
        let staged = self.staged.clone();
        let parquet_err = |e| OutputError::parquet(&staged, e);
        // Every row group reaches the file before the checksum is read, so it covers every
        // page; what follows (page indexes, footer) is not covered.
        writer.flush().map_err(parquet_err)?;
        writer
            .sync()
            .map_err(|e| OutputError::io("write", &staged, e))?;
        let row_groups = writer.flushed_row_groups().len();
        let sink = writer.inner();
        let (crc, covered) = (sink.crc.clone().finalize(), sink.bytes);
        writer.append_key_value_metadata(KeyValue::new(
            DATA_CRC32_KEY.to_string(),
            format!("{crc:08x}"),
        ));
        writer.append_key_value_metadata(KeyValue::new(
            DATA_BYTES_KEY.to_string(),
            covered.to_string(),
        ));
        // `into_inner` writes the footer; calling `finish` first would write it twice.
        let sink = writer.into_inner().map_err(parquet_err)?;
        let file = sink.inner;
        file.as_file()
            .sync_all()
            .map_err(|e| OutputError::io("sync", &staged, e))?;
        let bytes = file
            .as_file()
            .metadata()
            .map_err(|e| OutputError::io("read the size of", &staged, e))?
            .len();
        if bytes != sink.bytes {
            let e = io::Error::other(format!(
                "the staged file holds {bytes} bytes but {} were written",
                sink.bytes
            ));
            return Err(OutputError::io("publish", &staged, e));
        }
        self.publish(file)?;
        Ok(PartSummary {
            path: self.final_path.clone(),
            rows: self.rows,
            row_groups,
            bytes,
        })
    }

    /// Renames the staged file into the dataset folder: over the old part for a rewrite,
    /// and otherwise only if no part of that name exists (atomically, so two writers
    /// racing for one name cannot both win).
    fn publish(&self, file: NamedTempFile) -> Result<(), OutputError> {
        if !self.dataset_dir.is_dir() {
            fs::create_dir_all(&self.dataset_dir)
                .map_err(|e| OutputError::io("create the dataset folder", &self.dataset_dir, e))?;
            if let Some(parent) = self.dataset_dir.parent() {
                sync_dir(parent)?;
            }
        }
        let persisted = if self.replace {
            file.persist(&self.final_path)
        } else {
            file.persist_noclobber(&self.final_path)
        };
        // On failure the staged file is dropped with the error, which removes it.
        match persisted {
            Ok(_) => sync_dir(&self.dataset_dir),
            Err(e) if e.error.kind() == io::ErrorKind::AlreadyExists => {
                Err(OutputError::PartExists {
                    path: self.final_path.clone(),
                })
            }
            Err(e) => Err(OutputError::io(
                "rename into place",
                &self.final_path,
                e.error,
            )),
        }
    }
}

impl std::fmt::Debug for PartWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PartWriter")
            .field("path", &self.final_path)
            .field("staged", &self.staged)
            .field("rows", &self.rows())
            .finish()
    }
}

/// Encodes and empties `batch`, returning how many rows it held.
fn write_rows(
    writer: &mut Option<ArrowWriter<Staged>>,
    staged: &Path,
    batch: &mut RowBatch,
) -> Result<u64, OutputError> {
    if batch.is_empty() {
        return Ok(0);
    }
    let rows = batch.len() as u64;
    let record = batch.take();
    writer
        .as_mut()
        .expect("the Arrow writer lives until finish consumes the part")
        .write(&record)
        .map_err(|e| OutputError::parquet(staged, e))?;
    Ok(rows)
}

/// Makes a folder's entries durable, so a rename survives a crash.
#[cfg(unix)]
fn sync_dir(dir: &Path) -> Result<(), OutputError> {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| OutputError::io("sync the folder", dir, e))
}

/// Folders cannot be opened for syncing here; the rename is still atomic.
#[cfg(not(unix))]
fn sync_dir(_dir: &Path) -> Result<(), OutputError> {
    Ok(())
}

//! Tests of the output layer: part files, their footer, the dataset folder's contents,
//! determinism, row checks, schema drift and reading back.

use std::fs::{self, File};
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, Int32Type, UInt64Type};
use arrow_array::{Array, RecordBatch};
use dfsim::output::{
    Cell, ColumnKind, ColumnSpec, DATA_BYTES_KEY, DATA_CRC32_KEY, Difference, MetricsTable,
    OutputError, PartOptions, PartWriter, RowBatch, TableLayout, check_file_against_layout,
    layout_json, layout_markdown, list_parts, read_part, read_run_status, read_u64_column,
    staged_prefix,
};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::Compression;

// ---------------------------------------------------------------------------------------
// Reference table: every column kind, nullable and not, and values that stress each one.

fn every_kind_layout() -> TableLayout {
    TableLayout::new(vec![
        ColumnSpec::new("run_id", ColumnKind::U64, "Run identifier"),
        ColumnSpec::new("qp_iters", ColumnKind::U64, "QP iterations").nullable(),
        ColumnSpec::new("settle_time_s", ColumnKind::F64, "Settling time").unit("s"),
        ColumnSpec::new("rms_err_m", ColumnKind::F64, "RMS error")
            .unit("m")
            .nullable(),
        ColumnSpec::new("message", ColumnKind::Utf8, "Failure message").nullable(),
        ColumnSpec::new("status", ColumnKind::Utf8Dict, "Run status"),
        ColumnSpec::new("noise_shape", ColumnKind::Utf8Dict, "Noise shape").nullable(),
        ColumnSpec::new("saturated", ColumnKind::Bool, "Actuator saturated"),
        ColumnSpec::new("converged", ColumnKind::Bool, "Solver converged").nullable(),
    ])
    .unwrap()
}

/// Values read back from a file, owned, with floats as bits so NaN compares exactly.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Value {
    U64(u64),
    F64Bits(u64),
    Str(String),
    Bool(bool),
    Null,
}

impl Value {
    fn of(cell: &Cell<'_>) -> Self {
        match *cell {
            Cell::U64(v) => Value::U64(v),
            Cell::F64(v) => Value::F64Bits(v.to_bits()),
            Cell::Str(s) => Value::Str(s.to_string()),
            Cell::Bool(b) => Value::Bool(b),
            Cell::Null => Value::Null,
        }
    }
}

const SPECIAL_F64: [f64; 10] = [
    f64::NAN,
    -f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    -0.0,
    0.0,
    f64::MIN_POSITIVE / 4.0, // subnormal
    f64::MAX,
    1.0e-300,
    std::f64::consts::PI,
];

/// A quiet NaN with a payload, which a careless encoder would canonicalise.
fn nan_with_payload() -> f64 {
    f64::from_bits(0x7ff8_0000_dead_beef)
}

const STATUSES: [&str; 3] = ["Solved", "MaxIterations", "Diverged"];

/// Row `i` of the reference table; strings are built by the caller so cells can borrow.
fn reference_row<'a>(i: u64, message: &'a str) -> Vec<Cell<'a>> {
    let x = if i == 3 {
        nan_with_payload()
    } else {
        SPECIAL_F64[(i % 10) as usize]
    };
    vec![
        Cell::U64(if i == 1 { u64::MAX } else { i }),
        if i.is_multiple_of(4) {
            Cell::Null
        } else {
            Cell::U64(i * 3)
        },
        Cell::F64(x),
        if i.is_multiple_of(5) {
            Cell::Null
        } else {
            Cell::F64(-x)
        },
        if i.is_multiple_of(3) {
            Cell::Null
        } else {
            Cell::Str(message)
        },
        Cell::Str(STATUSES[(i % 3) as usize]),
        if i.is_multiple_of(7) {
            Cell::Null
        } else {
            Cell::Str("white")
        },
        Cell::Bool(i.is_multiple_of(2)),
        if i.is_multiple_of(6) {
            Cell::Null
        } else {
            Cell::Bool(i % 3 == 1)
        },
    ]
}

fn messages(rows: u64) -> Vec<String> {
    (0..rows).map(|i| format!("run {i}: ünïcode ✓")).collect()
}

fn reference_rows(messages: &[String]) -> Vec<Vec<Cell<'_>>> {
    messages
        .iter()
        .enumerate()
        .map(|(i, m)| reference_row(i as u64, m))
        .collect()
}

fn options(max_row_group_rows: usize) -> PartOptions {
    PartOptions {
        max_row_group_rows,
        zstd_level: 3,
        key_value: vec![
            ("campaign_hash".into(), "abc123".into()),
            ("dfsim_version".into(), "0.1.0".into()),
            ("seed".into(), "42".into()),
        ],
    }
}

fn write_part(
    dataset: &Path,
    index: u32,
    layout: &TableLayout,
    rows: &[Vec<Cell<'_>>],
    opts: &PartOptions,
) -> PathBuf {
    let mut part = PartWriter::create(dataset, index, layout, opts).unwrap();
    for row in rows {
        part.push_row(row).unwrap();
    }
    let summary = part.finish().unwrap();
    assert_eq!(summary.rows, rows.len() as u64);
    summary.path
}

fn read_batches(path: &Path) -> Vec<RecordBatch> {
    ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap())
        .unwrap()
        .build()
        .unwrap()
        .map(Result::unwrap)
        .collect()
}

/// The file's rows as owned values, column kinds taken from the layout.
fn read_values(path: &Path, layout: &TableLayout) -> Vec<Vec<Value>> {
    let mut rows = Vec::new();
    for batch in read_batches(path) {
        for r in 0..batch.num_rows() {
            let row = layout
                .columns()
                .iter()
                .enumerate()
                .map(|(c, spec)| {
                    let col = batch.column(c);
                    if col.is_null(r) {
                        return Value::Null;
                    }
                    match spec.kind {
                        ColumnKind::U64 => Value::U64(col.as_primitive::<UInt64Type>().value(r)),
                        ColumnKind::F64 => {
                            Value::F64Bits(col.as_primitive::<Float64Type>().value(r).to_bits())
                        }
                        ColumnKind::Utf8 => Value::Str(col.as_string::<i32>().value(r).into()),
                        ColumnKind::Bool => Value::Bool(col.as_boolean().value(r)),
                        ColumnKind::Utf8Dict => {
                            let dict = col.as_dictionary::<Int32Type>();
                            let key = dict.keys().value(r) as usize;
                            Value::Str(dict.values().as_string::<i32>().value(key).into())
                        }
                    }
                })
                .collect();
            rows.push(row);
        }
    }
    rows
}

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    names
}

// ---------------------------------------------------------------------------------------
// Part files.

#[test]
fn every_column_kind_round_trips_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(1000);
    let rows = reference_rows(&messages);
    let path = write_part(&dataset, 0, &layout, &rows, &options(128));

    let expected: Vec<Vec<Value>> = rows
        .iter()
        .map(|r| r.iter().map(Value::of).collect())
        .collect();
    let found = read_values(&path, &layout);
    assert_eq!(found.len(), expected.len());
    for (i, (f, e)) in found.iter().zip(&expected).enumerate() {
        assert_eq!(f, e, "row {i} differs");
    }
    // The file's schema is the layout's, dictionary and nullability included.
    check_file_against_layout(&path, &layout).unwrap();
}

#[test]
fn footer_holds_zstd_and_key_value_metadata() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(300);
    let path = write_part(
        &dataset,
        0,
        &layout,
        &reference_rows(&messages),
        &options(100),
    );

    let builder = ParquetRecordBatchReaderBuilder::try_new(File::open(&path).unwrap()).unwrap();
    let meta = builder.metadata();
    assert!(meta.num_row_groups() > 0);
    for rg in meta.row_groups() {
        for col in rg.columns() {
            assert!(
                matches!(col.compression(), Compression::ZSTD(_)),
                "column {} is {:?}",
                col.column_path(),
                col.compression()
            );
        }
    }
    // Strings are dictionary-encoded, numbers are not (see PartOptions).
    let rg = meta.row_group(0);
    for (spec, col) in layout.columns().iter().zip(rg.columns()) {
        let dictionary = col.dictionary_page_offset().is_some();
        let strings = matches!(spec.kind, ColumnKind::Utf8 | ColumnKind::Utf8Dict);
        assert_eq!(dictionary, strings, "dictionary encoding of {}", spec.name);
    }
    let kv = meta.file_metadata().key_value_metadata().unwrap();
    for (key, value) in &options(100).key_value {
        let found = kv.iter().find(|e| &e.key == key).unwrap_or_else(|| {
            panic!("key '{key}' missing from the footer");
        });
        assert_eq!(found.value.as_deref(), Some(value.as_str()));
    }
}

#[test]
fn row_groups_are_bounded() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(1050);
    let rows = reference_rows(&messages);
    let mut part = PartWriter::create(&dataset, 0, &layout, &options(100)).unwrap();
    for row in &rows {
        part.push_row(row).unwrap();
    }
    let summary = part.finish().unwrap();
    assert_eq!(summary.row_groups, 11);

    let builder =
        ParquetRecordBatchReaderBuilder::try_new(File::open(&summary.path).unwrap()).unwrap();
    let meta = builder.metadata();
    assert_eq!(meta.num_row_groups(), 11);
    let sizes: Vec<i64> = meta.row_groups().iter().map(|rg| rg.num_rows()).collect();
    assert!(sizes.iter().all(|&n| n <= 100), "row groups {sizes:?}");
    assert_eq!(sizes.iter().sum::<i64>(), 1050);
}

#[test]
fn dataset_folder_holds_only_parts_after_finish() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(50);
    let rows = reference_rows(&messages);
    write_part(&dataset, 0, &layout, &rows[..20], &options(16));
    write_part(&dataset, 7, &layout, &rows[20..], &options(16));

    assert_eq!(
        entries(&dataset),
        ["part-00000.parquet", "part-00007.parquet"]
    );
    // Staging lives beside the dataset and is left empty.
    assert_eq!(entries(tmp.path()), [".staging", "metrics"]);
    assert!(entries(&tmp.path().join(".staging/metrics")).is_empty());

    let parts = list_parts(&dataset).unwrap();
    assert_eq!(
        parts.iter().map(|p| p.index).collect::<Vec<_>>(),
        [0, 7],
        "parts are listed by index"
    );
}

#[test]
fn dropped_writer_leaves_no_trace_in_the_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(10_000);
    let rows = reference_rows(&messages);

    // Enough rows that whole row groups reach the staged file before the drop.
    let mut part = PartWriter::create(&dataset, 0, &layout, &options(1000)).unwrap();
    for row in &rows {
        part.push_row(row).unwrap();
    }
    drop(part);
    assert!(
        !dataset.exists(),
        "an unfinished part must not create the dataset"
    );
    assert!(entries(&tmp.path().join(".staging/metrics")).is_empty());

    // With a finished part already there, an abandoned one leaves it alone.
    write_part(&dataset, 0, &layout, &rows[..10], &options(1000));
    let before = fs::read(dataset.join("part-00000.parquet")).unwrap();
    let mut part = PartWriter::create(&dataset, 1, &layout, &options(1000)).unwrap();
    for row in &rows {
        part.push_row(row).unwrap();
    }
    drop(part);
    assert_eq!(entries(&dataset), ["part-00000.parquet"]);
    assert_eq!(
        fs::read(dataset.join("part-00000.parquet")).unwrap(),
        before
    );
}

#[test]
fn same_rows_give_identical_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let layout = every_kind_layout();
    let messages = messages(2000);
    let rows = reference_rows(&messages);
    let a = write_part(&tmp.path().join("a"), 3, &layout, &rows, &options(500));
    let b = write_part(&tmp.path().join("b"), 3, &layout, &rows, &options(500));
    assert_eq!(fs::read(a).unwrap(), fs::read(b).unwrap());
}

#[test]
fn batches_from_other_threads_write_like_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let layout = every_kind_layout();
    let messages = messages(500);
    let rows = reference_rows(&messages);
    let by_rows = write_part(&tmp.path().join("rows"), 0, &layout, &rows, &options(100));

    let mut batch = RowBatch::with_capacity(&layout, 500);
    for row in &rows {
        batch.push_row(row).unwrap();
    }
    let mut batch = std::thread::spawn(move || batch).join().unwrap();
    let mut part =
        PartWriter::create(&tmp.path().join("batch"), 0, &layout, &options(100)).unwrap();
    part.write_batch(&mut batch).unwrap();
    assert!(batch.is_empty());
    part.finish().unwrap();

    let by_batch = tmp.path().join("batch/part-00000.parquet");
    assert_eq!(
        read_values(&by_rows, &layout),
        read_values(&by_batch, &layout)
    );
}

#[test]
fn existing_part_is_never_overwritten() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(5);
    write_part(
        &dataset,
        2,
        &layout,
        &reference_rows(&messages),
        &options(10),
    );
    let err = PartWriter::create(&dataset, 2, &layout, &options(10)).unwrap_err();
    assert!(
        matches!(&err, OutputError::PartExists { path } if path.ends_with("part-00002.parquet")),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------
// Malformed layouts, rows and options: one test each, asserting the specific error.

#[test]
fn duplicate_column_is_refused() {
    let err = TableLayout::new(vec![
        ColumnSpec::new("run_id", ColumnKind::U64, ""),
        ColumnSpec::new("x", ColumnKind::F64, ""),
        ColumnSpec::new("run_id", ColumnKind::F64, ""),
    ])
    .unwrap_err();
    assert!(
        matches!(&err, OutputError::DuplicateColumn { name, first: 0, second: 2 } if name == "run_id"),
        "{err}"
    );
}

#[test]
fn empty_layout_and_empty_name_are_refused() {
    assert!(matches!(
        TableLayout::new(vec![]),
        Err(OutputError::EmptyLayout)
    ));
    assert!(matches!(
        TableLayout::new(vec![
            ColumnSpec::new("a", ColumnKind::U64, ""),
            ColumnSpec::new("", ColumnKind::U64, "")
        ]),
        Err(OutputError::EmptyColumnName { position: 1 })
    ));
}

#[test]
fn row_with_wrong_length_is_refused() {
    let layout = every_kind_layout();
    let mut batch = RowBatch::with_capacity(&layout, 4);
    let err = batch.push_row(&[Cell::U64(1), Cell::Null]).unwrap_err();
    assert!(
        matches!(
            err,
            OutputError::RowLength {
                expected: 9,
                found: 2
            }
        ),
        "{err}"
    );
    assert!(batch.is_empty());
}

#[test]
fn cell_of_wrong_type_is_refused_and_nothing_is_appended() {
    let layout = every_kind_layout();
    let tmp = tempfile::tempdir().unwrap();
    let mut part =
        PartWriter::create(&tmp.path().join("metrics"), 0, &layout, &options(10)).unwrap();
    let mut row = reference_row(1, "m");
    row[2] = Cell::Str("fast");
    let err = part.push_row(&row).unwrap_err();
    match &err {
        OutputError::CellType {
            column,
            position,
            expected,
            found,
        } => {
            assert_eq!(column, "settle_time_s");
            assert_eq!(*position, 2);
            assert_eq!(*expected, ColumnKind::F64);
            assert_eq!(*found, "a string");
        }
        other => panic!("expected CellType, got {other:?}"),
    }
    assert_eq!(
        err.to_string(),
        "column 'settle_time_s' (#2) holds f64 values, but the row gives a string"
    );
    assert_eq!(part.rows(), 0, "a refused row appends nothing");
    part.push_row(&reference_row(1, "m")).unwrap();
    assert_eq!(
        part.rows(),
        1,
        "the writer stays usable after a refused row"
    );
}

#[test]
fn null_in_non_nullable_column_is_refused() {
    let layout = every_kind_layout();
    let mut batch = RowBatch::with_capacity(&layout, 4);
    let mut row = reference_row(1, "m");
    row[5] = Cell::Null;
    let err = batch.push_row(&row).unwrap_err();
    assert!(
        matches!(&err, OutputError::NullNotAllowed { column, position: 5 } if column == "status"),
        "{err}"
    );
    assert!(batch.is_empty());
}

#[test]
fn batch_of_another_layout_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let layout = every_kind_layout();
    let other = TableLayout::new(vec![ColumnSpec::new("run_id", ColumnKind::U64, "")]).unwrap();
    let mut batch = RowBatch::with_capacity(&other, 1);
    batch.push_row(&[Cell::U64(1)]).unwrap();
    let mut part = PartWriter::create(&tmp.path().join("m"), 0, &layout, &options(10)).unwrap();
    let err = part.write_batch(&mut batch).unwrap_err();
    assert!(matches!(err, OutputError::BatchLayout { .. }), "{err}");
}

#[test]
fn invalid_options_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let cases = [
        (
            PartOptions {
                max_row_group_rows: 0,
                ..PartOptions::default()
            },
            "max_row_group_rows",
        ),
        (
            PartOptions {
                zstd_level: 99,
                ..PartOptions::default()
            },
            "zstd_level",
        ),
        (
            PartOptions {
                key_value: vec![("seed".into(), "1".into()), ("seed".into(), "2".into())],
                ..PartOptions::default()
            },
            "key_value",
        ),
        (
            PartOptions {
                key_value: vec![("ARROW:schema".into(), "x".into())],
                ..PartOptions::default()
            },
            "key_value",
        ),
        (
            PartOptions {
                key_value: vec![(DATA_CRC32_KEY.into(), "00000000".into())],
                ..PartOptions::default()
            },
            "key_value",
        ),
    ];
    for (opts, name) in cases {
        let err = PartWriter::create(&dataset, 0, &layout, &opts).unwrap_err();
        assert!(
            matches!(err, OutputError::InvalidOption { option, .. } if option == name),
            "{name}: {err}"
        );
    }
    assert!(
        !tmp.path().join(".staging").exists(),
        "options are checked before any file"
    );
}

#[test]
fn dataset_path_without_a_name_is_refused() {
    let layout = every_kind_layout();
    let err = PartWriter::create(Path::new("/"), 0, &layout, &options(10)).unwrap_err();
    assert!(
        matches!(err, OutputError::InvalidDatasetDir { .. }),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------
// Reading back.

#[test]
fn u64_column_is_read_across_parts_in_part_order() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    assert!(
        read_u64_column(&dataset, "run_id").unwrap().is_empty(),
        "no dataset yet"
    );

    let messages = messages(30);
    let rows = reference_rows(&messages);
    // Written out of order on purpose: the listing sorts by part index.
    write_part(&dataset, 1, &layout, &rows[10..], &options(8));
    write_part(&dataset, 0, &layout, &rows[..10], &options(8));
    let ids = read_u64_column(&dataset, "run_id").unwrap();
    let expected: Vec<u64> = (0..30).map(|i| if i == 1 { u64::MAX } else { i }).collect();
    assert_eq!(ids, expected);

    assert!(matches!(
        read_u64_column(&dataset, "nope"),
        Err(OutputError::ColumnNotFound { column, .. }) if column == "nope"
    ));
    assert!(matches!(
        read_u64_column(&dataset, "settle_time_s"),
        Err(OutputError::ColumnType { expected, found, .. }) if expected == "UInt64" && found == "Float64"
    ));
    assert!(matches!(
        read_u64_column(&dataset, "qp_iters"),
        Err(OutputError::UnexpectedNull { column, .. }) if column == "qp_iters"
    ));
}

#[test]
fn stray_file_in_a_dataset_is_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(3);
    write_part(
        &dataset,
        0,
        &layout,
        &reference_rows(&messages),
        &options(8),
    );
    fs::write(dataset.join("_campaign.json"), "{}").unwrap();
    let err = list_parts(&dataset).unwrap_err();
    assert!(
        matches!(&err, OutputError::StrayFile { path } if path.ends_with("_campaign.json")),
        "{err}"
    );
}

#[test]
fn drift_check_finds_renamed_retyped_and_missing_columns() {
    let tmp = tempfile::tempdir().unwrap();
    let layout = every_kind_layout();
    let messages = messages(4);
    let path = write_part(
        &tmp.path().join("m"),
        0,
        &layout,
        &reference_rows(&messages),
        &options(8),
    );

    let variant = |edit: &dyn Fn(&mut Vec<ColumnSpec>)| {
        let mut columns = layout.columns().to_vec();
        edit(&mut columns);
        TableLayout::new(columns).unwrap()
    };
    let differences = |l: &TableLayout| match check_file_against_layout(&path, l) {
        Err(OutputError::Mismatch(m)) => {
            assert_eq!(m.path, path);
            m.differences
        }
        other => panic!("expected a mismatch, got {other:?}"),
    };

    let renamed = variant(&|c| c[2].name = "settling_time_s".into());
    assert_eq!(
        differences(&renamed),
        [Difference::Renamed {
            position: 2,
            expected: "settling_time_s".into(),
            found: "settle_time_s".into()
        }]
    );

    let retyped = variant(&|c| c[1].kind = ColumnKind::F64);
    assert_eq!(
        differences(&retyped),
        [Difference::Type {
            column: "qp_iters".into(),
            expected: "Float64".into(),
            found: "UInt64".into()
        }]
    );

    let nullability = variant(&|c| c[0].nullable = true);
    assert_eq!(
        differences(&nullability),
        [Difference::Nullability {
            column: "run_id".into(),
            expected: true,
            found: false
        }]
    );

    // The layout gained a column the file lacks: only that column is reported.
    let with_new = variant(&|c| {
        c.insert(
            3,
            ColumnSpec::new("energy_j", ColumnKind::F64, "").unit("J"),
        );
    });
    assert_eq!(
        differences(&with_new),
        [Difference::Missing {
            position: 3,
            column: "energy_j".into()
        }]
    );

    // The file has a column the layout dropped.
    let without = variant(&|c| {
        c.remove(4);
    });
    assert_eq!(
        differences(&without),
        [Difference::Unexpected {
            position: 4,
            column: "message".into()
        }]
    );

    let swapped = variant(&|c| c.swap(0, 1));
    assert_eq!(differences(&swapped).len(), 2);

    let err = check_file_against_layout(&path, &renamed).unwrap_err();
    assert!(
        err.to_string()
            .ends_with("column #2 is 'settle_time_s', expected 'settling_time_s'"),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------
// Column documents.

#[test]
fn column_document_lists_every_column() {
    let layout = every_kind_layout();
    let json: serde_json::Value = serde_json::from_str(&layout_json(&layout, "metrics")).unwrap();
    assert_eq!(json["table"], "metrics");
    let columns = json["columns"].as_array().unwrap();
    assert_eq!(columns.len(), layout.len());
    assert_eq!(columns[2]["name"], "settle_time_s");
    assert_eq!(columns[2]["arrow_type"], "Float64");
    assert_eq!(columns[2]["unit"], "s");
    assert_eq!(columns[2]["nullable"], false);
    assert_eq!(columns[0]["unit"], serde_json::Value::Null);
    assert_eq!(columns[5]["arrow_type"], "Dictionary(Int32, Utf8)");
    assert_eq!(columns[3]["description"], "RMS error");
    assert_eq!(
        layout_json(&layout, "metrics"),
        layout_json(&layout, "metrics")
    );

    let md = layout_markdown(&layout, "metrics");
    assert!(
        md.contains("| `rms_err_m` | Float64 | yes | m | RMS error |"),
        "{md}"
    );
    assert_eq!(
        md.lines().filter(|l| l.starts_with("| `")).count(),
        layout.len()
    );
}

// ---------------------------------------------------------------------------------------
// Other readers.

/// Writes a two-part dataset of the reference table and reads it with pyarrow, pandas,
/// Polars and DuckDB through `tests/python/read_dataset.py`.
///
/// Needs Python with `.ci/python-requirements.txt` installed, hence ignored by default:
/// `cargo test --test it output:: -- --ignored`. Set `PYTHON` to choose the interpreter.
#[test]
#[ignore = "needs Python with .ci/python-requirements.txt"]
fn python_readers_agree_on_the_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(2500);
    let rows = reference_rows(&messages);
    write_part(&dataset, 0, &layout, &rows[..1200], &options(500));
    write_part(&dataset, 1, &layout, &rows[1200..], &options(500));

    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_dataset.py");
    let output = std::process::Command::new(python)
        .arg(&script)
        .arg(&dataset)
        .args(["--expect-rows", "2500"])
        .args([
            "--kv",
            "campaign_hash",
            "--kv",
            "dfsim_version",
            "--kv",
            "seed",
        ])
        .output()
        .expect("python runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "stdout:\n{stdout}\nstderr:\n{stderr}"
    );
    assert!(stdout.contains("read_dataset: OK"), "{stdout}");
    println!("{stdout}");
}

/// `PartWriter` moves into a writer thread.
#[test]
fn writer_and_batch_are_send() {
    fn is_send<T: Send>() {}
    is_send::<PartWriter>();
    is_send::<RowBatch>();
}

// ---------------------------------------------------------------------------------------
// Staged names and checksums.

fn values_of(rows: &[Vec<Cell<'_>>]) -> Vec<Vec<Value>> {
    rows.iter()
        .map(|r| r.iter().map(Value::of).collect())
        .collect()
}

/// Two processes that build the same part (a retried task beside the first) each stage
/// their own file, and a finish publishes exactly the rows its own writer was given.
#[test]
fn two_writers_of_one_part_stage_apart_and_each_publishes_its_own_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(30);
    let rows = reference_rows(&messages);
    let name = "part-00003-00000.parquet";
    let mut a = PartWriter::create_named(&dataset, name, &layout, &options(16)).unwrap();
    let mut b = PartWriter::create_named(&dataset, name, &layout, &options(16)).unwrap();
    assert_ne!(a.staged_path(), b.staged_path());
    for w in [&a, &b] {
        let staged = w.staged_path().file_name().unwrap().to_str().unwrap();
        assert!(staged.starts_with(&staged_prefix(3)), "{staged}");
    }
    rows[..10].iter().for_each(|r| a.push_row(r).unwrap());
    rows[10..].iter().for_each(|r| b.push_row(r).unwrap());
    let published = b.finish().unwrap().path;
    assert_eq!(read_values(&published, &layout), values_of(&rows[10..]));
    // The other writer finds the name taken: it publishes nothing, and removes its file.
    let err = a.finish().unwrap_err();
    assert!(matches!(err, OutputError::PartExists { .. }), "{err}");
    assert_eq!(read_values(&published, &layout), values_of(&rows[10..]));
    assert!(entries(&tmp.path().join(".staging/metrics")).is_empty());

    // Rewrites replace the part; each publishes its own rows, whole.
    let mut c = PartWriter::rewrite(&dataset, name, 3, &layout, &options(16)).unwrap();
    let mut d = PartWriter::rewrite(&dataset, name, 3, &layout, &options(16)).unwrap();
    assert_ne!(c.staged_path(), d.staged_path());
    rows[..5].iter().for_each(|r| c.push_row(r).unwrap());
    rows[5..12].iter().for_each(|r| d.push_row(r).unwrap());
    c.finish().unwrap();
    assert_eq!(read_values(&published, &layout), values_of(&rows[..5]));
    d.finish().unwrap();
    assert_eq!(read_values(&published, &layout), values_of(&rows[5..12]));
    assert_eq!(entries(&dataset), [name]);
    assert!(entries(&tmp.path().join(".staging/metrics")).is_empty());
}

fn footer_value(path: &Path, key: &str) -> Option<String> {
    let builder = ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap()).unwrap();
    let kv = builder.metadata().file_metadata().key_value_metadata()?;
    kv.iter()
        .find(|e| e.key == key)
        .and_then(|e| e.value.clone())
}

/// The byte range of column `column`'s chunk in row group `group`.
fn chunk_range(path: &Path, group: usize, column: usize) -> (u64, u64) {
    let builder = ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap()).unwrap();
    builder
        .metadata()
        .row_group(group)
        .column(column)
        .byte_range()
}

/// The checksum covers the file from its first byte to the end of the last column
/// chunk, i.e. the magic and every data and dictionary page, and it is the IEEE CRC32.
#[test]
fn the_footer_holds_the_crc32_of_every_page() {
    let tmp = tempfile::tempdir().unwrap();
    let layout = every_kind_layout();
    let messages = messages(1050);
    let path = write_part(
        &tmp.path().join("metrics"),
        0,
        &layout,
        &reference_rows(&messages),
        &options(100),
    );
    let builder = ParquetRecordBatchReaderBuilder::try_new(File::open(&path).unwrap()).unwrap();
    let meta = builder.metadata();
    assert_eq!(meta.num_row_groups(), 11);
    let pages_end = meta
        .row_groups()
        .iter()
        .flat_map(|g| g.columns())
        .map(|c| {
            let (start, len) = c.byte_range();
            start + len
        })
        .max()
        .unwrap();
    let covered: u64 = footer_value(&path, DATA_BYTES_KEY)
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(covered, pages_end);
    let bytes = fs::read(&path).unwrap();
    let crc = crc32fast::hash(&bytes[..covered as usize]);
    assert_eq!(
        footer_value(&path, DATA_CRC32_KEY),
        Some(format!("{crc:08x}"))
    );
    // A part read back and written again gets its own checksum, not a copy of the first.
    let (batches, kv) = read_part(&path).unwrap();
    assert!(
        kv.iter()
            .all(|(k, _)| k != DATA_CRC32_KEY && k != DATA_BYTES_KEY)
    );
    let again = tmp.path().join("again");
    let mut w = PartWriter::create(&again, 0, &layout, &options(100)).unwrap();
    batches
        .iter()
        .for_each(|b| w.write_record_batch(b).unwrap());
    let copy = w.finish().unwrap().path;
    read_part(&copy).unwrap();
}

fn assert_corrupt(result: Result<(), OutputError>, part: &Path, what: &str) {
    match result {
        Err(OutputError::Corrupt { ref path, .. }) if path == part => {
            let message = result.unwrap_err().to_string();
            assert!(message.contains("--resume"), "{what}: {message}");
        }
        other => panic!(
            "{what}: expected a corrupt {}, got {other:?}",
            part.display()
        ),
    }
}

/// One flipped bit in the middle of a metric's page: every reader of the output layer
/// refuses the part by name, and the same part unflipped reads back.
#[test]
fn a_flipped_byte_in_a_page_is_refused_by_every_reader() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(1000);
    let path = write_part(
        &dataset,
        0,
        &layout,
        &reference_rows(&messages),
        &options(500),
    );
    let good = fs::read(&path).unwrap();
    // The middle of settle_time_s's chunk (column 2) in the second row group.
    let (start, len) = chunk_range(&path, 1, 2);
    let mut bad = good.clone();
    bad[(start + len / 2) as usize] ^= 0x10;
    fs::write(&path, &bad).unwrap();

    assert_corrupt(read_part(&path).map(drop), &path, "read_part");
    assert_corrupt(read_run_status(&path).map(drop), &path, "read_run_status");
    assert_corrupt(
        read_u64_column(&dataset, "run_id").map(drop),
        &path,
        "read_u64_column",
    );
    assert_corrupt(
        MetricsTable::read(&dataset).map(drop),
        &path,
        "MetricsTable::read",
    );
    assert_corrupt(
        check_file_against_layout(&path, &layout),
        &path,
        "layout check",
    );

    fs::write(&path, &good).unwrap();
    assert_eq!(read_run_status(&path).unwrap().len(), 1000);
    assert_eq!(MetricsTable::read(&dataset).unwrap().rows(), 1000);
}

/// Parts written by other tools (or an older dfsim) carry no checksum key and are read
/// unchecked; a footer with half of the checksum is corrupt.
#[test]
fn a_part_without_the_checksum_key_is_read_unchecked() {
    let tmp = tempfile::tempdir().unwrap();
    let dataset = tmp.path().join("metrics");
    let layout = every_kind_layout();
    let messages = messages(200);
    let ours = write_part(
        &dataset,
        0,
        &layout,
        &reference_rows(&messages),
        &options(64),
    );
    let (batches, _) = read_part(&ours).unwrap();
    let rewrite = |path: &Path, kv: Option<Vec<parquet::file::metadata::KeyValue>>| {
        let props = parquet::file::properties::WriterProperties::builder()
            .set_key_value_metadata(kv)
            .build();
        let file = File::create(path).unwrap();
        let mut w =
            parquet::arrow::ArrowWriter::try_new(file, batches[0].schema(), Some(props)).unwrap();
        batches.iter().for_each(|b| w.write(b).unwrap());
        w.close().unwrap();
    };
    rewrite(&ours, None);
    assert_eq!(footer_value(&ours, DATA_CRC32_KEY), None);
    assert_eq!(read_run_status(&ours).unwrap().len(), 200);
    assert_eq!(MetricsTable::read(&dataset).unwrap().rows(), 200);

    let half =
        parquet::file::metadata::KeyValue::new(DATA_CRC32_KEY.into(), "0badc0de".to_string());
    rewrite(&ours, Some(vec![half]));
    assert_corrupt(read_part(&ours).map(drop), &ours, "half a checksum");
}

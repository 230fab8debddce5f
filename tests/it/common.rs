//! Helpers shared by the binary's integration tests: campaigns derived from smoke.toml
//! and datasets read back sorted by run_id.

#![allow(dead_code)] // each test file uses its own subset

use arrow_array::{Array, RecordBatch, UInt64Array};
use std::fs::File;
use std::path::{Path, PathBuf};

/// The release or debug binary under test.
pub fn bin() -> PathBuf {
    assert_cmd::cargo::cargo_bin("dfsim")
}

/// smoke.toml with `extra` appended (more axes) and the duration replaced.
pub fn campaign(dir: &Path, name: &str, duration_s: f64, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string("campaigns/smoke.toml").unwrap();
    // The simulated duration, `[sim] duration_s`; the disturbance's is 10 s.
    let sim = "duration_s = 30.0";
    assert_eq!(text.matches(sim).count(), 1, "smoke.toml keeps [sim] {sim}");
    let text = text.replace(sim, &format!("duration_s = {duration_s:?}"));
    let path = dir.join(name);
    std::fs::write(&path, format!("{text}\n{extra}\n")).unwrap();
    path
}

/// Every row of a dataset folder, concatenated and sorted by run_id (stable).
pub fn read_sorted(dataset: &Path) -> RecordBatch {
    let mut batches = Vec::new();
    let mut names: Vec<_> = std::fs::read_dir(dataset)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    for p in names {
        let f = File::open(&p).unwrap();
        let r = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f)
            .unwrap()
            .build()
            .unwrap();
        batches.extend(r.map(|b| b.unwrap()));
    }
    let all = arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap();
    let ids = run_ids_of(&all);
    let mut order: Vec<u32> = (0..ids.len() as u32).collect();
    order.sort_by_key(|&i| ids[i as usize]);
    arrow_select::take::take_record_batch(&all, &arrow_array::UInt32Array::from(order)).unwrap()
}

/// The run_id column.
pub fn run_ids_of(b: &RecordBatch) -> Vec<u64> {
    b.column_by_name("run_id")
        .unwrap()
        .as_any()
        .downcast_ref::<UInt64Array>()
        .unwrap()
        .values()
        .to_vec()
}

/// The status column as strings.
pub fn statuses_of(b: &RecordBatch) -> Vec<String> {
    let c = arrow_cast_to_strings(b.column_by_name("status").unwrap().as_ref());
    c.into_iter().map(|s| s.unwrap_or_default()).collect()
}

fn arrow_cast_to_strings(a: &dyn Array) -> Vec<Option<String>> {
    let d = a
        .as_any()
        .downcast_ref::<arrow_array::DictionaryArray<arrow_array::types::Int32Type>>()
        .unwrap();
    let v = d
        .values()
        .as_any()
        .downcast_ref::<arrow_array::StringArray>()
        .unwrap();
    d.keys()
        .iter()
        .map(|k| k.map(|k| v.value(k as usize).to_string()))
        .collect()
}

/// Asserts that two metrics tables hold the same rows, bit for bit, in every column but
/// the timing columns.
pub fn assert_same_metrics(a: &RecordBatch, b: &RecordBatch, what: &str) {
    assert_eq!(a.num_rows(), b.num_rows(), "{what}: row count");
    assert_eq!(a.schema().fields(), b.schema().fields(), "{what}: schema");
    for (i, f) in a.schema().fields().iter().enumerate() {
        if dfsim::dataset::TIMING_COLUMNS.contains(&f.name().as_str()) {
            continue;
        }
        assert_eq!(
            a.column(i).to_data(),
            b.column(i).to_data(),
            "{what}: column {}",
            f.name()
        );
    }
}

/// Asserts each run_id appears once and they are exactly 0..runs.
pub fn assert_each_run_once(b: &RecordBatch, runs: u64, what: &str) {
    assert_eq!(
        run_ids_of(b),
        (0..runs).collect::<Vec<_>>(),
        "{what}: each run_id once"
    );
}

//! The binary end to end: a shipped campaign in, real Parquet out, read back.

use assert_cmd::Command;
use dfsim::campaign::Campaign;
use dfsim::dataset::{metrics_layout, trajectories_layout};
use dfsim::output::{check_file_against_layout, read_u64_column};
use parquet::file::reader::{FileReader, SerializedFileReader};
use std::fs::File;
use std::path::Path;

fn dfsim() -> Command {
    Command::cargo_bin("dfsim").unwrap()
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn smoke_campaign_writes_metrics_and_trajectories_that_read_back() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("smoke");
    dfsim()
        .args([
            "run",
            "campaigns/smoke.toml",
            "--threads",
            "2",
            "--trajectories",
            "--out",
        ])
        .arg(&dir)
        .assert()
        .success()
        .stderr(predicates_contains("18 runs"));
    let text = std::fs::read_to_string("campaigns/smoke.toml").unwrap();
    let campaign = Campaign::from_toml(&text, "campaigns/smoke.toml").unwrap();

    // Nothing but parts inside the dataset folders.
    assert_eq!(entries(&dir.join("metrics")), ["part-00000-00000.parquet"]);
    assert_eq!(
        entries(&dir.join("trajectories")),
        ["part-00000-00000.parquet"]
    );
    let part = dir.join("metrics/part-00000-00000.parquet");
    check_file_against_layout(&part, &metrics_layout(&campaign)).unwrap();
    check_file_against_layout(
        &dir.join("trajectories/part-00000-00000.parquet"),
        &trajectories_layout(),
    )
    .unwrap();

    // Each run_id once, in order.
    assert_eq!(
        read_u64_column(&dir.join("metrics"), "run_id").unwrap(),
        (0..18).collect::<Vec<_>>()
    );
    // Two systems × (3000 steps + the initial sample) per run.
    assert_eq!(
        read_u64_column(&dir.join("trajectories"), "run_id")
            .unwrap()
            .len(),
        18 * 2 * 3001
    );

    // Provenance in the footer.
    let reader = SerializedFileReader::new(File::open(&part).unwrap()).unwrap();
    let kv = reader
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .unwrap()
        .clone();
    let get = |k: &str| kv.iter().find(|e| e.key == k).and_then(|e| e.value.clone());
    assert_eq!(
        get("campaign_hash").as_deref(),
        Some(campaign.source_hash.as_str())
    );
    assert_eq!(
        get("dfsim_version").as_deref(),
        Some(env!("CARGO_PKG_VERSION"))
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["runs"], 18);
    assert_eq!(manifest["per_status"]["ok"], 18);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let out = tempfile::tempdir().unwrap();
    for t in ["1", "2"] {
        dfsim()
            .args([
                "run",
                "campaigns/smoke.toml",
                "--quiet",
                "--threads",
                t,
                "--out",
            ])
            .arg(out.path().join(t))
            .assert()
            .success();
    }
    let read = |t: &str| {
        let f = File::open(out.path().join(t).join("metrics/part-00000-00000.parquet")).unwrap();
        let b = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f)
            .unwrap()
            .build()
            .unwrap();
        b.map(|b| b.unwrap()).collect::<Vec<_>>()
    };
    let (a, b) = (read("1"), read("2"));
    for (x, y) in a.iter().zip(&b) {
        for (i, field) in x.schema().fields().iter().enumerate() {
            if dfsim::dataset::TIMING_COLUMNS.contains(&field.name().as_str()) {
                continue;
            }
            assert_eq!(
                x.column(i).to_data(),
                y.column(i).to_data(),
                "column {}",
                field.name()
            );
        }
    }
}

#[test]
fn a_malformed_campaign_exits_2_with_its_location() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    let text = std::fs::read_to_string("campaigns/paper.toml")
        .unwrap()
        .replace("lambda_t = 1.0", "lambda_t = -1.0");
    std::fs::write(&bad, &text).unwrap();
    let line = text
        .lines()
        .position(|l| l.starts_with("lambda_t = -1.0"))
        .unwrap()
        + 1;
    let out = dir.path().join("out");
    dfsim()
        .args(["run"])
        .arg(&bad)
        .arg("--out")
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicates_contains(&format!(
            "bad.toml:{line}:12: scaling.lambda_t: scale factor lambda_t = -1"
        )));
    assert!(
        !out.join("metrics").exists(),
        "nothing is written for unusable input"
    );
}

#[test]
fn a_missing_campaign_file_exits_2() {
    dfsim()
        .args(["run", "no/such.toml", "--out", "/nonexistent-dfsim-out"])
        .assert()
        .code(2);
}

fn predicates_contains(s: &str) -> impl predicates::Predicate<str> {
    predicates::str::contains(s.to_string())
}

/// Copies a results folder's manifest and metrics (what status and compare read).
fn copy_results(from: &Path, to: &Path) {
    std::fs::create_dir_all(to.join("metrics")).unwrap();
    std::fs::copy(from.join("manifest.json"), to.join("manifest.json")).unwrap();
    for name in entries(&from.join("metrics")) {
        std::fs::copy(
            from.join("metrics").join(&name),
            to.join("metrics").join(&name),
        )
        .unwrap();
    }
}

/// One flipped bit in a metrics page: `status`, `run --resume`, `merge` and `compare`
/// each exit 2 naming the part; unflipped, or without the checksum key, the same part
/// passes; deleting it and resuming, as the message says, recomputes the same rows.
#[test]
fn a_flipped_byte_in_a_metrics_part_is_refused_by_every_command() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("smoke");
    let run = |extra: &[&str]| {
        dfsim()
            .args([
                "run",
                "campaigns/smoke.toml",
                "--threads",
                "2",
                "--quiet",
                "--out",
            ])
            .arg(&dir)
            .args(extra)
            .output()
            .unwrap()
    };
    assert!(run(&[]).status.success());
    let golden = tmp.path().join("golden");
    copy_results(&dir, &golden);
    let command = |args: &[&std::ffi::OsStr]| dfsim().args(args).output().unwrap();
    let (d, g) = (dir.as_os_str(), golden.as_os_str());
    let status = || command(&["status".as_ref(), d]);
    let compare = |a, b| command(&["compare".as_ref(), a, b]);
    assert_eq!(status().status.code(), Some(0));
    assert_eq!(compare(d, g).status.code(), Some(0));

    let part = dir.join("metrics/part-00000-00000.parquet");
    let good = std::fs::read(&part).unwrap();
    // The middle of the largest column chunk of the first row group: inside a page.
    let reader = SerializedFileReader::new(File::open(&part).unwrap()).unwrap();
    let (start, len) = reader
        .metadata()
        .row_group(0)
        .columns()
        .iter()
        .map(|c| c.byte_range())
        .max_by_key(|&(_, len)| len)
        .unwrap();
    let mut bad = good.clone();
    bad[(start + len / 2) as usize] ^= 0x04;
    std::fs::write(&part, &bad).unwrap();
    let merged = tmp.path().join("merged");
    let outputs = [
        ("status", status()),
        ("run --resume", run(&["--resume"])),
        (
            "merge",
            command(&["merge".as_ref(), d, "--out".as_ref(), merged.as_os_str()]),
        ),
        ("compare", compare(d, g)),
        ("compare (corrupt golden)", compare(g, d)),
    ];
    for (what, o) in outputs {
        let msg = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {msg}");
        assert!(
            msg.contains("part-00000-00000.parquet is corrupt") && msg.contains("--resume"),
            "{what}: {msg}"
        );
    }
    assert!(!merged.exists(), "a refused merge writes nothing");

    // Without the checksum key (another tool's copy), the flipped part is read unchecked.
    let (batches, kv) =
        dfsim::output::read_part(&golden.join("metrics/part-00000-00000.parquet")).unwrap();
    let kv = kv
        .into_iter()
        .filter(|(k, _)| !k.starts_with("ARROW:"))
        .map(|(k, v)| parquet::file::metadata::KeyValue::new(k, v))
        .collect();
    let props = parquet::file::properties::WriterProperties::builder()
        .set_key_value_metadata(Some(kv))
        .build();
    let file = File::create(golden.join("metrics/part-00000-00000.parquet")).unwrap();
    let mut w =
        parquet::arrow::ArrowWriter::try_new(file, batches[0].schema(), Some(props)).unwrap();
    batches.iter().for_each(|b| w.write(b).unwrap());
    w.close().unwrap();
    assert_eq!(command(&["status".as_ref(), g]).status.code(), Some(0));

    // What the message says to do: delete the part and resume.
    std::fs::remove_file(&part).unwrap();
    assert!(run(&["--resume"]).status.success());
    assert_eq!(compare(d, g).status.code(), Some(0));
    assert_eq!(std::fs::read(&part).unwrap().len(), good.len());
}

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

/// The smoke campaign (18 runs) with its axes replaced by `axes` and `[campaign]` extended
/// by `campaign`, 1 s of exact zero-order hold per run, written under `dir`.
fn reshaped_smoke(dir: &Path, campaign: &str, axes: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string("campaigns/smoke.toml").unwrap();
    let head = &text[..text.find("[[axis]]").unwrap()];
    let head = head
        .replace("seed = 0\n", &format!("seed = 0\n{campaign}"))
        .replace(
            "duration_s = 30.0\nstep_s = 0.01\n",
            "duration_s = 1.0\nstep_s = 0.01\nintegrator = \"exact\"\n",
        );
    let p = dir.join("reshaped.toml");
    std::fs::write(&p, format!("{head}{axes}")).unwrap();
    p
}

/// `run --sample 6` of the 18-run smoke campaign records the sample, and `status` judges
/// the folder against its 6 runs (exit 0); a later `--resume` without a sample aims at
/// the whole campaign again: 12 runs to do, then 18 of 18.
#[test]
fn status_after_a_sampled_run_counts_the_sample() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("out");
    let run = |extra: &[&str]| {
        dfsim()
            .args(["run", "campaigns/smoke.toml", "--threads", "2", "--out"])
            .arg(&dir)
            .args(extra)
            .assert()
            .success()
    };
    run(&["--sample", "6"])
        .stderr(predicates_contains("6 of 6 sampled runs"))
        .stderr(predicates_contains(
            "6 of 6 sampled runs done, 0 failed, 0 missing",
        ));
    let manifest = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    let m: serde_json::Value = serde_json::from_str(&manifest).unwrap();
    assert_eq!(m["sample"]["runs"], 6, "{manifest}");
    assert_eq!(m["sample"]["size"], "6", "{manifest}");
    assert_eq!(
        m["sample"]["lengths"],
        serde_json::json!([3, 2, 3]),
        "{manifest}"
    );
    dfsim()
        .arg("status")
        .arg(&dir)
        .assert()
        .code(0)
        .stdout(predicates_contains(
            "total: done 6, failed 0, missing 0 of 6 sampled runs",
        ));
    dfsim()
        .arg("merge")
        .arg(&dir)
        .assert()
        .code(0)
        .stderr(predicates_contains("6 runs merged, each once\n"));

    run(&["--resume"]).stderr(predicates_contains("12 of 18 paired runs to do"));
    let manifest = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    assert!(!manifest.contains("\"sample\""), "{manifest}");
    dfsim()
        .arg("status")
        .arg(&dir)
        .assert()
        .code(0)
        .stdout(predicates_contains("total: done 18, failed 0, missing 0\n"));
}

/// A manifest claiming 10¹⁵ runs is refused with exit 2 before anything is sized by it.
#[test]
fn status_refuses_a_manifest_that_claims_too_many_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("out");
    dfsim()
        .args(["run", "campaigns/smoke.toml", "--quiet", "--out"])
        .arg(&dir)
        .assert()
        .success();
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut m: serde_json::Value = serde_json::from_str(&text).unwrap();
    m["runs_total"] = serde_json::json!(1_000_000_000_000_000u64);
    std::fs::write(&path, m.to_string()).unwrap();
    dfsim()
        .arg("status")
        .arg(&dir)
        .assert()
        .code(2)
        .stderr(predicates_contains(
            "claims 1000000000000000 runs, above the cap of 281474976710656",
        ));
}

/// A 2³²-value linspace (with `max_runs` raised to match) is planned and sampled without
/// generating its values: the summary shows its ends, and `run --sample 4` runs 4 runs.
#[test]
fn a_two_to_the_32_value_axis_plans_and_samples() {
    let tmp = tempfile::tempdir().unwrap();
    let c = reshaped_smoke(
        tmp.path(),
        "max_runs = 4294967296\n",
        "[[axis]]\nparam = \"controller.gain_scale\"\n\
         linspace = { start = 0.5, stop = 1.5, num = 4294967296 }\n",
    );
    dfsim()
        .arg("plan")
        .arg(&c)
        .assert()
        .success()
        .stdout(predicates_contains("4294967296 runs"))
        .stdout(predicates_contains(
            "controller.gain_scale (4294967296 values): 0.5, ",
        ))
        .stdout(predicates_contains(", 1.5\n"));
    let dir = tmp.path().join("out");
    dfsim()
        .arg("run")
        .arg(&c)
        .args(["--sample", "4", "--threads", "2", "--out"])
        .arg(&dir)
        .assert()
        .success()
        .stderr(predicates_contains(
            "4 of 4 sampled runs done, 0 failed, 0 missing",
        ));
    assert_eq!(
        read_u64_column(&dir.join("metrics"), "run_id")
            .unwrap()
            .len(),
        4
    );
    dfsim()
        .arg("status")
        .arg(&dir)
        .assert()
        .code(0)
        .stdout(predicates_contains(
            "total: done 4, failed 0, missing 0 of 4 sampled runs",
        ));
}

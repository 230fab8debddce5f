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

/// smoke.toml without its axes (one run, 30 s of prototype time) and `axes` appended.
fn one_run_campaign(dir: &Path, axes: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string("campaigns/smoke.toml").unwrap();
    let base = text.split("[[axis]]").next().unwrap();
    let path = dir.join("long.toml");
    std::fs::write(&path, format!("{base}\n{axes}\n")).unwrap();
    path
}

/// The repros: each is refused at once (exit 2) at the override that causes it.
#[test]
fn unbounded_runs_are_refused_at_load_with_exit_2() {
    for (set, says) in [
        ("sim.step_s=1e-300", "--set sim.step_s=1e-300: sim.step_s: "),
        (
            "sim.duration_s=1e300",
            "--set sim.duration_s=1e300: sim.duration_s: ",
        ),
        (
            "sim.step_s=1e300",
            "--set sim.step_s=1e300: sim.step_s: integration step = 1e300 s",
        ),
        (
            "scaling.lambda_x1=5e-324",
            "scaling.lambda_x1: scale factor lambda_x1 = 5e-324",
        ),
    ] {
        let out = tempfile::tempdir().unwrap();
        dfsim()
            .args(["run", "campaigns/smoke.toml", "--set", set, "--out"])
            .arg(out.path().join("o"))
            .timeout(std::time::Duration::from_secs(20))
            .assert()
            .code(2)
            .stderr(predicates_contains(says));
    }
    dfsim()
        .args(["plan", "campaigns/noise.toml", "--set", "sim.duration_s=20"])
        .assert()
        .code(2)
        .stderr(predicates_contains(
            "welch_segment = 256 is longer than the noise record of 200 samples",
        ));
}

/// A file that is not UTF-8 is refused at the line and column of its first bad byte.
#[test]
fn invalid_utf8_is_refused_at_its_position() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, b"[campaign]\nname = \"sm\xffoke\"\n").unwrap();
    dfsim()
        .arg("plan")
        .arg(&path)
        .assert()
        .code(2)
        .stderr(predicates_contains(&format!(
            "{}:2:11: byte 0xff is not valid UTF-8",
            path.display()
        )));
}

/// A single run of 10^9 steps (10^7 s at 10 ms, the default cap), which would take
/// minutes, gives a timeout row within seconds under `--run-time-limit 1`.
#[test]
fn the_run_time_limit_stops_a_long_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = one_run_campaign(
        dir.path(),
        "[[axis]]\nparam = \"sim.duration_s\"\nvalues = [1e7]",
    );
    let out = dir.path().join("o");
    let started = std::time::Instant::now();
    dfsim()
        .arg("run")
        .arg(&campaign)
        .args(["--quiet", "--run-time-limit", "1", "--out"])
        .arg(&out)
        .timeout(std::time::Duration::from_secs(60))
        .assert()
        .code(1);
    let waited = started.elapsed().as_secs_f64();
    assert!(waited < 10.0, "took {waited} s for a limit of 1 s");
    let b = crate::common::read_sorted(&out.join("metrics"));
    assert_eq!(crate::common::statuses_of(&b), ["timeout"]);
}

/// SIGTERM during a long run ends the process within seconds with the finished runs kept
/// and the cut run not written; `--resume` then gives every run exactly once.
#[test]
fn sigterm_during_a_long_run_keeps_the_finished_runs() {
    let dir = tempfile::tempdir().unwrap();
    // Runs 0 and 1 take milliseconds; run 2 is 10^9 steps.
    let axes = "[[axis]]\nparam = \"sim.duration_s\"\nvalues = [10.0, 20.0, 1e7]";
    let campaign = one_run_campaign(dir.path(), axes);
    let out = dir.path().join("o");
    let mut child = std::process::Command::new(crate::common::bin())
        .arg("run")
        .arg(&campaign)
        .args(["--quiet", "--threads", "1", "--out"])
        .arg(&out)
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let killed = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let sent = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if sent.elapsed().as_secs() > 10 {
            child.kill().unwrap();
            panic!("still running 10 s after SIGTERM");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    assert_eq!(
        status.code(),
        Some(130),
        "the exit status of an interrupted run"
    );
    let b = crate::common::read_sorted(&out.join("metrics"));
    assert_eq!(
        crate::common::run_ids_of(&b),
        [0, 1],
        "finished runs kept, run 2 not written"
    );
    dfsim()
        .arg("run")
        .arg(&campaign)
        .args(["--quiet", "--resume", "--run-time-limit", "1", "--out"])
        .arg(&out)
        .timeout(std::time::Duration::from_secs(60))
        .assert()
        .code(1);
    let b = crate::common::read_sorted(&out.join("metrics"));
    assert_eq!(
        crate::common::run_ids_of(&b),
        [0, 1, 2],
        "every run exactly once"
    );
    assert_eq!(crate::common::statuses_of(&b), ["ok", "ok", "timeout"]);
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

/// `dfsim scaling` answers with its exit status too: 0 when the factors satisfy the
/// governing equations' constraint λ_x1 = λ_x (eq. 7), 1 when they break it, and 2 for a
/// negative factor, which clap passes through as a number for the library to refuse.
#[test]
fn scaling_exits_1_on_a_violated_constraint_and_2_on_a_negative_factor() {
    let scaling = |lambda_x1: &str| {
        dfsim()
            .args(["scaling", "--lambda-m", "0.2", "--lambda-x", "0.25"])
            .args(["--lambda-x1", lambda_x1, "--lambda-t", "1"])
            .output()
            .unwrap()
    };
    let holds = scaling("0.25");
    assert_eq!(holds.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&holds.stdout).contains("0.25 vs 0.25, holds"));
    let broken = scaling("0.5");
    assert_eq!(broken.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&broken.stdout).contains("0.5 vs 0.25, VIOLATED"));
    let negative = scaling("-1");
    assert_eq!(negative.status.code(), Some(2));
    let err = String::from_utf8_lossy(&negative.stderr);
    assert!(err.contains("lambda_x1") && err.contains("-1"), "{err}");
    assert!(!err.contains("unexpected argument"), "{err}");
}

/// An `--out` that is a file is refused with exit 2, and the operating system's reason is
/// said once, not once per layer of the error.
#[test]
fn an_out_that_is_a_file_is_refused_and_its_reason_said_once() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("afile");
    std::fs::write(&file, "").unwrap();
    let out = dfsim()
        .args(["run", "campaigns/paper.toml", "--quiet", "--out"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("Not a directory").count(), 1, "{err}");
    assert!(err.contains("afile"), "{err}");
}

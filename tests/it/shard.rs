//! Sharded runs through the binary: the partition covers every run once, and shards
//! merged equal the single-process run.

use crate::common::*;
use std::process::Command;

fn run(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    Command::new(bin())
        .args(["run", "campaigns/smoke.toml", "--threads", "1", "--out"])
        .arg(out)
        .args(extra)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .env_remove("AWS_BATCH_JOB_ARRAY_INDEX")
        .output()
        .unwrap()
}

#[test]
fn shards_cover_every_run_once_for_n_1_to_5() {
    let tmp = tempfile::tempdir().unwrap();
    for n in 1..=5u64 {
        let out = tmp.path().join(format!("n{n}"));
        for i in 0..n {
            let o = run(&out, &["--quiet", "--shard", &format!("{i}/{n}")]);
            assert_eq!(o.status.code(), Some(0), "shard {i}/{n}");
            // Each shard writes its own part, holding exactly its interleaved run_ids.
            let part = out.join(format!("metrics/part-{i:05}-00000.parquet"));
            assert!(part.exists(), "{}", part.display());
        }
        let m = read_sorted(&out.join("metrics"));
        assert_each_run_once(&m, 18, &format!("{n} shards"));
        let st = Command::new(bin())
            .arg("status")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(st.status.code(), Some(0));
        let text = String::from_utf8_lossy(&st.stdout);
        assert!(
            text.contains("total: done 18, failed 0, missing 0"),
            "{text}"
        );
    }
}

#[test]
fn four_shards_merged_equal_the_single_run() {
    let tmp = tempfile::tempdir().unwrap();
    let single = tmp.path().join("single");
    assert!(
        run(&single, &["--quiet", "--trajectories"])
            .status
            .success()
    );
    let sharded = tmp.path().join("sharded");
    // Shard 2 runs as if in a Slurm array task, shard 3 as a Kubernetes index, shard 1 as
    // AWS Batch; shard 0 by flag.
    let env_run = |vars: &[(&str, &str)], extra: &[&str]| {
        let mut c = Command::new(bin());
        c.args([
            "run",
            "campaigns/smoke.toml",
            "--quiet",
            "--trajectories",
            "--out",
        ])
        .arg(&sharded)
        .args(extra);
        for (k, v) in vars {
            c.env(k, v);
        }
        assert!(c.status().unwrap().success(), "{vars:?}");
    };
    env_run(&[], &["--shard", "0/4"]);
    env_run(
        &[
            ("AWS_BATCH_JOB_ARRAY_INDEX", "1"),
            ("AWS_BATCH_JOB_ARRAY_SIZE", "4"),
        ],
        &[],
    );
    env_run(
        &[
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "3"),
            ("SLURM_ARRAY_TASK_STEP", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_CPUS_PER_TASK", "1"),
        ],
        &[],
    );
    env_run(&[("JOB_COMPLETION_INDEX", "3")], &["--shard-count", "4"]);

    let merged = tmp.path().join("merged");
    let o = Command::new(bin())
        .arg("merge")
        .arg(&sharded)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let entries: Vec<_> = std::fs::read_dir(merged.join("metrics"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(entries, ["part-00000.parquet"]);
    let m = read_sorted(&merged.join("metrics"));
    assert_each_run_once(&m, 18, "merged");
    assert_same_metrics(&m, &read_sorted(&single.join("metrics")), "merged metrics");
    assert_same_metrics(
        &read_sorted(&merged.join("trajectories")),
        &read_sorted(&single.join("trajectories")),
        "merged trajectories",
    );
    // Merged rows come sorted already, and the folder itself reads the same.
    assert_eq!(run_ids_of(&m), (0..18).collect::<Vec<_>>());
    assert_same_metrics(
        &read_sorted(&sharded.join("metrics")),
        &m,
        "folder read directly",
    );
    // Merging again into the same place replaces the earlier merge with the same rows.
    let again = Command::new(bin())
        .arg("merge")
        .arg(&sharded)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(0));
    assert_same_metrics(&read_sorted(&merged.join("metrics")), &m, "merged again");
}

#[test]
fn a_sparse_slurm_array_is_refused_with_a_clear_message() {
    let tmp = tempfile::tempdir().unwrap();
    let o = Command::new(bin())
        .args(["run", "campaigns/smoke.toml", "--out"])
        .arg(tmp.path().join("out"))
        .envs([
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "10"),
            ("SLURM_ARRAY_TASK_STEP", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("sparse"));
    assert!(!tmp.path().join("out").exists(), "nothing written");
}

//! Crash safety, resume, refusal of a foreign folder and failure handling, through the
//! real binary.

use crate::common::*;
use dfsim::lock::{FolderLock, LockError, ShardLock};
use dfsim::output::{Cell, ColumnKind, ColumnSpec, PartOptions, PartWriter, TableLayout};
use dfsim::resume::recover;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// 3 × 2 × 3 × 2 = 36 runs of 8 s, written with trajectories in parts of 3 runs, so that
/// the run lasts a few seconds and commits a part every few tenths of a second.
fn slow_campaign(dir: &std::path::Path) -> std::path::PathBuf {
    campaign(
        dir,
        "slow.toml",
        8.0,
        "[[axis]]\nparam = \"disturbance.force_x_n\"\nvalues = [1.0e-4, 2.0e-4]",
    )
}

fn run_args(campaign: &std::path::Path, out: &std::path::Path) -> Command {
    let mut c = Command::new(bin());
    c.arg("run").arg(campaign).arg("--out").arg(out).args([
        "--threads",
        "2",
        "--trajectories",
        "--part-runs",
        "3",
        "--quiet",
    ]);
    c
}

#[test]
fn kill_9_at_any_moment_then_resume_equals_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let c = slow_campaign(tmp.path());
    let reference = tmp.path().join("reference");
    let t0 = std::time::Instant::now();
    assert!(run_args(&c, &reference).status().unwrap().success());
    let full = t0.elapsed();
    let want_m = read_sorted(&reference.join("metrics"));
    let want_t = read_sorted(&reference.join("trajectories"));
    assert_each_run_once(&want_m, 36, "reference");

    // Kill at spread-out moments, from start-up to the last commits, a few per run.
    let fractions = [0.05, 0.2, 0.35, 0.5, 0.65, 0.8, 0.9, 0.97];
    for (k, f) in fractions.iter().enumerate() {
        let out = tmp.path().join(format!("killed-{k}"));
        let mut child = run_args(&c, &out).stderr(Stdio::null()).spawn().unwrap();
        std::thread::sleep(full.mul_f64(*f));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        // A second kill on the resume, half-way, then the final resume.
        let mut again = run_args(&c, &out)
            .arg("--resume")
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(full.mul_f64(0.3));
        again.kill().unwrap();
        again.wait().unwrap();
        let status = run_args(&c, &out).arg("--resume").status().unwrap();
        assert_eq!(status.code(), Some(0), "resume after kill at {f}");
        let got_m = read_sorted(&out.join("metrics"));
        assert_each_run_once(&got_m, 36, &format!("kill at {f}"));
        assert_same_metrics(&got_m, &want_m, &format!("metrics, kill at {f}"));
        assert_same_metrics(
            &read_sorted(&out.join("trajectories")),
            &want_t,
            &format!("trajectories, kill at {f}"),
        );
        let names = |d: &str| {
            let mut v: Vec<_> = std::fs::read_dir(out.join(d))
                .unwrap()
                .map(|e| e.unwrap().file_name())
                .collect();
            v.sort();
            v
        };
        assert_eq!(
            names("metrics"),
            names("trajectories"),
            "every metrics part has its trajectories twin and no orphan is left"
        );
    }
}

fn assert_each_run_at_most_once(m: &arrow_array::RecordBatch) {
    let ids = m
        .column_by_name("run_id")
        .unwrap()
        .as_any()
        .downcast_ref::<arrow_array::UInt64Array>()
        .unwrap();
    let mut v: Vec<u64> = ids.values().to_vec();
    let n = v.len();
    v.sort_unstable();
    v.dedup();
    assert_eq!(v.len(), n, "a run_id written twice");
}

#[test]
fn ctrl_c_commits_the_finished_runs_and_exits_130() {
    let tmp = tempfile::tempdir().unwrap();
    let c = slow_campaign(tmp.path());
    let out = tmp.path().join("out");
    let mut child = run_args(&c, &out).stderr(Stdio::null()).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let code = child.wait().unwrap().code();
    if code == Some(0) {
        return; // the machine finished the campaign before the signal
    }
    assert_eq!(code, Some(130));
    let m = read_sorted(&out.join("metrics"));
    // The chunk running when the signal came is finished and committed; when that was the
    // last chunk every run is there, and the resume below has nothing left to do.
    assert!(m.num_rows() > 0 && m.num_rows() <= 36, "{}", m.num_rows());
    assert_each_run_at_most_once(&m);
    assert!(
        std::fs::read_dir(out.join(".staging/metrics"))
            .unwrap()
            .next()
            .is_none(),
        "nothing left half-written"
    );
    let status = run_args(&c, &out).arg("--resume").status().unwrap();
    assert_eq!(status.code(), Some(0));
    assert_each_run_once(&read_sorted(&out.join("metrics")), 36, "after Ctrl-C");
}

#[test]
fn a_folder_of_another_campaign_is_refused_unless_forced() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let run = |campaign: &str, extra: &[&str]| {
        Command::new(bin())
            .args(["run", campaign, "--quiet", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    assert!(run("campaigns/smoke.toml", &[]).status.success());
    let refused = run("campaigns/paper.toml", &[]);
    assert_eq!(refused.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&refused.stderr);
    assert!(msg.contains("holds results of campaign 'smoke'"), "{msg}");
    assert!(msg.contains("--force"), "{msg}");
    // Resume does not change that.
    assert_eq!(
        run("campaigns/paper.toml", &["--resume"]).status.code(),
        Some(2)
    );
    // The same campaign again without --resume is refused too: its shard is written.
    let again = run("campaigns/smoke.toml", &[]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
    // --force starts over with the new campaign.
    assert!(run("campaigns/paper.toml", &["--force"]).status.success());
    let m = read_sorted(&out.join("metrics"));
    assert_each_run_once(&m, 2, "forced");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["campaign"], "paper");
}

/// Parts that another tool rewrote (no dfsim footer keys) in a folder without its manifest
/// cannot be tied to a campaign: resuming there is refused, exit 2, with what to do. With
/// the manifest put back, the folder's own record decides and the resume finds all done.
#[test]
fn rewritten_parts_without_a_manifest_are_refused_with_what_to_do() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let run = || {
        Command::new(bin())
            .args([
                "run",
                "campaigns/smoke.toml",
                "--quiet",
                "--resume",
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap()
    };
    assert!(run().status.success());
    let parts: Vec<_> = std::fs::read_dir(out.join("metrics"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .collect();
    assert!(!parts.is_empty());
    for part in &parts {
        let (batches, _) = dfsim::output::read_part(part).unwrap();
        let file = std::fs::File::create(part).unwrap();
        let mut w = parquet::arrow::ArrowWriter::try_new(file, batches[0].schema(), None).unwrap();
        batches.iter().for_each(|b| w.write(b).unwrap());
        w.close().unwrap();
    }
    let manifest = out.join("manifest.json");
    let kept = tmp.path().join("manifest.json");
    std::fs::rename(&manifest, &kept).unwrap();
    let refused = run();
    assert_eq!(refused.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&refused.stderr);
    assert!(msg.contains("carries no campaign hash"), "{msg}");
    assert!(msg.contains("put back the manifest.json"), "{msg}");
    std::fs::rename(&kept, &manifest).unwrap();
    let resumed = run();
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert_each_run_once(&read_sorted(&out.join("metrics")), 18, "resumed");
}

/// The manifest records the `--set` overrides; forgetting them on resume is refused with the
/// arguments to repeat, repeating them resumes, and `status` shows them.
#[test]
fn overrides_are_recorded_and_a_resume_without_them_is_told_them() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let set = ["--set", "controller.kp_x=180", "--set", "campaign.seed=7"];
    let run = |extra: &[&str]| {
        Command::new(bin())
            .args(["run", "campaigns/smoke.toml", "--quiet", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    assert!(run(&set).status.success());
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(
        manifest["overrides"],
        serde_json::json!(["controller.kp_x=180", "campaign.seed=7"])
    );
    let refused = run(&["--resume"]);
    assert_eq!(refused.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&refused.stderr);
    assert!(
        msg.contains("written with --set controller.kp_x=180 --set campaign.seed=7"),
        "{msg}"
    );
    let resumed = run(&[&set[..], &["--resume"]].concat());
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let status = Command::new(bin())
        .arg("status")
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(
        text.contains("written with --set controller.kp_x=180 --set campaign.seed=7"),
        "{text}"
    );
    assert_each_run_once(&read_sorted(&out.join("metrics")), 18, "resumed");
}

/// smoke.toml with a first axis whose tiny divergence bound makes its 18 runs diverge:
/// run_ids 0..18 fail, 18..36 are ok.
fn failing_campaign(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string("campaigns/smoke.toml")
        .unwrap()
        .replace("duration_s = 30.0", "duration_s = 5.0")
        .replacen(
            "[[axis]]",
            "[[axis]]\nparam = \"sim.divergence_bound\"\nvalues = [1.0e-12, 1000.0]\n\n[[axis]]",
            1,
        );
    let p = dir.join("failing.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn failed_runs_are_rows_exit_1_and_retry_reruns_exactly_them_once() {
    let tmp = tempfile::tempdir().unwrap();
    let c = failing_campaign(tmp.path());
    let out = tmp.path().join("out");
    let run = |extra: &[&str]| {
        Command::new(bin())
            .arg("run")
            .arg(&c)
            .arg("--out")
            .arg(&out)
            .args(["--threads", "2", "--part-runs", "5", "--trajectories"])
            .args(extra)
            .output()
            .unwrap()
    };
    let first = run(&[]);
    assert_eq!(first.status.code(), Some(1), "some runs failed");
    let before = read_sorted(&out.join("metrics"));
    assert_each_run_once(&before, 36, "first run");
    let failed: Vec<u64> = run_ids_of(&before)
        .into_iter()
        .zip(statuses_of(&before))
        .filter(|(_, s)| s != "ok")
        .map(|(id, _)| id)
        .collect();
    assert_eq!(failed, (0..18).collect::<Vec<_>>());
    assert!(statuses_of(&before)[..18].iter().all(|s| s == "diverged"));

    // A deterministic failure fails again: the retry runs exactly the failed ids, and
    // each run_id stays once with the same values.
    let retry = run(&["--retry-failed"]);
    assert_eq!(retry.status.code(), Some(1));
    let msg = String::from_utf8_lossy(&retry.stderr);
    assert!(msg.contains("18 failed runs to run again"), "{msg}");
    assert!(msg.contains("18 of 36 paired runs to do"), "{msg}");
    // 18 ok and 18 diverged: each run counted once, and the counts add up to 36.
    assert!(
        msg.contains("shard 0/1: 18 of 36 runs done, 18 failed, 0 missing"),
        "{msg}"
    );
    let after = read_sorted(&out.join("metrics"));
    assert_each_run_once(&after, 36, "after retry");
    assert_same_metrics(&after, &before, "retry of deterministic failures");
    // Trajectories: still one set per run, none duplicated by the retry.
    let t = read_sorted(&out.join("trajectories"));
    let mut per_run = std::collections::BTreeMap::<u64, usize>::new();
    for id in run_ids_of(&t) {
        *per_run.entry(id).or_default() += 1;
    }
    for id in 18..36 {
        assert_eq!(per_run[&id], 2 * 501, "run {id}");
    }

    // `status` agrees: done counts the ok runs only.
    let s = Command::new(bin())
        .arg("status")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(s.status.code(), Some(1));
    let text = String::from_utf8_lossy(&s.stdout);
    assert!(
        text.contains("shard 0/1: done 18, failed 18, missing 0"),
        "{text}"
    );
}

#[test]
fn fail_fast_stops_early_and_resume_finishes() {
    let tmp = tempfile::tempdir().unwrap();
    let c = failing_campaign(tmp.path());
    let out = tmp.path().join("out");
    let run = |extra: &[&str]| {
        Command::new(bin())
            .arg("run")
            .arg(&c)
            .arg("--out")
            .arg(&out)
            .args(["--threads", "2", "--part-runs", "2", "--quiet"])
            .args(extra)
            .status()
            .unwrap()
    };
    assert_eq!(run(&["--fail-fast"]).code(), Some(1));
    let partial = read_sorted(&out.join("metrics"));
    assert_eq!(
        run_ids_of(&partial),
        [0, 1],
        "stopped after the first chunk, which failed, and committed it"
    );
    assert_eq!(run(&["--resume"]).code(), Some(1), "failed rows remain");
    assert_each_run_once(&read_sorted(&out.join("metrics")), 36, "resumed");
}

#[test]
fn the_run_time_limit_flag_times_runs_out() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = Command::new(bin())
        .args([
            "run",
            "campaigns/paper.toml",
            "--run-time-limit",
            "1e-9",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let m = read_sorted(&out.join("metrics"));
    assert!(statuses_of(&m).iter().all(|s| s == "timeout"));
    assert!(String::from_utf8_lossy(&o.stderr).contains("timeout 2"));
}

/// A writer of `shard` of the long campaign, resuming like a retried cluster task.
fn shard_writer(campaign: &Path, out: &Path, shard: &str) -> Command {
    let mut c = Command::new(bin());
    c.arg("run").arg(campaign).arg("--out").arg(out).args([
        "--shard",
        shard,
        "--threads",
        "1",
        "--part-runs",
        "3",
        "--resume",
        "--quiet",
    ]);
    c
}

/// Waits until the lock file at `path` names its holder, i.e. the writer holds it.
fn wait_for_holder(path: &Path, writer: &mut std::process::Child) -> String {
    let t0 = Instant::now();
    loop {
        if let Ok(text) = std::fs::read_to_string(path)
            && text.starts_with("pid=")
        {
            return text;
        }
        assert!(
            writer.try_wait().unwrap().is_none(),
            "the writer ended before its lock was seen"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no lock after 2 min"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A retried task of a shard that is still running (both with --resume): the second is
/// refused at once, naming the first; --force and merge are refused too; another shard of
/// the folder runs meanwhile; and in the end every run is there exactly once.
#[test]
fn a_second_writer_of_a_running_shard_exits_2_at_once_naming_the_first() {
    let tmp = tempfile::tempdir().unwrap();
    // 3 × 2 × 3 × 40 = 720 runs, a second or so per shard. The first writer is then
    // stopped (SIGSTOP) while it holds its lock, so the checks cannot race its end.
    let values: Vec<String> = (1..=40).map(|i| format!("{i}.0e-5")).collect();
    let axis = format!(
        "[[axis]]\nparam = \"disturbance.force_x_n\"\nvalues = [{}]",
        values.join(", ")
    );
    let c = campaign(tmp.path(), "long.toml", 10.0, &axis);
    let out = tmp.path().join("out");
    let mut first = shard_writer(&c, &out, "0/2")
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let record = wait_for_holder(&out.join(".locks/shard-00000.lock"), &mut first);
    assert!(
        record.contains(&format!("pid={}\n", first.id())),
        "{record}"
    );
    let pid = first.id().to_string();
    let signal = |sig: &str| {
        let sent = Command::new("kill").args([sig, &pid]).status().unwrap();
        assert!(sent.success(), "kill {sig} {pid}");
    };
    signal("-STOP");

    let refused = |extra: &[&str], what: &str| {
        let t0 = Instant::now();
        let o = shard_writer(&c, &out, "0/2").args(extra).output().unwrap();
        let msg = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{what}: {msg}");
        assert!(t0.elapsed() < Duration::from_secs(10), "{what} waited");
        assert!(
            msg.contains(&format!("pid {}", first.id())),
            "{what}: {msg}"
        );
        msg
    };
    let msg = refused(&[], "second writer");
    assert!(
        msg.contains("shard 0 of") && msg.contains("wait for it"),
        "{msg}"
    );
    refused(&["--force"], "--force");
    let merge = Command::new(bin()).arg("merge").arg(&out).output().unwrap();
    let msg = String::from_utf8_lossy(&merge.stderr);
    assert_eq!(merge.status.code(), Some(2), "merge: {msg}");
    assert!(
        msg.contains(&format!("shard 00000 by pid {}", first.id())),
        "{msg}"
    );
    assert!(
        first.try_wait().unwrap().is_none(),
        "a stopped writer runs on"
    );

    // Another shard of the same folder is no conflict, while the first still holds its lock.
    let other = shard_writer(&c, &out, "1/2").status().unwrap();
    assert_eq!(other.code(), Some(0));
    signal("-CONT");
    assert_eq!(first.wait().unwrap().code(), Some(0));
    assert_each_run_once(&read_sorted(&out.join("metrics")), 720, "two shards");
    let merged = Command::new(bin()).arg("merge").arg(&out).status().unwrap();
    assert_eq!(merged.code(), Some(0), "merge once the writers are done");
}

/// While a shard's lock is held, every staged file of that shard is a dead writer's:
/// recover removes those and only those, and a live writer of another shard finishes.
#[test]
fn recover_under_the_lock_removes_only_that_shards_dead_staged_files() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let metrics = dir.join("metrics");
    let layout = TableLayout::new(vec![
        ColumnSpec::new("run_id", ColumnKind::U64, "Run identifier"),
        ColumnSpec::new("status", ColumnKind::Utf8Dict, "Run status"),
    ])
    .unwrap();
    let options = PartOptions::default();
    let staged = |name: &str, rows: u64| {
        let mut w = PartWriter::create_named(&metrics, name, &layout, &options).unwrap();
        (0..rows).for_each(|id| w.push_row(&[Cell::U64(id), Cell::Str("ok")]).unwrap());
        w
    };
    let mut live = staged("part-00002-00000.parquet", 3);
    // Writers that died mid-part: shard 1 (a part and a rewrite) and shard 10.
    std::mem::forget(staged("part-00001-00004.parquet", 5));
    let mut rewrite =
        PartWriter::rewrite(&metrics, "part-00001-00002.parquet", 1, &layout, &options).unwrap();
    rewrite.push_row(&[Cell::U64(1), Cell::Str("ok")]).unwrap();
    std::mem::forget(rewrite);
    std::mem::forget(staged("part-00010-00000.parquet", 2));
    let staging = dir.join(".staging/metrics");
    let names = || {
        let mut v: Vec<String> = std::fs::read_dir(&staging)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names().len(), 4);

    let lock = ShardLock::try_acquire(dir, 1).unwrap().join().unwrap();
    let me = std::process::id();
    match ShardLock::try_acquire(dir, 1).unwrap_err() {
        LockError::ShardHeld {
            shard: 1,
            holder: Some(h),
            ..
        } => assert_eq!(h.pid, me),
        e => panic!("expected the shard to be held: {e}"),
    }
    let busy = FolderLock::try_exclusive(dir, "merge")
        .unwrap_err()
        .to_string();
    assert!(busy.contains(&format!("shard 00001 by pid {me}")), "{busy}");

    let (next, orphans) = recover(&lock).unwrap();
    assert_eq!((next, orphans.len()), (0, 0), "nothing was published");
    let left = names();
    assert_eq!(left.len(), 2, "{left:?}");
    assert!(
        left.iter()
            .any(|n| n.starts_with("part-00002-00000.parquet."))
    );
    assert!(
        left.iter()
            .any(|n| n.starts_with("part-00010-00000.parquet."))
    );
    live.push_row(&[Cell::U64(3), Cell::Str("ok")]).unwrap();
    assert_eq!(live.finish().unwrap().rows, 4);

    drop(lock);
    let again = ShardLock::try_acquire(dir, 1).unwrap();
    drop(again);
    FolderLock::try_exclusive(dir, "merge").unwrap();
}

/// `--retry-failed --sample N` reruns the failed runs of its sample only; a failed row
/// outside the sample is a finished result and stays, so no run goes missing.
#[test]
fn a_sampled_retry_keeps_the_failed_rows_outside_its_sample() {
    let tmp = tempfile::tempdir().unwrap();
    let c = failing_campaign(tmp.path());
    let out = tmp.path().join("out");
    let run = |extra: &[&str]| {
        Command::new(bin())
            .arg("run")
            .arg(&c)
            .arg("--out")
            .arg(&out)
            .args(["--threads", "2", "--quiet"])
            .args(extra)
            .output()
            .unwrap()
    };
    assert_eq!(run(&[]).status.code(), Some(1), "runs 0..18 diverge");
    let before = read_sorted(&out.join("metrics"));
    let retry = run(&["--retry-failed", "--sample", "6"]);
    assert_eq!(
        retry.status.code(),
        Some(1),
        "the sample's failures fail again"
    );
    let after = read_sorted(&out.join("metrics"));
    assert_each_run_once(&after, 36, "after a sampled retry");
    assert_same_metrics(&after, &before, "a sampled retry of deterministic failures");
}

//! Self-describing results folders and `dfsim rerun`, through the real binary: the folder
//! keeps its campaign text, a resume and a rerun use it, and rerun rows equal the
//! folder's.

use crate::common::*;
use arrow_array::{Array, RecordBatch};
use std::path::Path;
use std::process::{Command, Output};

fn dfsim(args: &[&str], paths: &[&Path]) -> Output {
    let mut c = Command::new(bin());
    c.args(args);
    for p in paths {
        c.arg(p);
    }
    c.output().unwrap()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

/// The rows of `b` whose run_id is in `ids`, in run_id order.
fn rows_of(b: &RecordBatch, ids: &[u64]) -> RecordBatch {
    let all = run_ids_of(b);
    let rows: Vec<u32> = ids
        .iter()
        .map(|id| all.iter().position(|x| x == id).unwrap() as u32)
        .collect();
    arrow_select::take::take_record_batch(b, &arrow_array::UInt32Array::from(rows)).unwrap()
}

/// Column by column, equal bit for bit, but for the wall time, which measures the machine.
fn assert_same_rows(a: &RecordBatch, b: &RecordBatch) {
    assert_eq!(a.schema().fields().len(), b.schema().fields().len());
    assert_eq!(a.num_rows(), b.num_rows());
    for (f, (x, y)) in a
        .schema()
        .fields()
        .iter()
        .zip(a.columns().iter().zip(b.columns()))
    {
        if f.name() == "wall_time_s" {
            continue;
        }
        assert_eq!(x.to_data(), y.to_data(), "column {}", f.name());
    }
}

/// Run a sample, edit the campaign file, resume without naming it: the folder's own copy
/// is run, so the rows equal those of the original campaign run whole. Naming the edited
/// file is still refused as another campaign.
#[test]
fn a_resume_runs_the_folders_own_campaign_copy_after_the_file_is_edited() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign(tmp.path(), "c.toml", 5.0, "");
    let original = std::fs::read_to_string(&c).unwrap();
    let (out, reference) = (tmp.path().join("out"), tmp.path().join("reference"));
    let set = ["--set", "controller.kp_x=180"];
    ok(&dfsim(
        &[&["run", "--quiet"][..], &set].concat(),
        &[&c, Path::new("--out"), &reference],
    ));
    ok(&dfsim(
        &[&["run", "--quiet", "--sample", "4"][..], &set].concat(),
        &[&c, Path::new("--out"), &out],
    ));
    assert_eq!(
        std::fs::read_to_string(out.join("campaign.toml")).unwrap(),
        original
    );
    let m = manifest(&out);
    assert_eq!(m["campaign_text"]["path"], "campaign.toml");
    assert_eq!(m["campaign_text"]["sha256"].as_str().unwrap().len(), 64);
    std::fs::write(&c, original.replace("duration_s = 5.0", "duration_s = 6.0")).unwrap();
    ok(&dfsim(&["run", "--quiet", "--resume", "--out"], &[&out]));
    let (got, want) = (
        read_sorted(&out.join("metrics")),
        read_sorted(&reference.join("metrics")),
    );
    assert_eq!(got.num_rows(), 18);
    assert_same_rows(&got, &want);
    // The edited file named explicitly is another campaign.
    let refused = dfsim(
        &[&["run", "--quiet", "--resume"][..], &set].concat(),
        &[&c, Path::new("--out"), &out],
    );
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("not of this campaign"));
    // --set without the campaign file, and no file without --resume, say what to give.
    let e = dfsim(
        &["run", "--resume", "--set", "controller.kp_x=1", "--out"],
        &[&out],
    );
    assert_eq!(e.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&e.stderr).contains("--set and --sweep need the campaign file")
    );
    let e = dfsim(&["run", "--out"], &[&out]);
    assert_eq!(e.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&e.stderr).contains("--resume"));
    // A copy edited by hand is caught by its hash.
    std::fs::write(out.join("campaign.toml"), format!("{original}\n# edited\n")).unwrap();
    let e = dfsim(&["run", "--quiet", "--resume", "--out"], &[&out]);
    assert_eq!(e.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&e.stderr).contains("SHA-256"));
}

/// A folder written before dfsim kept a copy resumes from the file its manifest names,
/// and gets its copy then.
#[test]
fn a_folder_without_a_copy_falls_back_to_the_named_file() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign(tmp.path(), "c.toml", 5.0, "");
    let out = tmp.path().join("out");
    ok(&dfsim(
        &["run", "--quiet", "--sample", "3"],
        &[&c, Path::new("--out"), &out],
    ));
    let mut m = manifest(&out);
    m.as_object_mut().unwrap().remove("campaign_text");
    m["campaign_file"] = c.display().to_string().into();
    std::fs::write(out.join("manifest.json"), m.to_string()).unwrap();
    std::fs::remove_file(out.join("campaign.toml")).unwrap();
    let r = dfsim(&["run", "--resume", "--out"], &[&out]);
    ok(&r);
    assert!(String::from_utf8_lossy(&r.stderr).contains("predates its campaign copy"));
    assert_eq!(read_sorted(&out.join("metrics")).num_rows(), 18);
    assert!(out.join("campaign.toml").is_file());
    assert!(manifest(&out)["campaign_text"].is_object());
}

/// Runs chosen by id, recomputed with trajectories from a folder written without them,
/// equal their rows there; `plot` draws one; `status` counts only them.
#[test]
fn rerun_of_chosen_runs_gives_their_rows_bit_for_bit_and_plots() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign(tmp.path(), "c.toml", 5.0, "");
    let (dir, again) = (tmp.path().join("dir"), tmp.path().join("again"));
    ok(&dfsim(
        &["run", "--quiet", "--set", "campaign.seed=9"],
        &[&c, Path::new("--out"), &dir],
    ));
    std::fs::write(&c, "not a campaign any more").unwrap();
    let r = dfsim(
        &[
            "rerun",
            "--quiet",
            "--runs",
            "13,4",
            "--trajectories",
            "--out",
        ],
        &[&again, &dir],
    );
    ok(&r);
    let (old, new) = (
        read_sorted(&dir.join("metrics")),
        read_sorted(&again.join("metrics")),
    );
    assert_eq!(run_ids_of(&new), [4, 13]);
    assert_same_rows(&new, &rows_of(&old, &[4, 13]));
    assert_eq!(
        manifest(&again)["overrides"],
        serde_json::json!(["campaign.seed=9"])
    );
    let png = tmp.path().join("run13.png");
    ok(&dfsim(
        &["plot", "--quiet", "--run", "13", "--out"],
        &[&png, &again],
    ));
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    let s = dfsim(&["status"], &[&again]);
    ok(&s);
    assert!(
        String::from_utf8_lossy(&s.stdout)
            .contains("total: done 2, failed 0, missing 0 of 2 chosen runs")
    );
    // A run_id beyond the campaign is refused with its range.
    let e = dfsim(
        &["rerun", "--runs", "18", "--out"],
        &[&tmp.path().join("x"), &dir],
    );
    assert_eq!(e.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&e.stderr).contains("0..18"));
}

/// `--worst nrmse_x:3` picks the three ok rows with the largest nrmse_x, found here from
/// the folder's own table; an unknown metric exits 2 with the nearest name.
#[test]
fn rerun_worst_picks_the_largest_metric_and_names_the_nearest_unknown_one() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign(tmp.path(), "c.toml", 5.0, "");
    let (dir, worst) = (tmp.path().join("dir"), tmp.path().join("worst"));
    ok(&dfsim(&["run", "--quiet"], &[&c, Path::new("--out"), &dir]));
    let old = read_sorted(&dir.join("metrics"));
    let x = old
        .column_by_name("nrmse_x")
        .unwrap()
        .as_any()
        .downcast_ref::<arrow_array::Float64Array>()
        .unwrap()
        .values()
        .to_vec();
    let mut order: Vec<u64> = (0..18).collect();
    order.sort_by(|&a, &b| x[b as usize].total_cmp(&x[a as usize]).then(a.cmp(&b)));
    let mut expected = order[..3].to_vec();
    expected.sort_unstable();
    ok(&dfsim(
        &["rerun", "--quiet", "--worst", "nrmse_x:3", "--out"],
        &[&worst, &dir],
    ));
    let new = read_sorted(&worst.join("metrics"));
    assert_eq!(run_ids_of(&new), expected);
    assert_same_rows(&new, &rows_of(&old, &expected));
    let e = dfsim(
        &["rerun", "--worst", "nrmse_xx:3", "--out"],
        &[&tmp.path().join("y"), &dir],
    );
    assert_eq!(e.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&e.stderr).contains("did you mean 'nrmse_x'"));
    let e = dfsim(&["rerun", "--out"], &[&tmp.path().join("y"), &dir]);
    assert_eq!(e.status.code(), Some(2), "neither --runs nor --worst");
}

/// `--force` with another campaign also removes the old campaign's merged copy and report;
/// no staging folder is left behind a run.
#[test]
fn force_removes_the_old_merged_copy_and_report_and_no_staging_is_left() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    ok(&dfsim(
        &["run", "--quiet", "campaigns/paper.toml", "--out"],
        &[&out],
    ));
    assert!(!out.join(".staging").exists());
    ok(&dfsim(&["merge"], &[&out]));
    ok(&dfsim(&["report", "--quiet"], &[&out]));
    assert!(out.join("merged").is_dir() && out.join("report.html").is_file());
    let c = campaign(tmp.path(), "c.toml", 5.0, "");
    ok(&dfsim(&["run", "--quiet", "--force", "--out"], &[&out, &c]));
    assert!(!out.join("merged").exists() && !out.join("report.html").exists());
    assert!(!out.join(".staging").exists());
    assert_eq!(read_sorted(&out.join("metrics")).num_rows(), 18);
}

/// `merge` run twice replaces its earlier output with the same rows; a results folder as
/// `--out` is still refused.
#[test]
fn merge_runs_twice_and_replaces_its_output() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    ok(&dfsim(
        &[
            "run",
            "--quiet",
            "--trajectories",
            "campaigns/paper.toml",
            "--out",
        ],
        &[&out],
    ));
    ok(&dfsim(&["merge"], &[&out]));
    let first = read_sorted(&out.join("merged/metrics"));
    ok(&dfsim(&["merge"], &[&out]));
    let second = read_sorted(&out.join("merged/metrics"));
    assert_same_rows(&first, &second);
    assert_eq!(second.num_rows(), 2);
    assert!(out.join("merged/trajectories/part-00000.parquet").is_file());
    let leftovers: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("-new-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let other = tmp.path().join("other");
    ok(&dfsim(
        &["run", "--quiet", "campaigns/paper.toml", "--out"],
        &[&other],
    ));
    let refused = dfsim(&["merge", "--out"], &[&other, &out]);
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("already exists"));
}

/// `--out` naming a regular file fails once, saying so once.
#[test]
fn an_out_that_is_a_file_is_reported_once() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("afile");
    std::fs::write(&file, "").unwrap();
    let o = dfsim(&["run", "campaigns/paper.toml", "--out"], &[&file]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(e.matches("Not a directory").count(), 1, "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
}

/// A `rel` rule without `abs` keeps the column's default abs 1e-12: a golden nrmse_x of 0
/// against 5e-13 passes `nrmse_x: rel 0.5`, and fails `nrmse_x: rel 0.5, abs 0`.
#[test]
fn a_rel_rule_keeps_the_default_abs() {
    use dfsim::golden::{Rule, Tolerance, Tolerances};
    let t = Tolerances::new(vec![
        Rule::parse("nrmse_*: rel 0.5", "--tolerance").unwrap(),
    ]);
    let rule = t.rule_for("nrmse_x");
    assert_eq!(
        rule.tolerance,
        Tolerance::Within {
            abs: 1e-12,
            rel: 0.5
        }
    );
    assert!(rule.tolerance.accepts(0.0, 5e-13));
    let t = Tolerances::new(vec![
        Rule::parse("nrmse_*: rel 0.5, abs 0", "--tolerance").unwrap(),
    ]);
    assert!(!t.rule_for("nrmse_x").tolerance.accepts(0.0, 5e-13));
}

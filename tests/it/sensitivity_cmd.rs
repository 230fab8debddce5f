//! `dfsim sensitivity` through the real binary, on campaigns/sensitivity.toml: the
//! testbed (Group 1, physical pendulums) with the shaft-stiffness error, the air-bearing
//! damping and the pendulum mass dispersed.

use crate::common::*;
use arrow_array::{Array, Float64Array, RecordBatch};
use dfsim::output::MetricsTable;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const CAMPAIGN: &str = "campaigns/sensitivity.toml";
const STIFFNESS: &str = "testbed.stiffness_error_ppm";
const DAMPING: &str = "testbed.damping_n_s_per_m";
const MASS: &str = "testbed.pendulum_mass_kg";
/// Parameters in path order: the design's input order.
const PARAMS: [&str; 3] = [DAMPING, MASS, STIFFNESS];

fn sensitivity(out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.arg("sensitivity")
        .arg(CAMPAIGN)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(extra);
    if !extra.contains(&"--threads") {
        c.args(["--threads", "2"]);
    }
    c
}

fn ok(mut c: Command) -> Output {
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn f64s(b: &RecordBatch, name: &str) -> Vec<f64> {
    let c = b
        .column_by_name(name)
        .unwrap_or_else(|| panic!("no {name}"));
    let a = c.as_any().downcast_ref::<Float64Array>().unwrap();
    (0..a.len())
        .map(|i| if a.is_null(i) { f64::NAN } else { a.value(i) })
        .collect()
}

fn axis(p: &str) -> String {
    format!("axis_{}", p.replace('.', "_"))
}

/// The rows of DIR/sensitivity.parquet as (metric, parameter) → (s1, st, mu*).
fn indices(dir: &Path) -> Vec<(String, String, [f64; 8])> {
    let t = MetricsTable::read_files(&[dir.join("sensitivity.parquet")]).unwrap();
    let text = |n: &str| t.text(n).unwrap().to_vec();
    let (m, p) = (text("metric"), text("parameter"));
    let cols = [
        "s1", "s1_low", "s1_high", "st", "st_low", "st_high", "mu_star", "sigma",
    ]
    .map(|c| t.f64s(c).unwrap());
    (0..t.rows())
        .map(|r| {
            (
                m[r].clone().unwrap(),
                p[r].clone().unwrap(),
                std::array::from_fn(|k| cols[k][r]),
            )
        })
        .collect()
}

fn index_of<'a>(rows: &'a [(String, String, [f64; 8])], metric: &str, p: &str) -> &'a [f64; 8] {
    &rows
        .iter()
        .find(|r| r.0 == metric && r.1 == p)
        .unwrap_or_else(|| panic!("no row {metric} {p}"))
        .2
}

/// A Saltelli row shares its coordinates: A_j and AB_j^(i) differ in input i only, where
/// AB takes B's value; N·(d + 2) runs in all, each once; the indices read back from the
/// metrics by this file's own estimator equal the parquet's; the stiffness dominates.
#[test]
fn sobol_design_rows_indices_and_ranking() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sobol");
    let printed = ok(sensitivity(&out, &["--samples", "64"]));
    let m = read_sorted(&out.join("metrics"));
    let (n, d) = (64usize, 3usize);
    assert_each_run_once(&m, (n * (d + 2)) as u64, "Saltelli design");
    let x: Vec<Vec<f64>> = PARAMS.iter().map(|p| f64s(&m, &axis(p))).collect();
    for j in 0..n {
        let at = |mat: usize, k: usize| x[k][j * (d + 2) + mat];
        for i in 0..d {
            for k in 0..d {
                let want = if k == i { at(1, k) } else { at(0, k) };
                assert_eq!(
                    at(2 + i, k).to_bits(),
                    want.to_bits(),
                    "row {j} AB{i} input {k}"
                );
            }
            assert_ne!(at(0, i), at(1, i), "A and B are independent draws");
        }
    }
    // The stiffness error spans [−20, 20] ppm, stratified: a 64-point Sobol' net has one
    // point in each 64th of the range, in A and in B.
    for mat in [0, 1] {
        let mut cells: Vec<u64> = (0..n)
            .map(|j| ((x[2][j * (d + 2) + mat] + 20.0) / 40.0 * 64.0) as u64)
            .collect();
        cells.sort_unstable();
        assert_eq!(cells, (0..64).collect::<Vec<_>>());
    }

    let rows = indices(&out);
    let metrics = [
        "nrmse_x",
        "nrmse_y",
        "nrmse_phi",
        "nrmse_x1",
        "nrmse_x2",
        "nrmse_thrust",
    ];
    assert_eq!(rows.len(), metrics.len() * d, "default --metric nrmse_*");
    for metric in metrics {
        let y = f64s(&m, metric);
        let (mut s1, mut st) = ([0.0; 3], [0.0; 3]);
        let mean = (0..n).map(|j| y[j * 5] + y[j * 5 + 1]).sum::<f64>() / (2 * n) as f64;
        let var = (0..n)
            .map(|j| (y[j * 5] - mean).powi(2) + (y[j * 5 + 1] - mean).powi(2))
            .sum::<f64>()
            / (2 * n) as f64;
        for i in 0..d {
            for j in 0..n {
                let (fa, fb, fab) = (y[j * 5], y[j * 5 + 1], y[j * 5 + 2 + i]);
                s1[i] += (fb - mean) * (fab - fa) / n as f64 / var;
                st[i] += (fa - fab).powi(2) / (2 * n) as f64 / var;
            }
            let got = index_of(&rows, metric, PARAMS[i]);
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-3);
            assert!(
                close(got[0], s1[i]),
                "{metric} {}: S1 {} vs {}",
                PARAMS[i],
                got[0],
                s1[i]
            );
            assert!(
                close(got[3], st[i]),
                "{metric} {}: ST {} vs {}",
                PARAMS[i],
                got[3],
                st[i]
            );
            assert!(
                got[6].is_nan() && got[7].is_nan(),
                "no Morris value in a Sobol' study"
            );
        }
    }
    // Known answer (README, "The testbed as built"): k_i must cancel m_i g e_i to about
    // 2 ppm for Group 1, so ±20 ppm of stiffness error changes the platform's motion by
    // nrmse ≈ 0.4, while damping up to 0.1 N·s/m changes it by under 5 % of that and ±2 %
    // of pendulum mass by ≈ 0.7·Δm/M = 7e-5. The stiffness takes nearly all the variance
    // of the platform's motion and of the thrust.
    for metric in ["nrmse_x", "nrmse_y", "nrmse_x1", "nrmse_thrust"] {
        let k = index_of(&rows, metric, STIFFNESS);
        assert!(
            k[3] > 0.9 && k[0] > 0.9,
            "{metric}: stiffness S1 {}, ST {}",
            k[0],
            k[3]
        );
        for p in [DAMPING, MASS] {
            let q = index_of(&rows, metric, p);
            assert!(
                q[3].abs() < 0.05 && q[0].abs() < 0.05,
                "{metric} {p}: {q:?}"
            );
            assert!(
                q[3] < k[5] && q[5] < k[4],
                "{metric}: {p} ranks below the stiffness"
            );
            // Near 0 within its own interval.
            assert!(
                q[4] <= q[3] && q[3] <= q[5] && q[4] < 0.05,
                "{metric} {p}: {q:?}"
            );
        }
        let first = rows.iter().find(|r| r.0 == metric).unwrap();
        assert_eq!(
            first.1, STIFFNESS,
            "{metric}: ranked by ST, stiffness first"
        );
    }
    let table = String::from_utf8(printed.stdout).unwrap();
    let line = table.lines().find(|l| l.starts_with("nrmse_x ")).unwrap();
    assert!(
        line.contains(STIFFNESS),
        "the printed table ranks by ST: {line}"
    );
}

/// The same design with 1 or 2 threads, or as 2 shards of one folder, gives the same rows
/// bit for bit and the same indices.
#[test]
fn threads_and_shards_give_identical_rows_and_indices() {
    let tmp = tempfile::tempdir().unwrap();
    let one = tmp.path().join("one");
    let two = tmp.path().join("two");
    let sharded = tmp.path().join("sharded");
    let args = ["--samples", "4"];
    ok(sensitivity(
        &one,
        &[&args[..], &["--threads", "1"]].concat(),
    ));
    ok(sensitivity(&two, &args));
    let first = sensitivity(&sharded, &[&args[..], &["--shard", "0/2"]].concat())
        .output()
        .unwrap();
    assert_eq!(first.status.code(), Some(0), "a finished shard exits 0");
    assert!(
        !sharded.join("sensitivity.parquet").exists(),
        "half the runs: no indices yet"
    );
    ok(sensitivity(
        &sharded,
        &[&args[..], &["--shard", "1/2"]].concat(),
    ));
    let want = read_sorted(&one.join("metrics"));
    assert_each_run_once(&want, 20, "4 rows of 5 runs");
    for dir in [&two, &sharded] {
        assert_same_metrics(
            &read_sorted(&dir.join("metrics")),
            &want,
            &dir.display().to_string(),
        );
        let (a, b) = (indices(&one), indices(dir));
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!((&x.0, &x.1), (&y.0, &y.1));
            assert_eq!(
                x.2.map(f64::to_bits),
                y.2.map(f64::to_bits),
                "{} {}",
                x.0,
                x.1
            );
        }
    }
}

/// An interrupted study (here: one shard of two done, then a `kill -9` part-way) is
/// finished by `dfsim run --resume --out DIR` from the folder's own record, which holds
/// the design; the same `dfsim sensitivity` command then runs nothing and writes the
/// indices; `status` reports the design's overrides.
#[test]
fn resume_finishes_exactly_the_missing_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let reference = tmp.path().join("reference");
    let args = ["--samples", "6"];
    ok(sensitivity(&reference, &args));
    let want = read_sorted(&reference.join("metrics"));

    let out = tmp.path().join("resumed");
    ok(sensitivity(
        &out,
        &[&args[..], &["--shard", "1/2"]].concat(),
    ));
    assert_eq!(read_sorted(&out.join("metrics")).num_rows(), 15);
    let mut resume = Command::new(bin());
    resume
        .args(["run", "--resume", "--quiet", "--out"])
        .arg(&out);
    ok(resume);
    let got = read_sorted(&out.join("metrics"));
    assert_each_run_once(&got, 30, "resumed");
    assert_same_metrics(&got, &want, "resumed from the folder's record");
    let again = ok(sensitivity(&out, &args));
    assert!(String::from_utf8_lossy(&again.stdout).contains(STIFFNESS));
    assert_eq!(indices(&out).len(), indices(&reference).len());

    let mut status = Command::new(bin());
    status.arg("status").arg(&out);
    let s = String::from_utf8(ok(status).stdout).unwrap();
    assert!(
        s.contains("--set montecarlo.design=saltelli --set montecarlo.samples=6")
            && s.contains("total: done 30, failed 0, missing 0"),
        "{s}"
    );

    // kill -9 at some point of a fresh study, then the same command again.
    let killed = tmp.path().join("killed");
    let mut child = sensitivity(&killed, &args)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(150));
    child.kill().unwrap();
    child.wait().unwrap();
    ok(sensitivity(&killed, &args));
    let got = read_sorted(&killed.join("metrics"));
    assert_each_run_once(&got, 30, "after kill -9");
    assert_same_metrics(&got, &want, "after kill -9");
}

/// A Morris study: r·(d + 1) runs, one input moved per step by half the range's
/// quantiles; μ* ranks the stiffness first.
#[test]
fn morris_screening_ranks_the_stiffness_first() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("morris");
    ok(sensitivity(
        &out,
        &[
            "--method",
            "morris",
            "--samples",
            "4",
            "--metric",
            "nrmse_x",
        ],
    ));
    let m = read_sorted(&out.join("metrics"));
    assert_each_run_once(&m, 16, "4 trajectories of 4 runs");
    let x: Vec<Vec<f64>> = PARAMS.iter().map(|p| f64s(&m, &axis(p))).collect();
    for t in 0..4 {
        for s in 1..4 {
            let moved: Vec<usize> = (0..3)
                .filter(|&k| x[k][t * 4 + s] != x[k][t * 4 + s - 1])
                .collect();
            assert_eq!(moved.len(), 1, "trajectory {t} step {s} moves one input");
        }
    }
    let rows = indices(&out);
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0].1, STIFFNESS, "{rows:?}");
    assert!(
        rows[0].2[0].is_nan() && rows[0].2[6] > 10.0 * rows[1].2[6],
        "{rows:?}"
    );
}

fn refused(args: &[&str], campaign: &Path, says: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = Command::new(bin())
        .arg("sensitivity")
        .arg(campaign)
        .arg("--out")
        .arg(&out)
        .args(args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(says), "{args:?}: {err}");
    assert!(
        !out.join("metrics").exists(),
        "{args:?}: refused before any run"
    );
}

#[test]
fn bad_input_is_refused_before_any_run_with_exit_2() {
    let c = PathBuf::from(CAMPAIGN);
    refused(
        &["--samples", "1"],
        &c,
        "at least 2 rows; give --samples 2 or more",
    );
    refused(
        &["--method", "morris", "--samples", "0"],
        &c,
        "at least 2 trajectories",
    );
    refused(&["--method", "fast"], &c, "invalid value 'fast'");
    refused(
        &["--method", "morris", "--levels", "3"],
        &c,
        "even number of levels",
    );
    refused(&["--levels", "4"], &c, "--levels is for --method morris");
    refused(
        &["--metric", "nrmse_*", "--metric", "nrmse_z"],
        &c,
        "--metric 'nrmse_z' matches no metrics column; the columns are: lambda_t,",
    );
    let smoke = PathBuf::from("campaigns/smoke.toml");
    refused(
        &[],
        &smoke,
        "has no [montecarlo] parameters to rank; add a [montecarlo] block",
    );
    let tmp = tempfile::tempdir().unwrap();
    let grid = tmp.path().join("grid.toml");
    let text = std::fs::read_to_string(CAMPAIGN).unwrap();
    std::fs::write(
        &grid,
        format!("{text}\n[[axis]]\nparam = \"scaling.lambda_t\"\nvalues = [1.0, 0.1]\n"),
    )
    .unwrap();
    refused(&[], &grid, "has 2 grid points; a sensitivity study ranks");
}

/// `dfsim report` draws the indices when the folder has them, and only then.
#[test]
fn the_report_has_a_sensitivity_section_only_with_the_indices() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    ok(sensitivity(
        &out,
        &["--samples", "4", "--metric", "nrmse_x*"],
    ));
    let report = |dir: &Path| {
        let mut c = Command::new(bin());
        c.arg("report").arg(dir).arg("--quiet");
        ok(c);
        std::fs::read_to_string(dir.join("report.html")).unwrap()
    };
    let html = report(&out);
    assert!(html.contains("<h2 id=\"sensitivity\">"));
    assert_eq!(
        html.matches("indices of nrmse_x").count(),
        3,
        "nrmse_x, nrmse_x1, nrmse_x2"
    );
    std::fs::remove_file(out.join("sensitivity.parquet")).unwrap();
    assert!(!report(&out).contains("id=\"sensitivity\""));
}

#[test]
fn committed_schema_documents_match_the_layout() {
    use dfsim::sensitivity::study::{schema_json, schema_markdown};
    for (path, rendered) in [
        ("schemas/sensitivity.json", schema_json()),
        ("schemas/sensitivity.md", schema_markdown()),
    ] {
        if std::env::var_os("DFSIM_BLESS").is_some() {
            std::fs::write(path, &rendered).unwrap();
        }
        let committed = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            committed == rendered,
            "{path} is out of date; regenerate it with `DFSIM_BLESS=1 cargo test --test it sensitivity_cmd::`"
        );
    }
}

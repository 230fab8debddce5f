//! `dfsim tolerance`: found tolerances checked by direct runs, known answers from the
//! pendulum design (eqs. 49/50), thread independence, kill -9 and resume, and one test
//! per malformed input.

use crate::common::bin;
use dfsim::budget::journal::Journal;
use dfsim::budget::{self, Budget, Request, Row, Spread};
use dfsim::campaign::Campaign;
use dfsim::engine::batch::run_one;
use std::process::{Command, Stdio};

const FILE: &str = "campaigns/tolerances.toml";

/// The campaign with `--set` overrides, or `None` when they leave a parameter's range.
fn try_campaign(set: &[(&str, f64)]) -> Option<Campaign> {
    let text = std::fs::read_to_string(FILE).unwrap();
    let set: Vec<(String, String)> = set
        .iter()
        .map(|(p, v)| (p.to_string(), v.to_string()))
        .collect();
    Campaign::from_toml_with_overrides(&text, FILE, &set).ok()
}

fn campaign(set: &[(&str, f64)]) -> Campaign {
    try_campaign(set).unwrap()
}

fn solve(budgets: &[&str], params: &[&str], precision: f64) -> Vec<Row> {
    let c = campaign(&[]);
    let request = Request {
        budgets: budgets
            .iter()
            .map(|b| b.parse::<Budget>().unwrap())
            .collect(),
        params: params.iter().map(|p| p.to_string()).collect(),
        target_yield: None,
        spread: Spread::Uniform,
        precision,
        samples: 8,
    };
    let plan = budget::prepare(&c, request).unwrap();
    let nominal = plan.check_nominal().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let journal = Journal::open(dir.path(), &plan.header()).unwrap();
    budget::solve(&plan, &nominal, &journal, 2, &|_| {})
        .unwrap()
        .rows
}

/// Whether every `nrmse_x*` column of design `run` stays within `limit` with `path` at `v`,
/// by a direct run of the campaign with `--set path=v` (not through the solver); a value
/// the campaign refuses (a negative mass) does not hold.
fn holds(run: u64, path: &str, v: f64, limit: f64) -> bool {
    let Some(c) = try_campaign(&[(path, v)]) else {
        return false;
    };
    let r = run_one(&c, c.run(run));
    let m = &r.result.metrics;
    use dfsim::metrics::Channel;
    r.result.status == dfsim::sim::Status::Ok
        && [Channel::X, Channel::X1, Channel::X2]
            .iter()
            .all(|&ch| m[Channel::ALL.iter().position(|&c| c == ch).unwrap()].nrmse <= limit)
}

#[test]
fn a_found_tolerance_holds_at_0_9_of_it_and_fails_at_1_2() {
    let params = [
        "testbed.stiffness_error_ppm_1",
        "testbed.pendulum_mass_kg",
        "testbed.thrust_efficiency",
    ];
    let rows = solve(&["nrmse_x*<=1e-2"], &params, 1e-3);
    assert_eq!(rows.len(), 6);
    for (i, r) in rows.iter().enumerate() {
        let run = (i / params.len()) as u64;
        assert!(
            r.monotone && !r.one_sided && r.failed_at.is_finite(),
            "{r:?}"
        );
        for s in [1.0, -1.0] {
            let v = r.nominal + s * 0.9 * r.tolerance;
            assert!(
                holds(run, &r.parameter, v, 1e-2),
                "{} {} at {v}",
                r.design,
                r.parameter
            );
        }
        let fails = [1.0, -1.0]
            .iter()
            .any(|s| !holds(run, &r.parameter, r.nominal + s * 1.2 * r.tolerance, 1e-2));
        assert!(
            fails,
            "{} {} holds at 1.2 × {}",
            r.design, r.parameter, r.tolerance
        );
    }
}

#[test]
fn a_stiffness_margin_budget_gives_the_design_margin_of_eqs_49_50() {
    // k_margin_ppm_1 = margin + ε exactly, with the design margin J K'/(λ_t² m g e) of a
    // uniform bar hinged at its end (J = m L²/3): a budget k_margin_ppm_1 <= 1 holds up to
    // ε = 1 − margin (−ε only lowers it).
    let (m, l, e, g, k) = (0.5, 0.2, 0.1, 9.80665, -1.5e-4);
    let j = m * l * l / 3.0;
    let rows = solve(
        &["k_margin_ppm_1<=1"],
        &["testbed.stiffness_error_ppm_1"],
        1e-4,
    );
    for (r, lambda_t) in rows.iter().zip([1.0f64, 0.1]) {
        let margin_ppm = 1e6 * j * k / (lambda_t * lambda_t * m * g * e);
        let want = 1.0 - margin_ppm;
        assert!(
            r.tolerance <= want * (1.0 + 1e-9) && r.tolerance >= want * (1.0 - 1e-4),
            "{}: ±{} ppm, want {want}",
            r.design,
            r.tolerance
        );
        assert!(r.failed_at >= want && r.failed_at <= want * (1.0 + 1e-4) + 1e-9);
        assert_eq!(r.binding, "k_margin_ppm_1");
    }
}

#[test]
fn group_2_relaxes_the_stiffness_tolerance_by_one_over_lambda_t_squared() {
    // The similarity error depends on ε through ΔK/K = ε/margin, and the margin is
    // 1/λ_t² = 100 times larger for Group 2: the tolerances differ by that factor. Group 1's
    // is of the order of its own margin, 2.04 ppm.
    let rows = solve(
        &["nrmse_x*<=1e-2"],
        &["testbed.stiffness_error_ppm_1"],
        1e-3,
    );
    let (g1, g2) = (rows[0].tolerance, rows[1].tolerance);
    assert!((g2 / g1 / 100.0 - 1.0).abs() < 0.02, "{g1} ppm, {g2} ppm");
    assert!(g1 > 0.2 && g1 < 2.04, "{g1} ppm");
}

fn tolerance_cmd(out: &std::path::Path, threads: &str, extra: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.args([
        "tolerance",
        FILE,
        "--budget",
        "nrmse_x*<=1e-2",
        "--quiet",
        "--threads",
        threads,
    ]);
    for p in [
        "testbed.stiffness_error_ppm_1",
        "testbed.pendulum_mass_kg",
        "testbed.sensor_delay_s",
        "testbed.damping_n_s_per_m",
    ] {
        c.args(["--param", p]);
    }
    c.args(["--samples", "64", "--yield", "0.9", "--precision", "1e-3"])
        .args(extra)
        .arg("--out")
        .arg(out);
    c
}

fn table(dir: &std::path::Path) -> (String, String) {
    let read = |n: &str| std::fs::read_to_string(dir.join(n)).unwrap();
    (read("tolerances.csv"), read("tolerances.md"))
}

/// No probe key is journaled twice in `journal` (its header line aside).
fn assert_each_probe_once(journal: &std::path::Path, when: &str) {
    let lines: Vec<String> = std::fs::read_to_string(journal)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(",\"status\"").next().unwrap().to_string())
        .collect();
    let mut keys = lines.clone();
    keys.sort();
    keys.dedup();
    assert_eq!(keys.len(), lines.len(), "a probe journaled twice {when}");
}

#[test]
fn one_and_two_threads_and_a_kill_9_then_rerun_give_the_same_table() {
    let tmp = tempfile::tempdir().unwrap();
    let one = tmp.path().join("one");
    let t0 = std::time::Instant::now();
    assert!(tolerance_cmd(&one, "1", &[]).status().unwrap().success());
    let full = t0.elapsed();
    let two = tmp.path().join("two");
    assert!(tolerance_cmd(&two, "2", &[]).status().unwrap().success());
    assert_eq!(table(&one), table(&two));
    let csv = table(&one).0;
    assert!(
        csv.contains("testbed.sensor_delay_s,s,0,") && csv.contains(",true,"),
        "{csv}"
    );

    for (k, f) in [0.2, 0.5, 0.8].iter().enumerate() {
        let out = tmp.path().join(format!("killed-{k}"));
        let mut child = tolerance_cmd(&out, "2", &[])
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(full.mul_f64(*f));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let journal = out.join("probes.jsonl");
        // A torn last line, as a kill during a write leaves it.
        if journal.exists() {
            use std::io::Write;
            let mut j = std::fs::OpenOptions::new()
                .append(true)
                .open(&journal)
                .unwrap();
            j.write_all(b"{\"design\":0,\"set\":[[\"testbed.pen")
                .unwrap();
        }
        assert!(tolerance_cmd(&out, "2", &[]).status().unwrap().success());
        assert_eq!(table(&out), table(&one), "kill at {f}");
        assert_each_probe_once(&journal, &format!("after a kill at {f}"));
    }
}

/// A solve whose cancel flag is set stops before its next batch of probes with
/// `Interrupted`, keeping what it journaled; cleared, the same solve resumes from the journal
/// and ends on the table of a solve never stopped.
#[test]
fn a_cancelled_solve_stops_then_resumes_to_the_same_rows() {
    use std::sync::atomic::{AtomicBool, Ordering};
    let c = campaign(&[]);
    // `solve`'s request, whose rows are the uninterrupted answer.
    let request = Request {
        budgets: vec!["nrmse_x*<=1e-2".parse::<Budget>().unwrap()],
        params: vec!["testbed.stiffness_error_ppm_1".into()],
        target_yield: None,
        spread: Spread::Uniform,
        precision: 1e-2,
        samples: 8,
    };
    let whole = solve(
        &["nrmse_x*<=1e-2"],
        &["testbed.stiffness_error_ppm_1"],
        1e-2,
    );
    let flag = AtomicBool::new(false);
    let mut plan = budget::prepare(&c, request).unwrap();
    plan.cancel_on(&flag);
    let nominal = plan.check_nominal().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let journal = Journal::open(dir.path(), &plan.header()).unwrap();
    // Set after the first parameter's log line: the other design's search stops at its
    // next batch.
    let log = |_: String| flag.store(true, Ordering::Relaxed);
    let e = budget::solve(&plan, &nominal, &journal, 1, &log).unwrap_err();
    assert!(matches!(e, budget::BudgetError::Interrupted), "{e}");
    assert!(e.to_string().contains("run the same command again"), "{e}");
    let kept = journal.len();
    assert!(kept > 0, "the probes before the flag are journaled");
    drop(journal);
    flag.store(false, Ordering::Relaxed);
    let journal = Journal::open(dir.path(), &plan.header()).unwrap();
    assert_eq!(journal.len(), kept, "every journaled probe reads back");
    let rows = budget::solve(&plan, &nominal, &journal, 2, &|_| {})
        .unwrap()
        .rows;
    // As text: a row holds NaN where nothing failed, and NaN != NaN.
    assert_eq!(format!("{rows:?}"), format!("{whole:?}"));
}

/// Ctrl-C (SIGINT) during a solve: exit 130, every journal line whole, and the same
/// command then finishes on the table of a run never interrupted, no probe journaled twice.
#[test]
fn ctrl_c_keeps_the_probes_exits_130_and_the_rerun_gives_the_same_table() {
    let tmp = tempfile::tempdir().unwrap();
    let one = tmp.path().join("one");
    let t0 = std::time::Instant::now();
    assert!(tolerance_cmd(&one, "2", &[]).status().unwrap().success());
    let full = t0.elapsed();
    let out = tmp.path().join("interrupted");
    let mut child = tolerance_cmd(&out, "2", &[])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(full.mul_f64(0.5));
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let code = child.wait().unwrap().code();
    let journal = out.join("probes.jsonl");
    if code != Some(0) {
        assert_eq!(code, Some(130), "the exit status of an interrupted solve");
        let text = std::fs::read_to_string(&journal).unwrap();
        for line in text.lines() {
            serde_json::from_str::<serde_json::Value>(line).expect("a whole journal line");
        }
        assert!(
            !out.join("tolerances.csv").exists(),
            "no table from a partial solve"
        );
    }
    assert!(tolerance_cmd(&out, "2", &[]).status().unwrap().success());
    assert_eq!(table(&out), table(&one));
    assert_each_probe_once(&journal, "after Ctrl-C");
}

#[test]
fn the_parquet_table_has_one_row_per_design_and_parameter() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("t");
    let status = Command::new(bin())
        .args([
            "tolerance",
            FILE,
            "--budget",
            "nrmse_x*<=1e-2",
            "--param",
            "testbed.bar_length_m",
            "--quiet",
            "--samples",
            "16",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let file = std::fs::File::open(out.join("tolerances.parquet")).unwrap();
    let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
        .unwrap()
        .build()
        .unwrap();
    let batches: Vec<_> = reader.map(Result::unwrap).collect();
    let rows: usize = batches.iter().map(|b| b.num_rows()).sum();
    assert_eq!(rows, 2);
    let schema = batches[0].schema();
    let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
    let want = budget::table::layout();
    let want: Vec<&str> = want.columns().iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, want);
    assert!(!tmp.path().join(".staging").exists());
}

#[test]
fn the_schema_document_is_current() {
    // Regenerate with `DFSIM_BLESS=1 cargo test --test it budget::`, as for schemas::.
    let rendered = budget::table::schema_markdown();
    if std::env::var_os("DFSIM_BLESS").is_some() {
        std::fs::write("schemas/tolerances.md", &rendered).unwrap();
    }
    let committed = std::fs::read_to_string("schemas/tolerances.md").unwrap_or_default();
    assert!(
        committed == rendered,
        "schemas/tolerances.md is out of date; DFSIM_BLESS=1 regenerates it"
    );
}

/// Runs `dfsim tolerance` with `args`; asserts exit 2, no journal, and every `needle` in stderr.
fn refused(args: &[&str], needles: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("t");
    let o = Command::new(bin())
        .arg("tolerance")
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: '{n}' not in {err}");
    }
    assert!(
        !out.join("probes.jsonl").exists(),
        "{args:?} started a journal"
    );
}

#[test]
fn each_bad_input_is_refused_before_any_probe_with_exit_2() {
    let p = ["--param", "testbed.pendulum_mass_kg"];
    let b = ["--budget", "nrmse_x*<=1e-2"];
    let with = |extra: &[&'static str]| -> Vec<&'static str> { [&[FILE][..], extra].concat() };
    refused(
        &with(&[&p[..], &["--budget", "nrmse_x 1e-2"]].concat()),
        &["no '<='", "PATTERN<=VALUE"],
    );
    refused(
        &with(&[&p[..], &["--budget", "nrmse_q*<=1"]].concat()),
        &["matches no metric column", "nrmse_x1"],
    );
    refused(
        &with(&[&b[..], &["--param", "controller.kp_x"]].concat()),
        &[
            "not a quantity of the built testbed",
            "testbed.stiffness_error_ppm_1",
        ],
    );
    refused(
        &with(&[&b[..], &["--param", "testbed.pendulum_mas_kg"]].concat()),
        &["did you mean 'testbed.pendulum_mass_kg'"],
    );
    refused(
        &with(&[&b[..], &["--param", "model.period_s"]].concat()),
        &["no nominal value", "--set model.period_s=VALUE"],
    );
    refused(
        &with(&[&b[..], &p[..], &["--yield", "1"]].concat()),
        &["--yield 1 must lie strictly between 0 and 1"],
    );
    refused(
        &with(&[&b[..], &p[..], &["--yield", "0.999", "--samples", "64"]].concat()),
        &["pass --samples"],
    );
    refused(
        &with(&[&p[..], &["--budget", "nrmse_x*<=1e-4"]].concat()),
        &["already violated at nominal", "nrmse_x"],
    );
    refused(
        &with(&[&b[..], &["--param", "scaling.lambda_t"]].concat()),
        &["not a quantity"],
    );
    refused(
        &with(&b),
        &["give at least one --param", "testbed.pendulum_mass_kg"],
    );
    refused(&with(&p), &["give at least one --budget"]);
}

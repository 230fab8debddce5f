//! Slices, golden data and `compare` through the real binary, on the smoke campaign.

use assert_cmd::Command;
use dfsim::campaign::Campaign;
use dfsim::campaign::sample::sample;
use dfsim::dataset::TIMING_COLUMNS;
use dfsim::golden::MetricsTable;
use dfsim::golden::table::Column;
use std::path::{Path, PathBuf};

fn dfsim() -> Command {
    Command::cargo_bin("dfsim").unwrap()
}

fn smoke() -> Campaign {
    let text = std::fs::read_to_string("campaigns/smoke.toml").unwrap();
    Campaign::from_toml(&text, "campaigns/smoke.toml").unwrap()
}

fn run(dir: &Path, extra: &[&str]) {
    dfsim()
        .args(["run", "campaigns/smoke.toml", "--quiet", "--out"])
        .arg(dir)
        .args(extra)
        .assert()
        .success();
}

fn record(dir: &Path) {
    dfsim()
        .args([
            "golden",
            "campaigns/smoke.toml",
            "--sample",
            "6",
            "--quiet",
            "--threads",
            "2",
            "--out",
        ])
        .arg(dir)
        .assert()
        .success();
}

fn table(dir: &Path) -> MetricsTable {
    MetricsTable::read(&dir.join("metrics")).unwrap()
}

fn ids(t: &MetricsTable) -> Vec<u64> {
    t.unique_run_ids(Path::new("t")).unwrap()
}

/// `compare RESULTS GOLDEN ARGS...`: (exit code, stdout, stderr).
fn compare(results: &Path, golden: &Path, args: &[&str]) -> (i32, String, String) {
    let out = dfsim()
        .arg("compare")
        .arg(results)
        .arg(golden)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// Writes `t` as the metrics dataset of a new folder `dir`.
fn write(t: &MetricsTable, dir: &Path) -> PathBuf {
    t.write(&dir.join("metrics"), 0).unwrap();
    dir.to_path_buf()
}

fn f64_column<'a>(t: &'a mut MetricsTable, name: &str) -> &'a mut Vec<Option<f64>> {
    let i = t.position(name).unwrap();
    match &mut t.columns[i] {
        Column::F64(v) => v,
        _ => panic!("{name} is not F64"),
    }
}

/// Every column but the timing ones, F64 as bits.
fn row_bits(t: &MetricsTable, row: usize) -> Vec<(String, String)> {
    t.names
        .iter()
        .zip(&t.columns)
        .filter(|(n, _)| !TIMING_COLUMNS.contains(&n.as_str()))
        .map(|(n, c)| {
            let v = match c {
                Column::F64(v) => format!("{:?}", v[row].map(f64::to_bits)),
                Column::U64(v) => format!("{:?}", v[row]),
                Column::Str { values, .. } => format!("{:?}", values[row]),
                Column::Bool(v) => format!("{:?}", v[row]),
            };
            (n.clone(), v)
        })
        .collect()
}

#[test]
fn a_sampled_row_equals_the_full_runs_row_bit_for_bit_for_any_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    run(&full, &["--threads", "2"]);
    let full = table(&full);
    let expected = sample(&smoke(), 6);
    assert_eq!(expected.len(), 6);
    for threads in ["1", "2"] {
        let dir = tmp.path().join(format!("sample-{threads}"));
        run(&dir, &["--sample", "6", "--threads", threads]);
        let s = table(&dir);
        assert_eq!(ids(&s), expected, "threads {threads}");
        let full_ids = ids(&full);
        for (row, id) in ids(&s).iter().enumerate() {
            let full_row = full_ids.iter().position(|f| f == id).unwrap();
            assert_eq!(row_bits(&s, row), row_bits(&full, full_row), "run {id}");
        }
    }
    // A percentage is rounded up: 25% of 18 is 5 runs.
    let dir = tmp.path().join("pct");
    run(&dir, &["--sample", "25%", "--threads", "1"]);
    assert_eq!(ids(&table(&dir)), sample(&smoke(), 5));
}

#[test]
fn golden_data_record_the_sample_and_its_provenance() {
    let tmp = tempfile::tempdir().unwrap();
    let g = tmp.path().join("g");
    record(&g);
    let mut entries: Vec<String> = std::fs::read_dir(&g)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    entries.sort();
    assert_eq!(entries, ["golden.json", "metrics"]);
    let m = dfsim::golden::GoldenManifest::read(&g).unwrap().unwrap();
    assert_eq!(m.campaign_hash, smoke().source_hash);
    assert_eq!(m.dfsim_version, env!("CARGO_PKG_VERSION"));
    assert_eq!(m.run_ids, sample(&smoke(), 6));
    assert_eq!(ids(&table(&g)), m.run_ids);
    // Recording twice into one folder is refused.
    dfsim()
        .args(["golden", "campaigns/smoke.toml", "--sample", "6", "--out"])
        .arg(&g)
        .assert()
        .code(2);
}

#[test]
fn compare_passes_identical_data_a_fresh_slice_and_the_full_campaign() {
    let tmp = tempfile::tempdir().unwrap();
    let g = tmp.path().join("g");
    record(&g);
    let (code, out, _) = compare(&g, &g, &[]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("PASS"), "{out}");

    let full = tmp.path().join("full");
    run(&full, &["--threads", "1"]);
    let (code, out, _) = compare(&full, &g, &[]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("extra run_ids, not in the golden data (12)"),
        "{out}"
    );

    // The committed golden data, as CI checks them.
    let slice = tmp.path().join("slice");
    run(&slice, &["--sample", "6", "--threads", "2"]);
    let (code, out, _) = compare(&slice, Path::new("golden/smoke"), &[]);
    assert_eq!(code, 0, "{out}");
}

#[test]
fn compare_catches_a_perturbed_metric_and_only_that_one() {
    let tmp = tempfile::tempdir().unwrap();
    let g = tmp.path().join("g");
    record(&g);
    let mut t = table(&g);
    let v = f64_column(&mut t, "nrmse_x");
    let golden = v[2].unwrap();
    v[2] = Some(golden * (1.0 + 1e-6) + 1e-9);
    let bad = write(&t, &tmp.path().join("bad"));
    let run_id = ids(&t)[2];

    let (code, out, _) = compare(&bad, &g, &[]);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("worst offenders (1 of 1)"), "{out}");
    let row = out.lines().find(|l| l.contains("nrmse_x")).unwrap();
    assert!(row.trim_start().starts_with(&run_id.to_string()), "{row}");
    assert!(row.contains(&format!("{golden:e}")), "{row}");
    assert!(
        out.contains("FAIL: 1 values out of tolerance in 1 columns (nrmse_x)"),
        "{out}"
    );

    let (code, xml, _) = compare(&bad, &g, &["--format", "junit"]);
    assert_eq!(code, 1);
    assert_eq!(xml.matches("<failure").count(), 1, "{xml}");
    let case = xml.find("name=\"nrmse_x\"").unwrap();
    assert!(
        xml[case..]
            .trim_start_matches(|c| c != '<')
            .starts_with("<failure"),
        "{xml}"
    );
    assert!(
        xml.contains(
            "<skipped message=\"ignored by rule &apos;wall_time_s: ignore&apos; (default)\"/>"
        ),
        "{xml}"
    );

    // A looser rule on the command line wins over the default, and --out keeps stdout free.
    let report = tmp.path().join("report.xml");
    let (code, out, err) = compare(
        &bad,
        &g,
        &[
            "--tolerance",
            "nrmse_x: rel 1e-3, abs 1e-6",
            "--format",
            "junit",
            "--out",
            report.to_str().unwrap(),
        ],
    );
    assert_eq!((code, out.as_str()), (0, ""), "{err}");
    assert!(err.contains("PASS"), "{err}");
    assert!(
        std::fs::read_to_string(&report)
            .unwrap()
            .contains("failures=\"0\"")
    );
}

#[test]
fn compare_catches_a_missing_run_and_a_status_change() {
    let tmp = tempfile::tempdir().unwrap();
    let g = tmp.path().join("g");
    record(&g);
    let t = table(&g);
    let all = ids(&t);
    let mut t = t.select(&[0, 1, 2, 3, 4]);
    let i = t.position("status").unwrap();
    if let Column::Str { values, .. } = &mut t.columns[i] {
        values[1] = Some("diverged".into());
    }
    let bad = write(&t, &tmp.path().join("bad"));
    let (code, out, _) = compare(&bad, &g, &[]);
    assert_eq!(code, 1, "{out}");
    assert!(
        out.contains(&format!("missing run_ids (1): {}", all[5])),
        "{out}"
    );
    assert!(out.contains(&format!("run_id {} (", all[1])), "{out}");
    assert!(out.contains("ok -> diverged"), "{out}");
    assert!(!out.contains("worst offenders"), "{out}");
    assert!(
        out.contains("FAIL: 1 missing runs; 1 status changes"),
        "{out}"
    );
}

#[test]
fn unusable_input_exits_2_and_tolerance_errors_point_at_file_line_col() {
    let tmp = tempfile::tempdir().unwrap();
    let g = tmp.path().join("g");
    record(&g);
    let (code, _, err) = compare(tmp.path().join("nothing").as_path(), &g, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("holds no part"), "{err}");

    let (code, _, err) = compare(
        &g,
        &g,
        &[
            "--tolerance",
            "nrmse_x: rel 1e-6",
            "--tolerance",
            "peak_*: rel",
        ],
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("--tolerance:2:12: 'rel' needs a number"),
        "{err}"
    );

    let file = tmp.path().join("tol.toml");
    std::fs::write(
        &file,
        "[compare]\ntolerances = [\n  \"nrmse_*: abs 1e-12\",\n  \"peak_*: rel 1e-9 abs 2\",\n]\n",
    )
    .unwrap();
    let (code, _, err) = compare(&g, &g, &["--tolerances", file.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains(&format!("{}:4:21: unexpected 'abs'", file.display())),
        "{err}"
    );

    std::fs::write(&file, "[compare]\ntolerances = \"nrmse_*: abs 1\"\n").unwrap();
    let (code, _, err) = compare(&g, &g, &["--tolerances", file.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains(&format!("{}:2:14:", file.display())), "{err}");
}

/// A sample split over shards is the same sample: each shard runs the sampled run_ids of
/// its own partition, and the union equals the single-process sample row for row.
#[test]
fn a_sample_split_over_shards_equals_the_unsharded_sample() {
    let tmp = tempfile::tempdir().unwrap();
    let single = tmp.path().join("single");
    run(&single, &["--sample", "6", "--threads", "1"]);
    let sharded = tmp.path().join("sharded");
    for i in 0..3 {
        run(&sharded, &["--sample", "6", "--shard", &format!("{i}/3")]);
    }
    let (a, b) = (table(&single), table(&sharded));
    let (ia, ib) = (ids(&a), ids(&b));
    let mut sorted = ib.clone();
    sorted.sort_unstable();
    assert_eq!(ia, sorted, "the same run_ids, each once");
    for (row, id) in ia.iter().enumerate() {
        let other = ib.iter().position(|x| x == id).unwrap();
        assert_eq!(row_bits(&a, row), row_bits(&b, other), "run {id}");
    }
}

#[test]
fn a_bad_set_override_on_run_exits_2_and_names_it() {
    let tmp = tempfile::tempdir().unwrap();
    dfsim()
        .args([
            "run",
            "campaigns/smoke.toml",
            "--quiet",
            "--set",
            "controller.kp_q=1",
            "--out",
        ])
        .arg(tmp.path().join("x"))
        .assert()
        .code(2)
        .stderr(predicates::str::contains(
            "--set controller.kp_q=1: unknown path",
        ));
}

/// Sampling a Monte Carlo campaign stratifies over its grid axes and the sample index,
/// without expanding it: every value of every grid axis appears once N reaches the
/// longest axis, and the ids are distinct and sorted.
#[test]
fn a_monte_carlo_campaign_samples_without_expansion_and_covers_its_axes() {
    let text = std::fs::read_to_string("campaigns/overnight.toml").unwrap();
    let c = Campaign::from_toml(&text, "campaigns/overnight.toml").unwrap();
    assert_eq!(c.len(), 100_000);
    let ids = sample(&c, 200);
    assert_eq!(ids.len(), 200);
    assert!(ids.windows(2).all(|w| w[0] < w[1]) && *ids.last().unwrap() < c.len());
    for (pos, axis) in c.axes().iter().enumerate().filter(|(_, a)| !a.is_drawn()) {
        let seen: std::collections::HashSet<String> = ids
            .iter()
            .map(|&id| c.run(id).values[pos].to_string())
            .collect();
        assert_eq!(seen.len() as u64, axis.values.len(), "axis {}", axis.param);
    }
}

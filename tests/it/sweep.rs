//! `--sweep PATH=SPEC` on `run` and `plan`, through the real binary: smoke.toml's axes are
//! scaling.lambda_t (3 values), scaling.lambda_m (2) and controller.gain_scale (3).

use crate::common::*;
use std::path::Path;
use std::process::{Command, Output};

fn dfsim(args: &[&str], paths: &[&Path]) -> Output {
    let mut c = Command::new(bin());
    c.args(args).args(paths);
    c.output().unwrap()
}

fn plan_json(c: &Path, sweeps: &[&str]) -> serde_json::Value {
    let mut args = vec!["plan", "--format", "json"];
    for s in sweeps {
        args.extend(["--sweep", s]);
    }
    let o = dfsim(&args, &[c]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// A sweep over an axis of the file replaces it in place; one over another parameter adds
/// an axis last: the run counts are the products of the axis lengths.
#[test]
fn a_sweep_replaces_or_adds_an_axis() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign(tmp.path(), "c.toml", 5.0, "");
    let p = plan_json(&c, &["scaling.lambda_t=0.5,1"]);
    assert_eq!(p["runs"], 2 * 2 * 3);
    assert_eq!(p["axes"][0]["param"], "scaling.lambda_t");
    assert_eq!(p["axes"][0]["values"], 2);
    let p = plan_json(&c, &["disturbance.force_x_n=linspace(1e-4,2e-4,4)"]);
    assert_eq!(p["runs"], 18 * 4);
    assert_eq!(p["axes"][3]["param"], "disturbance.force_x_n");
    let p = plan_json(
        &c,
        &["scaling.lambda_m=logspace(0.1,10,3)", "scaling.lambda_t=1"],
    );
    assert_eq!(p["runs"], 3 * 3);
    let plain = plan_json(&c, &[]);
    assert_ne!(
        p["campaign_hash"], plain["campaign_hash"],
        "sweeps are part of the hash"
    );
}

/// Bad sweeps exit 2 and say how to fix them.
#[test]
fn bad_sweeps_exit_2_with_the_fix() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign(tmp.path(), "c.toml", 5.0, "");
    for (sweep, says) in [
        ("scaling.lambda_tt=1,2", "did you mean 'scaling.lambda_t'"),
        ("scaling.lambda_t=linspace(1,2)", "linspace(START,STOP,NUM)"),
        ("scaling.lambda_t=1,,2", "an empty value"),
        ("scaling.lambda_t=1,fast", "takes numbers"),
        ("scaling.lambda_t=logspace(-1,1,3)", "logspace"),
    ] {
        let o = dfsim(&["plan", "--sweep", sweep], &[&c]);
        assert_eq!(o.status.code(), Some(2), "{sweep}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(says), "{sweep}: {e}");
    }
}

/// A swept run gives the rows of the same axis written in the file; the manifest records
/// the sweep, and a resume without the file repeats it.
#[test]
fn a_swept_run_equals_the_axis_written_in_the_file_and_resumes_from_its_record() {
    let tmp = tempfile::tempdir().unwrap();
    let swept = campaign(tmp.path(), "c.toml", 5.0, "");
    let axis = "[[axis]]\nparam = \"disturbance.force_x_n\"\nvalues = [1.0e-4, 3.0e-4]";
    let written = campaign(tmp.path(), "w.toml", 5.0, axis);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let sweep = ["--sweep", "disturbance.force_x_n=1e-4,3e-4"];
    let o = dfsim(
        &[&["run", "--quiet", "--sample", "10"][..], &sweep].concat(),
        &[&swept, Path::new("--out"), &a],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(
        m["sweeps"],
        serde_json::json!(["disturbance.force_x_n=1e-4,3e-4"])
    );
    let o = dfsim(&["run", "--quiet", "--resume", "--out"], &[&a]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = dfsim(&["run", "--quiet", "--out"], &[&b, &written]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (x, y) = (
        read_sorted(&a.join("metrics")),
        read_sorted(&b.join("metrics")),
    );
    assert_eq!(x.num_rows(), 36);
    for (f, (p, q)) in x
        .schema()
        .fields()
        .iter()
        .zip(x.columns().iter().zip(y.columns()))
    {
        if f.name() != "wall_time_s" {
            assert_eq!(p.to_data(), q.to_data(), "column {}", f.name());
        }
    }
    // Without the sweep the file is another campaign.
    let o = dfsim(&["run", "--quiet", "--resume", "--out"], &[&a, &swept]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--sweep disturbance.force_x_n=1e-4,3e-4"));
}

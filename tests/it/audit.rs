//! The similarity audit, the scale-factor table and the facility check, through the binary.

use assert_cmd::Command;
use dfsim::audit::{audit, pi_max_rel_error};
use dfsim::campaign::Campaign;
use dfsim::engine::CampaignSetup;
use serde_json::Value;

fn dfsim() -> Command {
    Command::cargo_bin("dfsim").unwrap()
}

/// Runs `dfsim ARGS`, checks the exit status, returns stdout.
fn run(args: &[&str], status: i32) -> String {
    let out = dfsim().args(args).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(status),
        "dfsim {args:?}\nstdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn audit_json(file: &str, status: i32) -> Value {
    serde_json::from_str(&run(&["audit", file, "--format", "json"], status)).unwrap()
}

fn close(a: &Value, b: f64) -> bool {
    (a.as_f64().unwrap() - b).abs() <= 1e-12 * b.abs()
}

fn finding<'a>(report: &'a Value, parameter: &str) -> &'a Value {
    report["findings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["parameter"] == parameter)
        .unwrap_or_else(|| panic!("no finding for {parameter}: {report:#}"))
}

fn load(file: &str) -> Campaign {
    Campaign::from_toml(&std::fs::read_to_string(file).unwrap(), file).unwrap()
}

#[test]
fn audit_is_silent_on_the_example_campaigns() {
    for file in ["campaigns/paper.toml", "campaigns/smoke.toml"] {
        let text = run(&["audit", file], 0);
        assert!(text.contains("consistent"), "{text}");
        let json = audit_json(file, 0);
        assert_eq!(json["findings"].as_array().unwrap().len(), 0, "{json:#}");
        assert_eq!(json["skipped"].as_array().unwrap().len(), 0, "{json:#}");
    }
}

/// `[model] kp_x = 50` where eq. (56) wants 170·λ_M·λ_t⁻²: 34 at λ_t = 1, 3400 at 0.1.
#[test]
fn audit_flags_model_gains_given_directly() {
    let file = "tests/data/distorted_gains.toml";
    let json = audit_json(file, 1);
    assert_eq!(json["findings"].as_array().unwrap().len(), 1, "{json:#}");
    let f = finding(&json, "model.kp_x");
    assert_eq!(f["variable"], "gain_p_x_n_per_m");
    assert_eq!(f["breaks"], "π_Kpx = M'^-1·t'^2·K'_px");
    assert_eq!(f["cause"], "[model] kp_x");
    assert!(close(&f["expected"], 34.0) && close(&f["actual"], 50.0));
    assert!(close(&f["ratio"], 50.0 / 34.0));
    assert!(close(&f["ratio_range"][0], 50.0 / 3400.0));
    assert_eq!(f["runs"], 2);
    assert_eq!(f["first_runs"][1]["run_id"], 1);

    let text = run(&["audit", file], 1);
    let row = text
        .lines()
        .find(|l| l.starts_with("model.kp_x"))
        .unwrap_or_else(|| panic!("{text}"));
    for cell in [
        "gain_p_x_n_per_m",
        " 34 ",
        " 50 ",
        "1.47059",
        "π_Kpx = M'^-1·t'^2·K'_px",
    ] {
        assert!(row.contains(cell), "{cell:?} missing from {row}");
    }
}

#[test]
fn audit_flags_unscaled_gains() {
    let json = audit_json("tests/data/unscaled_gains.toml", 1);
    let findings = json["findings"].as_array().unwrap();
    assert_eq!(findings.len(), 9, "all nine gains: {json:#}");
    let kp = finding(&json, "model.kp_x");
    assert!(close(&kp["expected"], 34.0) && close(&kp["actual"], 170.0));
    assert!(close(&kp["ratio"], 5.0)); // 1/(λ_M λ_t⁻²)
    let kd_phi = finding(&json, "model.kd_phi");
    assert!(close(&kd_phi["expected"], 7.5) && close(&kd_phi["ratio"], 80.0)); // 1/(λ_M λ_x²)
    assert_eq!(kd_phi["breaks"], "π_Kdφ = M'^-1·x'^-2·t'·K'_dφ");
    assert!(
        findings
            .iter()
            .all(|f| f["cause"] == "[model] unscaled_gains = true")
    );
}

#[test]
fn audit_flags_a_model_period_axis_only_where_it_departs() {
    let json = audit_json("tests/data/period_axis.toml", 1);
    assert_eq!(json["findings"].as_array().unwrap().len(), 1, "{json:#}");
    let f = finding(&json, "model.period_s");
    assert_eq!(f["variable"], "control_period_s");
    assert_eq!(f["cause"], "axis model.period_s");
    assert!(close(&f["expected"], 0.1) && close(&f["actual"], 0.2) && close(&f["ratio"], 2.0));
    // 0.1 s at λ_t = 1 follows the law: only the second axis value is flagged.
    assert_eq!(f["runs"], 1);
    assert_eq!(f["first_runs"][0]["run_id"], 1);
}

#[test]
fn audit_flags_lambda_x1_apart_from_lambda_x() {
    let json = audit_json("tests/data/split_lengths.toml", 1);
    let f = finding(&json, "scaling.lambda_x1");
    assert_eq!(f["kind"], "constraint");
    assert_eq!(f["variable"], "λ_x1 = λ_x");
    assert!(close(&f["expected"], 0.25) && close(&f["actual"], 0.5));
    assert!(f["breaks"].as_str().unwrap().contains("eq. (7)"), "{f:#}");
}

#[test]
fn unusable_input_exits_2() {
    run(&["audit", "tests/data/no_such_campaign.toml"], 2);
    run(&["audit", "campaigns/paper.toml", "--format", "csv"], 2);
    run(
        &[
            "scaling",
            "--lambda-m",
            "0",
            "--lambda-x",
            "1",
            "--lambda-x1",
            "1",
            "--lambda-t",
            "1",
        ],
        2,
    );
}

#[test]
fn pi_max_rel_error_is_the_worst_departure_of_a_run() {
    for (file, run_id, expect) in [
        ("campaigns/paper.toml", 1, 0.0),
        ("tests/data/distorted_gains.toml", 0, 50.0 / 34.0 - 1.0),
        ("tests/data/distorted_gains.toml", 1, 1.0 - 50.0 / 3400.0),
        ("tests/data/unscaled_gains.toml", 0, 79.0),
        ("tests/data/split_lengths.toml", 0, 1.0),
    ] {
        let c = load(file);
        let s = c.setup(&c.run(run_id)).unwrap();
        let e = pi_max_rel_error(&s.prototype.scenario, &s.model.scenario, &s.factors);
        assert!(
            (e - expect).abs() <= 1e-12 * expect.max(1.0),
            "{file} run {run_id}: {e}"
        );
    }
    let report = audit(&load("campaigns/paper.toml"));
    assert!(report.is_consistent(), "{}", report.to_text());
}

/// Tables 3–5 from `dfsim scaling --format json`, Groups 1 and 2.
#[test]
fn scaling_reproduces_tables_3_to_5() {
    let groups = [
        (
            "1",
            [
                1.0, 0.05, 0.05, 0.0125, 0.2, 0.2, 0.2, 0.0125, 0.0125, 0.0125,
            ],
        ),
        (
            "0.1",
            [100.0, 5.0, 5.0, 1.25, 20.0, 200.0, 2.0, 1.25, 12.5, 0.125],
        ),
    ];
    let ids = [
        "stiffness_tm1_per_s2",
        "force_sc_x_n",
        "disturbance_force_x_n",
        "torque_sc_z_nm",
        "gain_p_x_n_per_m",
        "gain_i_x_n_per_m_s",
        "gain_d_x_n_s_per_m",
        "gain_p_phi_nm_per_rad",
        "gain_i_phi_nm_per_rad_s",
        "gain_d_phi_nm_s_per_rad",
    ];
    for (lambda_t, expect) in groups {
        let out = run(
            &[
                "scaling",
                "--lambda-m",
                "0.2",
                "--lambda-x",
                "0.25",
                "--lambda-x1",
                "0.25",
                "--lambda-t",
                lambda_t,
                "--format",
                "json",
            ],
            0,
        );
        let json: Value = serde_json::from_str(&out).unwrap();
        let rows = json["rows"].as_array().unwrap();
        let value = |id: &str| &rows.iter().find(|r| r["id"] == id).unwrap()["value"];
        // Table 3: I_z = 640·λ_M λ_x² = 8 kg·m², M = 100 kg, m̃_i = 0.29 kg.
        assert!(close(value("inertia_sc_z_kg_m2"), 0.0125));
        assert!(close(value("mass_sc_kg"), 0.2));
        for (id, e) in ids.iter().zip(expect) {
            assert!(
                close(value(id), e),
                "{id} at λ_t = {lambda_t}: {}",
                value(id)
            );
        }
        assert_eq!(json["constraints"][0]["holds"], true);
    }
    let csv = run(
        &[
            "scaling",
            "--lambda-m",
            "0.2",
            "--lambda-x",
            "0.25",
            "--lambda-x1",
            "0.25",
            "--lambda-t",
            "1",
            "--format",
            "csv",
        ],
        0,
    );
    assert!(csv.starts_with("id,variable,factor,dimension,unit,law,value,"));
}

#[test]
fn design_checks_a_campaign_against_the_facility() {
    let out = run(
        &[
            "design",
            "tests/data/facility.toml",
            "--campaign",
            "campaigns/paper.toml",
        ],
        0,
    );
    assert!(out.contains("every factor set is admissible"), "{out}");
    // The smoke grid's λ_M = 1 exceeds the bearings' 150/500 and needs λ_t ≥ 0.158 > 0.1.
    let json: Value = serde_json::from_str(&run(
        &[
            "design",
            "tests/data/facility.toml",
            "--campaign",
            "campaigns/smoke.toml",
            "--format",
            "json",
        ],
        1,
    ))
    .unwrap();
    let v = json["violations"].as_array().unwrap();
    let by = |eq: &str| v.iter().find(|x| x["worst"]["equation"] == eq).unwrap();
    assert!(close(&by("eq. (42)")["worst"]["bound"], 0.3));
    assert!(close(
        &by("eq. (47)")["worst"]["bound"],
        (0.25f64 * 0.1).sqrt()
    ));
    assert!(close(&json["admissible"]["lambda_x"]["max"], 0.25));
}

/// The smoke campaign with its axes replaced by `axes`.
fn smoke_with(axes: &str) -> Campaign {
    let text = std::fs::read_to_string("campaigns/smoke.toml").unwrap();
    let head = &text[..text.find("[[axis]]").unwrap()];
    Campaign::from_toml(&format!("{head}{axes}"), "c.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// The finding on λ_x1 = λ_x of a report.
fn lambda_x1_finding(r: &dfsim::audit::AuditReport) -> &dfsim::audit::Finding {
    r.findings
        .iter()
        .find(|f| f.parameter == "scaling.lambda_x1")
        .expect("the constraint finding")
}

/// A zip moves its axes together: each point is probed once (1 + 2 probes for 3 points),
/// no run is listed twice, and no label claims the other axes stay at their first values.
/// λ_x1 = 0.5 and 1.0 against λ_x = 0.25 break eq. (7)'s λ_x1 = λ_x at points 1 and 2.
#[test]
fn a_zip_grid_is_probed_once_per_point() {
    let c = smoke_with(
        "[[grid]]\nmode = \"zip\"\n\
         [[grid.axis]]\nparam = \"scaling.lambda_x1\"\nvalues = [0.25, 0.5, 1.0]\n\
         [[grid.axis]]\nparam = \"controller.gain_scale\"\nvalues = [0.8, 1.0, 1.25]\n",
    );
    let r = audit(&c);
    assert_eq!(r.probed, 3);
    let f = lambda_x1_finding(&r);
    assert_eq!(f.runs, 2);
    let ids: Vec<u64> = f.first_runs.iter().map(|r| r.run_id).collect();
    assert_eq!(ids, [1, 2]);
    for run in &f.first_runs {
        assert!(
            run.at.contains("zip point") && !run.at.contains("other axes"),
            "{}",
            run.at
        );
    }
    assert_eq!(
        f.first_runs[1].at,
        "scaling.lambda_x1 = 1, controller.gain_scale = 1.25 (zip point 2)"
    );
}

/// A long axis is probed at MAX_PROBED_VALUES values, both ends included: a 5000-value
/// λ_x1 linspace from 0.25 (= λ_x) up gives run 0 plus 999 probes, every one but run 0
/// breaking λ_x1 = λ_x, the last at run 4999.
#[test]
fn a_long_axis_is_probed_at_a_bounded_number_of_values() {
    let c = smoke_with(
        "[[axis]]\nparam = \"scaling.lambda_x1\"\n\
         linspace = { start = 0.25, stop = 1.0, num = 5000 }\n",
    );
    let r = audit(&c);
    assert_eq!(r.probed as u64, dfsim::audit::MAX_PROBED_VALUES);
    let f = lambda_x1_finding(&r);
    assert_eq!(f.runs, 999);
    assert_eq!(
        f.ratio_range.unwrap()[1],
        4.0,
        "the last value, 1.0, over λ_x = 0.25"
    );
}

//! The physical testbed in the paired loop: it converges to the ideal model as m/M → 0,
//! and its design conditions are reported per run.

use dfsim::campaign::{Campaign, Value};
use dfsim::engine::batch::run_one;
use dfsim::sim::Status;

fn testbed() -> Campaign {
    Campaign::from_toml(
        include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/campaigns/testbed.toml"
        )),
        "campaigns/testbed.toml",
    )
    .unwrap()
}

fn worst(r: &dfsim::sim::PairResult) -> f64 {
    r.metrics[..5].iter().map(|m| m.nrmse).fold(0.0, f64::max)
}

/// Finds the run with the given axis values (in axis order).
fn run_with(c: &Campaign, values: &[Value]) -> dfsim::engine::batch::RunRecord {
    let id = (0..c.len())
        .find(|&id| c.run(id).values == values)
        .expect("grid point exists");
    run_one(c, c.run(id))
}

#[test]
fn physical_model_converges_to_the_ideal_one_linearly_in_the_mass_ratio() {
    let c = testbed();
    let w = |fidelity: &str, mass: f64| {
        let r = run_with(
            &c,
            &[
                Value::Num(1.0),
                Value::Word(fidelity.into()),
                Value::Num(0.0),
                Value::Num(0.0),
                Value::Num(mass),
            ],
        );
        assert_eq!(r.result.status, Status::Ok);
        let t = r.testbed.expect("testbed design reported");
        // Eqs. (49)/(50) hold to rounding: the design solver is exact.
        assert!(
            t.reports.iter().all(|d| d.max_residual() < 1e-9),
            "{:?}",
            t.reports
        );
        worst(&r.result)
    };
    // The ideal model is an exact scale model whatever pendulum the design would use.
    assert!(w("ideal", 0.5) <= 1e-9);
    // The physical model departs from it by a first-order effect of m/M (the pendulums'
    // inertia loads the platform, eq. 26): ten times the mass, ten times the error.
    let (small, large) = (w("physical", 0.05), w("physical", 0.5));
    assert!(small > 0.0 && small < 1e-3, "{small:e}");
    let ratio = large / small;
    assert!((ratio - 10.0).abs() < 1.0, "ratio {ratio}");
}

#[test]
fn shaft_stiffness_errors_matter_less_at_smaller_lambda_t() {
    let c = testbed();
    let w = |lambda_t: f64, ppm: f64| {
        let r = run_with(
            &c,
            &[
                Value::Num(lambda_t),
                Value::Word("physical".into()),
                Value::Num(ppm),
                Value::Num(0.0),
                Value::Num(0.05),
            ],
        );
        (
            worst(&r.result),
            r.testbed.unwrap().reports[0].stiffness_margin_ppm,
        )
    };
    // The design margin k/(m g e) − 1 is J K'/(λ_t² m g e): −2.04 ppm for Group 1 and
    // 100 times that for Group 2, so a fixed ppm error in k is 100 times smaller a relative
    // error in K for Group 2.
    let (g1, m1) = w(1.0, 10.0);
    let (g2, m2) = w(0.1, 10.0);
    assert!((m1 - (-2.039432 + 10.0)).abs() < 1e-3, "{m1}");
    assert!((m2 - (-203.943243 + 10.0)).abs() < 1e-3, "{m2}");
    assert!(g1 > 10.0 * g2, "Group 1 {g1:e} vs Group 2 {g2:e}");
}

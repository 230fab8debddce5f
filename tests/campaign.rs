//! Campaign files: every shipped file plans, and every way a file can be malformed gives
//! its own `file:line:col` and a message that says how to fix it.

use dfsim::campaign::{Campaign, ConfigError, Value};

const PAPER: &str = include_str!("../campaigns/paper.toml");

fn err(text: &str) -> ConfigError {
    Campaign::from_toml(text, "c.toml").expect_err("the campaign must be refused")
}

/// 1-based (line, col) of the first occurrence of `needle` in `text`.
fn pos(text: &str, needle: &str) -> (usize, usize) {
    let off = text
        .find(needle)
        .unwrap_or_else(|| panic!("'{needle}' not in text"));
    let line = text[..off].matches('\n').count() + 1;
    let col = off - text[..off].rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, col)
}

fn assert_at(e: &ConfigError, text: &str, needle: &str, message: &str) {
    assert_eq!((e.line, e.col), pos(text, needle), "{e}");
    assert!(
        e.message.contains(message),
        "message '{}' lacks '{message}'",
        e.message
    );
    assert!(
        e.to_string()
            .starts_with(&format!("c.toml:{}:{}: ", e.line, e.col))
    );
}

#[test]
fn every_shipped_campaign_parses_validates_and_plans() {
    for entry in std::fs::read_dir("campaigns").unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            let c = Campaign::from_toml(&text, &path.display().to_string())
                .unwrap_or_else(|e| panic!("{e}"));
            let expected: u64 = c.axes().iter().map(|a| a.values.len() as u64).product();
            assert_eq!(c.len(), expected, "{}", path.display());
            for id in 0..c.len() {
                assert!(c.setup(&c.run(id)).is_ok(), "{} run {id}", path.display());
            }
        }
    }
}

#[test]
fn unknown_key() {
    let t = PAPER.replace("mass_kg = 500.0", "mass_kg = 500.0\nmas_kg = 1.0");
    assert_at(&err(&t), &t, "mas_kg = 1.0", "unknown field `mas_kg`");
}

#[test]
fn wrong_type() {
    let t = PAPER.replace("period_s = 0.1", "period_s = \"0.1\"");
    assert_at(&err(&t), &t, "\"0.1\"", "invalid type");
}

#[test]
fn missing_section() {
    let start = PAPER.find("[sim]").unwrap();
    let end = PAPER[start..].find("[[axis]]").unwrap() + start;
    let t = format!("{}{}", &PAPER[..start], &PAPER[end..]);
    let e = err(&t);
    assert!(e.message.contains("missing field `sim`"), "{e}");
}

#[test]
fn empty_axis() {
    let t = PAPER.replace("values = [1.0, 0.1]", "values = []");
    assert_at(&err(&t), &t, "[]", "has no values");
}

#[test]
fn unknown_axis_path() {
    let t = PAPER.replace(
        "param = \"scaling.lambda_t\"",
        "param = \"scaling.lambda_q\"",
    );
    assert_at(
        &err(&t),
        &t,
        "\"scaling.lambda_q\"",
        "unknown parameter path 'scaling.lambda_q'; expected one of",
    );
}

#[test]
fn duplicate_axis() {
    let t = format!("{PAPER}\n[[axis]]\nparam = \"scaling.lambda_t\"\nvalues = [0.5]\n");
    let second = t.rfind("\"scaling.lambda_t\"").unwrap();
    let e = err(&t);
    assert_eq!(e.line, t[..second].matches('\n').count() + 1);
    assert!(e.message.contains("duplicate axis"), "{e}");
}

#[test]
fn non_positive_lambda_in_base() {
    let t = PAPER.replace("lambda_m = 0.2", "lambda_m = 0.0");
    assert_at(&err(&t), &t, "0.0\nlambda_x", "lambda_m = 0 is not usable");
}

#[test]
fn non_positive_lambda_on_an_axis() {
    let t = PAPER.replace("values = [1.0, 0.1]", "values = [1.0, -0.1]");
    assert_at(&err(&t), &t, "-0.1]", "lambda_t = -0.1 is not usable");
}

#[test]
fn nan_value() {
    let t = PAPER.replace("mass_kg = 500.0", "mass_kg = nan");
    assert_at(&err(&t), &t, "nan", "must be finite and > 0");
}

#[test]
fn step_that_does_not_divide_the_control_period() {
    let t = PAPER.replace("step_s = 0.01", "step_s = 0.03");
    assert_at(
        &err(&t),
        &t,
        "0.1\nkp_x",
        "not a whole number of integration steps",
    );
}

#[test]
fn parallel_test_mass_axes() {
    let t = PAPER.replace("axis_angle_deg = -30.0", "axis_angle_deg = 210.0");
    assert_at(&err(&t), &t, "210.0", "singular");
}

#[test]
fn wrong_number_of_test_masses() {
    let first = PAPER.find("[[prototype.test_mass]]").unwrap();
    let second = PAPER[first + 1..].find("[[prototype.test_mass]]").unwrap() + first + 1;
    let end = PAPER[second..].find("[controller]").unwrap() + second;
    let t = format!("{}{}", &PAPER[..second], &PAPER[end..]);
    let e = err(&t);
    assert!(
        e.message
            .contains("expected exactly 2 [[prototype.test_mass]]"),
        "{e}"
    );
}

#[test]
fn cap_exceeded() {
    let t = PAPER.replace("seed = 0", "seed = 0\nmax_runs = 1");
    assert_at(&err(&t), &t, "[1.0, 0.1]", "above the cap of 1");
}

#[test]
fn thruster_matrix_with_a_ragged_row() {
    let t = PAPER.replace(
        "0.2510, -0.2510,  0.2510, -0.2510,  0.2510, -0.2510,  0.2510, -0.2510]",
        "0.2510]",
    );
    let e = err(&t);
    assert!(e.message.contains("thrusters.efficiency"), "{e}");
    assert_eq!(e.line, pos(&t, "efficiency = [").0);
}

#[test]
fn both_matrix_and_layout_or_neither() {
    let t = PAPER.replace("efficiency = [", "efficiency_ = [");
    assert!(err(&t).message.contains("unknown field `efficiency_`"));
    let start = PAPER.find("efficiency = [").unwrap();
    let end = PAPER[start..].find("\n]\n").unwrap() + start + 3;
    let t = format!("{}{}", &PAPER[..start], &PAPER[end..]);
    assert!(
        err(&t)
            .message
            .contains("needs exactly one of `efficiency`"),
        "{}",
        err(&t)
    );
}

#[test]
fn run_ids_are_mixed_radix_first_axis_slowest() {
    let t =
        format!("{PAPER}\n[[axis]]\nparam = \"controller.gain_scale\"\nvalues = [0.5, 1.0, 2.0]\n");
    let c = Campaign::from_toml(&t, "c.toml").unwrap();
    assert_eq!(c.len(), 6);
    assert_eq!(c.run(0).values, vec![Value::Num(1.0), Value::Num(0.5)]);
    assert_eq!(c.run(2).values, vec![Value::Num(1.0), Value::Num(2.0)]);
    assert_eq!(c.run(3).values, vec![Value::Num(0.1), Value::Num(0.5)]);
    assert_eq!(c.run(5).values, vec![Value::Num(0.1), Value::Num(2.0)]);
}

mod expansion {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        /// The grid has exactly the product of the axis lengths, and every point is unique.
        #[test]
        fn size_is_the_product_and_points_are_unique(lens in proptest::collection::vec(1usize..5, 0..4)) {
            let paths = ["controller.gain_scale", "scaling.lambda_m", "sim.divergence_bound", "disturbance.force_x_n"];
            let mut t = PAPER[..PAPER.find("[[axis]]").unwrap()].to_string();
            for (a, n) in lens.iter().enumerate() {
                let vals: Vec<String> = (0..*n).map(|i| format!("{}", 1.0 + i as f64)).collect();
                t.push_str(&format!("\n[[axis]]\nparam = \"{}\"\nvalues = [{}]\n", paths[a], vals.join(", ")));
            }
            let c = Campaign::from_toml(&t, "c.toml").unwrap();
            let product: usize = lens.iter().product();
            prop_assert_eq!(c.len() as usize, product);
            let mut seen = std::collections::HashSet::new();
            for id in 0..c.len() {
                let key: Vec<String> = c.run(id).values.iter().map(|v| v.to_string()).collect();
                prop_assert!(seen.insert(key));
            }
        }
    }
}

//! Campaign files: every shipped file plans, and every way a file can be malformed gives
//! its own `file:line:col` and a message that says how to fix it.

use dfsim::campaign::{Campaign, ConfigError, Value, plan};
use dfsim::engine::CampaignSetup;

const PAPER: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/paper.toml"));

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

/// A bounded sample of run ids: the first, the last and about 50 in between.
fn sample_ids(n: u64) -> Vec<u64> {
    let stride = (n / 50).max(1);
    let mut ids: Vec<u64> = (0..n).step_by(stride as usize).collect();
    ids.push(n - 1);
    ids.dedup();
    ids
}

#[test]
fn every_shipped_campaign_parses_validates_and_plans() {
    for entry in std::fs::read_dir("campaigns").unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            let c = Campaign::from_toml(&text, &path.display().to_string())
                .unwrap_or_else(|e| panic!("{e}"));
            let expected: u64 = c.grids().iter().map(|g| g.points * c.samples()).sum();
            assert_eq!(c.len(), expected, "{}", path.display());
            assert!(plan::summary(&c).contains(&format!("{} runs", c.len())));
            for id in sample_ids(c.len()) {
                let run = c.run(id);
                assert_eq!(run.values.len(), c.axes().len());
                assert!(c.setup(&run).is_ok(), "{} run {id}", path.display());
            }
        }
    }
}

#[test]
fn overnight_campaign_has_at_least_1e5_runs() {
    let text = std::fs::read_to_string("campaigns/overnight.toml").unwrap();
    let c = Campaign::from_toml(&text, "campaigns/overnight.toml").unwrap();
    assert_eq!(c.len(), 100_000);
    assert!(
        text.contains("100 000 paired runs"),
        "the header comment states the count"
    );
}

#[test]
fn committed_schema_matches_the_spec_types() {
    let path = "schemas/campaign.schema.json";
    let rendered = dfsim::campaign::spec::json_schema();
    if std::env::var_os("DFSIM_BLESS").is_some() {
        std::fs::write(path, &rendered).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == rendered,
        "{path} is out of date with the spec types; regenerate it with `DFSIM_BLESS=1 cargo test --test it campaign::`"
    );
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
        "unknown parameter path 'scaling.lambda_q' (did you mean 'scaling.lambda_m'?); \
         the paths of [scaling] are: scaling.lambda_m, scaling.lambda_x, scaling.lambda_x1, \
         scaling.lambda_t",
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

/// A value of the wrong type is refused at the value, naming its key with its table.
#[test]
fn a_wrong_type_names_its_path() {
    let t = PAPER.replace("mass_kg = 500.0", "mass_kg = \"abc\"");
    assert_at(
        &err(&t),
        &t,
        "\"abc\"",
        "prototype.mass_kg: invalid type: string \"abc\", expected f64",
    );
}

/// A subnormal value is finite but its reciprocal is ∞: refused at the key, for a positive
/// parameter and for a signed one, while 0 stays a valid signed value.
#[test]
fn subnormal_values_are_refused_and_zero_is_not() {
    let t = PAPER.replace("mass_kg = 500.0", "mass_kg = 5e-324");
    assert_at(&err(&t), &t, "5e-324", "got the subnormal 5e-324");
    let t = PAPER.replacen(
        "stiffness_per_s2 = -1.5e-4",
        "stiffness_per_s2 = -1e-310",
        1,
    );
    assert_at(&err(&t), &t, "-1e-310", "must be 0 or a normal number");
    let t = PAPER.replacen("stiffness_per_s2 = -1.5e-4", "stiffness_per_s2 = 0.0", 1);
    Campaign::from_toml(&t, "c.toml").expect("a zero stiffness is a valid input");
    let t = PAPER.replace("mass_kg = 500.0", "mass_kg = 2.2250738585072014e-308");
    Campaign::from_toml(&t, "c.toml").expect("the smallest normal number is accepted");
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

/// The paper campaign with its `[[axis]]` replaced by `tail`.
fn with_axes(tail: &str) -> String {
    format!("{}{tail}", &PAPER[..PAPER.find("[[axis]]").unwrap()])
}

fn ok(text: &str) -> Campaign {
    Campaign::from_toml(text, "c.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn nums(c: &Campaign, axis: usize) -> Vec<f64> {
    c.axes()[axis]
        .values
        .iter()
        .map(|v| match v {
            Value::Num(x) => x,
            Value::Word(w) => panic!("word {w}"),
        })
        .collect()
}

#[test]
fn range_linspace_and_logspace_expand() {
    let c = ok(&with_axes(
        "[[axis]]\nparam = \"controller.gain_scale\"\nrange = { start = 0.5, stop = 1.0, step = 0.25 }\n\
         [[axis]]\nparam = \"scaling.lambda_m\"\nlinspace = { start = 0.2, stop = 1.0, num = 5 }\n\
         [[axis]]\nparam = \"scaling.lambda_t\"\nlogspace = { start = 0.01, stop = 1.0, num = 3 }\n",
    ));
    assert_eq!(nums(&c, 0), [0.5, 0.75, 1.0]);
    assert_eq!(nums(&c, 1), [0.2, 0.4, 0.6, 0.8, 1.0]);
    let log = nums(&c, 2);
    assert!(
        (log[1] - 0.1).abs() < 1e-15 && log[0] == 0.01 && log[2] == 1.0,
        "{log:?}"
    );
    assert_eq!(c.len(), 3 * 5 * 3);
}

#[test]
fn range_stop_is_inclusive_within_half_a_step() {
    let c = ok(&with_axes(
        "[[axis]]\nparam = \"controller.gain_scale\"\nrange = { start = 1.0, stop = 1.29, step = 0.1 }\n",
    ));
    assert_eq!(c.axes()[0].values.len(), 4);
}

#[test]
fn zero_or_negative_step() {
    for step in ["0.0", "-0.1"] {
        let t = with_axes(&format!(
            "[[axis]]\nparam = \"controller.gain_scale\"\nrange = {{ start = 1.0, stop = 2.0, step = {step} }}\n"
        ));
        assert_at(&err(&t), &t, "{ start", "must be > 0");
    }
}

#[test]
fn range_that_never_reaches_stop() {
    let t = with_axes(
        "[[axis]]\nparam = \"controller.gain_scale\"\nrange = { start = 2.0, stop = 1.0, step = 0.1 }\n",
    );
    assert_at(&err(&t), &t, "{ start", "never reaches stop = 1");
}

#[test]
fn logspace_of_exponents() {
    let t = with_axes(
        "[[axis]]\nparam = \"scaling.lambda_t\"\nlogspace = { start = -2.0, stop = 0.0, num = 3 }\n",
    );
    assert_at(&err(&t), &t, "{ start", "not exponents");
}

#[test]
fn linspace_of_no_values() {
    let t = with_axes(
        "[[axis]]\nparam = \"scaling.lambda_t\"\nlinspace = { start = 0.1, stop = 1.0, num = 0 }\n",
    );
    assert_at(&err(&t), &t, "{ start", "has no values");
}

#[test]
fn nan_in_a_range() {
    let t = with_axes(
        "[[axis]]\nparam = \"controller.gain_scale\"\nrange = { start = nan, stop = 1.0, step = 0.1 }\n",
    );
    assert_at(
        &err(&t),
        &t,
        "{ start",
        "range start must be finite, got NaN",
    );
}

#[test]
fn unknown_key_in_a_range() {
    let t = with_axes(
        "[[axis]]\nparam = \"controller.gain_scale\"\nrange = { start = 1.0, stop = 2.0, stpe = 0.1 }\n",
    );
    assert_at(&err(&t), &t, "stpe", "unknown field `stpe`");
}

#[test]
fn axis_with_two_forms() {
    let t = with_axes(
        "[[axis]]\nparam = \"controller.gain_scale\"\nvalues = [1.0]\nrange = { start = 1.0, stop = 2.0, step = 0.5 }\n",
    );
    assert_at(
        &err(&t),
        &t,
        "\"controller.gain_scale\"",
        "give exactly one",
    );
}

#[test]
fn axis_with_no_form() {
    let t = with_axes("[[axis]]\nparam = \"controller.gain_scale\"\n");
    assert_at(
        &err(&t),
        &t,
        "\"controller.gain_scale\"",
        "gives 0 of `values`",
    );
}

#[test]
fn zip_of_unequal_lengths() {
    let t = with_axes(
        "[[grid]]\nmode = \"zip\"\n[[grid.axis]]\nparam = \"scaling.lambda_t\"\nvalues = [1.0, 0.1]\n\
         [[grid.axis]]\nparam = \"scaling.lambda_m\"\nvalues = [0.2, 0.5, 1.0]\n",
    );
    assert_at(
        &err(&t),
        &t,
        "[0.2, 0.5, 1.0]",
        "zip grid: axis 'scaling.lambda_m' has 3 values but 'scaling.lambda_t' has 2",
    );
}

#[test]
fn unknown_grid_mode() {
    let t = with_axes(
        "[[grid]]\nmode = \"diagonal\"\n[[grid.axis]]\nparam = \"scaling.lambda_t\"\nvalues = [1.0]\n",
    );
    assert_at(&err(&t), &t, "\"diagonal\"", "unknown variant `diagonal`");
}

#[test]
fn top_level_axes_mixed_with_grids() {
    let t =
        format!("{PAPER}\n[[grid]]\n[[grid.axis]]\nparam = \"scaling.lambda_m\"\nvalues = [1.0]\n");
    assert_at(
        &err(&t),
        &t,
        "\"scaling.lambda_t\"",
        "cannot be mixed with [[grid]]",
    );
}

#[test]
fn grids_concatenate_zip_pairs_and_missing_axes_show_the_base() {
    let c = ok(&with_axes(
        "[[grid]]\nmode = \"zip\"\n[[grid.axis]]\nparam = \"scaling.lambda_t\"\nvalues = [1.0, 0.1]\n\
         [[grid.axis]]\nparam = \"scaling.lambda_m\"\nvalues = [0.2, 0.5]\n\
         [[grid]]\n[[grid.axis]]\nparam = \"controller.gain_scale\"\nvalues = [0.5, 2.0]\n\
         [[grid.axis]]\nparam = \"scaling.lambda_t\"\nvalues = [0.5, 0.25]\n",
    ));
    assert_eq!(c.len(), 2 + 4);
    let params: Vec<&str> = c.axes().iter().map(|a| a.param.as_str()).collect();
    assert_eq!(
        params,
        [
            "scaling.lambda_t",
            "scaling.lambda_m",
            "controller.gain_scale"
        ]
    );
    let n = |v: &[f64]| v.iter().map(|x| Value::Num(*x)).collect::<Vec<_>>();
    // Grid 0 (zip): value i of every axis together; gain_scale at its base value 1.
    assert_eq!(c.run(0).values, n(&[1.0, 0.2, 1.0]));
    assert_eq!(c.run(1).values, n(&[0.1, 0.5, 1.0]));
    // Grid 1 (product, first axis slowest) follows; λ_M at its base value 0.2.
    assert_eq!(c.run(2).values, n(&[0.5, 0.2, 0.5]));
    assert_eq!(c.run(3).values, n(&[0.25, 0.2, 0.5]));
    assert_eq!(c.run(5).values, n(&[0.25, 0.2, 2.0]));
    assert_eq!(c.params(&c.run(3)).lambda[3], 0.25);
    assert_eq!(c.grids()[1].first_run, 2);
    // The union lists every value each column takes, the base one included.
    assert_eq!(nums(&c, 2), [0.5, 2.0, 1.0]);
}

#[test]
fn duplicate_axis_within_a_grid() {
    let t = with_axes(
        "[[grid]]\n[[grid.axis]]\nparam = \"scaling.lambda_t\"\nvalues = [1.0]\n\
         [[grid.axis]]\nparam = \"scaling.lambda_t\"\nvalues = [0.5]\n",
    );
    let e = err(&t);
    assert_eq!(e.line, pos(&t, "values = [0.5]").0 - 1, "{e}");
    assert!(
        e.message.contains("duplicate axis 'scaling.lambda_t'"),
        "{e}"
    );
}

#[test]
fn duplicate_value_on_an_axis() {
    let t = PAPER.replace("values = [1.0, 0.1]", "values = [1.0, 0.1, 1.0]");
    assert_at(&err(&t), &t, "1.0]", "lists 1 twice");
}

#[test]
fn cap_exceeded_by_a_range_is_refused_before_expansion() {
    let t = with_axes(
        "[[axis]]\nparam = \"controller.gain_scale\"\nrange = { start = 1.0, stop = 2.0, step = 1e-12 }\n",
    );
    assert_at(&err(&t), &t, "{ start", "above the cap of 1000000");
}

#[test]
fn cap_exceeded_by_the_monte_carlo_samples() {
    let t = format!(
        "{PAPER}\n[montecarlo]\nsamples = 600000\n[montecarlo.param.\"prototype.mass_kg\"]\ndist = \"uniform\"\nlow = 490.0\nhigh = 510.0\n"
    );
    assert_at(
        &err(&t),
        &t,
        "[1.0, 0.1]",
        "reaches 1200000 runs at axis 'scaling.lambda_t', above the cap of 1000000",
    );
}

#[test]
fn cap_exceeded_across_grids() {
    let t = with_axes(
        "[[grid]]\n[[grid.axis]]\nparam = \"scaling.lambda_t\"\nvalues = [1.0, 0.5]\n\
         [[grid]]\n[[grid.axis]]\nparam = \"scaling.lambda_m\"\nvalues = [0.2, 0.5]\n",
    )
    .replace("seed = 0", "seed = 0\nmax_runs = 3");
    assert_at(&err(&t), &t, "[0.2, 0.5]", "reaches 4 runs");
}

const DERIVED: &str =
    "\n[[axis]]\nparam = \"controller.kp_x\"\nvalues = [100.0, 200.0]\n[derived]\n";

#[test]
fn derived_follows_an_axis_and_the_law() {
    let c = ok(&format!(
        "{}\"controller.kp_y\" = {{ of = \"controller.kp_x\" }}\n\"controller.kd_y\" = {{ of = \"controller.kd_x\", times = 2.0 }}\n\"model.kp_phi\" = {{ law = true, times = 1.1 }}\n",
        with_axes(
            DERIVED
                .trim_start_matches('\n')
                .split("[derived]")
                .next()
                .unwrap()
        ) + "[derived]\n"
    ));
    let p = c.params(&c.run(1));
    assert_eq!(p.gains[0][1], 200.0);
    assert_eq!(p.gains[2][1], 2.0 * 660.0);
    let law = {
        let mut q = p.clone();
        q.model.gains[0][2] = None;
        q.scenarios().unwrap().1.gains.kp[2]
    };
    assert!((p.model.gains[0][2].unwrap() - 1.1 * law).abs() < 1e-9 * law);
}

fn derived(rules: &str) -> String {
    format!("{}{rules}", with_axes(&DERIVED[1..]))
}

#[test]
fn derived_from_an_unknown_path() {
    let t = derived("\"controller.kp_y\" = { of = \"controller.kp_q\" }\n");
    assert_at(
        &err(&t),
        &t,
        "\"controller.kp_q\"",
        "unknown parameter path 'controller.kp_q'",
    );
}

#[test]
fn derived_without_a_source() {
    let t = derived("\"controller.kp_y\" = { times = 2.0 }\n");
    assert_at(
        &err(&t),
        &t,
        "{ times",
        "needs exactly one of `of = \"path\"` or `law = true`",
    );
}

#[test]
fn derived_from_a_derived_parameter() {
    let t = derived(
        "\"controller.kp_y\" = { of = \"controller.kp_phi\" }\n\"controller.kp_phi\" = { of = \"controller.kp_x\" }\n",
    );
    assert_at(
        &err(&t),
        &t,
        "\"controller.kp_phi\" }",
        "which is derived itself",
    );
}

#[test]
fn law_on_a_prototype_parameter() {
    let t = derived("\"controller.kp_y\" = { law = true }\n");
    assert_at(
        &err(&t),
        &t,
        "\"controller.kp_y\" = {",
        "model.* values only",
    );
}

#[test]
fn derived_parameter_that_is_also_an_axis() {
    let t = derived("\"controller.kp_x\" = { of = \"controller.kp_y\" }\n");
    assert_at(
        &err(&t),
        &t,
        "\"controller.kp_x\"\n",
        "both an axis and [derived]",
    );
}

#[test]
fn derived_value_that_breaks_the_scenario() {
    let t = derived("\"controller.gain_scale\" = { of = \"controller.kp_x\", times = -1.0 }\n");
    assert_at(
        &err(&t),
        &t,
        "{ of = \"controller.kp_x\", times = -1.0 }",
        "[derived] controller.gain_scale",
    );
}

fn mc(body: &str) -> String {
    format!("{PAPER}\n[montecarlo]\nsamples = 8\n{body}")
}

#[test]
fn monte_carlo_draws_are_columns_and_depend_only_on_the_run_id() {
    for lhs in [false, true] {
        let t = mc(&format!(
            "latin_hypercube = {lhs}\n\
             [montecarlo.param.\"prototype.test_mass.stiffness_per_s2\"]\ndist = \"normal\"\nmean = -1.5e-4\nstd = 1e-5\n\
             [montecarlo.param.\"prototype.mass_kg\"]\ndist = \"uniform\"\nlow = 490.0\nhigh = 510.0\n\
             [montecarlo.param.\"prototype.inertia_kg_m2\"]\ndist = \"lognormal\"\nmedian = 640.0\nsigma = 0.1\n\
             [montecarlo.param.\"prototype.test_mass.1.x_m\"]\ndist = \"truncated_normal\"\nmean = 0.8\nstd = 0.01\nlow = 0.79\nhigh = 0.805\n\
             [montecarlo.param.\"thrusters.max_thrust_n\"]\ndist = \"loguniform\"\nlow = 1e-3\nhigh = 1e-1\n"
        ));
        let c = ok(&t);
        assert_eq!(c.len(), 2 * 8);
        assert_eq!(c.axes().len(), 6);
        assert!(c.axes()[1..].iter().all(|a| a.is_drawn() && !a.is_word()));
        // Backwards, from a clone: the same values.
        let forward: Vec<_> = (0..c.len()).map(|id| c.run(id)).collect();
        let again = c.clone();
        for id in (0..c.len()).rev() {
            assert_eq!(again.run(id), forward[id as usize]);
        }
        // Sample innermost: runs 0..8 are λ_t = 1, runs 8..16 are λ_t = 0.1.
        assert_eq!(forward[7].values[0], Value::Num(1.0));
        assert_eq!(forward[8].values[0], Value::Num(0.1));
        for r in &forward {
            let p = c.params(r);
            let Value::Num(x1) = r.values[3] else {
                panic!()
            };
            assert!((0.79..=0.805).contains(&x1));
            assert_eq!(p.tm[0].x_m, x1);
            assert!(c.setup(r).is_ok());
        }
        if lhs {
            // Uniform mass: the 8 samples of a point fill the 8 strata once each.
            let mut strata: Vec<usize> = forward[..8]
                .iter()
                .map(|r| {
                    let Value::Num(m) = r.values[2] else { panic!() };
                    ((m - 490.0) / 20.0 * 8.0) as usize
                })
                .collect();
            strata.sort_unstable();
            assert_eq!(strata, (0..8).collect::<Vec<_>>());
        }
    }
}

#[test]
fn monte_carlo_seed_changes_the_draws() {
    let t = mc(
        "[montecarlo.param.\"prototype.mass_kg\"]\ndist = \"normal\"\nmean = 500.0\nstd = 5.0\n",
    );
    let a = ok(&t).run(3);
    let b = ok(&t.replace("seed = 0", "seed = 1")).run(3);
    assert_ne!(a.values[1], b.values[1]);
}

#[test]
fn unknown_distribution() {
    let t = mc("[montecarlo.param.\"prototype.mass_kg\"]\ndist = \"cauchy\"\n");
    let e = err(&t);
    assert!(e.message.contains("unknown variant `cauchy`"), "{e}");
    assert!(e.line >= pos(&t, "[montecarlo.param").0, "{e}");
}

#[test]
fn non_positive_standard_deviation() {
    let t = mc(
        "[montecarlo.param.\"prototype.mass_kg\"]\ndist = \"normal\"\nmean = 500.0\nstd = 0.0\n",
    );
    let e = err(&t);
    assert!(
        e.message.contains("std must be finite and > 0, got 0"),
        "{e}"
    );
    assert!(e.line >= pos(&t, "[montecarlo.param").0, "{e}");
}

#[test]
fn dispersing_a_scale_factor() {
    let t =
        mc("[montecarlo.param.\"scaling.lambda_m\"]\ndist = \"uniform\"\nlow = 0.1\nhigh = 0.3\n");
    assert_at(&err(&t), &t, "\"scaling.lambda_m\"]", "cannot be dispersed");
}

#[test]
fn dispersing_an_axis() {
    let t =
        mc("[montecarlo.param.\"scaling.lambda_t\"]\ndist = \"uniform\"\nlow = 0.1\nhigh = 0.3\n");
    assert!(err(&t).message.contains("cannot be dispersed"));
    let t =
        mc("[montecarlo.param.\"controller.kp_x\"]\ndist = \"uniform\"\nlow = 1.0\nhigh = 3.0\n")
            .replace(
                "param = \"scaling.lambda_t\"\nvalues = [1.0, 0.1]",
                "param = \"controller.kp_x\"\nvalues = [1.0, 0.1]",
            );
    assert_at(
        &err(&t),
        &t,
        "\"controller.kp_x\"\nvalues",
        "both an axis and a [montecarlo] parameter",
    );
}

#[test]
fn zero_samples() {
    let t = format!("{PAPER}\n[montecarlo]\nsamples = 0\n");
    let e = err(&t);
    let (line, col) = pos(&t, "samples = 0");
    assert_eq!((e.line, e.col), (line, col + "samples = ".len()), "{e}");
    assert!(e.message.contains("samples must be ≥ 1"), "{e}");
}

fn set(pairs: &[(&str, &str)]) -> Result<Campaign, ConfigError> {
    set_on(PAPER, pairs)
}

/// `text` with `--set` overrides.
fn set_on(text: &str, pairs: &[(&str, &str)]) -> Result<Campaign, ConfigError> {
    let o: Vec<(String, String)> = pairs
        .iter()
        .map(|(p, v)| (p.to_string(), v.to_string()))
        .collect();
    Campaign::from_toml_with_overrides(text, "c.toml", &o)
}

#[test]
fn overrides_change_the_base_and_the_hash() {
    let plain = ok(PAPER);
    let c = set(&[("scaling.lambda_m", "0.5"), ("campaign.seed", "7")]).unwrap();
    assert_eq!(c.base().lambda[0], 0.5);
    assert_eq!(c.seed, 7);
    assert_ne!(c.source_hash, plain.source_hash);
    assert_eq!(
        dfsim::campaign::parse_override("a.b=1").unwrap(),
        ("a.b".into(), "1".into())
    );
    assert!(dfsim::campaign::parse_override("a.b").is_err());
}

#[test]
fn bad_overrides_name_the_override() {
    let e = set(&[("scaling.lambda_m", "-1")]).unwrap_err();
    assert_eq!((e.line, e.col), (0, 0));
    assert!(
        e.to_string().starts_with(
            "--set scaling.lambda_m=-1: scaling.lambda_m: scale factor lambda_m = -1 is not usable"
        ),
        "{e}"
    );
    let e = set(&[("scaling.lambda_q", "1")]).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("--set scaling.lambda_q=1: unknown path 'scaling.lambda_q'"),
        "{e}"
    );
    // A misspelling gets the nearest path; a path like no other gets none.
    let e = set(&[("prototype.mas_kg", "1")]).unwrap_err();
    assert!(
        e.to_string()
            .contains("(did you mean 'prototype.mass_kg'?)"),
        "{e}"
    );
    let e = set(&[("campaign.sed", "1")]).unwrap_err();
    assert!(
        e.to_string().contains("(did you mean 'campaign.seed'?)"),
        "{e}"
    );
    let e = set(&[("nothing.like.this", "1")]).unwrap_err();
    assert!(!e.to_string().contains("did you mean"), "{e}");
    // An unknown table lists the tables, each once, not every path of every table.
    let msg = e.to_string();
    assert!(
        msg.contains("a path is TABLE.KEY, and the tables are: campaign, montecarlo, noise, scaling, prototype,"),
        "{msg}"
    );
    assert!(!msg.contains("lambda_m") && msg.len() < 400, "{msg}");
    // A known table lists its own paths only.
    let msg = set(&[("prototype.mas_kg", "1")]).unwrap_err().to_string();
    assert!(
        msg.contains("the paths of [prototype] are: prototype.mass_kg,"),
        "{msg}"
    );
    assert!(!msg.contains("controller.kp_x"), "{msg}");
    let e = set(&[("controller.kp_x", "fast")]).unwrap_err();
    assert!(e.to_string().contains("takes a number, not 'fast'"), "{e}");
    let e = set(&[("scaling.lambda_t", "0.5")]).unwrap_err();
    assert!(e.to_string().contains("would change nothing"), "{e}");
    let e = set(&[("campaign.max_runs", "1")]).unwrap_err();
    assert!(e.message.contains("above the cap of 1"), "{e}");
}

/// `noise.generator` is set in the file or by `--set`, only where there is noise, and
/// only to a generator that exists; each choice is a different campaign (hash).
#[test]
fn the_noise_generator_is_chosen_in_the_file_or_by_override() {
    let noise = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml"));
    let generator = |c: &Campaign| c.noise.as_ref().expect("noise").decl.generator;
    let plain = ok(noise);
    assert_eq!(generator(&plain), dfsim::noise::Generator::Chacha8);
    let in_file = ok(&noise.replace(
        "pairing = \"homologous\"\n",
        "pairing = \"homologous\"\ngenerator = \"mrg32k3a\"\n",
    ));
    assert_eq!(generator(&in_file), dfsim::noise::Generator::Mrg32k3a);
    let over = set_on(noise, &[("noise.generator", "mrg32k3a")]).unwrap();
    assert_eq!(generator(&over), dfsim::noise::Generator::Mrg32k3a);
    assert_ne!(over.source_hash, plain.source_hash);
    let e = set_on(noise, &[("noise.generator", "xoshiro")]).unwrap_err();
    assert!(
        e.to_string()
            .contains("noise.generator is 'chacha8' or 'mrg32k3a', not 'xoshiro'"),
        "{e}"
    );
    let e = set(&[("noise.generator", "mrg32k3a")]).unwrap_err();
    assert!(e.to_string().contains("no [noise] block"), "{e}");
    let t = noise.replace(
        "pairing = \"homologous\"\n",
        "pairing = \"homologous\"\ngenerator = \"pcg\"\n",
    );
    assert_at(&err(&t), &t, "\"pcg\"", "unknown variant `pcg`");
}

#[test]
fn plan_writes_the_run_table_as_csv_and_parquet() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("plan.csv");
    assert_cmd::Command::cargo_bin("dfsim")
        .unwrap()
        .args([
            "plan",
            "campaigns/smoke.toml",
            "--set",
            "controller.kp_x=150",
            "--format",
            "csv",
            "--out",
        ])
        .arg(&csv)
        .assert()
        .success();
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 18);
    assert_eq!(
        lines[0],
        "run_id,axis_scaling_lambda_t,axis_scaling_lambda_m,axis_controller_gain_scale"
    );
    assert_eq!(lines[1], "0,1.0,0.2,0.8");
    let out = dir.path().join("plan");
    assert_cmd::Command::cargo_bin("dfsim")
        .unwrap()
        .args([
            "plan",
            "campaigns/smoke.toml",
            "--format",
            "parquet",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    assert_eq!(
        dfsim::output::read_u64_column(&out, "run_id").unwrap(),
        (0..18).collect::<Vec<_>>()
    );
    assert_cmd::Command::cargo_bin("dfsim")
        .unwrap()
        .args([
            "plan",
            "campaigns/smoke.toml",
            "--set",
            "scaling.lambda_m=-1",
        ])
        .assert()
        .code(2)
        .stderr(predicates::str::contains("--set scaling.lambda_m=-1: "));
}

mod grids {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// Over concatenated product and zip grids with Monte Carlo samples, the size is
        /// Σ points × samples, and every run's (values) is unique.
        #[test]
        fn size_is_the_sum_of_grid_sizes_and_runs_are_unique(
            grids in proptest::collection::vec((any::<bool>(), proptest::collection::vec(1usize..4, 1..3)), 1..3),
            samples in 1u64..4,
        ) {
            let paths = ["controller.gain_scale", "scaling.lambda_m", "sim.divergence_bound"];
            let mut t = PAPER[..PAPER.find("[[axis]]").unwrap()].to_string();
            let mut expected = 0u64;
            for (g, (zip, lens)) in grids.iter().enumerate() {
                t.push_str(&format!("\n[[grid]]\nmode = \"{}\"\n", if *zip { "zip" } else { "product" }));
                let lens: Vec<usize> = if *zip { vec![lens[0]; lens.len()] } else { lens.clone() };
                for (a, n) in lens.iter().enumerate() {
                    // Distinct values per grid, so that runs of different grids differ.
                    let vals: Vec<String> = (0..*n).map(|i| format!("{}", 1.0 + i as f64 + 10.0 * g as f64)).collect();
                    t.push_str(&format!("[[grid.axis]]\nparam = \"{}\"\nvalues = [{}]\n", paths[a], vals.join(", ")));
                }
                expected += if *zip { lens[0] as u64 } else { lens.iter().product::<usize>() as u64 } * samples;
            }
            t.push_str(&format!("\n[montecarlo]\nsamples = {samples}\n[montecarlo.param.\"prototype.mass_kg\"]\ndist = \"uniform\"\nlow = 490.0\nhigh = 510.0\n"));
            let c = Campaign::from_toml(&t, "c.toml").unwrap();
            prop_assert_eq!(c.len(), expected);
            let mut seen = std::collections::HashSet::new();
            for id in 0..c.len() {
                let key: Vec<String> = c.run(id).values.iter().map(|v| v.to_string()).collect();
                prop_assert!(seen.insert(key));
            }
        }
    }
}

#[test]
fn a_bad_compare_rule_is_located() {
    let t = format!("{PAPER}\n[compare]\ntolerances = [\"nrmse_*: rel 1e-6 abs 1e-12\"]\n");
    let e = err(&t);
    let line = t.lines().position(|l| l.starts_with("tolerances")).unwrap() + 1;
    assert_eq!(e.line, line, "{e}");
    assert!(e.message.contains("abs"), "{e}");
}

const TESTBED: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/campaigns/testbed.toml"
));

/// The testbed campaign with its `[[axis]]` tables replaced by `tail`.
fn testbed_with(tail: &str) -> String {
    format!("{}{tail}", &TESTBED[..TESTBED.find("[[axis]]").unwrap()])
}

/// `[[grid]]` with one axis over `param`, its values written as TOML.
fn grid_over(param: &str, values: &[String]) -> String {
    format!(
        "[[grid]]\n[[grid.axis]]\nparam = \"{param}\"\nvalues = [{}]\n\n",
        values.join(", ")
    )
}

/// A value as TOML: a float keeps its point, a word its quotes.
fn toml_value(v: &Value) -> String {
    match v {
        Value::Num(x) => format!("{x:?}"),
        Value::Word(w) => format!("\"{w}\""),
    }
}

/// Every axis value a run shows is the value the run has, never NaN where the run has
/// one, on every run of every grid.
fn assert_axes_show_the_run(c: &Campaign) {
    for id in 0..c.len() {
        let run = c.run(id);
        let p = c.params(&run);
        for (axis, shown) in c.axes().iter().zip(&run.values) {
            if let Some(actual) = p.get(&axis.param) {
                assert_eq!(shown, &actual, "run {id}, axis {}", axis.param);
            }
        }
    }
}

/// Regression: a `testbed.*` axis that one grid lacks showed NaN on that grid's runs,
/// although the base defines it.
#[test]
fn a_testbed_axis_a_grid_lacks_shows_the_base_value() {
    let t = testbed_with(&format!(
        "{}{}",
        grid_over(
            "testbed.stiffness_error_ppm",
            &["0.0".into(), "10.0".into()]
        ),
        grid_over("scaling.lambda_t", &["1.0".into(), "0.1".into()])
    ));
    let c = ok(&t);
    let pos = c
        .axes()
        .iter()
        .position(|a| a.param == "testbed.stiffness_error_ppm")
        .unwrap();
    assert_eq!(c.len(), 4);
    for id in 2..4 {
        assert_eq!(c.run(id).values[pos], Value::Num(0.0), "run {id}");
    }
    assert_axes_show_the_run(&c);
}

/// Regression: `[derived]` refused a `testbed.*` source as having no value.
#[test]
fn a_testbed_parameter_is_a_derived_source() {
    let t = testbed_with(
        "[derived]\n\"testbed.damping_rot_n_m_s_per_rad\" = { of = \"testbed.pendulum_mass_kg\", times = 0.01 }\n\n[[axis]]\nparam = \"scaling.lambda_t\"\nvalues = [1.0, 0.1]\n",
    );
    let c = ok(&t);
    for id in 0..c.len() {
        let tb = c.params(&c.run(id)).testbed.expect("a testbed");
        assert_eq!(tb.damping_rot_n_m_s_per_rad, 0.01 * 0.5, "run {id}");
    }
}

mod registry_walk {
    use super::*;
    use dfsim::campaign::registry::{self, Kind, PARAMS, ParamDef};
    use proptest::prelude::*;

    /// A value `d` may take on the testbed base: its own, or for one the base leaves unset,
    /// the law's (a `model.*` value) or a generous maximum thrust.
    fn valid_value(base: &dfsim::campaign::Params, d: &ParamDef) -> Value {
        base.get(d.path).unwrap_or_else(|| match d.path {
            "thrusters.max_thrust_n" => Value::Num(1.0e3),
            p => Value::Num(base.law_value(p).expect("an unset path is a model.* value")),
        })
    }

    /// A grid over another path, so that `d`'s own grid is not every grid.
    fn other_grid(d: &ParamDef) -> String {
        if d.path == "controller.gain_scale" {
            grid_over("sim.divergence_bound", &["1000.0".into(), "2000.0".into()])
        } else {
            grid_over("controller.gain_scale", &["1.0".into(), "2.0".into()])
        }
    }

    #[test]
    fn every_path_is_an_axis_a_set_and_where_real_a_draw() {
        let base = ok(&testbed_with("")).base().clone();
        for d in PARAMS {
            let v = valid_value(&base, d);
            let axis = testbed_with(&format!(
                "{}{}",
                grid_over(d.path, &[toml_value(&v)]),
                other_grid(d)
            ));
            let c = Campaign::from_toml(&axis, "c.toml")
                .unwrap_or_else(|e| panic!("{} as an axis: {e}", d.path));
            assert_axes_show_the_run(&c);
            set_on(&axis, &[(d.path, &v.to_string())])
                .unwrap_or_else(|e| panic!("{} by --set: {e}", d.path));
            if !d.is_drawable() {
                continue;
            }
            let Value::Num(x) = v else {
                panic!("{} is drawable but takes a word", d.path)
            };
            let drawn = testbed_with(&format!(
                "[montecarlo]\nsamples = 2\n[montecarlo.param.\"{}\"]\ndist = \"normal\"\nmean = {x:?}\nstd = {:?}\n\n{}",
                d.path,
                1e-9 * x.abs().max(1.0),
                other_grid(d)
            ));
            let c = Campaign::from_toml(&drawn, "c.toml")
                .unwrap_or_else(|e| panic!("{} as a draw: {e}", d.path));
            assert_axes_show_the_run(&c);
        }
    }

    /// An unknown key of a table lists every registered path of that table; an unknown
    /// table lists every table. Together they reach every registered path.
    #[test]
    fn an_unknown_path_lists_its_tables_paths_and_an_unknown_table_every_table() {
        let table = |p: &str| p.split('.').next().unwrap().to_string();
        for d in PARAMS {
            let e = err(&testbed_with(&grid_over(
                &format!("{}.no_such_key", table(d.path)),
                &["1.0".into()],
            )));
            assert!(e.message.contains(d.path), "{} missing from: {e}", d.path);
        }
        let e = err(&testbed_with(&grid_over(
            "no_such_table.key",
            &["1.0".into()],
        )));
        for d in PARAMS {
            let t = table(d.path);
            assert!(
                e.message.contains(&format!(" {t},")) || e.message.ends_with(&t),
                "{t} missing from: {e}"
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn set_then_get_returns_the_value(
            i in 0..PARAMS.len(),
            x in -1.0e6f64..1.0e6,
            w in 0usize..8,
        ) {
            let d = &PARAMS[i];
            let mut p = ok(&testbed_with("")).base().clone();
            let v = match d.kind {
                Kind::Word(words) => Value::Word(words()[w % words().len()].to_string()),
                Kind::Seed => Value::Num(x.abs().floor()),
                Kind::Scalar | Kind::Factor => Value::Num(x),
            };
            p.set_value(d.path, &v).unwrap();
            prop_assert_eq!(p.get(d.path), Some(v));
            prop_assert!(registry::find(d.path).is_some());
        }
    }
}

/// An axis is evaluated per index with the expansion's own expressions: the values are
/// those of `(start·(n−1−i) + stop·i)/(n−1)` (stop itself last) and of
/// `start·(stop/start)^(i/(n−1))`, bit for bit.
#[test]
fn generated_axes_give_the_expansion_values_bit_for_bit() {
    let c = ok(&with_axes(
        "[[axis]]\nparam = \"controller.gain_scale\"\nlinspace = { start = 0.1, stop = 0.7, num = 1001 }\n\
         [[axis]]\nparam = \"scaling.lambda_t\"\nlogspace = { start = 0.01, stop = 1.0, num = 7 }\n",
    ));
    let (lin, log) = (nums(&c, 0), nums(&c, 1));
    let last = 1000.0;
    for (i, x) in lin.iter().enumerate() {
        let want = if i == 1000 {
            0.7
        } else {
            (0.1 * (last - i as f64) + 0.7 * i as f64) / last
        };
        assert_eq!(x.to_bits(), want.to_bits(), "linspace value {i}");
    }
    for (i, x) in log.iter().enumerate() {
        let want = if i == 6 {
            1.0
        } else {
            0.01 * (1.0f64 / 0.01).powf(i as f64 / 6.0)
        };
        assert_eq!(x.to_bits(), want.to_bits(), "logspace value {i}");
    }
    assert_eq!(c.len(), 1001 * 7);
}

/// A linspace finer than f64 resolves repeats values, and is refused at its key.
#[test]
fn a_linspace_finer_than_f64_is_refused() {
    let e = err(&with_axes(
        "[[axis]]\nparam = \"controller.gain_scale\"\nlinspace = { start = 1.0, stop = 1.000000000000001, num = 100 }\n",
    ));
    assert!(e.message.contains("twice"), "{e}");
    assert!(e.line > 0, "{e}");
}

const SMOKE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/smoke.toml"));
const NOISE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml"));

/// 1-based (line, col) of the value of the first `key = value` line `line`.
fn value_pos(text: &str, line: &str) -> (usize, usize) {
    let (l, c) = pos(text, line);
    (l, c + line.find("= ").expect("a key = value line") + 2)
}

/// smoke.toml (30 s at a step of 10 ms, a control period of 100 ms: 3000 steps and 300
/// control updates per run) with `line` added to `[campaign]`.
fn smoke_with_campaign_key(line: &str) -> String {
    SMOKE.replacen("seed = 0\n", &format!("seed = 0\n{line}\n"), 1)
}

/// A time beyond 2^53 steps is refused at the key that makes it, not saturated.
#[test]
fn step_counts_beyond_two_to_the_53_are_refused_at_their_key() {
    let t = SMOKE.replace("step_s = 0.01", "step_s = 1e-300");
    assert_at(&err(&t), &t, "1e-300", "1e299 integration steps");
    let t = SMOKE.replace("duration_s = 30.0", "duration_s = 1e300");
    assert_at(&err(&t), &t, "1e300", "1e302 integration steps");
    // A step longer than the control period names the step, not the period.
    let t = SMOKE.replace("step_s = 0.01", "step_s = 1e300");
    assert_at(
        &err(&t),
        &t,
        "1e300",
        "longer than the control period of 0.1 s",
    );
    for (path, value, says) in [
        ("sim.step_s", "1e-300", "1e299 integration steps"),
        ("sim.duration_s", "1e300", "1e302 integration steps"),
        ("sim.step_s", "1e300", "longer than the control period"),
    ] {
        let e = set_on(SMOKE, &[(path, value)]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with(&format!("--set {path}={value}: {path}: ")),
            "{e}"
        );
        assert!(e.message.contains(says), "{e}");
    }
}

/// Each `[campaign]` cap refuses a run above it at the key that causes it, and a run at
/// the cap passes.
#[test]
fn caps_on_one_run_are_refused_at_the_key_that_causes_them() {
    let at_duration = |t: &str, says: &str| {
        let e = err(t);
        assert_eq!((e.line, e.col), value_pos(t, "duration_s = 30.0"), "{e}");
        assert!(e.message.contains(says), "{e}");
    };
    let t = smoke_with_campaign_key("max_steps_per_run = 2999");
    at_duration(&t, "gives 3000 per run, above the cap of 2999");
    let t = smoke_with_campaign_key("max_steps_per_run = 3000");
    Campaign::from_toml(&t, "c.toml").expect("3000 steps are at the cap");
    let t = smoke_with_campaign_key("max_control_updates_per_run = 299");
    at_duration(&t, "gives 300 per run, above the cap of 299");
    // 3000 / 10 + 2 = 302 rows (room for step 0, every 10th step, and the last).
    let t = format!(
        "{}\n[output]\ntrajectories = true\ntrajectory_every = 10\n",
        smoke_with_campaign_key("max_trajectory_rows_per_run = 301")
    );
    let e = err(&t);
    assert_eq!(
        (e.line, e.col),
        value_pos(&t, "trajectory_every = 10"),
        "{e}"
    );
    assert!(
        e.message
            .contains("gives 302 per run, above the cap of 301"),
        "{e}"
    );
    // An override of the cap, and an override that crosses it, are named as given.
    let e = set_on(SMOKE, &[("campaign.max_steps_per_run", "100")]).unwrap_err();
    assert!(e.to_string().contains("above the cap of 100"), "{e}");
    // 1e9 s is 10^10 control periods of 0.1 s.
    let e = set_on(SMOKE, &[("sim.duration_s", "1e9")]).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("--set sim.duration_s=1e9: sim.duration_s: ")
            && e.message.contains("[campaign] max_control_updates_per_run"),
        "{e}"
    );
}

/// An axis value above a cap is refused at that value.
#[test]
fn an_axis_value_above_a_cap_is_refused_at_the_value() {
    let t = format!(
        "{}\n[[axis]]\nparam = \"sim.duration_s\"\nvalues = [30.0, 40.25]\n",
        smoke_with_campaign_key("max_steps_per_run = 3000")
    );
    assert_at(
        &err(&t),
        &t,
        "40.25",
        "gives 4025 per run, above the cap of 3000",
    );
}

/// noise.toml shortened to 20 s has a noise record of 200 samples (20 s / 0.1 s), shorter
/// than its welch_segment of 256: refused at load rather than 80 ok rows of NaN ratios.
#[test]
fn a_welch_segment_longer_than_the_noise_record_is_refused() {
    let t = NOISE.replace("duration_s = 100.0", "duration_s = 20.0");
    assert_at(
        &err(&t),
        &t,
        "256",
        "welch_segment = 256 is longer than the noise record of 200 samples",
    );
    let e = set_on(NOISE, &[("sim.duration_s", "20")]).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("--set sim.duration_s=20: sim.duration_s: "),
        "{e}"
    );
    // 25.6 s is exactly one segment.
    set_on(NOISE, &[("sim.duration_s", "25.6")]).expect("one whole segment");
}

/// The smallest subnormal passes "finite and > 0" but is no usable scale factor.
#[test]
fn a_subnormal_scale_factor_is_refused_at_its_key() {
    let t = PAPER.replacen("lambda_x1 = 0.25", "lambda_x1 = 5e-324", 1);
    assert_at(&err(&t), &t, "5e-324", "lambda_x1 = 5e-324 is not usable");
    let t = PAPER.replacen("lambda_x1 = 0.25", "lambda_x1 = 1e13", 1);
    assert_at(&err(&t), &t, "1e13", "a normal number in [1e-12, 1e12]");
}

/// A combination of axis values each within the caps at the base can exceed one: the run
/// is then set up as invalid, before anything is allocated for it.
#[test]
fn a_combination_above_a_cap_is_an_invalid_run() {
    let t = format!(
        "{}\n[[grid]]\n[[grid.axis]]\nparam = \"sim.duration_s\"\nvalues = [30.0, 60.0]\n\
         [[grid.axis]]\nparam = \"sim.step_s\"\nvalues = [0.01, 0.005]\n",
        smoke_with_campaign_key("max_steps_per_run = 6000")
            .split("[[axis]]")
            .next()
            .unwrap()
    );
    let c = Campaign::from_toml(&t, "c.toml").expect("each value alone is within the cap");
    // Runs: (30, 0.01), (30, 0.005), (60, 0.01), (60, 0.005) = 3000, 6000, 6000, 12000 steps.
    for (id, ok) in [(0, true), (1, true), (2, true), (3, false)] {
        let r = c.setup(&c.run(id));
        assert_eq!(r.is_ok(), ok, "run {id}: {r:?}");
    }
    let e = c.setup(&c.run(3)).unwrap_err();
    assert!(e.message.contains("gives 12000 per run"), "{e}");
}

/// A long axis is checked in parallel, yet the error is the first in value order: among
/// many failing values the first one, and a repeat before it comes first.
#[test]
fn a_long_axis_reports_its_first_failing_value() {
    // λ_t from −1.0 to 1.0 in 2001 steps: every value ≤ 0 fails, the first being −1.
    let grid = |values: &str| PAPER.replace("values = [1.0, 0.1]", &format!("{values}\n"));
    let t = grid("linspace = { start = -1.0, stop = 1.0, num = 2001 }");
    let e = err(&t);
    assert!(
        e.to_string().contains("value -1:")
            && e.to_string().contains("lambda_t = -1 is not usable"),
        "{e}"
    );
    // A list whose third value repeats the first, with a failing value later on.
    let mut list: Vec<String> = (1..=3000).map(|i| format!("{}", 1.0 / i as f64)).collect();
    list[2] = list[0].clone();
    list[2500] = "-0.5".into();
    let t = grid(&format!("values = [{}]", list.join(", ")));
    let e = err(&t);
    assert!(e.to_string().contains("lists 1 twice"), "{e}");
}

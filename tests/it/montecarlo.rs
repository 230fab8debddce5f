//! `[montecarlo] sequence`: the quasi-random designs through a real campaign file, their
//! errors at `file:line:col`, and the registry's marks of the built testbed's quantities.

use dfsim::campaign::{Campaign, ConfigError, Value, registry};

const PAPER: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/paper.toml"));

const MASS_UNIFORM: &str = "[montecarlo.param.\"prototype.mass_kg\"]\ndist = \"uniform\"\nlow = 490.0\nhigh = 510.0\n\
     [montecarlo.param.\"prototype.inertia_kg_m2\"]\ndist = \"normal\"\nmean = 640.0\nstd = 5.0\n";

fn mc(samples: u64, head: &str) -> String {
    format!("{PAPER}\n[montecarlo]\nsamples = {samples}\n{head}{MASS_UNIFORM}")
}

fn err(text: &str) -> ConfigError {
    Campaign::from_toml(text, "c.toml").expect_err("the campaign must be refused")
}

/// 1-based (line, col) of `needle` in `text`.
fn pos(text: &str, needle: &str) -> (usize, usize) {
    let off = text.find(needle).expect("needle in text");
    let line = text[..off].matches('\n').count() + 1;
    (line, off - text[..off].rfind('\n').map_or(0, |i| i + 1) + 1)
}

fn num(v: &Value) -> f64 {
    match v {
        Value::Num(x) => *x,
        Value::Word(w) => panic!("a number, not {w}"),
    }
}

/// The strata (of `n` over 490 … 510 kg) of the mass column of runs `ids`, sorted. The
/// mass is the second drawn parameter in path order, so Halton's base 3.
fn mass_strata(c: &Campaign, ids: std::ops::Range<u64>, n: f64) -> Vec<u64> {
    let mut s: Vec<u64> = ids
        .map(|id| ((num(&c.run(id).values[2]) - 490.0) / 20.0 * n) as u64)
        .collect();
    s.sort_unstable();
    s
}

#[test]
fn each_sequence_stratifies_a_grid_point_and_depends_only_on_the_run_id() {
    for (head, n) in [
        ("sequence = \"lhs\"\n", 8u64),
        ("latin_hypercube = true\n", 8),
        ("sequence = \"sobol\"\n", 16),
        ("sequence = \"halton\"\n", 9),
    ] {
        let c = Campaign::from_toml(&mc(n, head), "c.toml").unwrap();
        assert_eq!(c.len(), 2 * n);
        // Both grid points (λ_t = 1, then 0.1) hold one sample in each of n strata.
        for point in 0..2 {
            let ids = point * n..(point + 1) * n;
            assert_eq!(
                mass_strata(&c, ids, n as f64),
                (0..n).collect::<Vec<_>>(),
                "{head}"
            );
        }
        let forward: Vec<_> = (0..c.len()).map(|id| c.run(id)).collect();
        for id in (0..c.len()).rev() {
            assert_eq!(c.clone().run(id), forward[id as usize], "{head}");
        }
    }
    // `lhs` and `latin_hypercube = true` are the same design, bit for bit.
    let a = Campaign::from_toml(&mc(8, "sequence = \"lhs\"\n"), "c.toml").unwrap();
    let b = Campaign::from_toml(&mc(8, "latin_hypercube = true\n"), "c.toml").unwrap();
    assert!((0..16).all(|id| a.run(id) == b.run(id)));
}

#[test]
fn random_stays_the_default_bit_for_bit() {
    let a = Campaign::from_toml(&mc(8, ""), "c.toml").unwrap();
    let b = Campaign::from_toml(&mc(8, "sequence = \"random\"\n"), "c.toml").unwrap();
    assert!((0..16).all(|id| a.run(id) == b.run(id)));
}

#[test]
fn unknown_sequence() {
    let t = mc(8, "sequence = \"niederreiter\"\n");
    let e = err(&t);
    assert_eq!(e.line, pos(&t, "sequence").0, "{e}");
    assert!(e.message.contains("niederreiter"), "{e}");
    for word in ["random", "lhs", "sobol", "halton"] {
        assert!(e.message.contains(word), "{e}");
    }
}

#[test]
fn latin_hypercube_with_another_sequence() {
    let t = mc(8, "latin_hypercube = true\nsequence = \"sobol\"\n");
    let e = err(&t);
    assert_eq!((e.line, e.col), pos(&t, "\"sobol\""), "{e}");
    assert!(
        e.message
            .contains("latin_hypercube = true asks for sequence = \"lhs\""),
        "{e}"
    );
}

#[test]
fn too_many_sobol_samples() {
    let t = mc(65_537, "sequence = \"sobol\"\n").replace("[1.0, 0.1]", "[1.0]");
    let e = err(&t);
    assert_eq!((e.line, e.col), pos(&t, "65537"), "{e}");
    assert!(e.message.contains("at most 65536 samples"), "{e}");
}

/// The built testbed's quantities of issue 22's list that the registry has: the
/// pendulums, the air bearing, the test-mass placements and the model's control period.
#[test]
fn built_marks_the_testbed_as_a_workshop_makes_it() {
    let built: Vec<&str> = registry::built_paths().collect();
    let mut want = vec!["model.period_s"];
    for i in 1..=2 {
        for f in ["x_m", "y_m", "axis_angle_deg"] {
            want.push(Box::leak(
                format!("prototype.test_mass.{i}.{f}").into_boxed_str(),
            ));
        }
    }
    want.extend([
        "testbed.pendulum_mass_kg",
        "testbed.com_distance_m",
        "testbed.bar_length_m",
        "testbed.stiffness_error_ppm",
        "testbed.damping_n_s_per_m",
        "testbed.damping_rot_n_m_s_per_rad",
    ]);
    for w in &want {
        assert!(built.contains(w), "{w} is not marked built");
    }
    for not in [
        "scaling.lambda_t",
        "controller.kp_x",
        "noise.seed",
        "testbed.gravity_m_per_s2",
    ] {
        assert!(!built.contains(&not), "{not} is marked built");
    }
}

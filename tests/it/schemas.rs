//! The committed column documents in `schemas/` are renderings of the code's layouts.
//! Regenerate them with `DFSIM_BLESS=1 cargo test --test it schemas::`.

use dfsim::dataset::{AXIS_PLACEHOLDER, metrics_layout_for, trajectories_layout};
use dfsim::output::{layout_json, layout_markdown};

fn check(path: &str, rendered: String) {
    if std::env::var_os("DFSIM_BLESS").is_some() {
        std::fs::write(path, &rendered).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == rendered,
        "{path} is out of date with the code; regenerate it with `DFSIM_BLESS=1 cargo test --test it schemas::`"
    );
}

#[test]
fn column_documents_match_the_layouts() {
    let metrics = metrics_layout_for(&[(AXIS_PLACEHOLDER, false)], Some(&[[0.01, 0.1]]), true);
    check("schemas/metrics.json", layout_json(&metrics, "metrics"));
    let invariant = dfsim::metrics::OK_ROW_INVARIANT_MD;
    check(
        "schemas/metrics.md",
        layout_markdown(&metrics, "metrics") + invariant,
    );
    let traj = trajectories_layout();
    check(
        "schemas/trajectories.json",
        layout_json(&traj, "trajectories"),
    );
    check(
        "schemas/trajectories.md",
        layout_markdown(&traj, "trajectories"),
    );
}

/// The campaign shape of the committed documents, and a richer one: two axes (one of
/// words), two noise bands, a testbed.
fn shapes() -> [dfsim::dataset::Expanded<dfsim::dataset::MetricValue>; 2] {
    use dfsim::dataset::metrics_columns_for;
    [
        metrics_columns_for(&[(AXIS_PLACEHOLDER, false)], Some(&[[0.01, 0.1]]), true),
        metrics_columns_for(
            &[("scaling.lambda_t", false), ("noise.pairing", true)],
            Some(&[[0.01, 0.1], [0.1, 1.0]]),
            true,
        ),
    ]
}

#[test]
fn the_registry_drives_schema_documents_tolerances_and_report() {
    use dfsim::dataset::columns::declarations;
    use dfsim::dataset::{METRICS, TIMING_COLUMNS, ToleranceClass};
    use dfsim::golden::tolerance::{Rule, Tolerances, class_rule};

    // The committed document lists the Parquet schema's columns, in order, with the
    // same types and nullability, and a description (and a unit where one applies).
    let [documented, rich] = shapes();
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("schemas/metrics.json").unwrap()).unwrap();
    let doc = doc["columns"].as_array().unwrap();
    let fields = documented.layout.schema().fields();
    assert_eq!(doc.len(), fields.len());
    let markdown = std::fs::read_to_string("schemas/metrics.md").unwrap();
    for ((d, f), c) in doc.iter().zip(fields).zip(documented.layout.columns()) {
        assert_eq!(d["name"], f.name().as_str());
        assert_eq!(d["arrow_type"], f.data_type().to_string().as_str());
        assert_eq!(d["nullable"], f.is_nullable());
        assert!(!c.doc.is_empty(), "{} has no doc", c.name);
        assert!(
            markdown.contains(&format!("| `{}` |", c.name)),
            "{} missing from schemas/metrics.md",
            c.name
        );
        if c.kind == dfsim::output::ColumnKind::F64 && !c.name.starts_with("axis_") {
            assert!(c.unit.is_some(), "{} has no unit", c.name);
        }
    }

    // Every column, whatever the campaign, has a default tolerance from its declaration,
    // not the catch-all kept for older datasets; the timing columns are its Timing ones.
    let defaults = Tolerances::new(Vec::new());
    for e in [&documented, &rich] {
        assert_eq!(e.layout.len(), e.readers.len());
        assert_eq!(e.layout.len(), e.classes.len());
        for (c, &class) in e.layout.columns().iter().zip(&e.classes) {
            let rule = defaults.rule_for(&c.name);
            assert_ne!(rule.pattern, "*", "{} has no declared tolerance", c.name);
            let declared = Rule::parse(&format!("x: {}", class_rule(class)), "t").unwrap();
            assert_eq!(rule.tolerance, declared.tolerance, "{}", c.name);
        }
        let timing: Vec<&str> = (e.layout.columns().iter().zip(&e.classes))
            .filter(|(_, class)| **class == ToleranceClass::Timing)
            .map(|(c, _)| c.name.as_str())
            .collect();
        assert_eq!(timing, TIMING_COLUMNS);
    }
    let names: Vec<&str> = rich
        .layout
        .columns()
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    for n in [
        "axis_scaling_lambda_t",
        "axis_noise_pairing",
        "asd_ratio_x2_band1",
        "fidelity",
    ] {
        assert!(names.contains(&n), "{n} not in {names:?}");
    }
    let word_axis = rich.layout.position("axis_noise_pairing").unwrap();
    assert_eq!(
        rich.layout.columns()[word_axis].kind,
        dfsim::output::ColumnKind::Utf8Dict
    );

    // Every declaration appears in the layout, and the report draws the labelled ones.
    for d in declarations(METRICS) {
        let pattern = d.pattern();
        assert!(
            names
                .iter()
                .any(|n| dfsim::golden::tolerance::glob_match(&pattern, n)),
            "{pattern} expands to no column"
        );
    }
    let drawn: Vec<String> = dfsim::dataset::metrics::distributions()
        .map(|c| c.pattern())
        .collect();
    assert_eq!(drawn, ["nrmse_*", "max_err_*"]);
}

//! The committed column documents in `schemas/` are renderings of the code's layouts.
//! Regenerate them with `DFSIM_BLESS=1 cargo test --test schemas`.

use dfsim::dataset::{AXIS_PLACEHOLDER, metrics_layout_for, trajectories_layout};
use dfsim::output::{layout_json, layout_markdown};

fn check(path: &str, rendered: String) {
    if std::env::var_os("DFSIM_BLESS").is_some() {
        std::fs::write(path, &rendered).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == rendered,
        "{path} is out of date with the code; regenerate it with `DFSIM_BLESS=1 cargo test --test schemas`"
    );
}

#[test]
fn column_documents_match_the_layouts() {
    let metrics = metrics_layout_for(&[(AXIS_PLACEHOLDER, false)], Some(&[[0.01, 0.1]]), true);
    check("schemas/metrics.json", layout_json(&metrics, "metrics"));
    check("schemas/metrics.md", layout_markdown(&metrics, "metrics"));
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

//! Measured runs: the format's checks, `replay` against known answers, and the testbed's
//! as-built parameters (per-pendulum stiffness error, thrust efficiency, sensor delay).

use crate::common::bin;
use dfsim::campaign::Campaign;
use dfsim::engine::CampaignSetup;
use dfsim::measured::{self, MeasuredError, MeasuredSpec};
use std::path::{Path, PathBuf};

fn load(path: &str) -> Campaign {
    Campaign::from_toml(&std::fs::read_to_string(path).unwrap(), path).unwrap()
}

/// The model side of `campaign`'s run `run_id` as dfsim simulates it, every `every`-th
/// step, written in the measured format's SI columns.
fn measurement(campaign: &Campaign, run_id: u64, every: usize, path: &Path) -> PathBuf {
    let params = campaign.params(&campaign.run(run_id));
    let (_, traj) = measured::replay::simulate(campaign, &params).unwrap();
    let mut csv = String::from("t_s,x_m,y_m,phi_rad,x1_m,x2_m\n");
    for k in (0..traj.model_t_s.len()).step_by(every) {
        let m = traj.model[k];
        // `{}` prints the shortest text that reads back to the same f64.
        csv += &format!(
            "{},{},{},{},{},{}\n",
            traj.model_t_s[k], m[0], m[1], m[2], m[3], m[4]
        );
    }
    std::fs::write(path, csv).unwrap();
    path.to_path_buf()
}

/// Replay of an exact measurement of the ideal model gives the simulated pair's metrics,
/// which for a complete scale model are round-off (the paper's Group 2, λ_t = 0.1).
#[test]
fn replay_of_a_noise_free_measurement_of_the_ideal_model_is_similar_to_round_off() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = load("campaigns/paper.toml");
    let file = measurement(&campaign, 1, 1, &dir.path().join("exact.csv"));
    let spec = MeasuredSpec::default();
    let run = measured::read_run(&file, &spec).unwrap();
    let rows = measured::replay(&campaign, &spec, &[run], 1).unwrap();
    let simulated = dfsim::engine::batch::run_one(&campaign, campaign.run(1));
    for c in 0..5 {
        let (r, s) = (
            rows[0].record.result.metrics[c],
            simulated.result.metrics[c],
        );
        assert!(r.nrmse < 1e-12 && r.max_err < 1e-12, "channel {c}: {r:?}");
        assert_eq!(r.nrmse.to_bits(), s.nrmse.to_bits(), "channel {c}");
        assert_eq!(
            rows[0].interp_bound[c], 0.0,
            "samples on the grid are read as is"
        );
    }
}

/// A measurement sampled ten times more coarsely than the homologous grid is interpolated:
/// the reported bound covers the error it makes (the model is otherwise exact, so the
/// whole max_err is interpolation), and is within an order of magnitude of it.
#[test]
fn the_interpolation_bound_covers_the_error_of_a_coarse_measurement() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = load("campaigns/paper.toml");
    let file = measurement(&campaign, 1, 10, &dir.path().join("coarse.csv"));
    let spec = MeasuredSpec::default();
    let run = measured::read_run(&file, &spec).unwrap();
    let rows = measured::replay(&campaign, &spec, &[run], 1).unwrap();
    let m = &rows[0].record.result.metrics;
    for (c, (m, &bound)) in m.iter().zip(&rows[0].interp_bound).enumerate() {
        let err = m.max_err * m.peak_prototype;
        assert!(err <= bound, "channel {c}: error {err:e} > bound {bound:e}");
        assert!(
            bound <= 10.0 * err,
            "channel {c}: bound {bound:e} ≫ error {err:e}"
        );
    }
}

/// Through the binary: rows with `source = measured`, deterministic across threads, and a
/// folder `dfsim plot` draws.
#[test]
fn replay_writes_a_results_folder_that_plot_draws() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = load("campaigns/paper.toml");
    let a = measurement(&campaign, 1, 1, &dir.path().join("a.csv"));
    let b = measurement(&campaign, 1, 5, &dir.path().join("b.csv"));
    let mut metrics = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("rep{threads}"));
        let st = std::process::Command::new(bin())
            .args(["replay", "campaigns/paper.toml"])
            .args([&a, &b])
            .args(["--run", "1", "--threads", threads, "--quiet", "--out"])
            .arg(&out)
            .status()
            .unwrap();
        assert!(st.success());
        let batch = crate::common::read_sorted(&out.join("metrics"));
        let source = batch.column_by_name("source").expect("a source column");
        let source = arrow_array::cast::AsArray::as_dictionary::<arrow_array::types::Int32Type>(
            source.as_ref(),
        );
        assert_eq!(source.len(), 2);
        let values = arrow_array::cast::AsArray::as_string::<i32>(source.values().as_ref());
        assert!(values.iter().all(|v| v == Some("measured")));
        let nrmse = batch.column_by_name("nrmse_x").unwrap();
        metrics.push(
            arrow_array::cast::AsArray::as_primitive::<arrow_array::types::Float64Type>(
                nrmse.as_ref(),
            )
            .values()
            .to_vec(),
        );
        let png = dir.path().join(format!("plot{threads}.png"));
        let st = std::process::Command::new(bin())
            .args(["plot", "--quiet", "--run", "1", "--out"])
            .arg(&png)
            .arg(&out)
            .status()
            .unwrap();
        assert!(st.success() && png.exists());
    }
    assert_eq!(metrics[0], metrics[1], "the same rows with 1 and 2 threads");
}

/// Reads `csv` (written to a temporary file) under `spec`.
fn read(csv: &str, spec: &MeasuredSpec) -> Result<measured::MeasuredRun, MeasuredError> {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.csv");
    std::fs::write(&file, csv).unwrap();
    measured::read_run(&file, spec)
}

#[test]
fn a_file_without_its_time_column_is_refused_naming_it() {
    let e = read("time,x_m\n0,1\n", &MeasuredSpec::default()).unwrap_err();
    assert!(matches!(&e, MeasuredError::MissingColumn { column, .. } if column == "t_s"));
    assert!(e.to_string().contains("run.csv") && e.to_string().contains("time, x_m"));
}

#[test]
fn a_file_with_fewer_than_two_samples_is_refused() {
    let e = read("t_s,x_m\n0,0\n", &MeasuredSpec::default()).unwrap_err();
    assert!(
        matches!(&e, MeasuredError::Malformed { row: 1, column, .. } if column == "t_s"),
        "{e}"
    );
}

#[test]
fn time_that_goes_back_is_refused_at_its_row() {
    let e = read("t_s,x_m\n0,0\n1,0\n1,0\n", &MeasuredSpec::default()).unwrap_err();
    assert!(
        matches!(&e, MeasuredError::NotMonotone { row: 3, column, .. } if column == "t_s"),
        "{e}"
    );
}

#[test]
fn a_nan_or_an_empty_cell_is_refused_at_its_row_and_column() {
    let e = read("t_s,x_m,y_m\n0,0,0\n1,nan,0\n", &MeasuredSpec::default()).unwrap_err();
    assert!(matches!(&e, MeasuredError::NotFinite { row: 2, column, .. } if column == "x_m"));
    let e = read(
        "t_s,x_m,y_m\n0,0,0\n1,0,\n2,0,0\n",
        &MeasuredSpec::default(),
    )
    .unwrap_err();
    assert!(matches!(&e, MeasuredError::NotFinite { row: 2, column, .. } if column == "y_m"));
}

#[test]
fn a_column_named_in_another_unit_is_refused_with_the_mapping_to_give() {
    let e = read("t_s,x_mm\n0,0\n1,0\n", &MeasuredSpec::default()).unwrap_err();
    assert!(
        matches!(&e, MeasuredError::WrongUnit { unit, key, .. } if unit == "mm" && key == "x_m")
    );
    assert!(
        e.to_string()
            .contains("x_m = { column = \"x_mm\", unit = \"mm\" }"),
        "{e}"
    );
}

#[test]
fn an_unknown_unit_or_one_of_another_dimension_is_refused_at_file_line_col() {
    let toml = "[campaign]\nname = \"c\"\n\n[measured.columns]\nx_m = { unit = \"rad\" }\n";
    let e = MeasuredSpec::from_campaign_toml(toml, "c.toml").unwrap_err();
    assert_eq!((e.file.as_str(), e.line), ("c.toml", 4), "{e}");
    assert!(
        e.message.contains("unknown unit 'rad'") && e.message.contains("mm"),
        "{e}"
    );
    let toml = "[measured.columns]\nspeed_m = { unit = \"m\" }\n";
    let e = MeasuredSpec::from_campaign_toml(toml, "c.toml").unwrap_err();
    assert!(e.message.contains("no quantity 'speed_m'"), "{e}");
}

#[test]
fn mapped_columns_are_read_in_their_units_from_the_start() {
    let toml = "[measured]\nstart = 500.0\n[measured.columns]\n\
                t_s = { column = \"time\", unit = \"ms\" }\n\
                x1_m = { column = \"p1\", unit = \"um\" }\n";
    let spec = MeasuredSpec::from_campaign_toml(toml, "c.toml").unwrap();
    let run = read("time,p1\n0,1\n500,2\n1500,3\n", &spec).unwrap();
    assert_eq!(run.t_s, vec![-0.5, 0.0, 1.0]);
    assert_eq!(run.coords[3], Some(vec![1e-6, 2e-6, 3e-6]));
    assert!(run.coords[0].is_none());
}

#[test]
fn a_run_shorter_than_the_homologous_window_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = load("campaigns/paper.toml");
    // Run 1 compares λ_t · 100 s = 10 s of model time; this file stops at 9 s.
    let file = dir.path().join("short.csv");
    std::fs::write(&file, "t_s,x_m\n0,0\n9,0\n").unwrap();
    let spec = MeasuredSpec::default();
    let run = measured::read_run(&file, &spec).unwrap();
    let e = measured::replay(&campaign, &spec, &[run], 1).unwrap_err();
    assert!(
        matches!(e, MeasuredError::TooShort { last_s, needed_s, .. } if last_s == 9.0 && (needed_s - 10.0).abs() < 1e-12),
        "{e}"
    );
    let out = std::process::Command::new(bin())
        .args(["replay", "campaigns/paper.toml", "--run", "1", "--out"])
        .arg(dir.path().join("o"))
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("short.csv") && err.contains("column t_s"),
        "{err}"
    );
}

#[test]
fn the_committed_measured_schema_matches_the_types() {
    let path = "schemas/measured.schema.json";
    let rendered = measured::json_schema();
    if std::env::var_os("DFSIM_BLESS").is_some() {
        std::fs::write(path, &rendered).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == rendered,
        "{path} is out of date; regenerate it with `DFSIM_BLESS=1 cargo test --test it measured::`"
    );
}

#[test]
fn the_example_campaign_reads_the_example_run() {
    let path = "examples/measured/campaign.toml";
    let text = std::fs::read_to_string(path).unwrap();
    let campaign = Campaign::from_toml(&text, path).unwrap();
    let spec = MeasuredSpec::from_campaign_toml(&text, path).unwrap();
    let run = measured::read_run(Path::new("examples/measured/run.csv"), &spec).unwrap();
    let rows = measured::replay(&campaign, &spec, &[run], 0).unwrap();
    assert!(
        rows[0].record.result.metrics[..5]
            .iter()
            .all(|m| m.nrmse.is_finite())
    );
}

/// Parameters of the testbed campaign's run with the ideal model (Group 1), for the
/// as-built parameters' tests.
fn testbed_params(campaign: &Campaign) -> dfsim::campaign::Params {
    let id = (0..campaign.len())
        .find(|&i| {
            let p = campaign.params(&campaign.run(i));
            let t = p.testbed.unwrap();
            p.lambda[3] == 1.0
                && t.fidelity == dfsim::testbed::Fidelity::Ideal
                && t.stiffness_error_ppm == 0.0
                && t.damping_n_s_per_m == 0.0
                && t.pendulum_mass_kg == 0.5
        })
        .unwrap();
    campaign.params(&campaign.run(id))
}

/// Each pendulum's own error adds to the shared one: +8 ppm on pendulum 1 alone is the
/// shared +8 ppm on pendulum 1 and nothing on pendulum 2.
#[test]
fn a_per_pendulum_stiffness_error_offsets_only_its_pendulum() {
    let campaign = load("campaigns/testbed.toml");
    let base = testbed_params(&campaign);
    let k = |p: &dfsim::campaign::Params| {
        let s = campaign.setup_params(p).unwrap().testbed.unwrap();
        s.testbed.pendulums().map(|p| p.shaft_stiffness_n_m_per_rad)
    };
    let mut own = base.clone();
    own.set_value(
        "testbed.stiffness_error_ppm_1",
        &dfsim::campaign::Value::Num(8.0),
    )
    .unwrap();
    let mut shared = base.clone();
    shared.set("testbed.stiffness_error_ppm", 8.0);
    assert_eq!(k(&own)[0], k(&shared)[0]);
    assert_eq!(k(&own)[1], k(&base)[1]);
    assert_ne!(k(&own)[0], k(&base)[0]);
}

/// The QP allocation is positively homogeneous (T(η u) = η T(u) while no thruster
/// saturates), so a testbed delivering η times its command behaves as one with η times
/// the model gains: the two trajectories agree to round-off.
#[test]
fn a_thrust_efficiency_acts_as_scaled_model_gains() {
    let campaign = load("campaigns/testbed.toml");
    let base = testbed_params(&campaign);
    let eta = 0.8;
    let mut weak = base.clone();
    weak.set("testbed.thrust_efficiency", eta);
    let mut gains = base.clone();
    for k in ["kp", "ki", "kd"] {
        for a in ["x", "y", "phi"] {
            let path = format!("model.{k}_{a}");
            let law = base.law_value(&path).unwrap();
            assert!(gains.set(&path, eta * law));
        }
    }
    let traj = |p: &dfsim::campaign::Params| measured::replay::simulate(&campaign, p).unwrap().1;
    let (a, b) = (traj(&weak), traj(&gains));
    let peak = |t: &dfsim::sim::Trajectory, c: usize| {
        t.model.iter().map(|m| m[c].abs()).fold(0.0, f64::max)
    };
    for c in 0..5 {
        let worst = (a.model.iter().zip(&b.model))
            .map(|(x, y)| (x[c] - y[c]).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-9 * peak(&b, c), "channel {c}: {worst:e}");
    }
    let base_traj = traj(&base);
    assert!(peak(&a, 0) != peak(&base_traj, 0), "η changes the run");
}

/// A sensor delay of zero is the design; a delay changes the run, continuously, and one
/// longer than the run is refused.
#[test]
fn a_sensor_delay_changes_the_run_continuously_and_is_bounded_by_its_length() {
    let campaign = load("campaigns/testbed.toml");
    let base = testbed_params(&campaign);
    let traj = |d: f64| {
        let mut p = base.clone();
        p.set("testbed.sensor_delay_s", d);
        measured::replay::simulate(&campaign, &p).map(|(_, t)| t)
    };
    let zero = traj(0.0).unwrap();
    let diff = |t: &dfsim::sim::Trajectory| {
        (t.model.iter().zip(&zero.model))
            .map(|(x, y)| (x[3] - y[3]).abs())
            .fold(0.0, f64::max)
    };
    let (small, large) = (diff(&traj(1e-4).unwrap()), diff(&traj(1e-2).unwrap()));
    assert!(small > 0.0 && small < large, "{small:e} {large:e}");
    // Linear in the delay to first order: 100× the delay, about 100× the change.
    assert!((large / small - 100.0).abs() < 30.0, "{}", large / small);
    assert!(traj(1e6).is_err());
}

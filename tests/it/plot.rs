//! Figures and reports drawn from a real campaign: a shortened `campaigns/smoke.toml` run
//! through the binary, read back from its Parquet datasets.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use assert_cmd::Command;
use dfsim::plot::{
    self, ComparisonMode, ComparisonOptions, MetricsExt, PlotError, ReportOptions, read_metrics,
    read_trajectory,
};

/// The smoke campaign cut to 5 s, written once for every test of this file.
fn dataset() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, dir) = DIR.get_or_init(|| {
        let tmp = tempfile::tempdir().expect("temp dir");
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns/smoke.toml"),
        )
        .expect("smoke campaign");
        assert!(
            text.contains("duration_s = 30.0"),
            "smoke.toml's [sim] changed"
        );
        let campaign = tmp.path().join("smoke.toml");
        std::fs::write(
            &campaign,
            text.replace("duration_s = 30.0", "duration_s = 5.0"),
        )
        .expect("write campaign");
        let out = tmp.path().join("out");
        Command::cargo_bin("dfsim")
            .expect("binary")
            .arg("run")
            .arg(&campaign)
            .arg("--out")
            .arg(&out)
            .args(["--trajectories", "--quiet"])
            .assert()
            .success();
        (tmp, out)
    });
    dir
}

/// The run with λ_t = 0.1 (Group 2's time scale): normalized time in the figure.
fn group2_run() -> u64 {
    let m = read_metrics(&dataset().join("metrics")).expect("metrics");
    let lt = m.numeric("lambda_t").expect("lambda_t");
    let ids = m.run_ids();
    ids[lt.iter().position(|&v| v == 0.1).expect("a λ_t = 0.1 run")]
}

#[test]
fn trajectory_reads_back_both_sides_of_one_run_only() {
    let run = read_trajectory(&dataset().join("trajectories"), group2_run()).expect("read");
    assert!(run.prototype.len() > 100);
    assert_eq!(run.prototype.len(), run.model.len());
    assert!(run.prototype.t_s.windows(2).all(|w| w[0] <= w[1]));
    // The model ran λ_t = 0.1 times as long on its own clock.
    let end = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let ratio = end(&run.model.raw_t_s) / end(&run.prototype.t_s);
    assert!((ratio - 0.1).abs() < 1e-9, "raw time ratio {ratio}");
}

const BLUE: [u8; 3] = [31, 86, 180];
const RED: [u8; 3] = [214, 39, 40];

fn near(p: &image::Rgb<u8>, c: [u8; 3]) -> bool {
    p.0.iter()
        .zip(c)
        .all(|(a, b)| (i32::from(*a) - i32::from(b)).abs() < 40)
}

#[test]
fn png_has_the_expected_size_and_both_curves_in_every_panel() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g2.png");
    let options = ComparisonOptions::default();
    plot::plot_run(dataset(), group2_run(), &out, &options).expect("plot");
    let img = image::open(&out).expect("decode PNG").to_rgb8();
    let (w, h) = options.size();
    assert_eq!(img.dimensions(), (w, h));
    // Layout of comparison.rs: a 70 px title, then per column a 36 px header and five
    // equal panels.
    let (title, header) = (70, 36);
    let columns = 2;
    let panel_h = (h - title - header) / 5;
    for col in 0..columns {
        let x0 = col * w / columns;
        for panel in 0..5 {
            let y0 = title + header + panel * panel_h;
            let (mut blue, mut red) = (0, 0);
            for y in y0..y0 + panel_h {
                for x in x0..x0 + w / columns {
                    let p = img.get_pixel(x, y);
                    blue += usize::from(near(p, BLUE));
                    red += usize::from(near(p, RED));
                }
            }
            assert!(
                blue > 100 && red > 100,
                "column {col} panel {panel}: {blue} blue and {red} red pixels"
            );
        }
    }
}

#[test]
fn svg_has_ten_panels_units_and_normalized_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g2.svg");
    plot::plot_run(dataset(), group2_run(), &out, &ComparisonOptions::default()).unwrap();
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    for text in [
        "λ_t = 0.1",
        "normalized time t/T",
        "prototype",
        "model scaled up",
        "φ (",
    ] {
        assert!(svg.contains(text), "no '{text}' in the SVG");
    }
    assert!(
        svg.contains("(nm)") || svg.contains("(µm)"),
        "no SI prefix on x"
    );
    let paths = svg.matches("<polyline").count() + svg.matches("<path").count();
    assert!(paths >= 10, "{paths} lines");
}

#[test]
fn one_column_modes_are_narrower() {
    let dir = tempfile::tempdir().unwrap();
    for mode in [ComparisonMode::Raw, ComparisonMode::Scaled] {
        let out = dir.path().join("one.png");
        let options = ComparisonOptions { mode, size: None };
        plot::plot_run(dataset(), 0, &out, &options).unwrap();
        let img = image::open(&out).unwrap();
        assert_eq!((img.width(), img.height()), options.size());
        assert!(options.size().0 < ComparisonOptions::default().size().0);
    }
}

#[test]
fn malformed_requests_give_specific_errors() {
    let dir = tempfile::tempdir().unwrap();
    let o = ComparisonOptions::default();
    let e = plot::plot_run(dataset(), 0, &dir.path().join("a.jpg"), &o).unwrap_err();
    assert!(matches!(e, PlotError::UnknownFormat { .. }), "{e}");
    let e = plot::plot_run(dataset(), 999, &dir.path().join("a.png"), &o).unwrap_err();
    assert!(matches!(e, PlotError::NoSuchRun { run_id: 999, .. }), "{e}");
    let e = plot::plot_run(dir.path(), 0, &dir.path().join("a.png"), &o).unwrap_err();
    assert!(matches!(e, PlotError::EmptyDataset { .. }), "{e}");
    let options = ReportOptions {
        heat_x: "axis_nope".into(),
        ..ReportOptions::default()
    };
    let e = plot::write_report(dataset(), Some(&dir.path().join("r.html")), &options).unwrap_err();
    match e {
        PlotError::Column { column, known, .. } => {
            assert_eq!(column, "axis_nope");
            assert!(known.iter().any(|k| k == "axis_controller_gain_scale"));
        }
        e => panic!("unexpected {e}"),
    }
}

#[test]
fn report_is_one_self_contained_html_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report.html");
    let options = ReportOptions {
        heat_x: "axis_controller_gain_scale".into(),
        heat_y: "axis_scaling_lambda_t".into(),
        ..ReportOptions::default()
    };
    let written = plot::write_report(dataset(), Some(&out), &options).unwrap();
    assert_eq!(written, out);
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    // Heat map, two CDFs, nothing fetched.
    assert_eq!(html.matches("<svg").count(), 3);
    for forbidden in ["<script", "<link", "<img", "<iframe", "@import", "url("] {
        assert!(!html.contains(forbidden), "the report contains {forbidden}");
    }
    let outside = html
        .match_indices("http")
        .filter(|(i, _)| !html[*i..].starts_with("http://www.w3.org/"))
        .count();
    assert_eq!(outside, 0, "the report refers to the network");
    for text in [
        "Campaign <em>smoke</em>",
        "Runs per status",
        "Best 10",
        "Worst 10",
    ] {
        assert!(html.contains(text), "no '{text}'");
    }
    assert!(html.contains("<td class=\"l\">ok</td><td>18</td>"));
    assert!(!html.contains("ARROW:schema"));
}

#[test]
fn cli_plot_and_report_write_their_files() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("run0.svg");
    Command::cargo_bin("dfsim")
        .unwrap()
        .arg("plot")
        .arg(dataset())
        .args(["--run", "0", "--mode", "raw", "--out"])
        .arg(&svg)
        .assert()
        .success();
    assert!(
        std::fs::read_to_string(&svg)
            .unwrap()
            .contains("model (as it ran)")
    );
    let html = dir.path().join("r.html");
    Command::cargo_bin("dfsim")
        .unwrap()
        .arg("report")
        .arg(dataset())
        .args(["--heat", "axis_controller_gain_scale", "lambda_t", "--out"])
        .arg(&html)
        .assert()
        .success();
    assert!(
        std::fs::read_to_string(&html)
            .unwrap()
            .contains("axis_controller_gain_scale")
    );
    // --quiet: the files are written, and nothing but errors is printed.
    let quiet_html = dir.path().join("q.html");
    Command::cargo_bin("dfsim")
        .unwrap()
        .arg("report")
        .arg(dataset())
        .arg("--quiet")
        .arg("--out")
        .arg(&quiet_html)
        .assert()
        .success()
        .stderr("");
    assert!(quiet_html.exists());
    let quiet_svg = dir.path().join("q.svg");
    Command::cargo_bin("dfsim")
        .unwrap()
        .arg("plot")
        .arg(dataset())
        .args(["--run", "0", "--quiet", "--out"])
        .arg(&quiet_svg)
        .assert()
        .success()
        .stderr("");
    assert!(quiet_svg.exists());
    Command::cargo_bin("dfsim")
        .unwrap()
        .arg("plot")
        .arg(dataset())
        .args(["--run", "0", "--out", "figure.jpg"])
        .assert()
        .code(2);
}

/// `campaigns/noise.toml` cut to one noise seed: λ_t ∈ {1, 0.1} × homologous/independent,
/// 100 s at Δt' = 0.01 s, written once for the ASD tests.
fn noise_dataset() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, dir) = DIR.get_or_init(|| {
        let tmp = tempfile::tempdir().expect("temp dir");
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns/noise.toml"),
        )
        .expect("noise campaign");
        let seeds =
            "values = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]";
        assert!(text.contains(seeds), "noise.toml's seed axis changed");
        let campaign = tmp.path().join("noise.toml");
        std::fs::write(&campaign, text.replace(seeds, "values = [0]")).expect("write campaign");
        let out = tmp.path().join("out");
        Command::cargo_bin("dfsim")
            .expect("binary")
            .arg("run")
            .arg(&campaign)
            .arg("--out")
            .arg(&out)
            .args(["--trajectories", "--quiet"])
            .assert()
            .success();
        (tmp, out)
    });
    dir
}

/// The noise run with λ_t = `lambda_t` and noise pairing `pairing`.
fn noise_run(lambda_t: f64, pairing: &str) -> u64 {
    let m = read_metrics(&noise_dataset().join("metrics")).expect("metrics");
    let lt = m.numeric("lambda_t").expect("lambda_t");
    let pairings = m.text("noise_pairing").expect("noise_pairing");
    let row = (0..m.rows())
        .find(|&r| lt[r] == lambda_t && pairings[r].as_deref() == Some(pairing))
        .expect("such a run");
    m.run_ids()[row]
}

#[test]
fn cli_plot_of_a_noise_run_also_writes_the_asd_figure_with_both_curves_in_every_panel() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.png");
    let run = noise_run(1.0, "independent");
    let assert = Command::cargo_bin("dfsim")
        .unwrap()
        .arg("plot")
        .arg(noise_dataset())
        .args(["--run", &run.to_string(), "--out"])
        .arg(&out)
        .assert()
        .success();
    let stderr = String::from_utf8_lossy(&assert.get_output().stderr).into_owned();
    let asd = dir.path().join("run-asd.png");
    assert!(out.exists(), "no time-domain figure");
    assert!(stderr.contains("run-asd.png"), "stderr: {stderr}");
    let img = image::open(&asd).expect("decode the ASD PNG").to_rgb8();
    assert_eq!(img.dimensions(), plot::spectrum::SIZE);
    // Layout of spectrum.rs: an 84 px title, a 34 px legend header, five equal panels.
    let (w, h) = img.dimensions();
    let panel_h = (h - 84 - 34) / 5;
    for panel in 0..5 {
        let y0 = 84 + 34 + panel * panel_h;
        let (mut blue, mut red) = (0, 0);
        for y in y0 + 2..y0 + panel_h - 2 {
            for x in 0..w {
                let p = img.get_pixel(x, y);
                blue += usize::from(near(p, BLUE));
                red += usize::from(near(p, RED));
            }
        }
        assert!(
            blue > 100 && red > 100,
            "panel {panel}: {blue} blue and {red} red pixels"
        );
    }
}

#[test]
fn homologous_spectra_coincide_and_independent_ones_do_not() {
    let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
    let trajectories = noise_dataset().join("trajectories");
    for lambda_t in [1.0, 0.1] {
        let run = read_trajectory(&trajectories, noise_run(lambda_t, "homologous")).unwrap();
        let s = plot::spectrum::spectra(&run, None).expect("spectra");
        assert_eq!((s.segment_len, s.averages), (2048, 8));
        assert!((s.fs_hz - 100.0).abs() < 1e-9, "fs = {}", s.fs_hz);
        for (q, spectrum) in s.quantities.iter().enumerate() {
            assert_eq!(spectrum.freqs_hz.len(), 1024);
            assert!((spectrum.freqs_hz[0] - 100.0 / 2048.0).abs() < 1e-12);
            assert!((spectrum.freqs_hz[1023] - 50.0).abs() < 1e-9);
            // Bins more than six decades below the peak sit at the rounding floor of the
            // scaled-up series (|ΔASD| ≈ 1e-16 of the peak), where relative error means
            // nothing; everywhere else the curves are equal to 1e-9.
            let peak = spectrum.prototype.iter().copied().fold(0.0, f64::max);
            for (k, (p, m)) in spectrum.prototype.iter().zip(&spectrum.model).enumerate() {
                let f = spectrum.freqs_hz[k];
                assert!(
                    (p - m).abs() <= 1e-14 * peak,
                    "λ_t = {lambda_t}, quantity {q}, {f} Hz: {p} against {m}"
                );
                if *p > 1e-6 * peak {
                    assert!(
                        rel(*p, *m) < 1e-9,
                        "λ_t = {lambda_t}, quantity {q}, {f} Hz: relative difference {}",
                        rel(*p, *m)
                    );
                }
            }
        }
    }
    let run = read_trajectory(&trajectories, noise_run(1.0, "independent")).unwrap();
    let s = plot::spectrum::spectra(&run, None).unwrap();
    let worst = s.quantities[0]
        .prototype
        .iter()
        .zip(&s.quantities[0].model)
        .map(|(p, m)| rel(*p, *m))
        .fold(0.0, f64::max);
    assert!(
        worst > 1e-3,
        "independent noise gave equal spectra ({worst})"
    );
}

/// noise.toml's metrics use `welch_segment = 256` control periods of Ts' = 0.1 s: 25.6 s.
/// At Δt' = 0.01 s that is N = 2560 samples, (10 001 − 2560)/1280 + 1 = 6 averages, and
/// bins k/25.6 Hz for k = 1 … 1280 (Nyquist, 50 Hz).
#[test]
fn the_asd_figure_uses_the_metrics_welch_segment() {
    let trajectories = noise_dataset().join("trajectories");
    let run = read_trajectory(&trajectories, noise_run(0.1, "homologous")).unwrap();
    let s = plot::spectrum::spectra(&run, Some(256.0 * 0.1)).expect("spectra");
    assert_eq!(
        (s.segment_len, s.averages, s.metrics_segment),
        (2560, 6, true)
    );
    let f = &s.quantities[0].freqs_hz;
    assert_eq!(f.len(), 1280);
    assert!((f[0] - 1.0 / 25.6).abs() < 1e-12 && (f[1279] - 50.0).abs() < 1e-9);
    // A duration Δt' does not divide falls back to the power-of-two segment.
    let s = plot::spectrum::spectra(&run, Some(25.605)).expect("spectra");
    assert_eq!(
        (s.segment_len, s.averages, s.metrics_segment),
        (2048, 8, false)
    );
}

#[test]
fn asd_svg_names_units_pairing_seed_and_band_ratios() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("asd.svg");
    let run = noise_run(0.1, "homologous");
    plot::plot_figure(
        noise_dataset(),
        run,
        plot::FigureKind::Asd,
        &out,
        &ComparisonOptions::default(),
    )
    .expect("ASD figure");
    let svg = std::fs::read_to_string(&out).unwrap();
    for text in [
        "λ_t = 0.1",
        "homologous",
        "seed 0",
        "/√Hz)",
        "rad/√Hz)",
        "band 0: ",
        "band 1: ",
        "N = 2560, the metrics",
        "frequency f",
        "model scaled up",
    ] {
        assert!(svg.contains(text), "no '{text}' in the SVG");
    }
}

#[test]
fn a_run_without_noise_gets_no_asd_figure_and_asking_for_one_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run0.png");
    let written = plot::plot_run(dataset(), 0, &out, &ComparisonOptions::default()).unwrap();
    assert_eq!(written, vec![out.clone()]);
    assert!(!dir.path().join("run0-asd.png").exists());
    let e = plot::plot_figure(
        dataset(),
        0,
        plot::FigureKind::Asd,
        &dir.path().join("asd.png"),
        &ComparisonOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(e, PlotError::NotANoiseRun { run_id: 0, ref campaign } if campaign == "smoke"),
        "{e}"
    );
    assert!(e.to_string().contains("[noise]"), "{e}");
    assert!(!dir.path().join("asd.png").exists());
}

/// A Monte Carlo campaign of `runs` rows held in memory: a word axis, a grid axis and a
/// dispersed parameter with a value per run; nrmse_x = run_id / runs (so known quantiles).
fn monte_carlo_table(runs: usize) -> plot::MetricsTable {
    use dfsim::output::Column;
    let n = runs as f64;
    let f = |g: &dyn Fn(usize) -> f64| Column::F64((0..runs).map(|i| Some(g(i))).collect());
    let words = |g: &dyn Fn(usize) -> &'static str, dict| Column::Str {
        values: (0..runs).map(|i| Some(g(i).to_string())).collect(),
        dict,
    };
    let columns = vec![
        ("run_id", Column::U64((0..runs as u64).map(Some).collect())),
        ("campaign", words(&|_| "mc", true)),
        ("status", words(&|_| "ok", true)),
        ("lambda_t", f(&|i| if i % 2 == 0 { 0.1 } else { 1.0 })),
        ("lambda_m", f(&|_| 0.2)),
        (
            "axis_scaling_lambda_t",
            f(&|i| if i % 2 == 0 { 0.1 } else { 1.0 }),
        ),
        (
            "axis_noise_pairing",
            words(
                &|i| {
                    if i % 4 < 2 {
                        "homologous"
                    } else {
                        "independent"
                    }
                },
                true,
            ),
        ),
        (
            "axis_testbed_damping_n_s_per_m",
            f(&|i| (i as f64 + 0.5) / n),
        ),
        ("nrmse_x", f(&|i| i as f64 / n)),
        ("nrmse_y", f(&|i| 1e-15 * (1.0 + i as f64))),
        ("max_err_x", f(&|_| 0.00217)),
    ];
    plot::MetricsTable {
        names: columns.iter().map(|(n, _)| n.to_string()).collect(),
        nullable: vec![false; columns.len()],
        columns: columns.into_iter().map(|(_, c)| c).collect(),
        key_value: vec![("campaign_name".into(), "mc".into())],
    }
}

/// The bound: at most 2 MB for 10⁵ runs, whatever the campaign; the report of
/// 10⁵ runs is no bigger than that of 10³ but for the counts it prints.
#[test]
fn report_of_many_runs_is_bounded_and_summarises_dispersed_parameters() {
    let options = ReportOptions {
        heat_x: "axis_noise_pairing".into(),
        heat_y: "axis_testbed_damping_n_s_per_m".into(),
        ..ReportOptions::default()
    };
    let small = plot::report::render(&monte_carlo_table(1_000), None, &options).unwrap();
    let html = plot::report::render(&monte_carlo_table(100_000), None, &options).unwrap();
    assert!(html.len() < 2_000_000, "{} bytes", html.len());
    assert!(
        html.len() < small.len() + 20_000,
        "{} bytes for 10⁵ runs, {} for 10³",
        html.len(),
        small.len()
    );
    // The dispersed parameter: its count, range and median, never its values.
    assert!(
        html.contains("100000 distinct values in [5.000e-6, 1.0000]; q05 0.05000"),
        "no summary of the dispersed parameter"
    );
    assert!(html.contains("q50 0.5000"));
    assert!(html.contains("class=\"hist\""));
    // The word axis: its words and their runs, not "0 values"; words in the tables.
    assert!(html.contains("2 words: homologous (50000 runs), independent (50000 runs)"));
    assert!(!html.contains("0 values"));
    assert!(!html.contains("NaN"));
    assert!(html.contains("<td>independent</td>"));
    // The heat map over the words and 16 bins of the dispersed parameter.
    assert!(
        html.contains("(16 bins of 0.0625)"),
        "no binned heat-map axis"
    );
    // max_err_x is 0.00217 in every run: one value, not a spread of identical ticks.
    assert_eq!(html.matches("<svg").count(), 3);
}

#[test]
fn equal_cells_share_one_colour_and_one_tick() {
    let mut table = monte_carlo_table(400);
    let at = table.position("nrmse_x").unwrap();
    table.columns[at] = dfsim::output::Column::F64(vec![Some(0.00217); 400]);
    let map = plot::campaign::HeatMap::compute(
        &table,
        "axis_noise_pairing",
        "lambda_t",
        "nrmse_x",
        plot::campaign::Aggregate::Max,
    )
    .unwrap();
    assert_eq!(map.cells, vec![Some(0.00217); 4]);
    let svg = plot::campaign::heat_map_svg(&map, (900, 500)).unwrap();
    assert!(svg.contains("every cell equal"));
    // The value is printed once per cell and once on the colour bar (plotters writes each
    // text's content on a line of its own).
    let printed = svg.lines().filter(|l| l.trim() == "0.00217").count();
    assert_eq!(printed, 5, "{svg}");
    // One viridis colour, its middle (33, 144, 141), for the four cells and the bar; the
    // extremes (68, 1, 84) and (253, 231, 37) nowhere.
    let svg = svg.to_ascii_uppercase();
    assert!(svg.contains("#21908D"));
    assert!(!svg.contains("#440154") && !svg.contains("#FDE725"));
}

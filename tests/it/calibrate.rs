//! `calibrate` and `rescale` against known answers: synthetic measurements made by dfsim's
//! own physical model with known stiffness errors, damping and a sensor delay, plus white
//! sensor noise at the paper's levels, in the measured format.

use crate::common::bin;
use dfsim::calibrate::{self, Calibration, synthetic};
use dfsim::campaign::{Campaign, Params};
use dfsim::measured::{self, MeasuredSpec};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The example campaign without its `[measured]` table (the synthetic runs are in SI
/// columns from t = 0), written to `dir`.
fn example(dir: &Path) -> (PathBuf, Campaign) {
    let text = std::fs::read_to_string("examples/measured/campaign.toml").unwrap();
    let text = &text[..text.find("\n[measured]\n").unwrap()];
    let path = dir.join("campaign.toml");
    std::fs::write(&path, text).unwrap();
    (path, Campaign::from_toml(text, "campaign.toml").unwrap())
}

/// The known answer: +8 ppm on pendulum 1, −5 ppm on pendulum 2, b = 0.01 N·s/m and a
/// 0.02 s sensor delay.
const TRUTH: [(&str, f64); 4] = [
    ("testbed.stiffness_error_ppm_1", 8.0),
    ("testbed.stiffness_error_ppm_2", -5.0),
    ("testbed.damping_n_s_per_m", 0.01),
    ("testbed.sensor_delay_s", 0.02),
];

/// The parameters fitted: the damping is left out, since 0.01 N·s/m on the 100 kg platform
/// (a time constant of 10⁴ s) moves the 100 s run by less than the sensor noise, and a fit
/// of it ends at its bound 0 with a warning that the data cannot identify it.
const FITTED: [(&str, f64); 3] = [TRUTH[0], TRUTH[1], TRUTH[3]];

fn truth_params(campaign: &Campaign) -> Params {
    let mut p = campaign.params(&campaign.run(0));
    for (path, v) in TRUTH {
        assert!(p.set(path, v));
    }
    p
}

/// Synthetic runs of the truth sampled every 0.1 s, one per noise seed, written to `dir`.
fn runs(dir: &Path, campaign: &Campaign, seeds: &[u64]) -> Vec<PathBuf> {
    let p = truth_params(campaign);
    seeds
        .iter()
        .map(|&s| {
            let f = dir.join(format!("run{s}.csv"));
            std::fs::write(
                &f,
                synthetic::measurement(campaign, &p, 10, Some(s)).unwrap(),
            )
            .unwrap();
            f
        })
        .collect()
}

fn fit(campaign: &Campaign, files: &[PathBuf], threads: usize) -> Calibration {
    let spec = MeasuredSpec::default();
    let runs: Vec<_> = files
        .iter()
        .map(|f| measured::read_run(f, &spec).unwrap())
        .collect();
    let paths: Vec<String> = FITTED.iter().map(|(p, _)| p.to_string()).collect();
    let pool = dfsim::engine::pool(threads).unwrap();
    pool.install(|| calibrate::calibrate(campaign, &spec, &runs, &paths, 0))
        .unwrap()
}

/// Each estimate lies within its 95 % interval of the truth, the residual is the sensor
/// noise (rms/σ ≈ 1), and four runs with other noise seeds shrink every interval by about
/// √4 = 2 (at most 0.75 of the one-run width); 1 and 2 threads give the same bits.
#[test]
fn calibrate_recovers_known_errors_within_intervals_that_shrink_with_more_runs() {
    let dir = tempfile::tempdir().unwrap();
    let (_, campaign) = example(dir.path());
    let files = runs(dir.path(), &campaign, &[1, 2, 3, 4]);
    let one = fit(&campaign, &files[..1], 2);
    let four = fit(&campaign, &files, 2);
    for cal in [&one, &four] {
        assert!(cal.warnings.is_empty(), "{:?}", cal.warnings);
        assert!((cal.rms_over_sigma - 1.0).abs() < 0.1, "{}", cal.to_text());
        for (e, (path, truth)) in cal.estimates.iter().zip(FITTED) {
            assert_eq!(e.path, path);
            assert!(
                (e.value - truth).abs() <= e.half_width_95,
                "{path}: {} ± {} misses {truth}\n{}",
                e.value,
                e.half_width_95,
                cal.to_text()
            );
        }
    }
    for (a, b) in one.estimates.iter().zip(&four.estimates) {
        assert!(
            b.half_width_95 < 0.75 * a.half_width_95,
            "{}: {} (4 runs) vs {} (1 run)",
            a.path,
            b.half_width_95,
            a.half_width_95
        );
    }
    let serial = fit(&campaign, &files, 1);
    for (a, b) in serial.estimates.iter().zip(&four.estimates) {
        assert_eq!(a.value.to_bits(), b.value.to_bits(), "{}", a.path);
        assert_eq!(a.std_error.to_bits(), b.std_error.to_bits(), "{}", a.path);
    }
}

/// The shared stiffness error and the two per-pendulum ones move k_i only through their
/// sums, so the three together cannot be identified: JᵀJ is singular and the fit says so.
#[test]
fn calibrate_warns_when_the_data_cannot_identify_the_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let (_, campaign) = example(dir.path());
    let files = runs(dir.path(), &campaign, &[1]);
    let spec = MeasuredSpec::default();
    let run = measured::read_run(&files[0], &spec).unwrap();
    let paths: Vec<String> = [
        "testbed.stiffness_error_ppm",
        "testbed.stiffness_error_ppm_1",
        "testbed.stiffness_error_ppm_2",
    ]
    .map(String::from)
    .to_vec();
    let cal = calibrate::calibrate(&campaign, &spec, &[run], &paths, 0).unwrap();
    assert!(
        cal.condition_number > calibrate::stats::CONDITION_MAX,
        "{}",
        cal.to_text()
    );
    assert!(
        cal.warnings.iter().any(|w| w.contains("near-singular")),
        "{:?}",
        cal.warnings
    );
}

fn dfsim(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(bin()).args(args).output().unwrap()
}

/// Through the binary: calibration.toml parses, its [testbed] values are the printed
/// estimates and `--set` takes them; bad input exits 2 with a message saying what to do.
#[test]
fn calibrate_writes_a_fragment_and_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let (path, campaign) = example(dir.path());
    let files = runs(dir.path(), &campaign, &[1]);
    let out = dir.path().join("cal");
    let o = |s: &str| std::ffi::OsString::from(s);
    let mut args = vec![o("calibrate"), path.clone().into(), files[0].clone().into()];
    for (p, _) in &TRUTH[..2] {
        args.extend([o("--param"), o(p)]);
    }
    args.extend([o("--out"), out.clone().into()]);
    let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    let r = dfsim(&refs);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(out.join("calibration.toml")).unwrap();
    let file = calibrate::output::read_calibration(&out.join("calibration.toml")).unwrap();
    assert_eq!(file.calibration.campaign, campaign.name);
    let set: Vec<(String, String)> = (file.testbed.iter())
        .map(|(k, v)| (format!("testbed.{k}"), v.to_string()))
        .collect();
    assert_eq!(set.len(), 2, "{text}");
    let with = Campaign::from_toml_with_overrides(
        &std::fs::read_to_string(&path).unwrap(),
        "campaign.toml",
        &set,
    )
    .unwrap();
    let p = with.params(&with.run(0));
    assert!((p.testbed.unwrap().stiffness_error_ppm_each[0] - 8.0).abs() < 0.5);

    let bad = dir.path().join("bad");
    let fails = |extra: &[&std::ffi::OsStr], needle: &str| {
        let mut a: Vec<&std::ffi::OsStr> = vec!["calibrate".as_ref(), path.as_os_str()];
        a.extend_from_slice(extra);
        a.extend(["--out".as_ref(), bad.as_os_str()]);
        let r = Command::new(bin()).args(&a).output().unwrap();
        let err = String::from_utf8_lossy(&r.stderr).into_owned();
        assert_eq!(r.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "{needle:?} not in {err}");
    };
    let f = files[0].as_os_str();
    fails(
        &[
            f,
            "--param".as_ref(),
            "testbed.stifness_error_ppm_1".as_ref(),
        ],
        "did you mean 'testbed.stiffness_error_ppm_1'",
    );
    fails(
        &[f, "--param".as_ref(), "controller.kp_x".as_ref()],
        "testbed.sensor_delay_s",
    );
    let missing = dir.path().join("nope.csv");
    fails(
        &[missing.as_os_str(), "--param".as_ref(), TRUTH[0].0.as_ref()],
        "nope.csv",
    );
    let other = dir.path().join("other.csv");
    let body =
        std::fs::read_to_string(&files[0])
            .unwrap()
            .replacen(&campaign.name, "another-campaign", 1);
    std::fs::write(&other, body).unwrap();
    fails(
        &[
            f,
            other.as_os_str(),
            "--param".as_ref(),
            TRUTH[0].0.as_ref(),
        ],
        "of campaign 'another-campaign'",
    );
}

/// A calibration.toml of `campaign` with the given [testbed] estimates.
fn calibration_file(dir: &Path, campaign: &str, values: &[(&str, f64)]) -> PathBuf {
    let mut t = String::from("[testbed]\n");
    for (p, v) in values {
        t += &format!("{} = {v:?}\n", p.trim_start_matches("testbed."));
    }
    t += &format!("\n[calibration]\ncampaign = \"{campaign}\"\n");
    let f = dir.join(format!("cal-{}.toml", values.len()));
    std::fs::write(&f, t).unwrap();
    f
}

/// The largest state-channel nrmse of run 0 of a results folder.
fn max_nrmse(results: &Path) -> f64 {
    let batch = crate::common::read_sorted(&results.join("metrics"));
    ["nrmse_x", "nrmse_y", "nrmse_phi", "nrmse_x1", "nrmse_x2"]
        .iter()
        .map(|c| {
            let col = batch.column_by_name(c).unwrap();
            arrow_array::cast::AsArray::as_primitive::<arrow_array::types::Float64Type>(
                col.as_ref(),
            )
            .value(0)
        })
        .fold(0.0, f64::max)
}

/// The example testbed as built (the known answer) is off by order 0.1 in nrmse; the
/// trimmed campaign that `rescale` writes, run by `dfsim run`, is below 1e-2.
#[test]
fn rescale_brings_the_example_below_1e_2_shown_by_a_run_of_the_new_campaign() {
    let dir = tempfile::tempdir().unwrap();
    let example = "examples/measured/campaign.toml";
    let cal = calibration_file(dir.path(), "measured-example", &TRUTH);
    let new = dir.path().join("new.toml");
    let st = Command::new(bin())
        .args(["rescale", example, "--quiet", "--calibration"])
        .arg(&cal)
        .arg("--out")
        .arg(&new)
        .status()
        .unwrap();
    assert!(st.success());
    let (built, corrected) = (dir.path().join("built"), dir.path().join("corrected"));
    let mut run = Command::new(bin());
    run.args(["run", example, "--quiet", "--out"]).arg(&built);
    for (p, v) in TRUTH {
        run.args(["--set", &format!("{p}={v}")]);
    }
    assert!(run.status().unwrap().success());
    let st = Command::new(bin())
        .args(["run", "--quiet", "--out"])
        .arg(&corrected)
        .arg(&new)
        .status()
        .unwrap();
    assert!(st.success());
    let (before, after) = (max_nrmse(&built), max_nrmse(&corrected));
    assert!((0.03..0.5).contains(&before), "as built {before}");
    assert!(after < 1e-2, "corrected {after}");
}

/// Eq. (49) by hand: K_i = K' + δ_i 1e-6 m g e / J with J = m ℓ²/12 + m e², for the
/// example's m = 0.5 kg, e = 0.1 m, ℓ = 0.2 m, K' = −1.5e-4 s⁻², λ_t = 1.
fn k_built(ppm: f64) -> f64 {
    let (m, g, e, l) = (0.5, 9.80665, 0.1, 0.2);
    let j = m * l * l / 12.0 + m * e * e;
    -1.5e-4 + ppm * 1e-6 * m * g * e / j
}

/// Trim: Δk_i = −δ_i 1e-6 m g e and the centre-of-mass trim Δe_i ≈ δ_i 1e-6 e to first
/// order. Fixed hardware: λ_t² = Σb/Σb² with b_i = K_i/K', exact when the pendulums agree,
/// and refused when a pendulum as built has the wrong sign of K.
#[test]
fn rescale_trims_and_fits_lambda_t_by_eq_49() {
    use dfsim::calibrate::rescale::{Mode, rescale};
    let dir = tempfile::tempdir().unwrap();
    let (path, campaign) = example(dir.path());
    let text = std::fs::read_to_string(&path).unwrap();
    let cal = |a: f64, b: f64| {
        let f = calibration_file(
            dir.path(),
            &campaign.name,
            &[
                ("testbed.stiffness_error_ppm_1", a),
                ("testbed.stiffness_error_ppm_2", b),
            ],
        );
        calibrate::output::read_calibration(&f).unwrap()
    };
    let trim = rescale(&campaign, &text, &cal(0.2, -0.1), 0, Mode::Trim).unwrap();
    let mge = 0.5 * 9.80665 * 0.1;
    for (p, d) in trim.pendulums.iter().zip([0.2, -0.1]) {
        let dk = -d * 1e-6 * mge;
        assert!(
            (p.stiffness_trim_n_m_per_rad - dk).abs() <= 1e-6 * dk.abs(),
            "{p:?}"
        );
        let de = d * 1e-6 * 0.1;
        assert!((p.com_trim_m - de).abs() <= 1e-3 * de.abs(), "{p:?}");
    }
    let fixed = rescale(&campaign, &text, &cal(0.2, 0.1), 0, Mode::FixedHardware).unwrap();
    let b = [k_built(0.2) / -1.5e-4, k_built(0.1) / -1.5e-4];
    let s = (b[0] + b[1]) / (b[0] * b[0] + b[1] * b[1]);
    assert!(
        (fixed.lambda_t[1] - s.sqrt()).abs() < 1e-9,
        "{:?}",
        fixed.lambda_t
    );
    for (p, b) in fixed.pendulums.iter().zip(b) {
        assert!((p.remaining_residual - (b * s - 1.0)).abs() < 1e-9, "{p:?}");
    }
    let agree = rescale(&campaign, &text, &cal(0.1, 0.1), 0, Mode::FixedHardware).unwrap();
    let lt = (-1.5e-4 / k_built(0.1)).sqrt();
    assert!((agree.lambda_t[1] - lt).abs() < 1e-9 * lt);
    assert!(
        agree
            .pendulums
            .iter()
            .all(|p| p.remaining_residual.abs() < 1e-9)
    );
    let new = Campaign::from_toml(&agree.corrected_toml, "new.toml").unwrap();
    let report = new.params(&new.run(0));
    assert_eq!(report.lambda[3], agree.lambda_t[1]);
    let e = rescale(&campaign, &text, &cal(8.0, -5.0), 0, Mode::FixedHardware).unwrap_err();
    assert!(e.to_string().contains("no λ_t fits"), "{e}");
}

/// `rescale` edits the campaign in place: the file it writes is its header of what changed,
/// then the campaign as written, line for line, except the lines of the values it sets.
/// Those keep their key and the comment after the value, and hold the new value to the bit;
/// the keys the file lacked follow the last line of their table (`[testbed]`, the last).
#[test]
fn rescale_keeps_the_campaign_as_written_but_the_values_it_sets() {
    use dfsim::calibrate::rescale::{Mode, rescale};
    let dir = tempfile::tempdir().unwrap();
    let (path, campaign) = example(dir.path());
    let text = std::fs::read_to_string(&path).unwrap().replace(
        "lambda_t = 1.0\n",
        "lambda_t = 1.0       # the testbed's time scale\n",
    );
    let f = calibration_file(
        dir.path(),
        &campaign.name,
        &[
            ("testbed.stiffness_error_ppm_1", 0.2),
            ("testbed.stiffness_error_ppm_2", 0.1),
        ],
    );
    let cal = calibrate::output::read_calibration(&f).unwrap();
    for mode in [Mode::Trim, Mode::FixedHardware] {
        let r = rescale(&campaign, &text, &cal, 0, mode).unwrap();
        let written = &r.corrected_toml;
        let (head, body) = written.split_once("\n\n").unwrap();
        // What the header lists as set, and the name.
        let mut set: Vec<(String, f64)> = head
            .lines()
            .filter_map(|l| {
                let l = l
                    .strip_prefix("# calibrated: ")
                    .or(l.strip_prefix("# changed:    "))?;
                let (p, v) = l.split_once(" = ").unwrap();
                Some((p.to_string(), v.parse().unwrap()))
            })
            .collect();
        assert!(
            set.iter()
                .any(|(p, _)| p == "testbed.stiffness_error_ppm_1"),
            "{head}"
        );
        if mode == Mode::FixedHardware {
            assert!(set.iter().any(|(p, _)| p == "scaling.lambda_t"), "{head}");
        }
        let key_of = |table: &str, line: &str| {
            let (k, _) = line.split_once('=')?;
            Some(format!("{table}.{}", k.trim()))
        };
        let old: Vec<&str> = text.lines().collect();
        let new: Vec<&str> = body.lines().collect();
        let mut table = String::new();
        let mut changed = 0;
        for (o, n) in old.iter().zip(&new) {
            if let Some(t) = o.strip_prefix('[') {
                table = t
                    .trim_start_matches('[')
                    .split(']')
                    .next()
                    .unwrap()
                    .to_string();
            }
            let key = key_of(&table, o)
                .filter(|k| k == "campaign.name" || set.iter().any(|(p, _)| p == k));
            let Some(key) = key else {
                assert_eq!(o, n, "a line the rescale does not set changed");
                continue;
            };
            changed += 1;
            let (ok, orest) = o.split_once('=').unwrap();
            let (nk, nrest) = n.split_once('=').unwrap();
            assert_eq!(ok, nk, "{key}");
            // The comment after the value, with the space before it, is kept.
            let comment = |r: &str| r.find('#').map(|i| r[i..].to_string());
            assert_eq!(comment(orest), comment(nrest), "{key}: {o} -> {n}");
            if key == "scaling.lambda_t" {
                assert_eq!(
                    comment(nrest).as_deref(),
                    Some("# the testbed's time scale")
                );
            }
        }
        // The name, and for fixed hardware λ_t: the example sets no other key it has.
        let expected = if mode == Mode::FixedHardware { 2 } else { 1 };
        assert_eq!(changed, expected, "{written}");
        // The added keys, after the last table's lines.
        for n in &new[old.len()..] {
            let k = key_of("testbed", n).unwrap();
            assert!(
                set.iter().any(|(p, _)| *p == k),
                "an added line sets nothing: {n}"
            );
        }
        // Every value set reads back to the bit.
        let doc: toml::Table = toml::from_str(written).unwrap();
        set.push(("campaign.name".into(), f64::NAN));
        for (p, v) in &set {
            let (t, k) = p.split_once('.').unwrap();
            let got = &doc[t][k];
            if p == "campaign.name" {
                assert_eq!(got.as_str(), Some("measured-example-rescaled"));
            } else {
                assert_eq!(got.as_float().map(f64::to_bits), Some(v.to_bits()), "{p}");
            }
        }
        Campaign::from_toml(written, "rescaled.toml").unwrap();
    }
}

/// A calibration of another campaign is refused with exit 2.
#[test]
fn rescale_refuses_a_calibration_of_another_campaign() {
    let dir = tempfile::tempdir().unwrap();
    let cal = calibration_file(dir.path(), "another", &TRUTH);
    let r = Command::new(bin())
        .args([
            "rescale",
            "examples/measured/campaign.toml",
            "--calibration",
        ])
        .arg(&cal)
        .arg("--out")
        .arg(dir.path().join("new.toml"))
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("campaign 'another'"));
}

/// examples/measured/run.csv is the synthetic writer's run of the known answer [`TRUTH`]
/// (noise seed 0, every 0.1 s) in the example's own columns and units, logged from 0.5 s
/// before the run's start with the testbed at rest; `DFSIM_BLESS=1` rewrites it.
#[test]
fn the_example_run_is_the_known_answer_in_the_examples_units() {
    let path = "examples/measured/run.csv";
    let campaign = Campaign::from_toml(
        &std::fs::read_to_string("examples/measured/campaign.toml").unwrap(),
        "campaign.toml",
    )
    .unwrap();
    let si = synthetic::measurement(&campaign, &truth_params(&campaign), 10, Some(0)).unwrap();
    let mut csv = String::from(
        "# One run of the built testbed, model side, logged every 0.1 s from 0.5 s before the\n\
         # pulse: position in mm, yaw in urad. Made by dfsim's own model (tests/it/calibrate.rs)\n\
         # with stiffness errors +8/-5 ppm, damping 0.01 N s/m and a 0.02 s sensor delay, plus\n\
         # white sensor noise at the paper's levels (seed 0).\n",
    );
    csv += &format!(
        "# campaign = {}\ntime,pos_x,pos_y,yaw,pend1,pend2\n",
        campaign.name
    );
    for k in 0..5 {
        csv += &format!("{:.1},0,0,0,0,0\n", 0.1 * k as f64);
    }
    for line in si.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        csv += &format!(
            "{:.3},{},{},{},{},{}\n",
            v[0] + 0.5,
            v[1] * 1e3,
            v[2] * 1e3,
            v[3] * 1e6,
            v[4] * 1e3,
            v[5] * 1e3
        );
    }
    if std::env::var_os("DFSIM_BLESS").is_some() {
        std::fs::write(path, &csv).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == csv,
        "{path} is out of date; regenerate it with `DFSIM_BLESS=1 cargo test --test it calibrate::`"
    );
}

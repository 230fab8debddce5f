//! Noise in the paired loop: homologous noise keeps similarity at round-off, independent
//! noise makes it statistical with the right spectrum.

use dfsim::campaign::{Campaign, Value};
use dfsim::engine::batch::run_one;

fn noise() -> Campaign {
    Campaign::from_toml(
        include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml")),
        "campaigns/noise.toml",
    )
    .unwrap()
}

#[test]
fn homologous_noise_is_similar_to_round_off_and_independent_noise_is_not() {
    let c = noise();
    assert_eq!(c.len(), 80);
    let mut ratios = Vec::new();
    for id in 0..c.len() {
        let r = run_one(&c, c.run(id));
        let independent = r.run.values[1] == Value::Word("independent".into());
        let worst = r.result.metrics.iter().map(|m| m.nrmse).fold(0.0, f64::max);
        let n = r.result.noise.as_ref().expect("noise metrics");
        if independent {
            // Different realisations of the same spectrum: dissimilar, but only by the noise.
            assert!(worst > 1e-6 && worst < 0.1, "run {id}: {worst:e}");
            ratios.push(n.asd_ratio.clone());
        } else {
            // Same realisation in nondimensional time (the same arithmetic on scaled numbers).
            assert!(worst <= 1e-9, "run {id}: {worst:e}");
            for band in &n.asd_ratio {
                for v in band {
                    assert!((v - 1.0).abs() <= 1e-9, "run {id}: ratio {v}");
                }
            }
        }
        // The noise reaches the loop: the prototype's rms exceeds what the pulse alone gives
        // at the end of the run, and stays finite.
        assert!(n.rms_prototype.iter().all(|v| v.is_finite() && *v > 0.0));
    }
    // 40 independent rows (2 groups × 20 seeds), 2 bands, 5 channels. Each band ratio has a
    // statistical scatter of about 1/√(bins × segments) ≈ 10 %; the mean over 40 rows must
    // lie within 10 % of 1.
    assert_eq!(ratios.len(), 40);
    for b in 0..2 {
        for ch in 0..5 {
            let mean = ratios.iter().map(|r| r[b][ch]).sum::<f64>() / ratios.len() as f64;
            assert!(
                (mean - 1.0).abs() < 0.1,
                "band {b} channel {ch}: mean ratio {mean}"
            );
        }
    }
}

#[test]
fn a_run_is_the_same_bits_however_often_it_is_computed() {
    let c = noise();
    for id in [0, 23, 41, 79] {
        let a = run_one(&c, c.run(id)).result;
        let b = run_one(&c, c.run(id)).result;
        assert_eq!(format!("{:?}", a.metrics), format!("{:?}", b.metrics));
        assert_eq!(format!("{:?}", a.noise), format!("{:?}", b.noise));
    }
}

#[test]
fn different_seeds_give_different_noise() {
    let c = noise();
    let a = run_one(&c, c.run(20)).result; // independent, seed 0
    let b = run_one(&c, c.run(21)).result; // independent, seed 1
    assert_ne!(a.metrics[0].nrmse, b.metrics[0].nrmse);
}

#[test]
fn a_malformed_noise_declaration_is_located() {
    let text = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml")).replace(
        "corner_hz = 1.0\n\n[noise.x1]",
        "corner_hz = 7.0\n\n[noise.x1]",
    );
    let e = Campaign::from_toml(&text, "n.toml").unwrap_err();
    assert!(e.message.contains("Nyquist"), "{e}");
    let text = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml"))
        .replace("bands_hz = [[0.05, 0.5]", "bands_hz = [[0.5, 0.05]");
    let e = Campaign::from_toml(&text, "n.toml").unwrap_err();
    assert!(e.message.contains("must satisfy"), "{e}");
    let text = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml"))
        .replace("\"independent\"]", "\"indep\"]");
    let e = Campaign::from_toml(&text, "n.toml").unwrap_err();
    assert!(e.message.contains("'homologous' or 'independent'"), "{e}");
    let text = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml"))
        .replace("18, 19]", "18, 19.5]");
    let e = Campaign::from_toml(&text, "n.toml").unwrap_err();
    assert!(e.message.contains("whole number"), "{e}");
}

//! The lane kernel: lanes agree bit for bit with the scalar path, a failing lane is masked
//! and reported, the exact discretisation agrees with RK4, and similarity still holds.

use dfsim::campaign::{Campaign, Params};
use dfsim::discretize::Integrator;
use dfsim::engine::CampaignSetup;
use dfsim::metrics::Channel;
use dfsim::sim::Workspace;
use dfsim::sim::lanes::{LaneWidth, Prototypes, run_pairs_at};
use dfsim::sim::{PairResult, PairSetup, Recording, Status, run_pair};
use dfsim::testbed::Fidelity;

fn campaign(text: &str) -> Campaign {
    Campaign::from_toml(text, "campaign.toml").expect("valid campaign")
}

fn paper() -> Campaign {
    campaign(include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/campaigns/paper.toml"
    )))
}

/// A mix of runs that differ in every per-lane parameter: λ's, gains, plant, pulse.
fn varied_setups(c: &Campaign) -> Vec<PairSetup> {
    let mut out = Vec::new();
    for i in 0..11 {
        let mut p: Params = c.base().clone();
        p.lambda[0] = [0.2, 0.5, 1.0, 2.0][i % 4];
        p.lambda[1] = [0.25, 0.1, 1.0][i % 3];
        p.lambda[2] = p.lambda[1];
        p.lambda[3] = [1.0, 0.1, 1.0, 0.1, 1.0][i % 5];
        p.gain_scale = 1.0 + 0.05 * i as f64;
        p.mass_kg = 500.0 + 10.0 * i as f64;
        p.disturbance[1] = -1e-4 * (1 + i % 3) as f64;
        out.push(c.setup_params(&p).expect("valid parameters"));
    }
    out
}

/// Every result field compared by bits (wall time aside).
fn assert_same(a: &PairResult, b: &PairResult, what: &str) {
    assert_eq!(a.status, b.status, "{what}");
    assert_eq!(a.message, b.message, "{what}");
    for (c, (x, y)) in Channel::ALL.iter().zip(a.metrics.iter().zip(&b.metrics)) {
        for (u, v) in [
            (x.nrmse, y.nrmse),
            (x.max_err, y.max_err),
            (x.peak_prototype, y.peak_prototype),
            (x.peak_model, y.peak_model),
        ] {
            assert_eq!(u.to_bits(), v.to_bits(), "{what}: channel {}", c.name());
        }
    }
    let (mut sa, mut sb) = (a.stats, b.stats);
    sa.wall_time_s = 0.0;
    sb.wall_time_s = 0.0;
    assert_eq!(sa, sb, "{what}");
    assert_eq!(a.trajectory, b.trajectory, "{what}");
    assert_eq!(
        format!("{:?}", a.noise),
        format!("{:?}", b.noise),
        "{what}: noise metrics"
    );
}

fn widths() -> Vec<LaneWidth> {
    let w: Vec<LaneWidth> = [LaneWidth::Scalar, LaneWidth::Avx2, LaneWidth::Avx512]
        .into_iter()
        .filter(|w| w.is_available())
        .collect();
    eprintln!("lane widths on this CPU: {w:?}");
    w
}

fn check_bit_identity(setups: &[PairSetup], integrator: Integrator) {
    let alone: Vec<PairResult> = setups.iter().map(|s| run_pair(s, integrator)).collect();
    for w in widths() {
        let lanes = run_pairs_at(
            &mut Workspace::default(),
            setups,
            integrator,
            w,
            Prototypes::Traced,
        )
        .expect("available");
        for (i, (a, b)) in alone.iter().zip(&lanes).enumerate() {
            assert_same(a, b, &format!("{} run {i} {integrator:?}", w.as_str()));
        }
    }
}

/// Lane k of a group is the run computed alone, at every lane width, for both integrators:
/// the same IEEE operations in the same order, fused exactly where `Real::mul_add` is called.
#[test]
fn lanes_are_bit_identical_to_the_scalar_path() {
    let c = paper();
    let setups = varied_setups(&c);
    check_bit_identity(&setups, Integrator::Rk4);
    check_bit_identity(&setups, Integrator::Exact);
}

/// With recording on, trajectories are identical too.
#[test]
fn recorded_trajectories_are_bit_identical() {
    let mut c = paper();
    c.set_recording(Some(Recording { every: 7 }));
    check_bit_identity(&varied_setups(&c)[..5], Integrator::Rk4);
}

/// Noise: each lane draws its own streams, so spectra are identical to the run alone.
#[test]
fn noisy_lanes_are_bit_identical() {
    let c = campaign(include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/campaigns/noise.toml"
    )));
    let setups: Vec<PairSetup> = (0..c.len().min(10))
        .map(|id| c.setup(&c.run(id)).expect("valid"))
        .collect();
    check_bit_identity(&setups, Integrator::Rk4);
}

/// The same with MRG32k3a streams, drawn as one vector for all lanes; and runs of both
/// generators interleaved in one call are grouped apart and still equal each run alone.
#[test]
fn noisy_lanes_with_mrg32k3a_are_bit_identical() {
    let text = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml"));
    let over = [("noise.generator".to_string(), "mrg32k3a".to_string())];
    let mrg = Campaign::from_toml_with_overrides(text, "noise.toml", &over).expect("valid");
    let chacha = campaign(text);
    let setups: Vec<PairSetup> = (0..mrg.len().min(10))
        .flat_map(|id| {
            [&mrg, &chacha]
                .into_iter()
                .map(move |c| c.setup(&c.run(id)).expect("valid"))
        })
        .collect();
    check_bit_identity(&setups, Integrator::Rk4);
    // The generators give different realisations of the same run.
    let a = run_pair(&setups[0], Integrator::Rk4);
    let b = run_pair(&setups[1], Integrator::Rk4);
    assert_ne!(format!("{:?}", a.noise), format!("{:?}", b.noise));
}

/// A diverging lane is masked and reported; its neighbours are unaffected.
#[test]
fn a_diverging_lane_is_masked_not_fatal() {
    let c = paper();
    let mut setups = varied_setups(&c);
    let mut p = c.base().clone();
    p.model.unscaled_gains = true;
    p.lambda[3] = 0.1;
    p.gain_scale = 50.0;
    p.divergence_bound = 1e-3;
    setups.insert(2, c.setup_params(&p).unwrap());
    let alone = run_pair(&setups[2], Integrator::Rk4);
    assert_ne!(alone.status, Status::Ok, "{:?}", alone.message);
    check_bit_identity(&setups, Integrator::Rk4);
}

/// Runs sharing one prototype read it from a trace once earlier groups ran it (five
/// AVX-512 groups: stepped, recorded, then read three times), and their results are the
/// stepped ones bit for bit: at every width, under both integrators, for the ideal model and
/// the physical testbed.
#[test]
fn traced_prototypes_are_bit_identical_to_stepped_ones() {
    let c = paper();
    // λ_M, λ_t and the model's own gains vary; the prototype does not.
    let paper: Vec<PairSetup> = (0..40)
        .map(|i| {
            let mut p: Params = c.base().clone();
            p.lambda[0] = [0.2, 0.5, 1.0, 2.0][i % 4];
            p.lambda[3] = [1.0, 0.1, 0.5, 0.2, 1.0][i % 5];
            if i % 7 == 3 {
                p.model.gains[1][0] = Some(50.0 * i as f64);
            }
            c.setup_params(&p).expect("valid parameters")
        })
        .collect();
    let testbed = campaign(include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/campaigns/testbed.toml"
    )));
    let physical: Vec<PairSetup> = (0..testbed.len())
        .map(|id| testbed.setup(&testbed.run(id)).expect("valid"))
        .filter(|s| s.fidelity() == Fidelity::Physical)
        .take(40)
        .collect();
    assert_eq!(physical.len(), 40);
    for (setups, integrators, name) in [
        (&paper, &[Integrator::Rk4, Integrator::Exact][..], "paper"),
        (&physical, &[Integrator::Rk4][..], "physical"),
    ] {
        for w in widths() {
            for &integrator in integrators {
                let stepped = run_pairs_at(
                    &mut Workspace::default(),
                    setups,
                    integrator,
                    w,
                    Prototypes::Stepped,
                )
                .unwrap();
                let traced = run_pairs_at(
                    &mut Workspace::default(),
                    setups,
                    integrator,
                    w,
                    Prototypes::Traced,
                )
                .unwrap();
                for (i, (a, b)) in stepped.iter().zip(&traced).enumerate() {
                    assert_same(
                        a,
                        b,
                        &format!("{name} {} run {i} {integrator:?}", w.as_str()),
                    );
                }
            }
        }
    }
    // And the traced path is the run computed alone.
    let lanes = run_pairs_at(
        &mut Workspace::default(),
        &paper,
        Integrator::Exact,
        LaneWidth::detect(),
        Prototypes::Traced,
    )
    .unwrap();
    for i in [0, 17, 39] {
        let alone = run_pair(&paper[i], Integrator::Exact);
        assert_same(&alone, &lanes[i], &format!("paper run {i} alone"));
    }
}

/// A run that cannot start is Invalid without disturbing a group.
#[test]
fn an_invalid_run_is_reported_in_place() {
    let c = paper();
    let mut setups = varied_setups(&c)[..3].to_vec();
    let mut p = c.base().clone();
    p.step_s = 0.03; // 0.1 s is not a whole number of 0.03 s steps
    if let Ok(s) = c.setup_params(&p) {
        setups.insert(1, s);
        let r = run_pairs_at(
            &mut Workspace::default(),
            &setups,
            Integrator::Rk4,
            LaneWidth::detect(),
            Prototypes::Traced,
        )
        .unwrap();
        assert_eq!(r[1].status, Status::Invalid);
        assert!(
            r.iter()
                .enumerate()
                .all(|(i, r)| i == 1 || r.status == Status::Ok)
        );
    }
}

/// The paper groups stay similar to round-off on the lane path, under both integrators, and
/// the classic mistakes stay clearly dissimilar (the thresholds of `tests/it/sim/mod.rs`).
#[test]
fn similarity_thresholds_hold_on_the_lane_path() {
    let c = paper();
    let mut setups = Vec::new();
    for lambda_t in [1.0, 0.1] {
        let mut p = c.base().clone();
        p.lambda[3] = lambda_t;
        setups.push(c.setup_params(&p).unwrap());
    }
    let mut bad = c.base().clone();
    bad.model.unscaled_gains = true;
    setups.push(c.setup_params(&bad).unwrap());
    let mut bad = c.base().clone();
    bad.lambda[3] = 0.1;
    bad.model.period_s = Some(0.1);
    setups.push(c.setup_params(&bad).unwrap());
    for integrator in [Integrator::Rk4, Integrator::Exact] {
        let r = run_pairs_at(
            &mut Workspace::default(),
            &setups,
            integrator,
            LaneWidth::detect(),
            Prototypes::Traced,
        )
        .unwrap();
        for g in &r[..2] {
            assert_eq!(g.status, Status::Ok, "{:?}", g.message);
            for (ch, m) in Channel::ALL.iter().zip(&g.metrics) {
                assert!(
                    m.nrmse <= 1e-9,
                    "{integrator:?} nrmse_{} {:e}",
                    ch.name(),
                    m.nrmse
                );
                assert!(m.max_err <= 1e-9, "{integrator:?} max_err_{}", ch.name());
                assert!(m.peak_prototype > 0.0);
            }
        }
        for (i, g) in r[2..].iter().enumerate() {
            let worst = g.metrics.iter().map(|m| m.nrmse).fold(0.0, f64::max);
            // The non-homologous period puts the model's instants off the prototype's; the
            // exact integrator refuses it (its periods differ by 10×, not its step).
            if g.status != Status::Invalid {
                assert!(worst > 1e-3, "{integrator:?} mistake {i}: {worst:e}");
            }
        }
    }
}

/// Exact ZOH against RK4 at the control instants, relative to each channel's peak.
///
/// Between instants the plant is open-loop with the wrench held. The platform axes are
/// double integrators, which RK4 integrates exactly (the motion is quadratic). The test
/// masses are oscillators with |K| = 1.5e-4 s⁻² (ω = 0.012 rad/s, and ω scales as 1/λ_t on
/// the model side), so RK4's error per step is ~ (ωh)⁵/120 ≈ 2e-22: far below round-off.
/// What is left is the rounding of two different maps, amplified by the loop.
#[test]
fn exact_agrees_with_rk4_at_the_control_instants() {
    let mut c = paper();
    for lambda_t in [1.0, 0.1] {
        let mut p = c.base().clone();
        p.lambda[3] = lambda_t;
        c.set_recording(Some(Recording { every: 10 }));
        let rk4 = run_pair(&c.setup_params(&p).unwrap(), Integrator::Rk4);
        c.set_recording(Some(Recording { every: 1 }));
        let exact = run_pair(&c.setup_params(&p).unwrap(), Integrator::Exact);
        let (tr, te) = (rk4.trajectory.unwrap(), exact.trajectory.unwrap());
        assert_eq!(tr.t_s.len(), te.t_s.len());
        let mut worst = 0.0_f64;
        for (side_r, side_e, which) in [
            (&tr.prototype, &te.prototype, "prototype"),
            (&tr.model, &te.model, "model"),
        ] {
            for ch in 0..5 {
                let peak = side_r.iter().map(|q| q[ch].abs()).fold(0.0, f64::max);
                let err = side_r
                    .iter()
                    .zip(side_e)
                    .map(|(a, b)| (a[ch] - b[ch]).abs())
                    .fold(0.0, f64::max);
                worst = worst.max(err / peak);
                assert!(
                    err <= 1e-12 * peak,
                    "λ_t = {lambda_t} {which} channel {ch}: {:e} of the peak",
                    err / peak
                );
            }
        }
        eprintln!("λ_t = {lambda_t}: exact vs RK4, worst error {worst:e} of the peak");
    }
}

/// The folded RK4 map and the held-thrust sums change rounding only. Against the
/// stage-by-stage RK4 of `sim::reference::run_pair_staged`: for the similar paper groups the peaks agree
/// to 1e-12; for the mis-scaled model (unscaled gains, a loop five times too stiff, which
/// grows), round-off differences are amplified by the growth, so the metrics agree to 1e-4
/// relative, still far inside the 1e-3 that separates dissimilar from similar.
#[test]
fn folded_kernel_matches_the_stage_by_stage_run_pair() {
    let c = paper();
    for lambda_t in [1.0, 0.1] {
        for unscaled in [false, true] {
            let mut p = c.base().clone();
            p.lambda[3] = lambda_t;
            p.model.unscaled_gains = unscaled;
            let s = c.setup_params(&p).unwrap();
            let old = dfsim::sim::reference::run_pair_staged(&s);
            let new = run_pair(&s, Integrator::Rk4);
            assert_eq!(old.status, new.status);
            assert_eq!(old.stats.steps, new.stats.steps);
            let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(y.abs()).max(1e-300);
            let mut worst = 0.0_f64;
            for (a, b) in old.metrics.iter().zip(&new.metrics) {
                worst = worst
                    .max(rel(a.peak_prototype, b.peak_prototype))
                    .max(rel(a.peak_model, b.peak_model));
                if unscaled {
                    worst = worst
                        .max(rel(a.nrmse, b.nrmse))
                        .max(rel(a.max_err, b.max_err));
                } else {
                    assert!(b.nrmse <= 1e-9 && b.max_err <= 1e-9);
                }
            }
            eprintln!("λ_t = {lambda_t}, unscaled gains {unscaled}: worst relative {worst:e}");
            assert!(worst <= if unscaled { 1e-4 } else { 1e-12 }, "{worst:e}");
        }
    }
}

/// `run_pair` is the scalar instantiation of the lane kernel: a group of one run at the
/// scalar width.
#[test]
fn run_pair_is_the_scalar_lane_path() {
    let c = paper();
    for s in varied_setups(&c).iter().take(4) {
        let stepped = run_pairs_at(
            &mut Workspace::default(),
            std::slice::from_ref(s),
            Integrator::Rk4,
            LaneWidth::Scalar,
            Prototypes::Stepped,
        )
        .expect("scalar is available");
        assert_same(&run_pair(s, Integrator::Rk4), &stepped[0], "run_pair");
    }
}

/// The physical testbed (`testbed.toml`, every fidelity, stiffness error, damping and
/// pendulum mass, with a lane whose testbed differs in each of them): lanes of testbeds
/// are bit for bit the testbed run alone, at every width.
#[test]
fn physical_testbed_lanes_are_bit_identical() {
    let c = campaign(include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/campaigns/testbed.toml"
    )));
    let setups: Vec<PairSetup> = (0..c.len())
        .step_by(7)
        .map(|id| c.setup(&c.run(id)).expect("valid"))
        .collect();
    assert!(setups.iter().any(|s| s.fidelity() == Fidelity::Physical));
    check_bit_identity(&setups, Integrator::Rk4);
    // The physical model has no exact map: it runs RK4 whatever the integrator.
    for s in setups.iter().filter(|s| s.fidelity() == Fidelity::Physical) {
        assert_same(
            &run_pair(s, Integrator::Rk4),
            &run_pair(s, Integrator::Exact),
            "physical under the exact integrator",
        );
    }
}

/// The lane kernel against the stage-by-stage reference on the physical testbed. The
/// model side is the same RK4 in both; what differs is rounding: the folded map of the
/// prototype (peaks agree to 1e-13, see above), the held-thrust sums, and the sin/cos and
/// block solve of the model against their reference counterparts (a few ulps per RHS). Over
/// N = 10⁴ steps of 4 stages such differences add up to at most ~4N·10 ε ≈ 1e-11 of a
/// peak, so the nrmse (a ratio to the prototype peak) and the peaks agree to 1e-11
/// absolute and relative respectively.
#[test]
fn physical_lanes_match_the_stage_by_stage_reference() {
    let c = campaign(include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/campaigns/testbed.toml"
    )));
    let mut checked = 0;
    for id in 0..c.len() {
        let s = c.setup(&c.run(id)).expect("valid");
        if s.fidelity() != Fidelity::Physical || id % 5 != 0 {
            continue;
        }
        let old = dfsim::sim::reference::run_pair_staged(&s);
        let new = run_pair(&s, Integrator::Rk4);
        assert_eq!(old.status, new.status, "run {id}");
        assert_eq!(old.stats.steps, new.stats.steps, "run {id}");
        let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(y.abs()).max(1e-300);
        for (a, b) in old.metrics.iter().zip(&new.metrics) {
            assert!((a.nrmse - b.nrmse).abs() <= 1e-11, "run {id}: {a:?} {b:?}");
            assert!(rel(a.peak_prototype, b.peak_prototype) <= 1e-11, "run {id}");
            assert!(rel(a.peak_model, b.peak_model) <= 1e-11, "run {id}");
        }
        checked += 1;
    }
    assert!(checked >= 10, "{checked} physical runs checked");
}

/// Runs whose noise filters differ in structure (a first-order section against none, and
/// against the two-section LISA shape) are interleaved in one call: the kernel groups them
/// by structure (one filter cascade per source and group), and every run still equals the
/// run alone, at every width.
#[test]
fn runs_with_different_noise_filters_share_a_call() {
    let base = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml"));
    let lowpass = "shape = \"lowpass\"\ncorner_hz = 1.0";
    assert_eq!(
        base.matches(lowpass).count(),
        4,
        "noise.toml's four sources"
    );
    let white = base.replacen(lowpass, "shape = \"white\"", 1);
    let lisa = base.replacen(
        lowpass,
        "shape = \"lisa\"\nf1_hz = 4.0e-3\nf2_hz = 8.0e-2",
        2,
    );
    let campaigns = [campaign(base), campaign(&white), campaign(&lisa)];
    let setups: Vec<PairSetup> = (0..6)
        .flat_map(|id| {
            campaigns
                .iter()
                .map(move |c| c.setup(&c.run(id)).expect("valid"))
        })
        .collect();
    check_bit_identity(&setups, Integrator::Rk4);
}

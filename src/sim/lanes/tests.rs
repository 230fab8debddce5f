//! The lane kernel against itself: FMA builds, replayed draws, held sums and traces.

use super::prep::Prep;
use super::*;
use crate::campaign::Campaign;
use crate::discretize::StepMaps;
use crate::engine::CampaignSetup;
use crate::metrics::Sums;
use crate::noise::Pairing;
use crate::sim::Status;
use crate::sim::Workspace;
use crate::sim::trace::PrototypeTrace;
use crate::testbed::Fidelity;
use std::sync::Arc;

/// The scalar path compiled with hardware FMA and the one that calls libm's `fma` give
/// the same bits: both are the correctly rounded fused operation. Covers both
/// integrators, noise and the physical testbed, where every `mul_add` of the kernel
/// runs.
#[cfg(target_arch = "x86_64")]
#[test]
fn hardware_and_library_fma_agree_bit_for_bit() {
    if !is_x86_feature_detected!("fma") {
        return;
    }
    let noise = Campaign::from_toml(include_str!("../../../campaigns/noise.toml"), "noise.toml")
        .expect("the shipped campaign loads");
    let paper = Campaign::from_toml(include_str!("../../../campaigns/paper.toml"), "paper.toml")
        .expect("the shipped campaign loads");
    let testbed = Campaign::from_toml(
        include_str!("../../../campaigns/testbed.toml"),
        "testbed.toml",
    )
    .expect("the shipped campaign loads");
    let physical = (0..testbed.len())
        .find(|&id| {
            testbed.setup(&testbed.run(id)).expect("setup").fidelity() == Fidelity::Physical
        })
        .expect("testbed.toml has physical runs");
    let mut compared = 0;
    for (c, ids, integrators) in [
        (&paper, 0..2, &[Integrator::Rk4, Integrator::Exact][..]),
        (&noise, 0..4, &[Integrator::Rk4][..]),
        (&testbed, physical..physical + 1, &[Integrator::Rk4][..]),
    ] {
        for id in ids {
            let setup = c.setup(&c.run(id)).expect("setup");
            for &integrator in integrators {
                let prep = || prepare_fresh(&setup, integrator).expect("prepares");
                let library = run_group::<f64>(
                    vec![prep()],
                    &mut Plan::Step,
                    &mut Workspace::default(),
                    &NEVER,
                )
                .pop()
                .expect("one lane");
                // FMA was detected above, so the scalar path takes its FMA build.
                let hardware = run_group_scalar(
                    vec![prep()],
                    &mut Plan::Step,
                    &mut Workspace::default(),
                    &NEVER,
                )
                .pop()
                .expect("one lane");
                assert_eq!(library.status, Status::Ok);
                for (x, y) in library.metrics.iter().zip(&hardware.metrics) {
                    assert_eq!(x.nrmse.to_bits(), y.nrmse.to_bits());
                    assert_eq!(x.max_err.to_bits(), y.max_err.to_bits());
                    assert_eq!(x.peak_model.to_bits(), y.peak_model.to_bits());
                }
                assert_eq!(
                    format!("{:?}", library.noise),
                    format!("{:?}", hardware.noise)
                );
                compared += 1;
            }
        }
    }
    assert_eq!(compared, 9);
}

/// Replaying the prototype's draws on the model side (homologous pairing) is drawing the
/// same stream a second time: the result is the same to the bit, for every channel and
/// every noise metric.
#[test]
fn replaying_the_prototypes_draws_is_drawing_them_again() {
    let c = Campaign::from_toml(include_str!("../../../campaigns/noise.toml"), "noise.toml")
        .expect("the shipped campaign loads");
    let mut checked = 0;
    for id in 0..c.len() {
        let setup = c.setup(&c.run(id)).expect("setup");
        let pairing = setup.noise.as_ref().expect("noise campaign").pairing;
        let replaying = prepare_fresh(&setup, Integrator::Rk4).expect("prepares");
        assert_eq!(
            replaying.sides[1].replays_prototype,
            pairing == Pairing::Homologous
        );
        if pairing != Pairing::Homologous {
            continue;
        }
        let mut drawing = prepare_fresh(&setup, Integrator::Rk4).expect("prepares");
        drawing.sides[1].replays_prototype = false;
        let a = run_group::<f64>(
            vec![replaying],
            &mut Plan::Step,
            &mut Workspace::default(),
            &NEVER,
        )
        .pop()
        .expect("one lane");
        let b = run_group::<f64>(
            vec![drawing],
            &mut Plan::Step,
            &mut Workspace::default(),
            &NEVER,
        )
        .pop()
        .expect("one lane");
        assert_eq!(a.status, Status::Ok);
        for (x, y) in a.metrics.iter().zip(&b.metrics) {
            assert_eq!(x.nrmse.to_bits(), y.nrmse.to_bits());
            assert_eq!(x.max_err.to_bits(), y.max_err.to_bits());
            assert_eq!(x.peak_model.to_bits(), y.peak_model.to_bits());
        }
        assert_eq!(format!("{:?}", a.noise), format!("{:?}", b.noise));
        checked += 1;
        if checked == 3 {
            break;
        }
    }
    assert_eq!(checked, 3, "noise.toml has homologous runs");
}

/// The shortcut for non-negative thrusts gives the general held sum's bits: on ±0,
/// subnormals, ordinary and huge values, ∞ and NaN, with a count of 1 and of 10.
#[test]
fn non_negative_held_sums_are_the_general_sums() {
    let values = [
        0.0,
        -0.0,
        f64::MIN_POSITIVE / 8.0,
        1e-300,
        0.3,
        1.0,
        7.25,
        1e300,
        f64::INFINITY,
        f64::NAN,
    ];
    let bits = |s: &Sums<f64>| {
        [
            s.sum_sq_err,
            s.max_abs_err,
            s.max_abs_proto,
            s.max_abs_model,
        ]
        .map(f64::to_bits)
    };
    for count in [1.0, 10.0] {
        for inv_scale in [0.5, 3.0] {
            let zero = Sums::<f64>::zero();
            let (mut general, mut shortcut) = (zero, zero);
            for &p in &values {
                for &m in &values {
                    general.add::<false, true>(p, m, inv_scale, Some(count));
                    let once = (count != 1.0).then_some(count);
                    shortcut.add::<true, true>(p, m, inv_scale, once);
                    assert_eq!(bits(&general), bits(&shortcut), "p = {p}, m = {m}");
                    // Start again after a NaN or ∞ so that later values still count.
                    if !general.sum_sq_err.is_finite() {
                        (general, shortcut) = (zero, zero);
                    }
                }
            }
        }
    }
}

/// Runs that share the paper's prototype and differ in their models (λ_M, λ_t, the
/// model's own gains), and one model whose gains make it diverge. With `max_thrust_n`
/// the thrusts saturate on both sides.
fn shared_prototype(max_thrust_n: Option<f64>) -> Vec<PairSetup> {
    let c = Campaign::from_toml(include_str!("../../../campaigns/paper.toml"), "paper.toml")
        .expect("the shipped campaign loads");
    let mut out = Vec::new();
    for i in 0..17 {
        let mut p = c.base().clone();
        // Saturation declared on the prototype's thrusters, so that it is one prototype.
        p.max_thrust_n = max_thrust_n;
        p.thrusters_on_model = max_thrust_n.is_none();
        p.lambda[0] = [0.2, 0.5, 1.0, 2.0][i % 4];
        p.lambda[3] = [1.0, 0.1, 0.5][i % 3];
        if i % 5 == 2 {
            p.model.gains[0][0] = Some(1e3 * (i + 1) as f64);
        }
        if i == 9 {
            p.model.gains[2] = [Some(-5e4); 3];
        }
        out.push(c.setup_params(&p).expect("valid parameters"));
    }
    out
}

/// A result with its wall time cleared, as text: `Debug` prints each float's shortest
/// round-trip form, so equal text is equal bits.
fn bits(r: &PairResult) -> String {
    let mut r = r.clone();
    r.stats.wall_time_s = 0.0;
    format!("{r:?}")
}

/// A group that records its prototype, and a group that reads the recording instead of
/// stepping it, give the stepped group's results bit for bit: at every lane width, under
/// both integrators, with trajectories recorded, with saturation, and with a model lane
/// that diverges (its metrics and saturation counts frozen mid-run).
#[test]
fn a_traced_prototype_gives_the_stepped_results() {
    let (mut traced, mut saturated, mut diverged) = (0, false, false);
    for max_thrust_n in [None, Some(5e-5)] {
        let mut setups = shared_prototype(max_thrust_n);
        for s in &mut setups[..8] {
            s.recording = Some(crate::sim::Recording { every: 3 });
        }
        for width in [LaneWidth::Scalar, LaneWidth::Avx2, LaneWidth::Avx512] {
            if !width.is_available() {
                continue;
            }
            for integrator in [Integrator::Rk4, Integrator::Exact] {
                for chunk in setups.chunks_exact(width.lanes()) {
                    let preps = || -> Vec<Prep> {
                        chunk
                            .iter()
                            .map(|s| prepare_fresh(s, integrator).expect("prepares"))
                            .collect()
                    };
                    let first = preps();
                    let key = first[0].prototype_key().expect("noise-free");
                    assert!(
                        first
                            .iter()
                            .all(|p| p.prototype_key().as_ref() == Some(&key))
                    );
                    let p = &first[0].sides[0];
                    let (t, n) = (p.timing, p.allocator.thruster_count());
                    let stepped = run_at(
                        width,
                        first,
                        &mut Plan::Step,
                        &mut Workspace::default(),
                        &NEVER,
                    );
                    let mut plan = Plan::Record(
                        key,
                        PrototypeTrace::with_capacity(t.steps, t.steps_per_control, n),
                    );
                    let recorded =
                        run_at(width, preps(), &mut plan, &mut Workspace::default(), &NEVER);
                    for (l, s) in stepped.iter().enumerate() {
                        let what = format!("{} {integrator:?} lane {l}", width.as_str());
                        assert_eq!(bits(s), bits(&recorded[l]), "{what}, recording");
                    }
                    let Plan::Record(_, trace) = plan else {
                        unreachable!()
                    };
                    // A group stops when its last lane fails: the recording is cut short.
                    if stepped.iter().all(|r| r.status != Status::Ok) {
                        assert!(!trace.is_complete());
                        continue;
                    }
                    assert!(trace.is_complete());
                    let mut plan = Plan::Replay(Arc::new(trace));
                    let replayed =
                        run_at(width, preps(), &mut plan, &mut Workspace::default(), &NEVER);
                    for (l, s) in stepped.iter().enumerate() {
                        let what = format!("{} {integrator:?} lane {l}", width.as_str());
                        assert_eq!(bits(s), bits(&replayed[l]), "{what}, replayed");
                        saturated |= s.stats.saturation_hits_prototype > 0;
                        diverged |= s.status == Status::Diverged;
                    }
                    traced += 1;
                }
            }
        }
    }
    assert!(traced >= 4 * 2, "{traced} groups compared");
    assert!(saturated && diverged, "the cases are covered");
}

/// A prototype that first exceeds its divergence bound at the last check fails its lanes
/// there, and its recording is not kept: a group reading it would skip that check.
#[test]
fn a_prototype_failing_its_last_check_is_not_kept() {
    // 1 s into the disturbance pulse, which starts from rest: the displacement grows.
    let c = Campaign::from_toml(include_str!("../../../campaigns/paper.toml"), "paper.toml")
        .expect("the shipped campaign loads");
    let mut p = c.base().clone();
    p.duration_s = 1.0;
    let mut setup = c.setup_params(&p).expect("valid parameters");
    setup.recording = Some(crate::sim::Recording { every: 1 });
    let integrator = Integrator::Rk4;
    let free = run_pair(&setup, integrator);
    assert_eq!(free.status, Status::Ok);
    let traj = free.trajectory.expect("recorded");
    let spc = prepare_fresh(&setup, integrator).expect("prepares").sides[0]
        .timing
        .steps_per_control;
    let big = |k: usize| {
        traj.prototype[k]
            .iter()
            .fold(0.0_f64, |a, v| a.max(v.abs()))
    };
    let last = traj.prototype.len() - 1;
    let before = (1..last)
        .filter(|k| (*k as u64).is_multiple_of(spc))
        .map(big)
        .fold(0.0, f64::max);
    assert!(
        big(last) > before,
        "the response grows into the last control period"
    );
    setup.divergence_bound = 0.5 * (before + big(last));
    setup.recording = None;
    let prep = prepare_fresh(&setup, integrator).expect("prepares");
    let mut plan = SteppingProbe::recording_plan(&prep);
    let r = run_at(
        LaneWidth::Scalar,
        vec![prep],
        &mut plan,
        &mut Workspace::default(),
        &NEVER,
    )
    .remove(0);
    assert_eq!(r.status, Status::Diverged, "{:?}", r.message);
    assert_eq!(r.stats.steps, last as u64, "it fails at the last check");
    let Plan::Record(_, trace) = plan else {
        panic!("a noise-free prototype is recorded")
    };
    assert!(!trace.is_complete());
}

/// One run prepared with a step-map cache of its own.
fn prepare_fresh(setup: &PairSetup, integrator: Integrator) -> Result<Prep, Box<PairResult>> {
    super::prep::prepare(setup, integrator, &mut StepMaps::default())
}

/// A result without its wall time and trajectory, as text (equal text is equal bits).
fn metric_bits(r: &PairResult) -> String {
    let mut r = r.clone();
    r.stats.wall_time_s = 0.0;
    r.trajectory = None;
    format!("{r:?}")
}

/// Runs of held steps advanced pair by pair (`Group::held_run`) give the bits of the
/// loop's step-by-step body, which a recorded trajectory forces: at every lane width,
/// under both integrators, with noise (draws and spectra at the control instants around
/// the runs), with a pulse whose edges fall inside control periods, with lanes that
/// diverge at different health checks (which end held runs), and for an ideal testbed
/// with a sensor delay (whose ring takes every step's sample, so it has no held runs).
#[test]
fn held_runs_give_the_step_by_step_bits() {
    let paper = Campaign::from_toml(include_str!("../../../campaigns/paper.toml"), "paper.toml")
        .expect("the shipped campaign loads");
    let noise = Campaign::from_toml(include_str!("../../../campaigns/noise.toml"), "noise.toml")
        .expect("the shipped campaign loads");
    let testbed = Campaign::from_toml(
        include_str!("../../../campaigns/testbed.toml"),
        "testbed.toml",
    )
    .expect("the shipped campaign loads");
    // Groups of 8 runs sharing their timing: the paper's groups with their gains spread
    // (every prototype differs), the same with the pulse from 0.25 s to 1.28 s (RK4 steps
    // 25 and 128, neither a control instant), and noise.toml's first 8 runs.
    let mut groups: Vec<Vec<PairSetup>> = Vec::new();
    for (start_s, duration_s) in [(0.0, 10.0), (0.25, 1.03)] {
        let group = (0..8)
            .map(|i| {
                let mut p = paper.base().clone();
                p.duration_s = 20.0;
                p.lambda[3] = [1.0, 0.1][i % 2];
                p.gain_scale = 0.9 + 0.025 * i as f64;
                (p.disturbance_start_s, p.disturbance_duration_s) = (start_s, duration_s);
                paper.setup_params(&p).expect("valid parameters")
            })
            .collect();
        groups.push(group);
    }
    groups.push(
        (0..8)
            .map(|id| {
                let mut p = noise.params(&noise.run(id));
                p.duration_s = 30.0;
                noise.setup_params(&p).expect("valid parameters")
            })
            .collect(),
    );
    // The pulse drives the response from rest: bounds of 5 % to 65 % of the run's peak
    // are first exceeded at different checks, and the last lane's is never exceeded.
    let mut p = paper.base().clone();
    p.duration_s = 20.0;
    let free = paper.setup_params(&p).expect("valid parameters");
    let metrics = run_pair(&free, Integrator::Rk4).metrics;
    let peak = metrics[..5]
        .iter()
        .map(|m| m.peak_prototype)
        .fold(0.0, f64::max);
    let diverging = groups.len();
    groups.push(
        (0..8)
            .map(|i| {
                let mut s = free.clone();
                s.divergence_bound = peak * if i == 7 { 1e3 } else { 0.05 + 0.1 * i as f64 };
                s
            })
            .collect(),
    );
    let ideal = (0..testbed.len())
        .filter(|&id| testbed.setup(&testbed.run(id)).expect("setup").fidelity() == Fidelity::Ideal)
        .take(8);
    groups.push(
        ideal
            .enumerate()
            .map(|(i, id)| {
                let mut p = testbed.params(&testbed.run(id));
                p.duration_s = 10.0;
                assert!(p.set("testbed.sensor_delay_s", 0.02 * (i + 1) as f64));
                testbed.setup_params(&p).expect("valid parameters")
            })
            .collect(),
    );
    let mut compared = 0;
    let mut diverged = 0;
    for width in [LaneWidth::Scalar, LaneWidth::Avx2, LaneWidth::Avx512] {
        if !width.is_available() {
            continue;
        }
        for integrator in [Integrator::Rk4, Integrator::Exact] {
            for (g, group) in groups.iter().enumerate() {
                // The exact map needs the pulse edges on the control instants.
                if g == 1 && matches!(integrator, Integrator::Exact) {
                    continue;
                }
                for chunk in group.chunks_exact(width.lanes()) {
                    let run = |every: Option<u64>| {
                        let preps = chunk
                            .iter()
                            .map(|s| {
                                let mut s = s.clone();
                                s.recording = every.map(|every| crate::sim::Recording { every });
                                prepare_fresh(&s, integrator).expect("prepares")
                            })
                            .collect();
                        run_at(
                            width,
                            preps,
                            &mut Plan::Step,
                            &mut Workspace::default(),
                            &NEVER,
                        )
                    };
                    let (held, stepped) = (run(None), run(Some(1)));
                    for (l, (h, s)) in held.iter().zip(&stepped).enumerate() {
                        let what = format!("{} {integrator:?} group {g} lane {l}", width.as_str());
                        if g == diverging && h.status == Status::Diverged {
                            diverged += 1;
                        } else {
                            assert_eq!(h.status, Status::Ok, "{what}: {:?}", h.message);
                        }
                        assert_eq!(metric_bits(h), metric_bits(s), "{what}");
                    }
                    compared += 1;
                }
            }
        }
    }
    // The scalar width alone runs 8 chunks of each of 9 (group, integrator) cases.
    assert!(compared >= 9 * 8, "{compared} groups compared");
    assert!(diverged >= 2 * 7, "{diverged} lanes diverged");
}

/// A control instant of both sides with their phases interleaved (`Side::step_both`)
/// gives the bits of their two steps in turn: at every lane width, under both
/// integrators, for distinct prototypes, for noise with homologous pairing (the model
/// replays the prototype's draws and shaped noise) and independent pairing, and for the
/// physical testbed with a sensor delay and a thrust efficiency.
#[test]
fn interleaved_control_instants_give_the_bits_of_the_steps_in_turn() {
    let load = |text: &str, file: &str| Campaign::from_toml(text, file).expect("shipped");
    let paper = load(include_str!("../../../campaigns/paper.toml"), "paper.toml");
    let noise = load(include_str!("../../../campaigns/noise.toml"), "noise.toml");
    let testbed = load(
        include_str!("../../../campaigns/testbed.toml"),
        "testbed.toml",
    );
    let mut groups: Vec<(&str, Vec<PairSetup>)> = Vec::new();
    let distinct = (0..8)
        .map(|i| {
            let mut p = paper.base().clone();
            p.duration_s = 20.0;
            p.gain_scale = 0.9 + 0.025 * i as f64;
            paper.setup_params(&p).expect("valid parameters")
        })
        .collect();
    groups.push(("distinct", distinct));
    let noisy = (0..8)
        .map(|id| {
            let mut p = noise.params(&noise.run(id));
            p.duration_s = 30.0;
            noise.setup_params(&p).expect("valid parameters")
        })
        .collect();
    groups.push(("noise", noisy));
    let physical = (0..4)
        .map(|id| {
            let mut p = testbed.params(&testbed.run(id));
            p.duration_s = 5.0;
            assert!(p.set("testbed.sensor_delay_s", 0.02 * (id + 1) as f64));
            assert!(p.set("testbed.thrust_efficiency", 0.97 + 0.01 * id as f64));
            testbed.setup_params(&p).expect("valid parameters")
        })
        .collect();
    groups.push(("physical", physical));
    let mut compared = 0;
    for width in [LaneWidth::Scalar, LaneWidth::Avx2, LaneWidth::Avx512] {
        if !width.is_available() {
            continue;
        }
        for integrator in [Integrator::Rk4, Integrator::Exact] {
            for (name, group) in &groups {
                for chunk in group.chunks_exact(width.lanes()) {
                    let run = |on: bool| {
                        let preps = chunk
                            .iter()
                            .map(|s| prepare_fresh(s, integrator).expect("prepares"))
                            .collect();
                        super::group::INTERLEAVE.set(on);
                        let r = run_at(
                            width,
                            preps,
                            &mut Plan::Step,
                            &mut Workspace::default(),
                            &NEVER,
                        );
                        super::group::INTERLEAVE.set(true);
                        r
                    };
                    let (together, in_turn) = (run(true), run(false));
                    for (l, (a, b)) in together.iter().zip(&in_turn).enumerate() {
                        let what = format!("{name} {} {integrator:?} lane {l}", width.as_str());
                        assert_eq!(a.status, Status::Ok, "{what}: {:?}", a.message);
                        assert_eq!(metric_bits(a), metric_bits(b), "{what}");
                    }
                    compared += 1;
                }
            }
        }
    }
    // The scalar width alone runs (8 + 8 + 4) chunks under each of 2 integrators.
    assert!(compared >= 2 * 20, "{compared} groups compared");
}

//! The paired closed loop against what the theory says it must do.

use dfsim::campaign::{Campaign, Params};
use dfsim::discretize::Integrator;
use dfsim::engine::CampaignSetup;
use dfsim::engine::batch::{RunRecord, run_block, run_one};
use dfsim::metrics::Channel;
use dfsim::sim::{PairResult, Recording, Status, run_pair};

const PAPER: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/paper.toml"));

fn paper() -> Campaign {
    Campaign::from_toml(PAPER, "campaigns/paper.toml").expect("paper campaign is valid")
}

fn run_params(c: &Campaign, p: &Params) -> PairResult {
    run_pair(&c.setup_params(p).expect("valid parameters"), c.integrator)
}

fn group(c: &Campaign, lambda_t: f64) -> Params {
    let mut p = c.base().clone();
    p.lambda[3] = lambda_t;
    p
}

/// Section 5: with the ideal model and the laws applied, the scaled model reproduces the
/// prototype. Both sides perform the same operations on values that differ by exact
/// factors, so what remains is round-off: ~1e4 steps × a few ulp, amplified little by a
/// stable loop. 1e-9 leaves five orders of magnitude of margin over that, and is still
/// six orders below the smallest physical distortion tested below.
#[test]
fn both_paper_groups_are_similar_to_round_off() {
    let c = paper();
    assert_eq!(c.len(), 2);
    for lambda_t in [1.0, 0.1] {
        let r = run_params(&c, &group(&c, lambda_t));
        assert_eq!(r.status, Status::Ok, "{:?}", r.message);
        for (ch, m) in Channel::ALL.iter().zip(&r.metrics) {
            assert!(
                m.nrmse <= 1e-9,
                "λ_t = {lambda_t}: nrmse_{} = {:e}",
                ch.name(),
                m.nrmse
            );
            assert!(
                m.max_err <= 1e-9,
                "λ_t = {lambda_t}: max_err_{} = {:e}",
                ch.name(),
                m.max_err
            );
            // The pulse excites every channel, so a zero error is not a zero signal.
            assert!(
                m.peak_prototype > 0.0,
                "channel {} is not excited",
                ch.name()
            );
        }
        // 100 s at h' = 0.01 s, Ts' = 0.1 s.
        assert_eq!(r.stats.steps, 10_000);
        assert_eq!(r.stats.control_updates, 1_000);
        assert_eq!(r.stats.control_updates_model, 1_000);
    }
}

/// Each side counts its own control updates. `[model] period_s = 0.1` at λ_t = 0.1 holds
/// the model's period at 0.1 s of model time where the law wants λ_t·Ts' = 0.01 s: over
/// the model's 10 s it updates 100 times, the prototype 1000 times over its 100 s. The
/// lanes and the single-run path agree.
#[test]
fn each_side_counts_its_own_control_updates() {
    let text = PAPER.replace("[sim] ", "[model]\nperiod_s = 0.1\n\n[sim] ");
    let c = Campaign::from_toml(&text, "paper-model-period.toml").expect("valid campaign");
    let id = (0..c.len())
        .find(|&id| c.params(&c.run(id)).lambda[3] == 0.1)
        .expect("Group 2 is a run of paper.toml");
    let alone = run_one(&c, c.run(id)).result.stats;
    let lanes = run_block(&c, &[id], None).remove(0).result.stats;
    for stats in [alone, lanes] {
        assert_eq!(stats.steps, 10_000);
        assert_eq!(stats.control_updates, 1_000);
        assert_eq!(stats.control_updates_model, 100);
    }
}

/// With every factor 1 the model is the prototype, operation for operation: exactly zero.
#[test]
fn identity_scaling_is_exact() {
    let c = paper();
    let mut p = c.base().clone();
    p.lambda = [1.0; 4];
    let r = run_params(&c, &p);
    for m in &r.metrics {
        assert_eq!(m.nrmse, 0.0);
        assert_eq!(m.peak_model, m.peak_prototype);
    }
}

/// λ_t changes how fast the model runs, not how far it moves (section 5, Fig. 10):
/// the model's raw peaks are λ times the prototype's, whatever λ_t.
#[test]
fn model_peaks_scale_by_their_lambda() {
    let c = paper();
    for lambda_t in [1.0, 0.1] {
        let r = run_params(&c, &group(&c, lambda_t));
        let lambda = [
            0.25,
            0.25,
            1.0,
            0.25,
            0.25,
            0.2 * 0.25 / (lambda_t * lambda_t),
        ];
        for (m, l) in r.metrics.iter().zip(lambda) {
            let ratio = m.peak_model / m.peak_prototype;
            assert!(
                (ratio / l - 1.0).abs() < 1e-9,
                "λ_t = {lambda_t}: peak ratio {ratio} vs λ {l}"
            );
        }
    }
}

/// A classic mistake: the prototype's gains copied to a lighter model (λ_M = 0.2).
#[test]
fn unscaled_model_gains_are_clearly_dissimilar() {
    let c = paper();
    let mut p = group(&c, 1.0);
    p.model.unscaled_gains = true;
    let r = run_params(&c, &p);
    // Five times too stiff a loop for the lighter model; whether it stays stable or not,
    // the model no longer follows the prototype.
    let worst = r.metrics.iter().map(|m| m.nrmse).fold(0.0, f64::max);
    assert!(worst > 1e-3, "worst nrmse {worst:e}");
}

/// Non-homologous sampling: the Group 2 model (λ_t = 0.1) sampled at the prototype's
/// 0.1 s instead of λ_t·Ts' = 0.01 s.
#[test]
fn non_homologous_control_period_is_clearly_dissimilar() {
    let c = paper();
    let mut p = group(&c, 0.1);
    p.model.period_s = Some(0.1);
    let r = run_params(&c, &p);
    let worst = r.metrics.iter().map(|m| m.nrmse).fold(0.0, f64::max);
    assert!(worst > 1e-3, "worst nrmse {worst:e}");
}

/// An independent limit: with the controller off, the platform is a free mass under the
/// pulse, x(t) = F t²/(2M) while it lasts, which RK4 integrates exactly (a quadratic).
#[test]
fn open_loop_pulse_gives_free_mass_motion() {
    let mut c = paper();
    c.set_recording(Some(Recording { every: 100 }));
    let mut p = group(&c, 0.1);
    p.gain_scale = 1e-300; // gains must be > 0 as a factor; this switches the loop off
    p.duration_s = 10.0;
    let r = run_params(&c, &p);
    let t = r.trajectory.expect("recorded");
    let last = t.t_s.len() - 1;
    assert!((t.t_s[last] - 10.0).abs() < 1e-12);
    let expected = 0.5 * 1e-4 / 500.0 * 10.0 * 10.0;
    assert!(
        (t.prototype[last][0] / expected - 1.0).abs() < 1e-12,
        "{} vs {expected}",
        t.prototype[last][0]
    );
    // The model moved λ_x times as far in λ_t times the time.
    assert!((t.model[last][0] / (0.25 * expected) - 1.0).abs() < 1e-12);
}

/// Closed loop: the pulse response decays. With the loop stable, the largest excursion over
/// each later window is smaller than over the one before (the disturbance ends at 10 s).
#[test]
fn closed_loop_response_decays_after_the_pulse() {
    let mut c = paper();
    c.set_recording(Some(Recording { every: 10 }));
    let r = run_params(&c, &group(&c, 1.0));
    let t = r.trajectory.expect("recorded");
    let window = |ch: usize, a: f64, b: f64| {
        t.t_s
            .iter()
            .zip(&t.prototype)
            .filter(|(ts, _)| **ts >= a && **ts < b)
            .map(|(_, q)| q[ch].abs())
            .fold(0.0, f64::max)
    };
    for ch in 0..5 {
        let (early, mid, late) = (
            window(ch, 0.0, 30.0),
            window(ch, 40.0, 60.0),
            window(ch, 80.0, 100.1),
        );
        assert!(
            early > mid && mid > late,
            "channel {ch}: {early:e} {mid:e} {late:e}"
        );
    }
}

/// Saturation scales too: with a per-thruster maximum declared on the testbed, the
/// prototype's limit is the model's divided by λ_F, so both sides clip at homologous
/// instants and stay similar to round-off.
#[test]
fn saturation_is_recorded_and_scales_with_the_laws() {
    let c = paper();
    for lambda_t in [1.0, 0.1] {
        let mut p = group(&c, lambda_t);
        // The unsaturated prototype peaks at 1.08e-4 N per thruster; clip at 4e-5 N, i.e.
        // 2e-6 N on the Group 1 testbed (λ_F = 0.05) and 2e-4 N on Group 2's (λ_F = 5).
        p.max_thrust_n = Some(4e-5 * 0.05 / (lambda_t * lambda_t));
        let r = run_params(&c, &p);
        assert_eq!(r.status, Status::Ok);
        assert!(r.stats.saturation_hits_prototype > 0);
        assert_eq!(
            r.stats.saturation_hits_prototype,
            r.stats.saturation_hits_model
        );
        let worst = r.metrics.iter().map(|m| m.nrmse).fold(0.0, f64::max);
        assert!(worst <= 1e-9, "λ_t = {lambda_t}: {worst:e}");
        // Thrusts never exceed the limit on either side.
        assert!(r.metrics[5].peak_model <= p.max_thrust_n.unwrap() * (1.0 + 1e-12));
    }
}

/// `[sim] integrator = "exact"` through the campaign file: the zero-order-hold
/// discretisation keeps both groups at round-off similarity. (Its agreement with RK4 at the
/// control instants, to 1e-12 of the peak, is `tests/it/sim/lanes.rs`.)
#[test]
fn the_exact_integrator_is_selectable_and_keeps_similarity() {
    let text = PAPER.replace("step_s = 0.01", "step_s = 0.01\nintegrator = \"exact\"");
    let exact = Campaign::from_toml(&text, "paper-exact.toml").unwrap();
    for id in 0..2 {
        let a = dfsim::engine::batch::run_block(&exact, &[id], None)
            .remove(0)
            .result;
        assert_eq!(a.status, Status::Ok, "{:?}", a.message);
        // Metrics at the control instants: 1000 samples of 100 s at Ts' = 0.1 s.
        for (ch, m) in Channel::ALL.iter().zip(&a.metrics) {
            assert!(
                m.nrmse <= 1e-9,
                "run {id} nrmse_{} = {:e}",
                ch.name(),
                m.nrmse
            );
            assert!(m.peak_prototype > 0.0);
        }
    }
    let bad = PAPER.replace("step_s = 0.01", "step_s = 0.01\nintegrator = \"euler\"");
    let e = Campaign::from_toml(&bad, "bad.toml").unwrap_err();
    // The word is refused where it stands, naming the words accepted.
    assert!(e.message.contains("`euler`"), "{e}");
    assert!(e.message.contains("`rk4` or `exact`"), "{e}");
    assert_eq!(e.file, "bad.toml", "{e}");
}

/// A record as text, wall time cleared: `Debug` prints each float's shortest round-trip
/// form, so equal text is equal bits.
fn record_bits(r: &RunRecord) -> String {
    let mut r = r.clone();
    r.result.stats.wall_time_s = 0.0;
    format!("{r:?}")
}

/// A run computed alone (`run_one`) and the same runs batched in lanes (`run_block`) give
/// identical records under both integrators, noise-free and noisy: the single run follows
/// the campaign's integrator. The two integrators give different metrics, so a single run
/// that ignored the campaign's choice would fail here.
#[test]
fn a_single_run_and_the_batched_lanes_give_identical_records() {
    let exact = PAPER.replace("step_s = 0.01", "step_s = 0.01\nintegrator = \"exact\"");
    let noise = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml"));
    let mut nrmse = Vec::new();
    for (text, name) in [
        (PAPER, "paper.toml"),
        (&exact[..], "paper-exact.toml"),
        (noise, "noise.toml"),
    ] {
        let c = Campaign::from_toml(text, name).expect("valid campaign");
        let ids: Vec<u64> = (0..c.len().min(6)).collect();
        let batched = run_block(&c, &ids, None);
        assert_eq!(batched.len(), ids.len());
        for (id, b) in ids.iter().zip(&batched) {
            let alone = run_one(&c, c.run(*id));
            assert_eq!(alone.result.status, Status::Ok, "{name} run {id}");
            assert_eq!(record_bits(&alone), record_bits(b), "{name} run {id}");
        }
        if c.noise.is_none() {
            assert_eq!(
                c.integrator == Integrator::Exact,
                name == "paper-exact.toml"
            );
            nrmse.push(batched[0].result.metrics[0].nrmse);
        }
    }
    assert_ne!(
        nrmse[0].to_bits(),
        nrmse[1].to_bits(),
        "the integrators differ"
    );
}

mod alloc_free;
mod lanes;

/// The paper's scenario over 10^6 s of prototype time: 10^8 steps, far more than the
/// ~0.2 s of work after which the tests below stop it.
fn long_setup(c: &Campaign) -> dfsim::sim::PairSetup {
    let mut p = c.base().clone();
    p.duration_s = 1e6;
    c.setup_params(&p)
        .expect("10^8 steps are within the default cap")
}

/// A raised cancel flag stops a run inside its step loop, within a second, as cancelled
/// (not done: no row is written for it).
#[test]
fn cancellation_takes_effect_inside_a_long_run() {
    use std::sync::atomic::{AtomicBool, Ordering};
    let c = paper();
    let setup = long_setup(&c);
    let cancel = AtomicBool::new(false);
    let started = std::time::Instant::now();
    let r = std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(std::time::Duration::from_millis(200));
            cancel.store(true, Ordering::Relaxed);
        });
        dfsim::sim::run_pairs_until(&[setup], c.integrator, &cancel).remove(0)
    });
    let waited = started.elapsed().as_secs_f64();
    assert_eq!(r.status, Status::Cancelled, "{:?}", r.message);
    assert!(r.stats.steps < 100_000_000, "stopped before its end");
    assert!(
        waited < 1.2,
        "stopped {waited} s after the start, 1 s after the flag"
    );
}

/// The per-run time limit takes effect inside the step loop, whatever the run's length.
#[test]
fn the_time_limit_takes_effect_inside_a_long_run() {
    let c = paper();
    let mut setup = long_setup(&c);
    setup.time_limit = Some(std::time::Duration::from_millis(200));
    let started = std::time::Instant::now();
    let r = dfsim::sim::run_pairs(&[setup], c.integrator).remove(0);
    let waited = started.elapsed().as_secs_f64();
    assert_eq!(r.status, Status::Timeout, "{:?}", r.message);
    assert!(
        waited < 1.2,
        "timed out after {waited} s, for a limit of 0.2 s"
    );
}

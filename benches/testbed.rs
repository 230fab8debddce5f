//! The physical testbed model: one right-hand-side evaluation (`accelerations`), one RK4
//! step, and one paired run of the testbed campaign with the physical model (Group 1,
//! 100 s, h = 0.01 s: 10 000 RK4 steps on the model side).

use criterion::{Criterion, criterion_group, criterion_main};
use dfsim::campaign::{Campaign, Value};
use dfsim::discretize::Integrator;
use dfsim::engine::CampaignSetup;
use dfsim::plant::{Input, NX};
use dfsim::sim::run_pair;
use std::hint::black_box;
use std::time::Duration;

fn testbed(c: &mut Criterion) {
    let campaign =
        Campaign::from_toml(include_str!("../campaigns/testbed.toml"), "testbed.toml").unwrap();
    // Group 1, physical, no stiffness error, no damping, m = 0.5 kg.
    let want = [
        Value::Num(1.0),
        Value::Word("physical".into()),
        Value::Num(0.0),
        Value::Num(0.0),
        Value::Num(0.5),
    ];
    let id = (0..campaign.len())
        .find(|&id| campaign.run(id).values == want)
        .expect("the physical Group 1 run exists");
    let setup = campaign.setup(&campaign.run(id)).unwrap();
    let tb = setup
        .testbed
        .as_ref()
        .filter(|t| t.fidelity == dfsim::testbed::Fidelity::Physical)
        .expect("a physical run")
        .testbed
        .clone();
    // A state with every coordinate and rate non-zero, so no term is skipped.
    let x: [f64; NX] = [
        1e-3, -2e-3, 0.01, 0.02, -0.015, 1e-4, -2e-4, 1e-3, 3e-3, -2e-3,
    ];
    let u = Input {
        wrench: [1e-4, -1e-4, 1e-4],
        tm_force_n: [1e-5, -2e-5],
    };

    let mut g = c.benchmark_group("testbed");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("accelerations", |b| {
        b.iter(|| tb.accelerations(black_box(&x), black_box(&u)))
    });
    g.bench_function("rk4_step", |b| {
        b.iter(|| {
            let mut y = black_box(x);
            tb.rk4_step(&mut y, black_box(&u), 0.01);
            y
        })
    });
    g.bench_function("paired_run_physical_group1", |b| {
        b.iter(|| run_pair(black_box(&setup), Integrator::Rk4))
    });
    g.finish();
}

criterion_group!(benches, testbed);
criterion_main!(benches);

//! One paired run of the paper scenario (Group 1: 100 s, h' = 0.01 s, Ts' = 0.1 s), and
//! one RHS evaluation of the plant.

use criterion::{Criterion, criterion_group, criterion_main};
use dfsim::campaign::Campaign;
use dfsim::engine::CampaignSetup;
use dfsim::plant::Input;
use dfsim::sim::reference::run_pair_staged;
use dfsim::sim::run_pair;
use std::hint::black_box;

fn paper() -> Campaign {
    Campaign::from_toml(include_str!("../campaigns/paper.toml"), "paper.toml").unwrap()
}

fn paired_run(c: &mut Criterion) {
    let campaign = paper();
    let mut g = c.benchmark_group("sim");
    for (name, id) in [("paired_run_group1", 0), ("paired_run_group2", 1)] {
        let setup = campaign.setup(&campaign.run(id)).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| run_pair(black_box(&setup), campaign.integrator))
        });
        g.bench_function(format!("{name}_staged"), |b| {
            b.iter(|| run_pair_staged(black_box(&setup)))
        });
    }
    let setup = campaign.setup(&campaign.run(0)).unwrap();
    let plant = setup.prototype.scenario.plant;
    let x = [1e-7; 10];
    let u = Input {
        wrench: [1e-4, -1e-4, 1e-4],
        tm_force_n: [0.0; 2],
    };
    g.bench_function("plant_rk4_step", |b| {
        b.iter(|| {
            let mut y = black_box(x);
            plant.rk4_step(&mut y, black_box(&u), 0.01);
            y
        })
    });
    g.finish();
}

criterion_group!(benches, paired_run);
criterion_main!(benches);

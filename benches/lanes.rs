//! Paired runs per lane width and integrator: 16 paper runs (8 of Group 1, 8 of Group 2, one
//! prototype, which later groups read from its trace; and stepped in every group), 16
//! noisy runs (with either noise generator) or 16 runs of the physical testbed per
//! iteration, so the time per paired run
//! is the median over 16. Setup of the runs (map folding, matrix exponential, noise
//! filters) is inside the timing, as in a campaign.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dfsim::campaign::Campaign;
use dfsim::discretize::Integrator;
use dfsim::engine::CampaignSetup;
use dfsim::sim::PairSetup;
use dfsim::sim::Workspace;
use dfsim::sim::lanes::{LaneWidth, Prototypes, run_pairs_at};
use std::hint::black_box;
use std::time::Duration;

fn setups(text: &str, n: u64) -> Vec<PairSetup> {
    setups_with(text, n, &[])
}

fn setups_with(text: &str, n: u64, overrides: &[(String, String)]) -> Vec<PairSetup> {
    let c = Campaign::from_toml_with_overrides(text, "campaign.toml", overrides).unwrap();
    (0..n)
        .map(|i| c.setup(&c.run(i % c.len())).unwrap())
        .collect()
}

fn lanes(c: &mut Criterion) {
    let paper = setups(include_str!("../campaigns/paper.toml"), 16);
    // noise.toml's runs 0..16: Group 1, homologous and independent pairing, 8 seeds each.
    let noise = setups(include_str!("../campaigns/noise.toml"), 16);
    // The same runs with MRG32k3a streams, drawn for all lanes at once.
    let mrg = [("noise.generator".to_string(), "mrg32k3a".to_string())];
    let noise_mrg = setups_with(include_str!("../campaigns/noise.toml"), 16, &mrg);
    // testbed.toml's physical runs: 16 of the 90, across stiffness error, damping and mass.
    let physical = {
        let c =
            Campaign::from_toml(include_str!("../campaigns/testbed.toml"), "testbed.toml").unwrap();
        let all: Vec<PairSetup> = (0..c.len())
            .map(|i| c.setup(&c.run(i)).unwrap())
            .filter(|s| {
                s.testbed
                    .as_ref()
                    .is_some_and(|t| t.fidelity == dfsim::testbed::Fidelity::Physical)
            })
            .collect();
        let stride = all.len() / 16;
        all.into_iter().step_by(stride).take(16).collect::<Vec<_>>()
    };
    // One worker's workspace, kept across iterations as a campaign's worker keeps it.
    let mut ws = Workspace::default();
    let mut g = c.benchmark_group("lanes");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1))
        .throughput(Throughput::Elements(16));
    for width in [LaneWidth::Scalar, LaneWidth::Avx2, LaneWidth::Avx512] {
        if !width.is_available() {
            continue;
        }
        for (integrator, name) in [(Integrator::Rk4, "rk4"), (Integrator::Exact, "exact")] {
            g.bench_function(format!("paper_{name}_{}", width.as_str()), |b| {
                b.iter(|| {
                    run_pairs_at(
                        &mut ws,
                        black_box(&paper),
                        integrator,
                        width,
                        Prototypes::Traced,
                    )
                })
            });
            // The same runs with the shared prototype stepped in every group, as in a
            // campaign whose prototypes never repeat.
            g.bench_function(format!("paper_{name}_stepped_{}", width.as_str()), |b| {
                b.iter(|| {
                    run_pairs_at(
                        &mut ws,
                        black_box(&paper),
                        integrator,
                        width,
                        Prototypes::Stepped,
                    )
                })
            });
        }
        g.bench_function(format!("noise_rk4_{}", width.as_str()), |b| {
            b.iter(|| {
                run_pairs_at(
                    &mut ws,
                    black_box(&noise),
                    Integrator::Rk4,
                    width,
                    Prototypes::Traced,
                )
            })
        });
        g.bench_function(format!("noise_mrg32k3a_rk4_{}", width.as_str()), |b| {
            b.iter(|| {
                run_pairs_at(
                    &mut ws,
                    black_box(&noise_mrg),
                    Integrator::Rk4,
                    width,
                    Prototypes::Traced,
                )
            })
        });
        g.bench_function(format!("physical_rk4_{}", width.as_str()), |b| {
            b.iter(|| {
                run_pairs_at(
                    &mut ws,
                    black_box(&physical),
                    Integrator::Rk4,
                    width,
                    Prototypes::Traced,
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, lanes);
criterion_main!(benches);

//! Cost per sample of the noise sources: white, and the LISA shape (two sections), with
//! and without the random draw, and the N(0, 1) draw alone from each generator.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dfsim::noise::{
    Generator, NoiseGenerator, NoiseShape, NoiseSource, NoiseSpec, ShapingFilter, Side, Stream,
    stream_for,
};

const BLOCK: usize = 4096;
const FS: f64 = 10.0;

fn lisa() -> NoiseSpec {
    NoiseSpec {
        level: 1.0e-9,
        shape: NoiseShape::Lisa {
            f1_hz: 4.0e-4,
            f2_hz: 8.0e-3,
            reg_hz: None,
        },
    }
}

fn powerlaw() -> NoiseSpec {
    NoiseSpec {
        level: 1.0e-9,
        shape: NoiseShape::Powerlaw {
            alpha: 1.0,
            band_hz: [1.0e-3, 0.5],
        },
    }
}

fn bench_sources(c: &mut Criterion) {
    let mut g = c.benchmark_group("noise_per_sample");
    g.throughput(Throughput::Elements(BLOCK as u64));
    let mut out = vec![0.0; BLOCK];
    for (name, spec) in [
        ("white", NoiseSpec::white(1.0e-7)),
        ("lisa", lisa()),
        ("powerlaw_a1_2.7dec", powerlaw()),
    ] {
        let mut src = NoiseSource::new(&spec, FS, stream_for(1, 2, 3, Side::Prototype)).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| {
                src.fill(&mut out);
                black_box(&out);
            })
        });
    }
    // The filter kernel alone, on a fixed input: the cost the RNG does not account for.
    let filter = ShapingFilter::design(&lisa().shape, FS).unwrap();
    let mut generator = NoiseGenerator::<f64>::new(&filter, 1.0);
    let white: Vec<f64> = (0..BLOCK)
        .map(|i| ((i * 7919) % 1000) as f64 * 1e-3 - 0.5)
        .collect();
    g.bench_function("lisa_filter_only", |b| {
        b.iter(|| {
            for (y, &w) in out.iter_mut().zip(&white) {
                *y = generator.next(black_box(w));
            }
            black_box(&out);
        })
    });
    // One scalar draw of each generator (the lane paths draw MRG32k3a for 4 or 8 runs in
    // one vector operation; see the `lanes` bench).
    for generator in [Generator::Chacha8, Generator::Mrg32k3a] {
        let mut stream = Stream::new(generator, 1, 2, 3, Side::Prototype);
        g.bench_function(format!("normal_{}", generator.name()), |b| {
            b.iter(|| {
                for y in out.iter_mut() {
                    *y = stream.next_normal();
                }
                black_box(&out);
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_sources);
criterion_main!(benches);

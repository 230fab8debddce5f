//! Writing 10⁵ rows of a metrics-like table to one Parquet part, finish and fsync
//! included; criterion reports the throughput in rows per second.

use std::hint::black_box;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use dfsim::output::{Cell, ColumnKind, ColumnSpec, PartOptions, PartWriter, TableLayout};

const ROWS: usize = 100_000;
const AXES: usize = 4;
const METRICS: usize = 50;
const STATUSES: [&str; 3] = ["Solved", "MaxIterations", "Diverged"];

/// 60 columns: ids and counters, grid axes, a status, a flag and 50 float metrics.
fn metrics_layout() -> TableLayout {
    let mut columns = vec![
        ColumnSpec::new("run_id", ColumnKind::U64, "Run identifier"),
        ColumnSpec::new("seed", ColumnKind::U64, "Run seed"),
        ColumnSpec::new("steps", ColumnKind::U64, "Integration steps"),
        ColumnSpec::new("qp_iters", ColumnKind::U64, "QP iterations"),
        ColumnSpec::new("status", ColumnKind::Utf8Dict, "Run status"),
        ColumnSpec::new("saturated", ColumnKind::Bool, "Actuator saturated"),
    ];
    for a in 0..AXES {
        columns.push(ColumnSpec::new(
            format!("axis_{a}"),
            ColumnKind::F64,
            "Grid axis",
        ));
    }
    for m in 0..METRICS {
        columns.push(ColumnSpec::new(format!("metric_{m}"), ColumnKind::F64, "Metric").nullable());
    }
    TableLayout::new(columns).unwrap()
}

/// splitmix64: a seeded, portable stream for the bench inputs.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

struct Inputs {
    seeds: Vec<u64>,
    metrics: Vec<f64>,
}

fn inputs() -> Inputs {
    let mut s = 42;
    let seeds = (0..ROWS).map(|_| splitmix(&mut s)).collect();
    let metrics = (0..ROWS * METRICS)
        .map(|_| (splitmix(&mut s) >> 11) as f64 / (1u64 << 53) as f64 * 1e-3)
        .collect();
    Inputs { seeds, metrics }
}

fn write_part(dir: &std::path::Path, layout: &TableLayout, inputs: &Inputs) -> u64 {
    let options = PartOptions {
        key_value: vec![("campaign_hash".into(), "bench".into())],
        ..PartOptions::default()
    };
    let mut part = PartWriter::create(&dir.join("metrics"), 0, layout, &options).unwrap();
    let mut row = Vec::with_capacity(layout.len());
    for i in 0..ROWS {
        row.clear();
        row.extend([
            Cell::U64(i as u64),
            Cell::U64(inputs.seeds[i]),
            Cell::U64(20_000),
            Cell::U64(6 + (i % 5) as u64),
            Cell::Str(STATUSES[i % 3]),
            Cell::Bool(i % 11 == 0),
        ]);
        // Grid axes take few distinct values, as in a campaign grid.
        row.extend((0..AXES).map(|a| Cell::F64(((i >> (2 * a)) % 4) as f64 * 0.5)));
        row.extend(
            inputs.metrics[i * METRICS..(i + 1) * METRICS]
                .iter()
                .map(|&v| Cell::F64(v)),
        );
        part.push_row(&row).unwrap();
    }
    part.finish().unwrap().bytes
}

fn bench_write(c: &mut Criterion) {
    let layout = metrics_layout();
    assert_eq!(layout.len(), 60);
    let inputs = inputs();
    let dir = tempfile::tempdir().unwrap();
    println!(
        "part of {ROWS} rows: {} bytes",
        write_part(dir.path(), &layout, &inputs)
    );
    let mut group = c.benchmark_group("output");
    group.sample_size(10);
    group.throughput(Throughput::Elements(ROWS as u64));
    group.bench_function("write_100k_rows_60_columns", |b| {
        b.iter_batched(
            || tempfile::tempdir().unwrap(),
            |dir| {
                black_box(write_part(dir.path(), &layout, &inputs));
                dir
            },
            BatchSize::PerIteration,
        )
    });
    group.finish();
}

criterion_group!(benches, bench_write);
criterion_main!(benches);

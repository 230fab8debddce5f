//! Allocation benches: building A⁺/A⁻ for the paper's layout, and one runtime allocation.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use dfsim::allocation::{AllocationKernel, Allocator, reference};

fn allocator_new(c: &mut Criterion) {
    let matrix = reference::a7();
    c.bench_function("allocation/allocator_new_a7", |b| {
        b.iter(|| Allocator::new(black_box(&matrix), None).unwrap())
    });
}

fn allocate(c: &mut Criterion) {
    let allocator = Allocator::new(&reference::a7(), Some(0.5)).unwrap();
    let kernel = AllocationKernel::<f64>::new(&allocator);
    let mut thrust_n = vec![0.0; kernel.thruster_count()];
    let u = [3e-2, -1.2e-2, 4e-3];
    c.bench_function("allocation/allocate_a7", |b| {
        b.iter(|| kernel.allocate(black_box(u), black_box(&mut thrust_n)))
    });
}

criterion_group!(benches, allocator_new, allocate);
criterion_main!(benches);

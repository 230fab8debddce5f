//! The stepping loop of a paired run allocates nothing.
//!
//! A counting global allocator (global only in this test binary) counts every allocation.
//! Setup and the result may allocate; the loop between them must not. Tests in one binary
//! run in parallel threads, so the count is per thread.

use dfsim::campaign::Campaign;
use dfsim::discretize::Integrator;
use dfsim::engine::CampaignSetup;
use dfsim::sim::Workspace;
use dfsim::sim::lanes::{LaneWidth, Prototypes, SteppingProbe, run_pairs_at};
use dfsim::sim::{PairSetup, Status};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; counting touches only a thread-local `Cell`
// with a const initialiser, which does not allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// The first runs of a campaign, with `--set` overrides, shortened to `duration_s`.
fn setups(text: &str, duration_s: f64, overrides: &[(&str, &str)]) -> Vec<PairSetup> {
    let overrides: Vec<(String, String)> = overrides
        .iter()
        .map(|(p, v)| (p.to_string(), v.to_string()))
        .collect();
    let c = Campaign::from_toml_with_overrides(text, "campaign.toml", &overrides).unwrap();
    (0..c.len().min(4))
        .map(|id| {
            let mut p = c.params(&c.run(id));
            p.duration_s = duration_s;
            c.setup_params(&p).unwrap()
        })
        .collect()
}

const PAPER: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/paper.toml"));
const NOISE: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/noise.toml"));
const MRG: &[(&str, &str)] = &[("noise.generator", "mrg32k3a")];

/// Runs `probe`'s loop, which must end `ok` without allocating.
fn assert_loop_allocates_nothing(mut probe: SteppingProbe, what: &str) {
    let before = allocations();
    probe.run();
    let during = allocations() - before;
    assert_eq!(probe.finish().status, Status::Ok, "{what}");
    assert_eq!(during, 0, "{what}: {during} allocations");
}

/// The scalar loop, noise-free and noisy (either generator), under both integrators: zero
/// allocations.
#[test]
fn stepping_loop_allocates_nothing() {
    for (text, name, over) in [
        (PAPER, "paper", &[][..]),
        (NOISE, "noise", &[][..]),
        (NOISE, "noise, mrg32k3a", MRG),
    ] {
        for integrator in [Integrator::Rk4, Integrator::Exact] {
            for s in setups(text, 100.0, over) {
                let probe = SteppingProbe::new(&s, integrator).expect("valid");
                assert_loop_allocates_nothing(probe, &format!("{name} {integrator:?}"));
            }
        }
    }
}

/// Recording a prototype's trace and reading a trace instead of stepping the prototype
/// allocate nothing in the loop either.
#[test]
fn traced_prototype_loops_allocate_nothing() {
    for integrator in [Integrator::Rk4, Integrator::Exact] {
        for s in setups(PAPER, 100.0, &[]) {
            for (name, probe) in [
                ("recording", SteppingProbe::recording(&s, integrator)),
                ("traced", SteppingProbe::traced(&s, integrator)),
            ] {
                let probe = probe.expect("valid");
                assert!(
                    probe.uses_trace(),
                    "{name}: the paper's prototype is traced"
                );
                assert_loop_allocates_nothing(probe, &format!("{name} {integrator:?}"));
            }
        }
    }
}

/// The SIMD path runs the same generic loop; its allocations do not grow with the number
/// of steps, so none happens per step. A first run fills the worker's caches (step maps,
/// spectral plans), which allocate once per worker, not per run.
#[test]
fn lane_path_allocations_do_not_grow_with_steps() {
    // One worker's workspace, kept across the calls as a campaign's worker keeps it.
    let mut ws = Workspace::default();
    let mut count = |text: &str, duration_s: f64, over: &[(&str, &str)]| {
        let s = setups(text, duration_s, over);
        let before = allocations();
        let r = run_pairs_at(
            &mut ws,
            &s,
            Integrator::Rk4,
            LaneWidth::detect(),
            Prototypes::Traced,
        )
        .unwrap();
        let n = allocations() - before;
        assert!(r.iter().all(|r| r.status == Status::Ok));
        n
    };
    count(PAPER, 1.0, &[]);
    assert_eq!(count(PAPER, 10.0, &[]), count(PAPER, 100.0, &[]), "paper");
    // Noisy groups record spectral samples into buffers the thread keeps; the longest run
    // first sizes them.
    for (over, name) in [(&[][..], "noise"), (MRG, "noise, mrg32k3a")] {
        count(NOISE, 100.0, over);
        assert_eq!(
            count(NOISE, 30.0, over),
            count(NOISE, 100.0, over),
            "{name}"
        );
    }
}

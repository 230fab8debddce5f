//! dfsim's integration tests, in one binary whose modules mirror `src/`.
//!
//! One binary links the library and its heavy dependencies (arrow, parquet, clarabel,
//! plotters) once, not once per file. `cargo test --test it campaign::` runs one module's
//! tests; `cargo test --test it` runs them all. Tests that drive the real `dfsim` binary
//! (`cli`, `resume`, `shard`, parts of `golden` and `output`) share `common`.

mod allocation;
mod audit;
mod budget;
mod calibrate;
mod campaign;
mod cli;
mod common;
mod dimensions;
mod fuzz;
mod golden;
mod json;
mod measured;
mod montecarlo;
mod noise;
mod output;
mod plot;
mod rerun;
mod resume;
mod schemas;
mod sensitivity;
mod sensitivity_cmd;
mod shard;
mod sim;
mod sweep;
mod testbed;
mod toolchain;

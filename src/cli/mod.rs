//! The binary's subcommands that have a file of their own: each holds its clap arguments
//! and a handler that parses, calls the library and prints. The library never sees this
//! module (`lib.rs` does not declare it).

pub(crate) mod calibrate;
pub(crate) mod replay;
pub(crate) mod rerun;
pub(crate) mod rescale;
pub(crate) mod sensitivity;
pub(crate) mod tolerance;

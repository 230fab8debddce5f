//! dfsim: similarity campaigns for drag-free satellite ground simulators.
#![warn(missing_docs)]

pub mod dimensions;
pub mod real;

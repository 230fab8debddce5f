//! dfsim: similarity campaigns for drag-free satellite ground simulators.
#![warn(missing_docs)]

pub mod noise;
pub mod real;

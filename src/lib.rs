//! dfsim: similarity campaigns for drag-free satellite ground simulators.
#![warn(missing_docs)]

pub mod controller;
pub mod plant;
pub mod real;
pub mod scaling;

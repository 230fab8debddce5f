//! dfsim: similarity campaigns for drag-free satellite ground simulators.
#![warn(missing_docs)]

pub mod allocation;
pub mod audit;
pub mod campaign;
pub mod controller;
pub mod dataset;
pub mod dimensions;
pub mod discretize;
pub mod golden;
pub mod merge;
pub mod metrics;
pub mod noise;
pub mod output;
pub mod plant;
pub mod plot;
pub mod real;
pub mod resume;
pub mod scaling;
pub mod scenario;
pub mod shard;
pub mod sim;
pub mod testbed;

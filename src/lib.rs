//! dfsim: similarity campaigns for drag-free satellite ground simulators.
//!
//! A space prototype (a drag-free satellite with two test masses) and its scaled ground
//! model (an air-bearing platform with two inverted pendulums) are simulated in pairs, the
//! model's outputs are scaled back up by the laws of Buckingham's Pi theorem, and the
//! similarity of the two is measured. A guided tour, in the order data flows:
//!
//! 1. [`campaign`]: a TOML file is read into a raw [`campaign::spec::CampaignSpec`], then
//!    validated into a [`campaign::Campaign`] that counts its runs and hands them out lazily
//!    by `run_id` ([`campaign::Campaign::run`]).
//! 2. [`scenario`] and [`scaling`]: a run's prototype [`scenario::Scenario`] is seen through
//!    the basic factors [`scaling::Factors`] to give the model ([`scenario::Scenario::scaled`]);
//!    [`dimensions`] derives those laws from the dimensions, and [`audit`] checks a campaign
//!    against them.
//! 3. [`sim`]: [`sim::run_pair`] runs both sides in lock-step through the same [`plant`],
//!    [`controller`] and [`allocation`] code, generic over [`real::Real`] so that
//!    [`sim::lanes`] can run several pairs per SIMD register; [`noise`] feeds both sides,
//!    [`testbed`] replaces the ideal model with the physical one, and [`discretize`] folds or
//!    solves the linear steps.
//! 4. [`metrics`]: nrmse, maximum error and peaks per channel, streamed as the pair runs.
//! 5. [`engine`]: above [`campaign`] and [`sim`], which know nothing of each other, it
//!    turns a run into a [`sim::PairSetup`] ([`engine::CampaignSetup`]), runs a campaign in
//!    parallel into one [`record::Sink`], and applies an output folder's resume policy.
//! 6. [`dataset`] and [`output`]: one row per [`record::RunRecord`] into Parquet parts,
//!    staged and renamed; [`resume`], [`shard`], [`lock`] and [`merge`] make long and
//!    distributed campaigns safe; [`golden`] compares slices with recorded data, and [`plot`] draws them.
//!
//! [`config`] holds the `file:line:col` error every configuration reader shares.
//!
//! The library does no terminal I/O; the `dfsim` binary parses arguments and prints.
#![warn(missing_docs)]

pub mod allocation;
pub mod audit;
pub mod budget;
pub mod calibrate;
pub mod campaign;
pub mod config;
pub mod controller;
pub mod dataset;
pub mod dimensions;
pub mod discretize;
pub mod engine;
pub mod golden;
pub mod lock;
pub mod measured;
pub mod merge;
pub mod metrics;
pub mod noise;
pub mod output;
pub mod plant;
pub mod plot;
pub mod progress;
pub mod real;
pub mod record;
pub mod resume;
pub mod scaling;
pub mod scenario;
pub mod sensitivity;
pub mod shard;
pub mod sim;
pub mod testbed;
pub mod tolerance;

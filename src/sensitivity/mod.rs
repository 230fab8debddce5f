//! Global sensitivity of a scalar output to independent inputs: Sobol' indices from a
//! Saltelli design and Morris elementary effects.
//!
//! The estimators take the outputs in the design's run order and return numbers; they
//! know nothing of campaigns, metrics or files, so they are tested on functions whose
//! indices are known in closed form (Ishigami, linear, additive). Every resampling is
//! seeded, so the same outputs give the same intervals. [`study`] binds them to a
//! campaign: the design as `--set` overrides of its `[montecarlo]` block, the checks made
//! before any run, and the indices of the finished rows.

pub mod morris;
pub mod sobol;
pub mod study;

pub use morris::{MorrisDesign, MorrisEffect, morris_effects};
pub use sobol::{SaltelliMatrix, SobolIndex, saltelli_matrix, sobol_indices};

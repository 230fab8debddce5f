//! Global sensitivity of a scalar output to independent inputs: Sobol' indices from a
//! Saltelli design and Morris elementary effects.
//!
//! The estimators take the outputs in the design's run order and return numbers; they
//! know nothing of campaigns, metrics or files, so they are tested on functions whose
//! indices are known in closed form (Ishigami, linear, additive). Every resampling is
//! seeded, so the same outputs give the same intervals.

pub mod morris;
pub mod sobol;

pub use morris::{MorrisDesign, MorrisEffect, morris_effects};
pub use sobol::{SaltelliMatrix, SobolIndex, saltelli_matrix, sobol_indices};

//! Dimensional analysis of the prototype and model systems (sections 2.3, 3.2 and 4.2).
//!
//! This module owns the dimensions of dfsim's physical variables and everything that
//! follows from them alone: the Pi groups (eqs. 8–12, 55), the scaling law of every
//! variable in terms of the basic factors `λ_M`, `λ_x`, `λ_x1`, `λ_t` (eqs. 39, 56), the
//! number of independent factors, a term-by-term homogeneity check of the governing
//! equations (eqs. 5, 7/16, 54), and the scale-factor table that `dfsim scaling` prints.
//!
//! Nothing here is hard-coded from the paper's results: laws come from exact rational
//! elimination on the dimension matrix, and the tie `λ_x1 = λ_x` comes from checking
//! eq. (7). It does no I/O; renderers return `String`s for the binary to print.
//!
//! Greek letters appear only in strings (symbols such as `φ'`, `λ_M`); identifiers stay
//! ASCII (`phi`), so no `confusable_idents` allowance is needed.
//!
//! ```
//! use dfsim::dimensions::{OutputFormat, ScalingTable};
//! use dfsim::scaling::Factors;
//! let factors = Factors::new(0.2, 0.25, 0.25, 1.0).unwrap();
//! let table = ScalingTable::new(&factors);
//! let iz = table.row("inertia_sc_z_kg_m2").unwrap();
//! assert_eq!(iz.formula, "λ_M·λ_x^2");
//! assert!((iz.value - 0.0125).abs() < 1e-15);
//! let _text = table.render(OutputFormat::Text);
//! ```

mod analysis;
mod dimension;
mod equations;
mod linalg;
mod registry;
mod table;

pub use analysis::{Analysis, DEFAULT_BASICS, PiGroup, ScaleLaw};
pub use dimension::{BASE_COUNT, BaseDim, Dimension, Kind};
pub use equations::{
    Constraint, Equation, EquationSet, Func, HomogeneityReport, Issue, Term, TermDimension,
    Witness, eq5, eq7, eq54, paper_equations,
};
pub use linalg::{RatMatrix, Rref};
pub use registry::{Registry, Source, Variable};
pub use table::{ConstraintCheck, FactorValue, OutputFormat, ScalingRow, ScalingTable};

use crate::scaling::Factors;

/// The paper's Group 1 (Tables 3–5): `λ_M = 0.2`, `λ_x = λ_x1 = 0.25`, `λ_t = 1`.
pub const PAPER_GROUP1: Factors = Factors {
    lambda_m: 0.2,
    lambda_x: 0.25,
    lambda_x1: 0.25,
    lambda_t: 1.0,
};

/// The paper's Group 2 (Tables 4, 5): Group 1 with `λ_t = 0.1`.
pub const PAPER_GROUP2: Factors = Factors {
    lambda_t: 0.1,
    ..PAPER_GROUP1
};

/// `[λ_M, λ_x, λ_x1, λ_t]`: the order of [`DEFAULT_BASICS`], which every law of
/// [`Analysis::standard`] uses for its exponents, so `law.eval(&basic_values(f))` is the
/// law's value for the runtime factors `f`.
pub fn basic_values(f: &Factors) -> [f64; 4] {
    [f.lambda_m, f.lambda_x, f.lambda_x1, f.lambda_t]
}

/// Unusable input to the dimensional analysis; each message says how to fix it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DimensionError {
    /// A variable id that the registry does not hold.
    #[error("unknown variable '{id}'; expected one of {known}")]
    UnknownVariable {
        /// The id asked for.
        id: String,
        /// Every known id, comma-separated.
        known: String,
    },
    /// Two variables with one id.
    #[error("variable id '{id}' is defined twice; ids must be unique")]
    DuplicateVariable {
        /// The repeated id.
        id: String,
    },
    /// A basic variable listed twice.
    #[error("basic variable '{id}' is listed twice; list each basic variable once")]
    DuplicateBasic {
        /// The repeated id.
        id: String,
    },
    /// A basic variable whose dimension is a product of powers of the earlier basics.
    #[error(
        "basic variable {basic} ({id}) is dimensionally dependent on the other basics \
         ([{basic}] = [{relation}]); choose basics with independent dimensions, \
         e.g. M', x', x'_1, t'"
    )]
    DependentBasics {
        /// Symbol of the dependent basic.
        basic: String,
        /// Its id.
        id: String,
        /// Its dimension as a product of the earlier basics, e.g. `x'`.
        relation: String,
    },
    /// Basics that do not span every variable's dimension.
    #[error(
        "{given} basic variables span fewer than the {rank} independent dimensions: \
         {symbol} [{dimension}] cannot be expressed; add a basic carrying that dimension"
    )]
    TooFewBasics {
        /// Number of basics given.
        given: usize,
        /// Rank of the dimension matrix.
        rank: usize,
        /// Symbol of a variable outside their span.
        symbol: String,
        /// Its dimension.
        dimension: String,
    },
    /// An output format name that is not known.
    #[error("unknown format '{name}'; expected one of text, json, csv")]
    UnknownFormat {
        /// The name given.
        name: String,
    },
}

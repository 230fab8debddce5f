//! How precisely the testbed must be built: the largest deviation of each built quantity
//! from its nominal that keeps a similarity budget, then the probability that all of them
//! together keep it (`dfsim tolerance`).
//!
//! - [`rule`] reads budgets (`PATTERN<=VALUE`) and resolves them to metric columns.
//! - [`search`] finds the first crossing of a pass/fail response in δ ≥ 0 (bracketing,
//!   bisection, checks for a non-monotone response); it knows nothing of runs.
//! - [`journal`] keeps one fsync'd line per finished probe, so a killed solve resumes.
//! - [`joint`] draws every parameter within its tolerance at once and counts the yield,
//!   with a Wilson interval, and shrinks the tolerances to a target yield.
//! - [`mod@solve`] ties them to a campaign: every probe is a real paired run of the engine.
//! - [`table`] writes `tolerances.md`, `.csv` and `.parquet`.
//!
//! Not to be confused with [`crate::tolerance`], the rules by which `dfsim compare`
//! judges a column.

pub mod joint;
pub mod journal;
pub mod rule;
pub mod search;
pub mod solve;
pub mod table;

pub use joint::Spread;
pub use rule::Budget;
pub use solve::{Plan, Request, Row, Solved, prepare, solve};

use std::path::PathBuf;

/// Why a tolerance solve cannot start or go on; each message says how to fix the input.
#[derive(Debug, thiserror::Error)]
pub enum BudgetError {
    /// A `--budget` that is not `PATTERN<=VALUE`.
    #[error("--budget '{text}': {reason}; write it as PATTERN<=VALUE, e.g. 'nrmse_x*<=1e-2'")]
    Malformed {
        /// The argument.
        text: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A budget pattern that matches no metric column of the campaign.
    #[error(
        "--budget '{pattern}' matches no metric column of this campaign; the columns a budget can name are: {}",
        columns.join(", ")
    )]
    NoColumn {
        /// The pattern.
        pattern: String,
        /// The columns it could have matched.
        columns: Vec<String>,
    },
    /// No `--budget` at all.
    #[error("give at least one --budget 'PATTERN<=VALUE', e.g. --budget 'nrmse_x*<=1e-2'")]
    NoBudget,
    /// No `--param` at all.
    #[error("give at least one --param; dfsim tolerance solves for: {}", built.join(", "))]
    NoParam {
        /// The paths that can be solved for.
        built: Vec<String>,
    },
    /// A `--param` that is no parameter path.
    #[error("--param {message}")]
    UnknownParam {
        /// The registry's message, with a suggestion.
        message: String,
    },
    /// A `--param` that is not a built quantity.
    #[error(
        "--param {path} is not a quantity of the built testbed, so it cannot be toleranced; \
         dfsim tolerance solves for: {}",
        built.join(", ")
    )]
    NotBuilt {
        /// The path.
        path: String,
        /// The paths that can be solved for.
        built: Vec<String>,
    },
    /// A `--param` given twice.
    #[error("--param {path} is given twice; give each parameter once")]
    Duplicate {
        /// The path.
        path: String,
    },
    /// A `--param` the campaign leaves unset.
    #[error(
        "--param {path} has no nominal value in this campaign (it follows the laws or needs \
         a [testbed] table); give it in the campaign file, or with --set {path}=VALUE"
    )]
    NoNominal {
        /// The path.
        path: String,
    },
    /// A `--param` that is a grid axis of the campaign.
    #[error(
        "--param {path} is a grid axis of the campaign, so it has no single nominal; remove \
         that [[axis]], or fix its value with --set {path}=VALUE"
    )]
    IsAxis {
        /// The path.
        path: String,
    },
    /// A `--param` that a `[derived]` rule sets.
    #[error("--param {path} is set by a [derived] rule; solve for the rule's source instead")]
    Derived {
        /// The path.
        path: String,
    },
    /// A campaign with `[montecarlo]`.
    #[error(
        "the campaign draws [montecarlo] parameters, so its runs have no single nominal; \
         remove the [montecarlo] block (dfsim tolerance draws its own joint Monte Carlo)"
    )]
    MonteCarlo,
    /// Too many grid points to solve around.
    #[error(
        "the campaign has {runs} runs; dfsim tolerance solves around each run as a nominal \
         design and takes at most {max}: shorten its axes or fix them with --set"
    )]
    TooManyDesigns {
        /// The campaign's runs.
        runs: u64,
        /// The cap.
        max: u64,
    },
    /// A numeric option out of its range.
    #[error("{option} {value} {expected}")]
    Option {
        /// The flag.
        option: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// `--yield` beyond what `--samples` can show.
    #[error(
        "--yield {target} cannot be shown with --samples {samples}: with no failure at all the \
         95% Wilson lower bound is {best:.4}; pass --samples {needed} or more"
    )]
    YieldSamples {
        /// The target yield.
        target: f64,
        /// The samples asked for.
        samples: u64,
        /// The best lower bound those samples can give.
        best: f64,
        /// The fewest samples that can show the target.
        needed: u64,
    },
    /// The nominal design already breaks the budget.
    #[error(
        "the budget is already violated at nominal ({details}); raise the budget above the \
         nominal values, or fix the nominal design"
    )]
    ViolatedAtNominal {
        /// Each offending design, column, value and limit.
        details: String,
    },
    /// The probe journal cannot be read or written.
    #[error("cannot {action} the probe journal {}: {source}", path.display())]
    Journal {
        /// What was being done.
        action: &'static str,
        /// The journal.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The folder holds probes of another solve.
    #[error(
        "{} holds the probes of another tolerance solve (another campaign or budget columns); \
         use another --out folder, or delete that file to start over",
        path.display()
    )]
    JournalMismatch {
        /// The journal.
        path: PathBuf,
    },
    /// Stopped by [`Plan::cancel_on`]'s flag; every probe finished is in the journal.
    #[error(
        "interrupted: the probes finished so far are in the journal; run the same command \
         again to resume from them"
    )]
    Interrupted,
    /// The worker pool could not start.
    #[error(transparent)]
    Engine(#[from] crate::engine::EngineError),
    /// The Parquet table could not be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
}

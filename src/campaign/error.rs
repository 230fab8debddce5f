//! Errors in a campaign file, located at `file:line:col` (defined in [`crate::config`]).

pub use crate::config::{ConfigError, Locator};

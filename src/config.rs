//! Errors in a configuration file (a campaign, a tolerances or a design file), located at
//! `file:line:col`.
//!
//! It sits below every module that reads such a file, so that `campaign` and `golden`
//! share one error without importing each other.

use std::fmt;
use std::ops::Range;

/// A configuration file that cannot be used, with where and why.
///
/// An error without a file position (a `--set path=value` override) has `line` and
/// `col` 0, `file` naming the override, and displays as `--set path=value: message`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// The file as the user named it (or the override, when `line` is 0).
    pub file: String,
    /// 1-based line; 0 when the error has no file position.
    pub line: usize,
    /// 1-based column, in characters; 0 when the error has no file position.
    pub col: usize,
    /// What is wrong and how to fix it.
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            return write!(f, "{}: {}", self.file, self.message);
        }
        write!(
            f,
            "{}:{}:{}: {}",
            self.file, self.line, self.col, self.message
        )
    }
}

impl std::error::Error for ConfigError {}

/// Maps byte offsets of one source text to line and column.
#[derive(Debug, Clone, Copy)]
pub struct Locator<'a> {
    /// The file name to report.
    pub file: &'a str,
    /// The text the spans refer to.
    pub text: &'a str,
}

impl Locator<'_> {
    /// An error at the start of `span` (or at the end of the file if there is none).
    pub fn error(&self, span: Option<Range<usize>>, message: impl Into<String>) -> ConfigError {
        let offset = span.map_or(self.text.len(), |s| s.start.min(self.text.len()));
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let col = self.text[line_start..offset].chars().count() + 1;
        ConfigError {
            file: self.file.to_string(),
            line,
            col,
            message: message.into(),
        }
    }
}

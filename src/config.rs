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

/// The text of a configuration file read as `bytes`, or an error at the `line:col` of its
/// first byte that is not UTF-8 (TOML files are UTF-8).
pub fn utf8<'a>(bytes: &'a [u8], file: &str) -> Result<&'a str, ConfigError> {
    std::str::from_utf8(bytes).map_err(|e| {
        let valid = &bytes[..e.valid_up_to()];
        let text = std::str::from_utf8(valid).expect("the prefix is valid UTF-8");
        let loc = Locator { file, text };
        let bad = bytes[e.valid_up_to()];
        loc.error(
            Some(text.len()..text.len()),
            format!(
                "byte 0x{bad:02x} is not valid UTF-8; save the file as UTF-8 (TOML files are UTF-8)"
            ),
        )
    })
}

/// The dotted path (`table.key`) of the `key = value` line holding byte `offset` of a TOML
/// `text`, with the nearest table header above it: a type error from the deserializer
/// names the value's type, not its key, and the key is what the user looks for.
/// `None` off such a line (inline tables and multi-line arrays are not followed).
pub fn key_path_at(text: &str, offset: usize) -> Option<String> {
    let start = text.get(..offset)?.rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next()?;
    let (key, _) = line.split_once('=')?;
    let key = key.trim();
    if key.is_empty() || key.starts_with('#') || key.starts_with('[') {
        return None;
    }
    let table = text[..start].lines().rev().find_map(|l| {
        let l = l.trim_start();
        let header = l.strip_prefix('[')?;
        let header = header.strip_prefix('[').unwrap_or(header);
        Some(header.split(']').next()?.trim().to_string())
    });
    Some(match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key.to_string(),
    })
}

/// `v` for a message: as written in a file (`0.1`, `-1`), or in exponent form when that
/// would be a long run of zeros (`5e-324`, `1e300`).
pub fn short_num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-6..1e16).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A value's key is found with its table, for plain and array-of-tables headers.
    #[test]
    fn key_path_at_names_the_table_and_key() {
        let text =
            "[campaign]\nname = \"x\"\n\n[[prototype.test_mass]]  # one\nmass_kg = \"abc\"\n";
        let at = text.find("\"abc").unwrap();
        assert_eq!(
            key_path_at(text, at).as_deref(),
            Some("prototype.test_mass.mass_kg")
        );
        assert_eq!(key_path_at(text, 3), None, "a header is no key");
        assert_eq!(key_path_at("seed = true\n", 7).as_deref(), Some("seed"));
    }

    /// The first bad byte is located in characters, after multi-byte ones on its line.
    #[test]
    fn invalid_utf8_is_located_at_its_first_bad_byte() {
        let bytes = b"[campaign]\nname = \"\xc3\xa9t\xff\"\n";
        let e = utf8(bytes, "c.toml").unwrap_err();
        assert_eq!((e.line, e.col), (2, 11), "{e}");
        assert!(e.message.contains("0xff"), "{e}");
        assert_eq!(utf8(b"a = 1\n", "c.toml"), Ok("a = 1\n"));
    }
}

//! `--sweep PATH=SPEC`: a grid axis given on the command line, in the style of Hydra's
//! multirun, that adds an axis to the campaign or replaces the file's axis over `PATH`.
//!
//! SPEC is `V1,V2,…` (numbers, or words for a word parameter), `linspace(a,b,n)` or
//! `logspace(a,b,n)` (the values themselves, both > 0). The sweep is applied to the text
//! of the file, so the axis is checked, counted and expanded exactly as one written there:
//! a replaced axis keeps its place (run_ids follow the axis order), a new one comes last.
//! The campaign hash covers the sweeps as it covers `--set`.

use super::error::{ConfigError, Locator};
use super::registry;
use std::ops::Range;

/// The error of a `--sweep path=spec` that cannot be applied.
fn sweep_error(path: &str, spec: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        file: format!("--sweep {path}={spec}"),
        line: 0,
        col: 0,
        message: message.into(),
    }
}

/// The TOML body of the axis `path` swept over `spec`: `param = …` and its values.
fn axis_body(path: &str, spec: &str) -> Result<String, ConfigError> {
    let fail = |m: String| sweep_error(path, spec, m);
    let def = registry::find(path).ok_or_else(|| {
        fail(format!(
            "unknown parameter '{path}'{}; a sweep takes a parameter path such as scaling.lambda_t",
            registry::did_you_mean(path, registry::paths())
        ))
    })?;
    let quoted = |s: &str| toml::Value::String(s.to_string()).to_string();
    let param = format!("param = {}\n", quoted(path));
    let spec = spec.trim();
    for kind in ["linspace", "logspace"] {
        if let Some(args) = spec
            .strip_prefix(kind)
            .and_then(|r| r.trim().strip_prefix('('))
            .and_then(|r| r.strip_suffix(')'))
        {
            let usage = || {
                fail(format!(
                    "expected {kind}(START,STOP,NUM), e.g. {kind}(0.1,1,5)"
                ))
            };
            let parts: Vec<&str> = args.split(',').map(str::trim).collect();
            let [a, b, n] = parts[..] else {
                return Err(usage());
            };
            let (Ok(a), Ok(b), Ok(n)) = (a.parse::<f64>(), b.parse::<f64>(), n.parse::<u64>())
            else {
                return Err(usage());
            };
            return Ok(format!(
                "{param}{kind} = {{ start = {a:?}, stop = {b:?}, num = {n} }}\n"
            ));
        }
    }
    let mut values = Vec::new();
    for v in spec.split(',').map(str::trim) {
        if v.is_empty() {
            return Err(fail(
                "an empty value; give values separated by commas (V1,V2,…), linspace(a,b,n) or logspace(a,b,n)".into(),
            ));
        }
        values.push(match v.parse::<f64>() {
            Ok(x) if !def.is_word() => format!("{x:?}"),
            _ if def.is_word() => quoted(v),
            _ => return Err(fail(format!("{path} takes numbers, not '{v}'"))),
        });
    }
    Ok(format!("{param}values = [{}]\n", values.join(", ")))
}

/// Byte range of the lines of the axis table whose `param` is at `param_at`: from the line
/// after its `[[…axis]]` header to the next header that is not one of its own subtables.
fn axis_body_range(text: &str, param_at: usize, header: &str) -> Range<usize> {
    let start = text[..param_at].rfind(header).map_or(0, |h| {
        text[h..].find('\n').map_or(text.len(), |n| h + n + 1)
    });
    let own = header.trim_matches(['[', ']']).to_string() + ".";
    let mut end = text.len();
    let mut at = param_at;
    while let Some(n) = text[at..].find('\n') {
        at += n + 1;
        let line = text[at..].trim_start();
        if line.starts_with('[') && !line.trim_start_matches('[').starts_with(&own) {
            end = at;
            break;
        }
    }
    start..end
}

/// The campaign text with `sweeps` applied in order; `file` names the text in errors.
pub(super) fn apply(
    text: &str,
    file: &str,
    sweeps: &[(String, String)],
) -> Result<String, ConfigError> {
    let mut text = text.to_string();
    for (path, spec) in sweeps {
        let body = axis_body(path, spec)?;
        let loc = Locator { file, text: &text };
        let parsed = super::build::parse(&loc)?;
        let (axes, header) = match parsed.grid.len() {
            0 => (&parsed.axis, "[[axis]]"),
            1 => (&parsed.grid[0].axis, "[[grid.axis]]"),
            n => {
                return Err(sweep_error(
                    path,
                    spec,
                    format!(
                        "the campaign has {n} [[grid]] tables, and a sweep would not know which to change; edit the file"
                    ),
                ));
            }
        };
        let found = axes.iter().find(|a| a.param.get_ref() == path);
        text = match found {
            Some(a) => {
                let r = axis_body_range(&text, a.param.span().start, header);
                format!("{}{body}{}", &text[..r.start], &text[r.end..])
            }
            None => {
                let sep = if text.ends_with('\n') { "" } else { "\n" };
                format!("{text}{sep}\n{header}  # --sweep {path}={spec}\n{body}")
            }
        };
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_become_axis_tables_or_say_how_to_fix_them() {
        assert_eq!(
            axis_body("scaling.lambda_t", "0.5, 1").unwrap(),
            "param = \"scaling.lambda_t\"\nvalues = [0.5, 1.0]\n"
        );
        assert_eq!(
            axis_body("scaling.lambda_t", "linspace(0.1,1,4)").unwrap(),
            "param = \"scaling.lambda_t\"\nlinspace = { start = 0.1, stop = 1.0, num = 4 }\n"
        );
        let e = axis_body("scaling.lambda_t", "linspace(0.1,1)").unwrap_err();
        assert!(e.to_string().contains("linspace(START,STOP,NUM)"), "{e}");
        let e = axis_body("scaling.lambda_tt", "1").unwrap_err();
        assert!(
            e.to_string().contains("did you mean 'scaling.lambda_t'"),
            "{e}"
        );
        let e = axis_body("scaling.lambda_t", "1,,2").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("--sweep scaling.lambda_t=1,,2: an empty value"),
            "{e}"
        );
        let e = axis_body("scaling.lambda_t", "1,fast").unwrap_err();
        assert!(e.to_string().contains("takes numbers, not 'fast'"), "{e}");
    }
}

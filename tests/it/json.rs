//! `--format json`: the committed schemas in `schemas/*.schema.json` are generated from the
//! report types (regenerate with `DFSIM_BLESS=1 cargo test --test it json::`), and what the
//! binary prints validates against them.

use crate::common::*;
use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// The schema of each report, by file name.
fn schemas() -> Vec<(&'static str, Value)> {
    let v = |s: schemars::Schema| serde_json::to_value(s).unwrap();
    vec![
        ("run", v(schemars::schema_for!(dfsim::engine::RunReport))),
        (
            "status",
            v(schemars::schema_for!(dfsim::resume::StatusReport)),
        ),
        (
            "compare",
            v(schemars::schema_for!(
                dfsim::golden::compare::ComparisonReport
            )),
        ),
        ("audit", v(schemars::schema_for!(dfsim::audit::AuditReport))),
        (
            "plan",
            v(schemars::schema_for!(dfsim::campaign::plan::PlanReport)),
        ),
    ]
}

fn schema(name: &str) -> Value {
    schemas().into_iter().find(|(n, _)| *n == name).unwrap().1
}

#[test]
fn committed_schemas_match_the_report_types() {
    for (name, schema) in schemas() {
        let path = format!("schemas/{name}.schema.json");
        let rendered = serde_json::to_string_pretty(&schema).unwrap() + "\n";
        if std::env::var_os("DFSIM_BLESS").is_some() {
            std::fs::write(&path, &rendered).unwrap();
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == rendered,
            "{path} is out of date; regenerate it with `DFSIM_BLESS=1 cargo test --test it json::`"
        );
    }
}

/// Checks `v` against the subset of JSON Schema that schemars emits: type, properties,
/// required, additionalProperties, items, min/maxItems, $ref into $defs, anyOf/oneOf,
/// enum, const, minimum. Returns the first violation, with its JSON pointer.
fn violation(root: &Value, s: &Value, v: &Value, at: &str) -> Option<String> {
    if let Some(r) = s.get("$ref").and_then(Value::as_str) {
        let name = r.trim_start_matches("#/$defs/");
        return violation(root, &root["$defs"][name], v, at);
    }
    for key in ["anyOf", "oneOf"] {
        if let Some(alts) = s.get(key).and_then(Value::as_array) {
            let fits = alts
                .iter()
                .filter(|a| violation(root, a, v, at).is_none())
                .count();
            if fits == 0 || (key == "oneOf" && fits > 1) {
                return Some(format!("{at}: {fits} alternatives of {key} fit {v}"));
            }
        }
    }
    if let Some(t) = s.get("type") {
        let types: Vec<&str> = match t {
            Value::String(t) => vec![t.as_str()],
            Value::Array(ts) => ts.iter().filter_map(Value::as_str).collect(),
            _ => vec![],
        };
        let is = |t: &str| match t {
            "null" => v.is_null(),
            "boolean" => v.is_boolean(),
            "integer" => v.is_u64() || v.is_i64(),
            "number" => v.is_number(),
            "string" => v.is_string(),
            "array" => v.is_array(),
            "object" => v.is_object(),
            _ => false,
        };
        if !types.iter().any(|t| is(t)) {
            return Some(format!("{at}: {v} is not of type {t}"));
        }
    }
    if let Some(e) = s.get("enum").and_then(Value::as_array)
        && !e.contains(v)
    {
        return Some(format!("{at}: {v} is not one of {e:?}"));
    }
    if let Some(c) = s.get("const")
        && c != v
    {
        return Some(format!("{at}: {v} is not {c}"));
    }
    if let (Some(min), Some(x)) = (s.get("minimum").and_then(Value::as_f64), v.as_f64())
        && x < min
    {
        return Some(format!("{at}: {x} < {min}"));
    }
    if let Some(o) = v.as_object() {
        for r in s
            .get("required")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            if !o.contains_key(r.as_str().unwrap()) {
                return Some(format!("{at}: required '{r}' is absent"));
            }
        }
        let props = s.get("properties").and_then(Value::as_object);
        for (k, x) in o {
            let at = format!("{at}/{k}");
            let sub = props
                .and_then(|p| p.get(k))
                .or(s.get("additionalProperties"));
            match sub {
                Some(Value::Bool(false)) => return Some(format!("{at}: not allowed")),
                Some(sub) if sub.is_object() => {
                    if let Some(e) = violation(root, sub, x, &at) {
                        return Some(e);
                    }
                }
                _ if props.is_some() => return Some(format!("{at}: not in the schema")),
                _ => {}
            }
        }
    }
    if let Some(a) = v.as_array() {
        let n = a.len() as u64;
        if s.get("minItems")
            .and_then(Value::as_u64)
            .is_some_and(|m| n < m)
            || s.get("maxItems")
                .and_then(Value::as_u64)
                .is_some_and(|m| n > m)
        {
            return Some(format!("{at}: {n} items"));
        }
        if let Some(items) = s.get("items") {
            for (i, x) in a.iter().enumerate() {
                if let Some(e) = violation(root, items, x, &format!("{at}/{i}")) {
                    return Some(e);
                }
            }
        }
    }
    None
}

/// `args` printed one JSON object on stdout that is valid under schema `name`.
fn valid_output(name: &str, args: &[&str], paths: &[&Path]) -> Value {
    let mut c = Command::new(bin());
    c.args(args);
    for p in paths {
        c.arg(p);
    }
    let out = c.output().unwrap();
    assert!(
        out.status.code().is_some_and(|c| c <= 1),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{args:?} printed no single JSON object ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    });
    let s = schema(name);
    if let Some(e) = violation(&s, &s, &v, "") {
        panic!("{args:?}: {e}\n{v:#}");
    }
    v
}

/// The validator itself catches what it must: a wrong type, an absent field, an extra one.
#[test]
fn the_validator_refuses_wrong_objects() {
    let s = schema("status");
    let good = serde_json::json!({
        "campaign": "c", "campaign_hash": "h", "runs_total": 2, "overrides": [], "sweeps": [],
        "sample": null, "chosen_runs": 2, "rerun": false,
        "shards": [{"shard": "0/1", "done": 1, "failed": 0, "missing": 1}],
        "total": {"done": 1, "failed": 0, "missing": 1}, "per_status": {"ok": 1}
    });
    assert_eq!(violation(&s, &s, &good, ""), None);
    let mut bad = good.clone();
    bad["runs_total"] = "2".into();
    assert!(violation(&s, &s, &bad, "").is_some());
    let mut bad = good.clone();
    bad.as_object_mut().unwrap().remove("total");
    assert!(violation(&s, &s, &bad, "").is_some());
    let mut bad = good;
    bad["shards"][0]["done"] = (-1).into();
    assert!(violation(&s, &s, &bad, "").is_some());
}

/// run, status, compare, audit and plan print one valid object each, with the numbers of
/// the campaign: smoke.toml has 3 × 2 × 3 = 18 runs in one product grid.
#[test]
fn every_json_output_validates_against_its_schema() {
    let tmp = tempfile::tempdir().unwrap();
    let c = campaign(tmp.path(), "c.toml", 5.0, "");
    let out = tmp.path().join("out");
    let run = valid_output(
        "run",
        &[
            "run", "--quiet", "--format", "json", "--sample", "5", "--out",
        ],
        &[&out, &c],
    );
    assert_eq!(
        (
            run["runs"].as_u64(),
            run["done"].as_u64(),
            run["missing"].as_u64()
        ),
        (Some(5), Some(5), Some(0))
    );
    assert_eq!(run["shard"], "0/1");
    let st = valid_output(
        "status",
        &["status", "--format", "json", "--shards", "2"],
        &[&out],
    );
    assert_eq!(st["chosen_runs"], 5);
    assert_eq!(st["sample"], "5");
    assert_eq!(st["total"]["done"], 5);
    assert_eq!(st["shards"].as_array().unwrap().len(), 2);
    let cmp = valid_output("compare", &["compare", "--format", "json"], &[&out, &out]);
    assert_eq!(
        (cmp["passed"].as_bool(), cmp["matched_runs"].as_u64()),
        (Some(true), Some(5))
    );
    let audit = valid_output(
        "audit",
        &["audit", "--format", "json", "--set", "model.kp_x=1"],
        &[&c],
    );
    assert_eq!(audit["runs"], 18);
    assert!(
        !audit["findings"].as_array().unwrap().is_empty(),
        "model.kp_x=1 distorts the model"
    );
    let plan = valid_output("plan", &["plan", "--format", "json"], &[&c]);
    assert_eq!(
        (plan["runs"].as_u64(), plan["samples"].as_u64()),
        (Some(18), Some(1))
    );
    assert_eq!(plan["grids"][0]["points"], 18);
    let values: Vec<u64> = (plan["axes"].as_array().unwrap().iter())
        .map(|a| a["values"].as_u64().unwrap())
        .collect();
    assert_eq!(values, [3, 2, 3]);
}

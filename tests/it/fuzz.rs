//! Campaign mutants: the shipped campaigns, damaged at the TOML and at the value level, are
//! fed to the real binary. Whatever the damage, dfsim must answer in one of two ways:
//!
//! - refuse the file with exit 2 and a `file:line:col` that points into it, or
//! - accept it, and then every `ok` row it writes has finite metrics.
//!
//! Never a panic, an abort (a signal), a hang (the wall-time limit) or any other exit code.
//! The mutants come from a fixed seed, so a failure is reproducible by its number; set
//! `DFSIM_FUZZ_MUTANTS` for more (or fewer) than the default and `DFSIM_FUZZ_SEED` for others.

use crate::common::bin;
use arrow_array::{Array, Float64Array};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Mutants checked by default: several hundred, about a minute on two cores.
const DEFAULT_MUTANTS: usize = 600;
/// Wall time allowed to `plan` and to `run` of one mutant; a process still alive then hangs.
const WALL_LIMIT: Duration = Duration::from_secs(60);
/// Per-run limit given to `run`, so that an accepted long campaign ends in time-limit rows.
const RUN_TIME_LIMIT_S: &str = "5";

/// Values a scalar can be damaged into: types, NaN and ∞, signs, zero, subnormals, huge and
/// tiny magnitudes, integers beyond u32 and u64, and empty or nested containers.
const VALUES: &[&str] = &[
    "nan",
    "+inf",
    "-inf",
    "-1.0",
    "-1",
    "0",
    "0.0",
    "-0.0",
    "5e-324",
    "2.2e-308",
    "1e-300",
    "1e300",
    "1e20",
    "1e6",
    "20.0",
    "3",
    "1e-3",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999",
    "\"text\"",
    "\"\"",
    "true",
    "[]",
    "[nan]",
    "[1e300, -1e300]",
    "{}",
    "{ start = 1, stop = 1, n = 0 }",
    "{ start = 1, stop = 2, n = 4294967297 }",
    "1979-05-27T07:32:00Z",
];

/// One mutation, applied to a campaign's text.
#[derive(Debug, Clone, Copy)]
enum Mutation {
    /// Cut the file at a byte offset.
    Truncate,
    /// Remove one line.
    DeleteLine,
    /// Repeat one line (duplicate keys and tables).
    DuplicateLine,
    /// Add a key that no table has.
    UnknownKey,
    /// Insert bytes that are not UTF-8.
    InvalidUtf8,
    /// Misspell a table header.
    RenameTable,
    /// Replace one `key = value`'s value by one of [`VALUES`].
    Value,
    /// Replace one `key = value`'s value by a value of another key of the same file.
    SwapValue,
    /// Multiply one numeric value by a factor between 10⁻⁶ and 10³, or negate it: plausible
    /// values that shorten records, thin grids or push a ratio past a limit.
    Scale,
}

/// Factors of [`Mutation::Scale`].
const FACTORS: &[f64] = &[1e-6, 1e-3, 0.1, 0.2, 0.5, 2.0, 10.0, 1e3, -1.0];

const MUTATIONS: &[Mutation] = &[
    Mutation::Truncate,
    Mutation::DeleteLine,
    Mutation::DuplicateLine,
    Mutation::UnknownKey,
    Mutation::InvalidUtf8,
    Mutation::RenameTable,
    Mutation::Value,
    Mutation::Value,
    Mutation::Value,
    Mutation::Value,
    Mutation::SwapValue,
    Mutation::Scale,
    Mutation::Scale,
    Mutation::Scale,
];

/// Line indices of `key = value` lines (not headers, comments or blank lines).
fn assignments(lines: &[&str]) -> Vec<usize> {
    lines
        .iter()
        .enumerate()
        .filter(|(_, l)| {
            let t = l.trim_start();
            !t.starts_with('#') && !t.starts_with('[') && t.contains('=')
        })
        .map(|(i, _)| i)
        .collect()
}

/// The value text of an assignment line, without a trailing comment.
fn value_of(line: &str) -> &str {
    let v = line.split_once('=').map_or("", |(_, v)| v);
    v.split(" #").next().unwrap_or(v).trim()
}

/// Applies `m` to `text`; returns the mutant's bytes and a description for messages.
fn mutate(text: &str, m: Mutation, rng: &mut ChaCha8Rng) -> (Vec<u8>, String) {
    let lines: Vec<&str> = text.lines().collect();
    let pick = |rng: &mut ChaCha8Rng, n: usize| rng.random_range(0..n.max(1));
    let joined = |ls: Vec<String>| ls.join("\n").into_bytes();
    let owned = || lines.iter().map(|l| l.to_string()).collect::<Vec<_>>();
    match m {
        Mutation::Truncate => {
            let at = pick(rng, text.len());
            let at = (0..=at).rev().find(|&i| text.is_char_boundary(i)).unwrap();
            (
                text.as_bytes()[..at].to_vec(),
                format!("truncated at byte {at}"),
            )
        }
        Mutation::DeleteLine => {
            let i = pick(rng, lines.len());
            let mut ls = owned();
            let gone = ls.remove(i);
            (joined(ls), format!("deleted line {}: {gone}", i + 1))
        }
        Mutation::DuplicateLine => {
            let i = pick(rng, lines.len());
            let mut ls = owned();
            ls.insert(i, lines[i].to_string());
            (
                joined(ls),
                format!("duplicated line {}: {}", i + 1, lines[i]),
            )
        }
        Mutation::UnknownKey => {
            let i = pick(rng, lines.len() + 1);
            let mut ls = owned();
            ls.insert(i, "bogus_key = 1.0".into());
            (
                joined(ls),
                format!("unknown key inserted at line {}", i + 1),
            )
        }
        Mutation::InvalidUtf8 => {
            let at = pick(rng, text.len());
            let at = (0..=at).rev().find(|&i| text.is_char_boundary(i)).unwrap();
            let mut bytes = text.as_bytes().to_vec();
            bytes.splice(at..at, [0xff, 0xfe, 0x80]);
            (bytes, format!("invalid UTF-8 inserted at byte {at}"))
        }
        Mutation::RenameTable => {
            let headers: Vec<usize> = (0..lines.len())
                .filter(|&i| lines[i].trim_start().starts_with('['))
                .collect();
            let i = headers[pick(rng, headers.len())];
            let mut ls = owned();
            ls[i] = lines[i].replacen('[', "[x", 1);
            let what = format!("renamed table at line {}: {}", i + 1, ls[i]);
            (joined(ls), what)
        }
        Mutation::Scale => {
            let numeric: Vec<(usize, f64)> = assignments(&lines)
                .into_iter()
                .filter_map(|i| value_of(lines[i]).parse::<f64>().ok().map(|v| (i, v)))
                .collect();
            let (i, v) = numeric[pick(rng, numeric.len())];
            let factor = FACTORS[pick(rng, FACTORS.len())];
            let key = lines[i].split_once('=').unwrap().0;
            let mut ls = owned();
            ls[i] = format!("{key}= {:?}", v * factor);
            let what = format!("line {}: {} (× {factor})", i + 1, ls[i]);
            (joined(ls), what)
        }
        Mutation::Value | Mutation::SwapValue => {
            let a = assignments(&lines);
            let i = a[pick(rng, a.len())];
            let value = match m {
                Mutation::Value => VALUES[pick(rng, VALUES.len())].to_string(),
                _ => value_of(lines[a[pick(rng, a.len())]]).to_string(),
            };
            let key = lines[i].split_once('=').unwrap().0;
            let mut ls = owned();
            ls[i] = format!("{key}= {value}");
            let what = format!("line {}: {}", i + 1, ls[i]);
            (joined(ls), what)
        }
    }
}

/// Runs `cmd` to completion, or kills it at [`WALL_LIMIT`] and returns `None`.
fn run_limited(cmd: &mut Command) -> Option<Output> {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the dfsim binary starts");
    let t0 = Instant::now();
    loop {
        if child.try_wait().expect("wait for dfsim").is_some() {
            return Some(child.wait_with_output().expect("collect dfsim's output"));
        }
        if t0.elapsed() > WALL_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Every Float64 column of every `ok` row of the metrics dataset in `dataset` is finite;
/// otherwise the first offending (run_id, column).
fn non_finite_ok(dataset: &Path) -> Option<String> {
    if !dataset.exists() {
        return None;
    }
    let b = crate::common::read_sorted(dataset);
    let status = b
        .column_by_name("status")
        .and_then(|c| arrow_cast_string(c.as_ref()))
        .expect("a status column");
    for (f, col) in b.schema().fields().iter().zip(b.columns()) {
        let Some(x) = col.as_any().downcast_ref::<Float64Array>() else {
            continue;
        };
        for (row, s) in status.iter().enumerate() {
            if s == "ok" && x.is_valid(row) && !x.value(row).is_finite() {
                return Some(format!("row {row}: {} = {}", f.name(), x.value(row)));
            }
        }
    }
    None
}

/// The values of a Utf8 or dictionary-of-Utf8 column, whatever the key type.
fn arrow_cast_string(c: &dyn Array) -> Option<Vec<String>> {
    use arrow_array::cast::AsArray;
    let text = |a: &dyn Array, i: usize| a.as_string_opt::<i32>().map(|s| s.value(i).to_string());
    match c.as_any_dictionary_opt() {
        Some(d) => d
            .normalized_keys()
            .into_iter()
            .map(|k| text(d.values().as_ref(), k))
            .collect(),
        None => (0..c.len()).map(|i| text(c, i)).collect(),
    }
}

/// Why `out` is not an acceptable answer to the mutant in `file`, if it is not.
fn judge(file: &Path, out: Option<&Output>, accept: &[i32]) -> Option<String> {
    let Some(out) = out else {
        return Some(format!("hang: still running after {WALL_LIMIT:?}"));
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    if stderr.contains("panicked") {
        return Some(format!("panic: {stderr}"));
    }
    match out.status.code() {
        None => Some(format!("killed by a signal (abort?): {}", out.status)),
        Some(2) if !located(&stderr, file) => {
            Some(format!("exit 2 without file:line:col: {stderr}"))
        }
        Some(2) => None,
        Some(c) if accept.contains(&c) => None,
        Some(c) => Some(format!("exit {c}: {stderr}")),
    }
}

/// `stderr` names `file` followed by `:line:col`.
fn located(stderr: &str, file: &Path) -> bool {
    let name = file.file_name().unwrap().to_string_lossy();
    stderr.match_indices(name.as_ref()).any(|(at, _)| {
        let rest = &stderr[at + name.len()..];
        let mut parts = rest.splitn(3, ':');
        parts.next() == Some("")
            && [parts.next(), parts.next()]
                .iter()
                .all(|p| p.is_some_and(|p| p.chars().next().is_some_and(|c| c.is_ascii_digit())))
    })
}

/// Checks one mutant: `plan`, then (when accepted) a two-run sample of `run`.
fn check(file: &Path, out_dir: &Path) -> Option<String> {
    let plan = run_limited(Command::new(bin()).arg("plan").arg(file));
    if let Some(why) = judge(file, plan.as_ref(), &[0]) {
        return Some(format!("plan: {why}"));
    }
    if plan.is_some_and(|p| p.status.code() == Some(2)) {
        return None;
    }
    let run = run_limited(
        Command::new(bin())
            .args(["run", "--quiet", "--sample", "2", "--run-time-limit"])
            .arg(RUN_TIME_LIMIT_S)
            .arg(file)
            .arg("--out")
            .arg(out_dir),
    );
    // Exit 1: some runs failed, each a row with its status, which is an honest answer.
    if let Some(why) = judge(file, run.as_ref(), &[0, 1]) {
        return Some(format!("run: {why}"));
    }
    non_finite_ok(&out_dir.join("metrics")).map(|r| format!("run: non-finite metric on ok {r}"))
}

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The shipped campaigns, by name and text.
fn shipped() -> Vec<(String, String)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir("campaigns")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| {
            let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
            (stem, std::fs::read_to_string(p).unwrap())
        })
        .collect()
}

#[test]
fn no_mutant_of_a_shipped_campaign_panics_hangs_or_writes_a_non_finite_ok_row() {
    let n = env_number("DFSIM_FUZZ_MUTANTS", DEFAULT_MUTANTS as u64) as usize;
    let seed = env_number("DFSIM_FUZZ_SEED", 19);
    let bases = shipped();
    assert!(bases.len() >= 6, "the shipped campaigns are found");
    let dir = tempfile::tempdir().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mutants: Vec<(PathBuf, String)> = (0..n)
        .map(|k| {
            let (name, text) = &bases[k % bases.len()];
            let m = MUTATIONS[rng.random_range(0..MUTATIONS.len())];
            let (bytes, what) = mutate(text, m, &mut rng);
            let file = dir.path().join(format!("mutant-{k:04}-{name}.toml"));
            std::fs::write(&file, bytes).unwrap();
            (file, format!("{name}.toml, {m:?}, {what}"))
        })
        .collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::new());
    let (accepted, refused) = (
        std::sync::atomic::AtomicUsize::new(0),
        std::sync::atomic::AtomicUsize::new(0),
    );
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some((file, what)) = mutants.get(k) else {
                        break;
                    };
                    let out = dir.path().join(format!("out-{k:04}"));
                    match check(file, &out) {
                        Some(why) => failures
                            .lock()
                            .unwrap()
                            .push(format!("mutant {k} ({what}): {why}")),
                        None if out.exists() => {
                            accepted.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        }
                        None => {
                            refused.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        }
                    }
                    let _ = std::fs::remove_dir_all(&out);
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    let (accepted, refused) = (accepted.into_inner(), refused.into_inner());
    eprintln!("fuzz: {n} mutants, {accepted} accepted and run, {refused} refused");
    assert!(
        failures.is_empty(),
        "{} of {n} mutants got a wrong answer:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // Both answers are exercised: a mutator that only broke files (or never) would be blind.
    assert!(
        accepted > n / 20 && refused > n / 4,
        "accepted {accepted}, refused {refused}"
    );
}

/// The checker itself finds a non-finite metric on an `ok` row, and only there: without
/// this, a reader that skipped every row would pass the fuzz test blind.
#[test]
fn the_non_finite_check_flags_ok_rows_only() {
    use arrow_array::{ArrayRef, RecordBatch, StringArray};
    use std::sync::Arc;
    let write = |status: [&str; 2], x: [f64; 2]| {
        let dir = tempfile::tempdir().unwrap();
        let batch = RecordBatch::try_from_iter([
            (
                "run_id",
                Arc::new(arrow_array::UInt64Array::from(vec![0, 1])) as ArrayRef,
            ),
            (
                "status",
                Arc::new(StringArray::from(status.to_vec())) as ArrayRef,
            ),
            (
                "nrmse_x",
                Arc::new(Float64Array::from(x.to_vec())) as ArrayRef,
            ),
        ])
        .unwrap();
        let file = std::fs::File::create(dir.path().join("part-00000.parquet")).unwrap();
        let mut w = parquet::arrow::ArrowWriter::try_new(file, batch.schema(), None).unwrap();
        w.write(&batch).unwrap();
        w.close().unwrap();
        non_finite_ok(dir.path())
    };
    assert_eq!(write(["ok", "ok"], [1e-12, 2e-12]), None);
    assert_eq!(write(["ok", "non_finite"], [1e-12, f64::NAN]), None);
    assert_eq!(
        write(["ok", "ok"], [1e-12, f64::INFINITY]).as_deref(),
        Some("row 1: nrmse_x = inf")
    );
}

#[test]
fn located_needs_the_file_then_line_and_column() {
    let f = Path::new("/tmp/x/mutant-0001-paper.toml");
    assert!(located(
        "dfsim: error: /tmp/x/mutant-0001-paper.toml:12:5: bad",
        f
    ));
    assert!(!located(
        "dfsim: error: /tmp/x/mutant-0001-paper.toml: bad",
        f
    ));
    assert!(!located("dfsim: error: mutant-0001-paper.toml:12: bad", f));
    assert!(!located("dfsim: error: paper.toml:12:5: bad", f));
}

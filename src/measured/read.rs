//! Reading one measured run (CSV or Parquet) into model units, with every check that
//! names the file, row and column of what is wrong.

use super::{Dim, MeasuredError, MeasuredSpec, QUANTITIES, TIME, dim_of, thrust_index};
use std::path::{Path, PathBuf};

/// One measured run of the model side, in SI model units.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredRun {
    /// The file it was read from.
    pub file: PathBuf,
    /// Model time since the run's start (s), strictly increasing.
    pub t_s: Vec<f64>,
    /// (x m, y m, φ rad, x1 m, x2 m), each where the file has it.
    pub coords: [Option<Vec<f64>>; 5],
    /// Thrust of thruster j (N) at index j − 1, where the file has it.
    pub thrust_n: Vec<Option<Vec<f64>>>,
}

/// Named columns of numbers, as read from a file.
struct Table {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

/// Reads and checks `file` under `spec`: the time column strictly increasing and finite,
/// every used value finite, units known. CSV unless the name ends in `.parquet`.
pub fn read_run(file: &Path, spec: &MeasuredSpec) -> Result<MeasuredRun, MeasuredError> {
    let is_parquet = file.extension().is_some_and(|e| e == "parquet");
    let table = if is_parquet {
        read_parquet(file)?
    } else {
        let text = std::fs::read_to_string(file).map_err(|source| MeasuredError::Io {
            file: file.to_path_buf(),
            source,
        })?;
        parse_csv(file, &text)?
    };
    check_unit_suffixes(file, &table, spec)?;
    let pick = |key: &str, required: bool| -> Result<Option<Vec<f64>>, MeasuredError> {
        let (name, factor) = spec.column_of(key);
        let Some(i) = table.names.iter().position(|n| *n == name) else {
            if required {
                return Err(MeasuredError::MissingColumn {
                    file: file.to_path_buf(),
                    key: key.to_string(),
                    column: name,
                    found: table.names.join(", "),
                });
            }
            return Ok(None);
        };
        let col = &table.columns[i];
        if let Some(row) = col.iter().position(|v| !v.is_finite()) {
            return Err(MeasuredError::NotFinite {
                file: file.to_path_buf(),
                row: row + 1,
                column: name,
                value: col[row],
            });
        }
        Ok(Some(col.iter().map(|v| v * factor).collect()))
    };
    let t_raw = pick(TIME, true)?.expect("required");
    let (time_name, time_factor) = spec.column_of(TIME);
    if t_raw.len() < 2 {
        return Err(MeasuredError::Malformed {
            file: file.to_path_buf(),
            row: t_raw.len(),
            column: time_name,
            message: "a run needs at least two samples; give the whole recording".into(),
        });
    }
    for (row, w) in t_raw.windows(2).enumerate() {
        if w[1] <= w[0] {
            return Err(MeasuredError::NotMonotone {
                file: file.to_path_buf(),
                row: row + 2,
                column: time_name,
                previous: w[0] / time_factor,
                value: w[1] / time_factor,
            });
        }
    }
    let start_s = spec.start.unwrap_or(0.0) * time_factor;
    let t_s = t_raw.iter().map(|t| t - start_s).collect();
    let mut coords: [Option<Vec<f64>>; 5] = Default::default();
    for (c, (key, _)) in coords.iter_mut().zip(QUANTITIES) {
        *c = pick(key, spec.columns.contains_key(key))?;
    }
    if coords.iter().all(Option::is_none) {
        return Err(MeasuredError::NoCoordinates {
            file: file.to_path_buf(),
        });
    }
    let mut thrust_keys: Vec<usize> = (table.names.iter())
        .filter_map(|n| thrust_index(n))
        .chain(spec.columns.keys().filter_map(|k| thrust_index(k)))
        .collect();
    thrust_keys.sort_unstable();
    thrust_keys.dedup();
    let n_thr = thrust_keys.last().copied().unwrap_or(0);
    let mut thrust_n = vec![None; n_thr];
    for j in thrust_keys {
        let key = format!("thrust_{j}_n");
        thrust_n[j - 1] = pick(&key, spec.columns.contains_key(&key))?;
    }
    Ok(MeasuredRun {
        file: file.to_path_buf(),
        t_s,
        coords,
        thrust_n,
    })
}

/// Refuses an unmapped column whose name gives a quantity in a non-SI unit (`x_mm`),
/// which would otherwise be silently ignored.
fn check_unit_suffixes(file: &Path, t: &Table, spec: &MeasuredSpec) -> Result<(), MeasuredError> {
    let mapped: Vec<String> = spec.columns.keys().map(|k| spec.column_of(k).0).collect();
    for name in &t.names {
        if mapped.contains(name) || dim_of(name).is_some() {
            continue;
        }
        let Some((stem, unit)) = name.rsplit_once('_') else {
            continue;
        };
        let key = [TIME]
            .into_iter()
            .chain(QUANTITIES.map(|q| q.0))
            .find(|k| k.rsplit_once('_').is_some_and(|(s, _)| s == stem));
        if let Some(key) = key {
            let dim = dim_of(key).unwrap_or(Dim::Length);
            if dim.factor(unit).is_some() && !spec.columns.contains_key(key) {
                return Err(MeasuredError::WrongUnit {
                    file: file.to_path_buf(),
                    column: name.clone(),
                    key: key.to_string(),
                    unit: unit.to_string(),
                });
            }
        }
    }
    Ok(())
}

/// A CSV with one header line; `#` lines are comments, cells are numbers (`nan` and
/// empty cells become NaN, refused later where the column is used).
fn parse_csv(file: &Path, text: &str) -> Result<Table, MeasuredError> {
    let mut lines = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'));
    let malformed = |row, column: &str, message: String| MeasuredError::Malformed {
        file: file.to_path_buf(),
        row,
        column: column.to_string(),
        message,
    };
    let header = lines
        .next()
        .ok_or_else(|| malformed(0, "-", "the file is empty; give a header line".into()))?;
    let names: Vec<String> = header
        .split(',')
        .map(|s| s.trim().trim_matches('"').to_string())
        .collect();
    let mut columns = vec![Vec::new(); names.len()];
    for (r, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != names.len() {
            return Err(malformed(
                r + 1,
                "-",
                format!(
                    "{} cells, but the header names {} columns",
                    cells.len(),
                    names.len()
                ),
            ));
        }
        for ((cell, col), name) in cells.iter().zip(&mut columns).zip(&names) {
            let cell = cell.trim();
            let v = if cell.is_empty() {
                f64::NAN
            } else {
                cell.parse::<f64>()
                    .map_err(|_| malformed(r + 1, name, format!("'{cell}' is not a number")))?
            };
            col.push(v);
        }
    }
    Ok(Table { names, columns })
}

/// Every numeric column of a Parquet file as f64 (nulls become NaN).
fn read_parquet(file: &Path) -> Result<Table, MeasuredError> {
    use arrow_array::Array;
    use arrow_array::cast::AsArray;
    use arrow_array::types::{Float32Type, Float64Type, Int32Type, Int64Type};
    use arrow_schema::DataType;
    let bad = |message: String| MeasuredError::Malformed {
        file: file.to_path_buf(),
        row: 0,
        column: "-".into(),
        message,
    };
    let f = std::fs::File::open(file).map_err(|source| MeasuredError::Io {
        file: file.to_path_buf(),
        source,
    })?;
    let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f)
        .and_then(|b| b.build())
        .map_err(|e| bad(format!("not a readable Parquet file: {e}")))?;
    let schema = arrow_array::RecordBatchReader::schema(&reader);
    let names: Vec<String> = schema.fields().iter().map(|f| f.name().clone()).collect();
    let mut columns = vec![Vec::new(); names.len()];
    for batch in reader {
        let batch = batch.map_err(|e| bad(format!("not a readable Parquet file: {e}")))?;
        for (c, out) in columns.iter_mut().enumerate() {
            let a = batch.column(c);
            let get = |i: usize, v: f64| if a.is_null(i) { f64::NAN } else { v };
            match a.data_type() {
                DataType::Float64 => {
                    let p = a.as_primitive::<Float64Type>();
                    out.extend((0..p.len()).map(|i| get(i, p.value(i))));
                }
                DataType::Float32 => {
                    let p = a.as_primitive::<Float32Type>();
                    out.extend((0..p.len()).map(|i| get(i, f64::from(p.value(i)))));
                }
                DataType::Int64 => {
                    let p = a.as_primitive::<Int64Type>();
                    out.extend((0..p.len()).map(|i| get(i, p.value(i) as f64)));
                }
                DataType::Int32 => {
                    let p = a.as_primitive::<Int32Type>();
                    out.extend((0..p.len()).map(|i| get(i, f64::from(p.value(i)))));
                }
                // Not a number: kept as NaN, refused only if a quantity reads it.
                _ => out.extend(std::iter::repeat_n(f64::NAN, a.len())),
            }
        }
    }
    Ok(Table { names, columns })
}

//! The probe journal, `DIR/probes.jsonl`: one line per finished probe, written and
//! fsync'd (a batch of lines per sync) before the probe counts as done, so that a solve killed at any moment resumes
//! where it stopped and computes no probe twice.
//!
//! The first line names the solve (campaign hash and budget columns); a journal of
//! another solve is refused. A probe is keyed by its design (a run of the campaign) and
//! the values it moved, bit for bit; values are stored as their IEEE-754 bits, so a probe
//! read back is the probe computed. A torn last line (a kill during its write) is cut
//! off and its probe computed again.

use super::BudgetError;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, RwLock};

/// The journal's file name in the output folder.
pub const FILE: &str = "probes.jsonl";

/// The first line: what the probes belong to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// `dfsim-tolerance-probes/1`.
    pub format: String,
    /// The campaign's hash (text and `--set` overrides).
    pub campaign_hash: String,
    /// The metric columns each probe keeps, in order.
    pub columns: Vec<String>,
}

/// A probe: the campaign run it starts from and the values it sets, as `(path, bits)`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Key {
    /// The run of the campaign whose parameters are the nominal.
    pub design: u64,
    /// The parameters moved, with the bits of their values.
    pub set: Vec<(String, u64)>,
}

impl Key {
    /// The probe of `design` with `set` as `(path, value)`.
    pub fn new(design: u64, set: &[(&str, f64)]) -> Self {
        Key {
            design,
            set: set
                .iter()
                .map(|&(p, v)| (p.to_string(), v.to_bits()))
                .collect(),
        }
    }
}

/// What a probe gave: its run's status and the budget columns' values.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The run's status (`ok`, `diverged`, `invalid`, ...).
    pub status: String,
    /// The budget columns, in the header's order.
    pub metrics: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
struct Line {
    #[serde(flatten)]
    key: Key,
    status: String,
    metrics: Vec<u64>,
}

/// The journal, open for appending; shared by the workers.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: Mutex<File>,
    done: RwLock<HashMap<Key, Outcome>>,
}

impl Journal {
    /// Opens (or starts) the journal in `dir` for the solve `header` describes, reading
    /// back every finished probe.
    pub fn open(dir: &Path, header: &Header) -> Result<Self, BudgetError> {
        let path = dir.join(FILE);
        let err = |action, source| BudgetError::Journal {
            action,
            path: path.clone(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(|e| err("create the folder of", e))?;
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(err("read", e)),
        };
        // Only lines ended by '\n' were written whole.
        let whole = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let text = std::str::from_utf8(&bytes[..whole]).map_err(|e| err("read", bad(e)))?;
        let mut lines = text.lines();
        let mut done = HashMap::new();
        if let Some(first) = lines.next() {
            let found: Header = serde_json::from_str(first).map_err(|e| err("read", bad(e)))?;
            if &found != header {
                return Err(BudgetError::JournalMismatch { path });
            }
            for line in lines {
                let l: Line = serde_json::from_str(line).map_err(|e| err("read", bad(e)))?;
                let metrics = l.metrics.into_iter().map(f64::from_bits).collect();
                let outcome = Outcome {
                    status: l.status,
                    metrics,
                };
                done.insert(l.key, outcome);
            }
        }
        let mut file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| err("open", e))?;
        // Cut a torn last line, so the next record starts a line of its own.
        file.set_len(whole as u64).map_err(|e| err("truncate", e))?;
        use std::io::Seek;
        file.seek(std::io::SeekFrom::End(0))
            .map_err(|e| err("seek", e))?;
        if whole == 0 {
            let line = serde_json::to_string(header).expect("a header serialises");
            append(&mut file, &line).map_err(|e| err("write", e))?;
        }
        Ok(Journal {
            path,
            file: Mutex::new(file),
            done: RwLock::new(done),
        })
    }

    /// The outcome of `key`, if it is finished.
    pub fn get(&self, key: &Key) -> Option<Outcome> {
        self.done
            .read()
            .expect("no writer panics")
            .get(key)
            .cloned()
    }

    /// Finished probes.
    pub fn len(&self) -> usize {
        self.done.read().expect("no writer panics").len()
    }

    /// True before the first probe.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Records finished probes: their lines are on disk (one write, one sync) when this
    /// returns.
    pub fn record(&self, probes: &[(Key, Outcome)]) -> Result<(), BudgetError> {
        if probes.is_empty() {
            return Ok(());
        }
        let mut text = String::new();
        for (key, outcome) in probes {
            let line = Line {
                key: key.clone(),
                status: outcome.status.clone(),
                metrics: outcome.metrics.iter().map(|m| m.to_bits()).collect(),
            };
            if !text.is_empty() {
                text.push('\n');
            }
            text += &serde_json::to_string(&line).expect("a probe serialises");
        }
        let mut file = self.file.lock().expect("no writer panics");
        append(&mut file, &text).map_err(|source| BudgetError::Journal {
            action: "write",
            path: self.path.clone(),
            source,
        })?;
        drop(file);
        let mut done = self.done.write().expect("no writer panics");
        for (key, outcome) in probes {
            done.insert(key.clone(), outcome.clone());
        }
        Ok(())
    }
}

/// Writes `line` and its newline in one call, then syncs the data.
fn append(file: &mut File, line: &str) -> std::io::Result<()> {
    file.write_all(format!("{line}\n").as_bytes())?;
    file.sync_data()
}

fn bad(e: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidData,
        format!("{e}; delete the file to start the solve over"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> Header {
        Header {
            format: "dfsim-tolerance-probes/1".into(),
            campaign_hash: "abc".into(),
            columns: vec!["nrmse_x".into()],
        }
    }

    #[test]
    fn probes_come_back_bit_for_bit_and_a_torn_line_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let key = Key::new(1, &[("testbed.pendulum_mass_kg", 0.1 + 0.2)]);
        let outcome = Outcome {
            status: "ok".into(),
            metrics: vec![f64::NAN, 1.0 / 3.0],
        };
        let j = Journal::open(dir.path(), &header()).unwrap();
        j.record(&[(key.clone(), outcome.clone())]).unwrap();
        drop(j);
        let path = dir.path().join(FILE);
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(b"{\"design\":2,\"set\":[[\"te").unwrap();
        drop(f);
        let j = Journal::open(dir.path(), &header()).unwrap();
        assert_eq!(j.len(), 1);
        let back = j.get(&key).unwrap();
        assert_eq!(back.metrics[1].to_bits(), (1.0f64 / 3.0).to_bits());
        assert!(back.metrics[0].is_nan());
        j.record(&[(Key::new(2, &[]), outcome.clone())]).unwrap();
        drop(j);
        assert_eq!(Journal::open(dir.path(), &header()).unwrap().len(), 2);
        let other = Header {
            campaign_hash: "def".into(),
            ..header()
        };
        assert!(matches!(
            Journal::open(dir.path(), &other),
            Err(BudgetError::JournalMismatch { .. })
        ));
    }
}

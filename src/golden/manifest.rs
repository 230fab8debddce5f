//! `golden.json`: where a golden dataset came from and how it is to be judged.
//!
//! It sits beside the dataset folder (`golden/NAME/golden.json` next to
//! `golden/NAME/metrics/`), never inside it, so the dataset stays readable by every
//! Parquet reader.

use serde::{Deserialize, Serialize};
use std::path::Path;

use super::GoldenError;

/// File name of the manifest inside a golden folder.
pub const MANIFEST: &str = "golden.json";

/// Version of the manifest layout; bumped when a field changes meaning.
pub const FORMAT: u32 = 1;

/// The provenance of a golden dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoldenManifest {
    /// [`FORMAT`] at recording time.
    pub format: u32,
    /// Campaign name.
    pub campaign: String,
    /// The campaign file as it was named when recording.
    pub campaign_file: String,
    /// SHA-256 of the campaign text: a different hash means the campaign changed.
    pub campaign_hash: String,
    /// Campaign seed.
    pub campaign_seed: u64,
    /// Runs in the full campaign.
    pub campaign_runs: u64,
    /// The dfsim version that recorded the data.
    pub dfsim_version: String,
    /// The `--sample` size as given (`6`, `1%`).
    pub sample: String,
    /// The sampled run_ids, sorted.
    pub run_ids: Vec<u64>,
    /// The campaign's `[compare]` rules, read back by `dfsim compare` after command-line
    /// and file rules.
    pub tolerances: Vec<String>,
    /// The built-in rules at recording time, for the record only: `compare` applies its
    /// own version's defaults.
    pub default_tolerances: Vec<String>,
}

impl GoldenManifest {
    /// Reads `dir/golden.json`; `Ok(None)` when the folder has none (a plain run folder
    /// used as the reference).
    pub fn read(dir: &Path) -> Result<Option<Self>, GoldenError> {
        let path = dir.join(MANIFEST);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(GoldenError::Io { path, source }),
        };
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|source| GoldenError::Manifest { path, source })
    }

    /// Writes `dir/golden.json`, pretty-printed with a final newline for clean diffs.
    pub fn write(&self, dir: &Path) -> Result<(), GoldenError> {
        let path = dir.join(MANIFEST);
        let text = serde_json::to_string_pretty(self).expect("the manifest serialises") + "\n";
        std::fs::write(&path, text).map_err(|source| GoldenError::Io { path, source })
    }
}

//! Recording golden data: a stratified sample of a campaign run into `DIR/metrics`, with
//! `DIR/golden.json` beside it ([`crate::golden`] reads and compares it).

use super::batch::{BatchOptions, Summary, run_campaign};
use super::{EngineError, pool, provenance};
use crate::campaign::Campaign;
use crate::campaign::sample::{SampleSize, sample};
use crate::dataset::{ParquetSink, PartPolicy};
use crate::golden::manifest::{FORMAT, MANIFEST};
use crate::golden::{GoldenManifest, Rule, tolerance};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// What `dfsim golden` records.
#[derive(Debug, Clone)]
pub struct GoldenRequest<'a> {
    /// The campaign file as given, for the manifest.
    pub campaign_file: &'a str,
    /// The campaign's `[compare]` rules, kept in the manifest.
    pub rules: &'a [Rule],
    /// How many runs.
    pub sample: SampleSize,
    /// The new golden folder.
    pub out: &'a Path,
    /// Worker threads (0: all cores; the data do not depend on it).
    pub threads: usize,
}

/// What a recording did: its runs and the manifest written beside them.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// The sampled runs.
    pub summary: Summary,
    /// `golden.json` as written.
    pub manifest: GoldenManifest,
}

/// Runs the sample of `campaign` into `request.out` and writes its manifest. The folder
/// must not hold golden data yet.
pub fn record(campaign: &Campaign, request: &GoldenRequest) -> Result<Recorded, EngineError> {
    let out = request.out;
    if out.join(MANIFEST).exists()
        || crate::output::list_parts(&out.join("metrics")).is_ok_and(|p| !p.is_empty())
    {
        return Err(EngineError::GoldenExists {
            dir: out.to_path_buf(),
        });
    }
    let ids = sample(campaign, request.sample.count(campaign.len()));
    let pool = pool(request.threads)?;
    // No start time in the footer: the same code records the same bytes.
    let mut kv = provenance(campaign);
    kv.push(("sample".into(), request.sample.to_string()));
    let mut sink = ParquetSink::create(out, 0, 0, campaign, kv, false, PartPolicy::default());
    let summary = pool.install(|| {
        run_campaign(
            campaign,
            &ids,
            &BatchOptions::default(),
            &mut sink,
            &mut |_| {},
            &AtomicBool::new(false),
        )
    })?;
    sink.finish().map_err(EngineError::FinishGolden)?;
    // The staging folders are empty now; remove_dir leaves them if they are not.
    if let Ok(staging) = crate::output::staging_dir(&out.join("metrics")) {
        let _ = std::fs::remove_dir(&staging);
        staging.parent().map(std::fs::remove_dir);
    }
    let manifest = GoldenManifest {
        format: FORMAT,
        campaign: campaign.name.clone(),
        campaign_file: request.campaign_file.to_string(),
        campaign_hash: campaign.source_hash.clone(),
        campaign_seed: campaign.seed,
        campaign_runs: campaign.len(),
        dfsim_version: env!("CARGO_PKG_VERSION").into(),
        sample: request.sample.to_string(),
        run_ids: ids,
        tolerances: request.rules.iter().map(ToString::to_string).collect(),
        default_tolerances: tolerance::default_rules()
            .iter()
            .map(ToString::to_string)
            .collect(),
    };
    manifest.write(out)?;
    Ok(Recorded { summary, manifest })
}

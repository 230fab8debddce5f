//! The two datasets a campaign writes, `metrics/` and `trajectories/`: what their columns
//! mean and how a finished run becomes rows.
//!
//! [`crate::output`] knows how to write a table; this module knows which table. Every
//! column is declared once, in [`metrics`] or [`trajectories`], with its kind, unit, doc,
//! default tolerance class and reader; the Parquet schema, the rows, the committed
//! `schemas/metrics.*` / `schemas/trajectories.*` (a test fails when they drift), the
//! golden default tolerances and the report's distributions all come from that list.

pub mod columns;
pub mod metrics;
pub mod trajectories;

use crate::campaign::Campaign;
use crate::output::{Cell, OutputError, PartOptions, PartWriter, TableLayout};
use crate::record::{RunRecord, Sink};
pub use columns::Expanded;
use columns::Shape;
pub use columns::{STATES, ToleranceClass};
pub use metrics::{METRICS, MetricValue, MetricsSource};
use std::path::Path;
pub use trajectories::{TRAJECTORIES, TrajectorySource, TrajectoryValue};

/// Columns that describe effort rather than results: they differ between machines and
/// thread counts, and are excluded from bit-for-bit comparisons. They are the columns
/// [`METRICS`] declares [`ToleranceClass::Timing`] (a test keeps the two equal).
pub const TIMING_COLUMNS: &[&str] = &["wall_time_s"];

/// The metrics layout of `campaign`: fixed columns, then one `axis_*` column per grid axis,
/// then the metrics and statistics.
pub fn metrics_layout(campaign: &Campaign) -> TableLayout {
    metrics_columns(campaign).layout
}

/// The metrics registry expanded for `campaign`: its layout and each column's reader.
fn metrics_columns(campaign: &Campaign) -> Expanded<MetricValue> {
    let axes: Vec<(&str, bool)> = campaign
        .axes()
        .iter()
        .map(|a| (a.param.as_str(), a.is_word()))
        .collect();
    metrics_columns_for(
        &axes,
        campaign.noise.as_ref().map(|n| n.bands_hz.as_slice()),
        campaign.base().testbed.is_some(),
    )
}

/// The placeholder that stands for a grid axis's parameter path in the documented layout.
pub const AXIS_PLACEHOLDER: &str = "<param>";

/// The metrics layout for grid axes `(parameter path, takes words)` in axis order, and the
/// noise bands when the campaign declares noise. The committed `schemas/metrics.json` is
/// this layout for one numeric axis named [`AXIS_PLACEHOLDER`] and one noise band.
/// With `testbed`, the design columns of the physical testbed come too.
pub fn metrics_layout_for(
    axes: &[(&str, bool)],
    noise_bands: Option<&[[f64; 2]]>,
    testbed: bool,
) -> TableLayout {
    metrics_columns_for(axes, noise_bands, testbed).layout
}

/// The metrics registry expanded as for [`metrics_layout_for`]: the layout, and each
/// column's reader and default tolerance class.
pub fn metrics_columns_for(
    axes: &[(&str, bool)],
    noise_bands: Option<&[[f64; 2]]>,
    testbed: bool,
) -> Expanded<MetricValue> {
    let shape = Shape {
        axes,
        noise_bands,
        testbed,
    };
    columns::expand(METRICS, &shape)
}

/// The long-form trajectories layout: one row per system and recorded sample.
pub fn trajectories_layout() -> TableLayout {
    columns::expand(TRAJECTORIES, &Shape::default()).layout
}

/// When a [`ParquetSink`] commits its current part and starts the next one.
///
/// A part becomes visible only when complete, so a crash loses at most the runs of the
/// unfinished part: smaller parts lose less, larger parts make fewer files.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartPolicy {
    /// Commit after this many runs (default: 4096).
    pub max_runs: u64,
    /// Commit once the part is this old, checked after each chunk (default: 30 s).
    pub max_age: std::time::Duration,
}

impl Default for PartPolicy {
    fn default() -> Self {
        Self {
            max_runs: 4096,
            max_age: std::time::Duration::from_secs(30),
        }
    }
}

/// The parts being written: metrics and, when asked, trajectories, with the same name.
struct OpenPart {
    metrics: PartWriter,
    trajectories: Option<PartWriter>,
    opened: std::time::Instant,
    runs: u64,
}

/// A sink that writes shard `I`'s parts `DIR/metrics/part-{I:05}-{seq:05}.parquet` and,
/// when asked, `DIR/trajectories/part-{I:05}-{seq:05}.parquet`, a new `seq` every
/// [`PartPolicy`] interval.
///
/// A part pair is committed trajectories first, metrics last, so a run that metrics
/// count as done always has its trajectories; a trajectories part without its metrics
/// twin is an orphan of a crash, which resume removes.
pub struct ParquetSink {
    dir: std::path::PathBuf,
    shard: u32,
    next_seq: u32,
    policy: PartPolicy,
    metrics: Expanded<MetricValue>,
    trajectories: Expanded<TrajectoryValue>,
    options: PartOptions,
    with_trajectories: bool,
    open: Option<OpenPart>,
    committed: Vec<crate::output::PartSummary>,
    campaign: String,
}

impl ParquetSink {
    /// A sink for shard `shard` under `dir`, whose first part will be `first_seq`.
    /// Nothing is created until the first run arrives.
    pub fn create(
        dir: &Path,
        shard: u32,
        first_seq: u32,
        campaign: &Campaign,
        key_value: Vec<(String, String)>,
        trajectories: bool,
        policy: PartPolicy,
    ) -> Self {
        Self {
            dir: dir.to_path_buf(),
            shard,
            next_seq: first_seq,
            policy,
            metrics: metrics_columns(campaign),
            trajectories: columns::expand(TRAJECTORIES, &Shape::default()),
            options: PartOptions {
                key_value,
                ..PartOptions::default()
            },
            with_trajectories: trajectories,
            open: None,
            committed: Vec::new(),
            campaign: campaign.name.clone(),
        }
    }

    /// The same sink with a last metrics column `source` = `measured`: the rows of
    /// `dfsim replay`, whose model side is a measured run (`schemas/measured.md`).
    pub fn with_measured_source(mut self) -> Self {
        let mut columns = self.metrics.layout.columns().to_vec();
        columns.push(crate::output::ColumnSpec::new(
            "source",
            crate::output::ColumnKind::Utf8Dict,
            "measured: the model side is a measured run, not a simulation.",
        ));
        self.metrics.layout =
            TableLayout::new(columns).expect("`source` is not a metrics column name");
        self.metrics
            .readers
            .push((|_, _| Cell::Str("measured"), columns::Index::default()));
        self.metrics.classes.push(ToleranceClass::Exact);
        self
    }

    fn open_part(&mut self) -> Result<&mut OpenPart, OutputError> {
        if self.open.is_none() {
            let name = crate::output::part_file_name_seq(self.shard, self.next_seq);
            let metrics = PartWriter::create_named(
                &self.dir.join("metrics"),
                &name,
                &self.metrics.layout,
                &self.options,
            )?;
            let trajectories = if self.with_trajectories {
                Some(PartWriter::create_named(
                    &self.dir.join("trajectories"),
                    &name,
                    &self.trajectories.layout,
                    &self.options,
                )?)
            } else {
                None
            };
            self.next_seq += 1;
            self.open = Some(OpenPart {
                metrics,
                trajectories,
                opened: std::time::Instant::now(),
                runs: 0,
            });
        }
        Ok(self.open.as_mut().expect("opened above"))
    }

    /// Commits the open part, if any: trajectories renamed into place first, metrics last.
    pub fn commit(&mut self) -> Result<(), OutputError> {
        if let Some(open) = self.open.take() {
            if let Some(t) = open.trajectories {
                self.committed.push(t.finish()?);
            }
            self.committed.push(open.metrics.finish()?);
        }
        Ok(())
    }

    /// Commits the open part and returns every part this sink committed.
    pub fn finish(mut self) -> Result<Vec<crate::output::PartSummary>, OutputError> {
        self.commit()?;
        Ok(std::mem::take(&mut self.committed))
    }

    /// Appends one run's metrics row and trajectory rows to the open part.
    fn write(&mut self, r: &RunRecord) -> Result<(), OutputError> {
        self.open_part()?;
        let part = self.open.as_mut().expect("opened above");
        part.runs += 1;
        let source = MetricsSource {
            record: r,
            campaign: &self.campaign,
        };
        let row: Vec<Cell<'_>> = (self.metrics.readers.iter())
            .map(|&(value, index)| value(source, index))
            .collect();
        part.metrics.push_row(&row)?;
        if let (Some(w), Some(t)) = (part.trajectories.as_mut(), r.result.trajectory.as_ref()) {
            write_trajectory(w, &self.trajectories.readers, r, t)?;
        }
        Ok(())
    }
}

/// Appends the trajectory rows of run `r`: per sample, the prototype's row, then the
/// model's, scaled up to prototype units by 1/λ (x, y by 1/λ_x; x1, x2 by 1/λ_x1).
fn write_trajectory(
    w: &mut PartWriter,
    readers: &[(TrajectoryValue, columns::Index)],
    r: &RunRecord,
    t: &crate::sim::Trajectory,
) -> Result<(), OutputError> {
    let [_, lx, lx1, _] = r.lambda;
    let up = [1.0 / lx, 1.0 / lx, 1.0, 1.0 / lx1, 1.0 / lx1];
    let mut cells: Vec<Cell<'static>> = Vec::with_capacity(readers.len());
    let mut push = |sample: TrajectorySource| {
        cells.clear();
        cells.extend(readers.iter().map(|&(value, index)| value(&sample, index)));
        w.push_row(&cells)
    };
    for k in 0..t.t_s.len() {
        let (p, m) = (t.prototype[k], t.model[k]);
        let side = |system, scaled, raw_t_s, raw| TrajectorySource {
            run_id: r.run.run_id,
            system,
            t_s: t.t_s[k],
            scaled,
            raw_t_s,
            raw,
        };
        push(side("prototype", p, t.t_s[k], p))?;
        let scaled = std::array::from_fn(|q| m[q] * up[q]);
        push(side("model", scaled, t.model_t_s[k], m))?;
    }
    Ok(())
}

impl Sink for ParquetSink {
    fn accept(
        &mut self,
        records: &[RunRecord],
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        for r in records {
            self.write(r)?;
        }
        if let Some(open) = &self.open
            && (open.runs >= self.policy.max_runs || open.opened.elapsed() >= self.policy.max_age)
        {
            self.commit()?;
        }
        Ok(())
    }
}

//! The two datasets a campaign writes, `metrics/` and `trajectories/`: what their columns
//! mean and how a finished run becomes rows.
//!
//! [`crate::output`] knows how to write a table; this module knows which table. Every
//! column is documented here once, and `schemas/metrics.json` / `schemas/trajectories.json`
//! are rendered from these layouts (a test fails when the committed files drift).

use crate::campaign::{Campaign, Value};
use crate::metrics::Channel;
use crate::output::{
    Cell, ColumnKind, ColumnSpec, OutputError, PartOptions, PartWriter, TableLayout,
};
use crate::record::{RunRecord, Sink};
use std::path::Path;

pub use crate::metrics::TIMING_COLUMNS;

/// The metrics layout of `campaign`: fixed columns, then one `axis_*` column per grid axis,
/// then the metrics and statistics.
pub fn metrics_layout(campaign: &Campaign) -> TableLayout {
    let axes: Vec<(&str, bool)> = campaign
        .axes()
        .iter()
        .map(|a| (a.param.as_str(), a.is_word()))
        .collect();
    metrics_layout_for(
        &axes,
        campaign.noise.as_ref().map(|n| n.bands_hz.as_slice()),
        campaign.base().testbed.is_some(),
    )
}

/// Names of the five state channels, in state order.
const STATE: [&str; 5] = ["x", "y", "phi", "x1", "x2"];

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
    use ColumnKind::*;
    let mut c = vec![
        ColumnSpec::new(
            "run_id",
            U64,
            "Stable run id: mixed-radix index over the grid axes, first axis slowest.",
        ),
        ColumnSpec::new("campaign", Utf8Dict, "Campaign name from [campaign] name."),
        ColumnSpec::new(
            "status",
            Utf8Dict,
            "ok, non_finite, diverged, timeout or invalid.",
        ),
        ColumnSpec::new("message", Utf8, "What went wrong; null when status is ok.").nullable(),
        ColumnSpec::new("lambda_t", F64, "Time scale factor λ_t = t/t'.").unit("1"),
        ColumnSpec::new("lambda_m", F64, "Mass scale factor λ_M = M/M'.").unit("1"),
        ColumnSpec::new(
            "lambda_x",
            F64,
            "Satellite-frame length scale factor λ_x = x/x'.",
        )
        .unit("1"),
        ColumnSpec::new(
            "lambda_x1",
            F64,
            "Test-mass length scale factor λ_x1 = x1/x1'.",
        )
        .unit("1"),
        ColumnSpec::new(
            "pi_max_rel_error",
            F64,
            "Largest |actual/expected − 1| of a model quantity against the scaling laws, or of a factor constraint (λ_x1 = λ_x); 0 for a complete scale model.",
        )
        .unit("1"),
    ];
    for (param, word) in axes {
        c.push(ColumnSpec::new(
            crate::campaign::Axis::column_for(param),
            if *word { Utf8Dict } else { F64 },
            format!("Value of grid axis '{param}' for this run: one such column per [[axis]], in file order, dots in the path replaced by underscores."),
        ));
    }
    for ch in Channel::ALL {
        let n = ch.name();
        c.push(
            ColumnSpec::new(
                format!("nrmse_{n}"),
                F64,
                format!("rms(scaled model − prototype)/max|prototype| of {n}, over every step."),
            )
            .unit("1"),
        );
    }
    for ch in Channel::ALL {
        let n = ch.name();
        c.push(
            ColumnSpec::new(
                format!("max_err_{n}"),
                F64,
                format!("max|scaled model − prototype|/max|prototype| of {n}."),
            )
            .unit("1"),
        );
    }
    for ch in Channel::ALL {
        let (n, u) = (ch.name(), ch.unit());
        c.push(
            ColumnSpec::new(
                format!("peak_{n}"),
                F64,
                format!("max|{n}| of the prototype."),
            )
            .unit(u),
        );
        c.push(
            ColumnSpec::new(
                format!("peak_model_{n}"),
                F64,
                format!("max|{n}| of the model as it ran, model units."),
            )
            .unit(u),
        );
    }
    if let Some(bands) = noise_bands {
        c.push(ColumnSpec::new(
            "noise_seed",
            U64,
            "The run's noise seed (present when [noise] is declared).",
        ));
        c.push(ColumnSpec::new(
            "noise_pairing",
            Utf8Dict,
            "homologous or independent model noise.",
        ));
        for (n, u) in STATE.iter().zip(["m", "m", "rad", "m", "m"]) {
            c.push(
                ColumnSpec::new(
                    format!("rms_{n}"),
                    F64,
                    format!("rms of the prototype's {n} at the control instants (with noise)."),
                )
                .unit(u),
            );
            c.push(
                ColumnSpec::new(
                    format!("rms_model_{n}"),
                    F64,
                    format!("rms of the scaled-up model's {n} at the control instants."),
                )
                .unit(u),
            );
        }
        for (b, band) in bands.iter().enumerate() {
            for n in STATE {
                c.push(
                    ColumnSpec::new(
                        format!("asd_ratio_{n}_band{b}"),
                        F64,
                        format!(
                            "sqrt(Σ PSD_model/Σ PSD_prototype) of {n} over band {b} = [{}, {}] Hz (prototype frequencies; one column set per [noise] bands_hz entry).",
                            band[0], band[1]
                        ),
                    )
                    .unit("1"),
                );
            }
        }
    }
    if testbed {
        c.extend([
            ColumnSpec::new("fidelity", Utf8Dict, "Ground model simulated: ideal (eqs. 14/16) or physical (Lagrangian testbed); present when [testbed] is declared."),
            ColumnSpec::new("pendulum_mass_ratio", F64, "m_i/M, pendulum mass over platform mass.").unit("1"),
            ColumnSpec::new("k_margin_ppm_1", F64, "(k_1 − m_1 g e_1)/(m_1 g e_1) of pendulum 1, after the stiffness error.").unit("ppm"),
            ColumnSpec::new("k_margin_ppm_2", F64, "The same for pendulum 2.").unit("ppm"),
            ColumnSpec::new("design_max_residual", F64, "Largest |residual| of eqs. (49) and |(50) − 1| over both pendulums.").unit("1"),
        ]);
    }
    c.extend([
        ColumnSpec::new("steps", U64, "RK4 steps taken per side."),
        ColumnSpec::new("control_updates", U64, "Controller updates per side."),
        ColumnSpec::new(
            "saturation_hits_prototype",
            U64,
            "Thruster-samples clipped at max thrust, prototype.",
        ),
        ColumnSpec::new(
            "saturation_hits_model",
            U64,
            "Thruster-samples clipped at max thrust, model.",
        ),
        ColumnSpec::new(
            "saturated",
            Bool,
            "True when any thruster hit its maximum on either side.",
        ),
        ColumnSpec::new(
            "wall_time_s",
            F64,
            "Wall time of the paired run, its metrics included; runs that step together in \
             lanes share the stepping's time equally (timing column).",
        )
        .unit("s"),
    ]);
    TableLayout::new(c).expect("metrics column names are unique: axis columns carry a prefix")
}

/// The long-form trajectories layout: one row per system and recorded sample.
pub fn trajectories_layout() -> TableLayout {
    use ColumnKind::*;
    let mut c = vec![
        ColumnSpec::new("run_id", U64, "Run id, as in metrics."),
        ColumnSpec::new("system", Utf8Dict, "prototype or model."),
        ColumnSpec::new("t_s", F64, "Prototype-equivalent time t' = t/λ_t.").unit("s"),
    ];
    let q = [
        ("x", "m"),
        ("y", "m"),
        ("phi", "rad"),
        ("x1", "m"),
        ("x2", "m"),
    ];
    for (n, u) in q {
        c.push(
            ColumnSpec::new(
                n,
                F64,
                format!("{n} in prototype units (model rows scaled up by 1/λ)."),
            )
            .unit(u),
        );
    }
    c.push(ColumnSpec::new("raw_t_s", F64, "The system's own time (model: t = λ_t·t').").unit("s"));
    for (n, u) in q {
        c.push(
            ColumnSpec::new(
                format!("raw_{n}"),
                F64,
                format!("{n} as the system ran, its own units."),
            )
            .unit(u),
        );
    }
    TableLayout::new(c).expect("trajectory column names are unique")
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
    metrics_layout: TableLayout,
    options: PartOptions,
    with_trajectories: bool,
    open: Option<OpenPart>,
    committed: Vec<crate::output::PartSummary>,
    campaign: String,
    /// 1 + number of noise bands when the campaign has noise, else 0.
    noise_bands: usize,
    /// The campaign declares a physical testbed.
    testbed: bool,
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
        let noise_bands = campaign.noise.as_ref().map_or(0, |n| 1 + n.bands_hz.len());
        Self {
            dir: dir.to_path_buf(),
            shard,
            next_seq: first_seq,
            policy,
            metrics_layout: metrics_layout(campaign),
            options: PartOptions {
                key_value,
                ..PartOptions::default()
            },
            with_trajectories: trajectories,
            open: None,
            committed: Vec::new(),
            campaign: campaign.name.clone(),
            noise_bands,
            testbed: campaign.base().testbed.is_some(),
        }
    }

    fn open_part(&mut self) -> Result<&mut OpenPart, OutputError> {
        if self.open.is_none() {
            let name = crate::output::part_file_name_seq(self.shard, self.next_seq);
            let metrics = PartWriter::create_named(
                &self.dir.join("metrics"),
                &name,
                &self.metrics_layout,
                &self.options,
            )?;
            let trajectories = if self.with_trajectories {
                Some(PartWriter::create_named(
                    &self.dir.join("trajectories"),
                    &name,
                    &trajectories_layout(),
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

    fn write(&mut self, r: &RunRecord) -> Result<(), OutputError> {
        let (campaign, noise_bands, testbed) =
            (self.campaign.clone(), self.noise_bands, self.testbed);
        let part = self.open_part()?;
        part.runs += 1;
        write_run(part, &campaign, noise_bands, testbed, r)
    }
}

/// Appends one run's metrics row and trajectory rows to the open part.
fn write_run(
    part: &mut OpenPart,
    campaign: &str,
    noise_bands: usize,
    testbed: bool,
    r: &RunRecord,
) -> Result<(), OutputError> {
    let res = &r.result;
    let mut row: Vec<Cell<'_>> = Vec::with_capacity(part.metrics.layout().len());
    row.push(Cell::U64(r.run.run_id));
    row.push(Cell::Str(campaign));
    row.push(Cell::Str(res.status.as_str()));
    row.push(res.message.as_deref().map_or(Cell::Null, Cell::Str));
    let [lm, lx, lx1, lt] = r.lambda;
    row.extend([
        Cell::F64(lt),
        Cell::F64(lm),
        Cell::F64(lx),
        Cell::F64(lx1),
        Cell::F64(r.pi_max_rel_error),
    ]);
    row.extend(r.run.values.iter().map(|v| match v {
        Value::Num(x) => Cell::F64(*x),
        Value::Word(w) => Cell::Str(w),
    }));
    row.extend(res.metrics.iter().map(|m| Cell::F64(m.nrmse)));
    row.extend(res.metrics.iter().map(|m| Cell::F64(m.max_err)));
    for m in &res.metrics {
        row.extend([Cell::F64(m.peak_prototype), Cell::F64(m.peak_model)]);
    }
    if noise_bands > 0 {
        row.push(Cell::U64(r.noise_seed));
        row.push(Cell::Str(match r.noise_pairing {
            crate::noise::Pairing::Homologous => "homologous",
            crate::noise::Pairing::Independent => "independent",
        }));
        match &res.noise {
            Some(n) => {
                for c in 0..5 {
                    row.extend([Cell::F64(n.rms_prototype[c]), Cell::F64(n.rms_model[c])]);
                }
                for band in &n.asd_ratio {
                    row.extend(band.iter().map(|v| Cell::F64(*v)));
                }
            }
            None => row.extend(std::iter::repeat_n(
                Cell::F64(f64::NAN),
                10 + 5 * (noise_bands - 1),
            )),
        }
    }
    if testbed {
        match &r.testbed {
            Some(t) => row.extend([
                Cell::Str(t.fidelity.as_str()),
                Cell::F64(t.mass_ratio),
                Cell::F64(t.reports[0].stiffness_margin_ppm),
                Cell::F64(t.reports[1].stiffness_margin_ppm),
                Cell::F64(t.reports[0].max_residual().max(t.reports[1].max_residual())),
            ]),
            None => row.extend([
                Cell::Str("ideal"),
                Cell::F64(f64::NAN),
                Cell::F64(f64::NAN),
                Cell::F64(f64::NAN),
                Cell::F64(f64::NAN),
            ]),
        }
    }
    let s = &res.stats;
    row.extend([
        Cell::U64(s.steps),
        Cell::U64(s.control_updates),
        Cell::U64(s.saturation_hits_prototype),
        Cell::U64(s.saturation_hits_model),
        Cell::Bool(s.saturation_hits_prototype + s.saturation_hits_model > 0),
        Cell::F64(s.wall_time_s),
    ]);
    part.metrics.push_row(&row)?;
    if let (Some(w), Some(t)) = (part.trajectories.as_mut(), res.trajectory.as_ref()) {
        let [_, lx, lx1, _] = r.lambda;
        let up = [1.0 / lx, 1.0 / lx, 1.0, 1.0 / lx1, 1.0 / lx1];
        for k in 0..t.t_s.len() {
            let p = t.prototype[k];
            let m = t.model[k];
            let mut cells = vec![
                Cell::U64(r.run.run_id),
                Cell::Str("prototype"),
                Cell::F64(t.t_s[k]),
            ];
            cells.extend(p.iter().map(|v| Cell::F64(*v)));
            cells.push(Cell::F64(t.t_s[k]));
            cells.extend(p.iter().map(|v| Cell::F64(*v)));
            w.push_row(&cells)?;
            cells.clear();
            cells.extend([
                Cell::U64(r.run.run_id),
                Cell::Str("model"),
                Cell::F64(t.t_s[k]),
            ]);
            cells.extend(m.iter().zip(up).map(|(v, s)| Cell::F64(v * s)));
            cells.push(Cell::F64(t.model_t_s[k]));
            cells.extend(m.iter().map(|v| Cell::F64(*v)));
            w.push_row(&cells)?;
        }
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

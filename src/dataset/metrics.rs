//! The `metrics/` table, one row per run: every column declared once, in file order.
//!
//! A new per-channel metric is one [`Column`] in the right group here (name pattern,
//! kind, unit, doc, tolerance class, report label, reader), beside the field that
//! [`crate::metrics`] computes; the schema, the row, `schemas/metrics.*`, the golden
//! defaults and the report's distributions follow.

use super::columns::{Column, Group, Index, Repeat, ToleranceClass, Unit, When};
use crate::campaign::Value;
use crate::output::{Cell, ColumnKind};
use crate::record::RunRecord;

/// What a metrics row is read from: the finished run and its campaign's name.
#[derive(Debug, Clone, Copy)]
pub struct MetricsSource<'a> {
    /// The run.
    pub record: &'a RunRecord,
    /// The campaign's name, from `[campaign] name`.
    pub campaign: &'a str,
}

/// Reads one metrics cell of a run.
pub type MetricValue = for<'a> fn(MetricsSource<'a>, Index) -> Cell<'a>;

/// A metrics column declaration.
pub type MetricColumn = Column<MetricValue>;

use ColumnKind::{Bool, F64, U64, Utf8, Utf8Dict};
use ToleranceClass::{Exact, Physical, Similarity};

/// A non-nullable column that the report does not draw.
const fn col(
    name: &'static str,
    kind: ColumnKind,
    unit: Unit,
    tolerance: ToleranceClass,
    doc: &'static str,
    value: MetricValue,
) -> MetricColumn {
    Column::plain(name, kind, unit, tolerance, doc, value)
}

const ONE: Unit = Unit::Fixed("1");

fn nan_or(v: Option<f64>) -> Cell<'static> {
    Cell::F64(v.unwrap_or(f64::NAN))
}

fn noise(s: MetricsSource<'_>) -> Option<&crate::metrics::NoiseMetrics> {
    s.record.result.noise.as_ref()
}

fn testbed(s: MetricsSource<'_>) -> Option<&crate::campaign::TestbedSetup> {
    s.record.testbed.as_ref()
}

/// Run identity, scale factors (the λ's are stored as λ_M, λ_x, λ_x1, λ_t) and audit.
const IDENTITY: &[MetricColumn] = &[
    col(
        "run_id",
        U64,
        Unit::None,
        Exact,
        "Stable run id: mixed-radix index over the grid axes, first axis slowest.",
        |s, _| Cell::U64(s.record.run.run_id),
    ),
    col(
        "campaign",
        Utf8Dict,
        Unit::None,
        Exact,
        "Campaign name from [campaign] name.",
        |s, _| Cell::Str(s.campaign),
    ),
    col(
        "status",
        Utf8Dict,
        Unit::None,
        Exact,
        "ok, non_finite, diverged, timeout or invalid.",
        |s, _| Cell::Str(s.record.result.status.as_str()),
    ),
    Column {
        nullable: true,
        ..col(
            "message",
            Utf8,
            Unit::None,
            ToleranceClass::Ignore,
            "What went wrong; null when status is ok.",
            |s, _| {
                s.record
                    .result
                    .message
                    .as_deref()
                    .map_or(Cell::Null, Cell::Str)
            },
        )
    },
    col(
        "lambda_t",
        F64,
        ONE,
        Exact,
        "Time scale factor λ_t = t/t'.",
        |s, _| Cell::F64(s.record.lambda[3]),
    ),
    col(
        "lambda_m",
        F64,
        ONE,
        Exact,
        "Mass scale factor λ_M = M/M'.",
        |s, _| Cell::F64(s.record.lambda[0]),
    ),
    col(
        "lambda_x",
        F64,
        ONE,
        Exact,
        "Satellite-frame length scale factor λ_x = x/x'.",
        |s, _| Cell::F64(s.record.lambda[1]),
    ),
    col(
        "lambda_x1",
        F64,
        ONE,
        Exact,
        "Test-mass length scale factor λ_x1 = x1/x1'.",
        |s, _| Cell::F64(s.record.lambda[2]),
    ),
    col(
        "pi_max_rel_error",
        F64,
        ONE,
        Physical,
        "Largest |actual/expected − 1| of a model quantity against the scaling laws, or of a factor constraint (λ_x1 = λ_x); 0 for a complete scale model.",
        |s, _| Cell::F64(s.record.pi_max_rel_error),
    ),
];

const AXES: &[MetricColumn] = &[col(
    "axis_{param}",
    F64,
    Unit::None,
    Exact,
    "Value of grid axis '{param}' for this run: one such column per [[axis]], in file order, dots in the path replaced by underscores.",
    |s, i| match &s.record.run.values[i.axis] {
        Value::Num(x) => Cell::F64(*x),
        Value::Word(w) => Cell::Str(w),
    },
)];

const NRMSE: &[MetricColumn] = &[Column {
    report: Some("normalized RMS error"),
    ..col(
        "nrmse_{ch}",
        F64,
        ONE,
        Similarity,
        "rms(scaled model − prototype)/max|prototype| of {ch}, over every step.",
        |s, i| Cell::F64(s.record.result.metrics[i.ch].nrmse),
    )
}];

const MAX_ERR: &[MetricColumn] = &[Column {
    report: Some("normalized maximum error"),
    ..col(
        "max_err_{ch}",
        F64,
        ONE,
        Similarity,
        "max|scaled model − prototype|/max|prototype| of {ch}.",
        |s, i| Cell::F64(s.record.result.metrics[i.ch].max_err),
    )
}];

const PEAKS: &[MetricColumn] = &[
    col(
        "peak_{ch}",
        F64,
        Unit::Channel,
        Physical,
        "max|{ch}| of the prototype.",
        |s, i| Cell::F64(s.record.result.metrics[i.ch].peak_prototype),
    ),
    col(
        "peak_model_{ch}",
        F64,
        Unit::Channel,
        Physical,
        "max|{ch}| of the model as it ran, model units.",
        |s, i| Cell::F64(s.record.result.metrics[i.ch].peak_model),
    ),
];

const NOISE: &[MetricColumn] = &[
    col(
        "noise_seed",
        U64,
        Unit::None,
        Exact,
        "The run's noise seed (present when [noise] is declared).",
        |s, _| Cell::U64(s.record.noise_seed),
    ),
    col(
        "noise_pairing",
        Utf8Dict,
        Unit::None,
        Exact,
        "homologous or independent model noise.",
        |s, _| {
            Cell::Str(match s.record.noise_pairing {
                crate::noise::Pairing::Homologous => "homologous",
                crate::noise::Pairing::Independent => "independent",
            })
        },
    ),
];

const NOISE_RMS: &[MetricColumn] = &[
    col(
        "rms_{ch}",
        F64,
        Unit::Channel,
        Physical,
        "rms of the prototype's {ch} at the control instants (with noise).",
        |s, i| nan_or(noise(s).map(|n| n.rms_prototype[i.ch])),
    ),
    col(
        "rms_model_{ch}",
        F64,
        Unit::Channel,
        Physical,
        "rms of the scaled-up model's {ch} at the control instants.",
        |s, i| nan_or(noise(s).map(|n| n.rms_model[i.ch])),
    ),
];

const NOISE_BANDS: &[MetricColumn] = &[col(
    "asd_ratio_{ch}_band{band}",
    F64,
    ONE,
    Similarity,
    "sqrt(Σ PSD_model/Σ PSD_prototype) of {ch} over band {band} = [{lo}, {hi}] Hz (prototype frequencies; one column set per [noise] bands_hz entry).",
    |s, i| {
        nan_or(
            noise(s)
                .and_then(|n| n.asd_ratio.get(i.band))
                .map(|b| b[i.ch]),
        )
    },
)];

const TESTBED: &[MetricColumn] = &[
    col(
        "fidelity",
        Utf8Dict,
        Unit::None,
        Exact,
        "Ground model simulated: ideal (eqs. 14/16) or physical (Lagrangian testbed); present when [testbed] is declared.",
        |s, _| Cell::Str(testbed(s).map_or("ideal", |t| t.fidelity.as_str())),
    ),
    col(
        "pendulum_mass_ratio",
        F64,
        ONE,
        Physical,
        "m_i/M, pendulum mass over platform mass.",
        |s, _| nan_or(testbed(s).map(|t| t.mass_ratio)),
    ),
    col(
        "k_margin_ppm_1",
        F64,
        Unit::Fixed("ppm"),
        Physical,
        "(k_1 − m_1 g e_1)/(m_1 g e_1) of pendulum 1, after the stiffness error.",
        |s, _| nan_or(testbed(s).map(|t| t.reports[0].stiffness_margin_ppm)),
    ),
    col(
        "k_margin_ppm_2",
        F64,
        Unit::Fixed("ppm"),
        Physical,
        "The same for pendulum 2.",
        |s, _| nan_or(testbed(s).map(|t| t.reports[1].stiffness_margin_ppm)),
    ),
    col(
        "design_max_residual",
        F64,
        ONE,
        Physical,
        "Largest |residual| of eqs. (49) and |(50) − 1| over both pendulums.",
        |s, _| {
            nan_or(testbed(s).map(|t| t.reports[0].max_residual().max(t.reports[1].max_residual())))
        },
    ),
];

const STATS: &[MetricColumn] = &[
    col(
        "steps",
        U64,
        Unit::None,
        Exact,
        "RK4 steps taken per side.",
        |s, _| Cell::U64(s.record.result.stats.steps),
    ),
    col(
        "control_updates",
        U64,
        Unit::None,
        Exact,
        "Controller updates of the prototype.",
        |s, _| Cell::U64(s.record.result.stats.control_updates),
    ),
    col(
        "control_updates_model",
        U64,
        Unit::None,
        Exact,
        "Controller updates of the model, at its own control period.",
        |s, _| Cell::U64(s.record.result.stats.control_updates_model),
    ),
    col(
        "saturation_hits_prototype",
        U64,
        Unit::None,
        Exact,
        "Thruster-samples clipped at max thrust, prototype.",
        |s, _| Cell::U64(s.record.result.stats.saturation_hits_prototype),
    ),
    col(
        "saturation_hits_model",
        U64,
        Unit::None,
        Exact,
        "Thruster-samples clipped at max thrust, model.",
        |s, _| Cell::U64(s.record.result.stats.saturation_hits_model),
    ),
    col(
        "saturated",
        Bool,
        Unit::None,
        Exact,
        "True when any thruster hit its maximum on either side.",
        |s, _| {
            let st = &s.record.result.stats;
            Cell::Bool(st.saturation_hits_prototype + st.saturation_hits_model > 0)
        },
    ),
    col(
        "wall_time_s",
        F64,
        Unit::Fixed("s"),
        ToleranceClass::Timing,
        "Wall time of the paired run, its metrics included; runs that step together in lanes share the stepping's time equally (timing column).",
        |s, _| Cell::F64(s.record.result.stats.wall_time_s),
    ),
];

/// The metrics registry, in file order.
pub static METRICS: &[Group<MetricValue>] = &[
    Group {
        when: When::Always,
        repeat: Repeat::Once,
        columns: IDENTITY,
    },
    Group {
        when: When::Always,
        repeat: Repeat::Axes,
        columns: AXES,
    },
    Group {
        when: When::Always,
        repeat: Repeat::Channels,
        columns: NRMSE,
    },
    Group {
        when: When::Always,
        repeat: Repeat::Channels,
        columns: MAX_ERR,
    },
    Group {
        when: When::Always,
        repeat: Repeat::Channels,
        columns: PEAKS,
    },
    Group {
        when: When::Noise,
        repeat: Repeat::Once,
        columns: NOISE,
    },
    Group {
        when: When::Noise,
        repeat: Repeat::States,
        columns: NOISE_RMS,
    },
    Group {
        when: When::Noise,
        repeat: Repeat::BandStates,
        columns: NOISE_BANDS,
    },
    Group {
        when: When::Testbed,
        repeat: Repeat::Once,
        columns: TESTBED,
    },
    Group {
        when: When::Always,
        repeat: Repeat::Once,
        columns: STATS,
    },
];

/// The per-channel metrics the report draws as distributions, in file order.
pub fn distributions() -> impl Iterator<Item = &'static MetricColumn> {
    super::columns::declarations(METRICS).filter(|c| c.report.is_some())
}

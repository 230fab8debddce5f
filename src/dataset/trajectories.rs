//! The long-form `trajectories/` table, one row per system and recorded sample: every
//! column declared once, in file order.

use super::columns::{Column, Group, Index, Repeat, ToleranceClass, Unit, When};
use crate::output::{Cell, ColumnKind};

/// One trajectory row before it becomes cells: a system's sample of one run.
#[derive(Debug, Clone, Copy)]
pub struct TrajectorySource {
    /// The run id.
    pub run_id: u64,
    /// `prototype` or `model`.
    pub system: &'static str,
    /// Prototype-equivalent time t' (s).
    pub t_s: f64,
    /// x, y, φ, x1, x2 in prototype units.
    pub scaled: [f64; 5],
    /// The system's own time (s).
    pub raw_t_s: f64,
    /// x, y, φ, x1, x2 as the system ran.
    pub raw: [f64; 5],
}

/// Reads one trajectory cell of a sample.
pub type TrajectoryValue = fn(&TrajectorySource, Index) -> Cell<'static>;

/// A trajectory column declaration.
pub type TrajectoryColumn = Column<TrajectoryValue>;

/// Trajectories are not compared by the golden check; their tolerance class says what
/// a comparison would use.
const fn col(
    name: &'static str,
    kind: ColumnKind,
    unit: Unit,
    tolerance: ToleranceClass,
    doc: &'static str,
    value: TrajectoryValue,
) -> TrajectoryColumn {
    Column::plain(name, kind, unit, tolerance, doc, value)
}

const KEY: &[TrajectoryColumn] = &[
    col(
        "run_id",
        ColumnKind::U64,
        Unit::None,
        ToleranceClass::Exact,
        "Run id, as in metrics.",
        |s, _| Cell::U64(s.run_id),
    ),
    col(
        "system",
        ColumnKind::Utf8Dict,
        Unit::None,
        ToleranceClass::Exact,
        "prototype or model.",
        |s, _| Cell::Str(s.system),
    ),
    col(
        "t_s",
        ColumnKind::F64,
        Unit::Fixed("s"),
        ToleranceClass::Exact,
        "Prototype-equivalent time t' = t/λ_t.",
        |s, _| Cell::F64(s.t_s),
    ),
];

const SCALED: &[TrajectoryColumn] = &[col(
    "{ch}",
    ColumnKind::F64,
    Unit::Channel,
    ToleranceClass::Physical,
    "{ch} in prototype units (model rows scaled up by 1/λ).",
    |s, i| Cell::F64(s.scaled[i.ch]),
)];

const RAW_TIME: &[TrajectoryColumn] = &[col(
    "raw_t_s",
    ColumnKind::F64,
    Unit::Fixed("s"),
    ToleranceClass::Exact,
    "The system's own time (model: t = λ_t·t').",
    |s, _| Cell::F64(s.raw_t_s),
)];

const RAW: &[TrajectoryColumn] = &[col(
    "raw_{ch}",
    ColumnKind::F64,
    Unit::Channel,
    ToleranceClass::Physical,
    "{ch} as the system ran, its own units.",
    |s, i| Cell::F64(s.raw[i.ch]),
)];

/// The trajectories registry, in file order.
pub static TRAJECTORIES: &[Group<TrajectoryValue>] = &[
    Group {
        when: When::Always,
        repeat: Repeat::Once,
        columns: KEY,
    },
    Group {
        when: When::Always,
        repeat: Repeat::States,
        columns: SCALED,
    },
    Group {
        when: When::Always,
        repeat: Repeat::Once,
        columns: RAW_TIME,
    },
    Group {
        when: When::Always,
        repeat: Repeat::States,
        columns: RAW,
    },
];

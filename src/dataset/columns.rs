//! The shape of a column registry: each column declared once, with its name (or name
//! pattern), Arrow kind, unit, doc, default tolerance class and how its value is read
//! from a finished run.
//!
//! A registry is a list of [`Group`]s in file order. A group repeats its columns once,
//! per channel, per noise band or per grid axis, interleaving them within each
//! repetition (`peak_x, peak_model_x, peak_y, ...`). Expanding a registry for one
//! campaign gives the [`TableLayout`] and, beside it, the value reader of every column,
//! so the schema and the row builder cannot fall out of step.

use crate::metrics::Channel;
use crate::output::{ColumnKind, ColumnSpec, TableLayout};

/// How a golden comparison judges a column unless a rule says otherwise; the rule text
/// of each class lives in [`crate::golden::tolerance`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ToleranceClass {
    /// Identifiers, inputs, words, counters and flags: equal or fail.
    Exact,
    /// Similarity errors: round-off (~1e-14) for a similar model, O(1) for a distorted
    /// one, so an absolute and a relative bound.
    Similarity,
    /// Physical values of any magnitude: a relative bound.
    Physical,
    /// Free text, whose outcome another column carries: not compared.
    Ignore,
    /// Effort (wall time): differs between machines, never compared.
    Timing,
}

/// When a group is part of a campaign's table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum When {
    /// Always.
    Always,
    /// When the campaign declares `[noise]`.
    Noise,
    /// When the campaign declares `[testbed]`.
    Testbed,
}

/// How often a group's columns repeat, and what the placeholders of their names and
/// docs stand for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Repeat {
    /// Once; no placeholder.
    Once,
    /// Per metrics channel ([`Channel::ALL`]); `{ch}` is the channel's name.
    Channels,
    /// Per state channel (x, y, φ, x1, x2); `{ch}` is its name.
    States,
    /// Per noise band, then per state channel; `{band}` is the band's index, `{lo}` and
    /// `{hi}` its edges in Hz.
    BandStates,
    /// Per grid axis, in file order; `{param}` is the parameter path. A word axis is
    /// written as a dictionary of strings, whatever the declared kind.
    Axes,
}

/// The unit of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// No unit: identifiers, words, counters, flags.
    None,
    /// A fixed unit (`"1"` for a dimensionless ratio).
    Fixed(&'static str),
    /// The unit of the repeated channel.
    Channel,
}

/// Which repetition a column belongs to: indices into the channels, bands and axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Index {
    /// Channel index (into [`Channel::ALL`] or [`STATES`]).
    pub ch: usize,
    /// Noise band index.
    pub band: usize,
    /// Grid axis index.
    pub axis: usize,
}

/// One column declaration; `V` reads its value from the dataset's row source.
#[derive(Debug, Clone, Copy)]
pub struct Column<V> {
    /// Name, or a pattern with the group's placeholders (`nrmse_{ch}`).
    pub name: &'static str,
    /// Value type.
    pub kind: ColumnKind,
    /// Whether a row may leave it null.
    pub nullable: bool,
    /// Unit.
    pub unit: Unit,
    /// One sentence for the column documents, with the group's placeholders.
    pub doc: &'static str,
    /// Default tolerance class for golden comparisons.
    pub tolerance: ToleranceClass,
    /// Label of a per-channel metric the report draws as a distribution, if any.
    pub report: Option<&'static str>,
    /// Reads the value of this column for the repetition at the given [`Index`].
    pub value: V,
}

impl<V> Column<V> {
    /// A non-nullable column that the report does not draw: most columns are.
    pub const fn plain(
        name: &'static str,
        kind: ColumnKind,
        unit: Unit,
        tolerance: ToleranceClass,
        doc: &'static str,
        value: V,
    ) -> Self {
        Column {
            name,
            kind,
            nullable: false,
            unit,
            doc,
            tolerance,
            report: None,
            value,
        }
    }

    /// The name as a glob over every repetition (`nrmse_*`, `asd_ratio_*_band*`), as the
    /// golden tolerance rules match it.
    pub fn pattern(&self) -> String {
        ["{ch}", "{band}", "{param}"]
            .iter()
            .fold(self.name.to_string(), |s, p| s.replace(p, "*"))
    }

    /// The name of this per-channel column for channel `ch` (`nrmse_x`).
    pub fn name_for(&self, ch: Channel) -> String {
        self.name.replace("{ch}", ch.name())
    }
}

/// A run of columns with one presence condition and one repetition.
#[derive(Debug, Clone, Copy)]
pub struct Group<V: 'static> {
    /// When the group is present.
    pub when: When,
    /// How its columns repeat.
    pub repeat: Repeat,
    /// Its columns, interleaved within each repetition.
    pub columns: &'static [Column<V>],
}

/// The five state channels, in state order.
pub const STATES: [Channel; 5] = [
    Channel::X,
    Channel::Y,
    Channel::Phi,
    Channel::X1,
    Channel::X2,
];

/// What a campaign contributes to the shape of its table.
#[derive(Debug, Clone, Copy, Default)]
pub struct Shape<'a> {
    /// Grid axes as (parameter path, takes words), in axis order.
    pub axes: &'a [(&'a str, bool)],
    /// The noise bands (Hz) when the campaign declares noise.
    pub noise_bands: Option<&'a [[f64; 2]]>,
    /// Whether the campaign declares a physical testbed.
    pub testbed: bool,
}

/// A registry expanded for one campaign: the layout, and the reader of every column.
#[derive(Debug, Clone)]
pub struct Expanded<V> {
    /// The table layout, in file order.
    pub layout: TableLayout,
    /// Per column, its value reader and repetition.
    pub readers: Vec<(V, Index)>,
    /// Per column, its declared default tolerance class.
    pub classes: Vec<ToleranceClass>,
}

/// One expanded column before it joins the layout.
struct Instance<'a> {
    index: Index,
    ch: Option<Channel>,
    band: Option<[f64; 2]>,
    axis: Option<(&'a str, bool)>,
}

impl Instance<'_> {
    fn fill(&self, template: &str) -> String {
        let mut s = template.to_string();
        if let Some(ch) = self.ch {
            s = s.replace("{ch}", ch.name());
        }
        if let Some([lo, hi]) = self.band {
            s = s
                .replace("{band}", &self.index.band.to_string())
                .replace("{lo}", &lo.to_string())
                .replace("{hi}", &hi.to_string());
        }
        if let Some((param, _)) = self.axis {
            s = s.replace("{param}", param);
        }
        s
    }

    fn spec<V>(&self, c: &Column<V>) -> ColumnSpec {
        let name = match self.axis {
            Some((param, _)) => crate::campaign::Axis::column_for(param),
            None => self.fill(c.name),
        };
        let kind = match self.axis {
            Some((_, true)) => ColumnKind::Utf8Dict,
            _ => c.kind,
        };
        let mut spec = ColumnSpec::new(name, kind, self.fill(c.doc));
        if c.nullable {
            spec = spec.nullable();
        }
        match (c.unit, self.ch) {
            (Unit::Fixed(u), _) => spec.unit(u),
            (Unit::Channel, Some(ch)) => spec.unit(ch.unit()),
            _ => spec,
        }
    }
}

/// The repetitions of a group for `shape`, in file order.
fn instances<'a>(repeat: Repeat, shape: &Shape<'a>) -> Vec<Instance<'a>> {
    let one = |index: Index| Instance {
        index,
        ch: None,
        band: None,
        axis: None,
    };
    match repeat {
        Repeat::Once => vec![one(Index::default())],
        Repeat::Channels | Repeat::States => {
            let channels: &[Channel] = if repeat == Repeat::States {
                &STATES
            } else {
                &Channel::ALL
            };
            (channels.iter().enumerate())
                .map(|(ch, &c)| Instance {
                    ch: Some(c),
                    ..one(Index {
                        ch,
                        ..Index::default()
                    })
                })
                .collect()
        }
        Repeat::BandStates => {
            let bands = shape.noise_bands.unwrap_or(&[]);
            (bands.iter().enumerate())
                .flat_map(|(band, &edges)| {
                    STATES.iter().enumerate().map(move |(ch, &c)| Instance {
                        index: Index { ch, band, axis: 0 },
                        ch: Some(c),
                        band: Some(edges),
                        axis: None,
                    })
                })
                .collect()
        }
        Repeat::Axes => (shape.axes.iter().enumerate())
            .map(|(axis, &a)| Instance {
                axis: Some(a),
                ..one(Index {
                    axis,
                    ..Index::default()
                })
            })
            .collect(),
    }
}

/// Whether a group belongs to the table of `shape`.
fn present(when: When, shape: &Shape<'_>) -> bool {
    match when {
        When::Always => true,
        When::Noise => shape.noise_bands.is_some(),
        When::Testbed => shape.testbed,
    }
}

/// Expands `registry` for `shape`: every present group, every repetition, every column.
pub fn expand<V: Copy>(registry: &[Group<V>], shape: &Shape<'_>) -> Expanded<V> {
    let mut specs = Vec::new();
    let mut readers = Vec::new();
    let mut classes = Vec::new();
    for g in registry.iter().filter(|g| present(g.when, shape)) {
        for i in instances(g.repeat, shape) {
            for c in g.columns {
                specs.push(i.spec(c));
                readers.push((c.value, i.index));
                classes.push(c.tolerance);
            }
        }
    }
    let layout = TableLayout::new(specs)
        .expect("registered column names are unique: repeated names carry their index");
    Expanded {
        layout,
        readers,
        classes,
    }
}

/// Every column declaration of `registry`, in file order, whatever the campaign.
pub fn declarations<V>(registry: &'static [Group<V>]) -> impl Iterator<Item = &'static Column<V>> {
    registry.iter().flat_map(|g| g.columns.iter())
}

//! The campaign parameters, each declared once.
//!
//! Every path a grid axis, a `--set`, a draw or a `[derived]` rule can name is one
//! [`ParamDef`] in [`PARAMS`]: its kind, unit, doc and default, where the file gives it,
//! how to read and write it in [`Params`], the bound [`Params::scenarios`] checks, and
//! whether the prototype depends on it. Path lists, error messages, the base built from
//! the file, prototype hashing and the schema's parameter docs all walk this table, so a
//! new parameter is one entry here and one field in [`Params`] (and the spec, if the file
//! gives it).

use super::Value;
use super::params::{Params, TestbedParams, TmParams};
use super::spec::CampaignSpec;
use serde::de::{self, DeserializeOwned, Deserializer, Visitor};
use toml::Spanned;

/// What values a parameter takes.
#[derive(Debug, Clone, Copy)]
pub enum Kind {
    /// A real number: an axis, a draw, a `[derived]` target or source.
    Scalar,
    /// A basic scale factor: a real number, but an axis only (never drawn).
    Factor,
    /// A whole number ≥ 0 below 2⁵³: an axis only.
    Seed,
    /// A word, one of the enum's serde names: an axis only.
    Word(fn() -> &'static [&'static str]),
}

/// What [`Params::scenarios`] requires of a numeric value (a `None` is not checked).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bound {
    /// Checked elsewhere (the factors, the timing) or not at all.
    Free,
    /// Finite, and 0 or a normal number (not subnormal).
    Finite,
    /// Finite, > 0 and normal.
    Positive,
}

/// Whether the prototype scenario depends on a parameter (see [`Params::prototype_hash`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prototype {
    /// It does.
    Yes,
    /// Only the model (or the noise) does.
    No,
    /// Only when the maximum thrust is declared on the model side, and so reaches the
    /// prototype through the laws (λ_M, λ_t in λ_F).
    ViaModelThrust,
}

/// Where the campaign file gives a scalar, when it does.
pub type SpecField = fn(&CampaignSpec) -> Option<&Spanned<f64>>;

/// One campaign parameter.
#[derive(Debug, Clone, Copy)]
pub struct ParamDef {
    /// The path, as axes, `--set` and `[derived]` name it; it mirrors the TOML keys.
    pub path: &'static str,
    /// Number, factor, seed or word.
    pub kind: Kind,
    /// The unit, `"1"` for a pure number, `""` for a word.
    pub unit: &'static str,
    /// What it is, in the paper's notation.
    pub doc: &'static str,
    /// The value when the file leaves it out; `None` when the file must give it, or when
    /// its absence means something (a `model.*` value following the laws).
    pub default: Option<f64>,
    /// Where the file gives it (`None` for seeds, words and the both-mass shorthands).
    pub spec: Option<SpecField>,
    /// Reads it; `None` when the base leaves it unset.
    pub get: fn(&Params) -> Option<Value>,
    /// Writes it, or says why `value` does not fit.
    pub set: fn(&mut Params, &Value) -> Result<(), String>,
    /// What the scenario check requires of it.
    pub bound: Bound,
    /// Whether the prototype depends on it.
    pub prototype: Prototype,
    /// True for a quantity of the built testbed that a workshop can tolerance (a mass,
    /// a length, a stiffness error, a damping, a timing); `dfsim tolerance` solves only
    /// for these.
    pub built: bool,
}

impl ParamDef {
    /// True for real-valued parameters ([`Kind::Scalar`] and [`Kind::Factor`]).
    pub fn is_real(&self) -> bool {
        matches!(self.kind, Kind::Scalar | Kind::Factor)
    }

    /// True for word-valued parameters.
    pub fn is_word(&self) -> bool {
        matches!(self.kind, Kind::Word(_))
    }

    /// True when a `[montecarlo]` block may draw it.
    pub fn is_drawable(&self) -> bool {
        matches!(self.kind, Kind::Scalar)
    }

    /// The words it takes (empty for a number).
    pub fn words(&self) -> &'static [&'static str] {
        match self.kind {
            Kind::Word(words) => words(),
            _ => &[],
        }
    }

    /// One line for the schema: doc, unit and default (a word's values are the schema's
    /// `enum`).
    pub fn description(&self) -> String {
        let (what, more) = self.doc.split_once("; ").unwrap_or((self.doc, ""));
        let mut s = what.to_string();
        if !self.unit.is_empty() && self.unit != "1" {
            s += &format!(" ({})", self.unit);
        }
        if !more.is_empty() {
            s += &format!("; {more}");
        }
        if let Some(d) = self.default {
            s += &format!("; default {d}");
        }
        s + "."
    }
}

/// The definition of `path`, if it is one.
pub fn find(path: &str) -> Option<&'static ParamDef> {
    PARAMS.iter().find(|d| d.path == path)
}

/// Every path, in declaration order.
pub fn paths() -> impl Iterator<Item = &'static str> {
    PARAMS.iter().map(|d| d.path)
}

/// The paths of the built testbed's quantities ([`ParamDef::built`]), in declaration order.
pub fn built_paths() -> impl Iterator<Item = &'static str> {
    PARAMS.iter().filter(|d| d.built).map(|d| d.path)
}

/// `"unknown parameter path 'p' (did you mean 'q'?); the paths of [t] are: …"`, the
/// suggestion when a path is close enough to be a misspelling of it.
pub fn unknown_path(path: &str) -> String {
    format!(
        "unknown parameter path '{path}'{}",
        path_hint(path, &paths().collect::<Vec<_>>())
    )
}

/// What follows an unknown `path`: " (did you mean 'q'?)" when one of `known` is close,
/// then the known paths of the same table, `"; the paths of [t] are: …"`, or, when no
/// known path is in that table, the tables there are. Sixty paths of every table would
/// bury the one line that matters.
pub fn path_hint(path: &str, known: &[&str]) -> String {
    let table = path.split('.').next().unwrap_or(path);
    let same: Vec<&str> = (known.iter().copied())
        .filter(|k| k.split('.').next() == Some(table))
        .collect();
    let list = if same.is_empty() {
        let mut tables: Vec<&str> = known.iter().filter_map(|k| k.split('.').next()).collect();
        let mut seen = std::collections::HashSet::new();
        tables.retain(|t| seen.insert(*t));
        format!(
            "; a path is TABLE.KEY, and the tables are: {}",
            tables.join(", ")
        )
    } else {
        format!("; the paths of [{table}] are: {}", same.join(", "))
    };
    format!("{}{list}", did_you_mean(path, known.iter().copied()))
}

/// " (did you mean 'q'?)" for the first of `known` nearest to `path` in edit distance,
/// when that distance is at most 3 and at most a third of the path; "" otherwise, so that
/// an unrelated word gets no suggestion.
pub fn did_you_mean<'a>(path: &str, known: impl Iterator<Item = &'a str>) -> String {
    known
        .map(|k| (strsim::levenshtein(path, k), k))
        .min_by_key(|&(d, _)| d)
        .filter(|&(d, _)| d <= 3 && 3 * d <= path.chars().count())
        .map_or_else(String::new, |(_, k)| format!(" (did you mean '{k}'?)"))
}

/// `'a' or 'b'`, `'a', 'b' or 'c'`.
pub fn either(words: &[&str]) -> String {
    let quoted: Vec<String> = words.iter().map(|w| format!("'{w}'")).collect();
    match quoted.split_last() {
        None => String::new(),
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
    }
}

/// The serde names of a word enum's variants, asked of its own `Deserialize`.
pub fn words_of<T: DeserializeOwned>() -> &'static [&'static str] {
    let mut names: &'static [&'static str] = &[];
    let _ = T::deserialize(VariantNames(&mut names));
    names
}

/// Parses `word` into the enum `T` through serde; the error names `path` and every word
/// `T` accepts.
pub fn parse_word<T: DeserializeOwned>(path: &str, word: &str) -> Result<T, String> {
    T::deserialize(de::value::StrDeserializer::<de::value::Error>::new(word))
        .map_err(|_| format!("{path} is {}, not '{word}'", either(words_of::<T>())))
}

/// The serde name of a word enum's value.
fn word_value<T: serde::Serialize>(v: T) -> Value {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(w)) => Value::Word(w),
        other => unreachable!("a word enum serialises to a string, not {other:?}"),
    }
}

/// A deserializer that only records the variant names an enum asks for.
struct VariantNames<'a>(&'a mut &'static [&'static str]);

impl<'de> Deserializer<'de> for VariantNames<'_> {
    type Error = de::value::Error;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
        Err(de::Error::custom("not an enum"))
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        variants: &'static [&'static str],
        _visitor: V,
    ) -> Result<V::Value, Self::Error> {
        *self.0 = variants;
        Err(de::Error::custom("names recorded"))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map struct identifier
        ignored_any
    }
}

/// The number in `v`, or why `path` cannot take it.
fn num(path: &str, v: &Value) -> Result<f64, String> {
    match v {
        Value::Num(x) => Ok(*x),
        Value::Word(w) => Err(format!("{path} takes a number, not the word '{w}'")),
    }
}

/// The word in `v`, or why `path` cannot take it.
fn word<'v>(path: &str, words: &[&str], v: &'v Value) -> Result<&'v str, String> {
    match v {
        Value::Word(w) => Ok(w),
        Value::Num(x) => Err(format!(
            "{path} takes a word ({}), not {x}",
            words.join(", ")
        )),
    }
}

/// The testbed's parameters, or why `path` needs them.
fn testbed<'p>(p: &'p mut Params, path: &str) -> Result<&'p mut TestbedParams, String> {
    p.testbed
        .as_mut()
        .ok_or_else(|| format!("{path} needs a [testbed] table in the campaign"))
}

/// `false`, or the `built:` a declaration gives.
macro_rules! built {
    () => {
        false
    };
    ($built:literal) => {
        $built
    };
}

/// A scalar at a place of [`Params`] that is always set.
macro_rules! scalar {
    ($path:literal, $kind:ident, $unit:literal, $doc:literal, default: $default:expr,
     bound: $bound:ident, prototype: $proto:ident, at: |$p:ident| $place:expr,
     file: |$s:ident| $spec:expr $(, built: $built:literal)?) => {
        ParamDef {
            path: $path,
            kind: Kind::$kind,
            unit: $unit,
            doc: $doc,
            default: $default,
            spec: Some(|$s| $spec),
            get: |$p| Some(Value::Num($place)),
            set: |$p, v| {
                $place = num($path, v)?;
                Ok(())
            },
            bound: Bound::$bound,
            prototype: Prototype::$proto,
            built: built!($($built)?),
        }
    };
}

/// A scalar at an `Option` place of [`Params`]: unset until the file or a run sets it.
macro_rules! optional {
    ($path:literal, $unit:literal, $doc:literal, bound: $bound:ident, prototype: $proto:ident,
     at: |$p:ident| $place:expr, file: |$s:ident| $spec:expr $(, built: $built:literal)?) => {
        ParamDef {
            path: $path,
            kind: Kind::Scalar,
            unit: $unit,
            doc: $doc,
            default: None,
            spec: Some(|$s| $spec),
            get: |$p| $place.map(Value::Num),
            set: |$p, v| {
                $place = Some(num($path, v)?);
                Ok(())
            },
            bound: Bound::$bound,
            prototype: Prototype::$proto,
            built: built!($($built)?),
        }
    };
}

/// A field of one test mass (`mass` = 0 or 1).
macro_rules! test_mass {
    ($path:literal, mass: $i:literal, field: $field:ident, $unit:literal, $doc:literal,
     bound: $bound:ident $(, built: $built:literal)?) => {
        scalar!($path, Scalar, $unit, $doc, default: None, bound: $bound, prototype: Yes,
            at: |p| p.tm[$i].$field,
            file: |s| s.prototype.test_mass.get_ref().get($i).map(|t| &t.$field)
            $(, built: $built)?)
    };
}

/// One PID gain `[kind][axis]`, prototype side (`controller.*`) and model side (`model.*`).
macro_rules! gain {
    (controller $path:literal, $k:literal, $a:literal, $unit:literal, $doc:literal, $key:ident) => {
        scalar!($path, Scalar, $unit, $doc, default: None, bound: Finite, prototype: Yes,
            at: |p| p.gains[$k][$a], file: |s| Some(&s.controller.$key))
    };
    (model $path:literal, $k:literal, $a:literal, $unit:literal, $doc:literal, $key:ident) => {
        optional!($path, $unit, $doc, bound: Free, prototype: No,
            at: |p| p.model.gains[$k][$a],
            file: |s| s.model.as_ref().and_then(|m| m.$key.as_ref()))
    };
}

/// A `[disturbance]` value, 0 when the file leaves it (or the table) out.
macro_rules! disturbance {
    ($path:literal, $unit:literal, $doc:literal, bound: $bound:ident,
     at: |$p:ident| $place:expr, key: $key:ident) => {
        scalar!($path, Scalar, $unit, $doc, default: Some(0.0), bound: $bound, prototype: Yes,
            at: |$p| $place, file: |s| s.disturbance.as_ref().and_then(|d| d.$key.as_ref()))
    };
}

/// A `[testbed]` scalar: set only when the campaign declares the table.
macro_rules! testbed {
    ($path:literal, $unit:literal, $doc:literal, default: $default:expr,
     field: $field:ident $([$i:literal])?, file: |$s:ident| $spec:expr $(, built: $built:literal)?) => {
        ParamDef {
            path: $path,
            kind: Kind::Scalar,
            unit: $unit,
            doc: $doc,
            default: $default,
            spec: Some(|$s| $spec),
            get: |p| p.testbed.map(|t| Value::Num(t.$field $([$i])?)),
            set: |p, v| {
                let v = num($path, v)?;
                testbed(p, $path)?.$field $([$i])? = v;
                Ok(())
            },
            bound: Bound::Free,
            prototype: Prototype::No,
            built: built!($($built)?),
        }
    };
}

/// The shorthand for one field of both test masses: reads the first, writes both.
macro_rules! both_masses {
    ($path:literal, field: $field:ident, $unit:literal, $doc:literal) => {
        ParamDef {
            path: $path,
            kind: Kind::Scalar,
            unit: $unit,
            doc: $doc,
            default: None,
            spec: None,
            get: |p| Some(Value::Num(p.tm[0].$field)),
            set: |p, v| {
                let v = num($path, v)?;
                p.tm.iter_mut().for_each(|t: &mut TmParams| t.$field = v);
                Ok(())
            },
            bound: Bound::Free,
            prototype: Prototype::Yes,
            built: false,
        }
    };
}

/// Every campaign parameter, in the order messages list them.
#[rustfmt::skip]
pub static PARAMS: &[ParamDef] = &[
    scalar!("scaling.lambda_m", Factor, "1", "λ_M, the mass factor", default: None, bound: Free,
        prototype: ViaModelThrust, at: |p| p.lambda[0], file: |s| Some(&s.scaling.lambda_m)),
    scalar!("scaling.lambda_x", Factor, "1", "λ_x, the platform length factor", default: None,
        bound: Free, prototype: Yes, at: |p| p.lambda[1], file: |s| Some(&s.scaling.lambda_x)),
    scalar!("scaling.lambda_x1", Factor, "1", "λ_x1, the test-mass length factor", default: None,
        bound: Free, prototype: Yes, at: |p| p.lambda[2], file: |s| Some(&s.scaling.lambda_x1)),
    scalar!("scaling.lambda_t", Factor, "1", "λ_t, the time factor", default: None, bound: Free,
        prototype: ViaModelThrust, at: |p| p.lambda[3], file: |s| Some(&s.scaling.lambda_t)),
    scalar!("prototype.mass_kg", Scalar, "kg", "M', the platform mass", default: None,
        bound: Positive, prototype: Yes, at: |p| p.mass_kg, file: |s| Some(&s.prototype.mass_kg)),
    scalar!("prototype.inertia_kg_m2", Scalar, "kg·m²", "I'_z, the platform inertia", default: None,
        bound: Positive, prototype: Yes, at: |p| p.inertia_kg_m2,
        file: |s| Some(&s.prototype.inertia_kg_m2)),
    both_masses!("prototype.test_mass.mass_kg", field: mass_kg, "kg", "m'_i of both test masses"),
    both_masses!("prototype.test_mass.stiffness_per_s2", field: stiffness_per_s2, "s⁻²",
        "K'_i of both test masses"),
    test_mass!("prototype.test_mass.1.mass_kg", mass: 0, field: mass_kg, "kg", "m'_i",
        bound: Positive),
    test_mass!("prototype.test_mass.1.stiffness_per_s2", mass: 0, field: stiffness_per_s2, "s⁻²",
        "K'_i, negative for a destabilising stiffness", bound: Finite),
    test_mass!("prototype.test_mass.1.x_m", mass: 0, field: x_m, "m", "x'_pi", bound: Finite, built: true),
    test_mass!("prototype.test_mass.1.y_m", mass: 0, field: y_m, "m", "y'_pi", bound: Finite, built: true),
    test_mass!("prototype.test_mass.1.axis_angle_deg", mass: 0, field: axis_angle_deg, "deg",
        "φ'_i, sensitive-axis angle from the x axis", bound: Finite, built: true),
    test_mass!("prototype.test_mass.2.mass_kg", mass: 1, field: mass_kg, "kg", "m'_i",
        bound: Positive),
    test_mass!("prototype.test_mass.2.stiffness_per_s2", mass: 1, field: stiffness_per_s2, "s⁻²",
        "K'_i, negative for a destabilising stiffness", bound: Finite),
    test_mass!("prototype.test_mass.2.x_m", mass: 1, field: x_m, "m", "x'_pi", bound: Finite, built: true),
    test_mass!("prototype.test_mass.2.y_m", mass: 1, field: y_m, "m", "y'_pi", bound: Finite, built: true),
    test_mass!("prototype.test_mass.2.axis_angle_deg", mass: 1, field: axis_angle_deg, "deg",
        "φ'_i, sensitive-axis angle from the x axis", bound: Finite, built: true),
    scalar!("controller.period_s", Scalar, "s", "Ts', the control period", default: None,
        bound: Free, prototype: Yes, at: |p| p.period_s, file: |s| Some(&s.controller.period_s)),
    gain!(controller "controller.kp_x", 0, 0, "N/m", "K'_px", kp_x),
    gain!(controller "controller.ki_x", 1, 0, "N/(m·s)", "K'_ix", ki_x),
    gain!(controller "controller.kd_x", 2, 0, "N·s/m", "K'_dx", kd_x),
    gain!(controller "controller.kp_y", 0, 1, "N/m", "K'_py", kp_y),
    gain!(controller "controller.ki_y", 1, 1, "N/(m·s)", "K'_iy", ki_y),
    gain!(controller "controller.kd_y", 2, 1, "N·s/m", "K'_dy", kd_y),
    gain!(controller "controller.kp_phi", 0, 2, "N·m/rad", "K'_pφ", kp_phi),
    gain!(controller "controller.ki_phi", 1, 2, "N·m/(rad·s)", "K'_iφ", ki_phi),
    gain!(controller "controller.kd_phi", 2, 2, "N·m·s/rad", "K'_dφ", kd_phi),
    scalar!("controller.gain_scale", Scalar, "1", "Multiplies every prototype gain; a convenient grid axis",
        default: Some(1.0), bound: Positive, prototype: Yes, at: |p| p.gain_scale,
        file: |s| s.controller.gain_scale.as_ref()),
    scalar!("controller.setpoint_x1_m", Scalar, "m", "x'_1d", default: Some(0.0), bound: Finite,
        prototype: Yes, at: |p| p.setpoint[0], file: |s| s.controller.setpoint_x1_m.as_ref()),
    scalar!("controller.setpoint_x2_m", Scalar, "m", "x'_2d", default: Some(0.0), bound: Finite,
        prototype: Yes, at: |p| p.setpoint[1], file: |s| s.controller.setpoint_x2_m.as_ref()),
    scalar!("controller.setpoint_phi_rad", Scalar, "rad", "φ'_d", default: Some(0.0), bound: Finite,
        prototype: Yes, at: |p| p.setpoint[2], file: |s| s.controller.setpoint_phi_rad.as_ref()),
    optional!("thrusters.max_thrust_n", "N",
        "Per-thruster maximum thrust on the declared side, if any", bound: Positive,
        prototype: Yes, at: |p| p.max_thrust_n, file: |s| s.thrusters.max_thrust_n.as_ref()),
    disturbance!("disturbance.force_x_n", "N", "F'_x", bound: Finite, at: |p| p.disturbance[0],
        key: force_x_n),
    disturbance!("disturbance.force_y_n", "N", "F'_y", bound: Finite, at: |p| p.disturbance[1],
        key: force_y_n),
    disturbance!("disturbance.torque_z_n_m", "N·m", "T'_z", bound: Finite, at: |p| p.disturbance[2],
        key: torque_z_n_m),
    disturbance!("disturbance.start_s", "s", "Pulse start", bound: Free,
        at: |p| p.disturbance_start_s, key: start_s),
    scalar!("disturbance.duration_s", Scalar, "s", "Pulse duration", default: Some(0.0),
        bound: Free, prototype: Yes, at: |p| p.disturbance_duration_s,
        file: |s| s.disturbance.as_ref().map(|d| &d.duration_s)),
    scalar!("sim.duration_s", Scalar, "s", "Simulated prototype time", default: None, bound: Free,
        prototype: Yes, at: |p| p.duration_s, file: |s| Some(&s.sim.duration_s)),
    scalar!("sim.step_s", Scalar, "s", "RK4 step h'; must divide the control period",
        default: None, bound: Free, prototype: Yes, at: |p| p.step_s,
        file: |s| Some(&s.sim.step_s)),
    scalar!("sim.divergence_bound", Scalar, "m or rad",
        "|x|, |y|, |x_i| or |φ| past which a run is `diverged`", default: Some(1.0e3),
        bound: Positive, prototype: Yes, at: |p| p.divergence_bound,
        file: |s| s.sim.divergence_bound.as_ref()),
    optional!("model.period_s", "s", "Model control period Ts instead of λ_t·Ts'", bound: Free,
        prototype: No, at: |p| p.model.period_s,
        file: |s| s.model.as_ref().and_then(|m| m.period_s.as_ref()), built: true),
    gain!(model "model.kp_x", 0, 0, "N/m", "K_px instead of the law's", kp_x),
    gain!(model "model.ki_x", 1, 0, "N/(m·s)", "K_ix instead of the law's", ki_x),
    gain!(model "model.kd_x", 2, 0, "N·s/m", "K_dx instead of the law's", kd_x),
    gain!(model "model.kp_y", 0, 1, "N/m", "K_py instead of the law's", kp_y),
    gain!(model "model.ki_y", 1, 1, "N/(m·s)", "K_iy instead of the law's", ki_y),
    gain!(model "model.kd_y", 2, 1, "N·s/m", "K_dy instead of the law's", kd_y),
    gain!(model "model.kp_phi", 0, 2, "N·m/rad", "K_pφ instead of the law's", kp_phi),
    gain!(model "model.ki_phi", 1, 2, "N·m/(rad·s)", "K_iφ instead of the law's", ki_phi),
    gain!(model "model.kd_phi", 2, 2, "N·m·s/rad", "K_dφ instead of the law's", kd_phi),
    ParamDef {
        path: "noise.seed",
        kind: Kind::Seed,
        unit: "1",
        doc: "The run's noise seed",
        default: Some(0.0),
        spec: None,
        get: |p| Some(Value::Num(p.noise_seed as f64)),
        set: |p, v| {
            let v = num("noise.seed", v)?;
            if !(v.fract() == 0.0 && v >= 0.0 && v < 2f64.powi(53)) {
                return Err(format!("noise.seed must be a whole number ≥ 0, got {v}"));
            }
            p.noise_seed = v as u64;
            Ok(())
        },
        bound: Bound::Free,
        prototype: Prototype::No,
        built: false,
    },
    ParamDef {
        path: "noise.pairing",
        kind: Kind::Word(words_of::<crate::noise::Pairing>),
        unit: "",
        doc: "`homologous` (the default: the model's noise is the prototype's realisation in nondimensional time) or `independent`",
        default: None,
        spec: None,
        get: |p| Some(word_value(p.noise_pairing)),
        set: |p, v| {
            let w = word("noise.pairing", words_of::<crate::noise::Pairing>(), v)?;
            p.noise_pairing = parse_word("noise.pairing", w)?;
            Ok(())
        },
        bound: Bound::Free,
        prototype: Prototype::No,
        built: false,
    },
    ParamDef {
        path: "testbed.fidelity",
        kind: Kind::Word(words_of::<crate::testbed::Fidelity>),
        unit: "",
        doc: "`ideal` (eqs. 14/16, the default) or `physical` (the Lagrangian model)",
        default: None,
        spec: None,
        get: |p| p.testbed.map(|t| word_value(t.fidelity)),
        set: |p, v| {
            let t = testbed(p, "testbed.fidelity")?;
            let w = word(
                "testbed.fidelity",
                words_of::<crate::testbed::Fidelity>(),
                v,
            )?;
            t.fidelity = parse_word("testbed.fidelity", w)?;
            Ok(())
        },
        bound: Bound::Free,
        prototype: Prototype::No,
        built: false,
    },
    testbed!("testbed.pendulum_mass_kg", "kg", "m_i, each pendulum's mass", default: None,
        field: pendulum_mass_kg, file: |s| s.testbed.as_ref().map(|t| &t.pendulum_mass_kg), built: true),
    testbed!("testbed.com_distance_m", "m", "e_i, shaft to centre of mass", default: None,
        field: com_distance_m, file: |s| s.testbed.as_ref().map(|t| &t.com_distance_m), built: true),
    testbed!("testbed.bar_length_m", "m", "Length of the uniform bar; a bar hinged at its end is 2 e_i long", default: None,
        field: bar_length_m, file: |s| s.testbed.as_ref().map(|t| &t.bar_length_m), built: true),
    testbed!("testbed.gravity_m_per_s2", "m/s²", "g",
        default: Some(crate::plant::STANDARD_GRAVITY_M_PER_S2), field: gravity_m_per_s2,
        file: |s| s.testbed.as_ref().and_then(|t| t.gravity_m_per_s2.as_ref())),
    testbed!("testbed.stiffness_error_ppm", "ppm of m_i g e_i",
        "Offset of each shaft stiffness k_i from its design value", default: Some(0.0),
        field: stiffness_error_ppm,
        file: |s| s .testbed .as_ref() .and_then(|t| t.stiffness_error_ppm.as_ref()), built: true),
    testbed!("testbed.stiffness_error_ppm_1", "ppm of m_1 g e_1",
        "Pendulum 1's own offset of k_1, added to testbed.stiffness_error_ppm", default: Some(0.0),
        field: stiffness_error_ppm_each[0],
        file: |s| s.testbed.as_ref().and_then(|t| t.stiffness_error_ppm_1.as_ref()), built: true),
    testbed!("testbed.stiffness_error_ppm_2", "ppm of m_2 g e_2",
        "Pendulum 2's own offset of k_2, added to testbed.stiffness_error_ppm", default: Some(0.0),
        field: stiffness_error_ppm_each[1],
        file: |s| s.testbed.as_ref().and_then(|t| t.stiffness_error_ppm_2.as_ref()), built: true),
    testbed!("testbed.thrust_efficiency", "1",
        "η, the model's delivered thrust over the commanded, as built", default: Some(1.0),
        field: thrust_efficiency,
        file: |s| s.testbed.as_ref().and_then(|t| t.thrust_efficiency.as_ref()), built: true),
    testbed!("testbed.sensor_delay_s", "s",
        "Delay of the model's x_1, x_2, φ sensors, model time; ≥ 0 and at most the duration",
        default: Some(0.0), field: sensor_delay_s,
        file: |s| s.testbed.as_ref().and_then(|t| t.sensor_delay_s.as_ref()), built: true),
    testbed!("testbed.damping_n_s_per_m", "N·s/m", "Translational air-bearing damping b_x = b_y",
        default: Some(0.0), field: damping_n_s_per_m,
        file: |s| s .testbed .as_ref() .and_then(|t| t.damping_n_s_per_m.as_ref()), built: true),
    testbed!("testbed.damping_rot_n_m_s_per_rad", "N·m·s/rad", "Rotational air-bearing damping b_φ",
        default: Some(0.0), field: damping_rot_n_m_s_per_rad,
        file: |s| s .testbed .as_ref() .and_then(|t| t.damping_rot_n_m_s_per_rad.as_ref()), built: true),
];

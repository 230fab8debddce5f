//! Facility design constraints on the basic factors (section 3.3.1, eqs. 40–47).
//!
//! A ground facility bounds the scale model it can hold: the float surface bounds the
//! platform's excursion (eq. 41, λ_x), the air bearing its mass (eq. 42, λ_M), the pendulum
//! its test-mass excursion (eq. 43, λ_x1) and the actuators its acceleration (eq. 47, a
//! lower bound on λ_t that grows with λ_M·λ_x). Eq. (40) fixes λ_x when the simulator's
//! size is given. This module turns a [`DesignSpec`] into admissible intervals and checks
//! factor sets, or a campaign's, against them; it does no I/O.
//!
//! The file format (`dfsim design FILE`), every value in SI units:
//! ```toml
//! [facility]
//! float_surface_m = 2.0            # d_float, eq. (41)
//! bearing_capacity_kg = 150.0      # M_max, eq. (42)
//! pendulum_max_rotation_rad = 0.01 # θ_max, eq. (43)
//! monitoring_distance_m = 0.5      # L_i, eq. (43)
//! max_actuator_force_n = 0.1       # F_max, eq. (45)
//! simulator_size_m = 0.8           # d_simulator, eq. (40); optional
//!
//! [prototype]
//! max_displacement_m = 2.0         # max(Δx'_max, Δy'_max), eq. (41)
//! max_tm_displacement_m = 0.004    # d'_max, eq. (43)
//! max_control_force_n = 0.01       # F'_cmax, eq. (44)
//! mass_kg = 500.0                  # M', eq. (42)
//! size_m = 3.2                     # d'_sc, eq. (40)
//! ```

use serde::{Deserialize, Serialize};

use crate::campaign::Campaign;
use crate::scaling::Factors;

/// The ground facility's limits (section 3.3.1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Facility {
    /// d_float: range of the float surface the platform moves on (m), eq. (41).
    pub float_surface_m: f64,
    /// M_max: largest mass the air bearings carry (kg), eq. (42).
    pub bearing_capacity_kg: f64,
    /// θ_max: the pendulum rotates within [−θ_max, θ_max] (rad), eq. (43).
    pub pendulum_max_rotation_rad: f64,
    /// L_i: distance from the pendulum shaft to the monitoring point (m), eq. (43).
    pub monitoring_distance_m: f64,
    /// F_max: largest force the platform's actuators give (N), eq. (45).
    pub max_actuator_force_n: f64,
    /// d_simulator: size of the designed testbed (m); when given, eq. (40) fixes
    /// λ_x = d_simulator / d'_sc. Optional: without it λ_x is only bounded by eq. (41).
    #[serde(default)]
    pub simulator_size_m: Option<f64>,
}

/// The ranges of the space prototype that the model must reproduce (section 3.3.1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PrototypeRanges {
    /// max(Δx'_max, Δy'_max): largest displacement of the satellite (m), eq. (41).
    pub max_displacement_m: f64,
    /// d'_max: largest test-mass displacement on its sensitive axis (m), eq. (43).
    pub max_tm_displacement_m: f64,
    /// F'_cmax: largest control force of the prototype (N), eq. (44).
    pub max_control_force_n: f64,
    /// M': satellite mass (kg), eq. (42).
    pub mass_kg: f64,
    /// d'_sc: satellite size (m), eq. (40).
    pub size_m: f64,
}

/// A design file: `[facility]` and `[prototype]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSpec {
    /// The facility.
    pub facility: Facility,
    /// The prototype's ranges.
    pub prototype: PrototypeRanges,
}

/// A design file that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// Not TOML, or not the expected tables and keys.
    #[error("{file}:{line}:{col}: {message}")]
    Parse {
        /// The file as named.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
        /// What is wrong.
        message: String,
    },
    /// A size, mass, angle or force that is not a finite positive number.
    #[error("{file}: {field} = {value} must be finite and > 0 ({unit})")]
    NotPositive {
        /// The file as named.
        file: String,
        /// The key, e.g. `facility.float_surface_m`.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Its unit.
        unit: &'static str,
    },
}

impl DesignSpec {
    /// Parses and checks a design file; `file` is only used in messages.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, DesignError> {
        let spec: DesignSpec = toml::from_str(text).map_err(|e| {
            let offset = e.span().map_or(text.len(), |s| s.start.min(text.len()));
            let before = &text[..offset];
            let line = before.matches('\n').count() + 1;
            let start = before.rfind('\n').map_or(0, |i| i + 1);
            DesignError::Parse {
                file: file.into(),
                line,
                col: text[start..offset].chars().count() + 1,
                message: e.message().trim_end().into(),
            }
        })?;
        let (f, p) = (&spec.facility, &spec.prototype);
        let fields = [
            ("facility.float_surface_m", f.float_surface_m, "m"),
            ("facility.bearing_capacity_kg", f.bearing_capacity_kg, "kg"),
            (
                "facility.pendulum_max_rotation_rad",
                f.pendulum_max_rotation_rad,
                "rad",
            ),
            (
                "facility.monitoring_distance_m",
                f.monitoring_distance_m,
                "m",
            ),
            ("facility.max_actuator_force_n", f.max_actuator_force_n, "N"),
            (
                "facility.simulator_size_m",
                f.simulator_size_m.unwrap_or(1.0),
                "m",
            ),
            ("prototype.max_displacement_m", p.max_displacement_m, "m"),
            (
                "prototype.max_tm_displacement_m",
                p.max_tm_displacement_m,
                "m",
            ),
            ("prototype.max_control_force_n", p.max_control_force_n, "N"),
            ("prototype.mass_kg", p.mass_kg, "kg"),
            ("prototype.size_m", p.size_m, "m"),
        ];
        for (field, value, unit) in fields {
            if !(value.is_finite() && value > 0.0) {
                return Err(DesignError::NotPositive {
                    file: file.into(),
                    field,
                    value,
                    unit,
                });
            }
        }
        Ok(spec)
    }

    /// Eq. (41): λ_x ≤ d_float / max(Δx'_max, Δy'_max).
    pub fn lambda_x_max(&self) -> f64 {
        self.facility.float_surface_m / self.prototype.max_displacement_m
    }

    /// Eq. (40): λ_x = d_simulator / d'_sc, when the simulator size is given.
    pub fn lambda_x_from_size(&self) -> Option<f64> {
        self.facility
            .simulator_size_m
            .map(|d| d / self.prototype.size_m)
    }

    /// Eq. (42): λ_M ≤ M_max / M'.
    pub fn lambda_m_max(&self) -> f64 {
        self.facility.bearing_capacity_kg / self.prototype.mass_kg
    }

    /// Eq. (43): λ_x1 ≤ L_i θ_max / d'_max.
    pub fn lambda_x1_max(&self) -> f64 {
        self.facility.monitoring_distance_m * self.facility.pendulum_max_rotation_rad
            / self.prototype.max_tm_displacement_m
    }

    /// Eq. (47): λ_t ≥ √(λ_M λ_x F'_cmax / F_max), the smallest time factor at which the
    /// facility's actuators reproduce the prototype's largest acceleration (eqs. 44–46).
    pub fn lambda_t_min(&self, lambda_m: f64, lambda_x: f64) -> f64 {
        (lambda_m * lambda_x * self.prototype.max_control_force_n
            / self.facility.max_actuator_force_n)
            .sqrt()
    }

    /// The admissible range of each basic factor.
    pub fn admissible(&self) -> Admissible {
        let x_max = self.lambda_x_max();
        let lambda_x = match self.lambda_x_from_size() {
            Some(p) => Interval {
                min: p,
                min_inclusive: true,
                max: Some(x_max.min(p)),
            },
            None => Interval::up_to(x_max),
        };
        let lambda_m = Interval::up_to(self.lambda_m_max());
        let lambda_x1 = Interval::up_to(self.lambda_x1_max());
        // Section 4.2: λ_x1 = λ_x, so one length factor must satisfy both bounds.
        let common_length = Interval {
            min: lambda_x.min,
            min_inclusive: lambda_x.min_inclusive,
            max: Some(
                lambda_x
                    .max
                    .unwrap_or(f64::INFINITY)
                    .min(self.lambda_x1_max()),
            ),
        };
        // The bound of eq. (47) at the largest admissible λ_M and λ_x holds for them all.
        let x_top = lambda_x.max.unwrap_or(x_max);
        let lambda_t = Interval {
            min: self.lambda_t_min(self.lambda_m_max(), x_top),
            min_inclusive: true,
            max: None,
        };
        Admissible {
            lambda_m,
            lambda_x,
            lambda_x1,
            lambda_t,
            common_length,
        }
    }

    /// The bounds one factor set breaks; empty when the facility can hold this model.
    pub fn check(&self, f: &Factors) -> Vec<Violation> {
        let mut out = Vec::new();
        let mut push = |factor: &'static str, equation: &'static str, value, bound, upper| {
            let broken = if upper { value > bound } else { value < bound };
            if broken {
                out.push(Violation {
                    factor,
                    equation,
                    value,
                    bound,
                    bound_is_upper: upper,
                    factors: *f,
                });
            }
        };
        push("λ_x", "eq. (41)", f.lambda_x, self.lambda_x_max(), true);
        if let Some(p) = self.lambda_x_from_size() {
            // Eq. (40) is an equality: a λ_x either side of it breaks it.
            if (f.lambda_x / p - 1.0).abs() > 1e-12 {
                push("λ_x", "eq. (40)", f.lambda_x, p, f.lambda_x > p);
            }
        }
        push("λ_M", "eq. (42)", f.lambda_m, self.lambda_m_max(), true);
        push("λ_x1", "eq. (43)", f.lambda_x1, self.lambda_x1_max(), true);
        let t_min = self.lambda_t_min(f.lambda_m, f.lambda_x);
        push("λ_t", "eq. (47)", f.lambda_t, t_min, false);
        out
    }

    /// Checks every factor set of a campaign: the base factors with each combination of
    /// the values of its `scaling.*` axes (other axes do not change the factors).
    ///
    /// Returns one entry per (factor, equation) broken, with the number of factor sets
    /// breaking it and the worst of them (largest excess over the bound).
    pub fn check_campaign(&self, campaign: &Campaign) -> Vec<CampaignViolation> {
        let axes: Vec<_> = campaign
            .axes()
            .iter()
            // Drawn axes have no list; scale factors are never drawn.
            .filter(|a| a.param.starts_with("scaling.") && !a.values.is_empty())
            .collect();
        let base = campaign.base().lambda;
        let total: u64 = axes
            .iter()
            .fold(1u64, |t, a| t.saturating_mul(a.values.len()));
        let mut out: Vec<CampaignViolation> = Vec::new();
        for k in 0..total {
            let mut lambda = base;
            let mut rest = k;
            for a in axes.iter().rev() {
                // scaling.* paths take numbers; the campaign refuses words there.
                let crate::campaign::Value::Num(v) = a.values.get(rest % a.values.len()) else {
                    unreachable!("scaling axes hold numbers")
                };
                rest /= a.values.len();
                let i = ["scaling.lambda_m", "scaling.lambda_x", "scaling.lambda_x1"]
                    .iter()
                    .position(|p| *p == a.param)
                    .unwrap_or(3);
                lambda[i] = v;
            }
            let Ok(f) = Factors::new(lambda[0], lambda[1], lambda[2], lambda[3]) else {
                continue;
            };
            for v in self.check(&f) {
                match out
                    .iter_mut()
                    .find(|c| c.worst.factor == v.factor && c.worst.equation == v.equation)
                {
                    Some(c) => {
                        c.factor_sets += 1;
                        if v.excess() > c.worst.excess() {
                            c.worst = v;
                        }
                    }
                    None => out.push(CampaignViolation {
                        factor_sets: 1,
                        worst: v,
                    }),
                }
            }
        }
        out
    }
}

/// A range of admissible values of one factor: `min` (exclusive when 0) to `max`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// Lower end.
    pub min: f64,
    /// Whether `min` itself is admissible (false for the open end at 0).
    pub min_inclusive: bool,
    /// Upper end, inclusive; `None` when unbounded.
    pub max: Option<f64>,
}

impl Interval {
    fn up_to(max: f64) -> Self {
        Interval {
            min: 0.0,
            min_inclusive: false,
            max: Some(max),
        }
    }

    /// True when no value is admissible (eq. 40's λ_x beyond eq. 41's bound).
    pub fn is_empty(&self) -> bool {
        self.max.is_some_and(|m| m < self.min)
    }

    /// Whether `v` lies in the interval.
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.min_inclusive {
            v >= self.min
        } else {
            v > self.min
        };
        above && self.max.is_none_or(|m| v <= m)
    }
}

/// The admissible range of each basic factor for one facility and prototype.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Admissible {
    /// λ_M, eq. (42).
    pub lambda_m: Interval,
    /// λ_x, eq. (41), a single point when eq. (40) applies.
    pub lambda_x: Interval,
    /// λ_x1, eq. (43).
    pub lambda_x1: Interval,
    /// λ_t, eq. (47) at the largest admissible λ_M·λ_x: any λ_t in it suits every
    /// admissible λ_M and λ_x; smaller models admit smaller λ_t
    /// ([`DesignSpec::lambda_t_min`]).
    pub lambda_t: Interval,
    /// The common value of λ_x = λ_x1 (section 4.2): both length bounds at once.
    pub common_length: Interval,
}

impl Admissible {
    /// True when some factor set meets every bound.
    pub fn is_feasible(&self) -> bool {
        !self.lambda_x.is_empty() && !self.common_length.is_empty()
    }
}

/// One bound that a factor set breaks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Violation {
    /// `λ_x`, `λ_M`, `λ_x1` or `λ_t`.
    pub factor: &'static str,
    /// The bound's equation, e.g. `eq. (47)`.
    pub equation: &'static str,
    /// The factor's value.
    pub value: f64,
    /// The bound it breaks.
    pub bound: f64,
    /// True for an upper bound (`value > bound`), false for a lower one.
    pub bound_is_upper: bool,
    /// The whole factor set.
    #[serde(serialize_with = "ser_factors")]
    pub factors: Factors,
}

fn ser_factors<S: serde::Serializer>(f: &Factors, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeStruct;
    let mut st = s.serialize_struct("Factors", 4)?;
    st.serialize_field("lambda_m", &f.lambda_m)?;
    st.serialize_field("lambda_x", &f.lambda_x)?;
    st.serialize_field("lambda_x1", &f.lambda_x1)?;
    st.serialize_field("lambda_t", &f.lambda_t)?;
    st.end()
}

impl Violation {
    /// How far past the bound, as a ratio ≥ 1 (value/bound for an upper bound).
    pub fn excess(&self) -> f64 {
        if self.bound_is_upper {
            self.value / self.bound
        } else {
            self.bound / self.value
        }
    }
}

/// A bound broken by some of a campaign's factor sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CampaignViolation {
    /// How many distinct factor sets break it.
    pub factor_sets: usize,
    /// The one that breaks it most.
    pub worst: Violation,
}

/// The result of `dfsim design`: the admissible ranges and, with a campaign, its breaches.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignReport {
    /// The inputs.
    pub spec: DesignSpec,
    /// The admissible ranges.
    pub admissible: Admissible,
    /// The campaign checked, if any.
    pub campaign: Option<String>,
    /// Its breaches (empty without a campaign).
    pub violations: Vec<CampaignViolation>,
}

impl DesignReport {
    /// The ranges of `spec`, and the breaches of `campaign` if one is given.
    pub fn new(spec: &DesignSpec, campaign: Option<&Campaign>) -> Self {
        DesignReport {
            spec: *spec,
            admissible: spec.admissible(),
            campaign: campaign.map(|c| c.name.clone()),
            violations: campaign.map_or_else(Vec::new, |c| spec.check_campaign(c)),
        }
    }

    /// True when the facility admits a model and the campaign (if any) stays inside.
    pub fn is_ok(&self) -> bool {
        self.admissible.is_feasible() && self.violations.is_empty()
    }

    /// The ranges, one line per factor, then the campaign's breaches.
    pub fn to_text(&self) -> String {
        use super::render::num;
        use core::fmt::Write as _;
        let iv = |i: &Interval| {
            if i.is_empty() {
                return "empty".to_string();
            }
            let lo = if i.min_inclusive { "[" } else { "(" };
            match i.max {
                Some(m) if m == i.min => format!("= {}", num(m)),
                Some(m) => format!("{lo}{}, {}]", num(i.min), num(m)),
                None => format!("{lo}{}, ∞)", num(i.min)),
            }
        };
        let a = &self.admissible;
        let mut out = String::from("admissible basic factors (section 3.3.1):\n");
        let x_eq = if self.spec.facility.simulator_size_m.is_some() {
            "eqs. (40), (41)"
        } else {
            "eq. (41)"
        };
        let rows = [
            ("λ_M", a.lambda_m, "eq. (42)  λ_M ≤ M_max/M'"),
            ("λ_x", a.lambda_x, x_eq),
            ("λ_x1", a.lambda_x1, "eq. (43)  λ_x1 ≤ L_i·θ_max/d'_max"),
            (
                "λ_t",
                a.lambda_t,
                "eq. (47)  λ_t ≥ √(λ_M·λ_x·F'_cmax/F_max), at the largest λ_M, λ_x",
            ),
            (
                "λ_x = λ_x1",
                a.common_length,
                "section 4.2 with eqs. (41), (43)",
            ),
        ];
        for (name, i, why) in rows {
            let _ = writeln!(out, "  {name:<11}{:<28}{why}", iv(&i));
        }
        if !a.is_feasible() {
            out.push_str("the facility cannot hold this prototype's scale model\n");
        }
        if let Some(c) = &self.campaign {
            if self.violations.is_empty() {
                let _ = writeln!(out, "campaign '{c}': every factor set is admissible");
            } else {
                let _ = writeln!(out, "campaign '{c}': factors outside the facility's range:");
                for v in &self.violations {
                    let w = &v.worst;
                    let f = &w.factors;
                    let _ = writeln!(
                        out,
                        "  {} = {} {} {} ({}), in {} factor set{}; worst at λ_M = {}, \
                         λ_x = {}, λ_x1 = {}, λ_t = {}",
                        w.factor,
                        num(w.value),
                        if w.bound_is_upper { ">" } else { "<" },
                        num(w.bound),
                        w.equation,
                        v.factor_sets,
                        if v.factor_sets == 1 { "" } else { "s" },
                        num(f.lambda_m),
                        num(f.lambda_x),
                        num(f.lambda_x1),
                        num(f.lambda_t)
                    );
                }
            }
        }
        out
    }

    /// The report as pretty JSON (an unbounded end is `null`).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a design report always serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(sim_size: Option<f64>) -> DesignSpec {
        DesignSpec {
            facility: Facility {
                float_surface_m: 2.0,
                bearing_capacity_kg: 150.0,
                pendulum_max_rotation_rad: 0.01,
                monitoring_distance_m: 0.5,
                max_actuator_force_n: 0.1,
                simulator_size_m: sim_size,
            },
            prototype: PrototypeRanges {
                max_displacement_m: 4.0,
                max_tm_displacement_m: 0.004,
                max_control_force_n: 0.01,
                mass_kg: 500.0,
                size_m: 3.2,
            },
        }
    }

    #[test]
    fn bounds_of_eqs_41_to_47() {
        let s = spec(None);
        assert_eq!(s.lambda_x_max(), 0.5); // 2 / 4
        assert_eq!(s.lambda_m_max(), 0.3); // 150 / 500
        assert!((s.lambda_x1_max() - 1.25).abs() < 1e-15); // 0.5·0.01 / 0.004
        // √(0.2·0.25·0.01/0.1) = √0.005
        assert!((s.lambda_t_min(0.2, 0.25) - 0.005f64.sqrt()).abs() < 1e-15);
        let a = s.admissible();
        assert_eq!(a.common_length.max, Some(0.5));
        assert!((a.lambda_t.min - (0.3 * 0.5 * 0.1f64).sqrt()).abs() < 1e-15);
        assert!(a.is_feasible());
        // The paper's Group 2 (λ_t = 0.1) is admissible; λ_t = 0.01 is too fast for F_max.
        assert!(s.check(&crate::dimensions::PAPER_GROUP2).is_empty());
        let fast = Factors::new(0.2, 0.25, 0.25, 0.01).unwrap();
        let v = s.check(&fast);
        assert_eq!(v.len(), 1);
        assert_eq!((v[0].factor, v[0].equation), ("λ_t", "eq. (47)"));
    }

    #[test]
    fn eq40_fixes_lambda_x() {
        let s = spec(Some(0.8));
        let a = s.admissible();
        assert_eq!((a.lambda_x.min, a.lambda_x.max), (0.25, Some(0.25)));
        let v = s.check(&Factors::new(0.2, 0.3, 0.3, 1.0).unwrap());
        assert!(v.iter().any(|v| v.equation == "eq. (40)"));
        // A simulator bigger than the float surface allows: no admissible λ_x.
        assert!(!spec(Some(3.2)).admissible().is_feasible());
    }

    #[test]
    fn malformed_files_are_refused() {
        let good = "[facility]\nfloat_surface_m = 2.0\nbearing_capacity_kg = 150.0\n\
            pendulum_max_rotation_rad = 0.01\nmonitoring_distance_m = 0.5\n\
            max_actuator_force_n = 0.1\n[prototype]\nmax_displacement_m = 4.0\n\
            max_tm_displacement_m = 0.004\nmax_control_force_n = 0.01\nmass_kg = 500.0\n\
            size_m = 3.2\n";
        assert_eq!(DesignSpec::from_toml(good, "f.toml").unwrap(), spec(None));
        let unknown = good.replace("size_m = 3.2", "size_m = 3.2\ncolour = 1.0");
        assert!(matches!(
            DesignSpec::from_toml(&unknown, "f.toml"),
            Err(DesignError::Parse { line: 13, .. })
        ));
        let negative = good.replace("mass_kg = 500.0", "mass_kg = -1.0");
        assert!(matches!(
            DesignSpec::from_toml(&negative, "f.toml"),
            Err(DesignError::NotPositive {
                field: "prototype.mass_kg",
                ..
            })
        ));
    }
}

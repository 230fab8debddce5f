//! The flat numeric parameter set of one run, addressable by path.
//!
//! Grid axes (and later `--set`) name a scalar by its path, e.g. `scaling.lambda_t`.
//! The paths mirror the TOML keys. Setting goes through one `match`, so an axis costs a
//! string compare at expansion, never a re-parse of the file.

use crate::controller::{PidGains, sensor_inverse};
use crate::plant::{Plant, TestMass};
use crate::scaling::Factors;
use crate::scenario::{Pulse, Scenario};
pub use crate::testbed::TestbedSetup;

/// Test-mass parameters of the prototype, as declared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TmParams {
    /// m'_i (kg).
    pub mass_kg: f64,
    /// K'_i (s⁻²).
    pub stiffness_per_s2: f64,
    /// x'_pi (m).
    pub x_m: f64,
    /// y'_pi (m).
    pub y_m: f64,
    /// φ'_i (deg).
    pub axis_angle_deg: f64,
}

/// Explicit model-side values (each `None` follows the laws).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ModelOverrides {
    /// Ts (s).
    pub period_s: Option<f64>,
    /// [kp, ki, kd][axis x, y, φ].
    pub gains: [[Option<f64>; 3]; 3],
    /// Copy the prototype's gains to the model unscaled.
    pub unscaled_gains: bool,
}

/// Every scalar a run can vary, in declared (prototype) units.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// λ_M, λ_x, λ_x1, λ_t.
    pub lambda: [f64; 4],
    /// M' (kg).
    pub mass_kg: f64,
    /// I'_z (kg·m²).
    pub inertia_kg_m2: f64,
    /// The two test masses.
    pub tm: [TmParams; 2],
    /// Ts' (s).
    pub period_s: f64,
    /// [kp, ki, kd][axis x, y, φ], prototype.
    pub gains: [[f64; 3]; 3],
    /// Multiplies every prototype gain.
    pub gain_scale: f64,
    /// (x'_1d m, x'_2d m, φ'_d rad).
    pub setpoint: [f64; 3],
    /// Maximum thrust on the declared thruster side (N).
    pub max_thrust_n: Option<f64>,
    /// The thrusters (and `max_thrust_n`) are declared on the model side.
    pub thrusters_on_model: bool,
    /// (F'_x N, F'_y N, T'_z N·m).
    pub disturbance: [f64; 3],
    /// Pulse start (s).
    pub disturbance_start_s: f64,
    /// Pulse duration (s).
    pub disturbance_duration_s: f64,
    /// Prototype duration (s).
    pub duration_s: f64,
    /// Prototype RK4 step (s).
    pub step_s: f64,
    /// Divergence bound (m or rad).
    pub divergence_bound: f64,
    /// Model-side overrides.
    pub model: ModelOverrides,
    /// The run's noise seed.
    pub noise_seed: u64,
    /// How model noise relates to prototype noise.
    pub noise_pairing: crate::noise::Pairing,
    /// The physical testbed's parameters, when the campaign declares `[testbed]`.
    pub testbed: Option<TestbedParams>,
}

impl Params {
    /// A hash of the parameters a run's prototype can depend on: all but the model's own
    /// (λ_M, λ_t, the model overrides, the testbed) and the noise. λ_x and λ_x1 are kept,
    /// since the prototype's thrusters follow λ_x when they are declared on the model, and
    /// so are λ_M and λ_t when a declared maximum thrust is seen through the laws too.
    ///
    /// The engine only schedules runs with equal hashes together (`engine::batch`): whether a
    /// prototype is shared is decided on its exact bits (`sim::lanes`), so a collision, or
    /// a hash that separates runs sharing a prototype, costs time and never changes a
    /// result.
    pub fn prototype_hash(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::hash::DefaultHasher::new();
        let mut put = |v: f64| v.to_bits().hash(&mut h);
        let lambda = if self.thrusters_on_model && self.max_thrust_n.is_some() {
            &self.lambda[..]
        } else {
            &self.lambda[1..3]
        };
        lambda.iter().copied().for_each(&mut put);
        [
            self.mass_kg,
            self.inertia_kg_m2,
            self.period_s,
            self.gain_scale,
        ]
        .into_iter()
        .for_each(&mut put);
        for t in &self.tm {
            [
                t.mass_kg,
                t.stiffness_per_s2,
                t.x_m,
                t.y_m,
                t.axis_angle_deg,
            ]
            .into_iter()
            .for_each(&mut put);
        }
        self.gains.iter().flatten().copied().for_each(&mut put);
        self.setpoint.into_iter().for_each(&mut put);
        self.disturbance.into_iter().for_each(&mut put);
        [
            self.max_thrust_n.unwrap_or(f64::NAN),
            self.disturbance_start_s,
            self.disturbance_duration_s,
            self.duration_s,
            self.step_s,
            self.divergence_bound,
        ]
        .into_iter()
        .for_each(&mut put);
        (self.max_thrust_n.is_some(), self.thrusters_on_model).hash(&mut h);
        h.finish()
    }
}

/// The physical testbed's free parameters; k_i, L_i and d_i follow from eqs. (49)/(50).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestbedParams {
    /// Simulate the physical model (true) or the ideal one (false).
    pub physical: bool,
    /// m_i (kg).
    pub pendulum_mass_kg: f64,
    /// e_i (m).
    pub com_distance_m: f64,
    /// Uniform bar length (m).
    pub bar_length_m: f64,
    /// g (m/s²).
    pub gravity_m_per_s2: f64,
    /// k_i offset from the design value, ppm of m_i g e_i.
    pub stiffness_error_ppm: f64,
    /// b_x = b_y (N·s/m).
    pub damping_n_s_per_m: f64,
    /// b_φ (N·m·s/rad).
    pub damping_rot_n_m_s_per_rad: f64,
}

/// The value of one axis point: numbers for most paths, words for a few.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A number.
    Num(f64),
    /// A word.
    Word(String),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Num(v) => write!(f, "{v}"),
            Value::Word(w) => write!(f, "{w}"),
        }
    }
}

/// Paths whose values are words, with the words they take.
pub const WORD_PATHS: &[(&str, &[&str])] = &[
    ("noise.pairing", &["homologous", "independent"]),
    ("testbed.fidelity", &["ideal", "physical"]),
];

/// Every settable path, for error messages and documentation.
pub const PATHS: &[&str] = &[
    "scaling.lambda_m",
    "scaling.lambda_x",
    "scaling.lambda_x1",
    "scaling.lambda_t",
    "prototype.mass_kg",
    "prototype.inertia_kg_m2",
    "prototype.test_mass.mass_kg",
    "prototype.test_mass.stiffness_per_s2",
    "prototype.test_mass.1.mass_kg",
    "prototype.test_mass.1.stiffness_per_s2",
    "prototype.test_mass.1.x_m",
    "prototype.test_mass.1.y_m",
    "prototype.test_mass.1.axis_angle_deg",
    "prototype.test_mass.2.mass_kg",
    "prototype.test_mass.2.stiffness_per_s2",
    "prototype.test_mass.2.x_m",
    "prototype.test_mass.2.y_m",
    "prototype.test_mass.2.axis_angle_deg",
    "controller.period_s",
    "controller.kp_x",
    "controller.ki_x",
    "controller.kd_x",
    "controller.kp_y",
    "controller.ki_y",
    "controller.kd_y",
    "controller.kp_phi",
    "controller.ki_phi",
    "controller.kd_phi",
    "controller.gain_scale",
    "controller.setpoint_x1_m",
    "controller.setpoint_x2_m",
    "controller.setpoint_phi_rad",
    "thrusters.max_thrust_n",
    "disturbance.force_x_n",
    "disturbance.force_y_n",
    "disturbance.torque_z_n_m",
    "disturbance.start_s",
    "disturbance.duration_s",
    "sim.duration_s",
    "sim.step_s",
    "sim.divergence_bound",
    "model.period_s",
    "model.kp_x",
    "model.ki_x",
    "model.kd_x",
    "model.kp_y",
    "model.ki_y",
    "model.kd_y",
    "model.kp_phi",
    "model.ki_phi",
    "model.kd_phi",
    "noise.seed",
    "noise.pairing",
    "testbed.fidelity",
    "testbed.pendulum_mass_kg",
    "testbed.com_distance_m",
    "testbed.bar_length_m",
    "testbed.gravity_m_per_s2",
    "testbed.stiffness_error_ppm",
    "testbed.damping_n_s_per_m",
    "testbed.damping_rot_n_m_s_per_rad",
];

/// A parameter value that cannot make a scenario.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ParamError {
    /// The path of the offending parameter.
    pub path: &'static str,
    /// What is wrong and how to fix it.
    pub message: String,
}

fn gain_index(name: &str) -> Option<(usize, usize)> {
    let (kind, axis) = name.split_once('_')?;
    let k = ["kp", "ki", "kd"].iter().position(|g| *g == kind)?;
    let a = ["x", "y", "phi"].iter().position(|g| *g == axis)?;
    Some((k, a))
}

impl Params {
    /// Sets `path` to `value`, or says why it cannot be: an unknown path, a word for a
    /// numeric path or the reverse, or a seed that is not a whole number.
    pub fn set_value(&mut self, path: &str, value: &Value) -> Result<(), String> {
        if path.starts_with("testbed.") && self.testbed.is_none() {
            return Err(format!("{path} needs a [testbed] table in the campaign"));
        }
        match (path, value) {
            ("testbed.fidelity", Value::Word(w)) => {
                let t = self.testbed.as_mut().expect("checked above");
                t.physical = match w.as_str() {
                    "ideal" => false,
                    "physical" => true,
                    _ => {
                        return Err(format!(
                            "testbed.fidelity is 'ideal' or 'physical', not '{w}'"
                        ));
                    }
                };
                Ok(())
            }
            ("noise.pairing", Value::Word(w)) => {
                self.noise_pairing = match w.as_str() {
                    "homologous" => crate::noise::Pairing::Homologous,
                    "independent" => crate::noise::Pairing::Independent,
                    _ => {
                        return Err(format!(
                            "noise.pairing is 'homologous' or 'independent', not '{w}'"
                        ));
                    }
                };
                Ok(())
            }
            ("noise.seed", Value::Num(v)) => {
                if !(v.fract() == 0.0 && *v >= 0.0 && *v < 2f64.powi(53)) {
                    return Err(format!("noise.seed must be a whole number ≥ 0, got {v}"));
                }
                self.noise_seed = *v as u64;
                Ok(())
            }
            (p, Value::Word(w)) => match WORD_PATHS.iter().find(|(wp, _)| *wp == p) {
                Some(_) => Err(format!("{p} takes a word, not '{w}'")),
                None if PATHS.contains(&p) => {
                    Err(format!("{p} takes a number, not the word '{w}'"))
                }
                None => Err(format!(
                    "unknown parameter path '{p}'; expected one of: {}",
                    PATHS.join(", ")
                )),
            },
            ("testbed.fidelity", Value::Num(v)) => Err(format!(
                "testbed.fidelity takes a word (ideal, physical), not {v}"
            )),
            ("noise.pairing", Value::Num(v)) => Err(format!(
                "noise.pairing takes a word (homologous, independent), not {v}"
            )),
            (p, Value::Num(v)) => {
                if self.set(p, *v) {
                    Ok(())
                } else {
                    Err(format!(
                        "unknown parameter path '{p}'; expected one of: {}",
                        PATHS.join(", ")
                    ))
                }
            }
        }
    }

    /// The value at `path`: `None` for an unknown path, or for one the base leaves unset
    /// (a `model.*` value that follows the laws, no `thrusters.max_thrust_n`).
    pub fn get(&self, path: &str) -> Option<Value> {
        let tm = |t: &TmParams, field: &str| match field {
            "mass_kg" => Some(t.mass_kg),
            "stiffness_per_s2" => Some(t.stiffness_per_s2),
            "x_m" => Some(t.x_m),
            "y_m" => Some(t.y_m),
            "axis_angle_deg" => Some(t.axis_angle_deg),
            _ => None,
        };
        let (head, rest) = path.split_once('.').unwrap_or((path, ""));
        let v = match (head, rest) {
            ("noise", "pairing") => {
                return Some(Value::Word(
                    match self.noise_pairing {
                        crate::noise::Pairing::Homologous => "homologous",
                        crate::noise::Pairing::Independent => "independent",
                    }
                    .into(),
                ));
            }
            ("noise", "seed") => Some(self.noise_seed as f64),
            ("scaling", "lambda_m") => Some(self.lambda[0]),
            ("scaling", "lambda_x") => Some(self.lambda[1]),
            ("scaling", "lambda_x1") => Some(self.lambda[2]),
            ("scaling", "lambda_t") => Some(self.lambda[3]),
            ("prototype", "mass_kg") => Some(self.mass_kg),
            ("prototype", "inertia_kg_m2") => Some(self.inertia_kg_m2),
            ("prototype", r) if r.starts_with("test_mass.") => {
                let r = &r["test_mass.".len()..];
                match r.split_once('.') {
                    Some(("1", f)) => tm(&self.tm[0], f),
                    Some(("2", f)) => tm(&self.tm[1], f),
                    // Both masses: the first one's value stands for the pair.
                    None if r == "mass_kg" || r == "stiffness_per_s2" => tm(&self.tm[0], r),
                    _ => None,
                }
            }
            ("controller", "period_s") => Some(self.period_s),
            ("controller", "gain_scale") => Some(self.gain_scale),
            ("controller", "setpoint_x1_m") => Some(self.setpoint[0]),
            ("controller", "setpoint_x2_m") => Some(self.setpoint[1]),
            ("controller", "setpoint_phi_rad") => Some(self.setpoint[2]),
            ("controller", g) => gain_index(g).map(|(k, a)| self.gains[k][a]),
            ("thrusters", "max_thrust_n") => self.max_thrust_n,
            ("disturbance", "force_x_n") => Some(self.disturbance[0]),
            ("disturbance", "force_y_n") => Some(self.disturbance[1]),
            ("disturbance", "torque_z_n_m") => Some(self.disturbance[2]),
            ("disturbance", "start_s") => Some(self.disturbance_start_s),
            ("disturbance", "duration_s") => Some(self.disturbance_duration_s),
            ("sim", "duration_s") => Some(self.duration_s),
            ("sim", "step_s") => Some(self.step_s),
            ("sim", "divergence_bound") => Some(self.divergence_bound),
            ("model", "period_s") => self.model.period_s,
            ("model", g) => gain_index(g).and_then(|(k, a)| self.model.gains[k][a]),
            _ => None,
        };
        v.map(Value::Num)
    }

    /// The value the scaling laws give the `model.*` parameter at `path` (a gain or the
    /// control period), ignoring any explicit value for it; `None` for another path or
    /// when these parameters make no scenario.
    pub fn law_value(&self, path: &str) -> Option<f64> {
        let field = path.strip_prefix("model.")?;
        let mut q = self.clone();
        q.model.unscaled_gains = false;
        let gain = gain_index(field);
        match gain {
            Some((k, a)) => q.model.gains[k][a] = None,
            None if field == "period_s" => q.model.period_s = None,
            None => return None,
        }
        let (_, model, _) = q.scenarios().ok()?;
        Some(match gain {
            Some((k, a)) => [model.gains.kp, model.gains.ki, model.gains.kd][k][a],
            None => model.control_period_s,
        })
    }

    /// Sets the scalar at `path`; false if no such path exists.
    pub fn set(&mut self, path: &str, v: f64) -> bool {
        let tm_field = |tm: &mut TmParams, field: &str, v: f64| -> bool {
            match field {
                "mass_kg" => tm.mass_kg = v,
                "stiffness_per_s2" => tm.stiffness_per_s2 = v,
                "x_m" => tm.x_m = v,
                "y_m" => tm.y_m = v,
                "axis_angle_deg" => tm.axis_angle_deg = v,
                _ => return false,
            }
            true
        };
        let (head, rest) = path.split_once('.').unwrap_or((path, ""));
        match (head, rest) {
            ("scaling", "lambda_m") => self.lambda[0] = v,
            ("scaling", "lambda_x") => self.lambda[1] = v,
            ("scaling", "lambda_x1") => self.lambda[2] = v,
            ("scaling", "lambda_t") => self.lambda[3] = v,
            ("prototype", "mass_kg") => self.mass_kg = v,
            ("prototype", "inertia_kg_m2") => self.inertia_kg_m2 = v,
            ("prototype", r) if r.starts_with("test_mass.") => {
                let r = &r["test_mass.".len()..];
                return match r.split_once('.') {
                    Some(("1", f)) => tm_field(&mut self.tm[0], f, v),
                    Some(("2", f)) => tm_field(&mut self.tm[1], f, v),
                    None if r == "mass_kg" || r == "stiffness_per_s2" => {
                        tm_field(&mut self.tm[0], r, v) && tm_field(&mut self.tm[1], r, v)
                    }
                    _ => false,
                };
            }
            ("controller", "period_s") => self.period_s = v,
            ("controller", "gain_scale") => self.gain_scale = v,
            ("controller", "setpoint_x1_m") => self.setpoint[0] = v,
            ("controller", "setpoint_x2_m") => self.setpoint[1] = v,
            ("controller", "setpoint_phi_rad") => self.setpoint[2] = v,
            ("controller", g) => match gain_index(g) {
                Some((k, a)) => self.gains[k][a] = v,
                None => return false,
            },
            ("thrusters", "max_thrust_n") => self.max_thrust_n = Some(v),
            ("disturbance", "force_x_n") => self.disturbance[0] = v,
            ("disturbance", "force_y_n") => self.disturbance[1] = v,
            ("disturbance", "torque_z_n_m") => self.disturbance[2] = v,
            ("disturbance", "start_s") => self.disturbance_start_s = v,
            ("disturbance", "duration_s") => self.disturbance_duration_s = v,
            ("sim", "duration_s") => self.duration_s = v,
            ("sim", "step_s") => self.step_s = v,
            ("sim", "divergence_bound") => self.divergence_bound = v,
            ("model", "period_s") => self.model.period_s = Some(v),
            ("model", g) => match gain_index(g) {
                Some((k, a)) => self.model.gains[k][a] = Some(v),
                None => return false,
            },
            ("testbed", f) => {
                let Some(t) = self.testbed.as_mut() else {
                    return false;
                };
                match f {
                    "pendulum_mass_kg" => t.pendulum_mass_kg = v,
                    "com_distance_m" => t.com_distance_m = v,
                    "bar_length_m" => t.bar_length_m = v,
                    "gravity_m_per_s2" => t.gravity_m_per_s2 = v,
                    "stiffness_error_ppm" => t.stiffness_error_ppm = v,
                    "damping_n_s_per_m" => t.damping_n_s_per_m = v,
                    "damping_rot_n_m_s_per_rad" => t.damping_rot_n_m_s_per_rad = v,
                    _ => return false,
                }
            }
            _ => return false,
        }
        true
    }

    /// The basic factors, checked.
    pub fn factors(&self) -> Result<Factors, ParamError> {
        let [m, x, x1, t] = self.lambda;
        Factors::new(m, x, x1, t).map_err(|e| ParamError {
            path: match e.name {
                "lambda_m" => "scaling.lambda_m",
                "lambda_x" => "scaling.lambda_x",
                "lambda_x1" => "scaling.lambda_x1",
                _ => "scaling.lambda_t",
            },
            message: e.to_string(),
        })
    }

    /// The prototype scenario, the model scenario and the factors of this run.
    ///
    /// The model is the prototype scaled by the laws, then the explicit `[model]` values.
    pub fn scenarios(&self) -> Result<(Scenario, Scenario, Factors), ParamError> {
        let f = self.factors()?;
        let err = |path: &'static str, message: String| ParamError { path, message };
        let positive = |path: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(path, format!("must be finite and > 0, got {v}")))
            }
        };
        let finite = |path: &'static str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(err(path, format!("must be finite, got {v}")))
            }
        };
        positive("prototype.mass_kg", self.mass_kg)?;
        positive("prototype.inertia_kg_m2", self.inertia_kg_m2)?;
        const TM: [[&str; 5]; 2] = [
            [
                "prototype.test_mass.1.mass_kg",
                "prototype.test_mass.1.stiffness_per_s2",
                "prototype.test_mass.1.x_m",
                "prototype.test_mass.1.y_m",
                "prototype.test_mass.1.axis_angle_deg",
            ],
            [
                "prototype.test_mass.2.mass_kg",
                "prototype.test_mass.2.stiffness_per_s2",
                "prototype.test_mass.2.x_m",
                "prototype.test_mass.2.y_m",
                "prototype.test_mass.2.axis_angle_deg",
            ],
        ];
        for (t, p) in self.tm.iter().zip(TM) {
            positive(p[0], t.mass_kg)?;
            finite(p[1], t.stiffness_per_s2)?;
            finite(p[2], t.x_m)?;
            finite(p[3], t.y_m)?;
            finite(p[4], t.axis_angle_deg)?;
        }
        positive("controller.gain_scale", self.gain_scale)?;
        for (k, names) in [
            ["controller.kp_x", "controller.kp_y", "controller.kp_phi"],
            ["controller.ki_x", "controller.ki_y", "controller.ki_phi"],
            ["controller.kd_x", "controller.kd_y", "controller.kd_phi"],
        ]
        .iter()
        .enumerate()
        {
            for (a, name) in names.iter().enumerate() {
                finite(name, self.gains[k][a])?;
            }
        }
        for (i, name) in [
            "controller.setpoint_x1_m",
            "controller.setpoint_x2_m",
            "controller.setpoint_phi_rad",
        ]
        .into_iter()
        .enumerate()
        {
            finite(name, self.setpoint[i])?;
        }
        if let Some(t) = self.max_thrust_n {
            positive("thrusters.max_thrust_n", t)?;
        }
        for (i, name) in [
            "disturbance.force_x_n",
            "disturbance.force_y_n",
            "disturbance.torque_z_n_m",
        ]
        .into_iter()
        .enumerate()
        {
            finite(name, self.disturbance[i])?;
        }
        positive("sim.divergence_bound", self.divergence_bound)?;

        let test_mass = |t: &TmParams| {
            let a = t.axis_angle_deg.to_radians();
            TestMass {
                stiffness_per_s2: t.stiffness_per_s2,
                mass_kg: t.mass_kg,
                x_m: t.x_m,
                y_m: t.y_m,
                cos_axis: a.cos(),
                sin_axis: a.sin(),
            }
        };
        let plant = Plant {
            mass_kg: self.mass_kg,
            inertia_kg_m2: self.inertia_kg_m2,
            test_masses: [test_mass(&self.tm[0]), test_mass(&self.tm[1])],
        };
        sensor_inverse(&plant.test_masses)
            .map_err(|e| err("prototype.test_mass.2.axis_angle_deg", e.to_string()))?;
        let g = self.gain_scale;
        let prototype = Scenario {
            plant,
            axis_angle_rad: [
                self.tm[0].axis_angle_deg.to_radians(),
                self.tm[1].axis_angle_deg.to_radians(),
            ],
            gains: PidGains {
                kp: self.gains[0].map(|k| k * g),
                ki: self.gains[1].map(|k| k * g),
                kd: self.gains[2].map(|k| k * g),
            },
            control_period_s: self.period_s,
            setpoint: self.setpoint,
            // A declared model-side maximum is the prototype's times λ_F.
            max_thrust_n: self.max_thrust_n.map(|t| {
                if self.thrusters_on_model {
                    t / f.force()
                } else {
                    t
                }
            }),
            disturbance: Pulse {
                wrench: self.disturbance,
                start_s: self.disturbance_start_s,
                duration_s: self.disturbance_duration_s,
            },
            duration_s: self.duration_s,
            step_s: self.step_s,
        };
        prototype.timing().map_err(|e| {
            let path = match &e {
                crate::scenario::TimingError::NotMultipleOfStep { what, .. }
                | crate::scenario::TimingError::NotPositive { what, .. } => match *what {
                    "control period" => "controller.period_s",
                    "duration" => "sim.duration_s",
                    "integration step" => "sim.step_s",
                    _ => "disturbance.duration_s",
                },
            };
            err(path, e.to_string())
        })?;

        let mut model = prototype.scaled(&f);
        let o = &self.model;
        if o.unscaled_gains {
            model.gains = prototype.gains;
        }
        for (k, set) in [
            &mut model.gains.kp,
            &mut model.gains.ki,
            &mut model.gains.kd,
        ]
        .into_iter()
        .enumerate()
        {
            for (a, slot) in set.iter_mut().enumerate() {
                if let Some(v) = o.gains[k][a] {
                    *slot = v;
                }
            }
        }
        if let Some(p) = o.period_s {
            positive("model.period_s", p)?;
            model.control_period_s = p;
        }
        model
            .timing()
            .map_err(|e| err("model.period_s", e.to_string()))?;
        Ok((prototype, model, f))
    }
}

impl Params {
    /// Checks that this parameter set makes a runnable pair: both scenarios and, when
    /// declared, a buildable testbed.
    pub fn check(&self) -> Result<(), ParamError> {
        let (prototype, model, factors) = self.scenarios()?;
        self.testbed_setup(&prototype, &model, &factors)?;
        Ok(())
    }

    /// Designs the run's pendulums by eqs. (49)/(50) from its factors and the prototype's
    /// test masses, offsets each k_i by the stiffness error, and mounts them where the
    /// model's test masses are (λ_x times the prototype's positions, the same axis angles).
    pub fn testbed_setup(
        &self,
        prototype: &Scenario,
        model: &Scenario,
        factors: &Factors,
    ) -> Result<Option<TestbedSetup>, ParamError> {
        use crate::testbed::{
            BarShape, DesignReport, DesignTarget, PendulumDesign, PendulumGeometry,
            PhysicalTestbed, Platform,
        };
        let Some(t) = self.testbed else {
            return Ok(None);
        };
        let err = |path: &'static str, e: &dyn std::fmt::Display| ParamError {
            path,
            message: e.to_string(),
        };
        let geometry = PendulumGeometry {
            mass_kg: t.pendulum_mass_kg,
            com_distance_m: t.com_distance_m,
            shape: BarShape::UniformBar {
                length_m: t.bar_length_m,
            },
        };
        let mut pendulums = Vec::with_capacity(2);
        let mut targets = Vec::with_capacity(2);
        for i in 0..2 {
            let tm = &prototype.plant.test_masses[i];
            let target = DesignTarget {
                prototype_stiffness_per_s2: tm.stiffness_per_s2,
                prototype_mass_kg: tm.mass_kg,
            };
            let design = PendulumDesign::solve(&geometry, &target, factors, t.gravity_m_per_s2)
                .map_err(|e| err("testbed.pendulum_mass_kg", &e))?;
            let mtm = &model.plant.test_masses[i];
            let mut p = design.pendulum(prototype.axis_angle_rad[i], mtm.x_m, mtm.y_m);
            p.shaft_stiffness_n_m_per_rad +=
                t.stiffness_error_ppm * 1e-6 * design.gravity_stiffness_n_m_per_rad;
            pendulums.push(p);
            targets.push(target);
        }
        let platform = Platform {
            mass_kg: model.plant.mass_kg,
            inertia_kg_m2: model.plant.inertia_kg_m2,
            damping: [
                t.damping_n_s_per_m,
                t.damping_n_s_per_m,
                t.damping_rot_n_m_s_per_rad,
            ],
        };
        let pendulums = [pendulums[0], pendulums[1]];
        let testbed = PhysicalTestbed::new(platform, pendulums, t.gravity_m_per_s2)
            .map_err(|e| err("testbed.pendulum_mass_kg", &e))?;
        let reports = [0, 1]
            .map(|i| DesignReport::of(&pendulums[i], &targets[i], factors, t.gravity_m_per_s2));
        Ok(Some(TestbedSetup {
            physical: t.physical,
            testbed,
            reports,
            mass_ratio: t.pendulum_mass_kg / platform.mass_kg,
        }))
    }
}

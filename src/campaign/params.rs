//! The flat numeric parameter set of one run, addressable by path.
//!
//! Grid axes, `--set`, draws and `[derived]` name a parameter by its path, e.g.
//! `scaling.lambda_t`; the paths mirror the TOML keys. Each path is declared once, in
//! [`super::registry`], and reading or writing one is a table look-up, never a re-parse
//! of the file.

use crate::controller::{PidGains, sensor_inverse};
use crate::plant::{Plant, TestMass};
use crate::scaling::Factors;
use crate::scenario::{Pulse, Scenario};
use crate::testbed::Fidelity;
pub use crate::testbed::TestbedSetup;

use super::registry::{self, Bound, Prototype};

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

/// The physical testbed's free parameters; k_i, L_i and d_i follow from eqs. (49)/(50).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestbedParams {
    /// Simulate the physical model or the ideal one.
    pub fidelity: Fidelity,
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
    /// Per-pendulum k_i offsets added to `stiffness_error_ppm`, ppm of m_i g e_i.
    pub stiffness_error_ppm_each: [f64; 2],
    /// η, delivered over commanded thrust on the model side.
    pub thrust_efficiency: f64,
    /// Model sensor delay (s).
    pub sensor_delay_s: f64,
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

/// The word-at-a-time hash of [`Params::prototype_hash`]: rotate, xor, multiply by an odd
/// constant (FxHash's step). Each step is a bijection of the running value for a given
/// word, and of the word for a given running value, so runs whose hashed values differ in
/// one number never collide. It only groups runs, so
/// speed matters more than resistance to chosen inputs: SipHash was most of the cost of
/// scheduling a run.
#[derive(Default)]
struct HashWords(u64);

impl HashWords {
    fn word(&mut self, w: u64) {
        self.0 = (self.0.rotate_left(5) ^ w).wrapping_mul(0x517c_c1b7_2722_0a95);
    }

    fn bytes(&mut self, b: &[u8]) {
        self.word(b.len() as u64);
        for c in b.chunks(8) {
            let mut w = [0; 8];
            w[..c.len()].copy_from_slice(c);
            self.word(u64::from_le_bytes(w));
        }
    }
}

impl Params {
    /// Sets `path` to `value`, or says why it cannot be: an unknown path, a word for a
    /// numeric path or the reverse, or a seed that is not a whole number.
    pub fn set_value(&mut self, path: &str, value: &Value) -> Result<(), String> {
        let def = registry::find(path).ok_or_else(|| registry::unknown_path(path))?;
        (def.set)(self, value)
    }

    /// The value at `path`: `None` for an unknown path, or for one the base leaves unset
    /// (a `model.*` value that follows the laws, no `thrusters.max_thrust_n`, a
    /// `testbed.*` value without `[testbed]`).
    pub fn get(&self, path: &str) -> Option<Value> {
        registry::find(path).and_then(|d| (d.get)(self))
    }

    /// Sets the scalar at `path`; false if no such numeric path exists here.
    pub fn set(&mut self, path: &str, v: f64) -> bool {
        self.set_value(path, &Value::Num(v)).is_ok()
    }

    /// A hash of the parameters a run's prototype can depend on: those the registry marks
    /// [`Prototype::Yes`], and [`Prototype::ViaModelThrust`] ones (λ_M, λ_t) when a
    /// declared maximum thrust on the model side reaches the prototype through λ_F. The
    /// model's own values, the testbed and the noise are left out: a noisy prototype is
    /// never traced (`engine::batch`).
    ///
    /// The engine only schedules runs with equal hashes together (`engine::batch`): whether a
    /// prototype is shared is decided on its exact bits (`sim::lanes`), so a collision, or
    /// a hash that separates runs sharing a prototype, costs time and never changes a
    /// result.
    pub fn prototype_hash(&self) -> u64 {
        let via_thrust = self.thrusters_on_model && self.max_thrust_n.is_some();
        let mut h = HashWords::default();
        for d in registry::PARAMS {
            let hashed = match d.prototype {
                Prototype::Yes => true,
                Prototype::ViaModelThrust => via_thrust,
                Prototype::No => false,
            };
            if hashed {
                match (d.get)(self) {
                    Some(Value::Num(v)) => h.word(v.to_bits()),
                    Some(Value::Word(w)) => h.bytes(w.as_bytes()),
                    None => h.word(f64::NAN.to_bits()),
                }
            }
        }
        h.word(u64::from(self.max_thrust_n.is_some()) << 1 | u64::from(self.thrusters_on_model));
        h.0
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
        self.check_bounds()?;
        let prototype = self.prototype(&f)?;
        let model = self.model(&prototype, &f)?;
        Ok((prototype, model, f))
    }

    /// Checks every value against its registered [`Bound`], in registry order.
    fn check_bounds(&self) -> Result<(), ParamError> {
        for d in registry::PARAMS {
            // Tested first: reading a value is a call through the table, and a word's
            // allocates.
            if d.bound == Bound::Free || d.is_word() {
                continue;
            }
            let Some(Value::Num(v)) = (d.get)(self) else {
                continue;
            };
            // The common case in one test: finite, not subnormal and, if positive, > 0.
            let passes = match d.bound {
                Bound::Positive => v.is_normal() && v > 0.0,
                _ => v == 0.0 || v.is_normal(),
            };
            if passes {
                continue;
            }
            // A subnormal value (0 < |v| < 2.2e-308) is finite but has lost its precision,
            // and its reciprocal overflows to ∞: no physical input is one.
            let subnormal = v != 0.0 && v.is_finite() && !v.is_normal();
            let message = match d.bound {
                Bound::Positive if !(v.is_finite() && v > 0.0) => {
                    format!("must be finite and > 0, got {v}")
                }
                Bound::Finite if !v.is_finite() => format!("must be finite, got {v}"),
                Bound::Positive | Bound::Finite if subnormal => format!(
                    "must be 0 or a normal number (|v| ≥ 2.2e-308), got the subnormal {v:e}"
                ),
                _ => continue,
            };
            return Err(ParamError {
                path: d.path,
                message,
            });
        }
        Ok(())
    }

    /// The prototype scenario (its values already bounded), its sensors and timing checked.
    fn prototype(&self, f: &Factors) -> Result<Scenario, ParamError> {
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
        sensor_inverse(&plant.test_masses).map_err(|e| ParamError {
            path: "prototype.test_mass.2.axis_angle_deg",
            message: e.to_string(),
        })?;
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
            let path = match e.what() {
                "control period" => "controller.period_s",
                "duration" => "sim.duration_s",
                "integration step" => "sim.step_s",
                _ => "disturbance.duration_s",
            };
            ParamError {
                path,
                message: e.to_string(),
            }
        })?;
        Ok(prototype)
    }

    /// The model: the prototype scaled by the laws, then the explicit `[model]` values.
    fn model(&self, prototype: &Scenario, f: &Factors) -> Result<Scenario, ParamError> {
        let err = |message: String| ParamError {
            path: "model.period_s",
            message,
        };
        let mut model = prototype.scaled(f);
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
            if !(p.is_finite() && p > 0.0) {
                return Err(err(format!("must be finite and > 0, got {p}")));
            }
            model.control_period_s = p;
        }
        model.timing().map_err(|e| err(e.to_string()))?;
        Ok(model)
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
        if !(t.thrust_efficiency.is_finite() && t.thrust_efficiency > 0.0) {
            return Err(ParamError {
                path: "testbed.thrust_efficiency",
                message: format!(
                    "must be finite and > 0 (1 delivers the commanded thrust), got {}",
                    t.thrust_efficiency
                ),
            });
        }
        if !(t.sensor_delay_s.is_finite() && t.sensor_delay_s >= 0.0) {
            return Err(ParamError {
                path: "testbed.sensor_delay_s",
                message: format!("must be finite and >= 0 (s), got {}", t.sensor_delay_s),
            });
        }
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
            p.shaft_stiffness_n_m_per_rad += (t.stiffness_error_ppm
                + t.stiffness_error_ppm_each[i])
                * 1e-6
                * design.gravity_stiffness_n_m_per_rad;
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
            fidelity: t.fidelity,
            testbed,
            reports,
            mass_ratio: t.pendulum_mass_kg / platform.mass_kg,
            thrust_efficiency: t.thrust_efficiency,
            sensor_delay_s: t.sensor_delay_s,
        }))
    }
}

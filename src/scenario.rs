//! One side of a paired run: everything needed to simulate the prototype or the model,
//! in that side's own units.
//!
//! A scenario is the same type on both sides. The model is the prototype seen through the
//! scale factors ([`Scenario::scaled`]), so similarity holds by construction wherever the
//! laws are applied; explicit model-side values are applied afterwards and are what an
//! audit reports as distortions.

use crate::controller::PidGains;
use crate::plant::Plant;
use crate::scaling::Factors;
use thiserror::Error;

/// A force/torque pulse on the platform (section 5, step 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pulse {
    /// (F_x N, F_y N, T_z N·m) while the pulse is on.
    pub wrench: [f64; 3],
    /// Start time (s).
    pub start_s: f64,
    /// Duration (s).
    pub duration_s: f64,
}

/// Everything one side of a pair needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Plant parameters, eqs. (5)/(7) or (14)/(16).
    pub plant: Plant<f64>,
    /// Test-mass axis angles φ_i (rad), kept beside their cosines for reporting.
    pub axis_angle_rad: [f64; 2],
    /// PID gains of eq. (54).
    pub gains: PidGains,
    /// Control period Ts (s).
    pub control_period_s: f64,
    /// Setpoints (x1d m, x2d m, φd rad).
    pub setpoint: [f64; 3],
    /// Maximum thrust of any thruster (N); `None` for no saturation.
    pub max_thrust_n: Option<f64>,
    /// Disturbance pulse.
    pub disturbance: Pulse,
    /// Simulated duration (s).
    pub duration_s: f64,
    /// RK4 step (s); divides the control period.
    pub step_s: f64,
}

/// A scenario whose timing cannot be simulated as declared.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TimingError {
    /// A time is not a whole number of integration steps.
    #[error(
        "{what} = {value_s} s is not a whole number of integration steps of {step_s} s \
         ({ratio} steps); choose values that are multiples of the step"
    )]
    NotMultipleOfStep {
        /// Which time (control period, duration, pulse start, pulse end).
        what: &'static str,
        /// The time (s).
        value_s: f64,
        /// The step (s).
        step_s: f64,
        /// value / step.
        ratio: f64,
    },
    /// A time that must be positive is not.
    #[error("{what} = {value_s} s must be finite and > 0")]
    NotPositive {
        /// Which time.
        what: &'static str,
        /// The time (s).
        value_s: f64,
    },
}

/// Which integration steps a run keeps as its trajectory; the steps are [`Timing`]'s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Recording {
    /// Record every n-th integration step (n ≥ 1); step 0 is always recorded.
    pub every: u64,
}

/// Integer timing of a scenario: every event falls on an integration step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// Number of RK4 steps.
    pub steps: u64,
    /// RK4 steps per control period.
    pub steps_per_control: u64,
    /// First step with the pulse on.
    pub pulse_start_step: u64,
    /// First step with the pulse off again.
    pub pulse_end_step: u64,
}

/// `value / step` as an integer, when it is one to within 1e-9 relative.
fn whole_steps(what: &'static str, value_s: f64, step_s: f64) -> Result<u64, TimingError> {
    let ratio = value_s / step_s;
    let n = ratio.round();
    if !(ratio.is_finite() && n >= 0.0 && (ratio - n).abs() <= 1e-9 * n.max(1.0)) {
        return Err(TimingError::NotMultipleOfStep {
            what,
            value_s,
            step_s,
            ratio,
        });
    }
    Ok(n as u64)
}

impl Scenario {
    /// The integer timing, or why the times do not fall on integration steps.
    ///
    /// Events are placed on whole steps so that the prototype (step h') and the model (step
    /// λ_t·h') see them at the same step index: comparing float times instead would put a
    /// homologous event on different sides of a step boundary by one rounding.
    pub fn timing(&self) -> Result<Timing, TimingError> {
        for (what, v) in [
            ("integration step", self.step_s),
            ("control period", self.control_period_s),
            ("duration", self.duration_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(TimingError::NotPositive { what, value_s: v });
            }
        }
        let steps_per_control = whole_steps("control period", self.control_period_s, self.step_s)?;
        if steps_per_control == 0 {
            return Err(TimingError::NotPositive {
                what: "control period",
                value_s: self.control_period_s,
            });
        }
        let d = &self.disturbance;
        if !(d.start_s.is_finite()
            && d.start_s >= 0.0
            && d.duration_s.is_finite()
            && d.duration_s >= 0.0)
        {
            return Err(TimingError::NotPositive {
                what: "disturbance start and duration",
                value_s: d.start_s.min(d.duration_s),
            });
        }
        Ok(Timing {
            steps: whole_steps("duration", self.duration_s, self.step_s)?,
            steps_per_control,
            pulse_start_step: whole_steps("disturbance start", d.start_s, self.step_s)?,
            pulse_end_step: whole_steps("disturbance end", d.start_s + d.duration_s, self.step_s)?,
        })
    }

    /// The model of this scenario under the scaling laws of eqs. (39) and (56).
    ///
    /// Applying [`Factors::inverse`] to the result gives this scenario back (up to rounding).
    pub fn scaled(&self, f: &Factors) -> Scenario {
        let mut m = self.clone();
        m.plant.mass_kg *= f.mass();
        m.plant.inertia_kg_m2 *= f.inertia();
        for tm in &mut m.plant.test_masses {
            tm.stiffness_per_s2 *= f.stiffness();
            tm.mass_kg *= f.mass();
            tm.x_m *= f.length();
            tm.y_m *= f.length();
        }
        let lin = |k: &mut [f64; 3], t: f64, r: f64| {
            k[0] *= t;
            k[1] *= t;
            k[2] *= r;
        };
        lin(&mut m.gains.kp, f.kp_translation(), f.kp_rotation());
        lin(&mut m.gains.ki, f.ki_translation(), f.ki_rotation());
        lin(&mut m.gains.kd, f.kd_translation(), f.kd_rotation());
        m.control_period_s *= f.time();
        m.setpoint[0] *= f.tm_length();
        m.setpoint[1] *= f.tm_length();
        m.setpoint[2] *= f.angle();
        m.max_thrust_n = self.max_thrust_n.map(|t| t * f.force());
        m.disturbance.wrench[0] *= f.force();
        m.disturbance.wrench[1] *= f.force();
        m.disturbance.wrench[2] *= f.torque();
        m.disturbance.start_s *= f.time();
        m.disturbance.duration_s *= f.time();
        m.duration_s *= f.time();
        m.step_s *= f.time();
        m
    }
}

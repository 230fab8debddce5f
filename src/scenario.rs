//! One side of a paired run: everything needed to simulate the prototype or the model,
//! in that side's own units.
//!
//! A scenario is the same type on both sides. The model is the prototype seen through the
//! scale factors ([`Scenario::scaled`]), so similarity holds by construction wherever the
//! laws are applied; explicit model-side values are applied afterwards and are what an
//! audit reports as distortions.

use crate::config::short_num;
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
    /// The integration step is longer than the control period it must divide.
    #[error(
        "integration step = {} s is longer than the control period of {} s; \
         choose a step that divides the control period",
        short_num(*step_s),
        short_num(*period_s)
    )]
    StepExceedsPeriod {
        /// The step (s).
        step_s: f64,
        /// The control period (s).
        period_s: f64,
    },
    /// A time spans more integration steps than an integer count can hold exactly.
    #[error(
        "{over} = {} s is {ratio:e} integration steps of {} s, more than 2^53; {fix}",
        short_num(*value_s),
        short_num(*step_s)
    )]
    TooManySteps {
        /// The quantity to change.
        what: &'static str,
        /// The time counted in steps.
        over: &'static str,
        /// The time (s).
        value_s: f64,
        /// The step (s).
        step_s: f64,
        /// value / step.
        ratio: f64,
        /// How to fix it.
        fix: &'static str,
    },
}

impl TimingError {
    /// The quantity to change: "integration step", "control period", "duration",
    /// "disturbance start", "disturbance end" or "disturbance start and duration".
    pub fn what(&self) -> &'static str {
        match self {
            TimingError::NotMultipleOfStep { what, .. }
            | TimingError::NotPositive { what, .. }
            | TimingError::TooManySteps { what, .. } => what,
            TimingError::StepExceedsPeriod { .. } => "integration step",
        }
    }
}

/// Above 2^53 an f64 no longer holds every whole number, so "a whole number of steps"
/// means nothing there; far below it, [`Limits`] caps what a campaign may ask.
const MAX_EXACT_STEPS: f64 = 9_007_199_254_740_992.0;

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

/// `value / step` as an integer, when it is one to within 1e-9 relative and at most
/// 2^53 (`too_many` then says how to fix the input): never a saturated `as u64`.
fn whole_steps(
    what: &'static str,
    value_s: f64,
    step_s: f64,
    too_many: (&'static str, &'static str),
) -> Result<u64, TimingError> {
    let ratio = value_s / step_s;
    let n = ratio.round();
    if ratio.is_finite() && n > MAX_EXACT_STEPS || ratio == f64::INFINITY {
        return Err(TimingError::TooManySteps {
            what: too_many.0,
            over: what,
            value_s,
            step_s,
            ratio,
            fix: too_many.1,
        });
    }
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
        if self.step_s > self.control_period_s {
            return Err(TimingError::StepExceedsPeriod {
                step_s: self.step_s,
                period_s: self.control_period_s,
            });
        }
        // A period of 2^53 steps is a step far too fine, not a period too long.
        let steps_per_control = whole_steps(
            "control period",
            self.control_period_s,
            self.step_s,
            ("integration step", "lengthen the integration step"),
        )?;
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
        let shorter = |what| (what, "shorten it or lengthen the integration step");
        let start = "disturbance start";
        let end = "disturbance end";
        Ok(Timing {
            steps: whole_steps(
                "duration",
                self.duration_s,
                self.step_s,
                shorter("duration"),
            )?,
            steps_per_control,
            pulse_start_step: whole_steps(start, d.start_s, self.step_s, shorter(start))?,
            pulse_end_step: whole_steps(end, d.start_s + d.duration_s, self.step_s, shorter(end))?,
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

/// Caps on the work of one run, the `[campaign]` keys of the same names.
///
/// A run above a cap is refused at load (or, for a combination of axis values the load
/// does not try, set up as an `invalid` row) before anything is allocated for it. The
/// defaults are far above any shipped campaign and far below saturating a `u64` or the
/// memory of one machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Integration steps per side (default 10^9).
    pub max_steps_per_run: u64,
    /// Control updates per side (default 10^9).
    pub max_control_updates_per_run: u64,
    /// Noise record length per side, one sample per control instant (default 10^6: the
    /// record of a run is held in memory for its Welch estimates).
    pub max_noise_samples_per_run: u64,
    /// Trajectory rows of one run (default 10^7: a run's trajectory is held in memory
    /// until it is written).
    pub max_trajectory_rows_per_run: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_steps_per_run: 1_000_000_000,
            max_control_updates_per_run: 1_000_000_000,
            max_noise_samples_per_run: 1_000_000,
            max_trajectory_rows_per_run: 10_000_000,
        }
    }
}

/// A run whose work exceeds a [`Limits`] cap, or whose noise record is too short for its
/// Welch segment.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{message}")]
pub struct LimitError {
    /// The quantities that cause it, most likely first: "integration step", "duration",
    /// "control period", "welch segment" or "trajectory every" (as [`TimingError::what`]).
    pub causes: [&'static str; 2],
    /// What is wrong and how to fix it.
    pub message: String,
}

impl Limits {
    /// Checks both sides of a pair (prototype, model) against the caps: `recording` when
    /// trajectories are kept, `welch_segment` when the run has noise.
    pub fn check_pair(
        &self,
        sides: [&Scenario; 2],
        recording: Option<Recording>,
        welch_segment: Option<u64>,
    ) -> Result<(), LimitError> {
        for s in sides {
            // The scenarios were checked, so their timing is known to exist.
            if let Ok(t) = s.timing() {
                self.check(&t, recording, welch_segment)?;
            }
        }
        Ok(())
    }

    /// Checks one side's timing against the caps.
    pub fn check(
        &self,
        t: &Timing,
        recording: Option<Recording>,
        welch_segment: Option<u64>,
    ) -> Result<(), LimitError> {
        let above = |causes, what: String, n: u64, key: &str, cap: u64| LimitError {
            causes,
            message: format!(
                "{what} gives {n} per run, above the cap of {cap}; change it, or raise \
                 [campaign] {key} if the machine can take it"
            ),
        };
        let spc = t.steps_per_control;
        let updates = t.steps.div_ceil(spc);
        let steps_cap = self.max_steps_per_run;
        if spc > steps_cap {
            let what = "the integration step (steps per control period)".to_string();
            let causes = ["integration step", "control period"];
            return Err(above(causes, what, spc, "max_steps_per_run", steps_cap));
        }
        if updates > self.max_control_updates_per_run {
            let what = "the duration over the control period (control updates)".to_string();
            let (key, cap) = (
                "max_control_updates_per_run",
                self.max_control_updates_per_run,
            );
            return Err(above(
                ["duration", "control period"],
                what,
                updates,
                key,
                cap,
            ));
        }
        if t.steps > steps_cap {
            // steps = updates × steps per control period: the larger factor is the cause.
            let causes = if updates >= spc {
                ["duration", "integration step"]
            } else {
                ["integration step", "duration"]
            };
            let what = "the duration over the integration step (steps)".to_string();
            return Err(above(causes, what, t.steps, "max_steps_per_run", steps_cap));
        }
        if let Some(segment) = welch_segment {
            let cap = self.max_noise_samples_per_run;
            if updates > cap {
                let what = "the noise record (one sample per control instant)".to_string();
                let key = "max_noise_samples_per_run";
                return Err(above(
                    ["duration", "control period"],
                    what,
                    updates,
                    key,
                    cap,
                ));
            }
            if segment > updates {
                return Err(LimitError {
                    causes: ["welch segment", "duration"],
                    message: format!(
                        "welch_segment = {segment} is longer than the noise record of {updates} \
                         samples (duration / control period), so no spectrum could be \
                         estimated; shorten welch_segment or lengthen sim.duration_s"
                    ),
                });
            }
        }
        if let Some(r) = recording {
            let rows = t.steps / r.every.max(1) + 2;
            let cap = self.max_trajectory_rows_per_run;
            if rows > cap {
                let what = "the duration over trajectory_every × step (trajectory rows)";
                let key = "max_trajectory_rows_per_run";
                let causes = ["trajectory every", "duration"];
                return Err(above(causes, what.to_string(), rows, key, cap));
            }
        }
        Ok(())
    }
}

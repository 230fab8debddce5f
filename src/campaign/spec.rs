//! The raw campaign file, mirrored one to one from TOML (stage one of two).
//!
//! No logic lives here: unknown keys are refused by serde, and values that later checks
//! compare keep their source span (`Spanned`) so that errors can point at `file:line:col`.

use serde::Deserialize;
use toml::Spanned;

/// A whole campaign file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignSpec {
    /// `[campaign]`: name, seed and limits.
    pub campaign: MetaSpec,
    /// `[scaling]`: the four basic factors (section 3.2).
    pub scaling: ScalingSpec,
    /// `[prototype]`: the space prototype's plant (Tables 3 and 4).
    pub prototype: PrototypeSpec,
    /// `[controller]`: the prototype's PID (Table 7) and control period.
    pub controller: ControllerSpec,
    /// `[thrusters]`: the efficiency matrix or layout (section 4.3, eq. A7).
    pub thrusters: ThrustersSpec,
    /// `[disturbance]`: the pulse on the prototype (section 5, step 2).
    #[serde(default)]
    pub disturbance: Option<DisturbanceSpec>,
    /// `[sim]`: duration and integration step of the prototype.
    pub sim: SimSpec,
    /// `[model]`: explicit model-side values that override the scaling laws.
    #[serde(default)]
    pub model: Option<ModelSpec>,
    /// `[noise]`: thruster and sensor noise (section 5), declared on the prototype.
    #[serde(default)]
    pub noise: Option<NoiseTableSpec>,
    /// `[testbed]`: the ground model as physically built (section 3.1).
    #[serde(default)]
    pub testbed: Option<TestbedSpec>,
    /// `[output]`: what to write beside the metrics.
    #[serde(default)]
    pub output: Option<OutputSpec>,
    /// `[[axis]]`: grid axes, expanded as a Cartesian product in file order.
    #[serde(default)]
    pub axis: Vec<AxisSpec>,
}

/// `[campaign]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetaSpec {
    /// Campaign name, stored in every row.
    pub name: Spanned<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Campaign seed (default 0); per-run randomness derives from it and the run id.
    #[serde(default)]
    pub seed: u64,
    /// Refuse campaigns with more runs than this (default 1 000 000).
    #[serde(default)]
    pub max_runs: Option<Spanned<u64>>,
    /// Wall-time limit of one paired run (s); none by default.
    #[serde(default)]
    pub run_time_limit_s: Option<Spanned<f64>>,
}

/// `[scaling]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScalingSpec {
    /// λ_M.
    pub lambda_m: Spanned<f64>,
    /// λ_x.
    pub lambda_x: Spanned<f64>,
    /// λ_x1.
    pub lambda_x1: Spanned<f64>,
    /// λ_t.
    pub lambda_t: Spanned<f64>,
}

/// `[prototype]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrototypeSpec {
    /// M' (kg).
    pub mass_kg: Spanned<f64>,
    /// I'_z (kg·m²).
    pub inertia_kg_m2: Spanned<f64>,
    /// Exactly two `[[prototype.test_mass]]` tables.
    pub test_mass: Spanned<Vec<TestMassSpec>>,
}

/// `[[prototype.test_mass]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TestMassSpec {
    /// m'_i (kg).
    pub mass_kg: Spanned<f64>,
    /// K'_i (s⁻²), negative for a destabilising stiffness.
    pub stiffness_per_s2: Spanned<f64>,
    /// x'_pi (m).
    pub x_m: Spanned<f64>,
    /// y'_pi (m).
    pub y_m: Spanned<f64>,
    /// φ'_i, sensitive-axis angle from the x axis (degrees).
    pub axis_angle_deg: Spanned<f64>,
}

/// `[controller]`, prototype side.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Ts' (s).
    pub period_s: Spanned<f64>,
    /// K'_px (N/m).
    pub kp_x: Spanned<f64>,
    /// K'_ix (N/(m·s)).
    pub ki_x: Spanned<f64>,
    /// K'_dx (N·s/m).
    pub kd_x: Spanned<f64>,
    /// K'_py (N/m).
    pub kp_y: Spanned<f64>,
    /// K'_iy (N/(m·s)).
    pub ki_y: Spanned<f64>,
    /// K'_dy (N·s/m).
    pub kd_y: Spanned<f64>,
    /// K'_pφ (N·m/rad).
    pub kp_phi: Spanned<f64>,
    /// K'_iφ (N·m/(rad·s)).
    pub ki_phi: Spanned<f64>,
    /// K'_dφ (N·m·s/rad).
    pub kd_phi: Spanned<f64>,
    /// Multiplies every prototype gain (default 1); a convenient grid axis.
    #[serde(default)]
    pub gain_scale: Option<Spanned<f64>>,
    /// x'_1d (m), default 0.
    #[serde(default)]
    pub setpoint_x1_m: Option<Spanned<f64>>,
    /// x'_2d (m), default 0.
    #[serde(default)]
    pub setpoint_x2_m: Option<Spanned<f64>>,
    /// φ'_d (rad), default 0.
    #[serde(default)]
    pub setpoint_phi_rad: Option<Spanned<f64>>,
}

/// Which side a thruster declaration describes.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SideSpec {
    /// The space prototype.
    Prototype,
    /// The ground model (the testbed of Fig. 7 and eq. A7).
    Model,
}

/// `[thrusters]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrustersSpec {
    /// Which side `efficiency` or `unit` describes; the other side follows by the laws.
    pub side: SideSpec,
    /// The 3 × N efficiency matrix A, rows (F_x, F_y, T_z) per unit thrust.
    #[serde(default)]
    pub efficiency: Option<Spanned<Vec<Vec<f64>>>>,
    /// Or a layout, one `[[thrusters.unit]]` per thruster.
    #[serde(default)]
    pub unit: Option<Spanned<Vec<ThrusterUnitSpec>>>,
    /// Per-thruster maximum thrust on the declared side (N); none by default.
    #[serde(default)]
    pub max_thrust_n: Option<Spanned<f64>>,
}

/// `[[thrusters.unit]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrusterUnitSpec {
    /// Position x (m).
    pub x_m: f64,
    /// Position y (m).
    pub y_m: f64,
    /// Unit force direction (x, y) on the body.
    pub direction: [f64; 2],
}

/// `[disturbance]`, prototype side.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    /// F'_x (N).
    #[serde(default)]
    pub force_x_n: Option<Spanned<f64>>,
    /// F'_y (N).
    #[serde(default)]
    pub force_y_n: Option<Spanned<f64>>,
    /// T'_z (N·m).
    #[serde(default)]
    pub torque_z_n_m: Option<Spanned<f64>>,
    /// Start (s), default 0.
    #[serde(default)]
    pub start_s: Option<Spanned<f64>>,
    /// Duration (s).
    pub duration_s: Spanned<f64>,
}

/// `[sim]`, prototype side.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSpec {
    /// Simulated prototype time (s).
    pub duration_s: Spanned<f64>,
    /// RK4 step h' (s); must divide the control period.
    pub step_s: Spanned<f64>,
    /// |x|, |y|, |x_i| (m) or |φ| (rad) past which a run is `diverged` (default 1000).
    #[serde(default)]
    pub divergence_bound: Option<Spanned<f64>>,
}

/// `[model]`: explicit model-side values. Each one breaks the similarity the laws would
/// give; they exist to study distorted models.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// Model control period Ts (s) instead of λ_t·Ts'.
    #[serde(default)]
    pub period_s: Option<Spanned<f64>>,
    /// K_px (N/m) instead of λ_M λ_t⁻² K'_px.
    #[serde(default)]
    pub kp_x: Option<Spanned<f64>>,
    /// K_ix.
    #[serde(default)]
    pub ki_x: Option<Spanned<f64>>,
    /// K_dx.
    #[serde(default)]
    pub kd_x: Option<Spanned<f64>>,
    /// K_py.
    #[serde(default)]
    pub kp_y: Option<Spanned<f64>>,
    /// K_iy.
    #[serde(default)]
    pub ki_y: Option<Spanned<f64>>,
    /// K_dy.
    #[serde(default)]
    pub kd_y: Option<Spanned<f64>>,
    /// K_pφ.
    #[serde(default)]
    pub kp_phi: Option<Spanned<f64>>,
    /// K_iφ.
    #[serde(default)]
    pub ki_phi: Option<Spanned<f64>>,
    /// K_dφ.
    #[serde(default)]
    pub kd_phi: Option<Spanned<f64>>,
    /// Use the prototype's gains unchanged on the model (a classic scaling mistake).
    #[serde(default)]
    pub unscaled_gains: bool,
}

/// `[output]`.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write `trajectories/` too (same as `--trajectories`).
    #[serde(default)]
    pub trajectories: bool,
    /// Record every n-th integration step (default 1).
    #[serde(default)]
    pub trajectory_every: Option<Spanned<u64>>,
}

/// `[noise]`: the prototype's noise sources, sampled at the control instants.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseTableSpec {
    /// `homologous` (default) or `independent`.
    #[serde(default)]
    pub pairing: crate::noise::Pairing,
    /// The run's noise seed (default 0); a grid axis as `noise.seed`.
    #[serde(default)]
    pub seed: u64,
    /// Every thruster's force noise (N/√Hz), each thruster its own stream.
    #[serde(default)]
    pub thrust: Option<crate::noise::NoiseSpec>,
    /// The x1 sensor noise (m/√Hz).
    #[serde(default)]
    pub x1: Option<crate::noise::NoiseSpec>,
    /// The x2 sensor noise (m/√Hz).
    #[serde(default)]
    pub x2: Option<crate::noise::NoiseSpec>,
    /// The φ sensor noise (rad/√Hz).
    #[serde(default)]
    pub phi: Option<crate::noise::NoiseSpec>,
    /// Prototype frequency bands `[lo, hi]` (Hz) over which the ASD ratio is averaged.
    #[serde(default)]
    pub bands_hz: Option<Spanned<Vec<[f64; 2]>>>,
    /// Welch segment length in control samples (default 256, even).
    #[serde(default)]
    pub welch_segment: Option<Spanned<u64>>,
}

/// `[testbed]`: the physical testbed, two real inverted pendulums on the air-bearing
/// platform, designed per run by eqs. (49)/(50) from the run's factors.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TestbedSpec {
    /// `ideal` (eqs. 14/16, default) or `physical` (the Lagrangian model); a word axis as
    /// `testbed.fidelity`.
    #[serde(default)]
    pub fidelity: Option<Spanned<String>>,
    /// m_i, each pendulum's mass (kg).
    pub pendulum_mass_kg: Spanned<f64>,
    /// e_i, shaft to centre of mass (m).
    pub com_distance_m: Spanned<f64>,
    /// Length of the uniform bar (m); a bar hinged at its end is 2 e_i long.
    pub bar_length_m: Spanned<f64>,
    /// g (m/s², default 9.80665).
    #[serde(default)]
    pub gravity_m_per_s2: Option<Spanned<f64>>,
    /// Offset of each shaft stiffness k_i from its design value, in ppm of m_i g e_i.
    #[serde(default)]
    pub stiffness_error_ppm: Option<Spanned<f64>>,
    /// Translational air-bearing damping b_x = b_y (N·s/m), default 0.
    #[serde(default)]
    pub damping_n_s_per_m: Option<Spanned<f64>>,
    /// Rotational air-bearing damping b_φ (N·m·s/rad), default 0.
    #[serde(default)]
    pub damping_rot_n_m_s_per_rad: Option<Spanned<f64>>,
}

/// One value of a grid axis: a number, or a word for word-valued parameters.
#[derive(Debug, Deserialize, Clone, PartialEq)]
#[serde(untagged)]
pub enum AxisValueSpec {
    /// A number (integers are read as numbers too).
    Num(f64),
    /// A word, e.g. `"independent"` for `noise.pairing`.
    Word(String),
}

/// `[[axis]]`: one grid axis over a scalar parameter.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// Parameter path, e.g. `scaling.lambda_t` or `controller.kp_x`.
    pub param: Spanned<String>,
    /// The values, in order.
    pub values: Spanned<Vec<Spanned<AxisValueSpec>>>,
}

//! The raw campaign file, mirrored one to one from TOML (stage one of two).
//!
//! No logic lives here: unknown keys are refused by serde, and values that later checks
//! compare keep their source span (`Spanned`) so that errors can point at `file:line:col`.

use schemars::JsonSchema;
use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

/// A whole campaign file.
#[derive(Debug, Deserialize, JsonSchema)]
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
    /// `[compare]`: tolerances `dfsim compare` applies to this campaign's metrics
    /// (`dfsim compare RESULTS GOLDEN --tolerances CAMPAIGN`).
    #[serde(default)]
    pub compare: Option<crate::tolerance::CompareSpec>,
    /// `[output]`: what to write beside the metrics.
    #[serde(default)]
    pub output: Option<OutputSpec>,
    /// `[measured]`: how `replay` and `calibrate` read this campaign's measured runs
    /// (`schemas/measured.md`); a run ignores it.
    #[serde(default)]
    pub measured: Option<crate::measured::MeasuredSpec>,
    /// `[[axis]]`: top-level axes, one implicit product grid (the simple form).
    #[serde(default)]
    pub axis: Vec<AxisSpec>,
    /// `[[grid]]`: several grids, concatenated in file order (instead of `[[axis]]`).
    #[serde(default)]
    pub grid: Vec<GridSpec>,
    /// `[derived]`: parameters computed from others on every run.
    #[serde(default)]
    #[schemars(with = "BTreeMap<String, DerivedSpec>")]
    pub derived: BTreeMap<Spanned<String>, Spanned<DerivedSpec>>,
    /// `[montecarlo]`: random dispersions, one more (innermost) grid dimension.
    #[serde(default)]
    pub montecarlo: Option<MonteCarloSpec>,
}

/// `[campaign]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MetaSpec {
    /// Campaign name, stored in every row.
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Campaign seed (default 0); per-run randomness derives from it and the run id.
    #[serde(default)]
    pub seed: u64,
    /// Refuse campaigns with more runs than this (default 1 000 000).
    #[serde(default)]
    #[schemars(with = "Option<u64>")]
    pub max_runs: Option<Spanned<u64>>,
    /// Wall-time limit of one paired run (s); none by default.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub run_time_limit_s: Option<Spanned<f64>>,
    /// Refuse runs of more integration steps per side than this (default 10^9).
    #[serde(default)]
    #[schemars(with = "Option<u64>")]
    pub max_steps_per_run: Option<Spanned<u64>>,
    /// Refuse runs of more control updates per side than this (default 10^9).
    #[serde(default)]
    #[schemars(with = "Option<u64>")]
    pub max_control_updates_per_run: Option<Spanned<u64>>,
    /// Refuse noisy runs whose noise record (one sample per control instant) is longer
    /// than this (default 10^6).
    #[serde(default)]
    #[schemars(with = "Option<u64>")]
    pub max_noise_samples_per_run: Option<Spanned<u64>>,
    /// Refuse runs whose trajectory has more rows than this (default 10^7).
    #[serde(default)]
    #[schemars(with = "Option<u64>")]
    pub max_trajectory_rows_per_run: Option<Spanned<u64>>,
}

/// `[scaling]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScalingSpec {
    /// λ_M.
    #[schemars(with = "f64")]
    pub lambda_m: Spanned<f64>,
    /// λ_x.
    #[schemars(with = "f64")]
    pub lambda_x: Spanned<f64>,
    /// λ_x1.
    #[schemars(with = "f64")]
    pub lambda_x1: Spanned<f64>,
    /// λ_t.
    #[schemars(with = "f64")]
    pub lambda_t: Spanned<f64>,
}

/// `[prototype]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PrototypeSpec {
    /// M' (kg).
    #[schemars(with = "f64")]
    pub mass_kg: Spanned<f64>,
    /// I'_z (kg·m²).
    #[schemars(with = "f64")]
    pub inertia_kg_m2: Spanned<f64>,
    /// Exactly two `[[prototype.test_mass]]` tables.
    #[schemars(with = "Vec<TestMassSpec>")]
    pub test_mass: Spanned<Vec<TestMassSpec>>,
}

/// `[[prototype.test_mass]]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TestMassSpec {
    /// m'_i (kg).
    #[schemars(with = "f64")]
    pub mass_kg: Spanned<f64>,
    /// K'_i (s⁻²), negative for a destabilising stiffness.
    #[schemars(with = "f64")]
    pub stiffness_per_s2: Spanned<f64>,
    /// x'_pi (m).
    #[schemars(with = "f64")]
    pub x_m: Spanned<f64>,
    /// y'_pi (m).
    #[schemars(with = "f64")]
    pub y_m: Spanned<f64>,
    /// φ'_i, sensitive-axis angle from the x axis (degrees).
    #[schemars(with = "f64")]
    pub axis_angle_deg: Spanned<f64>,
}

/// `[controller]`, prototype side.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Ts' (s).
    #[schemars(with = "f64")]
    pub period_s: Spanned<f64>,
    /// K'_px (N/m).
    #[schemars(with = "f64")]
    pub kp_x: Spanned<f64>,
    /// K'_ix (N/(m·s)).
    #[schemars(with = "f64")]
    pub ki_x: Spanned<f64>,
    /// K'_dx (N·s/m).
    #[schemars(with = "f64")]
    pub kd_x: Spanned<f64>,
    /// K'_py (N/m).
    #[schemars(with = "f64")]
    pub kp_y: Spanned<f64>,
    /// K'_iy (N/(m·s)).
    #[schemars(with = "f64")]
    pub ki_y: Spanned<f64>,
    /// K'_dy (N·s/m).
    #[schemars(with = "f64")]
    pub kd_y: Spanned<f64>,
    /// K'_pφ (N·m/rad).
    #[schemars(with = "f64")]
    pub kp_phi: Spanned<f64>,
    /// K'_iφ (N·m/(rad·s)).
    #[schemars(with = "f64")]
    pub ki_phi: Spanned<f64>,
    /// K'_dφ (N·m·s/rad).
    #[schemars(with = "f64")]
    pub kd_phi: Spanned<f64>,
    /// Multiplies every prototype gain (default 1); a convenient grid axis.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub gain_scale: Option<Spanned<f64>>,
    /// x'_1d (m), default 0.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub setpoint_x1_m: Option<Spanned<f64>>,
    /// x'_2d (m), default 0.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub setpoint_x2_m: Option<Spanned<f64>>,
    /// φ'_d (rad), default 0.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub setpoint_phi_rad: Option<Spanned<f64>>,
}

/// Which side a thruster declaration describes.
#[derive(Debug, Deserialize, JsonSchema, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SideSpec {
    /// The space prototype.
    Prototype,
    /// The ground model (the testbed of Fig. 7 and eq. A7).
    Model,
}

/// `[thrusters]`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ThrustersSpec {
    /// Which side `efficiency` or `unit` describes; the other side follows by the laws.
    pub side: SideSpec,
    /// The 3 × N efficiency matrix A, rows (F_x, F_y, T_z) per unit thrust.
    #[serde(default)]
    #[schemars(with = "Option<Vec<Vec<f64>>>")]
    pub efficiency: Option<Spanned<Vec<Vec<f64>>>>,
    /// Or a layout, one `[[thrusters.unit]]` per thruster.
    #[serde(default)]
    #[schemars(with = "Option<Vec<ThrusterUnitSpec>>")]
    pub unit: Option<Spanned<Vec<ThrusterUnitSpec>>>,
    /// Per-thruster maximum thrust on the declared side (N); none by default.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub max_thrust_n: Option<Spanned<f64>>,
}

/// `[[thrusters.unit]]`.
#[derive(Debug, Deserialize, JsonSchema)]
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
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    /// F'_x (N).
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub force_x_n: Option<Spanned<f64>>,
    /// F'_y (N).
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub force_y_n: Option<Spanned<f64>>,
    /// T'_z (N·m).
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub torque_z_n_m: Option<Spanned<f64>>,
    /// Start (s), default 0.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub start_s: Option<Spanned<f64>>,
    /// Duration (s).
    #[schemars(with = "f64")]
    pub duration_s: Spanned<f64>,
}

/// `[sim]`, prototype side.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SimSpec {
    /// Simulated prototype time (s).
    #[schemars(with = "f64")]
    pub duration_s: Spanned<f64>,
    /// RK4 step h' (s); must divide the control period.
    #[schemars(with = "f64")]
    pub step_s: Spanned<f64>,
    /// |x|, |y|, |x_i| (m) or |φ| (rad) past which a run is `diverged` (default 1000).
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub divergence_bound: Option<Spanned<f64>>,
    /// `rk4` (default: classical RK4 at `step_s`, metrics at every step) or `exact`
    /// (zero-order-hold discretisation over each control period, metrics at the control
    /// instants; the ideal model only).
    #[serde(default)]
    #[schemars(schema_with = "integrator_schema")]
    pub integrator: Option<Spanned<crate::discretize::Integrator>>,
}

/// `[model]`: explicit model-side values. Each one breaks the similarity the laws would
/// give; they exist to study distorted models.
#[derive(Debug, Deserialize, JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// Model control period Ts (s) instead of λ_t·Ts'.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub period_s: Option<Spanned<f64>>,
    /// K_px (N/m) instead of λ_M λ_t⁻² K'_px.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub kp_x: Option<Spanned<f64>>,
    /// K_ix.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub ki_x: Option<Spanned<f64>>,
    /// K_dx.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub kd_x: Option<Spanned<f64>>,
    /// K_py.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub kp_y: Option<Spanned<f64>>,
    /// K_iy.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub ki_y: Option<Spanned<f64>>,
    /// K_dy.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub kd_y: Option<Spanned<f64>>,
    /// K_pφ.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub kp_phi: Option<Spanned<f64>>,
    /// K_iφ.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub ki_phi: Option<Spanned<f64>>,
    /// K_dφ.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub kd_phi: Option<Spanned<f64>>,
    /// Use the prototype's gains unchanged on the model (a classic scaling mistake).
    #[serde(default)]
    pub unscaled_gains: bool,
}

/// `[output]`.
#[derive(Debug, Deserialize, JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write `trajectories/` too (same as `--trajectories`).
    #[serde(default)]
    pub trajectories: bool,
    /// Record every n-th integration step (default 1).
    #[serde(default)]
    #[schemars(with = "Option<u64>")]
    pub trajectory_every: Option<Spanned<u64>>,
}

/// `[noise]`: the prototype's noise sources, sampled at the control instants.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoiseTableSpec {
    /// `homologous` (default) or `independent`.
    #[serde(default)]
    pub pairing: crate::noise::Pairing,
    /// The random generator: `chacha8` (default) or `mrg32k3a` (drawn for all lanes at once;
    /// a different realisation of the same statistics).
    #[serde(default)]
    pub generator: crate::noise::Generator,
    /// The run's noise seed (default 0); a grid axis as `noise.seed`.
    #[serde(default)]
    pub seed: u64,
    /// Every thruster's force noise (N/√Hz), each thruster its own stream.
    #[serde(default)]
    #[schemars(with = "Option<crate::noise::NoiseSpec>")]
    pub thrust: Option<Spanned<crate::noise::NoiseSpec>>,
    /// The x1 sensor noise (m/√Hz).
    #[serde(default)]
    #[schemars(with = "Option<crate::noise::NoiseSpec>")]
    pub x1: Option<Spanned<crate::noise::NoiseSpec>>,
    /// The x2 sensor noise (m/√Hz).
    #[serde(default)]
    #[schemars(with = "Option<crate::noise::NoiseSpec>")]
    pub x2: Option<Spanned<crate::noise::NoiseSpec>>,
    /// The φ sensor noise (rad/√Hz).
    #[serde(default)]
    #[schemars(with = "Option<crate::noise::NoiseSpec>")]
    pub phi: Option<Spanned<crate::noise::NoiseSpec>>,
    /// Prototype frequency bands `[lo, hi]` (Hz) over which the ASD ratio is averaged.
    #[serde(default)]
    #[schemars(with = "Option<Vec<[f64; 2]>>")]
    pub bands_hz: Option<Spanned<Vec<[f64; 2]>>>,
    /// Welch segment length in control samples (default 256, even).
    #[serde(default)]
    #[schemars(with = "Option<u64>")]
    pub welch_segment: Option<Spanned<u64>>,
}

/// `[testbed]`: the physical testbed, two real inverted pendulums on the air-bearing
/// platform, designed per run by eqs. (49)/(50) from the run's factors.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TestbedSpec {
    /// `ideal` (eqs. 14/16, default) or `physical` (the Lagrangian model); a word axis as
    /// `testbed.fidelity`.
    #[serde(default)]
    #[schemars(schema_with = "fidelity_schema")]
    pub fidelity: Option<Spanned<crate::testbed::Fidelity>>,
    /// m_i, each pendulum's mass (kg).
    #[schemars(with = "f64")]
    pub pendulum_mass_kg: Spanned<f64>,
    /// e_i, shaft to centre of mass (m).
    #[schemars(with = "f64")]
    pub com_distance_m: Spanned<f64>,
    /// Length of the uniform bar (m); a bar hinged at its end is 2 e_i long.
    #[schemars(with = "f64")]
    pub bar_length_m: Spanned<f64>,
    /// g (m/s², default 9.80665).
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub gravity_m_per_s2: Option<Spanned<f64>>,
    /// Offset of each shaft stiffness k_i from its design value, in ppm of m_i g e_i.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub stiffness_error_ppm: Option<Spanned<f64>>,
    /// Pendulum 1's own offset of k_1, added to `stiffness_error_ppm` (ppm of m_1 g e_1),
    /// default 0.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub stiffness_error_ppm_1: Option<Spanned<f64>>,
    /// Pendulum 2's own offset of k_2, added to `stiffness_error_ppm` (ppm of m_2 g e_2),
    /// default 0.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub stiffness_error_ppm_2: Option<Spanned<f64>>,
    /// η, the built thrusters' delivered thrust over the commanded (model side), default 1.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub thrust_efficiency: Option<Spanned<f64>>,
    /// Delay of the model's sensors (x_1, x_2, φ) in model seconds, default 0.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub sensor_delay_s: Option<Spanned<f64>>,
    /// Translational air-bearing damping b_x = b_y (N·s/m), default 0.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub damping_n_s_per_m: Option<Spanned<f64>>,
    /// Rotational air-bearing damping b_φ (N·m·s/rad), default 0.
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub damping_rot_n_m_s_per_rad: Option<Spanned<f64>>,
}

/// One value of a grid axis: a number, or a word for word-valued parameters.
#[derive(Debug, Deserialize, JsonSchema, Clone, PartialEq)]
#[serde(untagged)]
pub enum AxisValueSpec {
    /// A number (integers are read as numbers too).
    Num(f64),
    /// A word, e.g. `"independent"` for `noise.pairing`.
    Word(String),
}

/// `[[axis]]` or `[[grid.axis]]`: one axis over a scalar parameter, given by exactly one
/// of `values`, `range`, `linspace` or `logspace`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// Parameter path, e.g. `scaling.lambda_t` or `controller.kp_x`.
    #[schemars(with = "String")]
    pub param: Spanned<String>,
    /// The values, in order (numbers, or words for `noise.pairing`).
    #[serde(default)]
    #[schemars(with = "Option<Vec<AxisValueSpec>>")]
    pub values: Option<Spanned<Vec<Spanned<AxisValueSpec>>>>,
    /// `start, start + step, …` up to `stop` inclusive (within half a step); `step > 0`.
    #[serde(default)]
    #[schemars(with = "Option<RangeSpec>")]
    pub range: Option<Spanned<RangeSpec>>,
    /// `num` evenly spaced values from `start` to `stop`, both included.
    #[serde(default)]
    #[schemars(with = "Option<SpaceSpec>")]
    pub linspace: Option<Spanned<SpaceSpec>>,
    /// `num` geometrically spaced values from `start` to `stop`, both included. `start`
    /// and `stop` are the values themselves (both > 0), not exponents.
    #[serde(default)]
    #[schemars(with = "Option<SpaceSpec>")]
    pub logspace: Option<Spanned<SpaceSpec>>,
}

/// `range = { start, stop, step }`.
#[derive(Debug, Deserialize, JsonSchema, Clone, Copy)]
#[serde(deny_unknown_fields)]
pub struct RangeSpec {
    /// First value.
    pub start: f64,
    /// Last value, included when the steps land within half a step of it.
    pub stop: f64,
    /// Increment, > 0.
    pub step: f64,
}

/// `linspace = { start, stop, num }` or `logspace = { start, stop, num }`.
#[derive(Debug, Deserialize, JsonSchema, Clone, Copy)]
#[serde(deny_unknown_fields)]
pub struct SpaceSpec {
    /// First value.
    pub start: f64,
    /// Last value.
    pub stop: f64,
    /// Number of values, ≥ 1.
    pub num: u64,
}

/// `[[grid]]`: one grid of axes.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// `product` (default) or `zip`.
    #[serde(default)]
    pub mode: super::GridMode,
    /// `[[grid.axis]]`: the grid's axes, at least one.
    #[serde(default)]
    pub axis: Vec<AxisSpec>,
}

/// One `[derived]` entry: the parameter is `times ×` a source, set on every run after the
/// axes and draws. The source is another parameter (`of`) or, for `model.*` values, the
/// value the scaling laws give (`law = true`).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DerivedSpec {
    /// The source parameter path.
    #[serde(default)]
    #[schemars(with = "Option<String>")]
    pub of: Option<Spanned<String>>,
    /// Take the scaling-law value of this `model.*` parameter as the source.
    #[serde(default)]
    pub law: bool,
    /// The factor (default 1).
    #[serde(default)]
    #[schemars(with = "Option<f64>")]
    pub times: Option<Spanned<f64>>,
}

/// `[montecarlo]`: `samples` random draws per grid point.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MonteCarloSpec {
    /// Draws per grid point, ≥ 1.
    #[schemars(with = "u64")]
    pub samples: Spanned<u64>,
    /// Stratify each parameter's draws over the samples of a grid point (default false);
    /// the same as `sequence = "lhs"`.
    #[serde(default)]
    pub latin_hypercube: bool,
    /// How the samples of a grid point are placed: `random` (the default), `lhs`,
    /// `sobol` (Owen-scrambled, at most 65536 samples) or `halton` (digit-scrambled).
    #[serde(default)]
    #[schemars(schema_with = "sequence_schema")]
    pub sequence: Option<Spanned<crate::campaign::montecarlo::Sequence>>,
    /// How the runs of a grid point use the points: `plain` (the default: each sample a
    /// run), `saltelli` (`samples` rows of `d + 2` runs, for Sobol' indices) or `morris`
    /// (`samples` trajectories of `d + 1` runs); what `dfsim sensitivity` sets.
    #[serde(default)]
    #[schemars(schema_with = "design_schema")]
    pub design: Option<Spanned<crate::campaign::montecarlo::Design>>,
    /// Grid levels of a Morris design: even, ≥ 2 (default 4).
    #[serde(default)]
    #[schemars(with = "Option<u64>")]
    pub levels: Option<Spanned<u64>>,
    /// `[montecarlo.param."PATH"]`: the distribution of each dispersed parameter.
    #[serde(default)]
    #[schemars(with = "BTreeMap<String, DistSpec>")]
    pub param: BTreeMap<Spanned<String>, Spanned<DistSpec>>,
}

/// A distribution, tagged by `dist`.
#[derive(Debug, Deserialize, JsonSchema, Clone, Copy, PartialEq)]
#[serde(tag = "dist", rename_all = "snake_case", deny_unknown_fields)]
pub enum DistSpec {
    /// Uniform on `[low, high)`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound, > low.
        high: f64,
    },
    /// Normal with mean `mean` and standard deviation `std` (> 0).
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation, > 0.
        std: f64,
    },
    /// Normal(`mean`, `std`) restricted to `[low, high]`.
    TruncatedNormal {
        /// Mean of the untruncated normal.
        mean: f64,
        /// Standard deviation of the untruncated normal, > 0.
        std: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound, > low.
        high: f64,
    },
    /// `exp(N(ln median, sigma²))`: positive, with median `median` (> 0).
    Lognormal {
        /// Median, > 0.
        median: f64,
        /// Standard deviation of `ln x`, > 0.
        sigma: f64,
    },
    /// `exp(U(ln low, ln high))`: every decade equally likely; `0 < low < high`.
    Loguniform {
        /// Lower bound, > 0.
        low: f64,
        /// Upper bound, > low.
        high: f64,
    },
}

/// The schema of an optional word: one of the serde names of `T`'s variants.
fn word_schema<T: serde::de::DeserializeOwned>() -> schemars::Schema {
    let mut words: Vec<serde_json::Value> = super::registry::words_of::<T>()
        .iter()
        .map(|w| (*w).into())
        .collect();
    words.push(serde_json::Value::Null);
    schemars::json_schema!({ "type": ["string", "null"], "enum": words })
}

fn sequence_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
    word_schema::<crate::campaign::montecarlo::Sequence>()
}

fn design_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
    word_schema::<crate::campaign::montecarlo::Design>()
}

fn integrator_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
    word_schema::<crate::discretize::Integrator>()
}

fn fidelity_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
    word_schema::<crate::testbed::Fidelity>()
}

/// The schema definition and key of a registered parameter the file gives, if it does.
fn schema_place(d: &super::registry::ParamDef) -> Option<(&'static str, &'static str)> {
    use super::registry::Kind;
    if d.spec.is_none() && !matches!(d.kind, Kind::Seed | Kind::Word(_)) {
        return None;
    }
    let (table, key) = d.path.rsplit_once('.')?;
    let def = match table {
        "scaling" => "ScalingSpec",
        "prototype" => "PrototypeSpec",
        "prototype.test_mass.1" | "prototype.test_mass.2" => "TestMassSpec",
        "controller" => "ControllerSpec",
        "thrusters" => "ThrustersSpec",
        "disturbance" => "DisturbanceSpec",
        "sim" => "SimSpec",
        "model" => "ModelSpec",
        "noise" => "NoiseTableSpec",
        "testbed" => "TestbedSpec",
        _ => return None,
    };
    Some((def, key))
}

/// The JSON Schema of campaign files, as committed in `schemas/campaign.schema.json`.
///
/// The parameters' descriptions come from the registry, and every place that names a
/// parameter path (an axis, a `[derived]` key or source, a dispersed parameter) lists
/// the registered paths.
pub fn json_schema() -> String {
    let mut schema = schemars::schema_for!(CampaignSpec);
    for d in super::registry::PARAMS {
        if let Some((def, key)) = schema_place(d)
            && let Some(field) = schema.pointer_mut(&format!("/$defs/{def}/properties/{key}"))
        {
            field["description"] = d.description().into();
        }
    }
    let paths: Vec<serde_json::Value> = super::registry::paths().map(Into::into).collect();
    let defs = schema
        .pointer_mut("/$defs")
        .and_then(|d| d.as_object_mut())
        .expect("the schema has definitions");
    defs.insert(
        "ParamPath".into(),
        serde_json::json!({
            "description": "A campaign parameter path (one entry of the parameter registry).",
            "type": "string",
            "enum": paths,
        }),
    );
    let path_ref = serde_json::json!({ "$ref": "#/$defs/ParamPath" });
    for (at, key) in [
        ("/$defs/AxisSpec/properties/param", None),
        ("/$defs/DerivedSpec/properties/of", None),
        ("/properties/derived", Some("propertyNames")),
        (
            "/$defs/MonteCarloSpec/properties/param",
            Some("propertyNames"),
        ),
    ] {
        let field = schema
            .pointer_mut(at)
            .expect("the spec names parameters here");
        match key {
            None => field["$ref"] = path_ref["$ref"].clone(),
            Some(key) => field[key] = path_ref.clone(),
        }
    }
    serde_json::to_string_pretty(&schema).expect("a schema serialises") + "\n"
}

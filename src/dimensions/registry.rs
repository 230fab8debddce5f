//! The physical variables of the prototype and model systems, with their dimensions.
//!
//! One entry stands for a quantity on both sides: `P'` in the space prototype and `P` in
//! the ground model, related by `λ_P = P/P'` (eq. 38). Symbols are written in the
//! prototype's primed notation.
//!
//! Ids follow `{quantity}_{subject}[_{axis}]_{unit}`, with subjects `sc` (the satellite
//! body, or the air-bearing testbed on the ground) and `tm1`/`tm2` (the test masses, or
//! the inverted pendulums), and units spelt as in the campaign files (`_n_per_rthz`).

use serde::Serialize;

use super::DimensionError;
use super::dimension::Dimension;

/// Where a variable comes from, so that an analysis can be restricted to, say, Table 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The 27 variables of Table 1, the system the paper's Pi groups (eq. 12) describe.
    Table1,
    /// Constant geometry of eq. (7) that Table 1 leaves out (the sensitive-axis angles).
    Geometry,
    /// The PID gains of Table 2 and eq. (54).
    ControlGain,
    /// Controller signals of eq. (54): errors, their integrals and rates.
    ControlSignal,
    /// Simulation settings, disturbances, actuator and sizing quantities (eqs. 40–47, 60).
    Simulation,
    /// Noise amplitude spectral densities and shaping-filter corner frequencies.
    Noise,
}

/// A physical variable: identity, notation, dimension and unit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Variable {
    /// Stable snake_case id, suffixed with the SI unit.
    pub id: &'static str,
    /// Prototype symbol, e.g. `F'_x`.
    pub symbol: &'static str,
    /// Symbol of its scale factor `λ_P = P/P'` (eq. 38), e.g. `λ_Fx`.
    pub lambda: &'static str,
    /// Exponents over the base dimensions.
    pub dimension: Dimension,
    /// SI unit, e.g. `N·m`.
    pub unit: &'static str,
    /// Provenance.
    pub source: Source,
    /// What the quantity is, on each side where the two differ.
    pub description: &'static str,
}

/// A set of variables with unique ids.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Registry {
    vars: Vec<Variable>,
}

impl Registry {
    /// Builds a registry, refusing duplicate ids (a lookup by id must be unambiguous).
    pub fn new(vars: Vec<Variable>) -> Result<Self, DimensionError> {
        for (i, v) in vars.iter().enumerate() {
            if vars[..i].iter().any(|w| w.id == v.id) {
                return Err(DimensionError::DuplicateVariable {
                    id: v.id.to_string(),
                });
            }
        }
        Ok(Registry { vars })
    }

    /// Every variable of dfsim, in a stable order: Table 1 first, as printed.
    pub fn standard() -> Self {
        Registry::new(standard_variables()).expect("the standard registry has unique ids")
    }

    /// The variables of one [`Source`], in registry order.
    pub fn from_source(&self, source: Source) -> Vec<Variable> {
        self.vars
            .iter()
            .filter(|v| v.source == source)
            .copied()
            .collect()
    }

    /// Looks a variable up by id.
    pub fn get(&self, id: &str) -> Option<&Variable> {
        self.vars.iter().find(|v| v.id == id)
    }

    /// Looks a variable up by id, with an error that lists the known ids.
    pub fn require(&self, id: &str) -> Result<&Variable, DimensionError> {
        self.get(id).ok_or_else(|| DimensionError::UnknownVariable {
            id: id.to_string(),
            known: self.ids().join(", "),
        })
    }

    /// All variables, in registry order.
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    /// All ids, in registry order.
    pub fn ids(&self) -> Vec<&'static str> {
        self.vars.iter().map(|v| v.id).collect()
    }
}

/// `M^m L_sc^lsc L_tm^ltm T^t`.
fn d(m: i64, lsc: i64, ltm: i64, t: i64) -> Dimension {
    Dimension::new(m, lsc, ltm, t)
}

/// Amplitude spectral density of a quantity of dimension `q`: `q·T^(1/2)` (per √Hz).
fn asd(q: Dimension) -> Dimension {
    q * Dimension::per_root_hz()
}

fn var(
    id: &'static str,
    symbol: &'static str,
    lambda: &'static str,
    dimension: Dimension,
    unit: &'static str,
    source: Source,
    description: &'static str,
) -> Variable {
    Variable {
        id,
        symbol,
        lambda,
        dimension,
        unit,
        source,
        description,
    }
}

// One row per variable reads as a table; rustfmt would split each into eight lines.
#[rustfmt::skip]
fn standard_variables() -> Vec<Variable> {
    use Source::*;
    let length_sc = d(0, 1, 0, 0);
    let length_tm = d(0, 0, 1, 0);
    let time = d(0, 0, 0, 1);
    let mass = d(1, 0, 0, 0);
    let force_sc = d(1, 1, 0, -2);
    let force_tm = d(1, 0, 1, -2);
    let torque = d(1, 2, 0, -2);
    vec![
        // Table 1, inertial (body) frame lengths [L_sc].
        var("pos_tm1_x_m", "x'_p1", "λ_xp1", length_sc, "m", Table1, "nominal x position of test mass 1 (pendulum 1 shaft) in the body frame"),
        var("pos_tm2_x_m", "x'_p2", "λ_xp2", length_sc, "m", Table1, "nominal x position of test mass 2 (pendulum 2 shaft) in the body frame"),
        var("pos_tm1_y_m", "y'_p1", "λ_yp1", length_sc, "m", Table1, "nominal y position of test mass 1 (pendulum 1 shaft) in the body frame"),
        var("pos_tm2_y_m", "y'_p2", "λ_yp2", length_sc, "m", Table1, "nominal y position of test mass 2 (pendulum 2 shaft) in the body frame"),
        var("disp_sc_x_m", "x'", "λ_x", length_sc, "m", Table1, "body (testbed) displacement along x; default basic variable"),
        var("disp_sc_y_m", "y'", "λ_y", length_sc, "m", Table1, "body (testbed) displacement along y"),
        // Table 1, test-mass frame lengths [L_tm].
        var("disp_tm1_m", "x'_1", "λ_x1", length_tm, "m", Table1, "test mass 1 (pendulum 1 monitoring point) displacement on its sensitive axis; default basic variable"),
        var("disp_tm2_m", "x'_2", "λ_x2", length_tm, "m", Table1, "test mass 2 (pendulum 2 monitoring point) displacement on its sensitive axis"),
        var("time_s", "t'", "λ_t", time, "s", Table1, "time; default basic variable"),
        var("mass_sc_kg", "M'", "λ_M", mass, "kg", Table1, "satellite (testbed) mass; default basic variable"),
        var("mass_tm1_kg", "m'_1", "λ_m1", mass, "kg", Table1, "test mass 1; on the ground the pendulum's equivalent mass m̃_1 = J_1/(L_1 d_1), eq. (15)"),
        var("mass_tm2_kg", "m'_2", "λ_m2", mass, "kg", Table1, "test mass 2; on the ground the pendulum's equivalent mass m̃_2, eq. (15)"),
        var("force_sc_x_n", "F'_x", "λ_Fx", force_sc, "N", Table1, "resultant force on the body along x"),
        var("force_sc_y_n", "F'_y", "λ_Fy", force_sc, "N", Table1, "resultant force on the body along y"),
        var("force_tm1_n", "f'_1x", "λ_f1x", force_tm, "N", Table1, "force on test mass 1 along its sensitive axis"),
        var("force_tm2_n", "f'_2x", "λ_f2x", force_tm, "N", Table1, "force on test mass 2 along its sensitive axis"),
        var("acc_sc_x_m_per_s2", "ẍ'", "λ_ẍ", d(0, 1, 0, -2), "m/s^2", Table1, "body acceleration along x"),
        var("acc_sc_y_m_per_s2", "ÿ'", "λ_ÿ", d(0, 1, 0, -2), "m/s^2", Table1, "body acceleration along y"),
        var("acc_tm1_m_per_s2", "ẍ'_1", "λ_ẍ1", d(0, 0, 1, -2), "m/s^2", Table1, "test mass 1 acceleration on its sensitive axis"),
        var("acc_tm2_m_per_s2", "ẍ'_2", "λ_ẍ2", d(0, 0, 1, -2), "m/s^2", Table1, "test mass 2 acceleration on its sensitive axis"),
        var("stiffness_tm1_per_s2", "K'_1", "λ_K1", d(0, 0, 0, -2), "s^-2", Table1, "test mass 1 stiffness per unit mass; on the ground the pendulum's equivalent stiffness (k_1 − m_1 g e_1)/J_1, eq. (15)"),
        var("stiffness_tm2_per_s2", "K'_2", "λ_K2", d(0, 0, 0, -2), "s^-2", Table1, "test mass 2 stiffness per unit mass; on the ground the pendulum's equivalent stiffness, eq. (15)"),
        var("torque_sc_z_nm", "T'_z", "λ_Tz", torque, "N·m", Table1, "torque on the body about z"),
        var("inertia_sc_z_kg_m2", "I'_z", "λ_Iz", d(1, 2, 0, 0), "kg·m^2", Table1, "body (testbed) moment of inertia about z"),
        var("angle_sc_rad", "φ'", "λ_φ", Dimension::ONE, "rad", Table1, "body attitude angle about z"),
        var("rate_sc_rad_per_s", "φ̇'", "λ_φ̇", d(0, 0, 0, -1), "rad/s", Table1, "body angular velocity about z"),
        var("angacc_sc_rad_per_s2", "φ̈'", "λ_φ̈", d(0, 0, 0, -2), "rad/s^2", Table1, "body angular acceleration about z"),
        // Geometry of eq. (7) left out of Table 1.
        var("angle_tm1_axis_rad", "φ'_1", "λ_φ1", Dimension::ONE, "rad", Geometry, "constant angle of test mass 1's sensitive axis to the body x axis, eq. (7)"),
        var("angle_tm2_axis_rad", "φ'_2", "λ_φ2", Dimension::ONE, "rad", Geometry, "constant angle of test mass 2's sensitive axis to the body x axis, eq. (7)"),
        // Table 2: PID gains of eq. (54).
        var("gain_p_x_n_per_m", "K'_px", "λ_Kpx", d(1, 0, 0, -2), "N/m", ControlGain, "proportional gain, x axis"),
        var("gain_i_x_n_per_m_s", "K'_ix", "λ_Kix", d(1, 0, 0, -3), "N/(m·s)", ControlGain, "integral gain, x axis"),
        var("gain_d_x_n_s_per_m", "K'_dx", "λ_Kdx", d(1, 0, 0, -1), "N·s/m", ControlGain, "derivative gain, x axis"),
        var("gain_p_y_n_per_m", "K'_py", "λ_Kpy", d(1, 0, 0, -2), "N/m", ControlGain, "proportional gain, y axis"),
        var("gain_i_y_n_per_m_s", "K'_iy", "λ_Kiy", d(1, 0, 0, -3), "N/(m·s)", ControlGain, "integral gain, y axis"),
        var("gain_d_y_n_s_per_m", "K'_dy", "λ_Kdy", d(1, 0, 0, -1), "N·s/m", ControlGain, "derivative gain, y axis"),
        var("gain_p_phi_nm_per_rad", "K'_pφ", "λ_Kpφ", d(1, 2, 0, -2), "N·m/rad", ControlGain, "proportional gain, φ axis"),
        var("gain_i_phi_nm_per_rad_s", "K'_iφ", "λ_Kiφ", d(1, 2, 0, -3), "N·m/(rad·s)", ControlGain, "integral gain, φ axis"),
        var("gain_d_phi_nm_s_per_rad", "K'_dφ", "λ_Kdφ", d(1, 2, 0, -1), "N·m·s/rad", ControlGain, "derivative gain, φ axis"),
        // Controller signals of eq. (54).
        var("err_x_m", "e'_x", "λ_ex", length_sc, "m", ControlSignal, "controller input error along x, eq. (53)"),
        var("err_x_int_m_s", "∫e'_x", "λ_∫ex", d(0, 1, 0, 1), "m·s", ControlSignal, "time integral of the x error"),
        var("err_x_rate_m_per_s", "ė'_x", "λ_ėx", d(0, 1, 0, -1), "m/s", ControlSignal, "rate of the x error"),
        var("err_y_m", "e'_y", "λ_ey", length_sc, "m", ControlSignal, "controller input error along y, eq. (53)"),
        var("err_y_int_m_s", "∫e'_y", "λ_∫ey", d(0, 1, 0, 1), "m·s", ControlSignal, "time integral of the y error"),
        var("err_y_rate_m_per_s", "ė'_y", "λ_ėy", d(0, 1, 0, -1), "m/s", ControlSignal, "rate of the y error"),
        var("err_phi_rad", "e'_φ", "λ_eφ", Dimension::ONE, "rad", ControlSignal, "controller input error in φ, eq. (53)"),
        var("err_phi_int_rad_s", "∫e'_φ", "λ_∫eφ", time, "rad·s", ControlSignal, "time integral of the φ error"),
        var("err_phi_rate_rad_per_s", "ė'_φ", "λ_ėφ", d(0, 0, 0, -1), "rad/s", ControlSignal, "rate of the φ error"),
        var("setpoint_tm1_m", "x'_1d", "λ_x1d", length_tm, "m", ControlSignal, "set value of test mass 1's displacement, eq. (53)"),
        var("setpoint_tm2_m", "x'_2d", "λ_x2d", length_tm, "m", ControlSignal, "set value of test mass 2's displacement, eq. (53)"),
        var("setpoint_phi_rad", "φ'_d", "λ_φd", Dimension::ONE, "rad", ControlSignal, "set value of the attitude, eq. (53)"),
        // Simulation settings, disturbances, actuators and sizing.
        var("control_period_s", "T'_c", "λ_Tc", time, "s", Simulation, "controller sampling period"),
        var("integration_step_s", "h'", "λ_h", time, "s", Simulation, "integrator time step"),
        var("disturbance_start_s", "t'_d", "λ_td", time, "s", Simulation, "start time of the disturbance impulse"),
        var("disturbance_duration_s", "τ'_d", "λ_τd", time, "s", Simulation, "duration of the disturbance impulse (Table 7)"),
        var("experiment_time_s", "t'_exp", "λ_texp", time, "s", Simulation, "simulated experiment length (Table 7)"),
        var("disturbance_force_x_n", "F'_dx", "λ_Fdx", force_sc, "N", Simulation, "disturbance force on the body along x (Table 7)"),
        var("disturbance_force_y_n", "F'_dy", "λ_Fdy", force_sc, "N", Simulation, "disturbance force on the body along y (Table 7)"),
        var("disturbance_torque_z_nm", "T'_dz", "λ_Tdz", torque, "N·m", Simulation, "disturbance torque on the body about z (Table 7)"),
        var("force_thruster_n", "F'_thr", "λ_Fthr", force_sc, "N", Simulation, "thrust of a single thruster, T_i of eq. (60)"),
        var("thrust_max_n", "T'_max", "λ_Tmax", force_sc, "N", Simulation, "saturation limit of a single thruster"),
        var("force_control_max_n", "F'_cmax", "λ_Fcmax", force_sc, "N", Simulation, "largest control force the actuators provide, eq. (44)"),
        var("acc_max_m_per_s2", "a'_max", "λ_amax", d(0, 1, 0, -2), "m/s^2", Simulation, "largest body acceleration, eqs. (44)–(46)"),
        var("alloc_torque_arm_m", "A'_3j", "λ_A3", length_sc, "m", Simulation, "torque row of the thrust efficiency matrix A (lever arms), eq. (A7)"),
        var("thruster_pos_m", "p'_j", "λ_p", length_sc, "m", Simulation, "thruster mounting position on the body (Table 6)"),
        var("size_sc_m", "d'_sc", "λ_dsc", length_sc, "m", Simulation, "satellite (testbed) size, eq. (40)"),
        var("disp_tm_max_m", "d'_max", "λ_dmax", length_tm, "m", Simulation, "largest test-mass excursion on its sensitive axis, eq. (43)"),
        // Noise: ASD of a quantity q has dimension q·T^(1/2) (per √Hz).
        var("asd_thrust_n_per_rthz", "√S'_F", "λ_SF", asd(force_sc), "N/√Hz", Noise, "thrust noise amplitude spectral density"),
        var("asd_torque_nm_per_rthz", "√S'_T", "λ_ST", asd(torque), "N·m/√Hz", Noise, "torque noise amplitude spectral density"),
        var("asd_force_tm_n_per_rthz", "√S'_f", "λ_Sf", asd(force_tm), "N/√Hz", Noise, "test-mass disturbance force amplitude spectral density"),
        var("asd_sensor_x_m_per_rthz", "√S'_x", "λ_Sx", asd(length_sc), "m/√Hz", Noise, "x sensor noise amplitude spectral density"),
        var("asd_sensor_y_m_per_rthz", "√S'_y", "λ_Sy", asd(length_sc), "m/√Hz", Noise, "y sensor noise amplitude spectral density"),
        var("asd_sensor_tm1_m_per_rthz", "√S'_x1", "λ_Sx1", asd(length_tm), "m/√Hz", Noise, "test mass 1 sensor noise amplitude spectral density"),
        var("asd_sensor_tm2_m_per_rthz", "√S'_x2", "λ_Sx2", asd(length_tm), "m/√Hz", Noise, "test mass 2 sensor noise amplitude spectral density"),
        var("asd_sensor_phi_rad_per_rthz", "√S'_φ", "λ_Sφ", asd(Dimension::ONE), "rad/√Hz", Noise, "attitude sensor noise amplitude spectral density"),
        var("corner_freq_actuator_hz", "f'_cF", "λ_fcF", d(0, 0, 0, -1), "Hz", Noise, "corner frequency of the actuator noise shaping filter"),
        var("corner_freq_sensor_hz", "f'_cs", "λ_fcs", d(0, 0, 0, -1), "Hz", Noise, "corner frequency of the sensor noise shaping filter"),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table1_has_the_papers_27_variables() {
        assert_eq!(Registry::standard().from_source(Source::Table1).len(), 27);
    }

    #[test]
    fn derivatives_carry_time_powers() {
        let r = Registry::standard();
        let dim = |id| r.get(id).unwrap().dimension;
        let t = dim("time_s");
        assert_eq!(dim("acc_sc_x_m_per_s2"), dim("disp_sc_x_m") / (t * t));
        assert_eq!(dim("acc_tm1_m_per_s2"), dim("disp_tm1_m") / (t * t));
        assert_eq!(dim("rate_sc_rad_per_s"), dim("angle_sc_rad") / t);
        assert_eq!(dim("err_x_int_m_s"), dim("err_x_m") * t);
    }

    #[test]
    fn duplicate_ids_are_refused() {
        let v = Registry::standard().variables()[0];
        let err = Registry::new(vec![v, v]).unwrap_err();
        assert!(matches!(err, DimensionError::DuplicateVariable { ref id } if id == v.id));
    }
}

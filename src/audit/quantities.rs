//! The model-side quantities the audit compares, each tied to its registry variable.
//!
//! One row per scalar of a [`Scenario`] that the scaling laws determine. Adding a model
//! quantity (a noise level, a filter constant) means one row here and, if its dimension is
//! new, one variable in [`crate::dimensions::Registry::standard`].

use crate::scenario::Scenario;

/// A scalar of a scenario, its path on the model side and the variable whose law scales it.
#[derive(Clone, Copy)]
pub struct Quantity {
    /// Model-side path as reported, e.g. `model.kp_x`. Paths that the campaign file can
    /// set (`model.kp_x`, `model.period_s`) are spelt exactly as its keys.
    pub path: &'static str,
    /// Id of the registry variable (dimension, law and Pi group).
    pub variable: &'static str,
    /// Reads the value; `None` when the scenario does not have it (no thrust limit).
    pub get: fn(&Scenario) -> Option<f64>,
}

impl core::fmt::Debug for Quantity {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Quantity({} ~ {})", self.path, self.variable)
    }
}

const fn q(
    path: &'static str,
    variable: &'static str,
    get: fn(&Scenario) -> Option<f64>,
) -> Quantity {
    Quantity {
        path,
        variable,
        get,
    }
}

/// Every model-side quantity the laws determine: plant, controller, timing, disturbance.
///
/// The noise levels and filter constants of the registry (`asd_*`, `corner_freq_*`) join
/// this list once a [`Scenario`] carries them.
// One row per quantity reads as a table.
#[rustfmt::skip]
pub const QUANTITIES: &[Quantity] = &[
    q("model.mass_kg", "mass_sc_kg", |s| Some(s.plant.mass_kg)),
    q("model.inertia_kg_m2", "inertia_sc_z_kg_m2", |s| Some(s.plant.inertia_kg_m2)),
    q("model.test_mass.1.mass_kg", "mass_tm1_kg", |s| Some(s.plant.test_masses[0].mass_kg)),
    q("model.test_mass.1.stiffness_per_s2", "stiffness_tm1_per_s2", |s| Some(s.plant.test_masses[0].stiffness_per_s2)),
    q("model.test_mass.1.x_m", "pos_tm1_x_m", |s| Some(s.plant.test_masses[0].x_m)),
    q("model.test_mass.1.y_m", "pos_tm1_y_m", |s| Some(s.plant.test_masses[0].y_m)),
    q("model.test_mass.1.axis_angle_rad", "angle_tm1_axis_rad", |s| Some(s.axis_angle_rad[0])),
    q("model.test_mass.2.mass_kg", "mass_tm2_kg", |s| Some(s.plant.test_masses[1].mass_kg)),
    q("model.test_mass.2.stiffness_per_s2", "stiffness_tm2_per_s2", |s| Some(s.plant.test_masses[1].stiffness_per_s2)),
    q("model.test_mass.2.x_m", "pos_tm2_x_m", |s| Some(s.plant.test_masses[1].x_m)),
    q("model.test_mass.2.y_m", "pos_tm2_y_m", |s| Some(s.plant.test_masses[1].y_m)),
    q("model.test_mass.2.axis_angle_rad", "angle_tm2_axis_rad", |s| Some(s.axis_angle_rad[1])),
    q("model.kp_x", "gain_p_x_n_per_m", |s| Some(s.gains.kp[0])),
    q("model.ki_x", "gain_i_x_n_per_m_s", |s| Some(s.gains.ki[0])),
    q("model.kd_x", "gain_d_x_n_s_per_m", |s| Some(s.gains.kd[0])),
    q("model.kp_y", "gain_p_y_n_per_m", |s| Some(s.gains.kp[1])),
    q("model.ki_y", "gain_i_y_n_per_m_s", |s| Some(s.gains.ki[1])),
    q("model.kd_y", "gain_d_y_n_s_per_m", |s| Some(s.gains.kd[1])),
    q("model.kp_phi", "gain_p_phi_nm_per_rad", |s| Some(s.gains.kp[2])),
    q("model.ki_phi", "gain_i_phi_nm_per_rad_s", |s| Some(s.gains.ki[2])),
    q("model.kd_phi", "gain_d_phi_nm_s_per_rad", |s| Some(s.gains.kd[2])),
    q("model.period_s", "control_period_s", |s| Some(s.control_period_s)),
    q("model.setpoint_x1_m", "setpoint_tm1_m", |s| Some(s.setpoint[0])),
    q("model.setpoint_x2_m", "setpoint_tm2_m", |s| Some(s.setpoint[1])),
    q("model.setpoint_phi_rad", "setpoint_phi_rad", |s| Some(s.setpoint[2])),
    q("model.max_thrust_n", "thrust_max_n", |s| s.max_thrust_n),
    q("model.disturbance.force_x_n", "disturbance_force_x_n", |s| Some(s.disturbance.wrench[0])),
    q("model.disturbance.force_y_n", "disturbance_force_y_n", |s| Some(s.disturbance.wrench[1])),
    q("model.disturbance.torque_z_n_m", "disturbance_torque_z_nm", |s| Some(s.disturbance.wrench[2])),
    q("model.disturbance.start_s", "disturbance_start_s", |s| Some(s.disturbance.start_s)),
    q("model.disturbance.duration_s", "disturbance_duration_s", |s| Some(s.disturbance.duration_s)),
    q("model.duration_s", "experiment_time_s", |s| Some(s.duration_s)),
    q("model.step_s", "integration_step_s", |s| Some(s.step_s)),
];

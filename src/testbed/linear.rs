//! The testbed linearised at rest, in the coordinates z = (x, y, φ, x1, x2) of eqs. (14)/(16).
//!
//! At q = 0, q̇ = 0 the bias h is quadratic in q̇ and drops out, sin θ → θ and cos θ → 1, so
//! ```text
//! M0 z̈ + C0 ż + K0 z = B0 u,   u = (F_x, F_y, T_z, f_1, f_2),   θ_i = x_i / L_i
//! ```
//! with M0 = T M(0) T, K0 = T diag(0, 0, 0, k_i − m_i g e_i) T, C0 = diag(b_x, b_y, b_φ, 0, 0)
//! and B0 = T diag(1, 1, 1, d_1, d_2), T = diag(1, 1, 1, 1/L_1, 1/L_2). Row x_i of this system,
//! divided by its diagonal J_i/L_i², reads
//! ```text
//! (m_i e_i L_i / J_i) [cos φ_i ẍ + sin φ_i ÿ + (x_pi sin φ_i − y_pi cos φ_i) φ̈] + ẍ_i + K_i x_i
//!     = f_i L_i d_i / J_i = f_i / m̃_i
//! ```
//! which is eq. (16) exactly once condition (50) holds, whatever m_i/M. The platform rows are
//! eq. (14) plus the pendulums' mass, first moment and yaw inertia, which vanish as m_i/M → 0
//! (the step (26) → (14)).

use super::{PhysicalTestbed, idx};
use crate::plant::{Input, NQ, NX, Plant};
use nalgebra::{Matrix5, SMatrix};

/// The linearisation at rest, M0 z̈ + C0 ż + K0 z = B0 u in z = (x, y, φ, x1, x2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearization {
    /// M0, symmetric positive definite (kg, kg·m, kg·m² by entry).
    pub mass: Matrix5<f64>,
    /// C0, air-bearing damping.
    pub damping: Matrix5<f64>,
    /// K0, symmetric; only the pendulum block k_i − m_i g e_i (over L_i²) is non-zero.
    pub stiffness: Matrix5<f64>,
    /// B0, from u = (F_x N, F_y N, T_z N·m, f_1 N, f_2 N) to generalised forces in z.
    pub input: Matrix5<f64>,
}

/// A linear second-order system solved for its accelerations, z̈ = −A_K z − A_C ż + G u:
/// the form in which the ideal plant of eqs. (14)/(16) and the testbed can be compared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelerationForm {
    /// A_K = M0⁻¹ K0 (s⁻² by entry for like units).
    pub stiffness: Matrix5<f64>,
    /// A_C = M0⁻¹ C0 (s⁻¹).
    pub damping: Matrix5<f64>,
    /// G = M0⁻¹ B0 (1/kg, 1/(kg·m), … by entry).
    pub input: Matrix5<f64>,
}

impl Linearization {
    /// Solves for the accelerations; `None` if M0 is not positive definite.
    pub fn acceleration_form(&self) -> Option<AccelerationForm> {
        let ch = self.mass.cholesky()?;
        Some(AccelerationForm {
            stiffness: ch.solve(&self.stiffness),
            damping: ch.solve(&self.damping),
            input: ch.solve(&self.input),
        })
    }
}

impl AccelerationForm {
    /// The ideal plant's eqs. (14)/(16) in this form, read off column by column: the plant is
    /// linear, so its response to unit states and unit inputs is the matrices themselves.
    pub fn of_ideal_plant(plant: &Plant<f64>) -> Self {
        let mut stiffness = SMatrix::<f64, 5, 5>::zeros();
        let mut input = SMatrix::<f64, 5, 5>::zeros();
        for j in 0..NQ {
            let mut x = [0.0; NX];
            x[j] = 1.0;
            let a = plant.accelerations(&x, &Input::zero());
            let mut u = Input::zero();
            if j < 3 {
                u.wrench[j] = 1.0;
            } else {
                u.tm_force_n[j - 3] = 1.0;
            }
            let g = plant.accelerations(&[0.0; NX], &u);
            for i in 0..NQ {
                stiffness[(i, j)] = -a[i];
                input[(i, j)] = g[i];
            }
        }
        Self {
            stiffness,
            damping: Matrix5::zeros(),
            input,
        }
    }
}

impl PhysicalTestbed {
    /// The linearisation at rest in z = (x, y, φ, x1 = L_1 θ_1, x2 = L_2 θ_2), for comparison
    /// with eqs. (14)/(16). Exact: no m ≪ M assumption is made here.
    pub fn linearize_at_rest(&self) -> Linearization {
        let m = self.mass_matrix(&[0.0; NQ]);
        let mut t = Matrix5::identity();
        let mut k = Matrix5::zeros();
        let mut b = Matrix5::identity();
        for (i, p) in self.pendulums.iter().enumerate() {
            let j = idx::THETA1 + i;
            t[(j, j)] = 1.0 / p.monitor_distance_m;
            // ∂²U/∂θ² at rest (eq. 30's K).
            k[(j, j)] = p.shaft_stiffness_n_m_per_rad - p.mass_kg * self.g * p.com_distance_m;
            // Q_θ = f d (eq. 28).
            b[(j, j)] = p.force_arm_m;
        }
        let d = &self.platform.damping;
        let c = Matrix5::from_diagonal(&nalgebra::Vector5::new(d[0], d[1], d[2], 0.0, 0.0));
        Linearization {
            mass: t * m * t,
            damping: t * c * t,
            stiffness: t * k * t,
            input: t * b,
        }
    }
}

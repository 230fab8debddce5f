//! The ideal planar plant shared by the space prototype and the ground model.
//!
//! Prototype, eqs. (5) and (7):
//! ```text
//! ẍ' = F'_x/M',  ÿ' = F'_y/M',  φ̈' = T'_z/I'_z                                  (5)
//! ẍ'_i + K'_i x'_i = f'_i/m'_i − cos φ'_i (ẍ' − y'_pi φ̈') − sin φ'_i (ÿ' + x'_pi φ̈')   (7)
//! ```
//! Ideal ground model, eqs. (14) and (16): the same equations without primes, with the test
//! masses replaced by inverted pendulums of equivalent stiffness K_i and equivalent mass m̃_i
//! (eq. 15, [`equivalent_pendulum`]). The two share this one code path and differ only in
//! parameters; that is what makes similarity hold by construction where the laws are applied.
//!
//! Forces act along the plant axes as in eq. (5) (the paper's planar model does not rotate
//! them by φ), so the plant is linear. The state is `[x, y, φ, x1, x2, ẋ, ẏ, φ̇, ẋ1, ẋ2]`;
//! plain arrays rather than `SVector` keep the scalar type down to [`Real`], which a SIMD
//! lane type can implement without nalgebra's trait tower.

use crate::real::Real;

/// Number of generalised coordinates: x, y, φ, x1, x2.
pub const NQ: usize = 5;
/// Length of the state vector (coordinates then velocities).
pub const NX: usize = 2 * NQ;

/// Index of each coordinate in the state vector.
pub mod idx {
    /// Platform / satellite x (m).
    pub const X: usize = 0;
    /// Platform / satellite y (m).
    pub const Y: usize = 1;
    /// Attitude φ (rad).
    pub const PHI: usize = 2;
    /// Test mass 1 displacement along its sensitive axis (m).
    pub const X1: usize = 3;
    /// Test mass 2 displacement along its sensitive axis (m).
    pub const X2: usize = 4;
}

/// One test mass (or its pendulum equivalent) on its sensitive axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestMass<T> {
    /// K_i, stiffness per unit mass (s⁻²); negative for the unstable electrostatic case.
    pub stiffness_per_s2: T,
    /// m'_i (prototype) or m̃_i (model), the mass the control force f_i acts on (kg).
    pub mass_kg: T,
    /// x_pi, position of the test mass (pendulum shaft) in the body frame (m).
    pub x_m: T,
    /// y_pi (m).
    pub y_m: T,
    /// cos φ_i of the sensitive-axis angle φ_i.
    pub cos_axis: T,
    /// sin φ_i.
    pub sin_axis: T,
}

/// Parameters of eqs. (5)/(7) or (14)/(16).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant<T> {
    /// M' or M (kg).
    pub mass_kg: T,
    /// I'_z or I_z (kg·m²).
    pub inertia_kg_m2: T,
    /// The two test masses.
    pub test_masses: [TestMass<T>; 2],
}

/// Inputs held constant over one integration step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Input<T> {
    /// (F_x N, F_y N, T_z N·m) on the platform: thrusters plus disturbance.
    pub wrench: [T; 3],
    /// (f_1, f_2) N on the test masses; zero in displacement mode.
    pub tm_force_n: [T; 2],
}

impl<T: Real> Input<T> {
    /// No force anywhere.
    pub fn zero() -> Self {
        Self {
            wrench: [T::zero(); 3],
            tm_force_n: [T::zero(); 2],
        }
    }
}

impl<T: Real> Plant<T> {
    /// Accelerations q̈ for coordinates `q` under `u`: eqs. (5)/(14) then (7)/(16).
    #[inline(always)]
    pub fn accelerations(&self, q: &[T; NX], u: &Input<T>) -> [T; NQ] {
        // eq. (5)/(14)
        let ax = u.wrench[0] / self.mass_kg;
        let ay = u.wrench[1] / self.mass_kg;
        let aphi = u.wrench[2] / self.inertia_kg_m2;
        let mut a = [ax, ay, aphi, T::zero(), T::zero()];
        for (i, tm) in self.test_masses.iter().enumerate() {
            // eq. (7)/(16): ẍ_i = f_i/m_i − K_i x_i − cos φ_i (ẍ − y_pi φ̈) − sin φ_i (ÿ + x_pi φ̈)
            let along = tm.cos_axis * (ax - tm.y_m * aphi) + tm.sin_axis * (ay + tm.x_m * aphi);
            a[idx::X1 + i] =
                u.tm_force_n[i] / tm.mass_kg - tm.stiffness_per_s2 * q[idx::X1 + i] - along;
        }
        a
    }

    /// State derivative ẋ = f(x, u) of the first-order system.
    #[inline(always)]
    pub fn derivative(&self, x: &[T; NX], u: &Input<T>, dx: &mut [T; NX]) {
        let a = self.accelerations(x, u);
        dx[..NQ].copy_from_slice(&x[NQ..]);
        dx[NQ..].copy_from_slice(&a);
    }

    /// One classical fourth-order Runge–Kutta step of length `h` with `u` held (zero-order hold).
    #[inline(always)]
    pub fn rk4_step(&self, x: &mut [T; NX], u: &Input<T>, h: T) {
        let half = h * T::splat(0.5);
        let sixth = h / T::splat(6.0);
        let two = T::splat(2.0);
        let mut k1 = [T::zero(); NX];
        let mut k2 = [T::zero(); NX];
        let mut k3 = [T::zero(); NX];
        let mut k4 = [T::zero(); NX];
        let mut tmp = [T::zero(); NX];
        self.derivative(x, u, &mut k1);
        for j in 0..NX {
            tmp[j] = x[j] + half * k1[j];
        }
        self.derivative(&tmp, u, &mut k2);
        for j in 0..NX {
            tmp[j] = x[j] + half * k2[j];
        }
        self.derivative(&tmp, u, &mut k3);
        for j in 0..NX {
            tmp[j] = x[j] + h * k3[j];
        }
        self.derivative(&tmp, u, &mut k4);
        for j in 0..NX {
            x[j] += sixth * (k1[j] + two * k2[j] + two * k3[j] + k4[j]);
        }
    }
}

/// Physical parameters of one inverted pendulum of the testbed (Fig. 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pendulum {
    /// m_i, pendulum mass (kg).
    pub mass_kg: f64,
    /// e_i, distance from the shaft to the centre of mass (m).
    pub com_distance_m: f64,
    /// J_i, inertia about the shaft (kg·m²), J_i = J_mi + m_i e_i² (eq. 30).
    pub shaft_inertia_kg_m2: f64,
    /// k_i, rotational stiffness of the shaft (N·m/rad).
    pub shaft_stiffness_n_m_per_rad: f64,
    /// L_i, distance from the shaft to the monitoring point (m).
    pub monitor_distance_m: f64,
    /// d_i, distance from the shaft to where f_i acts (m).
    pub force_arm_m: f64,
}

/// Standard gravity (m/s²) used by the pendulum potential of eq. (22).
pub const STANDARD_GRAVITY_M_PER_S2: f64 = 9.80665;

/// Equivalent stiffness and mass of an inverted pendulum, eq. (15):
/// K_i = (k_i − m_i g e_i)/J_i and m̃_i = J_i/(L_i d_i).
///
/// Returns `(K_i s⁻², m̃_i kg)`. The coupling term of eq. (16) holds only when the design
/// condition (50) m_i e_i L_i / J_i = 1 is met; [`design_condition_50`] reports it.
pub fn equivalent_pendulum(p: &Pendulum, g_m_per_s2: f64) -> (f64, f64) {
    let k = (p.shaft_stiffness_n_m_per_rad - p.mass_kg * g_m_per_s2 * p.com_distance_m)
        / p.shaft_inertia_kg_m2;
    let m = p.shaft_inertia_kg_m2 / (p.monitor_distance_m * p.force_arm_m);
    (k, m)
}

/// The left side of design condition (50), m_i e_i L_i / J_i, which must equal 1 for the
/// pendulum to couple to the platform as a test mass does (eq. 35).
pub fn design_condition_50(p: &Pendulum) -> f64 {
    p.mass_kg * p.com_distance_m * p.monitor_distance_m / p.shaft_inertia_kg_m2
}

/// Reference plants with known parameters, shared by tests and benches.
pub mod reference {
    use super::{Plant, TestMass};

    /// The paper's prototype (Tables 3 and 4: M' = 500 kg, I'_z = 640 kg·m², m' = 1.45 kg,
    /// K' = −1.5e-4 s⁻²) with the test-mass layout of `campaigns/paper.toml`: (0.8, ±0.2) m,
    /// sensitive axes at ±30°.
    pub fn paper_prototype() -> Plant<f64> {
        let tm = |x: f64, y: f64, deg: f64| {
            let a = deg.to_radians();
            TestMass {
                stiffness_per_s2: -1.5e-4,
                mass_kg: 1.45,
                x_m: x,
                y_m: y,
                cos_axis: a.cos(),
                sin_axis: a.sin(),
            }
        };
        Plant {
            mass_kg: 500.0,
            inertia_kg_m2: 640.0,
            test_masses: [tm(0.8, 0.2, 30.0), tm(0.8, -0.2, -30.0)],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant() -> Plant<f64> {
        reference::paper_prototype()
    }

    /// A free test mass (K = 0) stays inertially at rest while the satellite accelerates, so
    /// its cage-relative displacement is minus the cage's displacement along the axis: the
    /// kinematics behind C_tr of eq. (51)/(A5).
    #[test]
    fn free_test_mass_sees_minus_the_cage_motion() {
        let mut p = plant();
        for tm in &mut p.test_masses {
            tm.stiffness_per_s2 = 0.0;
        }
        let u = Input {
            wrench: [2.0e-3, -1.0e-3, 5.0e-4],
            tm_force_n: [0.0; 2],
        };
        let mut x = [0.0; NX];
        let h = 0.01;
        for _ in 0..1000 {
            p.rk4_step(&mut x, &u, h);
        }
        for (i, tm) in p.test_masses.iter().enumerate() {
            let cage = tm.cos_axis * (x[idx::X] - tm.y_m * x[idx::PHI])
                + tm.sin_axis * (x[idx::Y] + tm.x_m * x[idx::PHI]);
            // RK4 is linear and treats every component alike, so x_i = −cage holds step by step
            // up to round-off: ~1000 steps × a few ulp.
            assert!(
                (x[idx::X1 + i] + cage).abs() <= 1e-12 * cage.abs(),
                "tm {i}"
            );
        }
    }

    /// Constant acceleration is a polynomial of degree 2 in time: RK4 integrates it exactly.
    #[test]
    fn rk4_is_exact_for_constant_force() {
        let p = plant();
        let u = Input {
            wrench: [1.0, 0.0, 0.0],
            tm_force_n: [0.0; 2],
        };
        let mut x = [0.0; NX];
        for _ in 0..100 {
            p.rk4_step(&mut x, &u, 0.1);
        }
        let t: f64 = 10.0;
        let expected = 0.5 * (1.0 / 500.0) * t * t;
        assert!((x[idx::X] - expected).abs() <= 1e-13 * expected);
    }

    /// A test mass alone with K > 0 is a harmonic oscillator; RK4's global error is O(h⁴).
    #[test]
    fn rk4_oscillator_error_is_fourth_order() {
        let mut p = plant();
        p.test_masses[0].stiffness_per_s2 = 1.0;
        let err = |h: f64| {
            let mut x = [0.0; NX];
            x[idx::X1] = 1.0;
            let n = (10.0 / h).round() as usize;
            for _ in 0..n {
                p.rk4_step(&mut x, &Input::zero(), h);
            }
            (x[idx::X1] - 10.0_f64.cos()).abs()
        };
        let ratio = err(0.02) / err(0.01);
        // 2⁴ = 16 for a fourth-order method.
        assert!((ratio - 16.0).abs() < 0.5, "ratio {ratio}");
    }

    #[test]
    fn equivalent_pendulum_follows_eq_15() {
        let p = Pendulum {
            mass_kg: 2.0,
            com_distance_m: 0.1,
            shaft_inertia_kg_m2: 0.03,
            shaft_stiffness_n_m_per_rad: 2.0,
            monitor_distance_m: 0.15,
            force_arm_m: 0.2,
        };
        let (k, m) = equivalent_pendulum(&p, 9.8);
        assert!((k - (2.0 - 2.0 * 9.8 * 0.1) / 0.03).abs() < 1e-12);
        assert!((m - 0.03 / (0.15 * 0.2)).abs() < 1e-15);
        assert!((design_condition_50(&p) - 1.0).abs() < 1e-15);
    }
}

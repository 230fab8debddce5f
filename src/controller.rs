//! The displacement-mode controller of sections 4.1 and 4.2.
//!
//! The test masses are not controlled (no f_i). The platform tracks them: the measured
//! (x1, x2, φ) are mapped to platform errors (e_x, e_y, e_φ) by inverting eq. (52),
//! ```text
//! (x1, x2, φ)ᵀ = N (x, y, φ)ᵀ,   N = [C_tr; 0 0 1],  C_tr row i = (−cos φ_i, −sin φ_i, −x_pi sin φ_i + y_pi cos φ_i)   (51), (A5)
//! e = N⁻¹ ((x1d, x2d, φd) − (x1, x2, φ))                                                       (53)
//! ```
//! and a PID per axis (eq. 54) runs in discrete time with a zero-order hold:
//! I_k = I_{k−1} + Ts·e_k, D_k = (e_k − e_{k−1})/Ts with D_0 = 0, u_k = Kp e_k + Ki I_k + Kd D_k,
//! with no computation delay. N⁻¹ is computed numerically: the printed closed form (A6) has
//! a sign misprint (see `docs/errata.md`).

use crate::plant::TestMass;
use crate::real::Real;
use nalgebra::Matrix3;

/// PID gains per axis, ordered (x, y, φ) (eq. 54).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// (K_px N/m, K_py N/m, K_pφ N·m/rad).
    pub kp: [f64; 3],
    /// (K_ix N/(m·s), K_iy N/(m·s), K_iφ N·m/(rad·s)).
    pub ki: [f64; 3],
    /// (K_dx N·s/m, K_dy N·s/m, K_dφ N·m·s/rad).
    pub kd: [f64; 3],
}

/// Why a sensor layout cannot drive the controller.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the sensor matrix N of eq. (52) is singular (det = {det:e}): the test-mass axes are parallel \
     (sin(φ2 − φ1) ≈ 0); choose axis angles that differ by other than 0 or 180 degrees"
)]
pub struct SingularSensorLayout {
    /// det N = cos φ1 sin φ2 − cos φ2 sin φ1.
    pub det: f64,
}

/// The sensor matrix N of eq. (52) for a test-mass layout.
pub fn sensor_matrix(tm: &[TestMass<f64>; 2]) -> Matrix3<f64> {
    let row = |t: &TestMass<f64>| {
        [
            -t.cos_axis,
            -t.sin_axis,
            -t.x_m * t.sin_axis + t.y_m * t.cos_axis,
        ]
    };
    let (r1, r2) = (row(&tm[0]), row(&tm[1]));
    Matrix3::new(r1[0], r1[1], r1[2], r2[0], r2[1], r2[2], 0.0, 0.0, 1.0)
}

/// N⁻¹, by LU with partial pivoting, refusing a layout whose axes are (nearly) parallel.
pub fn sensor_inverse(tm: &[TestMass<f64>; 2]) -> Result<Matrix3<f64>, SingularSensorLayout> {
    let n = sensor_matrix(tm);
    let det = n.determinant();
    // det = sin(φ2 − φ1) for unit axes; below 1e-9 the inverse amplifies sensor round-off by 1e9.
    if !det.is_finite() || det.abs() < 1e-9 {
        return Err(SingularSensorLayout { det });
    }
    n.lu().try_inverse().ok_or(SingularSensorLayout { det })
}

/// Fixed parameters of one side's controller, in that side's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controller<T> {
    kp: [T; 3],
    ki: [T; 3],
    kd: [T; 3],
    period_s: T,
    inv_period: T,
    n_inv: [[T; 3]; 3],
    setpoint: [T; 3],
}

/// Integrator and last error of a running PID.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidState<T> {
    integral: [T; 3],
    prev_error: [T; 3],
    started: bool,
}

impl<T: Real> PidState<T> {
    /// Zero integrator; the first update takes its derivative as zero.
    pub fn new() -> Self {
        Self {
            integral: [T::zero(); 3],
            prev_error: [T::zero(); 3],
            started: false,
        }
    }
}

impl<T: Real> Default for PidState<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl Controller<f64> {
    /// Appends every coefficient's bits to `out`, in a fixed order: two controllers with
    /// the same fingerprint compute the same numbers, bit for bit (unlike `==`, which
    /// equates −0 and +0).
    pub fn fingerprint(&self, out: &mut Vec<u64>) {
        let rows = [self.kp, self.ki, self.kd, self.setpoint].into_iter();
        let values = rows
            .chain(self.n_inv)
            .flatten()
            .chain([self.period_s, self.inv_period]);
        out.extend(values.map(f64::to_bits));
    }
}

impl<T: Real> Controller<T> {
    /// Builds a controller from gains, the period Ts (s), N⁻¹ and the setpoints
    /// (x1d m, x2d m, φd rad).
    pub fn new(gains: &PidGains, period_s: f64, n_inv: &Matrix3<f64>, setpoint: [f64; 3]) -> Self {
        let s = |v: [f64; 3]| v.map(T::splat);
        let mut m = [[T::zero(); 3]; 3];
        for (r, row) in m.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = T::splat(n_inv[(r, c)]);
            }
        }
        Self {
            kp: s(gains.kp),
            ki: s(gains.ki),
            kd: s(gains.kd),
            period_s: T::splat(period_s),
            inv_period: T::splat(1.0 / period_s),
            n_inv: m,
            setpoint: s(setpoint),
        }
    }

    /// Lane `l` runs `parts[l]`, so runs with different gains share one lane value.
    ///
    /// # Panics
    /// If `parts.len()` is not `T::LANES`.
    pub fn from_lanes(parts: &[Controller<f64>]) -> Self {
        assert_eq!(parts.len(), T::LANES, "one controller per lane");
        let g = |f: &dyn Fn(&Controller<f64>) -> f64| T::from_fn(|l| f(&parts[l]));
        Self {
            kp: core::array::from_fn(|a| g(&|c| c.kp[a])),
            ki: core::array::from_fn(|a| g(&|c| c.ki[a])),
            kd: core::array::from_fn(|a| g(&|c| c.kd[a])),
            period_s: g(&|c| c.period_s),
            inv_period: g(&|c| c.inv_period),
            n_inv: core::array::from_fn(|r| core::array::from_fn(|k| g(&|c| c.n_inv[r][k]))),
            setpoint: core::array::from_fn(|a| g(&|c| c.setpoint[a])),
        }
    }

    /// Platform errors (e_x m, e_y m, e_φ rad) from measured (x1 m, x2 m, φ rad): eq. (53).
    #[inline(always)]
    pub fn errors(&self, measured: [T; 3]) -> [T; 3] {
        let d = [
            self.setpoint[0] - measured[0],
            self.setpoint[1] - measured[1],
            self.setpoint[2] - measured[2],
        ];
        let mut e = [T::zero(); 3];
        for (r, er) in e.iter_mut().enumerate() {
            let n = &self.n_inv[r];
            *er = n[2].mul_add(d[2], n[1].mul_add(d[1], n[0] * d[0]));
        }
        e
    }

    /// One sample of the discrete PID (eq. 54): the command (F_x N, F_y N, T_z N·m).
    #[inline(always)]
    pub fn update(&self, state: &mut PidState<T>, measured: [T; 3]) -> [T; 3] {
        let e = self.errors(measured);
        let mut u = [T::zero(); 3];
        for a in 0..3 {
            state.integral[a] = self.period_s.mul_add(e[a], state.integral[a]);
            // D_0 = 0: the first sample has no previous error.
            let prev = if state.started {
                state.prev_error[a]
            } else {
                e[a]
            };
            let de = (e[a] - prev) * self.inv_period;
            u[a] = self.kd[a].mul_add(de, self.ki[a].mul_add(state.integral[a], self.kp[a] * e[a]));
            state.prev_error[a] = e[a];
        }
        state.started = true;
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tm(x: f64, y: f64, deg: f64) -> TestMass<f64> {
        let a = deg.to_radians();
        TestMass {
            stiffness_per_s2: 0.0,
            mass_kg: 1.0,
            x_m: x,
            y_m: y,
            cos_axis: a.cos(),
            sin_axis: a.sin(),
        }
    }

    /// The closed form of eq. (53)/(A6), with the sign of B₂₃ corrected (see docs/errata.md).
    fn b_over_det(t: &[TestMass<f64>; 2]) -> Matrix3<f64> {
        let (c1, s1, c2, s2) = (t[0].cos_axis, t[0].sin_axis, t[1].cos_axis, t[1].sin_axis);
        let g1 = t[0].x_m * s1 - t[0].y_m * c1;
        let g2 = t[1].x_m * s2 - t[1].y_m * c2;
        let det = c1 * s2 - c2 * s1;
        Matrix3::new(
            -s2,
            s1,
            s1 * g2 - s2 * g1,
            c2,
            -c1,
            -(c1 * g2 - c2 * g1),
            0.0,
            0.0,
            det,
        ) / det
    }

    #[test]
    fn numerical_inverse_matches_corrected_closed_form_a6() {
        let t = [tm(0.6, 0.35, 30.0), tm(0.6, -0.35, -30.0)];
        let inv = sensor_inverse(&t).unwrap();
        let b = b_over_det(&t);
        assert!((inv - b).abs().max() < 1e-14, "{inv} vs {b}");
        assert!((inv * sensor_matrix(&t) - Matrix3::identity()).abs().max() < 1e-15);
    }

    /// With the printed sign of B₂₃ the closed form is not the inverse whenever
    /// c1·g2 ≠ c2·g1: evidence for the erratum.
    #[test]
    fn printed_a6_is_not_an_inverse() {
        let t = [tm(0.6, 0.35, 30.0), tm(-0.2, -0.35, -60.0)];
        let mut printed = b_over_det(&t);
        printed[(1, 2)] = -printed[(1, 2)];
        assert!(
            (printed * sensor_matrix(&t) - Matrix3::identity())
                .abs()
                .max()
                > 1e-2
        );
    }

    #[test]
    fn parallel_axes_are_refused() {
        let t = [tm(0.6, 0.35, 30.0), tm(0.6, -0.35, 210.0)];
        assert!(sensor_inverse(&t).is_err());
    }

    /// A measured platform offset gives the error −offset: the loop restores.
    #[test]
    fn errors_are_minus_the_platform_offset() {
        let t = [tm(0.6, 0.35, 30.0), tm(0.6, -0.35, -30.0)];
        let inv = sensor_inverse(&t).unwrap();
        let c = Controller::<f64>::new(
            &PidGains {
                kp: [1.0; 3],
                ki: [0.0; 3],
                kd: [0.0; 3],
            },
            0.1,
            &inv,
            [0.0; 3],
        );
        let p = nalgebra::Vector3::new(1e-6, -2e-6, 3e-7);
        let m = sensor_matrix(&t) * p;
        let e = c.errors([m[0], m[1], m[2]]);
        for a in 0..3 {
            assert!((e[a] + p[a]).abs() < 1e-20, "axis {a}");
        }
    }

    /// Discrete PID with the documented conventions, against a hand-computed sequence.
    #[test]
    fn pid_follows_the_documented_discretisation() {
        let t = [tm(0.0, 0.0, 0.0), tm(0.0, 0.0, 90.0)];
        let inv = sensor_inverse(&t).unwrap();
        let g = PidGains {
            kp: [2.0; 3],
            ki: [3.0; 3],
            kd: [5.0; 3],
        };
        let c = Controller::<f64>::new(&g, 0.5, &inv, [0.0; 3]);
        let mut s = PidState::new();
        // φ channel: e_φ = −φ.
        let u0 = c.update(&mut s, [0.0, 0.0, -1.0]); // e0 = 1: P 2, I 3·0.5, D 0
        assert_eq!(u0[2], 2.0 + 1.5);
        let u1 = c.update(&mut s, [0.0, 0.0, -3.0]); // e1 = 3: P 6, I 3·(0.5+1.5), D 5·(2/0.5)
        assert_eq!(u1[2], 6.0 + 6.0 + 20.0);
    }
}

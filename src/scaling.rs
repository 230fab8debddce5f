//! The scaling laws of section 3.2 and 4.2: how every quantity of the ground model follows
//! from the prototype's through the four basic factors λ_M, λ_x, λ_x1 and λ_t.
//!
//! A scale factor is λ_P = P / P' (eq. 38): model value over prototype value. Only the four
//! basic factors are free; every other factor is a monomial in them (eqs. 39 and 56). This
//! module applies those monomials. Their derivation from dimensions alone lives in
//! [`crate::dimensions`], and a test checks that the two agree.
//!
//! This module owns no I/O and knows nothing about campaigns.

use thiserror::Error;

/// The four basic scale factors (section 3.2), each model over prototype.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Factors {
    /// λ_M: mass (Table 3: 0.2).
    pub lambda_m: f64,
    /// λ_x: satellite-frame length L_sc (Table 3: 0.25).
    pub lambda_x: f64,
    /// λ_x1: test-mass-frame length L_tm (Table 3: 0.25).
    pub lambda_x1: f64,
    /// λ_t: time (Group 1: 1, Group 2: 0.1).
    pub lambda_t: f64,
}

/// A basic factor that cannot scale anything.
#[derive(Debug, Error, PartialEq)]
#[error(
    "scale factor {name} = {shown} is not usable; a scale factor must be a normal number \
     in [{min:e}, {max:e}]",
    shown = crate::config::short_num(*value),
    min = Factors::MIN,
    max = Factors::MAX
)]
pub struct FactorError {
    /// Which factor (`lambda_m`, `lambda_x`, `lambda_x1` or `lambda_t`).
    pub name: &'static str,
    /// The offending value.
    pub value: f64,
}

impl Factors {
    /// The smallest basic factor accepted: a subnormal or tiny λ makes the derived factors
    /// (λ_F = λ_M λ_x / λ_t², ...) overflow or vanish, and the metrics NaN or ∞.
    pub const MIN: f64 = 1e-12;
    /// The largest basic factor accepted (the reciprocal of [`Factors::MIN`]).
    pub const MAX: f64 = 1e12;

    /// Checks that every factor is a normal float in [[`Factors::MIN`], [`Factors::MAX`]].
    pub fn new(
        lambda_m: f64,
        lambda_x: f64,
        lambda_x1: f64,
        lambda_t: f64,
    ) -> Result<Self, FactorError> {
        for (name, value) in [
            ("lambda_m", lambda_m),
            ("lambda_x", lambda_x),
            ("lambda_x1", lambda_x1),
            ("lambda_t", lambda_t),
        ] {
            if !(value.is_normal() && (Self::MIN..=Self::MAX).contains(&value)) {
                return Err(FactorError { name, value });
            }
        }
        Ok(Self {
            lambda_m,
            lambda_x,
            lambda_x1,
            lambda_t,
        })
    }

    /// The identity: the model is the prototype.
    pub const IDENTITY: Self = Self {
        lambda_m: 1.0,
        lambda_x: 1.0,
        lambda_x1: 1.0,
        lambda_t: 1.0,
    };

    /// The factors that take the model back to the prototype (each 1/λ).
    pub fn inverse(&self) -> Self {
        Self {
            lambda_m: 1.0 / self.lambda_m,
            lambda_x: 1.0 / self.lambda_x,
            lambda_x1: 1.0 / self.lambda_x1,
            lambda_t: 1.0 / self.lambda_t,
        }
    }

    /// Masses M, m̃_i (eq. 39: λ_m1 = λ_m2 = λ_M).
    pub fn mass(&self) -> f64 {
        self.lambda_m
    }
    /// Satellite-frame lengths x, y, x_pi, y_pi (eq. 39: = λ_x).
    pub fn length(&self) -> f64 {
        self.lambda_x
    }
    /// Test-mass displacements x_1, x_2 (eq. 39: λ_x2 = λ_x1).
    pub fn tm_length(&self) -> f64 {
        self.lambda_x1
    }
    /// Time, periods and steps.
    pub fn time(&self) -> f64 {
        self.lambda_t
    }
    /// Frequencies (1/λ_t).
    pub fn frequency(&self) -> f64 {
        1.0 / self.lambda_t
    }
    /// Angles (eq. 39: λ_φ = 1).
    pub fn angle(&self) -> f64 {
        1.0
    }
    /// Moment of inertia I_z (eq. 39: λ_Iz = λ_x²·λ_M).
    pub fn inertia(&self) -> f64 {
        self.lambda_x * self.lambda_x * self.lambda_m
    }
    /// Stiffness K_i in s⁻² (eq. 39: λ_K = 1/λ_t²).
    pub fn stiffness(&self) -> f64 {
        1.0 / (self.lambda_t * self.lambda_t)
    }
    /// Forces on the platform F_x, F_y and single thrusts (eq. 39: λ_F = λ_x·λ_M/λ_t²).
    pub fn force(&self) -> f64 {
        self.lambda_x * self.lambda_m / (self.lambda_t * self.lambda_t)
    }
    /// Forces on the test masses f_i (eq. 39: λ_f = λ_x1·λ_M/λ_t²).
    pub fn tm_force(&self) -> f64 {
        self.lambda_x1 * self.lambda_m / (self.lambda_t * self.lambda_t)
    }
    /// Torque T_z (eq. 39: λ_Tz = λ_x²·λ_M/λ_t²).
    pub fn torque(&self) -> f64 {
        self.lambda_x * self.lambda_x * self.lambda_m / (self.lambda_t * self.lambda_t)
    }
    /// Translational proportional gains K_px, K_py in N/m (eq. 56: λ_M·λ_t⁻²).
    pub fn kp_translation(&self) -> f64 {
        self.lambda_m / (self.lambda_t * self.lambda_t)
    }
    /// Translational integral gains K_ix, K_iy in N/(m·s) (eq. 56: λ_M·λ_t⁻³).
    pub fn ki_translation(&self) -> f64 {
        self.lambda_m / (self.lambda_t * self.lambda_t * self.lambda_t)
    }
    /// Translational derivative gains K_dx, K_dy in N·s/m (eq. 56: λ_M·λ_t⁻¹).
    pub fn kd_translation(&self) -> f64 {
        self.lambda_m / self.lambda_t
    }
    /// Rotational proportional gain K_pφ in N·m/rad (eq. 56: λ_M·λ_x²·λ_t⁻²).
    pub fn kp_rotation(&self) -> f64 {
        self.inertia() / (self.lambda_t * self.lambda_t)
    }
    /// Rotational integral gain K_iφ in N·m/(rad·s) (eq. 56: λ_M·λ_x²·λ_t⁻³).
    pub fn ki_rotation(&self) -> f64 {
        self.inertia() / (self.lambda_t * self.lambda_t * self.lambda_t)
    }
    /// Rotational derivative gain K_dφ in N·m·s/rad (eq. 56: λ_M·λ_x²·λ_t⁻¹).
    pub fn kd_rotation(&self) -> f64 {
        self.inertia() / self.lambda_t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn group(lambda_t: f64) -> Factors {
        Factors::new(0.2, 0.25, 0.25, lambda_t).unwrap()
    }

    /// Tables 3 to 5 of the paper, Group 1 (λ_t = 1) and Group 2 (λ_t = 0.1).
    #[test]
    fn reproduces_tables_3_to_5() {
        let close = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs();
        let (g1, g2) = (group(1.0), group(0.1));
        assert!(close(g1.inertia(), 0.0125));
        assert!(close(g1.stiffness(), 1.0) && close(g2.stiffness(), 100.0));
        assert!(close(g1.force(), 0.05) && close(g2.force(), 5.0));
        assert!(close(g1.torque(), 0.0125) && close(g2.torque(), 1.25));
        for (f, kp, ki, kd, kpr, kir, kdr) in [
            (g1, 0.2, 0.2, 0.2, 0.0125, 0.0125, 0.0125),
            (g2, 20.0, 200.0, 2.0, 1.25, 12.5, 0.125),
        ] {
            assert!(close(f.kp_translation(), kp));
            assert!(close(f.ki_translation(), ki));
            assert!(close(f.kd_translation(), kd));
            assert!(close(f.kp_rotation(), kpr));
            assert!(close(f.ki_rotation(), kir));
            assert!(close(f.kd_rotation(), kdr));
        }
    }

    #[test]
    fn rejects_non_positive_and_non_finite_factors() {
        assert_eq!(
            Factors::new(0.2, 0.0, 0.25, 1.0),
            Err(FactorError {
                name: "lambda_x",
                value: 0.0
            })
        );
        assert!(Factors::new(f64::NAN, 1.0, 1.0, 1.0).is_err());
        assert!(Factors::new(1.0, 1.0, 1.0, -0.1).is_err());
        assert!(Factors::new(1.0, 1.0, f64::INFINITY, 1.0).is_err());
    }

    /// The smallest subnormal passes "finite and > 0" but not the range; the range's
    /// ends are accepted.
    #[test]
    fn rejects_subnormal_and_out_of_range_factors() {
        assert_eq!(
            Factors::new(1.0, 1.0, 5e-324, 1.0),
            Err(FactorError {
                name: "lambda_x1",
                value: 5e-324
            })
        );
        assert!(Factors::new(1.0, 1.0, 1.0, 1e-13).is_err());
        assert!(Factors::new(1e13, 1.0, 1.0, 1.0).is_err());
        assert!(Factors::new(Factors::MIN, Factors::MAX, 1.0, 1.0).is_ok());
    }
}

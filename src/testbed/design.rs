//! Pendulum design (section 3.3.2): the shaft stiffness, monitoring distance and force arm
//! that make an inverted pendulum of given mass and shape an equivalent test mass, and the
//! report of how well a given pendulum meets the design conditions.
//!
//! Conditions (49) and (50), solved in closed form given m_i, e_i and the bar shape:
//! ```text
//! J_i = J_mi + m_i e_i²                          (30)
//! L_i = J_i / (m_i e_i)                          (50): m_i e_i L_i / J_i = 1
//! d_i = J_i / (L_i λ_M m'_i)   (= m_i e_i / m̃_i)  (49), second line: m̃_i = J_i/(L_i d_i) = λ_M m'_i
//! k_i = m_i g e_i + J_i K'_i / λ_t²              (49), first line: K_i = K'_i / λ_t²
//! ```
//! Because the target stiffness J_i K'_i/λ_t² is tiny beside the gravity term m_i g e_i, the
//! shaft stiffness must match m_i g e_i to a few ppm; [`PendulumDesign::stiffness_margin_ppm`]
//! says how closely.

use super::{BarShape, PhysicalPendulum};
use crate::scaling::Factors;
use thiserror::Error;

/// What the designer chooses: the pendulum's mass and shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendulumGeometry {
    /// m_i (kg).
    pub mass_kg: f64,
    /// e_i, shaft to centre of mass (m).
    pub com_distance_m: f64,
    /// Shape of the bar (sets J_mi).
    pub shape: BarShape,
}

/// The prototype test mass the pendulum must stand for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignTarget {
    /// K'_i, prototype stiffness per unit mass (s⁻²; Table 4: −1.5e-4).
    pub prototype_stiffness_per_s2: f64,
    /// m'_i, prototype test-mass mass (kg; Table 3: 1.45).
    pub prototype_mass_kg: f64,
}

/// A design that cannot be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DesignError {
    /// An input that must be positive is not.
    #[error("design input {what} = {value} must be finite and > 0; give it in SI units")]
    NotPositive {
        /// Which input.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// An input that must be finite is not.
    #[error("design input {what} = {value} must be finite")]
    NotFinite {
        /// Which input.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// The inertia about the centre of mass comes out negative.
    #[error(
        "the inertia about the centre of mass J_mi = {com_inertia_kg_m2} kg·m² is negative: a \
         shaft inertia J_i must be at least m_i e_i² = {point_mass_kg_m2} kg·m²; check J_i, \
         m_i and e_i"
    )]
    NegativeComInertia {
        /// J_mi (kg·m²).
        com_inertia_kg_m2: f64,
        /// m_i e_i² (kg·m²).
        point_mass_kg_m2: f64,
    },
    /// The shaft would need a negative stiffness.
    #[error(
        "the design needs a shaft stiffness k_i = {shaft_stiffness_n_m_per_rad} N·m/rad < 0: \
         the target J_i K'_i/λ_t² = {target_n_m_per_rad} N·m/rad outweighs gravity m_i g e_i = \
         {gravity_n_m_per_rad} N·m/rad; raise λ_t, lower J_i/(m_i e_i) or raise m_i e_i"
    )]
    NegativeShaftStiffness {
        /// k_i (N·m/rad).
        shaft_stiffness_n_m_per_rad: f64,
        /// J_i K'_i / λ_t² (N·m/rad).
        target_n_m_per_rad: f64,
        /// m_i g e_i (N·m/rad).
        gravity_n_m_per_rad: f64,
    },
}

/// A pendulum that meets eqs. (49) and (50) exactly (to rounding).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendulumDesign {
    /// The chosen mass and shape.
    pub geometry: PendulumGeometry,
    /// J_mi about the centre of mass (kg·m²).
    pub com_inertia_kg_m2: f64,
    /// J_i = J_mi + m_i e_i² about the shaft (kg·m², eq. 30).
    pub shaft_inertia_kg_m2: f64,
    /// L_i = J_i/(m_i e_i) (m, eq. 50).
    pub monitor_distance_m: f64,
    /// d_i = J_i/(L_i λ_M m'_i) (m, eq. 49).
    pub force_arm_m: f64,
    /// k_i = m_i g e_i + J_i K'_i/λ_t² (N·m/rad, eq. 49).
    pub shaft_stiffness_n_m_per_rad: f64,
    /// m_i g e_i, the gravity stiffness k_i must nearly cancel (N·m/rad).
    pub gravity_stiffness_n_m_per_rad: f64,
    /// (k_i − m_i g e_i)/(m_i g e_i) in ppm: how far k_i sits from the gravity stiffness.
    /// Negative for an unstable target (K'_i < 0).
    pub stiffness_margin_ppm: f64,
}

fn positive(what: &'static str, value: f64) -> Result<f64, DesignError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(DesignError::NotPositive { what, value })
    }
}

impl PendulumDesign {
    /// Solves eqs. (49)/(50) for k_i, L_i and d_i, or says why no pendulum of this geometry
    /// can meet them.
    pub fn solve(
        geometry: &PendulumGeometry,
        target: &DesignTarget,
        factors: &Factors,
        g_m_per_s2: f64,
    ) -> Result<Self, DesignError> {
        let m = positive("pendulum mass m_i", geometry.mass_kg)?;
        let e = positive("centre-of-mass distance e_i", geometry.com_distance_m)?;
        match geometry.shape {
            BarShape::UniformBar { length_m } => {
                positive("bar length", length_m)?;
            }
            BarShape::Explicit {
                transverse_kg_m2,
                axial_kg_m2,
            } => {
                positive("transverse inertia J_mi", transverse_kg_m2)?;
                if !(axial_kg_m2.is_finite() && axial_kg_m2 >= 0.0) {
                    return Err(DesignError::NotFinite {
                        what: "axial inertia (finite, >= 0)",
                        value: axial_kg_m2,
                    });
                }
            }
            BarShape::ShaftInertia { shaft_kg_m2, .. } => {
                positive("shaft inertia J_i", shaft_kg_m2)?;
            }
        }
        let mp = positive("prototype mass m'_i", target.prototype_mass_kg)?;
        let kp = target.prototype_stiffness_per_s2;
        if !kp.is_finite() {
            return Err(DesignError::NotFinite {
                what: "prototype stiffness K'_i",
                value: kp,
            });
        }
        let g = positive("gravity g", g_m_per_s2)?;
        let lambda_m = positive("lambda_m", factors.lambda_m)?;
        let lambda_t = positive("lambda_t", factors.lambda_t)?;

        let (jm, _) = geometry.shape.com_inertia(m, e);
        if jm < 0.0 {
            return Err(DesignError::NegativeComInertia {
                com_inertia_kg_m2: jm,
                point_mass_kg_m2: m * e * e,
            });
        }
        // eq. (30)
        let j = jm + m * e * e;
        // eq. (50)
        let l = j / (m * e);
        // eq. (49), second line
        let d = j / (l * lambda_m * mp);
        // eq. (49), first line
        let gravity = m * g * e;
        let target_k = j * kp / (lambda_t * lambda_t);
        let k = gravity + target_k;
        if k < 0.0 {
            return Err(DesignError::NegativeShaftStiffness {
                shaft_stiffness_n_m_per_rad: k,
                target_n_m_per_rad: target_k,
                gravity_n_m_per_rad: gravity,
            });
        }
        Ok(Self {
            geometry: *geometry,
            com_inertia_kg_m2: jm,
            shaft_inertia_kg_m2: j,
            monitor_distance_m: l,
            force_arm_m: d,
            shaft_stiffness_n_m_per_rad: k,
            gravity_stiffness_n_m_per_rad: gravity,
            // Computed from the target term rather than k − m g e, which would cancel.
            stiffness_margin_ppm: target_k / gravity * 1e6,
        })
    }

    /// The designed pendulum mounted at body point (x_pi, y_pi) with tilt plane at φ_i.
    pub fn pendulum(
        &self,
        tilt_angle_rad: f64,
        shaft_x_m: f64,
        shaft_y_m: f64,
    ) -> PhysicalPendulum {
        PhysicalPendulum {
            mass_kg: self.geometry.mass_kg,
            com_distance_m: self.geometry.com_distance_m,
            shape: self.geometry.shape,
            shaft_stiffness_n_m_per_rad: self.shaft_stiffness_n_m_per_rad,
            monitor_distance_m: self.monitor_distance_m,
            force_arm_m: self.force_arm_m,
            tilt_angle_rad,
            shaft_x_m,
            shaft_y_m,
        }
    }
}

/// How well a pendulum meets the design conditions: the numbers a run's row carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignReport {
    /// K_i = (k_i − m_i g e_i)/J_i (s⁻², eq. 15).
    pub equivalent_stiffness_per_s2: f64,
    /// m̃_i = J_i/(L_i d_i) (kg, eq. 15).
    pub equivalent_mass_kg: f64,
    /// K'_i/λ_t², the stiffness eq. (49) asks for (s⁻²).
    pub target_stiffness_per_s2: f64,
    /// λ_M m'_i, the mass eq. (49) asks for (kg).
    pub target_mass_kg: f64,
    /// Eq. (49), first line: (K_i − K'_i/λ_t²)/|K'_i/λ_t²|, or K_i − K'_i/λ_t² in s⁻² when
    /// the target is zero.
    pub residual_49_stiffness: f64,
    /// Eq. (49), second line: (m̃_i − λ_M m'_i)/(λ_M m'_i).
    pub residual_49_mass: f64,
    /// Eq. (50): m_i e_i L_i/J_i, which must be 1.
    pub condition_50: f64,
    /// (k_i − m_i g e_i)/(m_i g e_i) in ppm.
    pub stiffness_margin_ppm: f64,
}

impl DesignReport {
    /// The report for pendulum `p` against `target` under `factors`.
    pub fn of(
        p: &PhysicalPendulum,
        target: &DesignTarget,
        factors: &Factors,
        g_m_per_s2: f64,
    ) -> Self {
        let (k, mt) = p.equivalent(g_m_per_s2);
        let lt2 = factors.lambda_t * factors.lambda_t;
        let kt = target.prototype_stiffness_per_s2 / lt2;
        let mtarget = factors.lambda_m * target.prototype_mass_kg;
        let gravity = p.mass_kg * g_m_per_s2 * p.com_distance_m;
        Self {
            equivalent_stiffness_per_s2: k,
            equivalent_mass_kg: mt,
            target_stiffness_per_s2: kt,
            target_mass_kg: mtarget,
            residual_49_stiffness: if kt == 0.0 { k } else { (k - kt) / kt.abs() },
            residual_49_mass: (mt - mtarget) / mtarget,
            condition_50: p.condition_50(),
            stiffness_margin_ppm: (p.shaft_stiffness_n_m_per_rad - gravity) / gravity * 1e6,
        }
    }

    /// The largest of |residual (49) stiffness|, |residual (49) mass| and |(50) − 1|.
    pub fn max_residual(&self) -> f64 {
        self.residual_49_stiffness
            .abs()
            .max(self.residual_49_mass.abs())
            .max((self.condition_50 - 1.0).abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::STANDARD_GRAVITY_M_PER_S2 as G;

    fn geometry() -> PendulumGeometry {
        PendulumGeometry {
            mass_kg: 0.5,
            com_distance_m: 0.1,
            shape: BarShape::UniformBar { length_m: 0.2 },
        }
    }

    fn target() -> DesignTarget {
        DesignTarget {
            prototype_stiffness_per_s2: -1.5e-4,
            prototype_mass_kg: 1.45,
        }
    }

    fn group(lambda_t: f64) -> Factors {
        Factors::new(0.2, 0.25, 0.25, lambda_t).unwrap()
    }

    #[test]
    fn one_error_per_malformed_input() {
        let f = group(1.0);
        let bad = |g: PendulumGeometry, t: DesignTarget, f: Factors| {
            PendulumDesign::solve(&g, &t, &f, G).unwrap_err()
        };
        let mut g = geometry();
        g.mass_kg = 0.0;
        assert!(matches!(
            bad(g, target(), f),
            DesignError::NotPositive {
                what: "pendulum mass m_i",
                ..
            }
        ));
        let mut g = geometry();
        g.com_distance_m = -0.1;
        assert!(matches!(
            bad(g, target(), f),
            DesignError::NotPositive {
                what: "centre-of-mass distance e_i",
                ..
            }
        ));
        let mut g = geometry();
        g.shape = BarShape::UniformBar { length_m: 0.0 };
        assert!(matches!(
            bad(g, target(), f),
            DesignError::NotPositive {
                what: "bar length",
                ..
            }
        ));
        let mut g = geometry();
        g.shape = BarShape::ShaftInertia {
            shaft_kg_m2: 0.001,
            axial_kg_m2: 0.0,
        };
        assert!(matches!(
            bad(g, target(), f),
            DesignError::NegativeComInertia { .. }
        ));
        let mut t = target();
        t.prototype_mass_kg = f64::NAN;
        assert!(matches!(
            bad(geometry(), t, f),
            DesignError::NotPositive {
                what: "prototype mass m'_i",
                ..
            }
        ));
        let mut t = target();
        t.prototype_stiffness_per_s2 = f64::INFINITY;
        assert!(matches!(
            bad(geometry(), t, f),
            DesignError::NotFinite { .. }
        ));
        // λ_t so small that J K'/λ_t² beats m g e: |K'|/λ_t² > g e/(e² + ℓ²/12) ≈ 73.5 s⁻².
        let mut f2 = f;
        f2.lambda_t = 1e-3;
        let e = bad(geometry(), target(), f2);
        assert!(matches!(e, DesignError::NegativeShaftStiffness { .. }));
        assert!(e.to_string().contains("raise λ_t"), "{e}");
    }

    #[test]
    fn a_solved_design_reports_its_own_conditions_met() {
        for lt in [1.0, 0.1] {
            let d = PendulumDesign::solve(&geometry(), &target(), &group(lt), G).unwrap();
            let r = DesignReport::of(&d.pendulum(0.0, 0.2, 0.1), &target(), &group(lt), G);
            // k − m g e cancels ~6 digits in Group 1; the residual is that cancellation.
            assert!(r.max_residual() < 1e-9, "λ_t = {lt}: {r:?}");
            assert!((r.stiffness_margin_ppm - d.stiffness_margin_ppm).abs() < 1e-6);
        }
    }
}

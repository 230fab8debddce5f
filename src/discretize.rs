//! Discrete-time maps of the ideal plant with the input held: the folded RK4 step and the
//! exact zero-order-hold discretisation.
//!
//! The ideal plant of eqs. (5)/(7) and (14)/(16) is linear, ẋ = A x + B w, with w the
//! platform wrench (F_x, F_y, T_z) (the test-mass forces f_i are zero in displacement mode,
//! the only mode the paired loop runs). Over a step of length h with w held, both
//! integrators are therefore the affine map
//! ```text
//! x ← Φ x + Γ w
//! RK4:   Φ = I + hA + (hA)²/2 + (hA)³/6 + (hA)⁴/24,   Γ = h (I + hA/2 + (hA)²/6 + (hA)³/24) B
//! exact: Φ = e^{A h},                                 Γ = ∫₀^h e^{A s} ds B
//! ```
//! [`LinearMap::rk4`] obtains the RK4 map by applying [`Plant::rk4_step`] itself to the unit
//! vectors (the step is linear in (x, w), so its columns are the map), which folds the same
//! integrator once per parameter set; only the rounding differs from stage-by-stage RK4.
//! [`LinearMap::exact`] exponentiates the augmented matrix, the standard identity
//! ```text
//! exp( [A B; 0 0] h ) = [Φ Γ; 0 I]
//! ```
//! with nalgebra's scaling-and-squaring Padé exponential.
//!
//! Both maps are block diagonal in the coordinate/velocity pairs b = (x[b], x[b + NQ]): the
//! platform axes are double integrators driven by their own wrench component, and each test
//! mass is an oscillator driven by the platform's acceleration, never by its position.
//! [`StepMap`] stores only those 2×2 blocks (and their 2×3 input columns), which is what the
//! lane kernel applies per step: 30 products instead of 130 for the dense map.
//! This module computes once per parameter set; it does no I/O and knows nothing of runs.

use crate::plant::{Input, NQ, NX, Plant};
use crate::real::Real;
use nalgebra::{DMatrix, SMatrix};

/// Number of held inputs: the platform wrench (F_x, F_y, T_z).
pub const NW: usize = 3;

/// How the plant is advanced between samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Integrator {
    /// Classical RK4 at the scenario's step, folded into one linear map per parameter set;
    /// metrics at every step.
    #[default]
    Rk4,
    /// Exact zero-order-hold discretisation over one control period; metrics at the
    /// control instants. Needs the duration and the pulse edges on control instants.
    Exact,
}

impl Integrator {
    /// The name used in configuration (`"rk4"`, `"exact"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Integrator::Rk4 => "rk4",
            Integrator::Exact => "exact",
        }
    }
}

/// The dense affine map x ← Φ x + Γ w of one held step.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearMap {
    /// Φ (10 × 10).
    pub phi: SMatrix<f64, NX, NX>,
    /// Γ (10 × 3), columns (F_x, F_y, T_z).
    pub gamma: SMatrix<f64, NX, NW>,
}

/// Unit wrench input along `k`.
fn unit_input(k: usize) -> Input<f64> {
    let mut u = Input::zero();
    u.wrench[k] = 1.0;
    u
}

impl LinearMap {
    /// A and B of ẋ = A x + B w, read off [`Plant::derivative`] on the unit vectors.
    pub fn continuous(plant: &Plant<f64>) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NW>) {
        let mut a = SMatrix::<f64, NX, NX>::zeros();
        let mut b = SMatrix::<f64, NX, NW>::zeros();
        let mut dx = [0.0; NX];
        for j in 0..NX {
            let mut e = [0.0; NX];
            e[j] = 1.0;
            plant.derivative(&e, &Input::zero(), &mut dx);
            a.set_column(j, &SMatrix::from(dx));
        }
        for k in 0..NW {
            plant.derivative(&[0.0; NX], &unit_input(k), &mut dx);
            b.set_column(k, &SMatrix::from(dx));
        }
        (a, b)
    }

    /// The RK4 step of length `h_s` (s) as a map: columns are `rk4_step` of unit vectors.
    pub fn rk4(plant: &Plant<f64>, h_s: f64) -> Self {
        let mut phi = SMatrix::<f64, NX, NX>::zeros();
        let mut gamma = SMatrix::<f64, NX, NW>::zeros();
        for j in 0..NX {
            let mut x = [0.0; NX];
            x[j] = 1.0;
            plant.rk4_step(&mut x, &Input::zero(), h_s);
            phi.set_column(j, &SMatrix::from(x));
        }
        for k in 0..NW {
            let mut x = [0.0; NX];
            plant.rk4_step(&mut x, &unit_input(k), h_s);
            gamma.set_column(k, &SMatrix::from(x));
        }
        Self { phi, gamma }
    }

    /// The exact zero-order-hold map over `h_s` (s): exp([A B; 0 0] h) = [Φ Γ; 0 I].
    pub fn exact(plant: &Plant<f64>, h_s: f64) -> Self {
        let (a, b) = Self::continuous(plant);
        let n = NX + NW;
        let mut m = DMatrix::<f64>::zeros(n, n);
        m.view_mut((0, 0), (NX, NX)).copy_from(&(a * h_s));
        m.view_mut((0, NX), (NX, NW)).copy_from(&(b * h_s));
        let e = m.exp();
        Self {
            phi: e.fixed_view::<NX, NX>(0, 0).into_owned(),
            gamma: e.fixed_view::<NX, NW>(0, NX).into_owned(),
        }
    }

    /// Applies the map once: Φ x + Γ w (dense, for tests and reference).
    pub fn apply(&self, x: &[f64; NX], w: &[f64; NW]) -> [f64; NX] {
        let y = self.phi * SMatrix::from(*x) + self.gamma * SMatrix::from(*w);
        y.into()
    }

    /// The block form, or `None` when Φ couples blocks (not the ideal plant's structure).
    ///
    /// Off-block entries of both maps are exact zeros: every product that could fill them
    /// has a zero factor, in RK4's stages as in the Padé products and LU solve.
    pub fn blocks(&self) -> Option<StepMap<f64>> {
        for r in 0..NX {
            for c in 0..NX {
                if r % NQ != c % NQ && self.phi[(r, c)] != 0.0 {
                    return None;
                }
            }
        }
        Some(StepMap {
            phi: core::array::from_fn(|b| {
                [
                    self.phi[(b, b)],
                    self.phi[(b, b + NQ)],
                    self.phi[(b + NQ, b)],
                    self.phi[(b + NQ, b + NQ)],
                ]
            }),
            gamma: core::array::from_fn(|b| {
                [
                    self.gamma[(b, 0)],
                    self.gamma[(b, 1)],
                    self.gamma[(b, 2)],
                    self.gamma[(b + NQ, 0)],
                    self.gamma[(b + NQ, 1)],
                    self.gamma[(b + NQ, 2)],
                ]
            }),
        })
    }
}

/// The block-diagonal map x ← Φ x + Γ w, per coordinate/velocity pair, over a lane type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMap<T> {
    /// Φ_b of pair b = (x[b], x[b + NQ]), row-major: [Φ_qq, Φ_qv, Φ_vq, Φ_vv].
    pub phi: [[T; 4]; NQ],
    /// Γ_b, row-major 2 × 3: [Γ_q,Fx, Γ_q,Fy, Γ_q,Tz, Γ_v,Fx, Γ_v,Fy, Γ_v,Tz].
    pub gamma: [[T; 6]; NQ],
}

impl<T: Real> StepMap<T> {
    /// Lane `l` holds `maps[l]`: each run in a lane keeps its own parameters.
    ///
    /// # Panics
    /// If `maps.len()` is not `T::LANES`.
    pub fn from_lanes(maps: &[StepMap<f64>]) -> Self {
        assert_eq!(maps.len(), T::LANES, "one map per lane");
        Self {
            phi: core::array::from_fn(|b| {
                core::array::from_fn(|i| T::from_fn(|l| maps[l].phi[b][i]))
            }),
            gamma: core::array::from_fn(|b| {
                core::array::from_fn(|i| T::from_fn(|l| maps[l].gamma[b][i]))
            }),
        }
    }

    /// One held step: per pair b, (q, v) ← Φ_b (q, v) + Γ_b w.
    ///
    /// The order of operations is fixed here, so a lane and a scalar run round alike.
    #[inline(always)]
    pub fn apply(&self, x: &mut [T; NX], w: &[T; NW]) {
        for b in 0..NQ {
            let (q, v) = (x[b], x[b + NQ]);
            let p = &self.phi[b];
            let g = &self.gamma[b];
            x[b] = p[0] * q + p[1] * v + (g[0] * w[0] + g[1] * w[1] + g[2] * w[2]);
            x[b + NQ] = p[2] * q + p[3] * v + (g[3] * w[0] + g[4] * w[1] + g[5] * w[2]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{TestMass, idx};

    fn plant() -> Plant<f64> {
        let tm = |x: f64, y: f64, ang: f64| TestMass {
            stiffness_per_s2: -1.5e-4,
            mass_kg: 1.45,
            x_m: x,
            y_m: y,
            cos_axis: ang.cos(),
            sin_axis: ang.sin(),
        };
        Plant {
            mass_kg: 500.0,
            inertia_kg_m2: 640.0,
            test_masses: [tm(0.8, 0.2, 0.5), tm(0.8, -0.2, -0.5)],
        }
    }

    /// The folded map is the RK4 step: it agrees with stage-by-stage RK4 to round-off.
    #[test]
    fn folded_rk4_is_the_rk4_step() {
        let p = plant();
        let map = LinearMap::rk4(&p, 0.01);
        let blocks = map.blocks().expect("ideal plant is block diagonal");
        let x0 = [
            1e-6, -2e-6, 3e-7, 4e-6, -5e-6, 1e-7, 2e-7, -3e-8, 4e-7, 5e-7,
        ];
        let w = [1e-4, -2e-4, 3e-4];
        let mut staged = x0;
        p.rk4_step(
            &mut staged,
            &Input {
                wrench: w,
                tm_force_n: [0.0; 2],
            },
            0.01,
        );
        let mut folded = x0;
        blocks.apply(&mut folded, &w);
        let dense = map.apply(&x0, &w);
        for j in 0..NX {
            let tol = 1e-15 * staged[j].abs().max(1e-7);
            assert!((folded[j] - staged[j]).abs() <= tol, "{j}");
            assert!((dense[j] - staged[j]).abs() <= tol, "{j}");
        }
    }

    /// The platform axes are double integrators: e^{Ah} = [1 h; 0 1], Γ = (h²/2, h)/M.
    #[test]
    fn exact_map_of_a_double_integrator_is_closed_form() {
        let p = plant();
        let h = 0.1;
        let m = LinearMap::exact(&p, h).blocks().unwrap();
        let b = m.phi[idx::X];
        assert!((b[0] - 1.0).abs() < 1e-15 && (b[1] - h).abs() < 1e-16);
        assert!(b[2].abs() < 1e-18 && (b[3] - 1.0).abs() < 1e-15);
        let g = m.gamma[idx::X];
        assert!((g[0] - h * h / 2.0 / 500.0).abs() < 1e-19);
        assert!((g[3] - h / 500.0).abs() < 1e-18);
        assert_eq!((g[1], g[2], g[4], g[5]), (0.0, 0.0, 0.0, 0.0));
    }

    /// An unstable test mass (K < 0) alone: e^{Ah} = [cosh ωh, sinh ωh/ω; ω sinh ωh, cosh ωh].
    #[test]
    fn exact_map_of_the_test_mass_is_hyperbolic() {
        let p = plant();
        let h = 0.1;
        let w = 1.5e-4_f64.sqrt();
        let b = LinearMap::exact(&p, h).blocks().unwrap().phi[idx::X1];
        let expect = [
            (w * h).cosh(),
            (w * h).sinh() / w,
            w * (w * h).sinh(),
            (w * h).cosh(),
        ];
        for i in 0..4 {
            assert!(
                (b[i] - expect[i]).abs() <= 1e-16 * expect[i].abs().max(1.0),
                "{i}"
            );
        }
    }
}

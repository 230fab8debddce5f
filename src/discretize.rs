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
//! with nalgebra's scaling-and-squaring Padé exponential; [`StepMap::exact`], what runs use,
//! evaluates the same exponential block by block, in closed form for the ideal plant's
//! blocks.
//!
//! Both maps are block diagonal in the coordinate/velocity pairs b = (`x[b]`, `x[b + NQ]`): the
//! platform axes are double integrators driven by their own wrench component, and each test
//! mass is an oscillator driven by the platform's acceleration, never by its position.
//! [`StepMap`] stores only those 2×2 blocks (and their 2×3 input columns), which is what the
//! lane kernel applies per step: 30 products instead of 130 for the dense map.
//! This module computes once per parameter set; it does no I/O and knows nothing of runs.

use crate::plant::{Input, NQ, NX, Plant, idx};
use crate::real::Real;
use nalgebra::{DMatrix, SMatrix};

/// Number of held inputs: the platform wrench (F_x, F_y, T_z).
pub const NW: usize = 3;

/// How the plant is advanced between samples.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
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

    /// The block form, or `None` when the map does not have the ideal plant's structure:
    /// Φ coupling coordinate pairs, or a platform axis driven by another axis's wrench.
    ///
    /// Those entries are exact zeros in both maps: every product that could fill them has
    /// a zero factor, in RK4's stages as in the Padé products and LU solve.
    pub fn blocks(&self) -> Option<StepMap<f64>> {
        for r in 0..NX {
            for c in 0..NX {
                if r % NQ != c % NQ && self.phi[(r, c)] != 0.0 {
                    return None;
                }
            }
            let b = r % NQ;
            if b < NW && (0..NW).any(|k| k != b && self.gamma[(r, k)] != 0.0) {
                return None;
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
            gamma_platform: core::array::from_fn(|b| [self.gamma[(b, b)], self.gamma[(b + NQ, b)]]),
            gamma_tm: core::array::from_fn(|i| {
                let b = idx::X1 + i;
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
///
/// Pairs 0..3 are the platform axes (x, y, φ), each driven by its own wrench component only
/// (eq. 5: ẍ = F_x/M, ...); pairs 3 and 4 are the test masses, driven by all three through
/// the platform's acceleration (eq. 7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMap<T> {
    /// Φ_b of pair b = (`x[b]`, `x[b + NQ]`), row-major: [Φ_qq, Φ_qv, Φ_vq, Φ_vv].
    pub phi: [[T; 4]; NQ],
    /// Γ of platform pair b for w_b: [Γ_q, Γ_v].
    pub gamma_platform: [[T; 2]; 3],
    /// Γ of test-mass pair i, row-major 2 × 3: [Γ_q,Fx, Γ_q,Fy, Γ_q,Tz, Γ_v,Fx, Γ_v,Fy, Γ_v,Tz].
    pub gamma_tm: [[T; 6]; 2],
}

impl StepMap<f64> {
    /// Appends every coefficient's bits to `out`: two maps with the same fingerprint step
    /// the same states to the same bits.
    pub fn fingerprint(&self, out: &mut Vec<u64>) {
        let phi = self.phi.iter().flatten();
        let gamma = self.gamma_platform.iter().flatten();
        let tm = self.gamma_tm.iter().flatten();
        out.extend(phi.chain(gamma).chain(tm).map(|v| v.to_bits()));
    }

    /// The exact zero-order-hold map over `h_s` (s), block by block: for each pair b,
    /// exp([A_b B_b; 0 0] h) = [Φ_b Γ_b; 0 I] with the 2 × 2 block A_b and its 2 × 3 inputs
    /// B_b: five 5 × 5 exponentials instead of one 13 × 13 ([`LinearMap::exact`], the
    /// reference). Blocks of the ideal plant's form take the closed form of
    /// `oscillator_zoh`, any other the Padé exponential; `None` when A couples pairs (not
    /// the ideal plant).
    pub fn exact(plant: &Plant<f64>, h_s: f64) -> Option<Self> {
        let (a, b) = LinearMap::continuous(plant);
        let mut phi = SMatrix::<f64, NX, NX>::zeros();
        let mut gamma = SMatrix::<f64, NX, NW>::zeros();
        for r in 0..NX {
            for c in 0..NX {
                if r % NQ != c % NQ && a[(r, c)] != 0.0 {
                    return None;
                }
            }
        }
        for blk in 0..NQ {
            let rows = [blk, blk + NQ];
            let [q, v] = rows;
            let oscillator = a[(q, q)] == 0.0
                && a[(q, v)] == 1.0
                && a[(v, v)] == 0.0
                && (0..NW).all(|k| b[(q, k)] == 0.0);
            let e = if oscillator {
                oscillator_zoh(a[(v, q)], core::array::from_fn(|k| b[(v, k)]), h_s)
            } else {
                let mut m = SMatrix::<f64, 5, 5>::zeros();
                for (i, &r) in rows.iter().enumerate() {
                    for (j, &c) in rows.iter().enumerate() {
                        m[(i, j)] = a[(r, c)] * h_s;
                    }
                    for k in 0..NW {
                        m[(i, 2 + k)] = b[(r, k)] * h_s;
                    }
                }
                m.exp()
            };
            for (i, &r) in rows.iter().enumerate() {
                for (j, &c) in rows.iter().enumerate() {
                    phi[(r, c)] = e[(i, j)];
                }
                for k in 0..NW {
                    gamma[(r, k)] = e[(i, 2 + k)];
                }
            }
        }
        LinearMap { phi, gamma }.blocks()
    }
}

/// exp([A_b B_b; 0 0] h) in closed form for the ideal plant's blocks, A_b = [0 1; a 0] and
/// B_b = [0; bᵀ]: the platform axes (a = 0, eq. 5) and the test masses (a = −K_i, eq. 7).
///
/// Since A_b² = a·I, with ω = √a and s = |ω|h,
/// ```text
/// e^{A_b h}        = [C, h·S; a·h·S, C],     C = cosh s, S = sinh(s)/s   (a > 0)
///                                            C = cos s,  S = sin(s)/s    (a < 0)
/// ∫₀^h e^{A_b t} dt B_b = [h²·G·bᵀ; h·S·bᵀ],  G = (C − 1)/(a h²) = ½·(S(s/2))²
/// ```
/// and C = S = 1, G = ½ at a = 0. G is written through the half angle because C − 1
/// cancels for small s (s ≈ 1e-3 for the paper's test masses at Ts); every factor is then
/// a libm function of a well-conditioned argument, a few ulp from the exact value. It
/// replaces five Padé exponentials, which were most of a run's preparation in a
/// campaign where every run brings a new model.
fn oscillator_zoh(a: f64, input: [f64; NW], h: f64) -> SMatrix<f64, 5, 5> {
    // sinh(x)/x or sin(x)/x: x = 0 only when a = 0 or h = 0, where the limit 1 holds.
    let ratio = |x: f64| {
        if x == 0.0 {
            1.0
        } else if a > 0.0 {
            x.sinh() / x
        } else {
            x.sin() / x
        }
    };
    let s = a.abs().sqrt() * h;
    let c = if a > 0.0 { s.cosh() } else { s.cos() };
    let ss = ratio(s);
    let half = ratio(0.5 * s);
    let g = 0.5 * half * half;
    let mut e = SMatrix::<f64, 5, 5>::identity();
    e[(0, 0)] = c;
    e[(0, 1)] = h * ss;
    e[(1, 0)] = a * h * ss;
    e[(1, 1)] = c;
    for (k, bk) in input.iter().enumerate() {
        e[(0, 2 + k)] = bk * h * h * g;
        e[(1, 2 + k)] = bk * h * ss;
    }
    e
}

/// Maps kept per worker: enough for the distinct parameter sets of a lane group and its
/// neighbours, small enough to scan.
const CACHED_MAPS: usize = 64;

/// What a step map is a function of: the integrator, the step and every plant parameter,
/// as bits.
type MapKey = [u64; 16];

/// A worker's most recent step maps, oldest overwritten first: runs that differ only in
/// their noise seeds, pairing or controller share the plant and step, so each map is
/// computed once per parameter set.
#[derive(Debug, Default)]
pub struct StepMaps {
    entries: Vec<(MapKey, Option<StepMap<f64>>)>,
    /// The slot the next new map goes to once the cache is full.
    next: usize,
}

impl StepMaps {
    /// The block map of `integrator` over `h_s` (s): the folded RK4 step, or the exact
    /// zero-order hold. `None` when the plant is not block diagonal.
    ///
    /// The last 64 maps are kept and a copy returned. The map is a pure function of its
    /// key, so a copy is bit for bit the map computed again ([`StepMap::compute`]).
    pub fn of(
        &mut self,
        integrator: Integrator,
        plant: &Plant<f64>,
        h_s: f64,
    ) -> Option<StepMap<f64>> {
        let [t1, t2] = &plant.test_masses;
        let values = [
            h_s,
            plant.mass_kg,
            plant.inertia_kg_m2,
            t1.stiffness_per_s2,
            t1.mass_kg,
            t1.x_m,
            t1.y_m,
            t1.cos_axis,
            t1.sin_axis,
            t2.stiffness_per_s2,
            t2.mass_kg,
            t2.x_m,
            t2.y_m,
            t2.cos_axis,
            t2.sin_axis,
        ];
        let mut key: MapKey = [integrator as u64; 16];
        for (k, v) in key[1..].iter_mut().zip(values) {
            *k = v.to_bits();
        }
        if let Some((_, map)) = self.entries.iter().find(|(k, _)| *k == key) {
            return *map;
        }
        let map = StepMap::compute(integrator, plant, h_s);
        if self.entries.len() < CACHED_MAPS {
            // Room for all at the first map: the cache allocates once per worker.
            self.entries.reserve_exact(CACHED_MAPS - self.entries.len());
            self.entries.push((key, map));
        } else {
            self.entries[self.next] = (key, map);
            self.next = (self.next + 1) % CACHED_MAPS;
        }
        map
    }
}

impl StepMap<f64> {
    /// The block map of `integrator` over `h_s` (s), computed afresh ([`StepMaps::of`]
    /// keeps them).
    pub fn compute(integrator: Integrator, plant: &Plant<f64>, h_s: f64) -> Option<Self> {
        match integrator {
            Integrator::Rk4 => LinearMap::rk4(plant, h_s).blocks(),
            Integrator::Exact => Self::exact(plant, h_s),
        }
    }
}

impl<T: Real> StepMap<T> {
    /// Lane `l` holds `maps[l]`: each run in a lane keeps its own parameters.
    ///
    /// # Panics
    /// If `maps.len()` is not `T::LANES`.
    // `always`, as every lane-group constructor: called from the lane kernel's
    // `#[target_feature]` functions, an outlined copy has no AVX and makes each lane
    // operation a call.
    #[inline(always)]
    pub fn from_lanes(maps: &[StepMap<f64>]) -> Self {
        assert_eq!(maps.len(), T::LANES, "one map per lane");
        Self {
            phi: core::array::from_fn(|b| {
                core::array::from_fn(|i| T::from_fn(|l| maps[l].phi[b][i]))
            }),
            gamma_platform: core::array::from_fn(|b| {
                core::array::from_fn(|i| T::from_fn(|l| maps[l].gamma_platform[b][i]))
            }),
            gamma_tm: core::array::from_fn(|b| {
                core::array::from_fn(|i| T::from_fn(|l| maps[l].gamma_tm[b][i]))
            }),
        }
    }

    /// The input term Γ w of one held step: per platform pair `Γ_b w_b`, per test-mass
    /// pair `(g0 w0 + g1 w1) + g2 w2`.
    #[inline(always)]
    pub fn input_term(&self, w: &[T; NW]) -> [T; NX] {
        let mut gw = [T::zero(); NX];
        for b in 0..3 {
            let g = &self.gamma_platform[b];
            gw[b] = g[0] * w[b];
            gw[b + NQ] = g[1] * w[b];
        }
        for i in 0..2 {
            let b = idx::X1 + i;
            let g = &self.gamma_tm[i];
            gw[b] = g[2].mul_add(w[2], g[1].mul_add(w[1], g[0] * w[0]));
            gw[b + NQ] = g[5].mul_add(w[2], g[4].mul_add(w[1], g[3] * w[0]));
        }
        gw
    }

    /// One held step from its input term `gw` ([`StepMap::input_term`]): per pair b,
    /// (q, v) ← Φ_b (q, v) + gw_b. The loop calls this with a held `gw` and recomputes it
    /// only when the input changes; [`StepMap::apply`] is the two in one.
    #[inline(always)]
    pub fn apply_held(&self, x: &mut [T; NX], gw: &[T; NX]) {
        for b in 0..NQ {
            let (mut q, mut v) = (x[b], x[b + NQ]);
            self.apply_pair_held(b, &mut q, &mut v, [gw[b], gw[b + NQ]]);
            (x[b], x[b + NQ]) = (q, v);
        }
    }

    /// [`StepMap::apply_held`] of pair b alone, (q, v) ← Φ_b (q, v) + (gq, gv): the pairs
    /// are independent, so a run of held steps can advance one pair at a time with its
    /// state and coefficients in registers, to the same bits.
    #[inline(always)]
    pub fn apply_pair_held(&self, b: usize, q: &mut T, v: &mut T, [gq, gv]: [T; 2]) {
        let p = &self.phi[b];
        let (q0, v0) = (*q, *v);
        *q = p[0].mul_add(q0, p[1].mul_add(v0, gq));
        *v = p[2].mul_add(q0, p[3].mul_add(v0, gv));
    }

    /// One held step: per pair b, (q, v) ← Φ_b (q, v) + Γ_b w.
    ///
    /// The order of operations is fixed by [`StepMap::input_term`] and
    /// [`StepMap::apply_held`], so a lane and a scalar run round alike.
    #[inline(always)]
    pub fn apply(&self, x: &mut [T; NX], w: &[T; NW]) {
        self.apply_held(x, &self.input_term(w));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant() -> Plant<f64> {
        crate::plant::reference::paper_prototype()
    }

    /// A cached map is the map computed again, to the bit, on a hit, on a miss and after
    /// eviction; a key differing in any parameter or the step is never a hit.
    #[test]
    fn cached_maps_are_the_maps_computed_again() {
        let base = plant();
        let mut other = base;
        other.test_masses[1].stiffness_per_s2 *= 1.001;
        let bits = |m: Option<StepMap<f64>>| format!("{m:?}");
        let mut maps = StepMaps::default();
        // More distinct keys than the cache holds, twice over, so that entries are evicted
        // and recomputed.
        for round in 0..2 {
            for i in 0..(CACHED_MAPS + 6) {
                let h = 0.01 * (1.0 + i as f64 / 64.0);
                for integrator in [Integrator::Rk4, Integrator::Exact] {
                    for p in [&base, &other] {
                        let want = StepMap::compute(integrator, p, h);
                        assert!(want.is_some());
                        assert_eq!(
                            bits(maps.of(integrator, p, h)),
                            bits(want),
                            "round {round}, step {h}, {integrator:?}"
                        );
                        // The second call is a hit.
                        assert_eq!(bits(maps.of(integrator, p, h)), bits(want));
                    }
                }
            }
        }
        let (a, b) = (
            maps.of(Integrator::Rk4, &base, 0.01),
            maps.of(Integrator::Rk4, &other, 0.01),
        );
        assert_ne!(a, b, "the perturbed stiffness changes the map");
        assert_ne!(a, maps.of(Integrator::Exact, &base, 0.01));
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
        let g = m.gamma_platform[idx::X];
        assert!((g[0] - h * h / 2.0 / 500.0).abs() < 1e-19);
        assert!((g[1] - h / 500.0).abs() < 1e-18);
    }

    /// The block-wise exponential is the dense one.
    #[test]
    fn blockwise_exact_map_matches_the_dense_exponential() {
        let p = plant();
        let dense = LinearMap::exact(&p, 0.1).blocks().unwrap();
        let blocks = StepMap::exact(&p, 0.1).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * a.abs().max(b.abs()).max(1e-300);
        for b in 0..NQ {
            for i in 0..4 {
                assert!(close(dense.phi[b][i], blocks.phi[b][i]), "phi {b} {i}");
            }
        }
        for i in 0..2 {
            for k in 0..6 {
                assert!(
                    close(dense.gamma_tm[i][k], blocks.gamma_tm[i][k]),
                    "gamma {i} {k}"
                );
            }
        }
    }

    /// The augmented matrix [A_b B_b; 0 0]·h of an ideal-plant block.
    fn augmented(a: f64, input: [f64; NW], h: f64) -> SMatrix<f64, 5, 5> {
        let mut m = SMatrix::<f64, 5, 5>::zeros();
        m[(0, 1)] = h;
        m[(1, 0)] = a * h;
        for (k, bk) in input.iter().enumerate() {
            m[(1, 2 + k)] = bk * h;
        }
        m
    }

    /// The closed form against nalgebra's Padé exponential of the same matrix, for double
    /// integrators, oscillators and unstable masses with ‖M‖₁ ≤ 1, where the Padé
    /// approximant needs no squaring and its backward error is below ε. The closed form is
    /// within 5ε of exact (see the next test) and the Padé within about 3ε (its backward
    /// error and the rounding of its few products and solve), so they agree to 8ε.
    #[test]
    fn closed_form_blocks_are_the_pade_exponential() {
        let input = [0.3, -0.7, 1.0];
        for a in [0.0, 1.5e-4, -1.5e-4, 1e-10, -1e-10, 0.5, -0.5, 1.0, -1.0] {
            for h in [0.01, 0.1, 1.0] {
                let pade = augmented(a, input, h).exp();
                let closed = oscillator_zoh(a, input, h);
                for i in 0..5 {
                    for j in 0..5 {
                        let (p, c) = (pade[(i, j)], closed[(i, j)]);
                        assert!(
                            (p - c).abs() <= 8.0 * f64::EPSILON * p.abs(),
                            "a = {a}, h = {h}, ({i}, {j}): Padé {p:e}, closed form {c:e}"
                        );
                    }
                }
            }
        }
    }

    /// Beyond the Padé's unsquared range (s = |ω|h up to 6), the closed form keeps the
    /// semigroup law of the exact map: one step of 2h is two steps of h,
    /// e^{2Ah} = (e^{Ah})² and Γ(2h) = e^{Ah}Γ(h) + Γ(h). Each closed-form entry is within
    /// δ = 5ε (at most ten roundings of ε/2: libm's sinh, a division, the square, three
    /// products), so an entry of the product, a sum of at most three terms pᵢqᵢ, is within
    /// (3ε + 2δ)·Σ|pᵢ||qᵢ| of exact, and the one step of 2h within δ of it.
    #[test]
    fn closed_form_blocks_compose_like_the_exponential() {
        let input = [0.3, -0.7, 1.1];
        for a in [0.25, -0.25, 2.0, -2.0, 9.0, -9.0] {
            let h = 1.0;
            let one = oscillator_zoh(a, input, h);
            let two = oscillator_zoh(a, input, 2.0 * h);
            let abs = one.abs();
            let composed = one * one;
            let size = abs * abs;
            for i in 0..2 {
                for j in 0..5 {
                    let delta = 5.0 * f64::EPSILON;
                    let tol = (3.0 * f64::EPSILON + 2.0 * delta) * size[(i, j)]
                        + delta * two[(i, j)].abs();
                    assert!(
                        (composed[(i, j)] - two[(i, j)]).abs() <= tol,
                        "a = {a}, ({i}, {j}): two steps {:e}, one step of 2h {:e}",
                        composed[(i, j)],
                        two[(i, j)]
                    );
                }
            }
        }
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
            // A few ulp: the Padé approximant against libm's cosh/sinh.
            assert!(
                (b[i] - expect[i]).abs() <= 4.0 * f64::EPSILON * expect[i].abs(),
                "{i}: {} vs {}",
                b[i],
                expect[i]
            );
        }
    }
}

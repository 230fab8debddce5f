//! Mass matrix, Coriolis/centrifugal bias, potential and generalised forces of the testbed,
//! derived by hand from the exact kinematics (eqs. (13), (17)-(28) without their
//! approximations).
//!
//! # Derivation
//! Notation per pendulum (index i dropped): s = sin θ, c = cos θ, u = (cos φ_i, sin φ_i) and
//! p = (x_pi, y_pi) in the body frame, S = [[0, −1], [1, 0]] (rotation by +90°), R = R(φ).
//!
//! Kinematics (eq. 13, rotated exactly rather than as in (18)/(A2)):
//! ```text
//! b  = p + e s u                     body offset of the centre of mass from (x, y)
//! B  = R b,   U = R u                the same in the inertial frame; ∂B/∂φ = S B, ∂U/∂φ = S U
//! r_c = (x, y) + B,   z_c = e c      centre of mass (height above the shaft)
//! v_c = ṙ + φ̇ S B + θ̇ e c U,   ż_c = −e s θ̇
//! ω   = φ̇ Z + θ̇ n,   n = Z × u        bar axis a = c Z + s u, second transverse axis t = c u − s Z
//! ω·n = θ̇,   ω·t = −φ̇ s,   ω·a = φ̇ c
//! ```
//! With J_t = J_mi (transverse) and J_a (axial) about the centre of mass, the pendulum's
//! kinetic energy is
//! ```text
//! T_i = ½ m (|v_c|² + ż_c²) + ½ (J_t θ̇² + J_t s² φ̇² + J_a c² φ̇²)
//! |v_c|² + ż_c² = |ṙ|² + φ̇² |b|² + e² θ̇² + 2 φ̇ ṙ·S B + 2 θ̇ e c ṙ·U + 2 φ̇ θ̇ e c α
//! α = (S p)·u = x_pi sin φ_i − y_pi cos φ_i      (the third column of C_g, eq. A4)
//! |b|² = |p|² + 2 e s β + e² s²,   β = p·u = x_pi cos φ_i + y_pi sin φ_i   (eq. 27)
//! ```
//! Note the vertical velocity ż_c, which (A2) omits: with it, the θθ entry is the constant
//! J_i = J_mi + m e² of eq. (30), not J_mi + m e² cos² θ.
//!
//! Mass matrix, T = ½ q̇ᵀ M(q) q̇ with q = (x, y, φ, θ1, θ2) (the exact form of eq. (21)):
//! ```text
//! M_xx = M_yy = M + Σ m          M_xφ = −Σ m B_y     M_yφ = Σ m B_x
//! M_xθ = m e c U_x               M_yθ = m e c U_y    M_φθ = m e c α
//! M_φφ = I_z + Σ I_zi,   I_zi = m |b|² + J_t s² + J_a c²          (eq. 20, corrected)
//! M_θθ = J_i = J_mi + m e²                                          (eq. 30, exact)
//! ```
//! Bias h = Ṁ q̇ − ∂T/∂q (eq. 24's d/dt ∂T/∂q̇ − ∂T/∂q less M q̈). M depends on φ and θ_i only:
//! ```text
//! ∂M_xφ/∂φ = −m B_x   ∂M_yφ/∂φ = −m B_y   ∂M_xθ/∂φ = −m e c U_y   ∂M_yθ/∂φ = m e c U_x
//! ∂M_xφ/∂θ = −m e c U_y   ∂M_yφ/∂θ = m e c U_x   ∂M_xθ/∂θ = −m e s U_x   ∂M_yθ/∂θ = −m e s U_y
//! ∂M_φθ/∂θ = −m e s α     ∂M_φφ/∂θ = D = 2 m e c β + 2 (m e² + J_t − J_a) s c   (= İ_zi/θ̇)
//! ```
//! Collecting terms, the φ-derivatives cancel in h_φ (the whole system is turned rigidly by φ)
//! and every velocity-product term but φ̇² cancels in h_θ:
//! ```text
//! h_x = Σ m (−φ̇² B_x − 2 φ̇ θ̇ e c U_y − θ̇² e s U_x)       centripetal, Coriolis, tilt
//! h_y = Σ m (−φ̇² B_y + 2 φ̇ θ̇ e c U_x − θ̇² e s U_y)
//! h_φ = Σ (D φ̇ θ̇ − m e s α θ̇²)                           D φ̇ θ̇ = İ_zi φ̇ (eqs. 26, 27)
//! h_θ = −½ D φ̇² = −φ̇² (m e c β + (m e² + J_t − J_a) s c)   centrifugal (G_i of eq. 31)
//! ```
//! The first two are the inertial acceleration of each centre of mass, m (a_c − r̈ − …), as
//! they must be; h_θ has no Coriolis term because the Coriolis force 2 m φ̇ Z × v_rel is
//! along n, normal to the tilt plane.
//!
//! Potential (eq. 22 with the full cos θ, zero at rest) and its gradient (eq. 25):
//! ```text
//! U = Σ ½ k θ² + m g e (cos θ − 1),   ∂U/∂θ = k θ − m g e sin θ
//! ```
//! Generalised forces (eqs. 26 and 28): Q = (F_x − b_x ẋ, F_y − b_y ẏ, T_z − b_φ φ̇, f_1 d_1,
//! f_2 d_2), with (F_x, F_y) rotated by R(φ) first when given in the body frame.
//!
//! Equations of motion (eq. 24): M(q) q̈ = Q − h(q, q̇) − ∂U/∂q.

use super::{ForceFrame, PhysicalTestbed, idx};
use crate::plant::{Input, NQ, NX};
use nalgebra::{Matrix5, Vector5};

/// Configuration-dependent quantities of one pendulum, computed once per evaluation.
#[derive(Debug, Clone, Copy)]
struct Kin {
    m: f64,
    e: f64,
    jt: f64,
    ja: f64,
    s: f64,
    c: f64,
    /// B = R b, inertial offset of the centre of mass from (x, y).
    b: [f64; 2],
    /// U = R u, inertial tilt direction.
    u: [f64; 2],
    /// |b|².
    b2: f64,
    /// α = (S p)·u.
    alpha: f64,
    /// β = p·u.
    beta: f64,
}

impl PhysicalTestbed {
    fn kinematics(&self, q: &[f64; NQ]) -> [Kin; 2] {
        let (sp, cp) = q[idx::PHI].sin_cos();
        let rot = |v: [f64; 2]| [cp * v[0] - sp * v[1], sp * v[0] + cp * v[1]];
        let mut out = [None; 2];
        for (i, p) in self.pendulums.iter().enumerate() {
            let (s, c) = q[idx::THETA1 + i].sin_cos();
            let (si, ci) = p.tilt_angle_rad.sin_cos();
            let e = p.com_distance_m;
            let body = [p.shaft_x_m + e * s * ci, p.shaft_y_m + e * s * si];
            let (jt, ja) = p.com_inertia();
            out[i] = Some(Kin {
                m: p.mass_kg,
                e,
                jt,
                ja,
                s,
                c,
                b: rot(body),
                u: rot([ci, si]),
                b2: body[0] * body[0] + body[1] * body[1],
                alpha: p.shaft_x_m * si - p.shaft_y_m * ci,
                beta: p.shaft_x_m * ci + p.shaft_y_m * si,
            });
        }
        out.map(|k| k.expect("both pendulums filled"))
    }

    /// M(q), the 5×5 symmetric positive definite mass matrix in (x, y, φ, θ1, θ2).
    pub fn mass_matrix(&self, q: &[f64; NQ]) -> Matrix5<f64> {
        let kin = self.kinematics(q);
        let mut mm = Matrix5::zeros();
        let pl = &self.platform;
        mm[(0, 0)] = pl.mass_kg;
        mm[(1, 1)] = pl.mass_kg;
        mm[(2, 2)] = pl.inertia_kg_m2;
        for (i, k) in kin.iter().enumerate() {
            let t = idx::THETA1 + i;
            mm[(0, 0)] += k.m;
            mm[(1, 1)] += k.m;
            mm[(0, 2)] -= k.m * k.b[1];
            mm[(1, 2)] += k.m * k.b[0];
            // eq. (20), corrected: I_zi = m|b|² + J_t s² + J_a c².
            mm[(2, 2)] += k.m * k.b2 + k.jt * k.s * k.s + k.ja * k.c * k.c;
            let mec = k.m * k.e * k.c;
            mm[(0, t)] = mec * k.u[0];
            mm[(1, t)] = mec * k.u[1];
            mm[(2, t)] = mec * k.alpha;
            // eq. (30): J_i = J_mi + m e².
            mm[(t, t)] = k.jt + k.m * k.e * k.e;
        }
        for r in 0..NQ {
            for c in 0..r {
                mm[(r, c)] = mm[(c, r)];
            }
        }
        mm
    }

    /// h(q, q̇) = Ṁ q̇ − ∂T/∂q: the Coriolis and centrifugal terms (eqs. 26 and 31, exact).
    pub fn bias(&self, q: &[f64; NQ], qd: &[f64; NQ]) -> Vector5<f64> {
        let kin = self.kinematics(q);
        let wphi = qd[idx::PHI];
        let mut h = Vector5::zeros();
        for (i, k) in kin.iter().enumerate() {
            let wth = qd[idx::THETA1 + i];
            let (me, mes, mec) = (k.m * k.e, k.m * k.e * k.s, k.m * k.e * k.c);
            h[0] += -k.m * wphi * wphi * k.b[0]
                - 2.0 * mec * k.u[1] * wphi * wth
                - mes * k.u[0] * wth * wth;
            h[1] += -k.m * wphi * wphi * k.b[1] + 2.0 * mec * k.u[0] * wphi * wth
                - mes * k.u[1] * wth * wth;
            // D = ∂I_zi/∂θ, so D θ̇ = İ_zi (eq. 27 is its small-angle form).
            let d = 2.0 * me * k.c * k.beta + 2.0 * (me * k.e + k.jt - k.ja) * k.s * k.c;
            h[2] += d * wphi * wth - mes * k.alpha * wth * wth;
            h[idx::THETA1 + i] = -0.5 * d * wphi * wphi;
        }
        h
    }

    /// ∂U/∂q with the full sin θ (eq. 25).
    pub fn potential_gradient(&self, q: &[f64; NQ]) -> Vector5<f64> {
        let mut g = Vector5::zeros();
        for (i, p) in self.pendulums.iter().enumerate() {
            let th = q[idx::THETA1 + i];
            g[idx::THETA1 + i] = p.shaft_stiffness_n_m_per_rad * th
                - p.mass_kg * self.g * p.com_distance_m * th.sin();
        }
        g
    }

    /// U(q) = Σ ½ k_i θ_i² + m_i g e_i (cos θ_i − 1) (eq. 22), zero at rest.
    pub fn potential_energy(&self, q: &[f64; NQ]) -> f64 {
        self.pendulums
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let th = q[idx::THETA1 + i];
                0.5 * p.shaft_stiffness_n_m_per_rad * th * th
                    + p.mass_kg * self.g * p.com_distance_m * (th.cos() - 1.0)
            })
            .sum()
    }

    /// T(q, q̇) = ½ q̇ᵀ M(q) q̇ (eq. 21, exact).
    pub fn kinetic_energy(&self, q: &[f64; NQ], qd: &[f64; NQ]) -> f64 {
        let v = Vector5::from(*qd);
        0.5 * v.dot(&(self.mass_matrix(q) * v))
    }

    /// Q(q, q̇, u): inputs and air-bearing damping as generalised forces (eqs. 26 and 28).
    pub fn generalized_force(&self, q: &[f64; NQ], qd: &[f64; NQ], u: &Input<f64>) -> Vector5<f64> {
        let [fx, fy, tz] = u.wrench;
        let (fx, fy) = match self.force_frame {
            ForceFrame::Inertial => (fx, fy),
            ForceFrame::Body => {
                let (s, c) = q[idx::PHI].sin_cos();
                (c * fx - s * fy, s * fx + c * fy)
            }
        };
        let b = &self.platform.damping;
        Vector5::new(
            fx - b[0] * qd[idx::X],
            fy - b[1] * qd[idx::Y],
            tz - b[2] * qd[idx::PHI],
            u.tm_force_n[0] * self.pendulums[0].force_arm_m,
            u.tm_force_n[1] * self.pendulums[1].force_arm_m,
        )
    }

    /// q̈ from M(q) q̈ = Q − h − ∂U/∂q (eq. 24), NaN if M(q) does not factor.
    pub fn accelerations(&self, x: &[f64; NX], u: &Input<f64>) -> [f64; NQ] {
        let (q, qd) = super::split(x);
        let rhs =
            self.generalized_force(&q, &qd, u) - self.bias(&q, &qd) - self.potential_gradient(&q);
        match self.mass_matrix(&q).cholesky() {
            Some(ch) => ch.solve(&rhs).into(),
            None => [f64::NAN; NQ],
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::super::{BarShape, Platform};
    use super::*;
    use crate::testbed::PhysicalPendulum;

    /// A deliberately asymmetric testbed with heavy pendulums, so that every coupling is
    /// large and a wrong sign cannot hide behind a small factor.
    pub(crate) fn heavy_testbed() -> PhysicalTestbed {
        let pend = |x: f64, y: f64, ang: f64, k: f64| PhysicalPendulum {
            mass_kg: 3.0,
            com_distance_m: 0.12,
            shape: BarShape::Explicit {
                transverse_kg_m2: 0.011,
                axial_kg_m2: 0.002,
            },
            shaft_stiffness_n_m_per_rad: k,
            monitor_distance_m: 0.15,
            force_arm_m: 0.2,
            tilt_angle_rad: ang,
            shaft_x_m: x,
            shaft_y_m: y,
        };
        PhysicalTestbed::new(
            Platform {
                mass_kg: 20.0,
                inertia_kg_m2: 1.5,
                damping: [0.0; 3],
            },
            [pend(0.3, 0.2, 0.4, 6.0), pend(-0.25, 0.1, 2.0, 5.0)],
            9.81,
        )
        .unwrap()
    }

    /// Body rotation about Z, in 3-D.
    fn rz(a: f64) -> [[f64; 3]; 3] {
        let (s, c) = a.sin_cos();
        [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    }

    fn mat(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        r
    }

    /// Rotation by `t` about the unit axis `n` (Rodrigues).
    fn about(n: [f64; 3], t: f64) -> [[f64; 3]; 3] {
        let (s, c) = t.sin_cos();
        let k = [[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]];
        let kk = mat(&k, &k);
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = f64::from(u8::from(i == j)) + s * k[i][j] + (1.0 - c) * kk[i][j];
            }
        }
        r
    }

    /// Pose of pendulum i from first principles: centre of mass (3-D) and orientation.
    fn pose(tb: &PhysicalTestbed, i: usize, q: &[f64; NQ]) -> ([f64; 3], [[f64; 3]; 3]) {
        let p = &tb.pendulums[i];
        let (si, ci) = p.tilt_angle_rad.sin_cos();
        // Shaft axis n = Z × u in the body; tilting by θ about n takes Z towards +u.
        let tilt = about([-si, ci, 0.0], q[idx::THETA1 + i]);
        let orient = mat(&rz(q[idx::PHI]), &tilt);
        let arm = [
            p.com_distance_m * orient[0][2],
            p.com_distance_m * orient[1][2],
            p.com_distance_m * orient[2][2],
        ];
        let (s, c) = q[idx::PHI].sin_cos();
        let shaft = [
            q[idx::X] + c * p.shaft_x_m - s * p.shaft_y_m,
            q[idx::Y] + s * p.shaft_x_m + c * p.shaft_y_m,
            0.0,
        ];
        ([shaft[0] + arm[0], shaft[1] + arm[1], arm[2]], orient)
    }

    /// T computed without the mass matrix: centre-of-mass velocity and angular velocity by
    /// central differences of the pose along q̇, inertia tensor rotated with the bar.
    fn kinetic_energy_from_poses(tb: &PhysicalTestbed, q: &[f64; NQ], qd: &[f64; NQ]) -> f64 {
        let eps = 1e-6;
        let at = |sign: f64| {
            let mut r = *q;
            for k in 0..NQ {
                r[k] += sign * eps * qd[k];
            }
            r
        };
        let (qp, qm) = (at(1.0), at(-1.0));
        let pl = &tb.platform;
        let mut t = 0.5 * pl.mass_kg * (qd[0] * qd[0] + qd[1] * qd[1])
            + 0.5 * pl.inertia_kg_m2 * qd[2] * qd[2];
        for i in 0..2 {
            let (cp, op) = pose(tb, i, &qp);
            let (cm, om) = pose(tb, i, &qm);
            let (_, o) = pose(tb, i, q);
            let v: Vec<f64> = (0..3).map(|k| (cp[k] - cm[k]) / (2.0 * eps)).collect();
            // Ω = Ȯ Oᵀ, skew; ω = (Ω32, Ω13, Ω21).
            let mut od = [[0.0; 3]; 3];
            for a in 0..3 {
                for b in 0..3 {
                    od[a][b] = (op[a][b] - om[a][b]) / (2.0 * eps);
                }
            }
            let ot = [
                [o[0][0], o[1][0], o[2][0]],
                [o[0][1], o[1][1], o[2][1]],
                [o[0][2], o[1][2], o[2][2]],
            ];
            let w = mat(&od, &ot);
            let omega = [w[2][1], w[0][2], w[1][0]];
            let axis = [o[0][2], o[1][2], o[2][2]];
            let p = &tb.pendulums[i];
            let (jt, ja) = p.com_inertia();
            let wa: f64 = (0..3).map(|k| omega[k] * axis[k]).sum();
            let w2: f64 = omega.iter().map(|x| x * x).sum();
            // I = J_t (1 − a aᵀ) + J_a a aᵀ.
            let rot = jt * (w2 - wa * wa) + ja * wa * wa;
            t += 0.5 * p.mass_kg * v.iter().map(|x| x * x).sum::<f64>() + 0.5 * rot;
        }
        t
    }

    fn sample_states() -> Vec<([f64; NQ], [f64; NQ])> {
        vec![
            ([0.1, -0.2, 0.7, 0.3, -0.5], [0.4, -0.3, 0.9, 1.1, -0.8]),
            ([-1.0, 0.5, -2.1, -0.9, 0.2], [-0.2, 0.6, -0.4, 0.3, 1.5]),
            ([0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.2, 0.3, 0.4, 0.5]),
        ]
    }

    /// ½ q̇ᵀ M q̇ equals the kinetic energy of the bodies computed from their poses, for
    /// every pair of velocity directions (polarisation), so every entry of M is checked.
    #[test]
    fn mass_matrix_matches_kinetic_energy_of_the_poses() {
        let tb = heavy_testbed();
        for (q, _) in sample_states() {
            let mm = tb.mass_matrix(&q);
            for j in 0..NQ {
                for k in 0..NQ {
                    let mut v = [0.0; NQ];
                    v[j] += 1.0;
                    v[k] += 1.0;
                    let mut vj = [0.0; NQ];
                    vj[j] = 1.0;
                    let mut vk = [0.0; NQ];
                    vk[k] = 1.0;
                    let t = |v: &[f64; NQ]| kinetic_energy_from_poses(&tb, &q, v);
                    // T(e_j + e_k) − T(e_j) − T(e_k) = M_jk for j ≠ k; 2 T(e_j) = M_jj.
                    let fd = if j == k {
                        2.0 * t(&vj)
                    } else {
                        t(&v) - t(&vj) - t(&vk)
                    };
                    assert!(
                        (fd - mm[(j, k)]).abs() <= 1e-8 * (1.0 + mm[(j, k)].abs()),
                        "M[{j},{k}] = {} vs poses {fd}",
                        mm[(j, k)]
                    );
                }
            }
            assert!(mm.cholesky().is_some(), "M(q) must be positive definite");
        }
    }

    /// h = d/dt ∂T/∂q̇ − ∂T/∂q at q̈ = 0 and ∂U/∂q, by central differences of T and U.
    #[test]
    fn bias_and_potential_gradient_match_finite_differences() {
        let tb = heavy_testbed();
        for (q, qd) in sample_states() {
            let t = |q: &[f64; NQ], v: &[f64; NQ]| tb.kinetic_energy(q, v);
            // ∂T/∂q̇_k: exact for a quadratic form whatever the step.
            let dt_dv = |q: &[f64; NQ], k: usize| {
                let (mut vp, mut vm) = (qd, qd);
                vp[k] += 1.0;
                vm[k] -= 1.0;
                (t(q, &vp) - t(q, &vm)) / 2.0
            };
            let eps = 1e-6;
            let shift = |q: &[f64; NQ], dir: &[f64; NQ], s: f64| {
                let mut r = *q;
                for k in 0..NQ {
                    r[k] += s * dir[k];
                }
                r
            };
            let h = tb.bias(&q, &qd);
            let grad_u = tb.potential_gradient(&q);
            for k in 0..NQ {
                let mut ek = [0.0; NQ];
                ek[k] = 1.0;
                let ddt = (dt_dv(&shift(&q, &qd, eps), k) - dt_dv(&shift(&q, &qd, -eps), k))
                    / (2.0 * eps);
                let dtq =
                    (t(&shift(&q, &ek, eps), &qd) - t(&shift(&q, &ek, -eps), &qd)) / (2.0 * eps);
                let fd = ddt - dtq;
                assert!(
                    (fd - h[k]).abs() <= 1e-7 * (1.0 + h[k].abs()),
                    "h[{k}] = {} vs finite differences {fd}",
                    h[k]
                );
                let du = (tb.potential_energy(&shift(&q, &ek, eps))
                    - tb.potential_energy(&shift(&q, &ek, -eps)))
                    / (2.0 * eps);
                assert!(
                    (du - grad_u[k]).abs() <= 1e-7 * (1.0 + grad_u[k].abs()),
                    "dU/dq[{k}] = {} vs {du}",
                    grad_u[k]
                );
            }
        }
    }

    /// The rate of the linear momentum is the external force exactly: with forces only on
    /// the pendulums (internal actuators) it is zero to round-off.
    #[test]
    fn momentum_rate_is_the_external_force() {
        let tb = heavy_testbed();
        let u = Input {
            wrench: [0.0; 3],
            tm_force_n: [0.7, -0.4],
        };
        for (q, qd) in sample_states() {
            let mut x = [0.0; NX];
            x[..NQ].copy_from_slice(&q);
            x[NQ..].copy_from_slice(&qd);
            let qdd = Vector5::from(tb.accelerations(&x, &u));
            let mm = tb.mass_matrix(&q);
            let h = tb.bias(&q, &qd);
            // dP/dt = (M q̈ + h)_{x,y}; scale of the terms it sums.
            let scale = (mm * qdd).abs().max() + h.abs().max();
            for a in 0..2 {
                let rate = (mm * qdd)[a] + h[a];
                assert!(rate.abs() <= 1e-14 * scale, "dP/dt[{a}] = {rate}");
            }
        }
    }
}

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
//!
//! # Solving for q̈
//! Order q = (a, θ) with a = (x, y, φ). θ1 and θ2 do not couple directly (the pendulums
//! interact only through the platform), so M(q) has the block form
//! ```text
//! M = [ A   C ]     A = M_aa (3×3),  D = diag(J_1, J_2),
//!     [ Cᵀ  D ]     C = [c_1 c_2],   c_i = m e c (U_x, U_y, α)   (the M_aθ column of pendulum i)
//! ```
//! Row θ_i of M q̈ = r gives θ̈_i = (r_θi − c_i·ä)/J_i; substituted into the rows of a:
//! ```text
//! S ä = r_a − Σ c_i r_θi / J_i,   S = A − Σ c_i c_iᵀ / J_i   (Schur complement of D)
//! ```
//! M = Lᵀ diag(S, D) L with L = [[I, 0], [D⁻¹Cᵀ, I]], so M is positive definite if and only if
//! D and S are, and S is solved by a 3×3 LDLᵀ without pivoting:
//! ```text
//! d_1 = S_xx               l_yx = S_yx / d_1        l_φx = S_φx / d_1
//! d_2 = S_yy − l_yx S_yx   w = S_φy − l_φx S_yx     l_φy = w / d_2
//! d_3 = S_φφ − l_φx S_φx − l_φy w
//! ```
//! then L z = r', ẑ = z / d, Lᵀ ä = ẑ, and θ̈_i as above. This is the Cholesky factorisation
//! of M with θ1 and θ2 eliminated first: a symmetric ordering, as backward stable as the
//! natural one. J_i = J_mi + m e² > 0 for every testbed [`PhysicalTestbed::new`] accepts, so
//! only d_1, d_2, d_3 can fail; should one not be > 0 (or be NaN), M(q) did not factor and the
//! accelerations are NaN.

//!
//! # Lanes
//! The right-hand side is written over [`Real`] (`Model::accelerations`), with sin/cos from
//! `trig` and the NaN of a failed pivot chosen by selects, so that several testbeds
//! could be advanced in lock-step and agree bit for bit with the scalar path, which runs the
//! same code at `T = f64`.

use super::{ForceFrame, PhysicalPendulum, PhysicalTestbed, Platform, idx, trig};
use crate::plant::{Input, NQ, NX};
use crate::real::Real;
use nalgebra::{Matrix5, Vector5};

/// Constants of one pendulum that the equations of motion use, computed once per testbed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Coeffs<T> {
    /// m.
    m: T,
    /// e.
    e: T,
    /// m e.
    me: T,
    /// J_t (transverse, about the centre of mass).
    jt: T,
    /// J_a (axial).
    ja: T,
    /// J_i = J_t + m e², the θθ entry (eq. 30).
    j: T,
    /// 1 / J_i.
    inv_j: T,
    /// m e² + J_t − J_a, the coefficient of s c in D = ∂I_zi/∂θ.
    dj: T,
    /// u = (cos φ_i, sin φ_i), the body tilt direction.
    u: [T; 2],
    /// p = (x_pi, y_pi).
    p: [T; 2],
    /// α = (S p)·u.
    alpha: T,
    /// β = p·u.
    beta: T,
    /// k, shaft stiffness.
    k: T,
    /// m g e.
    mge: T,
    /// d, force arm.
    arm: T,
}

impl Coeffs<f64> {
    fn new(p: &PhysicalPendulum, g: f64) -> Self {
        let (si, ci) = p.tilt_angle_rad.sin_cos();
        let (m, e) = (p.mass_kg, p.com_distance_m);
        let (jt, ja) = p.com_inertia();
        let me = m * e;
        let j = jt + m * e * e;
        Self {
            m,
            e,
            me,
            jt,
            ja,
            j,
            inv_j: 1.0 / j,
            dj: me * e + jt - ja,
            u: [ci, si],
            p: [p.shaft_x_m, p.shaft_y_m],
            alpha: p.shaft_x_m * si - p.shaft_y_m * ci,
            beta: p.shaft_x_m * ci + p.shaft_y_m * si,
            k: p.shaft_stiffness_n_m_per_rad,
            mge: m * g * e,
            arm: p.force_arm_m,
        }
    }
}

impl<T: Real> Coeffs<T> {
    /// Lane i from `of(i)`.
    fn gather(of: impl Fn(usize) -> Coeffs<f64>) -> Self {
        let lanes: Vec<Coeffs<f64>> = (0..T::LANES).map(of).collect();
        let g = |f: fn(&Coeffs<f64>) -> f64| T::from_fn(|i| f(&lanes[i]));
        Self {
            m: g(|c| c.m),
            e: g(|c| c.e),
            me: g(|c| c.me),
            jt: g(|c| c.jt),
            ja: g(|c| c.ja),
            j: g(|c| c.j),
            inv_j: g(|c| c.inv_j),
            dj: g(|c| c.dj),
            u: [g(|c| c.u[0]), g(|c| c.u[1])],
            p: [g(|c| c.p[0]), g(|c| c.p[1])],
            alpha: g(|c| c.alpha),
            beta: g(|c| c.beta),
            k: g(|c| c.k),
            mge: g(|c| c.mge),
            arm: g(|c| c.arm),
        }
    }
}

/// Everything the right-hand side needs of a testbed, over [`Real`]: one testbed at
/// `T = f64`, or one testbed per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Model<T> {
    /// M, platform mass.
    mass: T,
    /// I_z, platform yaw inertia.
    inertia: T,
    /// (b_x, b_y, b_φ).
    damping: [T; 3],
    /// (F_x, F_y) along the body axes (rotated by R(φ)) rather than the inertial ones; the
    /// same in every lane.
    body_forces: bool,
    pend: [Coeffs<T>; 2],
}

impl Model<f64> {
    pub(super) fn new(
        platform: &Platform,
        pendulums: &[PhysicalPendulum; 2],
        g: f64,
        frame: ForceFrame,
    ) -> Self {
        Self {
            mass: platform.mass_kg,
            inertia: platform.inertia_kg_m2,
            damping: platform.damping,
            body_forces: frame == ForceFrame::Body,
            pend: pendulums.map(|p| Coeffs::new(&p, g)),
        }
    }
}

impl<T: Real> Model<T> {
    /// Testbed i in lane i, or `None` if the testbeds read (F_x, F_y) in different frames.
    /// `testbeds` must hold at least `T::LANES` testbeds.
    pub(crate) fn gather(testbeds: &[&PhysicalTestbed]) -> Option<Self> {
        let m = |i: usize| testbeds[i].model;
        let body_forces = m(0).body_forces;
        if (0..T::LANES).any(|i| m(i).body_forces != body_forces) {
            return None;
        }
        let g = |f: fn(&Model<f64>) -> f64| T::from_fn(|i| f(&m(i)));
        Some(Self {
            mass: g(|m| m.mass),
            inertia: g(|m| m.inertia),
            damping: [
                g(|m| m.damping[0]),
                g(|m| m.damping[1]),
                g(|m| m.damping[2]),
            ],
            body_forces,
            pend: [
                Coeffs::gather(|i| m(i).pend[0]),
                Coeffs::gather(|i| m(i).pend[1]),
            ],
        })
    }
}

/// Configuration-dependent quantities of one pendulum, computed once per evaluation.
#[derive(Debug, Clone, Copy)]
struct Kin<T> {
    /// sin θ, cos θ.
    s: T,
    c: T,
    /// B = R b, inertial offset of the centre of mass from (x, y).
    b: [T; 2],
    /// U = R u, inertial tilt direction.
    u: [T; 2],
    /// |b|².
    b2: T,
}

/// The kinematics of a configuration: sin φ, cos φ and both pendulums.
#[derive(Debug, Clone, Copy)]
struct Frame<T> {
    sp: T,
    cp: T,
    pend: [Kin<T>; 2],
}

/// M(q) by blocks (see "Solving for q̈"): A over (x, y, φ), the columns c_i and D.
#[derive(Debug, Clone, Copy)]
struct MassBlocks<T> {
    /// M_xx = M_yy.
    a_xx: T,
    /// M_xφ, M_yφ, M_φφ (M_xy = 0).
    a_xphi: T,
    a_yphi: T,
    a_phiphi: T,
    /// c_i = (M_xθi, M_yθi, M_φθi).
    c: [[T; 3]; 2],
    /// J_i and 1/J_i.
    j: [T; 2],
    inv_j: [T; 2],
}

/// Solves M q̈ = r by the Schur complement of the pendulum block (see "Solving for q̈"), or
/// returns NaN when a pivot is not positive.
#[inline(always)]
fn solve_blocks<T: Real>(mb: &MassBlocks<T>, r: &[T; NQ]) -> [T; NQ] {
    let [c1, c2] = mb.c;
    let (r1, r2) = (r[idx::THETA1], r[idx::THETA2]);
    // t_i = c_i / J_i.
    let t1 = [
        c1[0] * mb.inv_j[0],
        c1[1] * mb.inv_j[0],
        c1[2] * mb.inv_j[0],
    ];
    let t2 = [
        c2[0] * mb.inv_j[1],
        c2[1] * mb.inv_j[1],
        c2[2] * mb.inv_j[1],
    ];
    // S = A − Σ c_i t_iᵀ (lower triangle).
    // Each entry is a − p − q, fused as fms(q, fms(p, a)) with fms(b c, a) = a − b c.
    let s00 = (-c2[0]).mul_add(t2[0], (-c1[0]).mul_add(t1[0], mb.a_xx));
    let s10 = (-c2[1]).mul_add(t2[0], -(c1[1] * t1[0]));
    let s11 = (-c2[1]).mul_add(t2[1], (-c1[1]).mul_add(t1[1], mb.a_xx));
    let s20 = (-c2[2]).mul_add(t2[0], (-c1[2]).mul_add(t1[0], mb.a_xphi));
    let s21 = (-c2[2]).mul_add(t2[1], (-c1[2]).mul_add(t1[1], mb.a_yphi));
    let s22 = (-c2[2]).mul_add(t2[2], (-c1[2]).mul_add(t1[2], mb.a_phiphi));
    // r' = r_a − Σ t_i r_θi.
    let z0 = (-t2[0]).mul_add(r2, (-t1[0]).mul_add(r1, r[0]));
    let z1 = (-t2[1]).mul_add(r2, (-t1[1]).mul_add(r1, r[1]));
    let z2 = (-t2[2]).mul_add(r2, (-t1[2]).mul_add(r1, r[2]));
    // S = L diag(d) Lᵀ.
    let d1 = s00;
    let inv_d1 = T::one() / d1;
    let l10 = s10 * inv_d1;
    let l20 = s20 * inv_d1;
    let d2 = (-l10).mul_add(s10, s11);
    let inv_d2 = T::one() / d2;
    let w = (-l20).mul_add(s10, s21);
    let l21 = w * inv_d2;
    let d3 = (-l21).mul_add(w, (-l20).mul_add(s20, s22));
    // L z = r', then Lᵀ ä = z / d.
    let z1 = (-l10).mul_add(z0, z1);
    let z2 = (-l21).mul_add(z1, (-l20).mul_add(z0, z2));
    let a2 = z2 / d3;
    let a1 = (-l21).mul_add(a2, z1 * inv_d2);
    let a0 = (-l20).mul_add(a2, (-l10).mul_add(a1, z0 * inv_d1));
    let th1 = (-c1[2]).mul_add(a2, (-c1[1]).mul_add(a1, (-c1[0]).mul_add(a0, r1))) * mb.inv_j[0];
    let th2 = (-c2[2]).mul_add(a2, (-c2[1]).mul_add(a1, (-c2[0]).mul_add(a0, r2))) * mb.inv_j[1];
    // NaN unless every pivot is > 0 (a NaN pivot fails the comparison too).
    let (zero, nan) = (T::zero(), T::splat(f64::NAN));
    // A function rather than a closure, so that it inlines into a lane kernel's
    // instruction set.
    #[inline(always)]
    fn ok<T: Real>(d: [T; 3], v: T, zero: T, nan: T) -> T {
        d[0].select_gt(
            zero,
            d[1].select_gt(zero, d[2].select_gt(zero, v, nan), nan),
            nan,
        )
    }
    let d = [d1, d2, d3];
    [
        ok(d, a0, zero, nan),
        ok(d, a1, zero, nan),
        ok(d, a2, zero, nan),
        ok(d, th1, zero, nan),
        ok(d, th2, zero, nan),
    ]
}

impl<T: Real> Model<T> {
    #[inline(always)]
    fn frame(&self, q: &[T; NQ]) -> Frame<T> {
        let (sp, cp) = trig::sin_cos(q[idx::PHI]);
        Frame {
            sp,
            cp,
            pend: [self.kin(0, q, sp, cp), self.kin(1, q, sp, cp)],
        }
    }

    /// Pendulum i's kinematics, given sin φ and cos φ.
    #[inline(always)]
    fn kin(&self, i: usize, q: &[T; NQ], sp: T, cp: T) -> Kin<T> {
        // A function rather than a closure, so that it inlines into a lane kernel's
        // instruction set.
        #[inline(always)]
        fn rotate<T: Real>(v: [T; 2], sp: T, cp: T) -> [T; 2] {
            [cp.mul_add(v[0], -(sp * v[1])), sp.mul_add(v[0], cp * v[1])]
        }
        let k = &self.pend[i];
        let (s, c) = trig::sin_cos(q[idx::THETA1 + i]);
        let es = k.e * s;
        let body = [es.mul_add(k.u[0], k.p[0]), es.mul_add(k.u[1], k.p[1])];
        Kin {
            s,
            c,
            b: rotate(body, sp, cp),
            u: rotate(k.u, sp, cp),
            b2: body[0].mul_add(body[0], body[1] * body[1]),
        }
    }

    #[inline(always)]
    fn mass_blocks(&self, f: &Frame<T>) -> MassBlocks<T> {
        let mut mb = MassBlocks {
            a_xx: self.mass,
            a_xphi: T::zero(),
            a_yphi: T::zero(),
            a_phiphi: self.inertia,
            c: [[T::zero(); 3]; 2],
            j: [T::zero(); 2],
            inv_j: [T::zero(); 2],
        };
        for (i, (k, kn)) in self.pend.iter().zip(&f.pend).enumerate() {
            mb.a_xx += k.m;
            mb.a_xphi = (-k.m).mul_add(kn.b[1], mb.a_xphi);
            mb.a_yphi = k.m.mul_add(kn.b[0], mb.a_yphi);
            // eq. (20), corrected: I_zi = m|b|² + J_t s² + J_a c².
            let i_z =
                k.m.mul_add(kn.b2, (k.jt * kn.s).mul_add(kn.s, k.ja * kn.c * kn.c));
            mb.a_phiphi += i_z;
            let mec = k.me * kn.c;
            mb.c[i] = [mec * kn.u[0], mec * kn.u[1], mec * k.alpha];
            // eq. (30): J_i = J_mi + m e².
            mb.j[i] = k.j;
            mb.inv_j[i] = k.inv_j;
        }
        mb
    }

    #[inline(always)]
    fn bias_at(&self, f: &Frame<T>, qd: &[T; NQ]) -> [T; NQ] {
        let two = T::splat(2.0);
        let wphi = qd[idx::PHI];
        let mut h = [T::zero(); NQ];
        for (i, (k, kn)) in self.pend.iter().zip(&f.pend).enumerate() {
            let wth = qd[idx::THETA1 + i];
            let (mes, mec) = (k.me * kn.s, k.me * kn.c);
            h[0] += -k.m * wphi * wphi * kn.b[0]
                - two * mec * kn.u[1] * wphi * wth
                - mes * kn.u[0] * wth * wth;
            h[1] += -k.m * wphi * wphi * kn.b[1] + two * mec * kn.u[0] * wphi * wth
                - mes * kn.u[1] * wth * wth;
            // D = ∂I_zi/∂θ, so D θ̇ = İ_zi (eq. 27 is its small-angle form).
            let d = two * k.me * kn.c * k.beta + two * k.dj * kn.s * kn.c;
            h[2] += d * wphi * wth - mes * k.alpha * wth * wth;
            h[idx::THETA1 + i] = T::splat(-0.5) * d * wphi * wphi;
        }
        h
    }

    #[inline(always)]
    fn potential_gradient_at(&self, f: &Frame<T>, q: &[T; NQ]) -> [T; NQ] {
        let mut g = [T::zero(); NQ];
        for (i, (k, kn)) in self.pend.iter().zip(&f.pend).enumerate() {
            g[idx::THETA1 + i] = k.k.mul_add(q[idx::THETA1 + i], -(k.mge * kn.s));
        }
        g
    }

    #[inline(always)]
    fn generalized_force_at(&self, f: &Frame<T>, qd: &[T; NQ], u: &Input<T>) -> [T; NQ] {
        let [fx, fy, tz] = u.wrench;
        let (fx, fy) = if self.body_forces {
            (f.cp * fx - f.sp * fy, f.sp * fx + f.cp * fy)
        } else {
            (fx, fy)
        };
        let b = &self.damping;
        [
            fx - b[0] * qd[idx::X],
            fy - b[1] * qd[idx::Y],
            tz - b[2] * qd[idx::PHI],
            u.tm_force_n[0] * self.pend[0].arm,
            u.tm_force_n[1] * self.pend[1].arm,
        ]
    }

    /// q̈ from M(q) q̈ = Q − h − ∂U/∂q (eq. 24), NaN in a lane whose M(q) does not factor.
    ///
    /// One evaluation of the kinematics (three sin/cos pairs) serves M, h, ∂U/∂q and Q, and
    /// M is solved by blocks (see "Solving for q̈" in this module).
    #[inline(always)]
    pub(crate) fn accelerations(&self, x: &[T; NX], u: &Input<T>) -> [T; NQ] {
        let (q, qd) = x.split_at(NQ);
        let q: &[T; NQ] = q.try_into().expect("NX = 2 NQ");
        let qd: &[T; NQ] = qd.try_into().expect("NX = 2 NQ");
        let f = self.frame(q);
        let qf = self.generalized_force_at(&f, qd, u);
        let h = self.bias_at(&f, qd);
        let g = self.potential_gradient_at(&f, q);
        let mut rhs = [T::zero(); NQ];
        for j in 0..NQ {
            rhs[j] = qf[j] - h[j] - g[j];
        }
        solve_blocks(&self.mass_blocks(&f), &rhs)
    }

    /// ẋ = (q̇, q̈) at `x`.
    #[inline(always)]
    fn derivative(&self, x: &[T; NX], u: &Input<T>) -> [T; NX] {
        let qdd = self.accelerations(x, u);
        let mut dx = [T::zero(); NX];
        dx[..NQ].copy_from_slice(&x[NQ..]);
        dx[NQ..].copy_from_slice(&qdd);
        dx
    }

    /// One classical fourth-order Runge–Kutta step of length `h` with `u` held, stage by
    /// stage: the testbed is nonlinear, so there is no map to fold. Every lane performs the
    /// operations of the `f64` step ([`PhysicalTestbed::rk4_step`]) in the same order.
    ///
    /// Plain loops rather than closures: a closure is compiled without the instruction set
    /// of a lane kernel that inlines this, and its lane operations would be calls.
    #[inline(always)]
    pub(crate) fn rk4_step(&self, x: &mut [T; NX], u: &Input<T>, h: T) {
        let half_h = T::splat(0.5) * h;
        let two = T::splat(2.0);
        let mut tmp = [T::zero(); NX];
        let k1 = self.derivative(x, u);
        for j in 0..NX {
            tmp[j] = half_h.mul_add(k1[j], x[j]);
        }
        let k2 = self.derivative(&tmp, u);
        for j in 0..NX {
            tmp[j] = half_h.mul_add(k2[j], x[j]);
        }
        let k3 = self.derivative(&tmp, u);
        for j in 0..NX {
            tmp[j] = h.mul_add(k3[j], x[j]);
        }
        let k4 = self.derivative(&tmp, u);
        let sixth_h = h / T::splat(6.0);
        for j in 0..NX {
            let sum = two.mul_add(k3[j], two.mul_add(k2[j], k1[j])) + k4[j];
            x[j] = sixth_h.mul_add(sum, x[j]);
        }
    }
}

impl PhysicalTestbed {
    /// M(q), the 5×5 symmetric positive definite mass matrix in (x, y, φ, θ1, θ2).
    pub fn mass_matrix(&self, q: &[f64; NQ]) -> Matrix5<f64> {
        let mb = self.model.mass_blocks(&self.model.frame(q));
        let mut mm = Matrix5::zeros();
        mm[(0, 0)] = mb.a_xx;
        mm[(1, 1)] = mb.a_xx;
        mm[(0, 2)] = mb.a_xphi;
        mm[(1, 2)] = mb.a_yphi;
        mm[(2, 2)] = mb.a_phiphi;
        for i in 0..2 {
            let t = idx::THETA1 + i;
            for a in 0..3 {
                mm[(a, t)] = mb.c[i][a];
            }
            mm[(t, t)] = mb.j[i];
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
        self.model.bias_at(&self.model.frame(q), qd).into()
    }

    /// ∂U/∂q with the full sin θ (eq. 25).
    pub fn potential_gradient(&self, q: &[f64; NQ]) -> Vector5<f64> {
        self.model
            .potential_gradient_at(&self.model.frame(q), q)
            .into()
    }

    /// U(q) = Σ ½ k_i θ_i² + m_i g e_i (cos θ_i − 1) (eq. 22), zero at rest.
    pub fn potential_energy(&self, q: &[f64; NQ]) -> f64 {
        self.model
            .pend
            .iter()
            .enumerate()
            .map(|(i, k)| {
                let th = q[idx::THETA1 + i];
                0.5 * k.k * th * th + k.mge * (trig::sin_cos(th).1 - 1.0)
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
        self.model
            .generalized_force_at(&self.model.frame(q), qd, u)
            .into()
    }

    /// q̈ from M(q) q̈ = Q − h − ∂U/∂q (eq. 24), NaN if M(q) does not factor.
    ///
    /// One evaluation of the kinematics (three sin/cos pairs) serves M, h, ∂U/∂q and Q, and
    /// M is solved by blocks (see "Solving for q̈" in this module). The same code as a lane
    /// of testbeds would run (`Model::accelerations` at `T = f64`).
    pub fn accelerations(&self, x: &[f64; NX], u: &Input<f64>) -> [f64; NQ] {
        scalar_accelerations(&self.model, x, u)
    }

    /// One RK4 step of the scalar model (see [`PhysicalTestbed::rk4_step`]).
    pub(super) fn model_rk4_step(&self, x: &mut [f64; NX], u: &Input<f64>, h: f64) {
        scalar_rk4_step(&self.model, x, u, h)
    }
}

// The scalar model compiled with FMA where the CPU has it, so that a single testbed's
// `mul_add` is an instruction rather than a call into libm (the same correctly rounded
// result).
crate::real::fma_dispatch! {
    fn scalar_accelerations(m: &Model<f64>, x: &[f64; NX], u: &Input<f64>) -> [f64; NQ] {
        m.accelerations(x, u)
    }
}

crate::real::fma_dispatch! {
    fn scalar_rk4_step(m: &Model<f64>, x: &mut [f64; NX], u: &Input<f64>, h: f64) {
        m.rk4_step(x, u, h)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::super::BarShape;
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

    /// xorshift64*: a reproducible stream of uniforms in [lo, hi) without a dependency.
    struct Stream(u64);

    impl Stream {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let bits = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
            lo + (hi - lo) * (bits as f64 / (1u64 << 53) as f64)
        }
    }

    /// A random testbed: pendulums from light to as heavy as half the platform, asymmetric
    /// shafts, inertias and tilt planes.
    fn random_testbed(r: &mut Stream) -> PhysicalTestbed {
        let mut pend = || {
            let jt = r.uniform(1e-4, 0.05);
            PhysicalPendulum {
                mass_kg: r.uniform(0.05, 10.0),
                com_distance_m: r.uniform(0.02, 0.3),
                shape: BarShape::Explicit {
                    transverse_kg_m2: jt,
                    axial_kg_m2: r.uniform(0.0, jt),
                },
                shaft_stiffness_n_m_per_rad: r.uniform(0.0, 10.0),
                monitor_distance_m: r.uniform(0.05, 0.3),
                force_arm_m: r.uniform(0.05, 0.3),
                tilt_angle_rad: r.uniform(-3.2, 3.2),
                shaft_x_m: r.uniform(-0.5, 0.5),
                shaft_y_m: r.uniform(-0.5, 0.5),
            }
        };
        let pendulums = [pend(), pend()];
        PhysicalTestbed::new(
            Platform {
                mass_kg: r.uniform(20.0, 100.0),
                inertia_kg_m2: r.uniform(0.5, 10.0),
                damping: [
                    r.uniform(0.0, 0.1),
                    r.uniform(0.0, 0.1),
                    r.uniform(0.0, 0.1),
                ],
            },
            pendulums,
            9.81,
        )
        .unwrap()
    }

    /// The block solve agrees with nalgebra's Cholesky of the full M(q) to round-off.
    ///
    /// Tolerance: both are Cholesky factorisations of the same SPD matrix in two symmetric
    /// orderings (θ1, θ2 first here, natural order in nalgebra), each backward stable: the
    /// computed x̂ solves (M + ΔM) x̂ = r with ‖ΔM‖₂ ≤ c_n ε ‖M‖₂ (Higham, Accuracy and
    /// Stability of Numerical Algorithms, Thm 10.4; c_n is O(n²) as a bound, O(n) in practice),
    /// so ‖x̂ − x‖₂ ≤ c_n ε κ₂(M) ‖x‖₂ to first order, and the two solutions differ by at most
    /// twice that. With c_n = 2n (a few ulps per entry of M, n = 5) the test allows
    /// 4 n ε κ₂(M) ‖x‖₂ = 20 ε κ₂(M) ‖x‖₂, κ₂ from M's eigenvalues. The same holds for
    /// `accelerations`, whose M and right-hand side are the very values the public
    /// `mass_matrix`, `generalized_force`, `bias` and `potential_gradient` return.
    #[test]
    fn block_solve_agrees_with_cholesky_to_round_off() {
        let mut r = Stream(0x9e37_79b9_7f4a_7c15);
        let n = NQ as f64;
        let mut worst: f64 = 0.0;
        let mut check = |tb: &PhysicalTestbed, r: &mut Stream| {
            let mut x = [0.0; NX];
            for (j, v) in x.iter_mut().enumerate() {
                *v = match j {
                    idx::PHI => r.uniform(-3.2, 3.2),
                    idx::THETA1 | idx::THETA2 => r.uniform(-1.5, 1.5),
                    _ => r.uniform(-2.0, 2.0),
                };
            }
            let u = Input {
                wrench: [
                    r.uniform(-1.0, 1.0),
                    r.uniform(-1.0, 1.0),
                    r.uniform(-1.0, 1.0),
                ],
                tm_force_n: [r.uniform(-1.0, 1.0), r.uniform(-1.0, 1.0)],
            };
            let (q, qd) = crate::testbed::split_ref(&x);
            let mm = tb.mass_matrix(q);
            let eig = mm.symmetric_eigenvalues();
            let kappa = eig.max() / eig.min();
            let chol = mm.cholesky().expect("M(q) is SPD");
            // A random right-hand side, and the one `accelerations` solves.
            let rand_rhs = Vector5::from_fn(|_, _| r.uniform(-10.0, 10.0));
            let eom_rhs =
                tb.generalized_force(q, qd, &u) - tb.bias(q, qd) - tb.potential_gradient(q);
            let mb = tb.model.mass_blocks(&tb.model.frame(q));
            let fast_rand = Vector5::from(solve_blocks(&mb, &rand_rhs.into()));
            let fast_eom = Vector5::from(tb.accelerations(&x, &u));
            for (fast, rhs) in [(fast_rand, rand_rhs), (fast_eom, eom_rhs)] {
                let want = chol.solve(&rhs);
                let err = (fast - want).norm();
                let tol = 4.0 * n * f64::EPSILON * kappa * want.norm();
                assert!(
                    err <= tol,
                    "κ = {kappa:.3e}: block {fast:?} vs Cholesky {want:?}, |Δ| = {err:e} > {tol:e}"
                );
                worst = worst.max(err / (f64::EPSILON * kappa * want.norm()));
            }
        };
        let heavy = heavy_testbed();
        for _ in 0..200 {
            check(&heavy, &mut r);
        }
        for _ in 0..200 {
            let tb = random_testbed(&mut r);
            for _ in 0..5 {
                check(&tb, &mut r);
            }
        }
        eprintln!("block solve vs Cholesky: worst |Δ| / (ε κ₂ |x|) = {worst:.3}");
    }

    /// A pivot that is not positive gives NaN accelerations, as a failed Cholesky did.
    #[test]
    fn a_non_positive_pivot_gives_nan() {
        let tb = heavy_testbed();
        let mut mb = tb.model.mass_blocks(&tb.model.frame(&[0.0; NQ]));
        let rhs = [1.0; NQ];
        assert!(solve_blocks(&mb, &rhs).iter().all(|a| a.is_finite()));
        for bad in [0.0, -1.0, f64::NAN] {
            mb.a_phiphi = bad;
            assert!(
                solve_blocks(&mb, &rhs).iter().all(|a| a.is_nan()),
                "M_φφ = {bad}"
            );
        }
    }

    /// `T::LANES` random testbeds in lock-step: every lane's accelerations equal the scalar
    /// path's bit for bit, including a lane whose state is NaN (which stays in its lane).
    #[inline(always)]
    fn lanes_match_scalar<T: Real>(frame: ForceFrame, seed: u64) {
        let mut r = Stream(seed);
        let tbs: Vec<PhysicalTestbed> = (0..T::LANES)
            .map(|_| random_testbed(&mut r).with_force_frame(frame))
            .collect();
        let refs: Vec<&PhysicalTestbed> = tbs.iter().collect();
        let model = Model::<T>::gather(&refs).expect("one force frame");
        for round in 0..50 {
            let xs: Vec<[f64; NX]> = (0..T::LANES)
                .map(|lane| {
                    let mut x = [0.0; NX];
                    for v in x.iter_mut() {
                        *v = r.uniform(-3.0, 3.0);
                    }
                    if round == 7 && lane == T::LANES - 1 {
                        x[idx::THETA1] = f64::NAN;
                    }
                    x
                })
                .collect();
            let us: Vec<[f64; 5]> = (0..T::LANES)
                .map(|_| core::array::from_fn(|_| r.uniform(-1.0, 1.0)))
                .collect();
            let x: [T; NX] = core::array::from_fn(|j| T::from_fn(|l| xs[l][j]));
            let u = Input {
                wrench: core::array::from_fn(|j| T::from_fn(|l| us[l][j])),
                tm_force_n: core::array::from_fn(|j| T::from_fn(|l| us[l][3 + j])),
            };
            let got = model.accelerations(&x, &u);
            for lane in 0..T::LANES {
                let ul = &us[lane];
                let want = tbs[lane].accelerations(
                    &xs[lane],
                    &Input {
                        wrench: [ul[0], ul[1], ul[2]],
                        tm_force_n: [ul[3], ul[4]],
                    },
                );
                for j in 0..NQ {
                    let g = got[j].lane(lane);
                    assert!(
                        g.to_bits() == want[j].to_bits() || (g.is_nan() && want[j].is_nan()),
                        "{} lanes, lane {lane}, q̈[{j}]: {g:e} vs scalar {:e}",
                        T::LANES,
                        want[j]
                    );
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn lanes_match_scalar_avx2(frame: ForceFrame) {
        lanes_match_scalar::<crate::real::simd::F64x4>(frame, 11);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn lanes_match_scalar_avx512(frame: ForceFrame) {
        lanes_match_scalar::<crate::real::simd::F64x8>(frame, 13);
    }

    #[test]
    fn a_lane_of_testbeds_matches_the_scalar_path_bit_for_bit() {
        for frame in [ForceFrame::Inertial, ForceFrame::Body] {
            lanes_match_scalar::<f64>(frame, 7);
            #[cfg(target_arch = "x86_64")]
            if is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 was detected just above.
                unsafe { lanes_match_scalar_avx2(frame) };
            }
            #[cfg(target_arch = "x86_64")]
            if is_x86_feature_detected!("avx512f") {
                // SAFETY: AVX-512F was detected just above.
                unsafe { lanes_match_scalar_avx512(frame) };
            }
        }
        let a = heavy_testbed();
        let b = heavy_testbed().with_force_frame(ForceFrame::Body);
        assert!(Model::<f64>::gather(&[&a]).is_some());
        #[cfg(target_arch = "x86_64")]
        if is_x86_feature_detected!("avx2") {
            let mixed = [&a, &b, &a, &a];
            // SAFETY: AVX2 was detected just above; gather only builds F64x4 values.
            let some = unsafe { gather_avx2(&mixed) };
            assert!(
                !some,
                "testbeds with different force frames cannot share a lane"
            );
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn gather_avx2(tbs: &[&PhysicalTestbed]) -> bool {
        Model::<crate::real::simd::F64x4>::gather(tbs).is_some()
    }
}

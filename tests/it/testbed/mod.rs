//! The physical testbed against the laws it must obey (energy, momentum, power) and against
//! the ideal model it reduces to (eqs. (14)/(16) as m_i/M → 0), plus the pendulum design of
//! eqs. (49)/(50) for the Table 3 testbed.

use dfsim::plant::{Input, NQ, NX, Plant, STANDARD_GRAVITY_M_PER_S2 as G};
use dfsim::scaling::Factors;
use dfsim::testbed::{
    AccelerationForm, BarShape, DesignReport, DesignTarget, ForceFrame, Monitor, PendulumDesign,
    PendulumGeometry, PhysicalPendulum, PhysicalTestbed, Platform, idx,
};
use nalgebra::Matrix5;

/// Table 3 and 4: M = 100 kg, I_z = 8 kg·m², m̃ = 0.29 kg = λ_M m', λ_M = 0.2, K' = −1.5e-4 s⁻².
const PLATFORM: Platform = Platform {
    mass_kg: 100.0,
    inertia_kg_m2: 8.0,
    damping: [0.0; 3],
};
const TARGET: DesignTarget = DesignTarget {
    prototype_stiffness_per_s2: -1.5e-4,
    prototype_mass_kg: 1.45,
};

fn group(lambda_t: f64) -> Factors {
    Factors::new(0.2, 0.25, 0.25, lambda_t).unwrap()
}

/// A uniform bar of mass `m` hinged at its end: e = 0.1 m, ℓ = 2e.
fn bar(mass_kg: f64) -> PendulumGeometry {
    PendulumGeometry {
        mass_kg,
        com_distance_m: 0.1,
        shape: BarShape::UniformBar { length_m: 0.2 },
    }
}

/// The Table 3 testbed with two designed pendulums of mass `m`, placed as the paper campaign
/// places the test masses, scaled by λ_x = 0.25: shafts at (0.2, ±0.05) m, axes at ±30°.
fn table3_testbed(mass_kg: f64, lambda_t: f64) -> PhysicalTestbed {
    let d = PendulumDesign::solve(&bar(mass_kg), &TARGET, &group(lambda_t), G).unwrap();
    let a = 30f64.to_radians();
    PhysicalTestbed::new(
        PLATFORM,
        [d.pendulum(a, 0.2, 0.05), d.pendulum(-a, 0.2, -0.05)],
        G,
    )
    .unwrap()
}

/// Heavy, stiff, asymmetric pendulums (m/M = 0.1, k ≫ m g e) with large motions, so that
/// every nonlinear and coupling term is exercised while the run stays bounded.
fn lively_testbed() -> PhysicalTestbed {
    let pend = |x: f64, y: f64, ang: f64, k: f64| PhysicalPendulum {
        mass_kg: 2.0,
        com_distance_m: 0.12,
        shape: BarShape::Explicit {
            transverse_kg_m2: 0.01,
            axial_kg_m2: 0.001,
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
        [pend(0.3, 0.2, 0.4, 4.0), pend(-0.25, 0.1, 2.0, 3.5)],
        G,
    )
    .unwrap()
}

fn lively_start() -> [f64; NX] {
    [0.0, 0.0, 0.2, 0.4, -0.3, 0.05, -0.02, 0.6, -0.5, 0.8]
}

/// Largest relative energy error over a 20 s run with step h.
fn energy_drift(h: f64) -> f64 {
    let tb = lively_testbed();
    let mut x = lively_start();
    let e0 = tb.energy(&x);
    let steps = (20.0 / h).round() as usize;
    let mut worst = 0.0_f64;
    for _ in 0..steps {
        tb.rk4_step(&mut x, &Input::zero(), h);
        worst = worst.max((tb.energy(&x) - e0).abs() / e0.abs());
    }
    worst
}

/// (a) No forces, no damping: T + U is constant. RK4's energy error is its truncation error:
/// O(h⁴) in general, and for oscillatory motion smaller still, since RK4's amplification
/// factor per step is 1 − (ω h)⁶/144, so the energy drifts by ~T ω⁶ h⁵/72 over a time T.
/// Here ω ≈ 6.5 rad/s (the pendulum mode, K ≈ 42 s⁻²), T = 20 s and h = 1 ms give ~2e-11,
/// well under 1e-9; halving the step divides the drift by 2⁴ to 2⁵, which shows it is
/// truncation and not a modelling error (a wrong term in h or M would not shrink with h).
#[test]
fn energy_is_conserved_without_forces_or_damping() {
    let (fine, coarse) = (energy_drift(1e-3), energy_drift(2e-3));
    eprintln!(
        "energy drift over 20 s: h = 1 ms {fine:.2e}, h = 2 ms {coarse:.2e}, ratio {:.1}",
        coarse / fine
    );
    assert!(fine <= 1e-9, "relative energy drift {fine:e}");
    assert!(
        coarse / fine > 12.0,
        "drift should be O(h^4) or better: ratio {}",
        coarse / fine
    );
}

/// With forces and damping, the energy rate is the power of the non-conservative forces:
/// dE/dt = Q·q̇ (eq. 24 contracted with q̇). Checked in both force frames.
#[test]
fn energy_rate_is_the_input_power() {
    for frame in [ForceFrame::Inertial, ForceFrame::Body] {
        let mut p = *lively_testbed().platform();
        p.damping = [0.3, 0.5, 0.05];
        let tb = PhysicalTestbed::new(p, *lively_testbed().pendulums(), G)
            .unwrap()
            .with_force_frame(frame);
        let u = Input {
            wrench: [0.4, -0.7, 0.05],
            tm_force_n: [0.3, -0.2],
        };
        let x = lively_start();
        let mut dx = [0.0; NX];
        tb.derivative(&x, &u, &mut dx);
        let eps = 1e-6;
        let along = |s: f64| {
            let mut y = x;
            for k in 0..NX {
                y[k] += s * eps * dx[k];
            }
            tb.energy(&y)
        };
        let rate = (along(1.0) - along(-1.0)) / (2.0 * eps);
        let (q, qd): ([f64; NQ], [f64; NQ]) =
            (x[..NQ].try_into().unwrap(), x[NQ..].try_into().unwrap());
        let power = tb
            .generalized_force(&q, &qd, &u)
            .dot(&nalgebra::Vector5::from(qd));
        assert!(
            (rate - power).abs() <= 1e-7 * power.abs(),
            "{frame:?}: dE/dt {rate} vs Q·q̇ {power}"
        );
    }
}

/// (d) No external force, no damping: linear momentum stays put. Here the pendulum
/// actuators push too; they react on the platform, so they are internal. P is a nonlinear
/// function of the state, so RK4 keeps it to its truncation error (not to round-off); the
/// rate dP/dt itself is zero to round-off (unit test in the module).
#[test]
fn linear_momentum_is_conserved_without_external_force() {
    let tb = lively_testbed();
    let mut x = lively_start();
    let u = Input {
        wrench: [0.0; 3],
        tm_force_n: [0.4, -0.6],
    };
    let p0 = tb.momentum(&x);
    // Scale: total mass times the largest centre-of-mass speed, ~ m_tot · 0.1 m/s.
    let scale = 24.0 * 0.1;
    let mut worst = 0.0_f64;
    for _ in 0..20_000 {
        tb.rk4_step(&mut x, &u, 1e-3);
        let p = tb.momentum(&x);
        worst = worst.max((p[0] - p0[0]).abs().max((p[1] - p0[1]).abs()) / scale);
    }
    eprintln!("momentum drift over 20 s, relative to m_tot·0.1 m/s: {worst:.2e}");
    assert!(worst <= 1e-10, "momentum drift {worst:e}");
}

/// Row-wise relative difference: max_j |a_ij − b_ij| / max_j |b_ij|, worst row.
fn row_error(a: &Matrix5<f64>, b: &Matrix5<f64>) -> f64 {
    (0..5)
        .filter_map(|i| {
            let scale = (0..5).map(|j| b[(i, j)].abs()).fold(0.0, f64::max);
            (scale > 0.0).then(|| {
                (0..5)
                    .map(|j| (a[(i, j)] - b[(i, j)]).abs())
                    .fold(0.0, f64::max)
                    / scale
            })
        })
        .fold(0.0, f64::max)
}

/// Linearised testbed vs ideal plant in acceleration form: (input error, stiffness error).
fn linear_errors(tb: &PhysicalTestbed) -> (f64, f64) {
    let lin = tb.linearize_at_rest().acceleration_form().unwrap();
    let ideal = AccelerationForm::of_ideal_plant(&tb.ideal_plant());
    let kscale = ideal.stiffness.abs().max();
    let kerr = (lin.stiffness - ideal.stiffness).abs().max() / kscale;
    (row_error(&lin.input, &ideal.input), kerr)
}

/// (b) Linearised at rest with M ≫ m the matrices are those of eqs. (14) and (16), with
/// eq. (15)'s K_i, m̃_i and condition (50) met. The difference is proportional to m/M: 0.78·m/M
/// for the stiffness and 224·m/M row-wise for the input matrix. The large coefficient is
/// M/m̃ · m e L/J: the pendulum actuator's reaction on the platform, which eq. (14) leaves
/// out, is (m_i/m̃_i)·f_i/M, i.e. ~(m/M)(M/m̃) relative to the platform's own 1/M row. At
/// m/M = 1e-12 every entry agrees to better than 1e-9, for both groups.
#[test]
fn linearization_at_rest_is_eqs_14_and_16_as_m_over_m_vanishes() {
    for lt in [1.0, 0.1] {
        let (gi_6, gk_6) = linear_errors(&table3_testbed(1e-6 * PLATFORM.mass_kg, lt));
        let (gi, gk) = linear_errors(&table3_testbed(1e-12 * PLATFORM.mass_kg, lt));
        eprintln!(
            "λ_t = {lt}: m/M = 1e-6: input {gi_6:.2e} stiffness {gk_6:.2e}; \
             m/M = 1e-12: input {gi:.2e} stiffness {gk:.2e}"
        );
        assert!(gi <= 1e-9 && gk <= 1e-9, "λ_t = {lt}: {gi:e} {gk:e}");
        assert!(gi_6 > 1e-8, "the m/M = 1e-6 error should show the coupling");
    }
}

/// The step (29) → (32) → (16) needs small angles and condition (50), not M ≫ m: the pendulum
/// rows of the linearisation, divided by their diagonal, are eq. (16) for a heavy pendulum.
#[test]
fn pendulum_rows_are_eq_16_whatever_the_mass_ratio() {
    let tb = table3_testbed(0.5, 1.0);
    let lin = tb.linearize_at_rest();
    for (i, p) in tb.pendulums().iter().enumerate() {
        let r = idx::THETA1 + i;
        let diag = lin.mass[(r, r)];
        let (k, mt) = p.equivalent(G);
        let a = p.tilt_angle_rad;
        let coupling = [
            a.cos(),
            a.sin(),
            p.shaft_x_m * a.sin() - p.shaft_y_m * a.cos(),
        ];
        for (c, want) in coupling.iter().enumerate() {
            let got = lin.mass[(r, c)] / diag;
            assert!(
                (got - want).abs() <= 1e-14,
                "row {r} col {c}: {got} vs {want}"
            );
        }
        assert!((lin.stiffness[(r, r)] / diag - k).abs() <= 1e-12 * k.abs());
        assert!((lin.input[(r, r)] / diag - 1.0 / mt).abs() <= 1e-12 / mt);
    }
}

/// The simplifications are limits: as the state shrinks by ε, the exact accelerations
/// approach the linearised ones with a relative error O(ε) (the velocity products and
/// sin θ − θ are of higher order).
#[test]
fn exact_dynamics_approach_the_linearization_for_small_motion() {
    let tb = lively_testbed();
    let lin = tb.linearize_at_rest();
    let acc = lin.acceleration_form().unwrap();
    let err = |eps: f64| {
        let x: [f64; NX] = lively_start().map(|v| v * eps);
        let mut dx = [0.0; NX];
        tb.derivative(&x, &Input::zero(), &mut dx);
        // Linear model in z = (…, L θ): convert θ to x_i and back.
        let mut z = [0.0; NQ];
        let mut zd = [0.0; NQ];
        for k in 0..NQ {
            let l = if k >= 3 {
                tb.pendulums()[k - 3].monitor_distance_m
            } else {
                1.0
            };
            z[k] = x[k] * l;
            zd[k] = x[NQ + k] * l;
        }
        let zdd = -(acc.stiffness * nalgebra::Vector5::from(z))
            - acc.damping * nalgebra::Vector5::from(zd);
        let mut worst = 0.0_f64;
        let mut scale = 0.0_f64;
        for k in 0..NQ {
            let l = if k >= 3 {
                tb.pendulums()[k - 3].monitor_distance_m
            } else {
                1.0
            };
            worst = worst.max((dx[NQ + k] * l - zdd[k]).abs());
            scale = scale.max(zdd[k].abs());
        }
        worst / scale
    };
    let (a, b) = (err(1e-2), err(1e-3));
    eprintln!("nonlinear vs linear: ε = 1e-2 {a:.2e}, ε = 1e-3 {b:.2e}");
    assert!(b < 1e-2 && a / b > 8.0, "{a:e} {b:e}");
}

/// Response of the physical testbed and of the ideal plant to the same small pulse:
/// max |x_i phys − x_i ideal| / max |x_i ideal| over x1, x2, and the same for x, y, φ.
fn pulse_error(mass_ratio: f64, lambda_t: f64) -> f64 {
    let tb = table3_testbed(mass_ratio * PLATFORM.mass_kg, lambda_t);
    let ideal: Plant<f64> = tb.ideal_plant();
    // Table 7's pulse shape, scaled down 1e4 so that θ ~ 1e-8 rad and the nonlinear
    // terms (relative θ² ~ 1e-16) cannot mask the m/M effect.
    let f = group(lambda_t);
    let pulse = Input {
        wrench: [
            100e-6 * f.force() * 1e-4,
            100e-6 * f.force() * 1e-4,
            100e-6 * f.torque() * 1e-4,
        ],
        tm_force_n: [0.0; 2],
    };
    let h = 0.01 * lambda_t;
    let (pulse_steps, steps) = (1000, 5000);
    let (mut xp, mut xi) = ([0.0; NX], [0.0; NX]);
    let mut diff = [0.0_f64; 5];
    let mut peak = [0.0_f64; 5];
    for k in 0..steps {
        let u = if k < pulse_steps {
            pulse
        } else {
            Input::zero()
        };
        tb.rk4_step(&mut xp, &u, h);
        ideal.rk4_step(&mut xi, &u, h);
        let m = tb.measured(&xp);
        let phys = [xp[idx::X], xp[idx::Y], m[2], m[0], m[1]];
        for c in 0..5 {
            diff[c] = diff[c].max((phys[c] - xi[c]).abs());
            peak[c] = peak[c].max(xi[c].abs());
        }
    }
    (0..5).map(|c| diff[c] / peak[c]).fold(0.0, f64::max)
}

/// (c) With the solver's design, the physical testbed's response converges to the ideal
/// plant's in proportion to m/M: a tenfold lighter pendulum gives a tenfold smaller error.
#[test]
fn physical_response_converges_to_the_ideal_plant_as_m_over_m_vanishes() {
    for lt in [1.0, 0.1] {
        let (a, b) = (pulse_error(1e-6, lt), pulse_error(1e-7, lt));
        eprintln!(
            "λ_t = {lt}: m/M = 1e-6 error {a:.3e}, 1e-7 error {b:.3e}, ratio {:.3}",
            a / b
        );
        assert!(a < 1e-4, "{a:e}");
        assert!((a / b - 10.0).abs() < 0.5, "ratio {}", a / b);
    }
    // The realistic pendulum (0.5 kg on 100 kg, m/M = 5e-3) is where the error stops being
    // negligible: the open-loop pulse response departs from the ideal plant by a few percent.
    let real = pulse_error(5e-3, 1.0);
    eprintln!("m/M = 5e-3 (0.5 kg pendulums): error {real:.3e}");
    assert!(real > 1e-2 && real < 5e-2, "{real:e}");
}

/// The design solver on the Table 3 testbed, Groups 1 and 2, for a 0.5 kg, e = 0.1 m uniform
/// bar hinged at its end: eqs. (30), (49) and (50) hold, and the stiffness margin is
/// J K'/(λ_t² m g e) = −2.04 ppm (Group 1) and −204 ppm (Group 2).
#[test]
fn design_solver_meets_eqs_49_and_50_for_table_3() {
    for (lt, ppm) in [(1.0, -2.039), (0.1, -203.9)] {
        let f = group(lt);
        let d = PendulumDesign::solve(&bar(0.5), &TARGET, &f, G).unwrap();
        let j = 0.5 * 0.2 * 0.2 / 12.0 + 0.5 * 0.01;
        assert!((d.shaft_inertia_kg_m2 - j).abs() <= 1e-16);
        assert!((d.monitor_distance_m - j / 0.05).abs() <= 1e-15);
        // d = m e / m̃ with m̃ = λ_M m' = 0.29 kg.
        assert!((d.force_arm_m - 0.05 / 0.29).abs() <= 1e-15);
        let p = d.pendulum(0.5, 0.2, 0.05);
        let r = DesignReport::of(&p, &TARGET, &f, G);
        eprintln!(
            "λ_t = {lt}: J = {:.6e} L = {:.6} m d = {:.6} m k = {:.9} N·m/rad \
             (m g e = {:.9}), margin {:.4} ppm, residuals (49) {:.1e} {:.1e}, (50) − 1 = {:.1e}",
            d.shaft_inertia_kg_m2,
            d.monitor_distance_m,
            d.force_arm_m,
            d.shaft_stiffness_n_m_per_rad,
            d.gravity_stiffness_n_m_per_rad,
            d.stiffness_margin_ppm,
            r.residual_49_stiffness,
            r.residual_49_mass,
            r.condition_50 - 1.0
        );
        assert!((d.stiffness_margin_ppm - ppm).abs() < 1e-3 * ppm.abs());
        assert!((r.equivalent_mass_kg - 0.29).abs() <= 1e-15);
        assert!((r.condition_50 - 1.0).abs() <= 4.0 * f64::EPSILON);
        assert!(r.residual_49_mass.abs() <= 4.0 * f64::EPSILON);
        // k − m g e cancels log10(1e6/|ppm|) digits; the residual is that rounding.
        let bound = 4.0 * f64::EPSILON * 1e6 / ppm.abs();
        assert!(r.residual_49_stiffness.abs() <= bound, "{r:?}");
        // The ideal plant built from the design is the Table 3/4 model.
        let tm = table3_testbed(0.5, lt).ideal_plant().test_masses[0];
        assert!((tm.stiffness_per_s2 + 1.5e-4 / (lt * lt)).abs() <= bound * 1.5e-4 / (lt * lt));
        assert!((tm.mass_kg - 0.29).abs() <= 1e-15);
    }
}

/// Arc, horizontal and chord readings agree to O(θ³) and the default is the arc L θ.
#[test]
fn monitor_conventions_agree_to_third_order() {
    let tb = table3_testbed(0.5, 1.0);
    let mut x = [0.0; NX];
    x[idx::THETA1] = 1e-3;
    x[idx::THETA2] = -2e-3;
    x[idx::PHI] = 0.01;
    let arc = tb.measured(&x);
    let l = tb.pendulums()[0].monitor_distance_m;
    assert_eq!(arc[0], l * 1e-3);
    assert_eq!(arc[2], 0.01);
    for m in [Monitor::Horizontal, Monitor::Chord] {
        let other = tb.clone().with_monitor(m).measured(&x);
        for i in 0..2 {
            let th = x[idx::THETA1 + i];
            assert!(
                (other[i] - arc[i]).abs() <= l * th.abs().powi(3) / 4.0,
                "{m:?}"
            );
        }
    }
}

/// Unusable parameters surface at construction with the offending quantity named.
#[test]
fn construction_rejects_unphysical_parameters() {
    let good = *table3_testbed(0.5, 1.0).pendulums();
    let mut p = PLATFORM;
    p.mass_kg = 0.0;
    let e = PhysicalTestbed::new(p, good, G).unwrap_err();
    assert!(e.to_string().contains("platform mass M"), "{e}");
    let mut p = PLATFORM;
    p.damping[2] = -1.0;
    assert!(PhysicalTestbed::new(p, good, G).is_err());
    let mut bad = good;
    bad[1].monitor_distance_m = f64::NAN;
    let e = PhysicalTestbed::new(PLATFORM, bad, G).unwrap_err();
    assert!(e.to_string().contains("L_i"), "{e}");
    let mut bad = good;
    bad[0].shape = BarShape::ShaftInertia {
        shaft_kg_m2: 1e-4,
        axial_kg_m2: 0.0,
    };
    let e = PhysicalTestbed::new(PLATFORM, bad, G).unwrap_err();
    assert!(e.to_string().contains("J_mi"), "{e}");
}

mod campaigns;

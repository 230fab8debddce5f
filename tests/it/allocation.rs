//! Thrust allocation against the paper (eq. (A7), Table 6), an independent brute force, and
//! the invariants A·T = u, T ≥ 0 that the similarity tests rely on.

use dfsim::allocation::reference::{self, A7_A_MINUS, A7_A_PLUS, A7_ROWS};
use dfsim::allocation::{
    AllocationError, AllocationKernel, Allocator, Axis, Demand, EfficiencyMatrix, ScaledAllocators,
    Sign, Thruster, ThrusterLayout,
};
use std::sync::{Arc, LazyLock};

use nalgebra::{DMatrix, DVector, Vector3};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn a7_allocator() -> Allocator {
    Allocator::new(&reference::a7(), None).unwrap()
}

fn table6_matrix() -> EfficiencyMatrix {
    EfficiencyMatrix::from_layout(&reference::table6_layout().unwrap()).unwrap()
}

/// Seeded random layouts of 6–8 thrusters that can produce every demand.
fn random_layouts(count: usize) -> Vec<EfficiencyMatrix> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_a110c);
    let mut out = Vec::new();
    while out.len() < count {
        let n = rng.random_range(6..=8);
        let thrusters = (0..n)
            .map(|_| {
                let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                Thruster {
                    position_m: [rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)],
                    direction: [angle.cos(), angle.sin()],
                }
            })
            .collect();
        let layout = ThrusterLayout::new(thrusters).unwrap();
        let Ok(matrix) = EfficiencyMatrix::from_layout(&layout) else {
            continue;
        };
        if Allocator::new(&matrix, None).is_ok() {
            out.push(matrix);
        }
    }
    out
}

fn zero_pattern(m: &DMatrix<f64>) -> Vec<Vec<bool>> {
    m.row_iter()
        .map(|r| r.iter().map(|&v| v == 0.0).collect())
        .collect()
}

fn printed_pattern(rows: &[[f64; 3]; 8]) -> Vec<Vec<bool>> {
    rows.iter()
        .map(|r| r.iter().map(|&v| v == 0.0).collect())
        .collect()
}

/// Asserts A·A⁺ = E, A·A⁻ = −E to `tol` and all entries non-negative.
fn assert_inverse_pair(alloc: &Allocator, tol: f64) {
    let e = DMatrix::<f64>::identity(3, 3);
    let plus = (alloc.a() * alloc.a_plus() - &e).amax();
    let minus = (alloc.a() * alloc.a_minus() + &e).amax();
    assert!(plus <= tol, "|A·A⁺ − E| = {plus:e}");
    assert!(minus <= tol, "|A·A⁻ + E| = {minus:e}");
    assert!(alloc.a_plus().iter().all(|&v| v >= 0.0));
    assert!(alloc.a_minus().iter().all(|&v| v >= 0.0));
}

fn column(alloc: &Allocator, d: Demand) -> DVector<f64> {
    let m = match d.sign {
        Sign::Plus => alloc.a_plus(),
        Sign::Minus => alloc.a_minus(),
    };
    m.column(d.axis.index()).into_owned()
}

fn rhs(d: Demand) -> Vector3<f64> {
    let mut b = Vector3::zeros();
    b[d.axis.index()] = if d.sign == Sign::Plus { 1.0 } else { -1.0 };
    b
}

/// The optimum of (59) by enumeration: the least-norm solution on each support (SVD
/// pseudo-inverse), kept when feasible, the smallest norm wins. Independent of the
/// allocator's Cholesky polish and of its KKT check.
fn brute_force(a: &DMatrix<f64>, b: &Vector3<f64>) -> DVector<f64> {
    let n = a.ncols();
    let mut best: Option<DVector<f64>> = None;
    for mask in 1u32..(1 << n) {
        let support: Vec<usize> = (0..n).filter(|j| mask & (1 << j) != 0).collect();
        let a_s = DMatrix::from_fn(3, support.len(), |i, k| a[(i, support[k])]);
        let Ok(pinv) = a_s.clone().pseudo_inverse(1e-12) else {
            continue;
        };
        let x_s = pinv * b;
        if (&a_s * &x_s - b).amax() > 1e-10 || x_s.iter().any(|&v| v < -1e-12) {
            continue;
        }
        let mut x = DVector::zeros(n);
        for (k, &j) in support.iter().enumerate() {
            x[j] = x_s[k];
        }
        if best.as_ref().is_none_or(|bx| x.norm() < bx.norm()) {
            best = Some(x);
        }
    }
    best.expect("a feasible demand has a feasible support")
}

/// KKT of (59) from the reported multipliers: a = Aᵀν + μ with μ_S = 0 on the support and
/// μ_j = −(Aᵀν)_j ≥ 0 off it; A·a = b and a ≥ 0 are checked by `assert_inverse_pair`.
fn assert_kkt(alloc: &Allocator) {
    for report in alloc.columns() {
        assert!(report.polished, "{} was not polished", report.demand);
        let x = column(alloc, report.demand);
        let nu = Vector3::from(report.multipliers);
        let mu = &x - alloc.a().transpose() * nu;
        for j in 0..alloc.thruster_count() {
            if report.support.contains(&j) {
                assert!(x[j] > 0.0);
                assert!(
                    mu[j].abs() <= 1e-13,
                    "{}: μ_{j} = {:e} on S",
                    report.demand,
                    mu[j]
                );
            } else {
                assert_eq!(x[j], 0.0);
                assert!(
                    mu[j] >= -1e-13,
                    "{}: μ_{j} = {:e} < 0",
                    report.demand,
                    mu[j]
                );
            }
        }
    }
}

fn assert_matches_brute_force(alloc: &Allocator) {
    for d in Demand::ALL {
        let reference = brute_force(alloc.a(), &rhs(d));
        let got = column(alloc, d);
        let err = (&got - &reference).amax();
        assert!(err <= 1e-12, "{d}: |a − brute force| = {err:e}");
    }
}

#[test]
fn a7_zero_patterns_match_the_printed_ones() {
    let alloc = a7_allocator();
    assert_eq!(zero_pattern(alloc.a_plus()), printed_pattern(&A7_A_PLUS));
    assert_eq!(zero_pattern(alloc.a_minus()), printed_pattern(&A7_A_MINUS));
}

#[test]
fn a7_allocation_inverts_a_to_round_off() {
    let alloc = a7_allocator();
    // The issue asks for 1e-9; the polish gives round-off.
    assert_inverse_pair(&alloc, 1e-12);
    let e = DMatrix::<f64>::identity(3, 3);
    eprintln!(
        "A7: |A·A⁺ − E| = {:e}, |A·A⁻ + E| = {:e}",
        (alloc.a() * alloc.a_plus() - &e).amax(),
        (alloc.a() * alloc.a_minus() + &e).amax()
    );
    let stats = alloc.stats();
    assert_eq!(stats.solves, 6);
    assert_eq!(stats.polish_fallbacks, 0);
    assert_eq!(stats.almost_solved, 0);
    eprintln!("A7 QP statistics: {stats:?}");
    for c in alloc.columns() {
        eprintln!(
            "  {}: {} iterations, support {:?}",
            c.demand, c.iterations, c.support
        );
    }
}

#[test]
fn a7_entries_match_the_closed_forms() {
    // Every row of (A7) has entries ±c, and for each demand ±E_i exactly four thrusters have
    // the demanded sign on row i while their entries on the other two rows cancel in pairs.
    // So a = 1/(4c) on those four is feasible, and it is optimal: with ν = ±E_i/(4c²),
    // Aᵀν is 1/(4c) on the four (μ = 0) and −1/(4c) on the other four (μ = 1/(4c) > 0), which
    // is the KKT system of the strictly convex (59). Hence each of the four carries 1/(4c):
    //   force columns:  c = 0.7071 → 1/(4·0.7071) = 0.353557…  (printed 0.3535, truncated)
    //   torque column:  c = 0.2510 → 1/(4·0.2510) = 0.996016…  (printed 0.9959)
    // The printed 0.9959 is neither the rounding (0.9960) nor the truncation of 0.996016;
    // it would follow from a torque arm of 0.25103 m printed as 0.2510, so it is a
    // rounding misprint, 1.2e-4 off.
    let (c_force, c_torque) = (A7_ROWS[0][3], A7_ROWS[2][0]); // 0.7071, 0.2510
    let force = 1.0 / (4.0 * c_force);
    let torque = 1.0 / (4.0 * c_torque);
    assert!((torque - 0.9959).abs() > 1e-4);
    let alloc = a7_allocator();
    for m in [alloc.a_plus(), alloc.a_minus()] {
        for j in 0..8 {
            for i in 0..3 {
                let v = m[(j, i)];
                if v != 0.0 {
                    let expected = if i == 2 { torque } else { force };
                    assert!((v - expected).abs() <= 4e-16, "entry ({j}, {i}) = {v}");
                }
            }
        }
    }
}

#[test]
fn a7_columns_satisfy_kkt_and_match_brute_force() {
    let alloc = a7_allocator();
    assert_kkt(&alloc);
    assert_matches_brute_force(&alloc);
}

#[test]
fn random_layouts_satisfy_kkt_and_match_brute_force() {
    for matrix in random_layouts(3) {
        let alloc = Allocator::new(&matrix, None).unwrap();
        assert_inverse_pair(&alloc, 1e-12);
        assert_kkt(&alloc);
        assert_matches_brute_force(&alloc);
    }
}

#[test]
fn table6_reproduces_a7_up_to_its_torque_arm() {
    // Reading τ as the exhaust direction (force = −τ) gives A7's force rows and every sign of
    // its torque row; its torque arm is 0.4 m · 1/√2 = 0.28284 m, not A7's 0.2510 m.
    let a = table6_matrix();
    let a = a.as_matrix();
    let arm = 0.4 / 2f64.sqrt();
    for j in 0..8 {
        for i in 0..2 {
            assert!((a[(i, j)] - A7_ROWS[i][j]).abs() < 1e-4);
        }
        assert_eq!(a[(2, j)].signum(), A7_ROWS[2][j].signum());
        assert!((a[(2, j)].abs() - arm).abs() < 1e-15);
        assert!((a[(2, j)].abs() - A7_ROWS[2][j].abs()).abs() > 0.03);
    }
    // Same sign structure, hence the same supports as printed in (A7), with 1/(4c) shares.
    let alloc = Allocator::new(&table6_matrix(), None).unwrap();
    assert_eq!(zero_pattern(alloc.a_plus()), printed_pattern(&A7_A_PLUS));
    assert_eq!(zero_pattern(alloc.a_minus()), printed_pattern(&A7_A_MINUS));
    assert_inverse_pair(&alloc, 1e-12);
    let force = 2f64.sqrt() / 4.0;
    let torque = 1.0 / (4.0 * arm);
    for m in [alloc.a_plus(), alloc.a_minus()] {
        for (i, expected) in [force, force, torque].into_iter().enumerate() {
            for v in m.column(i).iter().filter(|&&v| v != 0.0) {
                assert!((v - expected).abs() <= 1e-15);
            }
        }
    }
}

#[test]
fn lever_arm_scale_scales_only_the_torque_columns() {
    // (D·A)⁺ = A⁺·D⁻¹ for D = diag(1, 1, s), by uniqueness of the strictly convex (59).
    let original = a7_allocator();
    for s in [0.25, 4.0, 0.1, 3.7] {
        let scaled = Allocator::new(&reference::a7().with_lever_arm_scale(s), None).unwrap();
        for (o, sc) in [
            (original.a_plus(), scaled.a_plus()),
            (original.a_minus(), scaled.a_minus()),
        ] {
            for j in 0..8 {
                assert!((sc[(j, 0)] - o[(j, 0)]).abs() <= 1e-15);
                assert!((sc[(j, 1)] - o[(j, 1)]).abs() <= 1e-15);
                assert!((sc[(j, 2)] - o[(j, 2)] / s).abs() <= 1e-15 * o[(j, 2)] / s);
            }
        }
    }
}

#[test]
fn prototype_and_model_thrusts_agree_to_round_off() {
    // λ_x = 0.25, λ_F = 0.05 (Table 3, Table 4 group 1): T_model = λ_F·T_prototype.
    let (lambda_x, lambda_f) = (0.25, 0.05);
    let model = table6_matrix();
    let prototype = model.with_lever_arm_scale(1.0 / lambda_x);
    let km = AllocationKernel::<f64>::new(&Allocator::new(&model, None).unwrap());
    let kp = AllocationKernel::<f64>::new(&Allocator::new(&prototype, None).unwrap());
    let u_p = [1e-4, -3e-5, 2e-5];
    let u_m = [
        lambda_f * u_p[0],
        lambda_f * u_p[1],
        lambda_f * lambda_x * u_p[2],
    ];
    let (mut tp, mut tm) = ([0.0; 8], [0.0; 8]);
    kp.allocate(u_p, &mut tp);
    km.allocate(u_m, &mut tm);
    for j in 0..8 {
        assert!((tm[j] - lambda_f * tp[j]).abs() <= 1e-15 * lambda_f * 1e-4);
    }
}

fn wrench(scale: f64) -> impl Strategy<Value = [f64; 3]> {
    [-scale..scale, -scale..scale, -scale..scale]
}

/// A7, Table 6 and one random layout, built once for all property cases.
static KERNELS: LazyLock<Vec<(DMatrix<f64>, AllocationKernel<f64>)>> = LazyLock::new(|| {
    let mut matrices = vec![reference::a7(), table6_matrix()];
    matrices.extend(random_layouts(1));
    matrices
        .iter()
        .map(|m| {
            let alloc = Allocator::new(m, None).unwrap();
            (m.as_matrix().clone(), AllocationKernel::new(&alloc))
        })
        .collect()
});

/// The Table 6 matrix and its kernel without saturation, for the saturation property.
static TABLE6_FREE: LazyLock<(EfficiencyMatrix, AllocationKernel<f64>)> = LazyLock::new(|| {
    let matrix = table6_matrix();
    let kernel = AllocationKernel::new(&Allocator::new(&matrix, None).unwrap());
    (matrix, kernel)
});

fn apply(a: &DMatrix<f64>, t: &[f64]) -> [f64; 3] {
    let w = a * DVector::from_column_slice(t);
    [w[0], w[1], w[2]]
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "tests/it/allocation.proptest-regressions",
        ))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn unsaturated_allocation_reproduces_the_demand(u in wrench(1e-2)) {
        let peak = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, kernel) in KERNELS.iter() {
            let mut t = vec![0.0; kernel.thruster_count()];
            let out = kernel.allocate(u, &mut t);
            prop_assert!(t.iter().all(|&v| v >= 0.0));
            prop_assert_eq!(out.clipped, 0.0);
            let independent = apply(a, &t);
            // The kernel's fused sum over the n thrusters and nalgebra's product are two
            // evaluations of one n-term sum: each is within γ_n·Σ_j |a_ij|·t_j of the exact
            // value (Higham, Accuracy and Stability of Numerical Algorithms, §3.1), with
            // γ_n = n·u/(1 − n·u), u = 2⁻⁵³, so they differ by at most twice that. Thrusts
            // that oppose each other make Σ|a_ij|·t_j larger than |u_i|.
            let n = t.len() as f64;
            let gamma = n * f64::EPSILON / 2.0 / (1.0 - n * f64::EPSILON / 2.0);
            for i in 0..3 {
                prop_assert!((out.applied[i] - u[i]).abs() <= 1e-14 * peak.max(1e-300));
                let magnitude: f64 = (0..t.len()).map(|j| a[(i, j)].abs() * t[j]).sum();
                let bound = 2.0 * gamma * magnitude;
                prop_assert!(
                    (independent[i] - out.applied[i]).abs() <= bound,
                    "channel {i}: {} against {} (bound {bound:e})",
                    independent[i],
                    out.applied[i]
                );
            }
        }
    }

    #[test]
    fn saturation_clips_and_counts(u in wrench(1.0), max in 0.05f64..1.0) {
        let (matrix, free) = &*TABLE6_FREE;
        let capped_alloc = Allocator::new(matrix, Some(max)).unwrap();
        prop_assert_eq!(capped_alloc.max_thrust_n(), Some(max));
        let capped = AllocationKernel::<f64>::new(&capped_alloc);
        let (mut raw, mut t) = ([0.0; 8], [0.0; 8]);
        free.allocate(u, &mut raw);
        let out = capped.allocate(u, &mut t);
        let expected = raw.iter().filter(|&&v| v > max).count();
        prop_assert_eq!(out.clipped, expected as f64);
        for j in 0..8 {
            prop_assert!(t[j] >= 0.0 && t[j] <= max);
            prop_assert_eq!(t[j], raw[j].min(max));
        }
        let independent = apply(matrix.as_matrix(), &t);
        for (ind, got) in independent.iter().zip(out.applied) {
            prop_assert!((ind - got).abs() <= 1e-15);
        }
    }
}

// One test per malformed input.

#[test]
fn wrong_row_count_is_rejected() {
    let rows = [A7_ROWS[0], A7_ROWS[1]];
    assert_eq!(
        EfficiencyMatrix::from_rows(&rows),
        Err(AllocationError::WrongRowCount { rows: 2 })
    );
}

#[test]
fn ragged_rows_are_rejected() {
    let rows: Vec<Vec<f64>> = vec![A7_ROWS[0].into(), A7_ROWS[1][..7].into(), A7_ROWS[2].into()];
    assert_eq!(
        EfficiencyMatrix::from_rows(&rows),
        Err(AllocationError::RaggedRows {
            row: 1,
            len: 7,
            expected: 8
        })
    );
}

#[test]
fn non_finite_entry_is_rejected() {
    let mut rows = A7_ROWS;
    rows[1][2] = f64::INFINITY;
    assert_eq!(
        EfficiencyMatrix::from_rows(&rows),
        Err(AllocationError::NonFiniteEntry {
            row: 1,
            thruster: 2,
            value: f64::INFINITY
        })
    );
}

#[test]
fn non_finite_thruster_is_rejected() {
    let mut thrusters = reference::table6_layout().unwrap().thrusters().to_vec();
    thrusters[5].position_m[1] = f64::NAN;
    assert_eq!(
        ThrusterLayout::new(thrusters),
        Err(AllocationError::NonFiniteThruster { thruster: 5 })
    );
}

#[test]
fn non_unit_direction_is_rejected() {
    // Table 6 as printed: |(0.707, 0.707)| = 0.99985.
    let thrusters = reference::TABLE6_ORIENTATIONS
        .iter()
        .enumerate()
        .map(|(j, &direction)| Thruster {
            position_m: reference::TABLE6_POSITIONS_M[j / 2],
            direction,
        })
        .collect();
    match ThrusterLayout::new(thrusters) {
        Err(AllocationError::NonUnitDirection { thruster: 0, norm }) => {
            assert!((norm - 0.707 * 2f64.sqrt()).abs() < 1e-15)
        }
        other => panic!("expected NonUnitDirection, got {other:?}"),
    }
}

#[test]
fn fewer_than_four_thrusters_are_rejected() {
    let rows = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert_eq!(
        EfficiencyMatrix::from_rows(&rows),
        Err(AllocationError::TooFewThrusters { count: 3 })
    );
}

#[test]
fn rank_deficient_layout_is_rejected() {
    // Four radial thrusters: every line of action passes through the centre, no torque.
    let thrusters = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]
        .into_iter()
        .map(|d| Thruster {
            position_m: [0.3 * d[0], 0.3 * d[1]],
            direction: d,
        })
        .collect();
    let layout = ThrusterLayout::new(thrusters).unwrap();
    match EfficiencyMatrix::from_layout(&layout) {
        Err(AllocationError::RankDeficient {
            rank: 2,
            singular_values,
        }) => assert_eq!(singular_values[2], 0.0),
        other => panic!("expected RankDeficient, got {other:?}"),
    }
}

#[test]
fn unreachable_direction_is_rejected() {
    // Rank 3 and every demand reachable except −F_x: no thruster pushes towards −x.
    let rows = [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, -1.0, 1.0, -1.0, -1.0],
        [0.0, 0.0, 0.0, 1.0, 1.0, -1.0],
    ];
    let matrix = EfficiencyMatrix::from_rows(&rows).unwrap();
    let err = Allocator::new(&matrix, None).unwrap_err();
    assert_eq!(
        err,
        AllocationError::Unreachable {
            demands: vec![Demand::new(Axis::Fx, Sign::Minus)]
        }
    );
    assert_eq!(
        err.to_string(),
        "thruster layout cannot produce -F_x with non-negative thrusts; \
         add a thruster with a negative x-direction component"
    );
}

#[test]
fn invalid_max_thrust_is_rejected() {
    for value in [0.0, -1.0, f64::INFINITY, f64::NAN] {
        let err = Allocator::new(&reference::a7(), Some(value)).unwrap_err();
        assert!(
            matches!(err, AllocationError::InvalidMaxThrust { value: v } if v.to_bits() == value.to_bits()),
            "{err:?}"
        );
    }
}

/// The bits of everything the kernel reads of an allocator.
fn bits(a: &Allocator) -> Vec<u64> {
    let mut out = Vec::new();
    a.fingerprint(&mut out);
    out
}

/// A kept image is `Allocator::scaled` to the bit, on a miss and on a hit, and after more
/// scales than the memo keeps; a scale of 1 with the base's maximum is the base itself.
#[test]
fn scaled_allocators_are_the_scaled_allocator() {
    let base = Arc::new(a7_allocator());
    let memo = ScaledAllocators::new(base.clone());
    assert!(Arc::ptr_eq(&memo.get(1.0, None), &base));
    // A scale of 1 with another maximum is a new allocator, which saturates.
    let capped = memo.get(1.0, Some(0.5));
    assert_eq!(bits(&capped), bits(&base.scaled(1.0, Some(0.5))));
    let scales: Vec<f64> = (1..=20).map(|i| 0.05 * f64::from(i) + 0.013).collect();
    for round in 0..2 {
        for &s in &scales {
            for max in [None, Some(0.02)] {
                let got = memo.get(s, max);
                assert_eq!(
                    bits(&got),
                    bits(&base.scaled(s, max)),
                    "s = {s}, round {round}"
                );
                // Asked again at once, it is the kept image itself.
                assert!(Arc::ptr_eq(&got, &memo.get(s, max)));
            }
        }
    }
}

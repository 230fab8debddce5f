//! The sensitivity estimators on functions whose indices are known in closed form.

use dfsim::sensitivity::{
    MorrisDesign, SaltelliMatrix, morris_effects, saltelli_matrix, sobol_indices,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// The outputs of `f` over a random Saltelli design of `n` rows on the unit cube, in run
/// order.
fn saltelli(n: u64, d: usize, f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let rows: Vec<(Vec<f64>, Vec<f64>)> = (0..n)
        .map(|_| {
            let mut u = || (0..d).map(|_| rng.random::<f64>()).collect::<Vec<_>>();
            (u(), u())
        })
        .collect();
    (0..n * (d as u64 + 2))
        .map(|run| {
            let (j, m) = saltelli_matrix(d, run);
            let (a, b) = &rows[j as usize];
            let x: Vec<f64> = (0..d)
                .map(|k| if m.takes_b(k) { b[k] } else { a[k] })
                .collect();
            f(&x)
        })
        .collect()
}

fn within(value: f64, low: f64, high: f64) -> bool {
    (low..=high).contains(&value)
}

#[test]
fn the_design_cycles_a_b_then_each_ab() {
    assert_eq!(saltelli_matrix(3, 0), (0, SaltelliMatrix::A));
    assert_eq!(saltelli_matrix(3, 1), (0, SaltelliMatrix::B));
    assert_eq!(saltelli_matrix(3, 4), (0, SaltelliMatrix::AB(2)));
    assert_eq!(saltelli_matrix(3, 5), (1, SaltelliMatrix::A));
    assert!(SaltelliMatrix::AB(1).takes_b(1) && !SaltelliMatrix::AB(1).takes_b(0));
}

/// Ishigami's function, a = 7, b = 0.1, of inputs on the unit cube mapped to [−π, π].
fn ishigami(u: &[f64]) -> f64 {
    let x: Vec<f64> = u.iter().map(|v| PI * (2.0 * v - 1.0)).collect();
    x[0].sin() + 7.0 * x[1].sin().powi(2) + 0.1 * x[2].powi(4) * x[0].sin()
}

/// Ishigami, a = 7, b = 0.1, inputs uniform on [−π, π]: S = (0.3139, 0.4424, 0),
/// ST = (0.5576, 0.4424, 0.2437) (Ishigami & Homma 1990; Saltelli et al. 2010).
#[test]
fn ishigami_indices_fall_in_their_own_intervals() {
    let y = saltelli(4096, 3, ishigami);
    let idx = sobol_indices(&y, 3, 500, 0.95, 20261217);
    let s1 = [0.3139, 0.4424, 0.0];
    let st = [0.5576, 0.4424, 0.2437];
    for i in 0..3 {
        let e = idx[i];
        assert!(
            within(s1[i], e.s1_low, e.s1_high),
            "S{} = {} not in {e:?}",
            i + 1,
            s1[i]
        );
        assert!(
            within(st[i], e.st_low, e.st_high),
            "ST{} = {} not in {e:?}",
            i + 1,
            st[i]
        );
        assert!(
            e.s1_high - e.s1_low < 0.1 && e.st_high - e.st_low < 0.1,
            "{e:?}"
        );
    }
}

/// Sobol' indices are ratios of variances, so adding a constant c to every output changes
/// none of them, and the centred estimators change only by round-off. Rounding f + c costs
/// at most ε·c per output; the mean of 2n outputs of size c is off by at most 2n·ε·c
/// (recursive summation), and each term (f(B) − f̄)(f(AB) − f(A)) or (f(A) − f(AB))² is
/// then off by at most (2n + 2)·ε·c·(D + |f(B) − f̄|), D = max |f(AB) − f(A)|; over V that
/// is the bound below, for the point estimates and for every bootstrap resample. Saltelli's
/// uncentred S_i moves by about c·std(f(AB) − f(A))/(√n·V) instead.
#[test]
fn an_offset_common_to_every_output_changes_no_index() {
    let (n, d) = (4096, 3);
    let y = saltelli(n, d, ishigami);
    let c = 1.0e3;
    let shifted: Vec<f64> = y.iter().map(|v| v + c).collect();
    let rows: Vec<&[f64]> = y.chunks_exact(d + 2).collect();
    let mean = rows.iter().map(|r| r[0] + r[1]).sum::<f64>() / (2 * n) as f64;
    let var = rows
        .iter()
        .map(|r| (r[0] - mean).powi(2) + (r[1] - mean).powi(2))
        .sum::<f64>()
        / (2 * n) as f64;
    let spread = rows
        .iter()
        .flat_map(|r| (0..d).map(move |i| (r[2 + i] - r[0]).abs()))
        .fold(0.0_f64, f64::max);
    let deviation = rows
        .iter()
        .flat_map(|r| [(r[0] - mean).abs(), (r[1] - mean).abs()])
        .fold(0.0_f64, f64::max);
    let tol = (2 * n + 2) as f64 * f64::EPSILON * c * (spread + deviation) / var;
    let a = sobol_indices(&y, d, 200, 0.95, 11);
    let b = sobol_indices(&shifted, d, 200, 0.95, 11);
    for (i, (a, b)) in a.iter().zip(&b).enumerate() {
        let pairs = [
            (a.s1, b.s1),
            (a.s1_low, b.s1_low),
            (a.s1_high, b.s1_high),
            (a.st, b.st),
            (a.st_low, b.st_low),
            (a.st_high, b.st_high),
        ];
        for (x, z) in pairs {
            assert!((x - z).abs() <= tol, "input {i}: {x} vs {z}, bound {tol:e}");
        }
    }
    // The uncentred form under an offset of 10⁶, by the estimate above some 4·10³ off.
    let far: Vec<f64> = y.iter().map(|v| v + 1.0e6).collect();
    let uncentred = far
        .chunks_exact(d + 2)
        .map(|r| r[1] * (r[2] - r[0]))
        .sum::<f64>()
        / n as f64
        / var;
    assert!(
        (uncentred - a[0].s1).abs() > 1.0,
        "{uncentred} vs {}",
        a[0].s1
    );
}

/// y = Σ c_i x_i with identically distributed inputs: S_i = ST_i = c_i² / Σ c_j².
#[test]
fn linear_model_indices_are_normalised_squared_coefficients() {
    let c = [1.0, 2.0, -3.0, 0.5];
    let y = saltelli(2048, 4, |u| u.iter().zip(&c).map(|(x, c)| c * x).sum());
    let norm: f64 = c.iter().map(|c| c * c).sum();
    for (i, e) in sobol_indices(&y, 4, 300, 0.95, 1).iter().enumerate() {
        let want = c[i] * c[i] / norm;
        assert!(
            within(want, e.s1_low, e.s1_high),
            "S{i}: {want} not in {e:?}"
        );
        assert!(
            within(want, e.st_low, e.st_high),
            "ST{i}: {want} not in {e:?}"
        );
        // Jansen's estimator is exact for a linear model up to the variance estimate.
        assert!((e.st - want).abs() < 0.03, "ST{i} = {} vs {want}", e.st);
    }
}

/// y = x₁ + x₂² on U(0, 1)²: no interaction, so S_i = ST_i = V_i / V with V₁ = 1/12 and
/// V₂ = 1/5 − 1/9 = 4/45.
#[test]
fn additive_model_has_equal_first_and_total_order() {
    let y = saltelli(2048, 2, |u| u[0] + u[1] * u[1]);
    let (v1, v2) = (1.0 / 12.0, 4.0 / 45.0);
    let want = [v1 / (v1 + v2), v2 / (v1 + v2)];
    for (i, e) in sobol_indices(&y, 2, 300, 0.95, 2).iter().enumerate() {
        assert!(within(want[i], e.s1_low, e.s1_high), "{e:?}");
        assert!(within(want[i], e.st_low, e.st_high), "{e:?}");
        // Saltelli's S1 is the noisier estimator: ST falls inside its interval.
        assert!(within(e.st, e.s1_low, e.s1_high), "{e:?}");
    }
}

#[test]
fn bootstrap_is_deterministic_and_failed_rows_are_left_out() {
    let mut y = saltelli(256, 2, |u| u[0] + 2.0 * u[1]);
    let a = sobol_indices(&y, 2, 100, 0.9, 5);
    assert_eq!(a, sobol_indices(&y, 2, 100, 0.9, 5));
    y[4 * 7 + 2] = f64::NAN; // row 7, matrix AB(0)
    let b = sobol_indices(&y, 2, 100, 0.9, 5);
    assert!(b.iter().all(|e| e.s1.is_finite() && e.st.is_finite()));
    assert_ne!(a, b);
}

/// On a linear model every elementary effect of input i is its coefficient: μ* = |c_i|,
/// σ = 0, whatever the trajectories.
#[test]
fn morris_on_a_linear_model() {
    let c = [3.0, -1.0, 0.0, 0.25];
    let design = MorrisDesign {
        d: 4,
        levels: 4,
        seed: 9,
    };
    let r = 20;
    let mut y = Vec::new();
    let mut moved = Vec::new();
    for t in 0..r {
        moved.push(design.order(t));
        for s in 0..=4 {
            y.push((0..4).map(|k| c[k] * design.unit(t, s, k)).sum::<f64>());
        }
    }
    let e = morris_effects(&y, &moved, 4, MorrisDesign::DELTA);
    for k in 0..4 {
        assert!((e[k].mu_star - c[k].abs()).abs() < 1e-12, "{:?}", e[k]);
        assert!(e[k].sigma < 1e-12, "{:?}", e[k]);
    }
    // Each point stays on the grid's cell middles, and each step moves one input by Δ.
    for t in 0..r {
        let order = design.order(t);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, [0, 1, 2, 3]);
        for s in 1..=4 {
            for k in 0..4 {
                let step = design.unit(t, s, k) - design.unit(t, s - 1, k);
                let want = if order[s - 1] == k {
                    MorrisDesign::DELTA
                } else {
                    0.0
                };
                assert_eq!(step, want);
            }
        }
    }
}

/// A non-additive model: x₁·x₂ has σ > 0 for both inputs (their effects depend on the
/// other), and an input that does nothing has μ* = 0.
#[test]
fn morris_sees_interactions() {
    let design = MorrisDesign {
        d: 3,
        levels: 6,
        seed: 3,
    };
    let (mut y, mut moved) = (Vec::new(), Vec::new());
    for t in 0..30 {
        moved.push(design.order(t));
        for s in 0..=3 {
            y.push(design.unit(t, s, 0) * design.unit(t, s, 1));
        }
    }
    let e = morris_effects(&y, &moved, 3, MorrisDesign::DELTA);
    assert!(e[0].sigma > 0.05 && e[1].sigma > 0.05, "{e:?}");
    assert_eq!(e[2].mu_star, 0.0);
}

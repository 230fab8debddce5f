//! Morris elementary effects on `r` one-at-a-time trajectories.
//!
//! Each trajectory starts at a point of a `p`-level grid over the unit cube and moves one
//! input at a time by `Δ = p / (2(p − 1))` levels' worth, so a trajectory is `d + 1`
//! points and the design `r·(d + 1)` runs, run `t·(d + 1) + s` being step `s` of
//! trajectory `t`. The elementary effect of the input moved at step `s` is
//! `(f(x_s) − f(x_{s−1})) / Δ` in unit-cube coordinates; `μ*` is the mean of its
//! absolute value and `σ` its standard deviation over the trajectories (Campolongo,
//! Cariboni & Saltelli 2007). Trajectories with a non-finite output are left out.

/// The screening measures of one input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MorrisEffect {
    /// Mean absolute elementary effect.
    pub mu_star: f64,
    /// Standard deviation of the elementary effects.
    pub sigma: f64,
}

/// `μ*` and `σ` of each input from the outputs `y` of `r` trajectories in run order, with
/// `moved[t][s]` the input moved at step `s + 1` of trajectory `t` and `delta` the step
/// in unit-cube coordinates.
pub fn morris_effects(y: &[f64], moved: &[Vec<usize>], d: usize, delta: f64) -> Vec<MorrisEffect> {
    assert_eq!(
        y.len(),
        moved.len() * (d + 1),
        "a Morris design has r·(d + 1) outputs"
    );
    let mut effects: Vec<Vec<f64>> = vec![Vec::new(); d];
    for (f, order) in y.chunks_exact(d + 1).zip(moved) {
        if f.iter().any(|v| !v.is_finite()) {
            continue;
        }
        for (s, &i) in order.iter().enumerate() {
            effects[i].push((f[s + 1] - f[s]) / delta);
        }
    }
    effects
        .iter()
        .map(|e| {
            let n = e.len() as f64;
            let mean = e.iter().sum::<f64>() / n;
            let var = e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
            MorrisEffect {
                mu_star: e.iter().map(|x| x.abs()).sum::<f64>() / n,
                sigma: var.sqrt(),
            }
        })
        .collect()
}

/// The points of a Morris design over `d` inputs on a `levels`-level grid (`levels` even
/// ≥ 2). Level `l` sits at the middle of its cell, `u = (l + ½)/levels`, so that every
/// point has a finite quantile under any distribution; each step moves one input up by
/// `levels/2` levels, that is by [`MorrisDesign::DELTA`] = ½.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MorrisDesign {
    /// Number of inputs.
    pub d: usize,
    /// Grid levels per input.
    pub levels: u64,
    /// Seed of the start points and orders.
    pub seed: u64,
}

impl MorrisDesign {
    /// The step, in unit-cube coordinates.
    pub const DELTA: f64 = 0.5;

    /// The order in which trajectory `t` moves the inputs (a permutation of `0..d`).
    pub fn order(&self, t: u64) -> Vec<usize> {
        let key = self.key(t, u64::MAX);
        (0..self.d as u64)
            .map(|i| crate::campaign::montecarlo::permute(key, self.d as u64, i) as usize)
            .collect()
    }

    /// Coordinate `k` of step `s` (0 ..= d) of trajectory `t`.
    pub fn unit(&self, t: u64, s: usize, k: usize) -> f64 {
        assert!(
            self.levels >= 2 && self.levels.is_multiple_of(2),
            "an even number of levels"
        );
        let jump = self.levels / 2;
        let base = self.key(t, k as u64) % jump;
        let moved = self
            .order(t)
            .iter()
            .position(|&i| i == k)
            .is_some_and(|p| p < s);
        let level = base + if moved { jump } else { 0 };
        (level as f64 + 0.5) / self.levels as f64
    }

    fn key(&self, t: u64, k: u64) -> u64 {
        let mut s = self.seed ^ 0x6D6F_7272_6973_0000 ^ t.rotate_left(32); // "morris"
        let a = crate::noise::generator::splitmix64(&mut s);
        let mut b = a ^ k;
        crate::noise::generator::splitmix64(&mut b)
    }
}

//! A sensor delay on the model side: the testbed's (x1, x2, φ) as the controller saw them
//! `delay` seconds ago, linearly interpolated between plant updates.
//!
//! Only sides with a nonzero delay carry one, so the loop of every other side is unchanged.
//! The run starts at rest, so samples from before t = 0 are zero.

use super::MAX_LANES;
use crate::real::Real;

/// The measured (x1 m, x2 m, φ rad) of the last plant updates, per lane.
pub(super) struct Delay<T: Real> {
    /// A ring of samples, newest at `head`.
    ring: Vec<[T; 3]>,
    head: usize,
    /// Per lane, the delay's whole plant updates n and fraction f: the delayed value is
    /// (1 − f)·s[k − n] + f·s[k − n − 1], written s[k−n] + f (s[k−n−1] − s[k−n]).
    whole: [usize; MAX_LANES],
    frac: [f64; MAX_LANES],
}

impl<T: Real> Delay<T> {
    /// A delay of `updates[l]` plant updates for lane l (≥ 0), or `None` when every lane's
    /// is 0.
    pub(super) fn new(updates: &[f64]) -> Option<Self> {
        if updates.iter().all(|&d| d == 0.0) {
            return None;
        }
        let mut whole = [0; MAX_LANES];
        let mut frac = [0.0; MAX_LANES];
        for (l, &d) in updates.iter().enumerate().take(T::LANES) {
            whole[l] = d.floor() as usize;
            frac[l] = d - d.floor();
        }
        let len = whole.iter().max().copied().unwrap_or(0) + 2;
        Some(Self {
            ring: vec![[T::zero(); 3]; len],
            head: 0,
            whole,
            frac,
        })
    }

    /// Records the sample of the plant update just taken.
    #[inline(always)]
    pub(super) fn push(&mut self, sample: [T; 3]) {
        self.head = (self.head + 1) % self.ring.len();
        self.ring[self.head] = sample;
    }

    /// The delayed sample at the current instant.
    pub(super) fn read(&self) -> [T; 3] {
        let len = self.ring.len();
        let at = |back: usize| &self.ring[(self.head + len - back) % len];
        core::array::from_fn(|c| {
            T::from_fn(|l| {
                let n = self.whole[l];
                let a = at(n)[c].lane(l);
                let b = at(n + 1)[c].lane(l);
                a + self.frac[l] * (b - a)
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_whole_delay_returns_the_sample_that_many_updates_back() {
        let mut d = Delay::<f64>::new(&[2.0]).expect("nonzero");
        for k in 1..=5 {
            d.push([k as f64, 0.0, 0.0]);
        }
        assert_eq!(d.read()[0], 3.0);
    }

    #[test]
    fn a_fractional_delay_interpolates_and_reads_rest_before_the_start() {
        let mut d = Delay::<f64>::new(&[1.25]).expect("nonzero");
        d.push([4.0, 0.0, 0.0]);
        // s[k−1] = 0 (the initial rest sample), s[k−2] = 0 (before the start).
        assert_eq!(d.read()[0], 0.0);
        d.push([8.0, 0.0, 0.0]);
        // 0.75·4 + 0.25·0
        assert_eq!(d.read()[0], 3.0);
    }

    #[test]
    fn no_delay_is_no_ring() {
        assert!(Delay::<f64>::new(&[0.0]).is_none());
    }
}

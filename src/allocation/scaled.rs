//! The declared allocator seen through the scaling laws, built once per scale and shared
//! between the runs that need it.

use super::Allocator;
use std::sync::{Arc, Mutex, PoisonError};

/// The [`Allocator::scaled`] images of one allocator, kept for reuse: a campaign's runs see
/// its declared allocator through a handful of scales (one per λ_x value and side), so
/// they share those images instead of copying three matrices (and allocating four
/// times) per side of every run. An image is the same bits whichever run made it first.
#[derive(Debug)]
pub struct ScaledAllocators {
    base: Arc<Allocator>,
    /// Oldest first; at most [`Self::KEPT`].
    images: Mutex<Vec<ScaledImage>>,
}

/// One kept image: the bits of its scale and maximum thrust, and the allocator.
type ScaledImage = (u64, Option<u64>, Arc<Allocator>);

impl ScaledAllocators {
    /// Images kept: both sides of a few λ_x values; a campaign whose λ_x changes from run
    /// to run over more values than that builds them again, as without the memo.
    const KEPT: usize = 8;

    /// No images yet of `base`.
    pub fn new(base: Arc<Allocator>) -> Self {
        Self {
            base,
            images: Mutex::new(Vec::with_capacity(Self::KEPT)),
        }
    }

    /// The allocator [`Allocator::scaled`] gives for `s` and `max_thrust_n`, and `base`
    /// itself when it is that already (a scale of 1 multiplies and divides exactly).
    pub fn get(&self, s: f64, max_thrust_n: Option<f64>) -> Arc<Allocator> {
        let max_bits = max_thrust_n.map(f64::to_bits);
        if s == 1.0 && self.base.max_thrust_n.map(f64::to_bits) == max_bits {
            return self.base.clone();
        }
        // A poisoned lock only means another thread panicked while holding it; the images
        // it holds are complete (each is pushed whole).
        let mut images = self.images.lock().unwrap_or_else(PoisonError::into_inner);
        let key = (s.to_bits(), max_bits);
        if let Some((.., image)) = images.iter().find(|(k, m, _)| (*k, *m) == key) {
            return image.clone();
        }
        let image = Arc::new(self.base.scaled(s, max_thrust_n));
        if images.len() == Self::KEPT {
            images.remove(0);
        }
        images.push((key.0, key.1, image.clone()));
        image
    }
}

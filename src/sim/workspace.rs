//! What one worker keeps from run to run: step maps, Welch plans, prototype traces and
//! sample buffers. None of it changes a result (each is a pure function of its key, or
//! storage overwritten before it is read); it saves recomputing and reallocating them for
//! every lane group. A worker owns one and lends it to every call; nothing is shared
//! between workers.

use super::trace::Traces;
use crate::discretize::StepMaps;
use crate::noise::welch::WelchPlans;
use std::cell::RefCell;

/// Sample buffers kept: the three a noisy group uses (both sides' recordings and their
/// transpose).
const KEPT_BUFFERS: usize = 3;

/// One worker's caches and buffers, lent to each call of the lane kernel.
#[derive(Debug, Default)]
pub struct Workspace {
    /// Step maps per parameter set.
    pub(crate) maps: StepMaps,
    /// Welch plans per segment length.
    pub(crate) welch: WelchPlans,
    /// Noise-free prototypes recorded by earlier groups.
    pub(crate) traces: Traces,
    /// Spare sample buffers, so that a group's recording neither allocates nor touches
    /// fresh pages (a 10⁵-run campaign would otherwise map and fault in 0.6 MB per group
    /// of 8 noisy runs).
    buffers: Vec<Vec<f64>>,
}

thread_local! {
    /// The workspace of a worker thread whose caller holds none of its own.
    static THREAD: RefCell<Workspace> = RefCell::default();
}

impl Workspace {
    /// `f` with this thread's workspace, for callers that keep none between calls.
    ///
    /// # Panics
    /// If `f` asks for it again.
    pub fn with_thread<R>(f: impl FnOnce(&mut Workspace) -> R) -> R {
        THREAD.with_borrow_mut(f)
    }

    /// A buffer of `len` values (their contents are overwritten before they are read).
    pub(crate) fn take_buffer(&mut self, len: usize) -> Vec<f64> {
        let mut buf = self.buffers.pop().unwrap_or_default();
        buf.resize(len, 0.0);
        buf
    }

    /// Returns a buffer for the next group.
    pub(crate) fn give_buffer(&mut self, buf: Vec<f64>) {
        if buf.capacity() > 0 && self.buffers.len() < KEPT_BUFFERS {
            self.buffers.push(buf);
        }
    }
}

//! The scalar type the plant, controller and allocation are written over.
//!
//! Every step function in dfsim is generic over [`Real`], so that one code path serves a
//! single run (`f64`) and, later, a lane of runs advanced in lock-step (a SIMD vector type).
//! Branches on values are therefore written as lane-wise selects ([`Real::max`],
//! [`Real::min`], [`Real::select_gt`]) and never as `if` on a value.
//!
//! Policy: a fused multiply-add happens only where the generic code calls
//! [`Real::mul_add`], and then on every path: `f64::mul_add` on the scalar path,
//! `vfmadd` on the lane types. Both are the IEEE fusedMultiplyAdd, rounded once, so a lane
//! type and the scalar path perform the same operations in the same order and agree bit for
//! bit. Rust never contracts `a * b + c` into an FMA on its own (there is no fast-math), so
//! every other product and sum stays two roundings, even inside
//! `#[target_feature(enable = "avx512f")]` code; `tests/it/sim/lanes.rs` checks the agreement.
//! The FMAs sit in the per-step and per-instant arithmetic: the step map, the metric sums,
//! the controller, the allocation, the physical testbed's kinematics, block solve,
//! sin/cos polynomials and RK4 stages, and the MRG32k3a noise generator's exact integer
//! recurrence and its ln/sin/cos series ([`crate::noise::stream`]).
//!
//! The SIMD lane types live in `real::simd` and are crate-private: their operations are only
//! sound on a CPU with the instruction set they use, so only code that has checked
//! `is_x86_feature_detected!` may create them ([`crate::sim::lanes`] does).

#[cfg(target_arch = "x86_64")]
pub(crate) mod simd;

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Defines a scalar (`f64`) function whose body is compiled twice: with FMA, taken when the
/// CPU has it, and for the baseline target. With FMA, [`Real::mul_add`] is one instruction
/// instead of a call into libm; both are the correctly rounded fused operation, so the
/// results are the same bits. The body must be `#[inline(always)]` code: only inlined code
/// inherits the instruction set, and a function value or closure would not.
macro_rules! fma_dispatch {
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$attr])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "fma")]
            fn with_fma($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            if is_x86_feature_detected!("fma") {
                // SAFETY: FMA was detected just above.
                return unsafe { with_fma($($arg),*) };
            }
            $body
        }
    };
}
pub(crate) use fma_dispatch;

/// A real scalar, or a lane of reals computed in lock-step.
pub trait Real:
    Copy
    + Debug
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// Every lane set to `v`.
    fn splat(v: f64) -> Self;
    /// Lane-wise absolute value.
    fn abs(self) -> Self;
    /// Lane-wise maximum (IEEE `maxNum`: a NaN in one operand yields the other).
    fn max(self, other: Self) -> Self;
    /// Lane-wise minimum (IEEE `minNum`).
    fn min(self, other: Self) -> Self;
    /// Lane-wise square root.
    fn sqrt(self) -> Self;
    /// Lane-wise largest integer ≤ `self` (IEEE roundToIntegralTowardNegative), exact.
    fn floor(self) -> Self;
    /// Lane-wise `self * a + b` rounded once (IEEE fusedMultiplyAdd), the same on every
    /// lane type; see the policy above for where it is used.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// Lane-wise running maximum `if x > self { x } else { self }`, one `maxpd` per lane.
    ///
    /// Equal to `self.max(x)` whenever `self` is not NaN, which holds for an accumulator that
    /// starts at 0 and only ever takes this result (a NaN `x` leaves it unchanged). It exists
    /// because `max` must fix up a NaN `self` and costs three instructions per lane type.
    #[inline(always)]
    fn max_acc(self, x: Self) -> Self {
        x.select_gt(self, x, self)
    }
    /// Lane-wise `if self > other { a } else { b }`.
    fn select_gt(self, other: Self, a: Self, b: Self) -> Self;
    /// True when every lane is finite.
    fn all_finite(self) -> bool;
    /// The value of lane `i` (lane 0 for a scalar).
    fn lane(self, i: usize) -> f64;
    /// Number of lanes.
    const LANES: usize;
    /// Lane `i` set to `f(i)`, for `i` in `0..LANES`: how per-run parameters become one lane
    /// value.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane `i` set to `src[i]`; `src` must hold at least `LANES` values. One vector load
    /// where `from_fn` may assemble the lanes one by one.
    #[inline(always)]
    fn read_lanes(src: &[f64]) -> Self {
        Self::from_fn(|i| src[i])
    }
    /// Writes lane `i` into `out[i]`; `out` must hold at least `LANES` values.
    #[inline(always)]
    fn write_lanes(self, out: &mut [f64]) {
        for (i, o) in out[..Self::LANES].iter_mut().enumerate() {
            *o = self.lane(i);
        }
    }

    /// Zero in every lane.
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
    /// One in every lane.
    #[inline(always)]
    fn one() -> Self {
        Self::splat(1.0)
    }
}

impl Real for f64 {
    const LANES: usize = 1;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        f64::min(self, other)
    }
    #[inline(always)]
    fn max_acc(self, x: Self) -> Self {
        if x > self { x } else { self }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn floor(self) -> Self {
        f64::floor(self)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn select_gt(self, other: Self, a: Self, b: Self) -> Self {
        if self > other { a } else { b }
    }
    #[inline(always)]
    fn all_finite(self) -> bool {
        self.is_finite()
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn write_lanes(self, out: &mut [f64]) {
        out[0] = self;
    }
}

#[cfg(test)]
mod tests {
    use super::Real;

    #[test]
    fn f64_selects_follow_ieee_semantics() {
        assert_eq!(<f64 as Real>::max(1.0, f64::NAN), 1.0);
        assert_eq!(<f64 as Real>::min(f64::NAN, -2.0), -2.0);
        assert_eq!(3.0_f64.select_gt(2.0, 10.0, 20.0), 10.0);
        assert_eq!(2.0_f64.select_gt(2.0, 10.0, 20.0), 20.0);
        assert!(!f64::INFINITY.all_finite());
        assert_eq!(<f64 as Real>::LANES, 1);
    }
}

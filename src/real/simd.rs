//! SIMD lane types: four runs in an AVX register ([`F64x4`]), eight in an AVX-512 one
//! ([`F64x8`]).
//!
//! Each operation is the packed form of the scalar IEEE operation that `f64` performs in
//! [`Real`], so lane `i` of a result is bit for bit the scalar result on lane `i`'s inputs:
//! add, sub, mul, div and sqrt are correctly rounded in both; neg and abs flip or clear the
//! sign bit in both; `max`/`min` reproduce how `f64::max`/`f64::min` are lowered on x86
//! (`maxpd(y, x)`, then `y` where `x` is NaN), so even NaN and signed-zero cases match.
//! `mul_add` is `vfmadd`, correctly rounded as `f64::mul_add` is (see the policy in
//! [`crate::real`]); no other operation is fused.
//!
//! # Safety
//! The methods are `#[inline(always)]` wrappers around `core::arch` intrinsics that need
//! AVX and FMA (`F64x4`) or AVX-512F (`F64x8`). They are sound only on a CPU with that
//! feature, so the types are crate-private and are created only inside `#[target_feature]`
//! functions that [`crate::sim::lanes`] enters after `is_x86_feature_detected!`. Inlined
//! there, each method becomes one or two vector instructions.

#![allow(
    clippy::incompatible_msrv,
    reason = "the AVX-512 intrinsics are stable since Rust 1.89; the declared rust-version \
              (1.85) is already below what the crate needs (let chains, 1.88)"
)]

use super::Real;
use core::arch::x86_64::*;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Implements the arithmetic operators of a lane type from its packed intrinsics.
macro_rules! lane_ops {
    ($t:ident, $add:ident, $sub:ident, $mul:ident, $div:ident) => {
        impl Add for $t {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                // SAFETY: see the module note; the feature was detected before `$t` existed.
                Self(unsafe { $add(self.0, o.0) })
            }
        }
        impl Sub for $t {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                // SAFETY: as for `add`.
                Self(unsafe { $sub(self.0, o.0) })
            }
        }
        impl Mul for $t {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                // SAFETY: as for `add`.
                Self(unsafe { $mul(self.0, o.0) })
            }
        }
        impl Div for $t {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                // SAFETY: as for `add`.
                Self(unsafe { $div(self.0, o.0) })
            }
        }
        impl AddAssign for $t {
            #[inline(always)]
            fn add_assign(&mut self, o: Self) {
                *self = *self + o;
            }
        }
        impl SubAssign for $t {
            #[inline(always)]
            fn sub_assign(&mut self, o: Self) {
                *self = *self - o;
            }
        }
        impl MulAssign for $t {
            #[inline(always)]
            fn mul_assign(&mut self, o: Self) {
                *self = *self * o;
            }
        }
    };
}

/// Four `f64` lanes in an AVX register.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct F64x4(__m256d);

lane_ops!(
    F64x4,
    _mm256_add_pd,
    _mm256_sub_pd,
    _mm256_mul_pd,
    _mm256_div_pd
);

impl Neg for F64x4 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        // SAFETY: as for `add`. −x flips the sign bit, as scalar negation does.
        Self(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
}

impl Real for F64x4 {
    const LANES: usize = 4;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        // SAFETY: as for `add`.
        Self(unsafe { _mm256_set1_pd(v) })
    }
    #[inline(always)]
    fn abs(self) -> Self {
        // SAFETY: as for `add`. Clears the sign bit, as `f64::abs`.
        Self(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        // SAFETY: as for `add`. maxpd(y, x) returns x when either is NaN or both are zero;
        // then y where x is NaN: the lowering of scalar `f64::max(x, y)`.
        unsafe {
            let r = _mm256_max_pd(other.0, self.0);
            let x_nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0);
            Self(_mm256_blendv_pd(r, other.0, x_nan))
        }
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        // SAFETY: as for `max`.
        unsafe {
            let r = _mm256_min_pd(other.0, self.0);
            let x_nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0);
            Self(_mm256_blendv_pd(r, other.0, x_nan))
        }
    }
    #[inline(always)]
    fn max_acc(self, x: Self) -> Self {
        // SAFETY: as for `add`. maxpd(x, acc) = x > acc ? x : acc, as the scalar form.
        Self(unsafe { _mm256_max_pd(x.0, self.0) })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: as for `add`.
        Self(unsafe { _mm256_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn floor(self) -> Self {
        // SAFETY: as for `add` (`vroundpd` is AVX).
        Self(unsafe { _mm256_floor_pd(self.0) })
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        // SAFETY: as for `add`; the AVX2 width is entered only where FMA was detected too.
        Self(unsafe { _mm256_fmadd_pd(self.0, a.0, b.0) })
    }
    #[inline(always)]
    fn select_gt(self, other: Self, a: Self, b: Self) -> Self {
        // SAFETY: as for `add`. Ordered compare: false when either is NaN, as scalar `>`.
        unsafe {
            let gt = _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, other.0);
            Self(_mm256_blendv_pd(b.0, a.0, gt))
        }
    }
    #[inline(always)]
    fn all_finite(self) -> bool {
        // SAFETY: as for `add`. x − x is 0 for finite x and NaN for ±∞ or NaN.
        unsafe {
            let d = _mm256_sub_pd(self.0, self.0);
            let ok = _mm256_cmp_pd::<_CMP_EQ_OQ>(d, _mm256_setzero_pd());
            _mm256_movemask_pd(ok) == 0b1111
        }
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        let mut out = [0.0; 4];
        self.write_lanes(&mut out);
        out[i]
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        let v: [f64; 4] = core::array::from_fn(f);
        // SAFETY: as for `add`; `v` holds four values.
        Self(unsafe { _mm256_loadu_pd(v.as_ptr()) })
    }
    #[inline(always)]
    fn read_lanes(src: &[f64]) -> Self {
        assert!(src.len() >= 4, "F64x4::read_lanes needs 4 lanes");
        // SAFETY: as for `add`; `src` holds at least four values (checked above).
        Self(unsafe { _mm256_loadu_pd(src.as_ptr()) })
    }
    #[inline(always)]
    fn write_lanes(self, out: &mut [f64]) {
        assert!(out.len() >= 4, "F64x4::write_lanes needs room for 4 lanes");
        // SAFETY: as for `add`; `out` has room for four values (checked above).
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), self.0) }
    }
}

/// Eight `f64` lanes in an AVX-512 register.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct F64x8(__m512d);

lane_ops!(
    F64x8,
    _mm512_add_pd,
    _mm512_sub_pd,
    _mm512_mul_pd,
    _mm512_div_pd
);

/// The sign bit of every lane, as integers (AVX-512F has no `xor_pd`; that is AVX-512DQ).
#[inline(always)]
fn sign_bits_512() -> __m512i {
    // SAFETY: as for `add`.
    unsafe { _mm512_set1_epi64(i64::MIN) }
}

impl Neg for F64x8 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        // SAFETY: as for `add`. Flips the sign bit through the integer view.
        unsafe {
            let x = _mm512_castpd_si512(self.0);
            Self(_mm512_castsi512_pd(_mm512_xor_si512(x, sign_bits_512())))
        }
    }
}

impl Real for F64x8 {
    const LANES: usize = 8;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        // SAFETY: as for `add`.
        Self(unsafe { _mm512_set1_pd(v) })
    }
    #[inline(always)]
    fn abs(self) -> Self {
        // SAFETY: as for `add`. Clears the sign bit.
        unsafe {
            let x = _mm512_castpd_si512(self.0);
            Self(_mm512_castsi512_pd(_mm512_andnot_si512(sign_bits_512(), x)))
        }
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        // SAFETY: as for `add`. As `F64x4::max`.
        unsafe {
            let r = _mm512_max_pd(other.0, self.0);
            let x_nan = _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(self.0, self.0);
            Self(_mm512_mask_blend_pd(x_nan, r, other.0))
        }
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        // SAFETY: as for `add`. As `F64x4::min`.
        unsafe {
            let r = _mm512_min_pd(other.0, self.0);
            let x_nan = _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(self.0, self.0);
            Self(_mm512_mask_blend_pd(x_nan, r, other.0))
        }
    }
    #[inline(always)]
    fn max_acc(self, x: Self) -> Self {
        // SAFETY: as for `add`. As `F64x4::max_acc`.
        Self(unsafe { _mm512_max_pd(x.0, self.0) })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: as for `add`.
        Self(unsafe { _mm512_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn floor(self) -> Self {
        // SAFETY: as for `add`. Round toward −∞ to scale 2⁰, exceptions suppressed.
        Self(unsafe {
            _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(self.0)
        })
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        // SAFETY: as for `add`.
        Self(unsafe { _mm512_fmadd_pd(self.0, a.0, b.0) })
    }
    #[inline(always)]
    fn select_gt(self, other: Self, a: Self, b: Self) -> Self {
        // SAFETY: as for `add`. Ordered compare, as scalar `>`.
        unsafe {
            let gt = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, other.0);
            Self(_mm512_mask_blend_pd(gt, b.0, a.0))
        }
    }
    #[inline(always)]
    fn all_finite(self) -> bool {
        // SAFETY: as for `add`. As `F64x4::all_finite`.
        unsafe {
            let d = _mm512_sub_pd(self.0, self.0);
            _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(d, _mm512_setzero_pd()) == 0xff
        }
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        let mut out = [0.0; 8];
        self.write_lanes(&mut out);
        out[i]
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        let v: [f64; 8] = core::array::from_fn(f);
        // SAFETY: as for `add`; `v` holds eight values.
        Self(unsafe { _mm512_loadu_pd(v.as_ptr()) })
    }
    #[inline(always)]
    fn read_lanes(src: &[f64]) -> Self {
        assert!(src.len() >= 8, "F64x8::read_lanes needs 8 lanes");
        // SAFETY: as for `add`; `src` holds at least eight values (checked above).
        Self(unsafe { _mm512_loadu_pd(src.as_ptr()) })
    }
    #[inline(always)]
    fn write_lanes(self, out: &mut [f64]) {
        assert!(out.len() >= 8, "F64x8::write_lanes needs room for 8 lanes");
        // SAFETY: as for `add`; `out` has room for eight values (checked above).
        unsafe { _mm512_storeu_pd(out.as_mut_ptr(), self.0) }
    }
}

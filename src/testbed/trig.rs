//! sin and cos over [`Real`], branch-free, so that a lane of runs and a single run compute
//! the same IEEE operations and agree bit for bit.
//!
//! # Method
//! Argument reduction by π/2 (Cody–Waite), then the minimax kernels of fdlibm on
//! [−π/4, π/4]:
//! ```text
//! k = round(x · 2/π)                       (x·2/π + 1.5·2⁵², less 1.5·2⁵²: round half even)
//! t = x − k P1                             exact: k P1 is exact, and Sterbenz for k ≠ 0
//! (r, e) = TwoSum(t, −k P2)                exact: r + e = t − k P2
//! (y, ŷ) = Fast2Sum(r, e − k P3 − k P3t)   x − k π/2 = y + ŷ, |ŷ| ≤ ulp(y)/2
//! ```
//! P1, P2, P3 are π/2 split into pieces of at most 32 significant bits and P3t its rounded
//! remainder, so k P1, k P2, k P3 are exact for |k| < 2²¹ and the reduced argument y + ŷ is
//! accurate to ~2⁻¹⁰⁶ |y| for |x| up to ~10⁶ (no double that close to a multiple of π/2 comes
//! nearer than ~10⁻¹⁹ in that range). Beyond |x| ≈ 2²⁰ the reduction loses accuracy; the
//! result stays within [−1, 1] up to rounding and NaN or ±∞ give NaN.
//!
//! With z = y²:
//! ```text
//! sin(y + ŷ) = y − ((z (ŷ/2 − y³ R_s(z)) − ŷ) − y³ S1)        R_s = S2 + z (S3 + … + z S6)
//! cos(y + ŷ) = w + (((1 − w) − z/2) + (z R_c(z) − y ŷ)),  w = 1 − z/2,   R_c = z (C1 + …)
//! ```
//! (fdlibm's `__kernel_sin` with its tail and `__kernel_cos`), each within 1 ulp. The
//! quadrant n = k mod 4 then swaps and negates: (sin, cos) = (s, c), (c, −s), (−s, −c),
//! (−c, s) for n = 0, 1, 2, 3; it is computed as k − 4 round(k/4) ∈ {−2, …, 2}, all in
//! floating point and exact.

use crate::real::Real;

/// 1.5 · 2⁵²: adding and subtracting it rounds a double of magnitude below 2⁵¹ to the
/// nearest integer (ties to even).
const ROUND: f64 = 6_755_399_441_055_744.0;
/// 2/π.
const INV_PIO2: f64 = core::f64::consts::FRAC_2_PI;
/// π/2 = P1 + P2 + P3 + P3T; P1, P2, P3 have 31, 32 and 28 significant bits.
const P1: f64 = f64::from_bits(0x3ff921fb54400000); // 1.5707963267341256
const P2: f64 = f64::from_bits(0x3dd0b4611a600000); // 6.077100506303966e-11
const P3: f64 = f64::from_bits(0x3ba3198a2e000000); // 2.0222662487111665e-21
const P3T: f64 = f64::from_bits(0x397b839a252049c1); // 8.4784276603689e-32

/// fdlibm `__kernel_sin` coefficients: sin y ≈ y + S1 y³ + … + S6 y¹³ on [−π/4, π/4].
const S1: f64 = f64::from_bits(0xbfc5555555555549); // -0.16666666666666632
const S2: f64 = f64::from_bits(0x3f8111111110f8a6); // 0.00833333333332249
const S3: f64 = f64::from_bits(0xbf2a01a019c161d5); // -0.0001984126982985795
const S4: f64 = f64::from_bits(0x3ec71de357b1fe7d); // 2.7557313707070068e-06
const S5: f64 = f64::from_bits(0xbe5ae5e68a2b9ceb); // -2.5050760253406863e-08
const S6: f64 = f64::from_bits(0x3de5d93a5acfd57c); // 1.58969099521155e-10

/// fdlibm `__kernel_cos` coefficients: cos y ≈ 1 − y²/2 + C1 y⁴ + … + C6 y¹⁴ on [−π/4, π/4].
const C1: f64 = f64::from_bits(0x3fa555555555554c); // 0.0416666666666666
const C2: f64 = f64::from_bits(0xbf56c16c16c15177); // -0.001388888888887411
const C3: f64 = f64::from_bits(0x3efa01a019cb1590); // 2.480158728947673e-05
const C4: f64 = f64::from_bits(0xbe927e4f809c52ad); // -2.7557314351390663e-07
const C5: f64 = f64::from_bits(0x3e21ee9ebdb4b1c4); // 2.087572321298175e-09
const C6: f64 = f64::from_bits(0xbda8fae9be8838d4); // -1.1359647557788195e-11

/// The nearest integer to `v` (ties to even), for |v| < 2⁵¹.
#[inline(always)]
fn round<T: Real>(v: T) -> T {
    let m = T::splat(ROUND);
    (v + m) - m
}

/// (sin x, cos x), within 2 ulp of the correctly rounded values for |x| ≤ 10⁴ (tested
/// against the platform's libm); the same operations in every lane.
///
/// When k = 0 in every lane (|x| below about π/4, as for the testbed's attitude and
/// pendulum angles), the reduction would return y = x + 0 and ŷ = +0 exactly, and the
/// quadrant step would keep (s, c): both are skipped, with the same result to the bit. A
/// NaN lane has k = NaN and takes the general path.
#[inline(always)]
pub(crate) fn sin_cos<T: Real>(x: T) -> (T, T) {
    let k = round(x * T::splat(INV_PIO2));
    let zero = T::zero();
    let reduce = k.abs().select_gt(zero, T::splat(f64::INFINITY), k * zero);
    if reduce.all_finite() {
        kernels(x + zero, zero)
    } else {
        reduced(x, k)
    }
}

/// [`sin_cos`] through the reduction and the quadrant step, whatever k is.
#[inline(always)]
fn reduced<T: Real>(x: T, k: T) -> (T, T) {
    let half = T::splat(0.5);
    let one = T::one();
    // Cody–Waite reduction to y + yy = x − k π/2.
    let t = x - k * T::splat(P1);
    let w = -(k * T::splat(P2));
    let r = t + w;
    let bw = r - t;
    let e = (t - (r - bw)) + (w - bw);
    let tail = (e - k * T::splat(P3)) - k * T::splat(P3T);
    let y = r + tail;
    let yy = tail - (y - r);
    let (s, c) = kernels(y, yy);

    // Quadrant n = k mod 4 as q = k − 4 round(k/4) ∈ {−2, −1, 0, 1, 2} (±2 both mean 2).
    let q = k - T::splat(4.0) * round(k * T::splat(0.25));
    let odd = half.select_gt((q.abs() - one).abs(), one, T::zero());
    let (s_, c_) = (
        odd.select_gt(half, c, s), // n odd: sin from the cos kernel
        odd.select_gt(half, s, c),
    );
    // sin < 0 for n = 2, 3 (q ∈ {−2, −1, 2}); cos < 0 for n = 1, 2 (q ∈ {−2, 1, 2}).
    let neg_sin = (-half).select_gt(q, one, q.select_gt(T::splat(1.5), one, T::zero()));
    let neg_cos = half.select_gt(q, T::splat(-1.5).select_gt(q, one, T::zero()), one);
    (
        neg_sin.select_gt(half, -s_, s_),
        neg_cos.select_gt(half, -c_, c_),
    )
}

/// fdlibm's kernels at the reduced argument y + ŷ, |y| ≤ π/4: (sin, cos) of quadrant 0.
#[inline(always)]
fn kernels<T: Real>(y: T, yy: T) -> (T, T) {
    let half = T::splat(0.5);
    let one = T::one();
    let z = y * y;
    // sin(y + yy), fdlibm __kernel_sin with the tail.
    let v = z * y;
    let rs = z.mul_add(
        z.mul_add(
            z.mul_add(z.mul_add(T::splat(S6), T::splat(S5)), T::splat(S4)),
            T::splat(S3),
        ),
        T::splat(S2),
    );
    let s = y - ((z * (half * yy - v * rs) - yy) - v * T::splat(S1));
    // cos(y + yy), fdlibm __kernel_cos.
    let zz = z * z;
    let rc_lo = z * z.mul_add(z.mul_add(T::splat(C3), T::splat(C2)), T::splat(C1));
    let rc_hi = z.mul_add(z.mul_add(T::splat(C6), T::splat(C5)), T::splat(C4));
    let rc = (zz * zz).mul_add(rc_hi, rc_lo);
    let hz = half * z;
    let wc = one - hz;
    let c = wc + (((one - wc) - hz) + (z * rc - y * yy));
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::{INV_PIO2, reduced, round, sin_cos};

    /// Distance in units in the last place of `want`, with ulp(0) taken as that of the
    /// smallest normal.
    fn ulps(got: f64, want: f64) -> f64 {
        let ulp = |v: f64| {
            let a = v.abs().max(f64::MIN_POSITIVE);
            f64::from_bits(a.to_bits() + 1) - a
        };
        (got - want).abs() / ulp(want)
    }

    fn worst_over(xs: impl Iterator<Item = f64>) -> (f64, f64) {
        let mut worst = (0.0, 0.0);
        for x in xs {
            let (s, c) = sin_cos(x);
            let (ws, wc) = x.sin_cos();
            let e = ulps(s, ws).max(ulps(c, wc));
            assert!(
                e <= 2.0,
                "x = {x:e}: ({s:e}, {c:e}) vs libm ({ws:e}, {wc:e}), {e} ulp"
            );
            if e > worst.0 {
                worst = (e, x);
            }
        }
        worst
    }

    /// xorshift64*, for reproducible arguments.
    fn stream(mut s: u64) -> impl FnMut() -> f64 {
        move || {
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            (s.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Within 2 ulp of libm for |x| ≤ 10⁴: uniform arguments, log-uniform magnitudes down to
    /// 10⁻³⁰⁰, and the doubles next to multiples of π/4 where the reduction cancels most and
    /// the quadrant flips.
    #[test]
    fn within_two_ulp_of_libm() {
        let mut u = stream(0x1234_5678_9abc_def1);
        let uniform = worst_over((0..200_000).map(|_| 2e4 * u() - 1e4));
        let mut u = stream(0x0fed_cba9_8765_4321);
        let log = worst_over((0..200_000).map(|_| {
            let sign = if u() < 0.5 { -1.0 } else { 1.0 };
            sign * 10f64.powf(-300.0 + 304.0 * u())
        }));
        let near = worst_over((-12_732..=12_732).flat_map(|k| {
            let a = f64::from(k) * core::f64::consts::FRAC_PI_4;
            let mut v = vec![a];
            let (mut lo, mut hi) = (a, a);
            for _ in 0..4 {
                lo = f64::from_bits(lo.to_bits().wrapping_sub(1));
                hi = f64::from_bits(hi.to_bits() + 1);
                v.extend([lo, hi]);
            }
            v.into_iter().filter(|x| x.abs() <= 1e4 && *x != 0.0)
        }));
        eprintln!(
            "worst ulp: uniform {:.3} at {:e}, log-uniform {:.3} at {:e}, near kπ/4 {:.3} at {:e}",
            uniform.0, uniform.1, log.0, log.1, near.0, near.1
        );
    }

    /// The small-angle path is the general one to the bit: signed zeros, subnormals,
    /// log-uniform magnitudes, and the doubles on either side of the first k = ±1.
    #[test]
    fn skipping_the_reduction_changes_no_bit() {
        let general = |x: f64| reduced(x, round(x * INV_PIO2));
        let same = |x: f64| {
            let (a, b) = (sin_cos(x), general(x));
            a.0.to_bits() == b.0.to_bits() && a.1.to_bits() == b.1.to_bits()
        };
        let mut u = stream(0x5eed_0fa1_15a1_e000);
        let mut xs = vec![0.0, -0.0, 5e-324, -5e-324, f64::MIN_POSITIVE];
        xs.extend((0..100_000).map(|_| {
            let sign = if u() < 0.5 { -1.0 } else { 1.0 };
            sign * 10f64.powf(-300.0 + 300.1 * u())
        }));
        // |x| ≈ π/4, where k turns from 0 to ±1, and its neighbours.
        let edge = 0.5 / INV_PIO2;
        let mut near = vec![edge, -edge];
        let (mut lo, mut hi) = (edge, edge);
        for _ in 0..64 {
            lo = f64::from_bits(lo.to_bits() - 1);
            hi = f64::from_bits(hi.to_bits() + 1);
            near.extend([lo, hi, -lo, -hi]);
        }
        xs.extend(near);
        let mut paths = [0, 0];
        for x in xs {
            assert!(same(x), "x = {x:e}");
            paths[usize::from(round(x * INV_PIO2) == 0.0)] += 1;
        }
        // Both paths were taken, the general one at least by the 128 doubles beyond ±edge.
        assert!(paths[0] >= 128 && paths[1] >= 99_000, "{paths:?}");
    }

    #[test]
    fn special_values() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan(), "{x}");
        }
        // Still a sine and a cosine well past the tested range.
        for x in [1e5, -3e5, 1e6] {
            let (s, c) = sin_cos(x);
            let (ws, wc) = x.sin_cos();
            assert!((s - ws).abs() < 1e-12 && (c - wc).abs() < 1e-12, "{x}");
        }
    }
}

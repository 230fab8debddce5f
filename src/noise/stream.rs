//! The random streams behind the noise sources, and the generator a campaign chooses.
//!
//! # Two generators
//! - [`Generator::Chacha8`] (the default): ChaCha8 from `rand_chacha`, keyed by
//!   [`stream_for`], and `rand_distr`'s ziggurat for N(0, 1). Each lane of
//!   a vector of runs draws from its stream one scalar value at a time.
//! - [`Generator::Mrg32k3a`]: L'Ecuyer's combined multiple-recursive generator MRG32k3a
//!   (L'Ecuyer 1999, "Good parameters and implementations for combined multiple recursive
//!   random number generators", Operations Research 47(1)), in the double-precision form of
//!   that paper, and the Box–Muller transform for N(0, 1). Every step is an IEEE `f64`
//!   operation that the lane types have, so 4 or 8 runs draw in lock-step, one vector
//!   instruction for all, and each lane still gets the bits its run gets alone.
//!
//! The second exists for speed: the ziggurat's rejection branch and ChaCha's buffered
//! words are scalar, and they are about half of what noise adds to a run on the vector
//! paths. The two give
//! different realisations of the same statistics; a campaign chooses one with
//! `[noise] generator = "chacha8" | "mrg32k3a"`, and rows of one campaign never mix them.
//!
//! # MRG32k3a in doubles
//! Two recurrences, each of order 3, on integers held exactly in `f64`:
//! `x₁,ₙ = (1403580·x₁,ₙ₋₂ − 810728·x₁,ₙ₋₃) mod m₁`, `m₁ = 2³² − 209`;
//! `x₂,ₙ = (527612·x₂,ₙ₋₁ − 1370589·x₂,ₙ₋₃) mod m₂`, `m₂ = 2³² − 22853`;
//! output `kₙ = (x₁,ₙ − x₂,ₙ) mod m₁`, with `m₁` in place of 0, so `kₙ ∈ [1, m₁]`, and the
//! uniform `kₙ/(m₁ + 1)`. Every product is below 2⁵³ and so exact; the reduction takes
//! the nearest integer to the rounded quotient and corrects a negative remainder. The
//! period is about 2¹⁹¹ and the generator passes TestU01's BigCrush.
//!
//! # Seeding
//! A source's six state words come from SplitMix64 (see [`Mrg32k3a::for_source`]): the
//! (campaign seed, noise seed, side, source id) words are absorbed into one 64-bit value,
//! and its next six SplitMix64 outputs, reduced to `[1, m − 1]`, are the state. Streams of
//! one campaign start at independent points of a 2¹⁹¹ cycle, so their overlap is
//! negligible for any campaign size.
//!
//! # Box–Muller
//! Three outputs make two normals: `u = (k₁ − 1 + k₂/(m₁ + 1))/m₁ ∈ (0, 1]`, resolved to
//! about 2⁻⁶⁴ near 0 so that the radius `r = √(−2 ln u)` reaches 9.4σ; an angle
//! `θ = 2π·k₃/(m₁ + 1) − π/4`; then `(r cos θ, r sin θ)`. `ln` and `sin`/`cos` are written
//! here in lane arithmetic (exact power-of-two and quarter-turn reductions, then series
//! truncated below 2⁻⁵³), because libm's are scalar. The normals of a pair are used in
//! turn.

use super::generator::{Side, splitmix64, stream_for};
use crate::real::Real;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Which random generator drives a campaign's noise sources.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Generator {
    /// ChaCha8 and the ziggurat (`rand_chacha`, `rand_distr`): the default, and the streams
    /// of every dataset written before `mrg32k3a` existed.
    #[default]
    Chacha8,
    /// MRG32k3a and Box–Muller in lane arithmetic, every lane in one vector operation: a
    /// different realisation of the same statistics, faster on the AVX-512 path and slower
    /// on the scalar one (`BENCHMARKS.md`).
    Mrg32k3a,
}

impl Generator {
    /// The name a campaign file uses.
    pub fn name(self) -> &'static str {
        match self {
            Generator::Chacha8 => "chacha8",
            Generator::Mrg32k3a => "mrg32k3a",
        }
    }
}

/// m₁ = 2³² − 209.
const M1: f64 = 4_294_967_087.0;
/// m₂ = 2³² − 22853.
const M2: f64 = 4_294_944_443.0;
const A12: f64 = 1_403_580.0;
const A13N: f64 = 810_728.0;
const A21: f64 = 527_612.0;
const A23N: f64 = 1_370_589.0;
/// 1/(m₁ + 1): the uniform of output k is `k·NORM ∈ (0, 1)`.
const NORM: f64 = 1.0 / (M1 + 1.0);
const INV_M1: f64 = 1.0 / M1;
const INV_M2: f64 = 1.0 / M2;

/// 1.5·2⁵²: `(x + ROUND) − ROUND` is `x` rounded to the nearest integer for `|x| < 2⁵¹`.
const ROUND: f64 = 6_755_399_441_055_744.0;

/// `p mod m` for an integer-valued `p` with `|p| < 2⁵³` and `|p/m| < 2²¹`, exactly.
///
/// `k` is the rounded quotient rounded to an integer, within ½ + 2⁻³⁰ of `p/m`; `k·m` and
/// `p − k·m` are integers below 2⁵³ and exact, and `p − k·m` lies in `(−m, m)`, so one
/// correction puts it in `[0, m)`.
#[inline(always)]
fn reduce<T: Real>(p: T, m: f64, inv_m: f64) -> T {
    let m_t = T::splat(m);
    let round = T::splat(ROUND);
    let k = (p * T::splat(inv_m) + round) - round;
    // Exact whether fused or not; fused, it is one instruction.
    let r = (-k).mul_add(m_t, p);
    T::zero().select_gt(r, r + m_t, r)
}

/// One component's step: `x_n = (a·x_{n−3+lag} − b·x_{n−3}) mod m` (`lag` 1 for the first
/// component's x_{n−2}, 2 for the second's x_{n−1}), shifted into the state and returned.
#[inline(always)]
fn advance<T: Real>(s: &mut [T; 3], a: f64, lag: usize, b: f64, m: f64, inv_m: f64) -> T {
    // Both products and their difference are exact integers, fused or not.
    let x = reduce(T::splat(a).mul_add(s[lag], -(T::splat(b) * s[0])), m, inv_m);
    *s = [s[1], s[2], x];
    x
}

/// The state of one MRG32k3a stream per lane: `(x₁,ₙ₋₃, x₁,ₙ₋₂, x₁,ₙ₋₁)` and the same for
/// the second component, integers held in `f64`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mrg32k3a<T: Real> {
    s1: [T; 3],
    s2: [T; 3],
}

impl Mrg32k3a<f64> {
    /// A stream from its six state words: `s1` in `[0, m₁)` and `s2` in `[0, m₂)`, neither
    /// all zero, or `None`.
    pub fn from_state(s1: [u32; 3], s2: [u32; 3]) -> Option<Self> {
        let ok = |s: &[u32; 3], m: f64| s.iter().all(|&x| f64::from(x) < m) && s != &[0; 3];
        (ok(&s1, M1) && ok(&s2, M2)).then(|| Mrg32k3a {
            s1: s1.map(f64::from),
            s2: s2.map(f64::from),
        })
    }

    /// The stream of one noise source, from (campaign seed, noise seed, source id, side).
    ///
    /// Portable by construction: `h = 0x6D72_6733_326B_3361` (ASCII "mrg32k3a"); for each
    /// word `w` of `[campaign_seed, noise_seed, side << 32 | source_id]` (side 0 for the
    /// prototype, 1 for the model), `h ← splitmix64(h ^ w)` (one SplitMix64 output from that
    /// state). Then six further SplitMix64 outputs `z` from state `h` give
    /// `x₁ = z mod (m₁ − 1) + 1` three times and `x₂ = z mod (m₂ − 1) + 1` three times, in
    /// the order `x₁,ₙ₋₃, x₁,ₙ₋₂, x₁,ₙ₋₁, x₂,ₙ₋₃, …`.
    pub fn for_source(campaign_seed: u64, noise_seed: u64, source_id: u32, side: Side) -> Self {
        let side_bit: u64 = match side {
            Side::Prototype => 0,
            Side::Model => 1,
        };
        let mut h: u64 = 0x6D72_6733_326B_3361;
        for w in [
            campaign_seed,
            noise_seed,
            side_bit << 32 | u64::from(source_id),
        ] {
            let mut state = h ^ w;
            h = splitmix64(&mut state);
        }
        let mut state = h;
        let mut word = |m: f64| (splitmix64(&mut state) % (m as u64 - 1) + 1) as f64;
        let s1 = [word(M1), word(M1), word(M1)];
        let s2 = [word(M2), word(M2), word(M2)];
        Mrg32k3a { s1, s2 }
    }

    /// The state words, `(s1, s2)`, for tests and for resuming elsewhere.
    pub fn state(&self) -> ([u32; 3], [u32; 3]) {
        (self.s1.map(|x| x as u32), self.s2.map(|x| x as u32))
    }
}

impl<T: Real> Mrg32k3a<T> {
    /// Lane `l` runs `streams[l]`.
    ///
    /// # Panics
    /// If `streams.len()` is not `T::LANES`.
    pub fn from_lanes(streams: &[Mrg32k3a<f64>]) -> Self {
        assert_eq!(streams.len(), T::LANES, "one stream per lane");
        let s1 = core::array::from_fn(|i| T::from_fn(|l| streams[l].s1[i]));
        let s2 = core::array::from_fn(|i| T::from_fn(|l| streams[l].s2[i]));
        Mrg32k3a { s1, s2 }
    }

    /// The next output `k ∈ [1, m₁]`, an integer in `f64`.
    #[inline(always)]
    pub fn next_int(&mut self) -> T {
        let p1 = advance(&mut self.s1, A12, 1, A13N, M1, INV_M1);
        let p2 = advance(&mut self.s2, A21, 2, A23N, M2, INV_M2);
        let d = p1 - p2;
        p1.select_gt(p2, d, d + T::splat(M1))
    }

    /// The next uniform `k/(m₁ + 1) ∈ (0, 1)`, as L'Ecuyer's `MRG32k3a()` returns it.
    #[inline(always)]
    pub fn next_u01(&mut self) -> T {
        self.next_int() * T::splat(NORM)
    }
}

/// Exact powers of two for the range reduction of [`ln_unit`]: `(k, 2⁻ᵏ, 2ᵏ)`.
const LN_STEPS: [(f64, f64, f64); 6] = {
    let mut out = [(0.0, 0.0, 0.0); 6];
    let mut i = 0;
    while i < 6 {
        let k = 32 >> i;
        let p = (1u64 << k) as f64;
        out[i] = (k as f64, 1.0 / p, p);
        i += 1;
    }
    out
};

/// `2/(2n + 1)` for n = 10 down to 0: `ln m = s·Σ 2 s²ⁿ/(2n + 1)`, `s = (m − 1)/(m + 1)`.
const ATANH: [f64; 11] = {
    let mut out = [0.0; 11];
    let mut i = 0;
    while i < 11 {
        out[i] = 2.0 / (2 * (10 - i) + 1) as f64;
        i += 1;
    }
    out
};

/// Natural logarithm of `u ∈ (2⁻⁶⁴, 1 + 2⁻⁵²]`, lane-wise.
///
/// `u = m·2⁻ᵉ` with `m ∈ [√½, √2)` by exact scalings (binary search on the exponent,
/// then one doubling), and `ln m = 2 atanh s` by its series to s²¹: `|s| ≤ 0.172`, so the
/// first omitted term is below 2⁻⁵⁹ of the result. The result is within a few ulp of the
/// true logarithm (checked against libm in the tests).
#[inline(always)]
pub(crate) fn ln_unit<T: Real>(u: T) -> T {
    let mut m = u;
    let mut e = T::zero();
    for (k, below, scale) in LN_STEPS {
        let lim = T::splat(below);
        e = lim.select_gt(m, e + T::splat(k), e);
        m = lim.select_gt(m, m * T::splat(scale), m);
    }
    let one = T::one();
    let half_root = T::splat(core::f64::consts::FRAC_1_SQRT_2);
    e = half_root.select_gt(m, e + one, e);
    m = half_root.select_gt(m, m + m, m);
    let s = (m - one) / (m + one);
    let z = s * s;
    let mut q = T::splat(ATANH[0]);
    for c in &ATANH[1..] {
        q = q.mul_add(z, T::splat(*c));
    }
    (-e).mul_add(T::splat(core::f64::consts::LN_2), s * q)
}

/// `1/n!` for the sine's odd n = 15 down to 3, signed: `sin β = β·(1 + β²·(−1/3! + …))`.
const SIN: [f64; 7] = [
    -1.0 / 1_307_674_368_000.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 39_916_800.0,
    1.0 / 362_880.0,
    -1.0 / 5_040.0,
    1.0 / 120.0,
    -1.0 / 6.0,
];
/// `1/n!` for the cosine's even n = 16 down to 2, signed.
const COS: [f64; 8] = [
    1.0 / 20_922_789_888_000.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 479_001_600.0,
    -1.0 / 3_628_800.0,
    1.0 / 40_320.0,
    -1.0 / 720.0,
    1.0 / 24.0,
    -1.0 / 2.0,
];

/// `(cos θ, sin θ)` of `θ = 2π·v − π/4` for `v ∈ [0, 1)`, lane-wise.
///
/// `4v = q + f` exactly, with the quarter turn `q ∈ {0, 1, 2, 3}` and `f ∈ [0, 1)`; the
/// angle within the quarter is `β = (f − ½)·π/2 ∈ [−π/4, π/4)`, where the Taylor series to
/// β¹⁵ (sine) and β¹⁶ (cosine) leave less than 2⁻⁵³ of truncation; `q` then turns
/// `(cos β, sin β)` by q·90° with sign flips and a swap.
#[inline(always)]
pub(crate) fn cos_sin_turn<T: Real>(v: T) -> (T, T) {
    let one = T::one();
    let half = T::splat(0.5);
    let w = v * T::splat(4.0);
    let q = w.floor();
    let f = w - q;
    let b = (f - half) * T::splat(core::f64::consts::FRAC_PI_2);
    let z = b * b;
    let mut ps = T::splat(SIN[0]);
    for c in &SIN[1..] {
        ps = ps.mul_add(z, T::splat(*c));
    }
    let sin = b.mul_add(z * ps, b);
    let mut pc = T::splat(COS[0]);
    for c in &COS[1..] {
        pc = pc.mul_add(z, T::splat(*c));
    }
    let cos = z.mul_add(pc, one);
    // q = 2·h + o with h, o ∈ {0, 1}: o turns by 90°, h by 180°.
    let h = (q * half).floor();
    let o = q - (h + h);
    let c1 = o.select_gt(half, -sin, cos);
    let s1 = o.select_gt(half, cos, sin);
    let sign = one - (h + h);
    (c1 * sign, s1 * sign)
}

/// Box–Muller pairs computed together: [`MrgNormal`] fills `2·BATCH` normals at a time.
///
/// One pair is a chain of about 150 dependent operations, with a division and a square
/// root in it; two side by side let the core overlap them (four were slower on AVX-512,
/// likely from register pressure; `BENCHMARKS.md`). The values and their order are those
/// of one pair at a time.
const BATCH: usize = 2;

/// Two N(0, 1) values from three consecutive outputs `k1, k2, k3` (see the module docs).
#[inline(always)]
fn box_muller<T: Real>(k1: T, k2: T, k3: T) -> (T, T) {
    let one = T::one();
    // (k₁ − 1 + k₂/(m₁ + 1))/m₁ ∈ (0, 1]: the rounding may reach 1 + 2⁻⁵², hence the max.
    let u = (k1 - one + k2 * T::splat(NORM)) * T::splat(INV_M1);
    let r = (T::splat(-2.0) * ln_unit(u)).max(T::zero()).sqrt();
    let (c, s) = cos_sin_turn(k3 * T::splat(NORM));
    (r * c, r * s)
}

/// The next `BATCH` pairs of `mrg`, in stream order: `[z₀, z₁]` of the first pair, then
/// the second, and so on.
#[inline(always)]
fn box_muller_batch<T: Real>(mrg: &mut Mrg32k3a<T>) -> [T; 2 * BATCH] {
    let mut k = [[T::zero(); BATCH]; 3];
    for b in 0..BATCH {
        for kj in &mut k {
            kj[b] = mrg.next_int();
        }
    }
    let (c, s) = box_muller(Wide(k[0]), Wide(k[1]), Wide(k[2]));
    core::array::from_fn(|i| if i % 2 == 0 { c.0[i / 2] } else { s.0[i / 2] })
}

/// N(0, 1) draws from MRG32k3a by Box–Muller, one per call: the first of each pair, then
/// the second.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MrgNormal<T: Real> {
    mrg: Mrg32k3a<T>,
    /// Normals computed ahead, used from `next`.
    ahead: [T; 2 * BATCH],
    /// How many of `ahead` have been drawn.
    used: usize,
}

impl<T: Real> MrgNormal<T> {
    /// Normals from `mrg`.
    pub fn new(mrg: Mrg32k3a<T>) -> Self {
        MrgNormal {
            mrg,
            ahead: [T::zero(); 2 * BATCH],
            used: 2 * BATCH,
        }
    }

    /// Lane `l` continues `normals[l]`; all must have drawn equally many values.
    ///
    /// # Panics
    /// If `normals.len()` is not `T::LANES`, or the streams are at different points of
    /// their batches.
    pub fn from_lanes(normals: &[MrgNormal<f64>]) -> Self {
        let streams: Vec<Mrg32k3a<f64>> = normals.iter().map(|n| n.mrg).collect();
        let used = normals[0].used;
        assert!(
            normals.iter().all(|n| n.used == used),
            "lanes must be at the same point of a batch of normals"
        );
        MrgNormal {
            mrg: Mrg32k3a::from_lanes(&streams),
            ahead: core::array::from_fn(|i| T::from_fn(|l| normals[l].ahead[i])),
            used,
        }
    }

    /// The next N(0, 1) value of every lane.
    ///
    /// The batch is called directly, not passed in as a function: a function value is
    /// compiled outside the lane kernel's `#[target_feature]` context, and its lane
    /// operations become calls (ten times slower).
    #[inline(always)]
    pub fn sample(&mut self) -> T {
        if self.used == 2 * BATCH {
            self.ahead = box_muller_batch(&mut self.mrg);
            self.used = 0;
        }
        self.next_ahead()
    }

    /// The next of the values computed ahead.
    #[inline(always)]
    fn next_ahead(&mut self) -> T {
        self.used += 1;
        self.ahead[self.used - 1]
    }
}

impl MrgNormal<f64> {
    /// [`MrgNormal::sample`] for scalar code outside the lane kernels (a [`Stream`]): the
    /// batch is computed with hardware FMA and rounding where the CPU has them, the same
    /// bits as libm's `fma` and `floor` (both are exact or correctly rounded), which the
    /// baseline target would call one by one.
    #[inline]
    pub fn sample_scalar(&mut self) -> f64 {
        if self.used == 2 * BATCH {
            self.ahead = scalar_batch(&mut self.mrg);
            self.used = 0;
        }
        self.next_ahead()
    }
}

crate::real::fma_dispatch! {
    /// [`box_muller_batch`] on one stream, with FMA where detected.
    fn scalar_batch(mrg: &mut Mrg32k3a<f64>) -> [f64; 2 * BATCH] {
        box_muller_batch(mrg)
    }
}

/// `BATCH` values of `T` as one [`Real`]: each operation applied to each, in order, so that
/// a batch is bit for bit its values computed one at a time, and the core sees
/// independent work side by side.
#[derive(Clone, Copy, Debug)]
struct Wide<T>([T; BATCH]);

macro_rules! wide_binary {
    ($tr:ident, $f:ident, $tra:ident, $fa:ident) => {
        impl<T: Real> core::ops::$tr for Wide<T> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Wide(core::array::from_fn(|b| {
                    core::ops::$tr::$f(self.0[b], o.0[b])
                }))
            }
        }
        impl<T: Real> core::ops::$tra for Wide<T> {
            #[inline(always)]
            fn $fa(&mut self, o: Self) {
                *self = core::ops::$tr::$f(*self, o);
            }
        }
    };
}
wide_binary!(Add, add, AddAssign, add_assign);
wide_binary!(Sub, sub, SubAssign, sub_assign);
wide_binary!(Mul, mul, MulAssign, mul_assign);

impl<T: Real> core::ops::Div for Wide<T> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        Wide(core::array::from_fn(|b| self.0[b] / o.0[b]))
    }
}

impl<T: Real> core::ops::Neg for Wide<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Wide(self.0.map(|x| -x))
    }
}

impl<T: Real> Real for Wide<T> {
    const LANES: usize = T::LANES * BATCH;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Wide([T::splat(v); BATCH])
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Wide(self.0.map(T::abs))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Wide(core::array::from_fn(|b| self.0[b].max(o.0[b])))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Wide(core::array::from_fn(|b| self.0[b].min(o.0[b])))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Wide(self.0.map(T::sqrt))
    }
    #[inline(always)]
    fn floor(self) -> Self {
        Wide(self.0.map(T::floor))
    }
    #[inline(always)]
    fn mul_add(self, a: Self, c: Self) -> Self {
        Wide(core::array::from_fn(|b| self.0[b].mul_add(a.0[b], c.0[b])))
    }
    #[inline(always)]
    fn select_gt(self, o: Self, x: Self, y: Self) -> Self {
        Wide(core::array::from_fn(|b| {
            self.0[b].select_gt(o.0[b], x.0[b], y.0[b])
        }))
    }
    #[inline(always)]
    fn all_finite(self) -> bool {
        self.0.iter().all(|x| x.all_finite())
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i / T::LANES].lane(i % T::LANES)
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        Wide(core::array::from_fn(|b| {
            T::from_fn(|l| f(b * T::LANES + l))
        }))
    }
}

/// One noise source's random stream, of either [`Generator`].
#[derive(Clone, Debug)]
#[allow(
    clippy::large_enum_variant,
    reason = "a stream lives in place in its source and is drawn from every sample; a box \
              would add an indirection per draw to the default generator"
)]
pub enum Stream {
    /// ChaCha8 words, ziggurat normals.
    Chacha8(ChaCha8Rng),
    /// MRG32k3a, Box–Muller normals.
    Mrg32k3a(MrgNormal<f64>),
}

impl Stream {
    /// The stream of source `source_id` on `side` (the stream's side, after pairing).
    pub fn new(
        generator: Generator,
        campaign_seed: u64,
        noise_seed: u64,
        source_id: u32,
        side: Side,
    ) -> Self {
        match generator {
            Generator::Chacha8 => {
                Stream::Chacha8(stream_for(campaign_seed, noise_seed, source_id, side))
            }
            Generator::Mrg32k3a => Stream::Mrg32k3a(MrgNormal::new(Mrg32k3a::for_source(
                campaign_seed,
                noise_seed,
                source_id,
                side,
            ))),
        }
    }

    /// The next N(0, 1) draw.
    #[inline]
    pub fn next_normal(&mut self) -> f64 {
        match self {
            Stream::Chacha8(rng) => super::standard_normal(rng),
            Stream::Mrg32k3a(n) => n.sample_scalar(),
        }
    }
}

impl From<ChaCha8Rng> for Stream {
    fn from(rng: ChaCha8Rng) -> Self {
        Stream::Chacha8(rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// MRG32k3a in 64-bit integers, written from the recurrences and independent of the
    /// floating-point reduction.
    struct IntMrg {
        s1: [i64; 3],
        s2: [i64; 3],
    }

    impl IntMrg {
        fn next(&mut self) -> i64 {
            let (m1, m2) = (4_294_967_087_i64, 4_294_944_443_i64);
            let p1 = (1_403_580 * self.s1[1] - 810_728 * self.s1[0]).rem_euclid(m1);
            self.s1 = [self.s1[1], self.s1[2], p1];
            let p2 = (527_612 * self.s2[2] - 1_370_589 * self.s2[0]).rem_euclid(m2);
            self.s2 = [self.s2[1], self.s2[2], p2];
            if p1 > p2 { p1 - p2 } else { p1 - p2 + m1 }
        }
    }

    /// L'Ecuyer's reference seed (12345 in all six words) gives the published sequence
    /// 0.1270111220…, 0.3185275653…, 0.3091860155…, and the double-precision recurrence
    /// equals the integer one on a long run, including states near both moduli.
    #[test]
    fn doubles_reproduce_the_integer_recurrence() {
        let mut g = Mrg32k3a::from_state([12345; 3], [12345; 3]).unwrap();
        let first: Vec<f64> = (0..3).map(|_| g.next_u01()).collect();
        for (u, want) in first
            .iter()
            .zip([0.127_011_122_0, 0.318_527_565_3, 0.309_186_015_5])
        {
            assert!((u - want).abs() < 1e-10, "{u} vs {want}");
        }
        let seeds = [
            ([12345; 3], [12345; 3]),
            (
                [4_294_967_086, 4_294_967_086, 4_294_967_086],
                [4_294_944_442, 1, 0],
            ),
            ([1, 0, 0], [0, 0, 1]),
        ];
        for (s1, s2) in seeds {
            let mut g = Mrg32k3a::from_state(s1, s2).unwrap();
            let mut r = IntMrg {
                s1: s1.map(i64::from),
                s2: s2.map(i64::from),
            };
            for n in 0..200_000 {
                let (a, b) = (g.next_int(), r.next());
                assert_eq!(a, b as f64, "output {n} from {s1:?} {s2:?}");
                assert!((1.0..=M1).contains(&a));
            }
        }
        assert!(Mrg32k3a::from_state([0; 3], [1, 2, 3]).is_none());
        assert!(Mrg32k3a::from_state([1, 2, 3], [4_294_944_443, 0, 0]).is_none());
    }

    /// Streams are a function of their four keys alone, and distinct keys give distinct
    /// states.
    #[test]
    fn source_streams_depend_on_every_key() {
        let base = Mrg32k3a::for_source(7, 8, 0x0001_0003, Side::Prototype);
        assert_eq!(
            base,
            Mrg32k3a::for_source(7, 8, 0x0001_0003, Side::Prototype)
        );
        for other in [
            Mrg32k3a::for_source(6, 8, 0x0001_0003, Side::Prototype),
            Mrg32k3a::for_source(7, 9, 0x0001_0003, Side::Prototype),
            Mrg32k3a::for_source(7, 8, 0x0001_0004, Side::Prototype),
            Mrg32k3a::for_source(7, 8, 0x0001_0003, Side::Model),
        ] {
            assert_ne!(base.state(), other.state());
        }
        let (s1, s2) = base.state();
        assert!(Mrg32k3a::from_state(s1, s2).is_some());
    }

    /// `ln_unit` against libm over the whole range it serves, to a bound from its own
    /// error: about 12 roundings on a result of magnitude ≥ |ln m|, plus `e·ln 2`.
    #[test]
    fn ln_matches_libm() {
        let mut g = Mrg32k3a::for_source(1, 2, 3, Side::Prototype);
        let mut worst = 0.0_f64;
        let mut check = |u: f64| {
            let (got, want) = (ln_unit(u), u.ln());
            let err = (got - want).abs() / (want.abs().max(f64::MIN_POSITIVE) * f64::EPSILON);
            worst = worst.max(if want == 0.0 { got.abs() } else { err });
        };
        for _ in 0..200_000 {
            let (k1, k2) = (g.next_int(), g.next_u01());
            check((k1 - 1.0 + k2) * INV_M1);
        }
        for p in 1..64 {
            let x = 2f64.powi(-p);
            for u in [
                x,
                x * 1.5,
                x * core::f64::consts::FRAC_1_SQRT_2,
                x * 0.999_999,
            ] {
                check(u);
            }
        }
        check(1.0);
        check(1.0 - f64::EPSILON / 2.0);
        assert!(worst <= 4.0, "ln error {worst} ulp");
        assert_eq!(ln_unit(1.0_f64), 0.0);
        assert!(ln_unit(1.0 + f64::EPSILON) >= 0.0);
    }

    /// The quarter-turn sine and cosine against libm at `θ = 2πv − π/4`.
    #[test]
    fn cos_sin_match_libm() {
        let mut worst = 0.0_f64;
        for i in 0..100_000 {
            let v = (i as f64 + 0.37) / 100_000.0;
            let (c, s) = cos_sin_turn(v);
            let th = 2.0 * core::f64::consts::PI * v - core::f64::consts::FRAC_PI_4;
            // θ itself carries the rounding of 2πv, |θ| ≤ 2π, into both.
            worst = worst.max((c - th.cos()).abs()).max((s - th.sin()).abs());
            assert!((c * c + s * s - 1.0).abs() < 4.0 * f64::EPSILON);
        }
        assert!(worst < 8.0 * f64::EPSILON, "sin/cos error {worst}");
    }

    /// A million Box–Muller normals have the moments of N(0, 1) within five standard
    /// errors, the tail mass beyond 3σ, and the distribution of the ziggurat's normals
    /// (two-sample Kolmogorov–Smirnov).
    #[test]
    fn normals_have_the_normal_distribution() {
        let n = 1_000_000usize;
        let mut g = MrgNormal::new(Mrg32k3a::for_source(11, 12, 13, Side::Model));
        let mut z: Vec<f64> = (0..n).map(|_| g.sample()).collect();
        let nf = n as f64;
        let mean = z.iter().sum::<f64>() / nf;
        let m2 = z.iter().map(|x| x * x).sum::<f64>() / nf;
        let m3 = z.iter().map(|x| x.powi(3)).sum::<f64>() / nf;
        let m4 = z.iter().map(|x| x.powi(4)).sum::<f64>() / nf;
        // Standard errors of the sample moments of N(0, 1): √(Var xᵏ / n), with
        // Var x = 1, Var x² = 2, Var x³ = 15, Var x⁴ = 96.
        let se = |v: f64| 5.0 * (v / nf).sqrt();
        assert!(mean.abs() < se(1.0), "mean {mean}");
        assert!((m2 - 1.0).abs() < se(2.0), "variance {m2}");
        assert!(m3.abs() < se(15.0), "third moment {m3}");
        assert!((m4 - 3.0).abs() < se(96.0), "fourth moment {m4}");
        // P(|z| > 3) = 0.002699796; binomial standard error over n draws.
        let p3 = 0.002_699_796;
        let tail = z.iter().filter(|x| x.abs() > 3.0).count() as f64 / nf;
        assert!(
            (tail - p3).abs() < 5.0 * (p3 * (1.0 - p3) / nf).sqrt(),
            "tail {tail}"
        );
        // Two-sample Kolmogorov–Smirnov against rand_distr's ziggurat normals: with n draws
        // each, D·√(n/2) exceeds 1.95 with probability 0.001.
        let mut rng = stream_for(11, 12, 13, Side::Model);
        let mut w: Vec<f64> = (0..n)
            .map(|_| super::super::standard_normal(&mut rng))
            .collect();
        z.sort_by(f64::total_cmp);
        w.sort_by(f64::total_cmp);
        let (mut i, mut j, mut d) = (0usize, 0usize, 0.0_f64);
        while i < n && j < n {
            if z[i] <= w[j] {
                i += 1;
            } else {
                j += 1;
            }
            d = d.max((i as f64 - j as f64).abs() / nf);
        }
        assert!(
            d * (nf / 2.0).sqrt() < 1.95,
            "KS statistic {}",
            d * (nf / 2.0).sqrt()
        );
    }

    /// Lanes of streams give, lane by lane, the bits of each stream alone.
    #[test]
    fn lanes_draw_what_each_stream_draws_alone() {
        fn check<T: Real>() {
            let streams: Vec<MrgNormal<f64>> = (0..T::LANES as u32)
                .map(|l| MrgNormal::new(Mrg32k3a::for_source(3, 4, l, Side::Prototype)))
                .collect();
            let mut alone = streams.clone();
            let mut lanes = MrgNormal::<T>::from_lanes(&streams);
            for _ in 0..10_000 {
                let v = lanes.sample();
                for (l, s) in alone.iter_mut().enumerate() {
                    assert_eq!(v.lane(l).to_bits(), s.sample().to_bits());
                }
            }
        }
        check::<f64>();
        // The dispatched scalar form gives the same bits.
        let mut a = MrgNormal::new(Mrg32k3a::for_source(5, 6, 7, Side::Model));
        let mut b = a;
        for _ in 0..10_000 {
            assert_eq!(a.sample().to_bits(), b.sample_scalar().to_bits());
        }
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                // SAFETY: AVX2 and FMA were detected just above.
                unsafe { avx2(check::<crate::real::simd::F64x4>) };
            }
            if is_x86_feature_detected!("avx512f") {
                // SAFETY: AVX-512F was detected just above.
                unsafe { avx512(check::<crate::real::simd::F64x8>) };
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn avx2(f: fn()) {
        f()
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn avx512(f: fn()) {
        f()
    }
}

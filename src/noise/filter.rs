//! The digital shaping filters: design from a [`NoiseShape`], and the per-sample kernel.
//!
//! The generator feeds unit white noise `w[n] ~ N(0, 1)` through a cascade of sections
//! `H(z) = g · Π Hᵢ(z)` and multiplies by `σ = A·√(fs/2)` (see [`super`]), so the output
//! has the one-sided PSD `A²·|H(e^{j2πf/fs})|²`. The design makes `|H(e^{j2πf/fs})|` equal
//! the shape's gain `g(f)` of [`NoiseShape::gain`].
//!
//! # Design: matched pole-zero mapping
//! Each analog section is mapped by sending every pole and zero `s = −2π·f_c` to
//! `z = exp(−2π·f_c/fs)` (complex ones likewise), and then setting the section's gain so
//! that the digital magnitude equals the analog one at a calibration frequency (the
//! section's corner). This was chosen over the bilinear transform with pre-warping
//! because:
//! - both put the corner exactly where declared, but the bilinear transform also puts
//!   a zero at the Nyquist frequency for every low-pass pole, which pulls the ASD down by
//!   3.3 % at fs/10 against 1.7 % too high for the matched design;
//! - the f² rise of the LISA shape has no poles, and the bilinear image of a double
//!   zero at infinity is a double pole at z = −1; its matched image is a plain FIR section;
//! - the coefficients depend only on `f_c/fs`, which the scaling laws leave unchanged,
//!   so the prototype and its model share one digital filter (see [`super::generator`]).
//!
//! The digital response follows the analog one to about 1 % up to fs/20 and 3 % up to
//! fs/10; above, every design departs from an analog shape as the Nyquist frequency nears.
//!
//! # Sections per shape
//! - lowpass `ωc/(s + ωc)` → `K/(1 − p z⁻¹)`, `p = e^{−ωc T}`.
//! - highpass `s/(s + ωc)` → `K(1 − z⁻¹)/(1 − p z⁻¹)` (the zero at s = 0 maps to z = 1).
//! - sections: one of the two above per section.
//! - powerlaw: a PSD ∝ 1/f^α is an ASD ∝ f^(−a), `a = α/2`. A first-order pole-zero pair
//!   `(s + ωz)/(s + ωp)` with `ωz = ωp·rᵃ` steps the log-magnitude down by `a·ln r` across
//!   one interval of ratio `r`; a cascade of such pairs, one per interval of a geometric
//!   grid, approximates the slope −a (the pole-zero ladder of Keshner 1982 and of Corsini
//!   & Saletti 1988, reviewed by Kasdin 1995 beside fractional differencing). The grid
//!   spans `band_hz` widened by [`POWERLAW_GUARD`] on each side, 2 intervals per decade,
//!   each pair centred in its interval: pole at `f_k·r^((1−a)/2)`, zero at
//!   `f_k·r^((1+a)/2)`. Ripple and edge rounding together stay
//!   within 0.7 % (0.06 dB) of the declared power law across the band, for every α
//!   (measured in the tests); without the guard, the edge corners still bend it by 5 % a
//!   factor 3 inside the band at α = 2. For α = 2 the pairs cancel (to rounding) into one
//!   pole and one zero at the ends of the grid, the regularised integrator. The overall
//!   gain is set so that the ASD at the geometric centre of the band is exact.
//! - lisa: a shelf `(s + ω1)/(s + ω0)` (high-frequency gain 1, DC gain `f1/f0`) for the 1/f
//!   rise, regularised by the pole at `f0 = reg_hz` well below the band; times
//!   `(s² + √2·ω2·s + ω2²)/ω2²`, whose squared magnitude is exactly `1 + (f/f2)⁴` (the
//!   Butterworth polynomial), mapped to the FIR section `K(1 − 2ρ cos θ z⁻¹ + ρ² z⁻²)`,
//!   `ρ e^{±jθ} = exp(ω2·T·e^{±j3π/4})`.
//!
//! [`POWERLAW_GUARD`]: super::shape::POWERLAW_GUARD

use rustfft::num_complex::Complex;

use super::NoiseError;
use super::shape::{LISA_DEFAULT_REG_FRACTION, NoiseShape, POWERLAW_GUARD, SectionKind};
use crate::real::Real;

/// Power-law grid density: intervals per decade of the guarded band.
const POWERLAW_SECTIONS_PER_DECADE: f64 = 2.0;

/// One second-order section `(b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²)`; first-order
/// sections have `b2 = a2 = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    /// Numerator `[b0, b1, b2]`.
    pub b: [f64; 3],
    /// Denominator `[a1, a2]` (a0 = 1).
    pub a: [f64; 2],
}

impl Biquad {
    /// The complex response at `z⁻¹ = e^{−jω}`, `ω = 2π f/fs` in rad/sample.
    fn response(&self, omega: f64) -> Complex<f64> {
        let q = Complex::from_polar(1.0, -omega);
        let num = self.b[0] + q * (self.b[1] + q * self.b[2]);
        let den = 1.0 + q * (self.a[0] + q * self.a[1]);
        num / den
    }

    /// `K(1 − z z⁻¹)/(1 − p z⁻¹)` with `K = 1`: a real zero and a real pole.
    fn zero_pole(zero: f64, pole: f64) -> Self {
        Biquad {
            b: [1.0, -zero, 0.0],
            a: [-pole, 0.0],
        }
    }

    /// Scales the numerator so that `|H(e^{jω})| = target` at `omega`.
    fn calibrated(mut self, omega: f64, target: f64) -> Self {
        let k = target / self.response(omega).norm();
        for b in &mut self.b {
            *b *= k;
        }
        self
    }
}

/// `exp(−2π·f/fs)`: the matched image of a real pole or zero at `s = −2π f`.
fn matched(f_hz: f64, fs_hz: f64) -> f64 {
    (-2.0 * core::f64::consts::PI * f_hz / fs_hz).exp()
}

/// The digital IIR cascade realising a [`NoiseShape`] at one noise sample rate.
///
/// Its coefficients depend on the shape's frequencies only through their ratios to
/// `fs_hz`. Immutable once designed; a [`NoiseGenerator`] holds the running state.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapingFilter {
    sections: Vec<Biquad>,
    gain: f64,
    fs_hz: f64,
}

impl ShapingFilter {
    /// Designs the cascade for `shape` at the noise sample rate `fs_hz` (Hz), after
    /// validating the shape against it.
    pub fn design(shape: &NoiseShape, fs_hz: f64) -> Result<Self, NoiseError> {
        shape.validate(fs_hz)?;
        let tau = 2.0 * core::f64::consts::PI;
        let omega = |f_hz: f64| tau * f_hz / fs_hz;
        let first_order = |kind: SectionKind, fc: f64| {
            let p = matched(fc, fs_hz);
            let raw = match kind {
                SectionKind::Lowpass => Biquad {
                    b: [1.0, 0.0, 0.0],
                    a: [-p, 0.0],
                },
                SectionKind::Highpass => Biquad::zero_pole(1.0, p),
            };
            // Both analog sections have |H| = 1/√2 at their corner.
            raw.calibrated(omega(fc), core::f64::consts::FRAC_1_SQRT_2)
        };
        let mut gain = 1.0;
        let sections = match shape {
            NoiseShape::White {} => Vec::new(),
            NoiseShape::Lowpass { corner_hz } => {
                vec![first_order(SectionKind::Lowpass, *corner_hz)]
            }
            NoiseShape::Highpass { corner_hz } => {
                vec![first_order(SectionKind::Highpass, *corner_hz)]
            }
            NoiseShape::Sections { sections } => sections
                .iter()
                .map(|s| first_order(s.kind, s.corner_hz))
                .collect(),
            NoiseShape::Powerlaw { alpha, band_hz } => {
                let a = 0.5 * alpha;
                let [lo, hi] = *band_hz;
                if a == 0.0 {
                    Vec::new()
                } else {
                    let (g_lo, g_hi) = (lo / POWERLAW_GUARD, hi * POWERLAW_GUARD);
                    let decades = (g_hi / g_lo).log10();
                    let n = (POWERLAW_SECTIONS_PER_DECADE * decades - 1e-9)
                        .ceil()
                        .max(1.0);
                    let r = (g_hi / g_lo).powf(1.0 / n);
                    let sections: Vec<Biquad> = (0..n as usize)
                        .map(|k| {
                            let f_k = g_lo * r.powi(k as i32);
                            let fp = f_k * r.powf(0.5 * (1.0 - a));
                            let fz = f_k * r.powf(0.5 * (1.0 + a));
                            // Unit gain at DC; the overall gain is set below.
                            Biquad::zero_pole(matched(fz, fs_hz), matched(fp, fs_hz))
                                .calibrated(0.0, 1.0)
                        })
                        .collect();
                    let f_ref = (lo * hi).sqrt();
                    let h = cascade_response(&sections, omega(f_ref)).norm();
                    gain = shape.gain(f_ref) / h;
                    sections
                }
            }
            NoiseShape::Lisa {
                f1_hz,
                f2_hz,
                reg_hz,
            } => {
                let f0 = reg_hz.unwrap_or(f1_hz * LISA_DEFAULT_REG_FRACTION);
                // Shelf (s + ω1)/(s + ω0): at f1 its gain is √(2/(1 + (f0/f1)²)).
                let shelf = Biquad::zero_pole(matched(*f1_hz, fs_hz), matched(f0, fs_hz))
                    .calibrated(omega(*f1_hz), (2.0 / (1.0 + (f0 / f1_hz).powi(2))).sqrt());
                // Zeros ω2·e^{±j3π/4}: z = exp(ω2 T (−1 ± j)/√2) = ρ e^{±jθ}.
                let x = omega(*f2_hz) * core::f64::consts::FRAC_1_SQRT_2;
                let rho = (-x).exp();
                let rise = Biquad {
                    b: [1.0, -2.0 * rho * x.cos(), rho * rho],
                    a: [0.0, 0.0],
                }
                // √(1 + (f/f2)⁴) = √2 at f2.
                .calibrated(omega(*f2_hz), core::f64::consts::SQRT_2);
                vec![shelf, rise]
            }
        };
        Ok(ShapingFilter {
            sections,
            gain,
            fs_hz,
        })
    }

    /// The magnitude `|H(e^{j2πf/fs})|` at `f_hz`: the generated ASD divided by the level.
    /// Compare with [`NoiseShape::gain`] to see the design error.
    pub fn response(&self, f_hz: f64) -> f64 {
        let omega = 2.0 * core::f64::consts::PI * f_hz / self.fs_hz;
        self.gain * cascade_response(&self.sections, omega).norm()
    }

    /// The sections, in the order the samples go through them.
    pub fn sections(&self) -> &[Biquad] {
        &self.sections
    }

    /// The overall gain applied after the sections (1 except for power laws).
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// The noise sample rate the filter was designed for, Hz.
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// The longest time constant of the cascade in seconds (0 for white noise).
    ///
    /// The generator starts at rest; its output is stationary after a few of these. A
    /// campaign that needs stationary noise from t = 0 discards that many samples first.
    pub fn settling_time_s(&self) -> f64 {
        self.sections
            .iter()
            .map(|s| {
                // Real poles only (a2 = 0 in every designed section): p = −a1.
                let p = -s.a[0];
                if p > 0.0 {
                    -1.0 / (p.ln() * self.fs_hz)
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max)
    }
}

fn cascade_response(sections: &[Biquad], omega: f64) -> Complex<f64> {
    sections
        .iter()
        .fold(Complex::new(1.0, 0.0), |h, s| h * s.response(omega))
}

/// The running state of a [`ShapingFilter`], advanced one sample at a time.
///
/// Generic over [`Real`] so that a lane of runs sharing one shape advances in lock-step;
/// each lane's white input comes from its own stream. Per sample it performs 4
/// multiplications and 4 additions per section plus one for the gain, in a fixed order
/// with no fused multiply-add, no allocation and no branch on a value: a lane type and
/// `f64` agree bit for bit.
///
/// The white standard deviation is applied after the sections, not before: two sources
/// that differ only in level (a prototype and its homologous model) then run the cascade
/// on identical numbers and differ by the final multiplication alone.
#[derive(Clone, Debug)]
pub struct NoiseGenerator<T: Real> {
    /// Per section `[b0, b1, b2, a1, a2]`.
    coef: Vec<[T; 5]>,
    /// Per section the transposed direct-form II state `[s1, s2]`.
    state: Vec<[T; 2]>,
    /// `σ · g`: the white-noise standard deviation times the design's overall gain.
    gain: T,
}

impl<T: Real> NoiseGenerator<T> {
    /// A generator at rest for `filter`, scaled so that unit white input gives the
    /// declared ASD: `sigma` is the white standard deviation `A·√(fs/2)`.
    pub fn new(filter: &ShapingFilter, sigma: f64) -> Self {
        NoiseGenerator {
            coef: filter
                .sections
                .iter()
                .map(|s| {
                    [
                        T::splat(s.b[0]),
                        T::splat(s.b[1]),
                        T::splat(s.b[2]),
                        T::splat(s.a[0]),
                        T::splat(s.a[1]),
                    ]
                })
                .collect(),
            state: vec![[T::zero(); 2]; filter.sections.len()],
            gain: T::splat(sigma * filter.gain),
        }
    }

    /// One generator advancing a scalar generator per lane: lane `l` computes exactly what
    /// `lanes[l]` would (the same operations in the same order), from its state.
    ///
    /// # Panics
    /// If `lanes` does not hold `T::LANES` generators with the same number of sections.
    pub fn from_lanes(lanes: &[NoiseGenerator<f64>]) -> Self {
        assert_eq!(lanes.len(), T::LANES, "one generator per lane");
        let n = lanes[0].coef.len();
        assert!(
            lanes.iter().all(|g| g.coef.len() == n),
            "lanes of one noise source must have the same number of sections"
        );
        NoiseGenerator {
            coef: (0..n)
                .map(|j| core::array::from_fn(|c| T::from_fn(|l| lanes[l].coef[j][c])))
                .collect(),
            state: (0..n)
                .map(|j| core::array::from_fn(|c| T::from_fn(|l| lanes[l].state[j][c])))
                .collect(),
            gain: T::from_fn(|l| lanes[l].gain),
        }
    }

    /// The number of sections of the cascade.
    pub fn sections(&self) -> usize {
        self.coef.len()
    }

    /// Advances one sample: `white` is a draw of N(0, 1), the result is in the source's
    /// units.
    #[inline(always)] // so that a lane type inherits the caller's instruction set
    pub fn next(&mut self, white: T) -> T {
        self.gain * self.cascade(white)
    }

    /// The sections alone: [`NoiseGenerator::next`] is `gain · cascade(white)`. Two
    /// generators of one filter fed the same numbers from rest give the same cascade
    /// outputs, whatever their gains (a prototype source and its homologous model).
    #[inline(always)]
    pub fn cascade(&mut self, white: T) -> T {
        let mut x = white;
        for (c, s) in self.coef.iter().zip(self.state.iter_mut()) {
            // Transposed direct form II: y = b0·x + s1; s1 ← b1·x − a1·y + s2; s2 ← b2·x − a2·y.
            let y = c[0] * x + s[0];
            s[0] = c[1] * x - c[3] * y + s[1];
            s[1] = c[2] * x - c[4] * y;
            x = y;
        }
        x
    }

    /// `σ · g`, the factor [`NoiseGenerator::next`] applies after the cascade.
    #[inline(always)]
    pub fn gain(&self) -> T {
        self.gain
    }

    /// Returns the state to rest (all zeros), as at construction.
    pub fn reset(&mut self) {
        for s in &mut self.state {
            *s = [T::zero(); 2];
        }
    }
}

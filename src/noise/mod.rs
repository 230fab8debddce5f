//! Thruster and sensor noise: declaration, streaming generation, pairing and verification.
//!
//! This module owns the path from a declared one-sided amplitude spectral density to a
//! stream of coloured samples, for the prototype and for its scaled ground model:
//!
//! 1. [`NoiseSpec`] (in [`shape`]) is what the campaign file declares: a level in
//!    units/√Hz and a [`NoiseShape`]. [`NoiseSpec::asd`] is the analytic target.
//! 2. [`ShapingFilter`] (in [`filter`]) is the digital IIR cascade realising a shape at a
//!    noise sample rate, and [`NoiseGenerator`] runs it one sample at a time, generic over
//!    [`crate::real::Real`] so that lanes of runs can share it.
//! 3. [`NoiseSource`] and [`NoisePair`] (in [`generator`]) own a random [`Stream`] each
//!    (in [`stream`]: ChaCha8 by default, or MRG32k3a, which lanes of runs draw in
//!    lock-step), derived from (campaign seed, run noise seed, source id, side), and
//!    pair prototype and model noise ([`Pairing`]) through the scale factors
//!    ([`NoiseScaling`]).
//! 4. [`welch_asd`] (in [`welch`]) estimates an ASD, for the tests and for reports.
//!
//! It must not know about the plant, the controller or files: the simulation asks a
//! source for its next sample at the noise sample rate and holds it as it sees fit.
//!
//! # The one-sided convention, and the factor √2
//! A one-sided ASD `A` (units/√Hz) puts all the variance on `0 ≤ f ≤ fs/2`:
//! `σ² = ∫₀^{fs/2} A² df = A²·fs/2`. White noise of ASD `A` sampled at `fs` is therefore a
//! sequence of independent draws of standard deviation `σ = A·√(fs/2)`. Using `A·√fs` (a
//! two-sided reading of a one-sided number) makes the noise √2 too loud; it is the classic
//! mistake, and `tests/it/noise/mod.rs` pins the convention.

pub mod filter;
pub mod generator;
pub mod shape;
pub mod stream;
pub mod welch;

pub use filter::{Biquad, NoiseGenerator, ShapingFilter};
pub use generator::{
    Channel, NoiseDecl, NoisePair, NoiseScaling, NoiseSource, Pairing, RunStreams, Side, SourceId,
    standard_normal, stream_for, white_sigma,
};
pub use shape::{NoiseShape, NoiseSpec, Section, SectionKind};
pub use stream::{Generator, Mrg32k3a, MrgNormal, Stream};
pub use welch::{welch_asd, welch_averages, welch_band_powers};

/// A campaign's noise: what to inject and how to measure it.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseConfig {
    /// The prototype's sources (the model's follow by the laws).
    pub decl: NoiseDecl,
    /// Prototype frequency bands (Hz) for the band-averaged ASD ratios.
    pub bands_hz: Vec<[f64; 2]>,
    /// Welch segment length, in control samples.
    pub welch_segment: usize,
}

/// Why a noise declaration cannot be generated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NoiseError {
    /// The level is negative or not finite.
    #[error(
        "noise level asd = {asd} is not a finite value ≥ 0; give a one-sided ASD in units/√Hz, or 0 to switch the source off"
    )]
    Level {
        /// The offending level, units/√Hz.
        asd: f64,
    },
    /// The noise sample rate is not a positive finite number.
    #[error("noise sample rate fs = {fs_hz} Hz must be finite and > 0")]
    SampleRate {
        /// The offending sample rate, Hz.
        fs_hz: f64,
    },
    /// A corner or band edge is zero, negative or not finite.
    #[error(
        "{shape} noise: {field} = {value_hz} Hz must be a finite frequency > 0; to drop this feature of the shape, choose another shape (e.g. shape = \"white\")"
    )]
    NonPositiveFrequency {
        /// The shape being validated.
        shape: &'static str,
        /// The field, as written in the campaign file.
        field: String,
        /// The offending value, Hz.
        value_hz: f64,
    },
    /// A corner or band edge lies at or above the Nyquist frequency of the noise rate.
    #[error(
        "{shape} noise: {field} = {value_hz} Hz is at or above the Nyquist frequency {nyquist} Hz of the noise sample rate {fs_hz} Hz; lower it, or raise the noise sample rate above {min_fs} Hz (the shape is faithful up to about fs/20)",
        nyquist = fs_hz / 2.0,
        min_fs = 2.0 * value_hz
    )]
    AboveNyquist {
        /// The shape being validated.
        shape: &'static str,
        /// The field, as written in the campaign file.
        field: String,
        /// The offending value, Hz.
        value_hz: f64,
        /// The noise sample rate, Hz.
        fs_hz: f64,
    },
    /// The power-law exponent is outside `[0, 2]`.
    #[error(
        "powerlaw noise: alpha = {alpha} is outside [0, 2]; steeper slopes are products of first-order sections (shape = \"sections\")"
    )]
    AlphaOutOfRange {
        /// The offending exponent.
        alpha: f64,
    },
    /// The power-law band is inverted or empty.
    #[error(
        "powerlaw noise: band_hz = [{lo_hz}, {hi_hz}] is inverted or empty; write it as [lo, hi] with lo < hi"
    )]
    BandInverted {
        /// The lower edge as given, Hz.
        lo_hz: f64,
        /// The upper edge as given, Hz.
        hi_hz: f64,
    },
    /// A `sections` shape lists no section.
    #[error(
        "sections noise: the list `sections` is empty; give at least one section, or use shape = \"white\""
    )]
    EmptySections,
    /// The LISA regularising corner is not below `f1_hz`.
    #[error(
        "lisa noise: reg_hz = {reg_hz} Hz must lie below f1_hz = {f1_hz} Hz; the 1/f rise is realised above 10·reg_hz, so choose reg_hz ≤ {suggest} Hz or omit it (default f1_hz/100)",
        suggest = f1_hz / 10.0
    )]
    RegularisationAboveF1 {
        /// The offending regularising corner, Hz.
        reg_hz: f64,
        /// The corner f1, Hz.
        f1_hz: f64,
    },
    /// A scale factor is not a positive finite number.
    #[error("noise scaling: {name} = {value} must be finite and > 0")]
    ScaleFactor {
        /// `lambda_q` or `lambda_t`.
        name: &'static str,
        /// The offending value.
        value: f64,
    },
}

//! How a campaign declares a noise source: a level and a spectral shape.
//!
//! The declaration is the analytic target. [`NoiseSpec::asd`] evaluates it, the filter
//! design in [`super::filter`] realises it, and the tests compare the two through a Welch
//! estimate. Nothing here knows about sample streams or random numbers.
//!
//! # Convention
//! Every level is a **one-sided amplitude spectral density** (ASD) in units/√Hz, where the
//! unit is the one of the noisy quantity (N for a thrust, m for a position sensor, rad for
//! the angle sensor). One-sided means the variance is the integral of ASD² over
//! `0 ≤ f ≤ fs/2`, with no mirror image at negative frequencies.

use serde::{Deserialize, Serialize};

use super::NoiseError;

/// How far the power-law realisation continues beyond each edge of `band_hz` (a factor in
/// frequency). One decade keeps the in-band slope within 1 % of the declared one; with no
/// guard the corners at the edges would bend the slope by up to 3 dB there.
pub const POWERLAW_GUARD: f64 = 10.0;

/// The default regularising corner of the LISA shape, as a fraction of `f1_hz`.
pub const LISA_DEFAULT_REG_FRACTION: f64 = 0.01;

/// One noise source as declared in the campaign file: a level and a shape.
///
/// In TOML the level and the shape's fields sit in one table:
/// ```toml
/// asd = 1.0e-7        # N/√Hz, one-sided
/// shape = "lisa"
/// f1_hz = 4.0e-4
/// f2_hz = 8.0e-3
/// ```
/// The level's meaning depends on the shape; see [`NoiseShape`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct NoiseSpec {
    /// The level, a one-sided ASD in units/√Hz (key `asd`). Zero switches the source off.
    #[serde(rename = "asd")]
    pub level: f64,
    /// The spectral shape; the TOML key `shape` selects the variant.
    #[serde(flatten)]
    pub shape: NoiseShape,
}

/// The spectral shape of a noise source, tagged by the TOML key `shape`.
///
/// Each variant documents its ASD as a function of frequency `f` in Hz, with `A` the level
/// of the enclosing [`NoiseSpec`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "shape", rename_all = "lowercase", deny_unknown_fields)]
pub enum NoiseShape {
    /// `ASD(f) = A` up to the Nyquist frequency.
    White {},
    /// `ASD(f) = A / √(1 + (f/fc)²)`: flat at `A` below the corner, falling as 1/f above.
    Lowpass {
        /// The −3 dB corner `fc` in Hz; must lie below the Nyquist frequency.
        corner_hz: f64,
    },
    /// `ASD(f) = A · (f/fc) / √(1 + (f/fc)²)`: rising as f below the corner, flat at `A` above.
    Highpass {
        /// The −3 dB corner `fc` in Hz; must lie below the Nyquist frequency.
        corner_hz: f64,
    },
    /// `ASD(f) = A · Π gᵢ(f)`, a product of first-order low-pass and high-pass sections.
    Sections {
        /// The sections, at least one.
        sections: Vec<Section>,
    },
    /// `ASD(f) = A · (f_hi / f)^(α/2)` on `band_hz = [f_lo, f_hi]`: a PSD falling as 1/f^α,
    /// equal to `A` at the band's upper edge.
    ///
    /// The realisation keeps the power law for [`POWERLAW_GUARD`] beyond each edge and is
    /// flat further out, so [`NoiseSpec::asd`] clamps `f` to `[f_lo/10, 10·f_hi]`. Only the
    /// band itself is the declaration; the flat continuation outside is descriptive.
    Powerlaw {
        /// The PSD exponent α in `[0, 2]`: 0 is white, 1 is flicker (pink), 2 is random walk.
        alpha: f64,
        /// The band `[f_lo, f_hi]` in Hz where the power law holds, `0 < f_lo < f_hi`.
        band_hz: [f64; 2],
    },
    /// The LISA kind: `ASD(f) = A · √(1 + (f1/f)²) · √(1 + (f/f2)⁴)`, a floor `A` with a
    /// 1/f rise below `f1` and an f² rise above `f2`.
    ///
    /// A pure 1/f rise has infinite power at f = 0, so the realisation flattens it below a
    /// regularising corner `f0 = reg_hz`: the low factor becomes
    /// `√((1 + (f1/f)²) / (1 + (f0/f)²))`, within 0.5 % of the declared one for
    /// `f ≥ 10·f0`. Choose `f0` well below the lowest frequency the campaign resolves
    /// (about 1/duration); the process then behaves as the declared one over the run.
    Lisa {
        /// The corner `f1` in Hz below which the ASD rises as 1/f.
        f1_hz: f64,
        /// The corner `f2` in Hz above which the ASD rises as f².
        f2_hz: f64,
        /// The regularising corner `f0` in Hz, below `f1_hz` (default: `f1_hz / 100`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        reg_hz: Option<f64>,
    },
}

/// One first-order section of a [`NoiseShape::Sections`] product.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Section {
    /// Low-pass `1/√(1 + (f/fc)²)` or high-pass `(f/fc)/√(1 + (f/fc)²)`.
    pub kind: SectionKind,
    /// The −3 dB corner `fc` in Hz.
    pub corner_hz: f64,
}

/// The kind of a first-order [`Section`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum SectionKind {
    /// Flat below the corner, falling as 1/f above.
    Lowpass,
    /// Rising as f below the corner, flat above.
    Highpass,
}

impl Section {
    /// The section's gain at `f_hz` (dimensionless).
    pub fn gain(&self, f_hz: f64) -> f64 {
        let r = f_hz / self.corner_hz;
        match self.kind {
            SectionKind::Lowpass => 1.0 / (1.0 + r * r).sqrt(),
            SectionKind::Highpass => r / (1.0 + r * r).sqrt(),
        }
    }
}

impl NoiseShape {
    /// The shape's gain at `f_hz` (dimensionless), so that `ASD(f) = A · gain(f)`.
    pub fn gain(&self, f_hz: f64) -> f64 {
        let f = f_hz.abs();
        match self {
            NoiseShape::White {} => 1.0,
            NoiseShape::Lowpass { corner_hz } => Section {
                kind: SectionKind::Lowpass,
                corner_hz: *corner_hz,
            }
            .gain(f),
            NoiseShape::Highpass { corner_hz } => Section {
                kind: SectionKind::Highpass,
                corner_hz: *corner_hz,
            }
            .gain(f),
            NoiseShape::Sections { sections } => sections.iter().map(|s| s.gain(f)).product(),
            NoiseShape::Powerlaw { alpha, band_hz } => {
                let [lo, hi] = *band_hz;
                let fc = f.clamp(lo / POWERLAW_GUARD, hi * POWERLAW_GUARD);
                (hi / fc).powf(0.5 * alpha)
            }
            NoiseShape::Lisa {
                f1_hz,
                f2_hz,
                reg_hz,
            } => {
                let f0 = reg_hz.unwrap_or(f1_hz * LISA_DEFAULT_REG_FRACTION);
                // √((f² + f1²)/(f² + f0²)) is √((1 + (f1/f)²)/(1 + (f0/f)²)) without the
                // division by f, so f = 0 gives the finite plateau f1/f0.
                let low = ((f * f + f1_hz * f1_hz) / (f * f + f0 * f0)).sqrt();
                let r = f / f2_hz;
                low * (1.0 + r * r * r * r).sqrt()
            }
        }
    }

    /// The shape's name as written after `shape =` in the campaign file.
    pub fn name(&self) -> &'static str {
        match self {
            NoiseShape::White {} => "white",
            NoiseShape::Lowpass { .. } => "lowpass",
            NoiseShape::Highpass { .. } => "highpass",
            NoiseShape::Sections { .. } => "sections",
            NoiseShape::Powerlaw { .. } => "powerlaw",
            NoiseShape::Lisa { .. } => "lisa",
        }
    }

    /// The same shape seen on a time axis stretched by `lambda_t` (t_model = λ_t·t_proto):
    /// every frequency is divided by λ_t, dimensionless parameters stay.
    pub fn time_scaled(&self, lambda_t: f64) -> NoiseShape {
        let k = 1.0 / lambda_t;
        match self {
            NoiseShape::White {} => NoiseShape::White {},
            NoiseShape::Lowpass { corner_hz } => NoiseShape::Lowpass {
                corner_hz: corner_hz * k,
            },
            NoiseShape::Highpass { corner_hz } => NoiseShape::Highpass {
                corner_hz: corner_hz * k,
            },
            NoiseShape::Sections { sections } => NoiseShape::Sections {
                sections: sections
                    .iter()
                    .map(|s| Section {
                        kind: s.kind,
                        corner_hz: s.corner_hz * k,
                    })
                    .collect(),
            },
            NoiseShape::Powerlaw { alpha, band_hz } => NoiseShape::Powerlaw {
                alpha: *alpha,
                band_hz: [band_hz[0] * k, band_hz[1] * k],
            },
            NoiseShape::Lisa {
                f1_hz,
                f2_hz,
                reg_hz,
            } => NoiseShape::Lisa {
                f1_hz: f1_hz * k,
                f2_hz: f2_hz * k,
                reg_hz: reg_hz.map(|r| r * k),
            },
        }
    }

    /// Checks the shape against a noise sample rate `fs_hz`; see [`NoiseSpec::validate`].
    pub fn validate(&self, fs_hz: f64) -> Result<(), NoiseError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(NoiseError::SampleRate { fs_hz });
        }
        let corner = |field: String, value_hz: f64| -> Result<(), NoiseError> {
            if !(value_hz.is_finite() && value_hz > 0.0) {
                Err(NoiseError::NonPositiveFrequency {
                    shape: self.name(),
                    field,
                    value_hz,
                })
            } else if value_hz >= 0.5 * fs_hz {
                Err(NoiseError::AboveNyquist {
                    shape: self.name(),
                    field,
                    value_hz,
                    fs_hz,
                })
            } else {
                Ok(())
            }
        };
        match self {
            NoiseShape::White {} => Ok(()),
            NoiseShape::Lowpass { corner_hz } | NoiseShape::Highpass { corner_hz } => {
                corner("corner_hz".into(), *corner_hz)
            }
            NoiseShape::Sections { sections } => {
                if sections.is_empty() {
                    return Err(NoiseError::EmptySections);
                }
                for (i, s) in sections.iter().enumerate() {
                    corner(format!("sections[{i}].corner_hz"), s.corner_hz)?;
                }
                Ok(())
            }
            NoiseShape::Powerlaw { alpha, band_hz } => {
                if !(0.0..=2.0).contains(alpha) {
                    return Err(NoiseError::AlphaOutOfRange { alpha: *alpha });
                }
                let [lo, hi] = *band_hz;
                corner("band_hz[0]".into(), lo)?;
                corner("band_hz[1]".into(), hi)?;
                if lo >= hi {
                    return Err(NoiseError::BandInverted {
                        lo_hz: lo,
                        hi_hz: hi,
                    });
                }
                Ok(())
            }
            NoiseShape::Lisa {
                f1_hz,
                f2_hz,
                reg_hz,
            } => {
                corner("f1_hz".into(), *f1_hz)?;
                corner("f2_hz".into(), *f2_hz)?;
                if let Some(reg) = reg_hz {
                    corner("reg_hz".into(), *reg)?;
                    if reg >= f1_hz {
                        return Err(NoiseError::RegularisationAboveF1 {
                            reg_hz: *reg,
                            f1_hz: *f1_hz,
                        });
                    }
                }
                Ok(())
            }
        }
    }
}

impl NoiseSpec {
    /// White noise of one-sided ASD `asd` (units/√Hz).
    pub fn white(asd: f64) -> Self {
        NoiseSpec {
            level: asd,
            shape: NoiseShape::White {},
        }
    }

    /// The target one-sided ASD at `f_hz`, in units/√Hz: the analytic declaration the
    /// generated noise is verified against.
    pub fn asd(&self, f_hz: f64) -> f64 {
        self.level * self.shape.gain(f_hz)
    }

    /// Checks the declaration against the noise sample rate `fs_hz` it will be generated
    /// at: a finite level ≥ 0, positive corners below the Nyquist frequency `fs_hz/2`,
    /// `alpha` in `[0, 2]`, an increasing band, a LISA regularising corner below `f1_hz`.
    ///
    /// Passing is necessary, not sufficient, for a faithful realisation: the digital
    /// shapes follow the declaration to about 1 % up to `fs_hz/20` and depart from it near
    /// the Nyquist frequency (see [`super::filter`]).
    pub fn validate(&self, fs_hz: f64) -> Result<(), NoiseError> {
        if !(self.level.is_finite() && self.level >= 0.0) {
            return Err(NoiseError::Level { asd: self.level });
        }
        self.shape.validate(fs_hz)
    }
}

//! Noise sources with their own random streams, and the prototype/model pairing.
//!
//! # Streams
//! Every source draws from its own ChaCha8 stream, derived by [`stream_for`] from
//! (campaign seed, the run's noise seed, source id, side) and nothing else: no thread
//! state, no generation order. A source's samples are the same whichever thread builds it
//! and whichever sources are generated before it.
//!
//! # Scaling and pairing
//! The model lives on `t_m = λ_t·t_p` and its noisy quantity is `q_m = λ_q·q_p`. Variance
//! in corresponding bands is `λ_q²` times larger and `f_m = f_p/λ_t`, so the one-sided PSD
//! scales as `S_m(f_m) = λ_q²·λ_t·S_p(f_p)`:
//! `ASD_m = λ_q·√λ_t·ASD_p`, every corner × 1/λ_t, and the noise sample rate × 1/λ_t.
//!
//! Corners and sample rate scale alike, so the digital filter (a function of `f_c/fs`
//! only) is the same on both sides, and the white standard deviation is
//! `σ_m = A_m·√(fs_m/2) = λ_q·√λ_t·A_p·√(fs_p/(2λ_t)) = λ_q·σ_p`. With
//! [`Pairing::Homologous`] both sides also read the same stream, so sample `n` of the model
//! is `λ_q` times sample `n` of the prototype: the same realisation in nondimensional
//! time, and the ideal model stays similar to round-off. [`NoisePair`] builds the model
//! from the prototype's designed filter, not from a second design of the scaled numbers,
//! because `(f_c/λ_t)/(fs/λ_t)` may differ from `f_c/fs` in the last bit and a slow pole
//! would amplify that bit to ~1e-10.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::filter::{NoiseGenerator, ShapingFilter};
use super::shape::NoiseSpec;
use super::stream::{Generator, Stream};
use super::{NoiseError, NoiseShape};

/// Which system of a pair a source belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// The space prototype.
    Prototype,
    /// The scaled ground model.
    Model,
}

/// How the model's noise relates to the prototype's.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Pairing {
    /// The model's noise is the prototype's realisation in nondimensional time (default):
    /// differences between the two runs come from the model, not from luck.
    #[default]
    Homologous,
    /// Model and prototype draw different realisations of the same (scaled) spectrum.
    Independent,
}

impl Pairing {
    /// Whose stream a source of `side` reads under this pairing: homologous sides share
    /// the prototype's, independent ones read their own.
    pub fn stream_side(self, side: Side) -> Side {
        match self {
            Pairing::Homologous => Side::Prototype,
            Pairing::Independent => side,
        }
    }

    /// The ChaCha8 stream a source of `side` reads under this pairing.
    pub fn stream(
        self,
        campaign_seed: u64,
        noise_seed: u64,
        source_id: u32,
        side: Side,
    ) -> ChaCha8Rng {
        stream_for(campaign_seed, noise_seed, source_id, self.stream_side(side))
    }
}

/// Where one run's noise streams come from: the generator, the pairing and the seeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunStreams {
    /// The random generator of every source.
    pub generator: Generator,
    /// Whether the model reads the prototype's streams.
    pub pairing: Pairing,
    /// The campaign seed.
    pub campaign_seed: u64,
    /// The run's noise seed.
    pub noise_seed: u64,
}

impl RunStreams {
    /// The stream source `source_id` of `side` reads: under homologous pairing both sides
    /// read the prototype's.
    pub fn stream(&self, source_id: u32, side: Side) -> Stream {
        Stream::new(
            self.generator,
            self.campaign_seed,
            self.noise_seed,
            source_id,
            self.pairing.stream_side(side),
        )
    }
}

/// A sensor channel with its own noise source.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Position of test mass 1, m.
    X1,
    /// Position of test mass 2, m.
    X2,
    /// Attitude angle φ, rad.
    Phi,
}

/// The identity of a noise source within a run; its [`code`](SourceId::code) selects the
/// stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SourceId {
    /// Thruster `i` (0-based), each of the N thrusts with its own stream.
    Thrust(u16),
    /// A sensor channel.
    Sensor(Channel),
}

impl SourceId {
    /// The stable numeric id: `0x0001_0000 + i` for thruster `i`, `0x0002_0000` +
    /// 0, 1, 2 for x1, x2, φ. Part of the output's reproducibility contract: never renumber.
    pub const fn code(self) -> u32 {
        match self {
            SourceId::Thrust(i) => 0x0001_0000 + i as u32,
            SourceId::Sensor(Channel::X1) => 0x0002_0000,
            SourceId::Sensor(Channel::X2) => 0x0002_0001,
            SourceId::Sensor(Channel::Phi) => 0x0002_0002,
        }
    }
}

/// One SplitMix64 step (Steele, Lea & Flood 2014): a bijective mix of the state.
pub(crate) fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The random stream of one noise source: ChaCha8 with a key from the seeds and a stream
/// number from the source.
///
/// Portable by construction, so that another implementation can reproduce it:
/// - key (32 bytes) = little-endian `[k0, k1, k2, k3]`, where `k0, k1` are the first two
///   SplitMix64 outputs from state `campaign_seed` and `k2, k3` the first two from state
///   `noise_seed ^ 0x6E6F_6973_6500_0000` (ASCII "noise"). SplitMix64's first output is a
///   bijection of its state, so distinct seed pairs give distinct keys;
/// - stream number (ChaCha's 64-bit nonce) = `side << 32 | source_id`, with `side` 0 for
///   the prototype and 1 for the model;
/// - word position 0.
///
/// Normal draws then come from `rand_distr::StandardNormal` (a ziggurat); a test pins the
/// first values so that a change of either crate's algorithm cannot pass unnoticed.
pub fn stream_for(campaign_seed: u64, noise_seed: u64, source_id: u32, side: Side) -> ChaCha8Rng {
    let mut c = campaign_seed;
    let mut n = noise_seed ^ 0x6E6F_6973_6500_0000;
    let words = [
        splitmix64(&mut c),
        splitmix64(&mut c),
        splitmix64(&mut n),
        splitmix64(&mut n),
    ];
    let mut key = [0u8; 32];
    for (chunk, w) in key.chunks_exact_mut(8).zip(words) {
        chunk.copy_from_slice(&w.to_le_bytes());
    }
    let mut rng = ChaCha8Rng::from_seed(key);
    let side_bit: u64 = match side {
        Side::Prototype => 0,
        Side::Model => 1,
    };
    rng.set_stream(side_bit << 32 | u64::from(source_id));
    rng
}

/// The white-noise standard deviation for a one-sided ASD `asd` (units/√Hz) sampled at
/// `fs_hz`: `σ = asd·√(fs/2)`, since the variance `asd²·fs/2` is spread over `0..fs/2`.
///
/// The one place this convention is written; `asd·√fs` would be √2 too loud.
pub fn white_sigma(asd: f64, fs_hz: f64) -> f64 {
    asd * (0.5 * fs_hz).sqrt()
}

/// One N(0, 1) draw from a source's stream, as every [`NoiseSource`] draws it.
///
/// Code that advances lanes of runs with a [`NoiseGenerator`] of a vector type draws each
/// lane's input with this, from that lane's stream, and so reproduces the scalar sources
/// bit for bit.
#[inline]
pub fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// The scale factors a noise source sees: `λ_q` for its quantity and `λ_t` for time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseScaling {
    /// Model over prototype for the noisy quantity (force, length or angle), > 0.
    pub lambda_q: f64,
    /// Model over prototype for time, > 0.
    pub lambda_t: f64,
}

impl NoiseScaling {
    /// Checks both factors and builds the scaling.
    pub fn new(lambda_q: f64, lambda_t: f64) -> Result<Self, NoiseError> {
        for (name, value) in [("lambda_q", lambda_q), ("lambda_t", lambda_t)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(NoiseError::ScaleFactor { name, value });
            }
        }
        Ok(NoiseScaling { lambda_q, lambda_t })
    }

    /// The model's declaration: level × λ_q·√λ_t, every frequency × 1/λ_t.
    pub fn model_spec(&self, prototype: &NoiseSpec) -> NoiseSpec {
        NoiseSpec {
            level: prototype.level * self.lambda_q * self.lambda_t.sqrt(),
            shape: self.model_shape(&prototype.shape),
        }
    }

    /// The model's shape: every frequency × 1/λ_t.
    pub fn model_shape(&self, prototype: &NoiseShape) -> NoiseShape {
        prototype.time_scaled(self.lambda_t)
    }

    /// The model's noise sample rate, Hz: `fs_p / λ_t`.
    pub fn model_fs_hz(&self, prototype_fs_hz: f64) -> f64 {
        prototype_fs_hz / self.lambda_t
    }
}

/// A noise source: a stream of N(0, 1) draws shaped into the declared ASD, one sample per
/// call at the noise sample rate.
#[derive(Clone, Debug)]
pub struct NoiseSource {
    stream: Stream,
    generator: NoiseGenerator<f64>,
    spec: NoiseSpec,
    fs_hz: f64,
    sigma: f64,
}

impl NoiseSource {
    /// A source generating `spec` at `fs_hz` from `stream` (a [`Stream`], or a ChaCha8
    /// stream from [`stream_for`]).
    pub fn new(
        spec: &NoiseSpec,
        fs_hz: f64,
        stream: impl Into<Stream>,
    ) -> Result<Self, NoiseError> {
        spec.validate(fs_hz)?;
        let filter = ShapingFilter::design(&spec.shape, fs_hz)?;
        Ok(Self::with_filter(spec, &filter, fs_hz, stream.into()))
    }

    /// A source reusing a designed filter; the caller guarantees that `filter` realises
    /// `spec.shape` at `fs_hz` (up to the frequency ratios, as for a scaled model).
    fn with_filter(spec: &NoiseSpec, filter: &ShapingFilter, fs_hz: f64, stream: Stream) -> Self {
        let sigma = white_sigma(spec.level, fs_hz);
        NoiseSource {
            stream,
            generator: NoiseGenerator::new(filter, sigma),
            spec: spec.clone(),
            fs_hz,
            sigma,
        }
    }

    /// The next sample, in the source's units.
    #[inline]
    pub fn next_sample(&mut self) -> f64 {
        let w = self.stream.next_normal();
        self.generator.next(w)
    }

    /// Fills `out` with the next `out.len()` samples.
    pub fn fill(&mut self, out: &mut [f64]) {
        for y in out {
            *y = self.next_sample();
        }
    }

    /// The stream and the generator, for code that advances lanes of sources with one
    /// [`NoiseGenerator`] of a vector type and draws each lane from its stream.
    pub fn into_parts(self) -> (Stream, NoiseGenerator<f64>) {
        (self.stream, self.generator)
    }

    /// The number of sections of the shaping filter.
    pub fn sections(&self) -> usize {
        self.generator.sections()
    }

    /// The white standard deviation `σ = A·√(fs/2)` feeding the filter.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// The declaration this source realises.
    pub fn spec(&self) -> &NoiseSpec {
        &self.spec
    }

    /// The noise sample rate, Hz.
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }
}

/// The prototype's and the model's source for one noise source of one run.
#[derive(Clone, Debug)]
pub struct NoisePair {
    /// The space prototype's source, at the prototype's noise rate.
    pub prototype: NoiseSource,
    /// The ground model's source, at `fs/λ_t` with the scaled declaration.
    pub model: NoiseSource,
}

impl NoisePair {
    /// Builds both sources of `source` from the prototype's declaration `spec` at the
    /// prototype noise rate `fs_hz`.
    ///
    /// The model's declaration is [`NoiseScaling::model_spec`] and its rate
    /// [`NoiseScaling::model_fs_hz`]; its filter is the prototype's (see the module docs).
    pub fn new(
        spec: &NoiseSpec,
        fs_hz: f64,
        scaling: NoiseScaling,
        streams: &RunStreams,
        source: SourceId,
    ) -> Result<Self, NoiseError> {
        spec.validate(fs_hz)?;
        let filter = ShapingFilter::design(&spec.shape, fs_hz)?;
        Self::with_filter(spec, &filter, fs_hz, scaling, streams, source)
    }

    /// [`NoisePair::new`] with the prototype's filter already designed for `spec` at
    /// `fs_hz` (sources that share a declaration, such as the thrusters, share it).
    pub fn with_filter(
        spec: &NoiseSpec,
        filter: &ShapingFilter,
        fs_hz: f64,
        scaling: NoiseScaling,
        streams: &RunStreams,
        source: SourceId,
    ) -> Result<Self, NoiseError> {
        let scaling = NoiseScaling::new(scaling.lambda_q, scaling.lambda_t)?;
        spec.validate(fs_hz)?;
        let id = source.code();
        let stream = |side| streams.stream(id, side);
        let model_spec = scaling.model_spec(spec);
        let model_fs = scaling.model_fs_hz(fs_hz);
        Ok(NoisePair {
            prototype: NoiseSource::with_filter(spec, filter, fs_hz, stream(Side::Prototype)),
            model: NoiseSource::with_filter(&model_spec, filter, model_fs, stream(Side::Model)),
        })
    }
}

/// The noise table of a campaign file: the pairing and the prototype's declarations.
///
/// ```toml
/// [noise]
/// pairing = "homologous"   # or "independent"
/// generator = "chacha8"    # or "mrg32k3a"
///
/// [noise.thrust]           # each of the N thrusts, each with its own stream
/// asd = 1.0e-7             # N/√Hz
/// shape = "white"
///
/// [noise.x1]
/// asd = 1.0e-9             # m/√Hz
/// shape = "lisa"
/// f1_hz = 4.0e-4
/// f2_hz = 8.0e-3
/// ```
/// A missing entry means no noise on that source.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseDecl {
    /// How model noise relates to prototype noise (default: homologous).
    #[serde(default)]
    pub pairing: Pairing,
    /// The random generator of every source (default: `chacha8`).
    #[serde(default)]
    pub generator: Generator,
    /// Every thruster's force noise, N/√Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrust: Option<NoiseSpec>,
    /// The x1 sensor noise, m/√Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x1: Option<NoiseSpec>,
    /// The x2 sensor noise, m/√Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x2: Option<NoiseSpec>,
    /// The φ sensor noise, rad/√Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phi: Option<NoiseSpec>,
}

impl NoiseDecl {
    /// The declaration of `source`, if any.
    pub fn spec(&self, source: SourceId) -> Option<&NoiseSpec> {
        match source {
            SourceId::Thrust(_) => self.thrust.as_ref(),
            SourceId::Sensor(Channel::X1) => self.x1.as_ref(),
            SourceId::Sensor(Channel::X2) => self.x2.as_ref(),
            SourceId::Sensor(Channel::Phi) => self.phi.as_ref(),
        }
    }

    /// Validates every declared source against the prototype noise rate `fs_hz`.
    pub fn validate(&self, fs_hz: f64) -> Result<(), NoiseError> {
        [&self.thrust, &self.x1, &self.x2, &self.phi]
            .into_iter()
            .flatten()
            .try_for_each(|s| s.validate(fs_hz))
    }
}

//! One noise source across the lanes: each lane's stream, one shaping cascade.

use super::MAX_LANES;
use crate::noise::{MrgNormal, NoiseGenerator, NoiseSource, Stream, standard_normal};
use crate::real::Real;
use rand_chacha::ChaCha8Rng;

/// One noise source across the lanes: each lane's own stream and one shaping cascade in
/// lane arithmetic.
///
/// A control instant first draws every source ([`LaneSource::draw`]) and then shapes them
/// ([`LaneSource::shape`]): ChaCha8 lanes are drawn one by one, stored and loaded as one
/// vector, and loading them right after the stores would stall on store forwarding.
///
/// When every lane replays the prototype (homologous pairing), the model's source would
/// filter the prototype's numbers from rest through the prototype's filter: its cascade
/// outputs are the prototype's, bit for bit, and only its gain differs. It then neither
/// draws nor filters, and scales the prototype's cascade output.
pub(super) struct LaneSource<T: Real> {
    draws: LaneDraws<T>,
    generator: NoiseGenerator<T>,
    /// This control instant's N(0, 1) draws, per lane; the model side may replay them.
    pub(super) white: [f64; MAX_LANES],
    /// This control instant's cascade output (before the gain), for a replaying model.
    pub(super) cascaded: T,
    /// Every lane replays the prototype's source.
    pub(super) all_replay: bool,
}

/// Where a [`LaneSource`]'s draws come from.
pub(super) enum LaneDraws<T: Real> {
    /// Per lane: its ChaCha8 stream (scalar ziggurat draws), or `None` when the lane
    /// replays the prototype's draws ([`SidePrep::replays_prototype`]).
    Chacha8(Vec<Option<ChaCha8Rng>>),
    /// Every lane's MRG32k3a stream, drawn as one vector. A replaying lane's stream is the
    /// prototype's (homologous pairing), so drawing it gives the prototype's values; when
    /// every lane replays, nothing is drawn (see [`LaneSource`]).
    Mrg32k3a(MrgNormal<T>),
}

impl<T: Real> LaneSource<T> {
    /// Gathers one source of `T::LANES` runs, which all use one generator.
    pub(super) fn from_lanes(sources: Vec<NoiseSource>, replays: &[bool]) -> Self {
        let (streams, generators): (Vec<_>, Vec<_>) =
            sources.into_iter().map(NoiseSource::into_parts).unzip();
        let draws = match &streams[0] {
            Stream::Chacha8(_) => LaneDraws::Chacha8(
                streams
                    .into_iter()
                    .zip(replays)
                    .map(|(stream, &replay)| match stream {
                        Stream::Chacha8(rng) => (!replay).then_some(rng),
                        Stream::Mrg32k3a(_) => unreachable!("lanes of a group share a generator"),
                    })
                    .collect(),
            ),
            Stream::Mrg32k3a(_) => {
                let normals: Vec<MrgNormal<f64>> = streams
                    .into_iter()
                    .map(|stream| match stream {
                        Stream::Mrg32k3a(n) => n,
                        Stream::Chacha8(_) => unreachable!("lanes of a group share a generator"),
                    })
                    .collect();
                LaneDraws::Mrg32k3a(MrgNormal::from_lanes(&normals))
            }
        };
        Self {
            draws,
            generator: NoiseGenerator::from_lanes(&generators),
            white: [0.0; MAX_LANES],
            cascaded: T::zero(),
            all_replay: replays.iter().all(|&r| r),
        }
    }

    /// Draws this instant's N(0, 1) values: lane `l` from its stream, or lane `l` of
    /// `replay` (the prototype's draws of the same source and instant). A source whose
    /// every lane replays draws nothing: [`LaneSource::shape`] takes the prototype's
    /// cascade output instead.
    #[inline(always)]
    pub(super) fn draw(&mut self, replay: Option<&[f64; MAX_LANES]>) {
        if self.all_replay && replay.is_some() {
            return;
        }
        match &mut self.draws {
            LaneDraws::Chacha8(streams) => {
                for (l, (w, stream)) in self.white.iter_mut().zip(streams).enumerate() {
                    *w = match stream {
                        Some(rng) => standard_normal(rng),
                        None => replay.expect("a replaying lane is given the prototype's draws")[l],
                    };
                }
            }
            LaneDraws::Mrg32k3a(normals) => normals.sample().write_lanes(&mut self.white),
        }
    }

    /// The shaped sample of the last draw, in the source's units: `replay` is the
    /// prototype's source of this instant, already shaped.
    #[inline(always)]
    pub(super) fn shape(&mut self, replay: Option<&LaneSource<T>>) -> T {
        self.cascaded = match replay {
            Some(p) if self.all_replay => p.cascaded,
            _ => self.generator.cascade(T::read_lanes(&self.white)),
        };
        self.generator.gain() * self.cascaded
    }
}

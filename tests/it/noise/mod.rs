//! Verification of the noise module: spectra against declarations, the one-sided
//! convention, pairing, streams, determinism and every malformed declaration.
//!
//! The spectral tests compare a Welch estimate (Hann, 50 % overlap, K ≥ 100 averages) with
//! the declared ASD, averaged over sub-bands of at least 16 bins. The tolerance of ±5 % sits
//! well above both error sources:
//! - statistics: one Welch bin has a relative ASD scatter of about 1/(2√K) (3.5 % at
//!   K = 200); a sub-band of M ≥ 16 bins (about M/1.5 independent) brings that below 1.1 %,
//!   so 5 % is more than 4 standard deviations per sub-band;
//! - design: the digital filters follow the analog shapes within 1 % up to fs/20
//!   (asserted deterministically below, without noise).

use dfsim::noise::{
    Channel, Generator, Mrg32k3a, MrgNormal, NoiseDecl, NoiseError, NoiseGenerator, NoisePair,
    NoiseScaling, NoiseShape, NoiseSource, NoiseSpec, Pairing, RunStreams, Section, SectionKind,
    ShapingFilter, Side, SourceId, Stream, standard_normal, stream_for, welch_asd, welch_averages,
    white_sigma,
};
use proptest::prelude::*;
use rand_distr::{Distribution, StandardNormal};

const FS: f64 = 10.0;
const SEED: u64 = 20_261_213;

fn lowpass(fc: f64) -> NoiseShape {
    NoiseShape::Lowpass { corner_hz: fc }
}

/// The shapes verified, with the band in which each is claimed (Hz, at FS) and the
/// Welch segment length that resolves that band's lower edge with ≥ 16 bins.
fn reference_shapes() -> Vec<(&'static str, NoiseSpec, [f64; 2], usize)> {
    let spec = |shape| NoiseSpec {
        level: 2.0e-7,
        shape,
    };
    vec![
        ("white", spec(NoiseShape::White {}), [0.05, 4.9], 1024),
        ("lowpass", spec(lowpass(0.1)), [0.01, 0.5], 16384),
        (
            "highpass",
            spec(NoiseShape::Highpass { corner_hz: 0.1 }),
            [0.01, 0.5],
            16384,
        ),
        (
            "sections",
            spec(NoiseShape::Sections {
                sections: vec![
                    Section {
                        kind: SectionKind::Highpass,
                        corner_hz: 0.05,
                    },
                    Section {
                        kind: SectionKind::Lowpass,
                        corner_hz: 0.2,
                    },
                    Section {
                        kind: SectionKind::Lowpass,
                        corner_hz: 0.3,
                    },
                ],
            }),
            [0.01, 0.5],
            16384,
        ),
        (
            "powerlaw α=0.5",
            spec(NoiseShape::Powerlaw {
                alpha: 0.5,
                band_hz: [0.01, 0.5],
            }),
            [0.01, 0.5],
            16384,
        ),
        (
            "powerlaw α=1",
            spec(NoiseShape::Powerlaw {
                alpha: 1.0,
                band_hz: [0.01, 0.5],
            }),
            [0.01, 0.5],
            16384,
        ),
        (
            "powerlaw α=1.5",
            spec(NoiseShape::Powerlaw {
                alpha: 1.5,
                band_hz: [0.01, 0.5],
            }),
            [0.01, 0.5],
            16384,
        ),
        (
            "powerlaw α=2",
            spec(NoiseShape::Powerlaw {
                alpha: 2.0,
                band_hz: [0.01, 0.5],
            }),
            [0.01, 0.5],
            16384,
        ),
        (
            "lisa",
            spec(NoiseShape::Lisa {
                f1_hz: 0.04,
                f2_hz: 0.2,
                reg_hz: None,
            }),
            [0.01, 0.5],
            16384,
        ),
    ]
}

/// Log-spaced sub-bands over `band`, each at least a quarter decade wide and 16 bins.
fn sub_bands(freqs: &[f64], band: [f64; 2]) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = freqs.iter().position(|&f| f >= band[0]).unwrap();
    loop {
        let mut end = start;
        while end < freqs.len()
            && freqs[end] <= band[1]
            && (end - start < 16 || freqs[end] < freqs[start] * 10f64.powf(0.25))
        {
            end += 1;
        }
        if end - start < 16 || end >= freqs.len() || freqs[end] > band[1] {
            if end - start >= 16 {
                out.push(start..end);
            }
            return out;
        }
        out.push(start..end);
        start = end;
    }
}

/// Largest |ASD_welch / ASD_spec − 1| over the sub-bands of `band`, with the ratio of
/// band-averaged PSDs.
fn welch_error(
    spec: &NoiseSpec,
    band: [f64; 2],
    segment_len: usize,
    averages: usize,
    generator: Generator,
) -> f64 {
    let filter = ShapingFilter::design(&spec.shape, FS).unwrap();
    let warm_up = (5.0 * filter.settling_time_s() * FS).ceil() as usize;
    let n = segment_len / 2 * (averages + 1);
    let stream = Stream::new(generator, SEED, 1, 7, Side::Prototype);
    let mut source = NoiseSource::new(spec, FS, stream).unwrap();
    let mut x = vec![0.0; warm_up + n];
    source.fill(&mut x);
    let x = &x[warm_up..];
    assert!(welch_averages(x.len(), segment_len) >= averages);
    let (freqs, asd) = welch_asd(x, FS, segment_len);
    let bands = sub_bands(&freqs, band);
    assert!(bands.len() >= 3, "too few sub-bands: {bands:?}");
    bands
        .into_iter()
        .map(|r| {
            let est: f64 = asd[r.clone()].iter().map(|a| a * a).sum();
            let want: f64 = freqs[r].iter().map(|&f| spec.asd(f).powi(2)).sum();
            ((est / want).sqrt() - 1.0).abs()
        })
        .fold(0.0, f64::max)
}

/// Welch check of one reference shape, from either generator; one test per shape so they
/// run in parallel.
fn check_welch(name: &str) {
    let (_, spec, band, segment_len) = reference_shapes()
        .into_iter()
        .find(|s| s.0 == name)
        .unwrap();
    for generator in GENERATORS {
        let err = welch_error(&spec, band, segment_len, 200, generator);
        let g = generator.name();
        eprintln!(
            "welch {name:>16} {g:>8}: max sub-band ASD error {:.2} %",
            100.0 * err
        );
        assert!(
            err < 0.05,
            "{name}, {g}: Welch ASD off by {:.2} %",
            100.0 * err
        );
    }
}

macro_rules! welch_tests {
    ($($test:ident => $name:literal,)*) => {
        $(
            #[test]
            fn $test() {
                check_welch($name);
            }
        )*
        #[test]
        fn every_reference_shape_has_a_welch_test() {
            let covered = [$($name),*];
            for (name, ..) in reference_shapes() {
                assert!(covered.contains(&name), "no Welch test for {name}");
            }
        }
    };
}

welch_tests! {
    welch_matches_white_within_5_percent => "white",
    welch_matches_lowpass_within_5_percent => "lowpass",
    welch_matches_highpass_within_5_percent => "highpass",
    welch_matches_sections_within_5_percent => "sections",
    welch_matches_powerlaw_alpha_0_5_within_5_percent => "powerlaw α=0.5",
    welch_matches_powerlaw_alpha_1_within_5_percent => "powerlaw α=1",
    welch_matches_powerlaw_alpha_1_5_within_5_percent => "powerlaw α=1.5",
    welch_matches_powerlaw_alpha_2_within_5_percent => "powerlaw α=2",
    welch_matches_lisa_within_5_percent => "lisa",
}

#[test]
fn digital_designs_follow_the_analog_shapes_within_1_percent_up_to_fs_over_20() {
    for (name, spec, band, _) in reference_shapes() {
        let filter = ShapingFilter::design(&spec.shape, FS).unwrap();
        let hi = band[1].min(FS / 20.0);
        let err = (0..=400)
            .map(|i| band[0] * (hi / band[0]).powf(i as f64 / 400.0))
            .map(|f| (filter.response(f) / spec.shape.gain(f) - 1.0).abs())
            .fold(0.0, f64::max);
        eprintln!("design {name:>16}: max |H|/g − 1 = {:.3} %", 100.0 * err);
        assert!(err < 0.01, "{name}: design off by {:.3} %", 100.0 * err);
    }
}

#[test]
fn powerlaw_with_two_sections_per_decade_has_small_ripple_across_its_band() {
    // The usual rule of thumb promises < 1 dB for two sections per decade; with pairs
    // centred in their intervals and a guard decade at each edge it is far less.
    for alpha in [0.25, 0.5, 1.0, 1.5, 1.75, 2.0] {
        let shape = NoiseShape::Powerlaw {
            alpha,
            band_hz: [1.0e-4, 0.5],
        };
        let filter = ShapingFilter::design(&shape, FS).unwrap();
        let err = (0..=1000)
            .map(|i| 1.0e-4 * (0.5f64 / 1.0e-4).powf(i as f64 / 1000.0))
            .map(|f| (filter.response(f) / shape.gain(f)).ln().abs())
            .fold(0.0, f64::max);
        eprintln!(
            "powerlaw α={alpha}: max deviation {:.3} dB",
            20.0 * err / 10f64.ln()
        );
        assert!(err < 0.01, "α = {alpha}: {err}");
    }
}

#[test]
fn one_sided_asd_gives_sigma_asd_times_root_half_fs() {
    let asd = 3.0e-8;
    let fs = 50.0;
    let mut src =
        NoiseSource::new(&NoiseSpec::white(asd), fs, stream_for(1, 2, 3, Side::Model)).unwrap();
    assert_eq!(src.sigma(), asd * (fs / 2.0).sqrt());
    let n = 200_000;
    let var = (0..n).map(|_| src.next_sample().powi(2)).sum::<f64>() / n as f64;
    let ratio = var.sqrt() / (asd * (fs / 2.0).sqrt());
    // Standard error of a sample σ is 1/√(2n) = 0.16 %; the √2 mistake would give 1.414.
    assert!((ratio - 1.0).abs() < 0.01, "σ ratio {ratio}");
}

#[test]
fn welch_of_white_noise_is_sigma_root_two_over_fs() {
    let (sigma, fs) = (2.5, 40.0);
    let mut rng = stream_for(9, 9, 9, Side::Prototype);
    let x: Vec<f64> = (0..256 * 201)
        .map(|_| sigma * Distribution::<f64>::sample(&StandardNormal, &mut rng))
        .collect();
    let (_, asd) = welch_asd(&x, fs, 512);
    let mean_psd = asd[1..256].iter().map(|a| a * a).sum::<f64>() / 255.0;
    let ratio = mean_psd.sqrt() / (sigma * (2.0 / fs).sqrt());
    assert!((ratio - 1.0).abs() < 0.01, "white ASD ratio {ratio}");
}

#[test]
fn welch_of_a_sine_integrates_to_its_power() {
    let (fs, n_seg) = (100.0, 1024);
    let df = fs / n_seg as f64;
    for (amp, f0) in [(3.0, 100.0 * df), (0.5, 210.37 * df)] {
        let x: Vec<f64> = (0..n_seg * 50)
            .map(|i| amp * (2.0 * std::f64::consts::PI * f0 * i as f64 / fs + 0.3).sin())
            .collect();
        let (freqs, asd) = welch_asd(&x, fs, n_seg);
        let power: f64 = freqs
            .iter()
            .zip(&asd)
            .filter(|(f, _)| (**f - f0).abs() < 6.0 * df)
            .map(|(_, a)| a * a * df)
            .sum();
        let want = amp * amp / 2.0;
        assert!(
            (power / want - 1.0).abs() < 2e-3,
            "sine power {power} vs {want}"
        );
    }
}

/// Band powers are the Welch PSD summed over the band's bins, without the ASD: a
/// bin-centred sine's whole power a²/2 falls in the three bins the Hann window spreads it
/// over (w² has no harmonic beyond 2 cycles per segment, so the cross term vanishes), and
/// any band agrees with Σ ASD²·Δf from `welch_asd` to the rounding of the square root.
#[test]
fn welch_band_powers_are_the_psd_summed_over_the_band() {
    let (fs, n_seg) = (10.0, 256);
    let df = fs / n_seg as f64;
    let (amp, f0) = (3.0, 40.0 * df);
    let sine: Vec<f64> = (0..n_seg * 8)
        .map(|i| amp * (2.0 * std::f64::consts::PI * f0 * i as f64 / fs + 0.3).sin())
        .collect();
    let mut out = [0.0; 3];
    let bands = [
        [f0 - 3.0 * df, f0 + 3.0 * df],
        [f0 + 0.2 * df, f0 + 0.8 * df], // between two bins: no bin
        [0.0, fs / 2.0],
    ];
    dfsim::noise::welch_band_powers(&sine, fs, n_seg, &bands, &mut out);
    let want = amp * amp / 2.0;
    // Sums of 256 products per segment: round-off below 256 ε relative.
    assert!((out[0] / want - 1.0).abs() < 1e-12, "{} vs {want}", out[0]);
    assert_eq!(out[1], 0.0);
    assert!((out[2] / want - 1.0).abs() < 1e-12, "{} vs {want}", out[2]);

    // A broadband signal: a chirp plus a deterministic pseudo-random walk.
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let x: Vec<f64> = (0..n_seg * 11 + 17)
        .map(|i| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let t = i as f64 / fs;
            (0.7 * t * t).sin() + (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect();
    let (freqs, asd) = welch_asd(&x, fs, n_seg);
    // [1.25, 2.5] has both edges exactly on bins (32 and 64 of Δf = 10/256 Hz), which the
    // inclusive edges keep.
    let bands = [[0.0, 0.5], [0.3, 2.71], [1.0, 5.0], [4.9, 5.0], [1.25, 2.5]];
    let mut out = [0.0; 5];
    dfsim::noise::welch_band_powers(&x, fs, n_seg, &bands, &mut out);
    for (band, got) in bands.iter().zip(out) {
        let want: f64 = freqs
            .iter()
            .zip(&asd)
            .filter(|(f, _)| **f >= band[0] && **f <= band[1])
            .map(|(_, a)| a * a * df)
            .sum();
        // Each term differs by the rounding of √ and of the square (≤ 2 ε relative), and the
        // terms are positive, so the sums agree to a few ε.
        assert!(
            (got / want - 1.0).abs() < 1e-14,
            "{band:?}: {got} vs {want}"
        );
    }
}

fn pair(
    spec: &NoiseSpec,
    scaling: NoiseScaling,
    pairing: Pairing,
    generator: Generator,
) -> NoisePair {
    let streams = RunStreams {
        generator,
        pairing,
        campaign_seed: SEED,
        noise_seed: 42,
    };
    NoisePair::new(spec, FS, scaling, &streams, SourceId::Sensor(Channel::X1)).unwrap()
}

const GENERATORS: [Generator; 2] = [Generator::Chacha8, Generator::Mrg32k3a];

#[test]
fn homologous_model_noise_over_lambda_q_equals_the_prototype_to_round_off() {
    let scaling = NoiseScaling::new(0.37, 0.23).unwrap();
    for (name, spec, _, _) in reference_shapes() {
        for generator in GENERATORS {
            let mut p = pair(&spec, scaling, Pairing::Homologous, generator);
            assert_eq!(p.model.fs_hz(), FS / 0.23);
            let mut worst = 0.0f64;
            for _ in 0..50_000 {
                let (yp, ym) = (p.prototype.next_sample(), p.model.next_sample());
                worst = worst.max((ym / scaling.lambda_q - yp).abs() / yp.abs().max(1e-300));
            }
            eprintln!("homologous {name:>16}: max relative gap {worst:.2e}");
            assert!(worst <= 4.0 * f64::EPSILON, "{name}: {worst:e}");
        }
    }
}

#[test]
fn the_scaled_declaration_designs_the_same_digital_filter() {
    let scaling = NoiseScaling::new(0.37, 0.23).unwrap();
    for (name, spec, band, _) in reference_shapes() {
        let model = scaling.model_spec(&spec);
        let fp = ShapingFilter::design(&spec.shape, FS).unwrap();
        let fm = ShapingFilter::design(&model.shape, scaling.model_fs_hz(FS)).unwrap();
        for f in [band[0], (band[0] * band[1]).sqrt(), band[1]] {
            let (hp, hm) = (fp.response(f), fm.response(f / scaling.lambda_t));
            assert!(
                (hm / hp - 1.0).abs() < 1e-9,
                "{name} at {f} Hz: {hp} vs {hm}"
            );
            // The scaling law itself: ASD_m(f/λ_t) = λ_q·√λ_t·ASD_p(f).
            let law = scaling.lambda_q * scaling.lambda_t.sqrt() * spec.asd(f);
            assert!((model.asd(f / scaling.lambda_t) / law - 1.0).abs() < 1e-12);
        }
    }
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

fn white_samples(campaign: u64, noise: u64, id: u32, side: Side, n: usize) -> Vec<f64> {
    let mut src = NoiseSource::new(
        &NoiseSpec::white(1.0),
        FS,
        stream_for(campaign, noise, id, side),
    )
    .unwrap();
    let mut x = vec![0.0; n];
    src.fill(&mut x);
    x
}

#[test]
fn streams_of_different_sources_sides_and_seeds_are_uncorrelated() {
    let n = 100_000;
    let bound = 4.0 / (n as f64).sqrt();
    let base = white_samples(SEED, 5, SourceId::Thrust(0).code(), Side::Prototype, n);
    let others = [
        (
            "thrust 1",
            white_samples(SEED, 5, SourceId::Thrust(1).code(), Side::Prototype, n),
        ),
        (
            "x1",
            white_samples(
                SEED,
                5,
                SourceId::Sensor(Channel::X1).code(),
                Side::Prototype,
                n,
            ),
        ),
        (
            "model side",
            white_samples(SEED, 5, SourceId::Thrust(0).code(), Side::Model, n),
        ),
        (
            "noise seed",
            white_samples(SEED, 6, SourceId::Thrust(0).code(), Side::Prototype, n),
        ),
        (
            "campaign seed",
            white_samples(SEED + 1, 5, SourceId::Thrust(0).code(), Side::Prototype, n),
        ),
        (
            "seeds swapped",
            white_samples(5, SEED, SourceId::Thrust(0).code(), Side::Prototype, n),
        ),
    ];
    for (what, x) in &others {
        let r = correlation(&base, x);
        assert!(r.abs() < bound, "{what}: correlation {r} above {bound}");
        // Also no lag-1 alignment (a stream that is a shifted copy of another).
        let r1 = correlation(&base[1..], &x[..n - 1]);
        assert!(r1.abs() < bound, "{what}: lag-1 correlation {r1}");
    }
}

#[test]
fn independent_pairing_gives_the_model_its_own_realisation() {
    let scaling = NoiseScaling::new(2.0, 0.5).unwrap();
    for generator in GENERATORS {
        let mut p = pair(
            &NoiseSpec::white(1.0),
            scaling,
            Pairing::Independent,
            generator,
        );
        let n = 100_000;
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        p.prototype.fill(&mut a);
        p.model.fill(&mut b);
        assert!(correlation(&a, &b).abs() < 4.0 / (n as f64).sqrt());
        // Same spectrum, scaled: σ_m = λ_q·σ_p.
        assert!((p.model.sigma() / p.prototype.sigma() / 2.0 - 1.0).abs() < 1e-15);
    }
}

#[test]
fn same_seeds_give_identical_bits_in_any_generation_order() {
    let spec = NoiseSpec {
        level: 1e-9,
        shape: NoiseShape::Lisa {
            f1_hz: 0.01,
            f2_hz: 0.3,
            reg_hz: Some(1e-4),
        },
    };
    let ids = [
        SourceId::Thrust(0),
        SourceId::Thrust(3),
        SourceId::Sensor(Channel::Phi),
    ];
    let make = |id: SourceId| {
        NoiseSource::new(
            &spec,
            FS,
            Pairing::Homologous.stream(SEED, 8, id.code(), Side::Model),
        )
        .unwrap()
    };
    // One source after the other, in order.
    let sequential: Vec<Vec<u64>> = ids
        .iter()
        .map(|&id| {
            let mut s = make(id);
            (0..1000).map(|_| s.next_sample().to_bits()).collect()
        })
        .collect();
    // Built in reverse order, then interleaved sample by sample.
    let mut sources: Vec<_> = ids.iter().rev().map(|&id| make(id)).collect();
    sources.reverse();
    let mut interleaved = vec![Vec::new(); ids.len()];
    for _ in 0..1000 {
        for (out, s) in interleaved.iter_mut().zip(&mut sources) {
            out.push(s.next_sample().to_bits());
        }
    }
    assert_eq!(sequential, interleaved);
}

#[test]
fn first_draws_of_a_stream_are_pinned() {
    // Fails if ChaCha8, the key derivation or rand_distr's normal sampler changes: results
    // of past campaigns would no longer be reproducible.
    let mut rng = stream_for(1, 2, SourceId::Thrust(0).code(), Side::Prototype);
    let draws: Vec<u64> = (0..3)
        .map(|_| {
            let w: f64 = StandardNormal.sample(&mut rng);
            w.to_bits()
        })
        .collect();
    eprintln!("pinned draws: {draws:#x?}");
    assert_eq!(draws, PINNED);
}
const PINNED: [u64; 3] = [
    0x3fae_d6be_f088_e918,
    0x3fa8_c952_a81b_6a1f,
    0xbff5_af19_8cdd_1a45,
];

#[test]
fn first_draws_of_an_mrg32k3a_stream_are_pinned() {
    // Fails if the seeding, the recurrence or the Box–Muller transform changes: the
    // `mrg32k3a` results of past campaigns would no longer be reproducible.
    let mrg = Mrg32k3a::for_source(1, 2, SourceId::Thrust(0).code(), Side::Prototype);
    eprintln!("pinned state: {:?}", mrg.state());
    assert_eq!(mrg.state(), PINNED_MRG_STATE);
    let mut stream = Stream::new(
        Generator::Mrg32k3a,
        1,
        2,
        SourceId::Thrust(0).code(),
        Side::Prototype,
    );
    let draws: Vec<u64> = (0..3).map(|_| stream.next_normal().to_bits()).collect();
    eprintln!("pinned draws: {draws:#x?}");
    assert_eq!(draws, PINNED_MRG);
    let independent = [
        -0.804_352_707_956_558_9,
        1.796_122_809_407_151_3,
        0.317_362_018_585_887_25,
    ];
    // The reference forms θ = 2πk/(m₁ + 1) − π/4 in one rounding of up to ulp(2π) ≈ 9e-16
    // and multiplies it by r < 2.
    for (bits, want) in draws.iter().zip(independent) {
        assert!((f64::from_bits(*bits) - want).abs() < 2e-15);
    }
}
// The state and the first normals were also computed from the documented recipe by an
// independent implementation (Python integers, libm's log, cos and sin); the test checks
// the normals against its values.
const PINNED_MRG_STATE: ([u32; 3], [u32; 3]) = (
    [2_899_622_134, 4_268_758_486, 101_579_872],
    [2_739_502_976, 3_366_071_755, 2_494_259_234],
);
const PINNED_MRG: [u64; 3] = [
    0xbfe9_bd41_e3e3_eb35,
    0x3ffc_bceb_4560_0dbe,
    0x3fd4_4fa8_c8b4_6967,
];

fn err(spec: NoiseSpec) -> NoiseError {
    spec.validate(FS).unwrap_err()
}

fn with(shape: NoiseShape) -> NoiseSpec {
    NoiseSpec { level: 1.0, shape }
}

#[test]
fn negative_or_nan_level_is_rejected() {
    for asd in [-1.0, f64::NAN, f64::INFINITY] {
        let e = err(NoiseSpec::white(asd));
        assert!(matches!(e, NoiseError::Level { .. }), "{e}");
    }
    assert!(NoiseSpec::white(0.0).validate(FS).is_ok());
}

#[test]
fn bad_sample_rate_is_rejected() {
    for fs in [0.0, -10.0, f64::NAN] {
        let e = NoiseSpec::white(1.0).validate(fs).unwrap_err();
        assert!(matches!(e, NoiseError::SampleRate { .. }), "{e}");
    }
}

#[test]
fn corner_at_or_above_nyquist_is_rejected_with_the_field_and_a_fix() {
    let e = err(with(lowpass(5.0)));
    assert_eq!(
        e,
        NoiseError::AboveNyquist {
            shape: "lowpass",
            field: "corner_hz".into(),
            value_hz: 5.0,
            fs_hz: FS
        }
    );
    let msg = e.to_string();
    assert!(
        msg.contains("Nyquist frequency 5 Hz") && msg.contains("above 10 Hz"),
        "{msg}"
    );
    let e = err(with(NoiseShape::Lisa {
        f1_hz: 0.01,
        f2_hz: 7.0,
        reg_hz: None,
    }));
    assert!(
        matches!(e, NoiseError::AboveNyquist { ref field, .. } if field == "f2_hz"),
        "{e}"
    );
    let e = err(with(NoiseShape::Powerlaw {
        alpha: 1.0,
        band_hz: [0.1, 6.0],
    }));
    assert!(matches!(e, NoiseError::AboveNyquist { ref field, .. } if field == "band_hz[1]"));
}

#[test]
fn zero_or_negative_corner_is_rejected() {
    let e = err(with(NoiseShape::Highpass { corner_hz: 0.0 }));
    assert!(
        matches!(
            e,
            NoiseError::NonPositiveFrequency {
                shape: "highpass",
                ..
            }
        ),
        "{e}"
    );
    let e = err(with(NoiseShape::Sections {
        sections: vec![
            Section {
                kind: SectionKind::Lowpass,
                corner_hz: 1.0,
            },
            Section {
                kind: SectionKind::Highpass,
                corner_hz: -1.0,
            },
        ],
    }));
    assert!(
        matches!(e, NoiseError::NonPositiveFrequency { ref field, .. } if field == "sections[1].corner_hz"),
        "{e}"
    );
    let e = err(with(NoiseShape::Lisa {
        f1_hz: f64::NAN,
        f2_hz: 1.0,
        reg_hz: None,
    }));
    assert!(matches!(e, NoiseError::NonPositiveFrequency { ref field, .. } if field == "f1_hz"));
}

#[test]
fn alpha_outside_zero_to_two_is_rejected() {
    for alpha in [-0.1, 2.01, f64::NAN] {
        let e = err(with(NoiseShape::Powerlaw {
            alpha,
            band_hz: [0.01, 1.0],
        }));
        assert!(matches!(e, NoiseError::AlphaOutOfRange { .. }), "{e}");
    }
}

#[test]
fn inverted_or_empty_band_is_rejected() {
    for band_hz in [[1.0, 0.1], [0.5, 0.5]] {
        let e = err(with(NoiseShape::Powerlaw {
            alpha: 1.0,
            band_hz,
        }));
        assert_eq!(
            e,
            NoiseError::BandInverted {
                lo_hz: band_hz[0],
                hi_hz: band_hz[1]
            }
        );
        assert!(e.to_string().contains("lo < hi"));
    }
}

#[test]
fn empty_sections_are_rejected() {
    let e = err(with(NoiseShape::Sections { sections: vec![] }));
    assert_eq!(e, NoiseError::EmptySections);
}

#[test]
fn lisa_regularisation_above_f1_is_rejected() {
    let e = err(with(NoiseShape::Lisa {
        f1_hz: 0.01,
        f2_hz: 0.1,
        reg_hz: Some(0.02),
    }));
    assert_eq!(
        e,
        NoiseError::RegularisationAboveF1 {
            reg_hz: 0.02,
            f1_hz: 0.01
        }
    );
}

#[test]
fn bad_scale_factors_are_rejected() {
    for (q, t) in [(0.0, 1.0), (1.0, -2.0), (f64::NAN, 1.0)] {
        let e = NoiseScaling::new(q, t).unwrap_err();
        assert!(matches!(e, NoiseError::ScaleFactor { .. }), "{e}");
    }
}

const EXAMPLE: &str = r#"
pairing = "homologous"

[thrust]
asd = 1.0e-7
shape = "white"

[x1]
asd = 1.0e-9
shape = "lisa"
f1_hz = 4.0e-4
f2_hz = 8.0e-3

[x2]
asd = 1
shape = "sections"
sections = [{ kind = "highpass", corner_hz = 1.0e-3 }, { kind = "lowpass", corner_hz = 0.5 }]

[phi]
asd = 1.0e-9
shape = "powerlaw"
alpha = 1.0
band_hz = [1.0e-3, 0.1]
"#;

#[test]
fn the_example_declaration_parses_and_validates() {
    let decl: NoiseDecl = toml::from_str(EXAMPLE).unwrap();
    decl.validate(FS).unwrap();
    assert_eq!(decl.pairing, Pairing::Homologous);
    assert_eq!(
        decl.spec(SourceId::Thrust(5)),
        Some(&NoiseSpec::white(1.0e-7))
    );
    assert_eq!(
        decl.x1.as_ref().unwrap().shape,
        NoiseShape::Lisa {
            f1_hz: 4.0e-4,
            f2_hz: 8.0e-3,
            reg_hz: None
        }
    );
    assert_eq!(decl.x2.as_ref().unwrap().level, 1.0);
    let empty: NoiseDecl = toml::from_str("").unwrap();
    assert_eq!(empty, NoiseDecl::default());
}

fn parse_err(s: &str) -> String {
    toml::from_str::<NoiseSpec>(s).unwrap_err().to_string()
}

#[test]
fn unknown_shape_names_the_known_ones() {
    let msg = parse_err("asd = 1.0\nshape = \"pink\"\n");
    assert!(
        msg.contains("pink") && msg.contains("powerlaw") && msg.contains("lisa"),
        "{msg}"
    );
}

#[test]
fn unknown_or_misplaced_field_is_rejected() {
    let msg = parse_err("asd = 1.0\nshape = \"lowpass\"\ncorner_hz = 1.0\nalpha = 1.0\n");
    assert!(msg.contains("alpha"), "{msg}");
    let msg = parse_err("asd = 1.0\nshape = \"white\"\ncorner = 1.0\n");
    assert!(msg.contains("corner"), "{msg}");
    let msg = parse_err(
        "asd = 1.0\nshape = \"sections\"\nsections = [{ kind = \"lowpass\", corner = 1.0 }]\n",
    );
    assert!(msg.contains("corner"), "{msg}");
    let msg = toml::from_str::<NoiseDecl>("[x3]\nasd = 1.0\nshape = \"white\"\n")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("x3"), "{msg}");
}

#[test]
fn missing_field_is_rejected() {
    let msg = parse_err("asd = 1.0\nshape = \"lowpass\"\n");
    assert!(msg.contains("corner_hz"), "{msg}");
    let msg = parse_err("shape = \"white\"\n");
    assert!(msg.contains("asd"), "{msg}");
}

proptest! {
    #[test]
    fn scaling_then_unscaling_is_the_identity(
        lq in 1e-3f64..1e3, lt in 1e-3f64..1e3, fc in 1e-3f64..1.0, level in 1e-12f64..1.0,
    ) {
        let spec = NoiseSpec { level, shape: NoiseShape::Lisa { f1_hz: fc, f2_hz: 2.0 * fc, reg_hz: Some(fc / 50.0) } };
        let s = NoiseScaling::new(lq, lt).unwrap();
        let back = NoiseScaling::new(1.0 / lq, 1.0 / lt).unwrap().model_spec(&s.model_spec(&spec));
        prop_assert!((back.level / level - 1.0).abs() < 1e-13);
        for f in [fc / 10.0, fc, 10.0 * fc] {
            prop_assert!((back.asd(f) / spec.asd(f) - 1.0).abs() < 1e-12);
        }
    }
}

/// A two-lane stand-in for the SIMD lane types to come, to show that the kernel is generic
/// and that lanes reproduce the scalar sources bit for bit.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Lanes2([f64; 2]);

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt, $tra:ident, $fa:ident) => {
        impl std::ops::$tr for Lanes2 {
            type Output = Lanes2;
            fn $f(self, o: Lanes2) -> Lanes2 {
                Lanes2([self.0[0] $op o.0[0], self.0[1] $op o.0[1]])
            }
        }
        impl std::ops::$tra for Lanes2 {
            fn $fa(&mut self, o: Lanes2) {
                *self = std::ops::$tr::$f(*self, o);
            }
        }
    };
}
lanewise!(Add, add, +, AddAssign, add_assign);
lanewise!(Sub, sub, -, SubAssign, sub_assign);
lanewise!(Mul, mul, *, MulAssign, mul_assign);
impl std::ops::Div for Lanes2 {
    type Output = Lanes2;
    fn div(self, o: Lanes2) -> Lanes2 {
        Lanes2([self.0[0] / o.0[0], self.0[1] / o.0[1]])
    }
}
impl std::ops::Neg for Lanes2 {
    type Output = Lanes2;
    fn neg(self) -> Lanes2 {
        Lanes2([-self.0[0], -self.0[1]])
    }
}
impl dfsim::real::Real for Lanes2 {
    const LANES: usize = 2;
    fn splat(v: f64) -> Self {
        Lanes2([v, v])
    }
    fn abs(self) -> Self {
        Lanes2(self.0.map(f64::abs))
    }
    fn max(self, o: Self) -> Self {
        Lanes2([self.0[0].max(o.0[0]), self.0[1].max(o.0[1])])
    }
    fn min(self, o: Self) -> Self {
        Lanes2([self.0[0].min(o.0[0]), self.0[1].min(o.0[1])])
    }
    fn sqrt(self) -> Self {
        Lanes2(self.0.map(f64::sqrt))
    }
    fn floor(self) -> Self {
        Lanes2(self.0.map(f64::floor))
    }
    fn mul_add(self, a: Self, b: Self) -> Self {
        Lanes2([
            self.0[0].mul_add(a.0[0], b.0[0]),
            self.0[1].mul_add(a.0[1], b.0[1]),
        ])
    }
    fn select_gt(self, o: Self, a: Self, b: Self) -> Self {
        let pick = |i: usize| if self.0[i] > o.0[i] { a.0[i] } else { b.0[i] };
        Lanes2([pick(0), pick(1)])
    }
    fn all_finite(self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Lanes2(core::array::from_fn(f))
    }
}

#[test]
fn a_lane_generator_reproduces_scalar_sources_bit_for_bit() {
    let spec = reference_shapes().pop().unwrap().1; // lisa
    let filter = ShapingFilter::design(&spec.shape, FS).unwrap();
    let streams = |noise_seed| stream_for(SEED, noise_seed, 3, Side::Prototype);
    let mut scalar = [
        NoiseSource::new(&spec, FS, streams(10)).unwrap(),
        NoiseSource::new(&spec, FS, streams(11)).unwrap(),
    ];
    let mut rngs = [streams(10), streams(11)];
    let mut lanes = NoiseGenerator::<Lanes2>::new(&filter, white_sigma(spec.level, FS));
    for _ in 0..5000 {
        let w = Lanes2([standard_normal(&mut rngs[0]), standard_normal(&mut rngs[1])]);
        let y = lanes.next(w);
        for (i, s) in scalar.iter_mut().enumerate() {
            assert_eq!(y.0[i].to_bits(), s.next_sample().to_bits());
        }
    }
}

#[test]
fn lanes_of_mrg32k3a_streams_reproduce_scalar_sources_bit_for_bit() {
    let spec = reference_shapes().pop().unwrap().1; // lisa
    let filter = ShapingFilter::design(&spec.shape, FS).unwrap();
    let stream = |seed| Stream::new(Generator::Mrg32k3a, SEED, seed, 3, Side::Prototype);
    let mut scalar = [
        NoiseSource::new(&spec, FS, stream(10)).unwrap(),
        NoiseSource::new(&spec, FS, stream(11)).unwrap(),
    ];
    let normals: Vec<MrgNormal<f64>> = [10, 11]
        .map(|seed| MrgNormal::new(Mrg32k3a::for_source(SEED, seed, 3, Side::Prototype)))
        .to_vec();
    let mut white = MrgNormal::<Lanes2>::from_lanes(&normals);
    let mut lanes = NoiseGenerator::<Lanes2>::new(&filter, white_sigma(spec.level, FS));
    for _ in 0..5000 {
        let y = lanes.next(white.sample());
        for (i, s) in scalar.iter_mut().enumerate() {
            assert_eq!(y.0[i].to_bits(), s.next_sample().to_bits());
        }
    }
}

mod pairing;

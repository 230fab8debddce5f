//! Welch's averaged periodogram, as a one-sided amplitude spectral density.
//!
//! The tests verify generated noise against its declaration with it, and reports may use
//! it on trajectories. It is small on purpose: Hann window, 50 % overlap, mean removed per
//! segment, real-input FFT by `realfft` (a half-length complex FFT of `rustfft`).
//!
//! # Scaling
//! For segments `x_k[n]` of length `N`, window `w[n]` and `U = Σ w²`, the one-sided PSD is
//! `P[m] = c_m · ⟨|Σ w[n]·x_k[n]·e^{−j2πmn/N}|²⟩_k / (fs·U)` with `c_m = 2` for
//! `0 < m < N/2` and `c_m = 1` at DC and at the Nyquist bin, so that `Σ P[m]·fs/N` is the
//! mean square of the (windowed) signal. White noise of standard deviation σ then has
//! `ASD = √P = σ·√(2/fs)`, and a sine of amplitude `a` has `Σ P[m]·Δf = a²/2` over the bins
//! of its peak. The returned ASD is `√P`.

use realfft::{RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;

/// The number of segments [`welch_asd`] averages for `len` samples and segments of
/// `segment_len`, with 50 % overlap.
pub fn welch_averages(len: usize, segment_len: usize) -> usize {
    let hop = segment_len / 2;
    if segment_len < 2 || len < segment_len {
        0
    } else {
        (len - segment_len) / hop + 1
    }
}

/// The Welch estimate of the one-sided ASD of `x` sampled at `fs` Hz: `(freqs_hz, asd)` at
/// `m·fs/segment_len` for `m = 0..=segment_len/2`, in units of `x` per √Hz.
///
/// Hann window (periodic), 50 % overlap, segment means removed; trailing samples that do
/// not fill a segment are ignored.
///
/// # Panics
/// If `segment_len` is odd or below 2, or `x` is shorter than one segment.
pub fn welch_asd(x: &[f64], fs: f64, segment_len: usize) -> (Vec<f64>, Vec<f64>) {
    check(x, segment_len);
    let n = segment_len;
    WelchPlans::default().with_plan(n, |plan| plan.asd(x, fs))
}

/// The power of `x` in each band of `bands_hz` (inclusive edges, Hz): Σ `P[m]`·fs/N over the
/// bins of the Welch PSD of [`welch_asd`] inside the band, in units of `x`². This is the
/// mean square the band holds, without forming the ASD. A band with no bin gets 0.
///
/// # Panics
/// As [`welch_asd`]; and if `out` is shorter than `bands_hz`.
pub fn welch_band_powers(
    x: &[f64],
    fs: f64,
    segment_len: usize,
    bands_hz: &[[f64; 2]],
    out: &mut [f64],
) {
    check(x, segment_len);
    assert!(
        out.len() >= bands_hz.len(),
        "welch_band_powers: {} bands need as many outputs, got {}",
        bands_hz.len(),
        out.len()
    );
    let bins = band_bins(fs, segment_len, bands_hz);
    band_powers_in_bins(x, segment_len, &bins, out, &mut WelchPlans::default());
}

/// The bins `m` of a Welch PSD over segments of `segment_len` at `fs` Hz whose frequency
/// `m·fs/segment_len` lies in each band of `bands_hz` (inclusive edges); empty ranges for
/// bands with no bin. Computed once, they serve every channel of a run.
pub(crate) fn band_bins(
    fs: f64,
    segment_len: usize,
    bands_hz: &[[f64; 2]],
) -> Vec<core::ops::Range<usize>> {
    let n = segment_len;
    let df = fs / n as f64;
    let inside = |m: usize, band: &[f64; 2]| {
        let f = m as f64 * df;
        f >= band[0] && f <= band[1]
    };
    bands_hz
        .iter()
        .map(|band| {
            // f is increasing in m, so the bins inside a band are contiguous.
            let lo = (0..=n / 2).find(|&m| inside(m, band)).unwrap_or(0);
            let hi = (lo..=n / 2).take_while(|&m| inside(m, band)).last();
            hi.map_or(0..0, |hi| lo..hi + 1)
        })
        .collect()
}

/// [`welch_band_powers`] over bins found by [`band_bins`], with the plans of `plans`.
pub(crate) fn band_powers_in_bins(
    x: &[f64],
    segment_len: usize,
    bins: &[core::ops::Range<usize>],
    out: &mut [f64],
    plans: &mut WelchPlans,
) {
    check(x, segment_len);
    let n = segment_len;
    // Only the bins from the lowest band's first to the highest band's last are summed.
    let lo = bins.iter().filter(|r| !r.is_empty()).map(|r| r.start).min();
    let hi = bins.iter().map(|r| r.end).max().unwrap_or(0);
    let span = lo.map_or(0..0, |lo| lo..hi);
    plans.with_plan(n, |plan| {
        let k = plan.accumulate(x, span);
        // P[m]·fs/N = c_m · acc[m] / (U · K · N).
        let scale = 1.0 / (plan.u * k as f64 * n as f64);
        for (range, o) in bins.iter().zip(out.iter_mut()) {
            let mut sum = 0.0;
            for m in range.clone() {
                sum += one_sided(m, n) * plan.acc[m];
            }
            *o = sum * scale;
        }
    });
}

/// The arguments' conditions of [`welch_asd`].
fn check(x: &[f64], segment_len: usize) {
    let n = segment_len;
    assert!(
        n >= 2 && n.is_multiple_of(2),
        "welch_asd: segment_len = {n} must be even and ≥ 2"
    );
    assert!(
        x.len() >= n,
        "welch_asd: {} samples do not fill one segment of {n}",
        x.len()
    );
}

/// c_m: 2 for the bins that stand for a positive and a negative frequency, 1 at DC and at
/// the Nyquist bin.
fn one_sided(m: usize, n: usize) -> f64 {
    if m == 0 || m == n / 2 { 1.0 } else { 2.0 }
}

/// The mean of `x` (see [`four_way_sum`]).
fn mean_of(x: &[f64]) -> f64 {
    four_way_sum(x, |v| v) / x.len() as f64
}

/// Σ f(x_i) with four running sums: a single running sum is one long chain of dependent
/// additions, which the estimators waited on (the Welch segment means, the noise rms).
pub(crate) fn four_way_sum(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut sums = [0.0; 4];
    let quads = x.chunks_exact(4);
    let rest: f64 = quads.remainder().iter().map(|&v| f(v)).sum();
    for q in quads {
        for (s, &v) in sums.iter_mut().zip(q) {
            *s += f(v);
        }
    }
    (sums[0] + sums[1]) + (sums[2] + sums[3]) + rest
}

/// Plans kept per worker: the segment lengths in use at once (reports use a few).
const PLAN_CACHE: usize = 4;

/// Window, FFT plan and buffers per segment length, kept by a worker so that every run of
/// a campaign does not plan its ten transforms afresh (planning computes the twiddles with
/// sin/cos and cost more than the transforms). A plan is a pure function of the length,
/// so keeping it changes no result.
#[derive(Default)]
pub struct WelchPlans {
    plans: Vec<Plan>,
}

impl std::fmt::Debug for WelchPlans {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let lengths: Vec<usize> = self.plans.iter().map(|p| p.window.len()).collect();
        f.debug_struct("WelchPlans")
            .field("lengths", &lengths)
            .finish()
    }
}

impl WelchPlans {
    /// `f` with the plan for segments of `n`, made on first use.
    fn with_plan<R>(&mut self, n: usize, f: impl FnOnce(&mut Plan) -> R) -> R {
        let plans = &mut self.plans;
        if let Some(i) = plans.iter().position(|p| p.window.len() == n) {
            // Most recently used last: a campaign asks for one length over and over.
            let plan = plans.remove(i);
            plans.push(plan);
        } else {
            if plans.len() == PLAN_CACHE {
                plans.remove(0);
            }
            plans.push(Plan::new(n));
        }
        f(plans.last_mut().expect("a plan was just pushed"))
    }
}

/// What [`welch_asd`] needs for one segment length.
struct Plan {
    window: Vec<f64>,
    /// U = Σ w².
    u: f64,
    fft: std::sync::Arc<dyn RealToComplex<f64>>,
    input: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    /// Σ over segments of |X[m]|², m = 0..=N/2, of the last [`Plan::accumulate`] (only
    /// the bins it was asked for; the others are 0).
    acc: Vec<f64>,
}

impl Plan {
    fn new(n: usize) -> Self {
        let window: Vec<f64> = (0..n)
            .map(|i| {
                let s = (core::f64::consts::PI * i as f64 / n as f64).sin();
                s * s // Hann: ½(1 − cos(2πi/N)) = sin²(πi/N)
            })
            .collect();
        let u: f64 = window.iter().map(|w| w * w).sum();
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n);
        Plan {
            window,
            u,
            input: fft.make_input_vec(),
            spectrum: fft.make_output_vec(),
            scratch: fft.make_scratch_vec(),
            acc: vec![0.0; n / 2 + 1],
            fft,
        }
    }

    /// Sums |X_k[m]|² over the segments k of `x` into `self.acc`; returns their number K.
    /// Only the bins of `span` are summed: a band power needs no others.
    fn accumulate(&mut self, x: &[f64], span: core::ops::Range<usize>) -> usize {
        let n = self.window.len();
        let Plan {
            window,
            fft,
            input,
            spectrum,
            scratch,
            acc,
            ..
        } = self;
        acc.fill(0.0);
        let k = welch_averages(x.len(), n);
        for seg in 0..k {
            let chunk = &x[seg * (n / 2)..seg * (n / 2) + n];
            let mean = mean_of(chunk);
            for ((b, &v), &w) in input.iter_mut().zip(chunk).zip(window.iter()) {
                *b = (v - mean) * w;
            }
            // The bins 0..=N/2 of the real input's DFT; the others are their conjugates.
            fft.process_with_scratch(input, spectrum, scratch)
                .expect("buffers made by the plan have its lengths");
            for (a, b) in acc[span.clone()].iter_mut().zip(&spectrum[span.clone()]) {
                *a += b.norm_sqr();
            }
        }
        k
    }

    fn asd(&mut self, x: &[f64], fs: f64) -> (Vec<f64>, Vec<f64>) {
        let n = self.window.len();
        let k = self.accumulate(x, 0..n / 2 + 1);
        let scale = 1.0 / (fs * self.u * k as f64);
        let asd = self
            .acc
            .iter()
            .enumerate()
            .map(|(m, a)| (one_sided(m, n) * a * scale).sqrt())
            .collect();
        let freqs = (0..=n / 2).map(|m| m as f64 * fs / n as f64).collect();
        (freqs, asd)
    }
}

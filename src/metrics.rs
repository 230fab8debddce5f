//! Similarity metrics between the prototype and the scaled-up model.
//!
//! For each channel c the model's value is scaled up by 1/λ_c and compared with the
//! prototype at the homologous time t' = t/λ_t, which is the same step index on both sides
//! because the model's step is λ_t times the prototype's. Over the N samples after each step:
//! ```text
//! nrmse_c   = sqrt( Σ (c_model/λ_c − c')² / N ) / max|c'|
//! max_err_c = max |c_model/λ_c − c'| / max|c'|
//! ```
//! When the prototype channel is identically zero the normaliser is zero: the metric is 0
//! when the scaled model is also identically zero, and +∞ otherwise.
//! The accumulator is streaming (no trajectory is stored) and allocation-free.

use crate::real::Real;

/// The compared channels, in column order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Platform x (m).
    X,
    /// Platform y (m).
    Y,
    /// Attitude φ (rad).
    Phi,
    /// Test mass 1 (m).
    X1,
    /// Test mass 2 (m).
    X2,
    /// Every thruster's thrust (N), pooled.
    Thrust,
}

impl Channel {
    /// All channels, in column order.
    pub const ALL: [Channel; 6] = [
        Channel::X,
        Channel::Y,
        Channel::Phi,
        Channel::X1,
        Channel::X2,
        Channel::Thrust,
    ];

    /// Column-name stem: `nrmse_{name}`.
    pub fn name(self) -> &'static str {
        match self {
            Channel::X => "x",
            Channel::Y => "y",
            Channel::Phi => "phi",
            Channel::X1 => "x1",
            Channel::X2 => "x2",
            Channel::Thrust => "thrust",
        }
    }

    /// SI unit of the channel's values.
    pub fn unit(self) -> &'static str {
        match self {
            Channel::Phi => "rad",
            Channel::Thrust => "N",
            _ => "m",
        }
    }
}

/// Metrics of one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelMetrics {
    /// Normalised root-mean-square error (dimensionless).
    pub nrmse: f64,
    /// Normalised maximum error (dimensionless).
    pub max_err: f64,
    /// max |c'| of the prototype, prototype units.
    pub peak_prototype: f64,
    /// max |c| of the model as it ran, model units.
    pub peak_model: f64,
}

/// Streaming sums of one channel, per lane: Σe², max|e|, max|c'| and max|c| with
/// e = c/λ_c − c' (rounded once, by a fused multiply-add). The running maxima use
/// [`Real::max_acc`], equal to `f64::max` for accumulators that start at 0.
#[derive(Debug, Clone, Copy)]
pub struct Sums<T> {
    pub(crate) sum_sq_err: T,
    pub(crate) max_abs_err: T,
    pub(crate) max_abs_proto: T,
    pub(crate) max_abs_model: T,
}

impl<T: Real> Sums<T> {
    /// Every sum at +0.
    #[inline(always)]
    pub fn zero() -> Self {
        Self {
            sum_sq_err: T::zero(),
            max_abs_err: T::zero(),
            max_abs_proto: T::zero(),
            max_abs_model: T::zero(),
        }
    }

    /// Adds one sample (`count` = `None`) or one held for `count` steps: the same as
    /// `count` single samples in exact arithmetic (the maxima are idempotent, the squares
    /// add up to count·e²), with two roundings (count·e, then the fused add) instead of
    /// `count` roundings of the sum. A count of 1 is a single sample exactly, since
    /// 1·e = e.
    ///
    /// `NONNEG`: the values are known to be ≥ 0 (or −0), so |p| = p and |m| = m and the
    /// maxima skip the absolute values with the same bits (an accumulator starts at +0
    /// and max(−0, +0) keeps +0). `PROTO_PEAK`: track max|c'|; a traced prototype's
    /// trace holds it already (`sim::trace`).
    #[inline(always)]
    pub fn add<const NONNEG: bool, const PROTO_PEAK: bool>(
        &mut self,
        proto: T,
        model: T,
        inv_scale: T,
        count: Option<T>,
    ) {
        let e = model.mul_add(inv_scale, -proto);
        let ce = match count {
            Some(n) => n * e,
            None => e,
        };
        self.sum_sq_err = ce.mul_add(e, self.sum_sq_err);
        self.max_abs_err = self.max_abs_err.max_acc(e.abs());
        let (p, m) = if NONNEG {
            (proto, model)
        } else {
            (proto.abs(), model.abs())
        };
        self.max_abs_model = self.max_abs_model.max_acc(m);
        if PROTO_PEAK {
            self.max_abs_proto = self.max_abs_proto.max_acc(p);
        }
    }

    /// Lane `l`'s metrics over `n` samples; `inv_scale` is that lane's 1/λ_c.
    ///
    /// The scaled peak max |m·s| is max |m| times s: rounding is monotone, so for s > 0 the
    /// largest rounded product is the rounded product of the largest |m|, to the bit, and
    /// the loop need not track it.
    ///
    /// `proto_peak` is the prototype's peak when a trace holds it instead of these sums.
    #[inline(always)]
    pub fn finish(
        &self,
        l: usize,
        n: u64,
        inv_scale: f64,
        proto_peak: Option<f64>,
    ) -> ChannelMetrics {
        let max_abs_model = self.max_abs_model.lane(l);
        ChannelMetrics::from_sums(
            [
                self.sum_sq_err.lane(l),
                self.max_abs_err.lane(l),
                proto_peak.unwrap_or_else(|| self.max_abs_proto.lane(l)),
                max_abs_model,
                max_abs_model * inv_scale,
            ],
            n,
        )
    }
}

impl ChannelMetrics {
    /// The metrics from streaming sums `[Σe², max|e|, max|c'|, max|c|, max|c/λ|]` over `n`
    /// samples, where e = c/λ − c'. The one place that normalises, shared by
    /// [`Accumulator`] and the lane kernel's per-lane sums so both finish alike.
    pub fn from_sums(sums: [f64; 5], n: u64) -> Self {
        let [
            sum_sq_err,
            max_abs_err,
            max_abs_proto,
            max_abs_model,
            max_abs_scaled,
        ] = sums;
        let norm = |v: f64| {
            if max_abs_proto > 0.0 {
                v / max_abs_proto
            } else if max_abs_scaled == 0.0 && v == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        };
        let rms = if n == 0 {
            0.0
        } else {
            (sum_sq_err / n as f64).sqrt()
        };
        ChannelMetrics {
            nrmse: norm(rms),
            max_err: norm(max_abs_err),
            peak_prototype: max_abs_proto,
            peak_model: max_abs_model,
        }
    }
}

/// Accumulates the metrics of every channel over a paired run, one sample at a time:
/// [`Sums`] for a single run, as the stage-by-stage reference loop feeds them.
#[derive(Debug, Clone)]
pub struct Accumulator {
    sums: [Sums<f64>; 6],
    inv_scale: [f64; 6],
    /// State samples added.
    n: u64,
    /// Thrust samples added (pooled over thrusters).
    n_thrust: u64,
}

impl Accumulator {
    /// `scale[c]` is λ_c, the model-over-prototype factor of channel c.
    pub fn new(scale: [f64; 6]) -> Self {
        Self {
            sums: [Sums::zero(); 6],
            inv_scale: scale.map(|s| 1.0 / s),
            n: 0,
            n_thrust: 0,
        }
    }

    /// Adds one homologous sample of the five state channels.
    #[inline(always)]
    pub fn add_state(&mut self, proto: &[f64; 5], model: &[f64; 5]) {
        for c in 0..5 {
            self.sums[c].add::<false, true>(proto[c], model[c], self.inv_scale[c], None);
        }
        self.n += 1;
    }

    /// Adds one homologous sample of the thrusts (pooled over thrusters).
    #[inline(always)]
    pub fn add_thrusts(&mut self, proto: &[f64], model: &[f64]) {
        for (p, m) in proto.iter().zip(model) {
            self.sums[5].add::<false, true>(*p, *m, self.inv_scale[5], None);
            self.n_thrust += 1;
        }
    }

    /// The metrics so far, in [`Channel::ALL`] order.
    pub fn finish(&self) -> [ChannelMetrics; 6] {
        core::array::from_fn(|c| {
            let n = if c == 5 { self.n_thrust } else { self.n };
            self.sums[c].finish(0, n, self.inv_scale[c], None)
        })
    }
}

/// Spectral similarity of a noisy run, per state channel (x, y, φ, x1, x2).
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseMetrics {
    /// rms of the prototype channel over the control instants (prototype units).
    pub rms_prototype: [f64; 5],
    /// rms of the scaled-up model channel (prototype units).
    pub rms_model: [f64; 5],
    /// Per declared band, the band ASD ratio of the scaled model to the prototype:
    /// sqrt(Σ_band PSD_model / Σ_band PSD_prototype), Welch (Hann, 50 % overlap) on the
    /// homologous control-instant samples at the prototype's rate 1/Ts'.
    pub asd_ratio: Vec<[f64; 5]>,
}

/// The invariant of the `metrics` table on `ok` rows, as `schemas/metrics.md` ends.
pub const OK_ROW_INVARIANT_MD: &str = "
## Invariant: an `ok` row has only finite metrics

On a row whose `status` is `ok`, every metric column (`pi_max_rel_error`, `nrmse_*`,
`max_err_*`, `peak_*`, `peak_model_*`, `rms_*`, `rms_model_*`, `asd_ratio_*`) is a finite
number: never NaN, never ±∞. The campaign is refused at load where non-finiteness is
predictable (a scale factor that is not a normal number in [1e-12, 1e12], a
`welch_segment` longer than the noise record); otherwise a run that finishes with a
non-finite metric gets the status `non_finite`, and its `message` names the first such
column. Rows of the other statuses may hold NaN metrics (an `invalid` row has no metrics).
";

/// The first metric of a run that is NaN or ±∞, as its column name and value, in the
/// column order of `schemas/metrics.md`; `None` when every one is finite.
///
/// An `ok` row carries only finite metrics (the invariant of `schemas/metrics.md`): the
/// engine gives a run this finds anything in a non-ok status naming the column.
pub fn first_non_finite(
    channels: &[ChannelMetrics; 6],
    noise: Option<&NoiseMetrics>,
) -> Option<(String, f64)> {
    let ch = |c: usize| Channel::ALL[c].name();
    let per_channel = |stem: &str, v: &dyn Fn(&ChannelMetrics) -> f64| {
        (0..6).find_map(|c| {
            let x = v(&channels[c]);
            (!x.is_finite()).then(|| (format!("{stem}_{}", ch(c)), x))
        })
    };
    let find_noise = |n: &NoiseMetrics| {
        let rms = (0..5).find_map(|c| {
            [("rms", n.rms_prototype[c]), ("rms_model", n.rms_model[c])]
                .into_iter()
                .find(|(_, x)| !x.is_finite())
                .map(|(stem, x)| (format!("{stem}_{}", ch(c)), x))
        });
        let asd = || {
            n.asd_ratio.iter().enumerate().find_map(|(b, band)| {
                (0..5).find_map(|c| {
                    let x = band[c];
                    (!x.is_finite()).then(|| (format!("asd_ratio_{}_band{b}", ch(c)), x))
                })
            })
        };
        rms.or_else(asd)
    };
    let peaks = || {
        (0..6).find_map(|c| {
            let m = &channels[c];
            [("peak", m.peak_prototype), ("peak_model", m.peak_model)]
                .into_iter()
                .find(|(_, x)| !x.is_finite())
                .map(|(stem, x)| (format!("{stem}_{}", ch(c)), x))
        })
    };
    per_channel("nrmse", &|m| m.nrmse)
        .or_else(|| per_channel("max_err", &|m| m.max_err))
        .or_else(peaks)
        .or_else(|| noise.and_then(find_noise))
}

/// Root mean square of `v` (0 when empty), summed four ways (one sum would be a chain of
/// dependent additions as long as the run).
fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    (crate::noise::welch::four_way_sum(v, |x| x * x) / v.len() as f64).sqrt()
}

/// Recorded (x, y, φ, x1, x2) samples of one run, one row per control instant, wherever
/// they are stored: rows of five, one lane of a `[instant][coordinate][lane]` buffer, or
/// one series per coordinate.
#[derive(Clone, Copy, Debug)]
pub struct SampleView<'a> {
    data: &'a [f64],
    len: usize,
    /// Values from one instant to the next.
    row: usize,
    /// Values from one coordinate to the next.
    coord: usize,
    /// Position of the first instant's x.
    first: usize,
}

impl<'a> SampleView<'a> {
    /// Rows of (x, y, φ, x1, x2).
    pub fn rows(rows: &'a [[f64; 5]]) -> Self {
        SampleView {
            data: rows.as_flattened(),
            len: rows.len(),
            row: 5,
            coord: 1,
            first: 0,
        }
    }

    /// Lane `lane` of `lanes`, its first `len` instants, in a `[instant][coordinate][lane]`
    /// buffer.
    ///
    /// # Panics
    /// If `data` holds fewer than `len` instants of `lanes` lanes, or `lane ≥ lanes`.
    pub fn lane(data: &'a [f64], lanes: usize, lane: usize, len: usize) -> Self {
        assert!(
            lane < lanes && data.len() >= len * 5 * lanes,
            "samples out of range"
        );
        SampleView {
            data,
            len,
            row: 5 * lanes,
            coord: lanes,
            first: lane,
        }
    }

    /// The first `len` instants of five series, `[coordinate][instant]`, each `stride`
    /// values after the last.
    ///
    /// # Panics
    /// If `len > stride` or `data` holds fewer than five series of `stride`.
    pub fn columns(data: &'a [f64], stride: usize, len: usize) -> Self {
        assert!(
            len <= stride && data.len() >= 5 * stride,
            "samples out of range"
        );
        SampleView {
            data,
            len,
            row: 1,
            coord: stride,
            first: 0,
        }
    }

    /// Number of instants.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Coordinate `c`'s series when it is stored contiguously.
    fn column(&self, c: usize) -> Option<&'a [f64]> {
        let start = self.first + c * self.coord;
        (self.row == 1).then(|| &self.data[start..start + self.len])
    }

    /// Coordinate `c` of the first `out.len()` instants into `out` (at most `len`).
    fn channel(&self, c: usize, out: &mut [f64]) {
        let start = self.first + c * self.coord;
        let column = self.data.get(start..).unwrap_or_default();
        if self.row == 1 {
            out.copy_from_slice(&column[..out.len()]);
            return;
        }
        for (o, v) in out.iter_mut().zip(column.iter().step_by(self.row)) {
            *o = *v;
        }
    }
}

/// Computes [`NoiseMetrics`] from the control-instant samples of both sides.
///
/// The model's samples are homologous (the same index is the same t'), so the scaled-up
/// model series is a series at the prototype's rate and both spectra share one grid.
pub fn noise_metrics(
    proto: SampleView<'_>,
    model: SampleView<'_>,
    scale: [f64; 5],
    fs_hz: f64,
    config: &crate::noise::NoiseConfig,
    plans: &mut crate::noise::welch::WelchPlans,
) -> NoiseMetrics {
    let n = proto.len().min(model.len());
    let mut rms_prototype = [0.0; 5];
    let mut rms_model = [0.0; 5];
    let mut asd_ratio = vec![[f64::NAN; 5]; config.bands_hz.len()];
    let mut pc_buf = vec![0.0; n];
    let mut mc = vec![0.0; n];
    let bands = &config.bands_hz;
    let mut pp = vec![0.0; bands.len()];
    let mut pm = vec![0.0; bands.len()];
    let bins = crate::noise::welch::band_bins(fs_hz, config.welch_segment, bands);
    for c in 0..5 {
        // One division per channel rather than per sample (the spectra are estimates; the
        // last bit of a sample is far below their statistical error).
        let inv_scale = 1.0 / scale[c];
        let pc = match proto.column(c) {
            Some(series) => &series[..n],
            None => {
                proto.channel(c, &mut pc_buf);
                &pc_buf[..]
            }
        };
        match model.column(c) {
            Some(series) => {
                for (o, v) in mc.iter_mut().zip(series) {
                    *o = v * inv_scale;
                }
            }
            None => {
                model.channel(c, &mut mc);
                for v in &mut mc {
                    *v *= inv_scale;
                }
            }
        }
        rms_prototype[c] = rms(pc);
        rms_model[c] = rms(&mc);
        if bands.is_empty() || n < config.welch_segment {
            continue;
        }
        // Σ_band PSD_m / Σ_band PSD_p is the ratio of the band powers: the bin width and
        // the PSD's normalisation cancel.
        crate::noise::welch::band_powers_in_bins(pc, config.welch_segment, &bins, &mut pp, plans);
        crate::noise::welch::band_powers_in_bins(&mc, config.welch_segment, &bins, &mut pm, plans);
        for (b, (&sp, &sm)) in pp.iter().zip(&pm).enumerate() {
            asd_ratio[b][c] = if sp > 0.0 {
                (sm / sp).sqrt()
            } else if sm == 0.0 {
                1.0
            } else {
                f64::INFINITY
            };
        }
    }
    NoiseMetrics {
        rms_prototype,
        rms_model,
        asd_ratio,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The three layouts give the same channels, and an empty recording gives empty ones.
    #[test]
    fn sample_views_read_rows_and_lanes_alike() {
        let rows: Vec<[f64; 5]> = (0..7)
            .map(|k| core::array::from_fn(|c| (10 * k + c) as f64))
            .collect();
        // The same samples as lane 2 of 4, `[instant][coordinate][lane]`.
        let mut lanes = vec![f64::NAN; 7 * 5 * 4];
        for (k, r) in rows.iter().enumerate() {
            for (c, v) in r.iter().enumerate() {
                lanes[k * 20 + c * 4 + 2] = *v;
            }
        }
        // And as five series of stride 9 (two unused values after each).
        let mut columns = vec![f64::NAN; 5 * 9];
        for (k, r) in rows.iter().enumerate() {
            for (c, v) in r.iter().enumerate() {
                columns[c * 9 + k] = *v;
            }
        }
        let (a, b) = (SampleView::rows(&rows), SampleView::lane(&lanes, 4, 2, 7));
        let d = SampleView::columns(&columns, 9, 7);
        for c in 0..5 {
            let (mut x, mut y, mut z) = (vec![0.0; 7], vec![0.0; 7], vec![0.0; 7]);
            a.channel(c, &mut x);
            b.channel(c, &mut y);
            d.channel(c, &mut z);
            assert_eq!(x, y);
            assert_eq!(x, z);
            assert_eq!(d.column(c), Some(&x[..]));
            assert_eq!(x[3], (30 + c) as f64);
        }
        assert_eq!(a.column(0), None);
        let empty = SampleView::lane(&[], 4, 3, 0);
        assert!(empty.is_empty());
        empty.channel(4, &mut []);
        SampleView::rows(&[]).channel(4, &mut []);
    }

    #[test]
    fn exact_scaling_gives_zero_and_offsets_give_their_size() {
        let mut a = Accumulator::new([0.5, 1.0, 1.0, 1.0, 1.0, 2.0]);
        for k in 0..4 {
            let p = [k as f64, 1.0, 0.0, 0.0, 0.0];
            // x scaled exactly; y off by 0.1 everywhere; φ identically zero on both sides.
            a.add_state(&p, &[0.5 * k as f64, 1.1, 0.0, 0.0, 1e-3]);
            a.add_thrusts(&[1.0, 2.0], &[2.0, 4.0]);
        }
        let m = a.finish();
        assert_eq!(m[0].nrmse, 0.0);
        assert_eq!(m[0].peak_prototype, 3.0);
        assert_eq!(m[0].peak_model, 1.5);
        assert!((m[1].nrmse - 0.1).abs() < 1e-15);
        assert!((m[1].max_err - 0.1).abs() < 1e-15);
        assert_eq!(m[2].nrmse, 0.0);
        assert_eq!(m[4].nrmse, f64::INFINITY);
        assert_eq!(m[5].nrmse, 0.0);
    }
}

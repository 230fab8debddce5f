//! Many runs summarised at a fixed size: quantiles and a histogram of a column, the
//! points of a CDF, and the cells of a heat-map axis.
//!
//! A campaign may hold 10⁶ runs, and the report must not grow with them: every figure and
//! table here has a bounded number of points, cells or bars, whatever the run count.

use super::data::{Column, MetricsTable};
use super::error::PlotError;
use super::units::{short, significant};

/// Distinct values listed one by one in the report; a column with more is summarised.
pub const LISTED_VALUES_MAX: usize = 12;
/// Bars of a column's histogram.
pub const HISTOGRAM_BARS: usize = 20;
/// Points of a CDF line drawn from more runs than this; fewer runs draw every step.
pub const CDF_POINTS: usize = 400;
/// Cells along a heat-map axis: a column with more distinct values is binned.
pub const HEAT_CELLS_MAX: usize = 16;

/// The quantile probabilities a summary reports.
pub const QUANTILES: [f64; 5] = [0.05, 0.25, 0.5, 0.75, 0.95];

/// The p-quantile of ascending `sorted` values, interpolated linearly between order
/// statistics (Hyndman and Fan's type 7, the default of R and NumPy). `sorted` must not
/// be empty.
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    assert!(!sorted.is_empty(), "a quantile of no values");
    let h = p.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (i, t) = (h.floor() as usize, h - h.floor());
    let next = sorted[(i + 1).min(sorted.len() - 1)];
    sorted[i] + t * (next - sorted[i])
}

/// A numeric column's finite values in a fixed size: count, range, quantiles and a
/// histogram of equal-width bars over the range.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Finite values.
    pub count: usize,
    /// Distinct finite values.
    pub distinct: usize,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// The [`QUANTILES`], in order.
    pub quantiles: [f64; 5],
    /// Values per bar, [`HISTOGRAM_BARS`] bars over [min, max] (one bar when min = max).
    pub histogram: Vec<usize>,
}

impl Summary {
    /// The summary of the finite `values`; `None` when there is none.
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let (min, max) = (v[0], v[v.len() - 1]);
        let distinct = 1 + v.windows(2).filter(|w| w[0] != w[1]).count();
        let bars = if max > min { HISTOGRAM_BARS } else { 1 };
        let mut histogram = vec![0; bars];
        for &x in &v {
            histogram[bin_of(x, min, max, bars)] += 1;
        }
        Some(Summary {
            count: v.len(),
            distinct,
            min,
            max,
            quantiles: QUANTILES.map(|p| quantile(&v, p)),
            histogram,
        })
    }
}

/// The bin of `x` among `n` equal-width bins over [lo, hi], the last one closed.
fn bin_of(x: f64, lo: f64, hi: f64, n: usize) -> usize {
    if hi <= lo {
        return 0;
    }
    (((x - lo) / (hi - lo) * n as f64) as usize).min(n - 1)
}

/// The points of the empirical CDF of ascending `sorted` values, with `map` applied to
/// the values (log10 on a log axis) and the line running from `from` to `to`.
///
/// Up to [`CDF_POINTS`] values, it is the exact staircase; above, the fraction of values
/// ≤ x at [`CDF_POINTS`] evenly spaced x (in mapped units), so the line's size does not
/// grow with the runs.
pub fn cdf_points(sorted: &[f64], map: impl Fn(f64) -> f64, from: f64, to: f64) -> Vec<(f64, f64)> {
    let n = sorted.len().max(1) as f64;
    let mut pts = vec![(from, 0.0)];
    if sorted.len() <= CDF_POINTS {
        for (i, &x) in sorted.iter().enumerate() {
            let x = map(x);
            pts.push((x, i as f64 / n));
            pts.push((x, (i + 1) as f64 / n));
        }
    } else {
        let mapped: Vec<f64> = sorted.iter().map(|&x| map(x)).collect();
        let (lo, hi) = (mapped[0], mapped[mapped.len() - 1]);
        for k in 0..=CDF_POINTS {
            let x = lo + (hi - lo) * k as f64 / CDF_POINTS as f64;
            let below = mapped.partition_point(|&v| v <= x);
            pts.push((x, below as f64 / n));
        }
    }
    if !sorted.is_empty() {
        pts.push((to, 1.0));
    }
    pts
}

/// How a heat-map axis groups runs into cells.
#[derive(Debug, Clone, PartialEq)]
pub enum CellAxis {
    /// One cell per distinct value (a grid axis), ascending.
    Values(Vec<f64>),
    /// One cell per word (a word axis), in sorted order.
    Words(Vec<String>),
    /// [`HEAT_CELLS_MAX`] equal-width bins over [lo, hi], for a column with more distinct
    /// values (a dispersed parameter, a metric).
    Bins {
        /// Lower edge of the first bin.
        lo: f64,
        /// Upper edge of the last bin.
        hi: f64,
        /// Number of bins.
        n: usize,
    },
}

impl CellAxis {
    /// The cells of column `name` of `table`, and each row's cell (`None` for a null or
    /// non-finite value).
    pub fn of(table: &MetricsTable, name: &str) -> Result<(Self, Vec<Option<usize>>), PlotError> {
        if let Some(Column::Str { values, .. }) = table.column(name) {
            let mut words: Vec<String> = values.iter().flatten().cloned().collect();
            words.sort();
            words.dedup();
            let cells = (values.iter())
                .map(|w| w.as_ref().and_then(|w| words.binary_search(w).ok()))
                .collect();
            return Ok((CellAxis::Words(words), cells));
        }
        let v = super::data::MetricsExt::numeric(table, name)?;
        let mut distinct: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        if distinct.len() <= HEAT_CELLS_MAX {
            let cells = (v.iter())
                .map(|x| distinct.binary_search_by(|d| d.total_cmp(x)).ok())
                .collect();
            return Ok((CellAxis::Values(distinct), cells));
        }
        let (lo, hi, n) = (distinct[0], distinct[distinct.len() - 1], HEAT_CELLS_MAX);
        let cells = (v.iter())
            .map(|&x| x.is_finite().then(|| bin_of(x, lo, hi, n)))
            .collect();
        Ok((CellAxis::Bins { lo, hi, n }, cells))
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        match self {
            CellAxis::Values(v) => v.len(),
            CellAxis::Words(w) => w.len(),
            CellAxis::Bins { n, .. } => *n,
        }
    }

    /// Whether the axis has no cell (no finite value, no word).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The label of each cell: the value, the word, or the bin's centre.
    pub fn labels(&self) -> Vec<String> {
        match self {
            CellAxis::Values(v) => v.iter().map(|&x| short(x, 3)).collect(),
            CellAxis::Words(w) => w.clone(),
            &CellAxis::Bins { lo, hi, n } => {
                let width = (hi - lo) / n as f64;
                (0..n)
                    .map(|k| significant(lo + (k as f64 + 0.5) * width, 3))
                    .collect()
            }
        }
    }

    /// What the axis title adds: the bin width of a binned axis.
    pub fn note(&self) -> String {
        match self {
            &CellAxis::Bins { lo, hi, n } => {
                format!(" ({n} bins of {})", significant((hi - lo) / n as f64, 3))
            }
            _ => String::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.25), 2.0);
        // h = 0.1 · 4 = 0.4: 1 + 0.4 · (2 − 1)
        assert!((quantile(&v, 0.1) - 1.4).abs() < 1e-15);
        assert_eq!(quantile(&[7.0], 0.95), 7.0);
    }

    #[test]
    fn a_summary_counts_every_finite_value_once() {
        let values: Vec<f64> = (0..1000).map(f64::from).chain([f64::NAN]).collect();
        let s = Summary::of(&values).unwrap();
        assert_eq!(
            (s.count, s.distinct, s.min, s.max),
            (1000, 1000, 0.0, 999.0)
        );
        assert_eq!(s.histogram.len(), HISTOGRAM_BARS);
        assert_eq!(s.histogram.iter().sum::<usize>(), 1000);
        // 1000 values over 20 equal bars of width 49.95: 50 each.
        assert!(s.histogram.iter().all(|&n| n == 50), "{:?}", s.histogram);
        assert_eq!(s.quantiles[2], 499.5);
        let one = Summary::of(&[2.0, 2.0]).unwrap();
        assert_eq!((one.distinct, one.histogram.clone()), (1, vec![2]));
        assert!(Summary::of(&[f64::NAN]).is_none());
    }

    #[test]
    fn a_cdf_of_many_runs_has_a_fixed_number_of_points() {
        let many: Vec<f64> = (0..100_000).map(|i| f64::from(i) / 100_000.0).collect();
        let pts = cdf_points(&many, |x| x, -0.1, 1.1);
        assert_eq!(pts.len(), CDF_POINTS + 3);
        // At x = 0.5 (k = 200), half the values (and the one at 0.5) are ≤ x.
        let (x, f) = pts[1 + CDF_POINTS / 2];
        assert!(
            (x - 0.499995).abs() < 1e-9 && (f - 0.5).abs() < 1e-4,
            "{x} {f}"
        );
        assert_eq!(pts.last(), Some(&(1.1, 1.0)));
        let few = cdf_points(&[1.0, 2.0], |x| x, 0.0, 3.0);
        assert_eq!(
            few,
            [
                (0.0, 0.0),
                (1.0, 0.0),
                (1.0, 0.5),
                (2.0, 0.5),
                (2.0, 1.0),
                (3.0, 1.0)
            ]
        );
    }
}

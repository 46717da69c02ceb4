//! Tukey box-plot statistics.
//!
//! Quartiles use numpy's default `percentile` method (`"linear"`, Hyndman & Fan type 7); whiskers and outliers
//! follow matplotlib's `boxplot` (`whis = 1.5`): each whisker reaches the most extreme datum within 1.5 IQR of its
//! quartile, and everything beyond the whiskers is an outlier.

/// How far the whiskers reach, in interquartile ranges (matplotlib's `whis`).
const WHISKER_IQR: f64 = 1.5;

/// The finite values of a series, sorted ascending, and how many non-finite ones (NaN, ±∞) were dropped.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Cleaned {
    pub sorted: Vec<f64>,
    pub dropped: usize,
}

/// Drops the non-finite values of `values` and sorts the rest.
pub(super) fn clean(values: &[f64]) -> Cleaned {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    Cleaned { dropped: values.len() - sorted.len(), sorted }
}

/// The five numbers a box plot draws, plus the mean, in data units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BoxStats {
    pub whisker_low: f64,
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub whisker_high: f64,
    pub mean: f64,
}

impl BoxStats {
    /// Computes the statistics of finite, ascending `sorted` data; `None` when it is empty.
    pub fn from_sorted(sorted: &[f64]) -> Option<Self> {
        let q1 = quantile_sorted(sorted, 0.25)?;
        let median = quantile_sorted(sorted, 0.5)?;
        let q3 = quantile_sorted(sorted, 0.75)?;
        let reach = WHISKER_IQR * (q3 - q1);
        // As matplotlib: the whisker ends at the most extreme datum inside the fence, but never inside the box.
        let whisker_low = sorted.iter().copied().find(|&v| v >= q1 - reach).map_or(q1, |v| v.min(q1));
        let whisker_high = sorted.iter().rev().copied().find(|&v| v <= q3 + reach).map_or(q3, |v| v.max(q3));
        let mean = sorted.iter().sum::<f64>() / sorted.len() as f64;
        Some(Self { whisker_low, q1, median, q3, whisker_high, mean })
    }

    /// Whether `value` lies beyond the whiskers.
    pub fn is_outlier(&self, value: f64) -> bool {
        value < self.whisker_low || value > self.whisker_high
    }
}

/// The `p`-quantile (`0 ≤ p ≤ 1`) of ascending `sorted` data by linear interpolation between closest ranks, as
/// numpy's `percentile(..., method="linear")`; `None` for empty data.
pub(super) fn quantile_sorted(sorted: &[f64], p: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let rank = p.clamp(0.0, 1.0) * last as f64;
    let below = rank.floor();
    // `below` lies in 0..=last, so the conversion is exact.
    let i = below as usize;
    let lower = sorted[i];
    let upper = sorted.get(i + 1).copied().unwrap_or(lower);
    Some(lower + (rank - below) * (upper - lower))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(values: &[f64]) -> BoxStats {
        BoxStats::from_sorted(&clean(values).sorted).expect("non-empty")
    }

    #[test]
    fn quartiles_match_numpy_linear() {
        // np.percentile(x, [25, 50, 75]) for each x.
        let cases: [(&[f64], [f64; 3]); 4] = [
            (&[1.0, 2.0, 3.0, 4.0], [1.75, 2.5, 3.25]),
            (&[1.0, 2.0, 3.0, 4.0, 5.0], [2.0, 3.0, 4.0]),
            (&[7.0, 15.0, 36.0, 39.0, 40.0, 41.0], [20.25, 37.5, 39.75]),
            (&[42.0], [42.0, 42.0, 42.0]),
        ];
        for (data, [q1, median, q3]) in cases {
            let s = stats(data);
            assert_eq!((s.q1, s.median, s.q3), (q1, median, q3), "data {data:?}");
        }
    }

    #[test]
    fn whiskers_and_outliers_match_matplotlib() {
        // q1 = 2, q3 = 4, fences at -1 and 7: 100 is an outlier, the upper whisker stops at 4.
        let s = stats(&[100.0, 3.0, 1.0, 4.0, 2.0]);
        assert_eq!((s.whisker_low, s.whisker_high), (1.0, 4.0));
        assert!(s.is_outlier(100.0));
        assert!(!s.is_outlier(1.0));
        assert_eq!(s.mean, 22.0);
    }

    #[test]
    fn whiskers_never_end_inside_the_box() {
        // Two points: q1 = 0.25, q3 = 0.75, both data within the fences, whiskers at the data.
        let s = stats(&[0.0, 1.0]);
        assert_eq!((s.whisker_low, s.whisker_high), (0.0, 1.0));
        let s = stats(&[5.0, 5.0, 5.0]);
        assert_eq!((s.whisker_low, s.q1, s.q3, s.whisker_high), (5.0, 5.0, 5.0, 5.0));
    }

    #[test]
    fn non_finite_values_are_dropped_and_counted() {
        let c = clean(&[3.0, f64::NAN, 1.0, f64::INFINITY, 2.0, f64::NEG_INFINITY]);
        assert_eq!(c.sorted, [1.0, 2.0, 3.0]);
        assert_eq!(c.dropped, 3);
    }

    #[test]
    fn empty_data_has_no_statistics() {
        assert_eq!(BoxStats::from_sorted(&[]), None);
        assert_eq!(quantile_sorted(&[], 0.5), None);
    }
}

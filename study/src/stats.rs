//! Descriptive statistics and paired comparisons for the study's measurements.
//!
//! * [`mean`], [`std_dev`], [`median`] and [`quantile`] follow NumPy's definitions
//!   (`np.mean`, `np.std(ddof=1)`, `np.median`, `np.quantile` with its default `'linear'`
//!   method, Hyndman and Fan's type 7).
//! * [`box_stats`] gives Tukey's box-plot summary as Matplotlib draws it by default
//!   (`matplotlib.cbook.boxplot_stats` with `whis = 1.5`).
//! * [`wilcoxon_signed_rank`] is the Wilcoxon signed-rank test for paired samples, computed as
//!   `scipy.stats.wilcoxon(x, y, zero_method='wilcox', correction=False,
//!   alternative='two-sided', method='auto')` does in SciPy 1.17, with the matched-pairs
//!   rank-biserial correlation as effect size.
//! * [`holm`] adjusts a family of p-values by Holm's step-down method.
//!
//! Undefined results are NaN, as in NumPy: the mean of no values, the standard deviation of
//! fewer than two, any statistic of data containing NaN.
//!
//! # References
//!
//! * F. Wilcoxon, "Individual comparisons by ranking methods", Biometrics Bulletin 1(6), 80–83,
//!   1945.
//! * S. Holm, "A simple sequentially rejective multiple test procedure", Scandinavian Journal of
//!   Statistics 6(2), 65–70, 1979.
//! * D. S. Kerby, "The simple difference formula: an approach to teaching nonparametric
//!   correlation", Comprehensive Psychology 3, 11.IT.3.1, 2014.
//! * R. J. Hyndman and Y. Fan, "Sample quantiles in statistical packages", The American
//!   Statistician 50(4), 361–365, 1996.
//! * J. W. Tukey, "Exploratory Data Analysis", Addison-Wesley, 1977.
//! * T. F. Chan, G. H. Golub and R. J. LeVeque, "Algorithms for computing the sample variance:
//!   analysis and recommendations", The American Statistician 37(3), 242–247, 1983.
//! * A. Neumaier, "Rundungsfehleranalyse einiger Verfahren zur Summation endlicher Summen",
//!   ZAMM 54(1), 39–51, 1974.
//! * NIST Digital Library of Mathematical Functions, § 7.6 (series of erf) and § 7.9 (Laplace's
//!   continued fraction for erfc); W. H. Press et al., "Numerical Recipes", 3rd ed., § 5.2
//!   (modified Lentz's method).
//!
//! # Example
//!
//! ```
//! use study::stats::{holm, wilcoxon_signed_rank, WilcoxonMethod};
//!
//! // Errors (mm) of 12 drawings (4 shapes x 3 trials) under two camera conditions.
//! let a = [2.0, 2.5, 1.25, 3.0, 2.25, 1.75, 2.75, 2.5, 1.5, 2.0, 3.25, 2.5];
//! let b = [1.5, 2.6875, 0.5, 2.0, 1.625, 1.875, 1.5, 2.125, 0.625, 0.875, 1.75, 2.25];
//! let w = wilcoxon_signed_rank(&a, &b)?;
//! // No zero and no tied |a - b| among 12 pairs: the exact null distribution.
//! assert_eq!(w.method, WilcoxonMethod::Exact);
//! // The two negative differences have the two smallest magnitudes: W- = 1 + 2.
//! assert_eq!((w.w_plus, w.w_minus, w.statistic), (75.0, 3.0, 3.0));
//! // 5 of the 4096 sign patterns give W+ >= 75 (rank subsets summing to at most 3): p = 2 * 5 / 4096.
//! assert_eq!(w.p_value, 10.0 / 4096.0);
//! assert_eq!(w.rank_biserial, 72.0 / 78.0);
//! let adjusted = holm(&[w.p_value, 0.2, 0.03]);
//! assert!(adjusted.iter().all(|&p| (0.0..=1.0).contains(&p)));
//! # Ok::<(), study::stats::StatsError>(())
//! ```

use std::fmt;

use avatar_core::quantile::quantile_sorted;

/// Sum of `x` with Neumaier's compensated summation: error of the order of one rounding of the
/// result, whatever the order and magnitudes of the terms (barring overflow).
fn sum(x: impl IntoIterator<Item = f64>) -> f64 {
    let (mut s, mut c) = (0.0_f64, 0.0_f64);
    for v in x {
        let t = s + v;
        if s.abs() >= v.abs() {
            c += (s - t) + v;
        } else {
            c += (v - t) + s;
        }
        s = t;
    }
    // A non-finite sum has no meaningful compensation (and inf - inf would turn it into NaN).
    if s.is_finite() { s + c } else { s }
}

/// Arithmetic mean of `x`; NaN if `x` is empty or contains NaN.
///
/// The sum is compensated (Neumaier), so the result is within about one rounding of the exact
/// mean; `np.mean` (pairwise summation) agrees to a few units in the last place on ordinary data.
pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    sum(x.iter().copied()) / x.len() as f64
}

/// Sample standard deviation of `x`, `sqrt(Σ (x_i − x̄)² / (n − 1))` (Bessel's correction, as
/// `np.std(x, ddof=1)`), in the units of `x`.
///
/// NaN for fewer than two values (the sample variance is undefined; NumPy also gives NaN) or if
/// `x` contains NaN. Computed in two passes with the correction term of Chan, Golub and
/// LeVeque (1983), `(Σ (x_i − x̄)² − (Σ (x_i − x̄))² / n) / (n − 1)`, which removes the rounding
/// error left in `x̄`.
pub fn std_dev(x: &[f64]) -> f64 {
    let n = x.len();
    if n < 2 {
        return f64::NAN;
    }
    let m = mean(x);
    let dev = sum(x.iter().map(|&v| v - m));
    let ss = sum(x.iter().map(|&v| (v - m) * (v - m)));
    ((ss - dev * dev / n as f64) / (n - 1) as f64).max(0.0).sqrt()
}

/// `x` sorted ascending, or `None` if it is empty or contains NaN.
fn sorted(x: &[f64]) -> Option<Vec<f64>> {
    if x.is_empty() || x.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    Some(s)
}

/// Median of `x`, as `np.median`: the middle value of the sorted data, or the mean of the two
/// middle values when their number is even. NaN if `x` is empty or contains NaN.
pub fn median(x: &[f64]) -> f64 {
    let Some(s) = sorted(x) else { return f64::NAN };
    let n = s.len();
    if n % 2 == 1 {
        return s[n / 2];
    }
    let (a, b) = (s[n / 2 - 1], s[n / 2]);
    let m = (a + b) / 2.0;
    // Only for values near f64::MAX, where a + b overflows.
    if m.is_infinite() && a.is_finite() && b.is_finite() { a / 2.0 + b / 2.0 } else { m }
}

/// The `q` quantile of `x` (`0 <= q <= 1`), by linear interpolation between the order statistics
/// as `np.quantile(x, q)` does by default (Hyndman and Fan's type 7): with the data sorted,
/// `s[0] <= ... <= s[n-1]`, the value at fractional index `(n − 1) q`.
///
/// NaN if `x` is empty, contains NaN, or `q` is not in `[0, 1]`. The stack's one quantile,
/// `avatar_core::quantile`, which this module's fixtures check.
pub fn quantile(x: &[f64], q: f64) -> f64 {
    avatar_core::quantile::quantile(x, q)
}

/// Tukey's box-plot summary of a sample, as Matplotlib computes it by default
/// (`matplotlib.cbook.boxplot_stats(x, whis=1.5)`). All values are in the units of the data.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxStats {
    /// Smallest value.
    pub min: f64,
    /// First quartile, `quantile(x, 0.25)`.
    pub q1: f64,
    /// `quantile(x, 0.5)`; Matplotlib takes the 50th percentile with the same interpolation as the
    /// quartiles (it can differ from [`median`] in the last bit).
    pub median: f64,
    /// Third quartile, `quantile(x, 0.75)`.
    pub q3: f64,
    /// Largest value.
    pub max: f64,
    /// Lower whisker: the smallest value not below `q1 − 1.5 (q3 − q1)`, or `q1` if that value is
    /// above `q1` (possible only with interpolated quartiles).
    pub whisker_low: f64,
    /// Upper whisker: the largest value not above `q3 + 1.5 (q3 − q1)`, or `q3` if that value is
    /// below `q3`.
    pub whisker_high: f64,
    /// The values outside the whiskers, in ascending order.
    pub outliers: Vec<f64>,
    /// Number of values.
    pub n: usize,
}

/// Box-plot statistics of `x` ([`BoxStats`]); `None` if `x` is empty or contains NaN.
pub fn box_stats(x: &[f64]) -> Option<BoxStats> {
    const WHIS: f64 = 1.5;
    let s = sorted(x)?;
    let (q1, median, q3) = (quantile_sorted(&s, 0.25), quantile_sorted(&s, 0.5), quantile_sorted(&s, 0.75));
    let iqr = q3 - q1;
    let (lo, hi) = (q1 - WHIS * iqr, q3 + WHIS * iqr);
    let whisker_high = match s.iter().rev().find(|&&v| v <= hi) {
        Some(&v) if v >= q3 => v,
        _ => q3,
    };
    let whisker_low = match s.iter().find(|&&v| v >= lo) {
        Some(&v) if v <= q1 => v,
        _ => q1,
    };
    let outliers = s.iter().copied().filter(|&v| v < whisker_low || v > whisker_high).collect();
    Some(BoxStats { min: s[0], q1, median, q3, max: s[s.len() - 1], whisker_low, whisker_high, outliers, n: s.len() })
}

/// Why a test could not be computed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StatsError {
    /// The paired samples have different lengths.
    LengthMismatch {
        /// Length of `x`.
        x: usize,
        /// Length of `y`.
        y: usize,
    },
    /// A value, or the difference of a pair (`∞ − ∞`), is NaN.
    NaN {
        /// Index of the pair.
        index: usize,
    },
    /// No pair has a nonzero difference (including the case of no pairs at all), so the
    /// signed-rank statistic has no distribution.
    NoNonzeroDifferences {
        /// Number of pairs.
        n: usize,
    },
}

impl fmt::Display for StatsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StatsError::LengthMismatch { x, y } => {
                write!(f, "paired samples differ in length: x has {x} values, y has {y}")
            }
            StatsError::NaN { index } => write!(f, "pair {index} has a NaN value or difference"),
            StatsError::NoNonzeroDifferences { n } => {
                write!(f, "none of the {n} pairs has a nonzero difference: nothing to rank")
            }
        }
    }
}

impl std::error::Error for StatsError {}

/// How the p-value of a [`Wilcoxon`] test was obtained (the choice of SciPy's `method='auto'`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WilcoxonMethod {
    /// Exact null distribution of W+, counted over the 2^n sign assignments of the ranks 1..n:
    /// chosen for n <= 50 pairs with no zero difference and no tied |difference|.
    Exact,
    /// Exact distribution conditional on the observed (average) ranks, counted over all sign
    /// assignments: chosen when there are zeros or ties and n <= 13 pairs (SciPy's deterministic
    /// permutation test, `stats.PermutationMethod()`, which enumerates all 2^n assignments).
    ExactConditional,
    /// Normal approximation with the tie correction of the variance and no continuity
    /// correction: chosen for n > 50 pairs, or for zeros or ties with n > 13 pairs.
    Normal,
}

/// Result of [`wilcoxon_signed_rank`]. Rank sums are in rank units (ranks 1..n of |difference|,
/// tied values sharing their average rank).
#[derive(Debug, Clone, PartialEq)]
pub struct Wilcoxon {
    /// Number of pairs ranked: pairs with a nonzero difference.
    pub n: usize,
    /// Number of pairs with a zero difference, dropped before ranking (`zero_method='wilcox'`).
    pub zeros: usize,
    /// Sum of the ranks of the positive differences `x − y > 0`.
    pub w_plus: f64,
    /// Sum of the ranks of the negative differences.
    pub w_minus: f64,
    /// `min(W+, W−)`, the statistic SciPy reports for a two-sided test.
    pub statistic: f64,
    /// Two-sided p-value, in `[0, 1]`.
    pub p_value: f64,
    /// Whether the p-value comes from an exact (or exact conditional) distribution rather than
    /// the normal approximation.
    pub exact: bool,
    /// How the p-value was obtained.
    pub method: WilcoxonMethod,
    /// With the normal approximation, the signed standard score `(W+ − n(n+1)/4) / σ`, positive
    /// when `x` tends to exceed `y`; `None` with the exact methods. (SciPy's `zstatistic` for a
    /// two-sided test is `−|z|`.)
    pub z: Option<f64>,
    /// Matched-pairs rank-biserial correlation `(W+ − W−) / (W+ + W−)` (Kerby 2014), in
    /// `[−1, 1]`; positive when `x` tends to exceed `y`.
    pub rank_biserial: f64,
}

/// Largest total number of pairs for which SciPy's `method='auto'` considers an exact test.
const EXACT_MAX_N: usize = 50;
/// Largest total number of pairs for which, with zeros or ties, SciPy enumerates the conditional
/// distribution (2^13 < its default 9999 resamples).
const CONDITIONAL_MAX_N: usize = 13;

/// Wilcoxon signed-rank test of the paired differences `d_i = x_i − y_i` (Wilcoxon 1945), two-sided,
/// with SciPy's choices: `scipy.stats.wilcoxon(x, y, zero_method='wilcox', correction=False,
/// alternative='two-sided', method='auto')` (SciPy 1.17).
///
/// * Pairs with `d_i == 0` are dropped (Wilcoxon's treatment); the others are ranked by `|d_i|`,
///   ties sharing their average rank. `W+` and `W−` are the rank sums of the positive and the
///   negative differences. Ties are exact equalities of the computed `x_i − y_i`: round the data
///   first if values that should tie may differ in the last bits.
/// * The method follows SciPy's `'auto'` (see [`WilcoxonMethod`]): with N the number of pairs,
///   zeros included, the exact distribution when N <= 50 and there are neither zeros nor ties;
///   otherwise the exact distribution conditional on the ranks when N <= 13; otherwise the normal
///   approximation.
/// * Exact p-value: `min(1, 2 min(P(W+ <= w), P(W+ >= w)))`, the probabilities counted exactly
///   over the 2^n equally likely sign assignments (dynamic programming over the doubled ranks, so
///   average ranks stay integers); the result is the exact rational, rounded once.
/// * Normal approximation: `z = (W+ − n(n+1)/4) / σ` with
///   `σ² = (n(n+1)(2n+1) − Σ_t (t³ − t)/2) / 24` over the sizes `t` of the groups of tied `|d|`,
///   and `p = 2 Φ(−|z|)`; no continuity correction.
///
/// # Errors
///
/// [`StatsError::LengthMismatch`] if `x` and `y` differ in length, [`StatsError::NaN`] if a value
/// or a difference is NaN, [`StatsError::NoNonzeroDifferences`] if every difference is zero (or
/// there are no pairs).
pub fn wilcoxon_signed_rank(x: &[f64], y: &[f64]) -> Result<Wilcoxon, StatsError> {
    if x.len() != y.len() {
        return Err(StatsError::LengthMismatch { x: x.len(), y: y.len() });
    }
    let total = x.len();
    let mut d = Vec::with_capacity(total);
    for (index, (&a, &b)) in x.iter().zip(y).enumerate() {
        let di = a - b;
        if di.is_nan() {
            return Err(StatsError::NaN { index });
        }
        if di != 0.0 {
            d.push(di);
        }
    }
    let n = d.len();
    let zeros = total - n;
    if n == 0 {
        return Err(StatsError::NoNonzeroDifferences { n: total });
    }

    // Rank |d|; `rank2` is twice the (average) rank, an integer: a tie group occupying sorted
    // positions i..j (1-based) has average rank (i + j) / 2.
    d.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    let mut rank2 = vec![0u64; n];
    let mut tie_term = 0.0; // Σ (t³ − t) over tie groups
    let mut has_ties = false;
    let mut start = 0;
    while start < n {
        let mut end = start + 1;
        while end < n && d[end].abs() == d[start].abs() {
            end += 1;
        }
        let t = end - start;
        if t > 1 {
            has_ties = true;
            let t = t as f64;
            tie_term += t * t * t - t;
        }
        let r2 = (start + 1 + end) as u64;
        rank2[start..end].fill(r2);
        start = end;
    }
    let w_plus2: u64 = d.iter().zip(&rank2).filter(|(di, _)| **di > 0.0).map(|(_, r)| r).sum();
    let all2 = (n * (n + 1)) as u64;
    let w_plus = w_plus2 as f64 / 2.0;
    let w_minus = (all2 - w_plus2) as f64 / 2.0;

    let method = if total > EXACT_MAX_N {
        WilcoxonMethod::Normal
    } else if !has_ties && zeros == 0 {
        WilcoxonMethod::Exact
    } else if total <= CONDITIONAL_MAX_N {
        WilcoxonMethod::ExactConditional
    } else {
        WilcoxonMethod::Normal
    };

    let (p_value, z) = match method {
        WilcoxonMethod::Exact | WilcoxonMethod::ExactConditional => (exact_p(&rank2, w_plus2), None),
        WilcoxonMethod::Normal => {
            // Same expressions as SciPy's `_wilcoxon_statistic`.
            let nf = n as f64;
            let mean = nf * (nf + 1.0) * 0.25;
            let var24 = nf * (nf + 1.0) * (2.0 * nf + 1.0) - tie_term / 2.0;
            let z = (w_plus - mean) / (var24 / 24.0).sqrt();
            (2.0 * normal_sf(z.abs()), Some(z))
        }
    };

    Ok(Wilcoxon {
        n,
        zeros,
        w_plus,
        w_minus,
        statistic: w_plus.min(w_minus),
        p_value,
        exact: method != WilcoxonMethod::Normal,
        method,
        z,
        rank_biserial: (w_plus - w_minus) / (w_plus + w_minus),
    })
}

/// Two-sided p-value `min(1, 2 min(P(S <= s), P(S >= s)))` of the observed doubled rank sum `s`,
/// where `S = Σ_i ε_i r_i` over independent fair signs `ε_i ∈ {0, 1}` and the doubled ranks `r_i`.
/// Counts are exact integers; with at most 50 ranks they are below 2^50, so the division by 2^n is
/// exact and the result is the exact rational rounded once.
fn exact_p(rank2: &[u64], observed: u64) -> f64 {
    let n = rank2.len();
    debug_assert!(n <= EXACT_MAX_N);
    let max: usize = rank2.iter().map(|&r| r as usize).sum();
    // counts[s] = number of subsets of the ranks whose doubled ranks sum to s.
    let mut counts = vec![0u64; max + 1];
    counts[0] = 1;
    let mut reach = 0;
    for &r in rank2 {
        let r = r as usize;
        for s in (0..=reach).rev() {
            counts[s + r] += counts[s];
        }
        reach += r;
    }
    let observed = observed as usize;
    let le: u64 = counts[..=observed].iter().sum();
    let ge: u64 = counts[observed..].iter().sum();
    let all = 2f64.powi(n as i32);
    (2.0 * le.min(ge) as f64 / all).min(1.0)
}

/// Upper tail `1 − Φ(z) = erfc(z / √2) / 2` of the standard normal distribution, for `z >= 0`.
fn normal_sf(z: f64) -> f64 {
    0.5 * erfc(z * std::f64::consts::FRAC_1_SQRT_2)
}

/// Complementary error function for `x >= 0`, relative error about 1e-15 (checked against
/// SciPy's `special.erfc` to 6e-14 over `[0, 26]`).
///
/// * `x < 1`: `erfc = 1 − erf` with the series `erf x = (2x/√π) e^{−x²} Σ_k (2x²)^k / (2k+1)!!`,
///   whose terms are all positive (no cancellation; `erfc(1) ≈ 0.157`, so the subtraction costs
///   under a digit).
/// * `x >= 1`: Laplace's continued fraction
///   `erfc x = (e^{−x²}/√π) / (x + (1/2)/(x + 1/(x + (3/2)/(x + 2/(x + ...)))))`, evaluated by the
///   modified Lentz method, with `e^{−x²}` formed from the exact split `x² = hi + lo` so its
///   relative error stays at one rounding even where `x²` is large.
fn erfc(x: f64) -> f64 {
    use std::f64::consts::FRAC_2_SQRT_PI;
    debug_assert!(x >= 0.0 || x.is_nan());
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 1.0 {
        let a = 2.0 * x * x;
        let (mut term, mut series) = (1.0_f64, 1.0_f64);
        let mut k = 0.0;
        while term > 1e-17 * series {
            k += 1.0;
            term *= a / (2.0 * k + 1.0);
            series += term;
        }
        return 1.0 - FRAC_2_SQRT_PI * x * (-x * x).exp() * series;
    }
    if x > 27.3 {
        return 0.0; // below the smallest subnormal
    }
    // f = b0 + a1/(b1 + a2/(b2 + ...)) with b_k = x and a_k = k/2.
    const TINY: f64 = 1e-300;
    let (mut f, mut c, mut d) = (x, x, 0.0_f64);
    for k in 1..10_000 {
        let a = k as f64 / 2.0;
        d = x + a * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = x + a / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() <= f64::EPSILON {
            break;
        }
    }
    let hi = x * x;
    let lo = x.mul_add(x, -hi);
    (-hi).exp() * (-lo).exp() * FRAC_2_SQRT_PI / (2.0 * f)
}

/// Holm–Bonferroni adjusted p-values (Holm 1979), in the order of the input, as
/// `statsmodels.stats.multitest.multipletests(p, method='holm')[1]`.
///
/// With the `m` p-values sorted ascending, `p_(1) <= ... <= p_(m)`, the adjusted value of `p_(i)`
/// is `min(1, max_{j <= i} (m − j + 1) p_(j))`: monotone in `p`, capped at 1. Rejecting the
/// hypotheses whose adjusted p-value is at most α controls the family-wise error rate at α.
///
/// A NaN p-value counts as a member of the family (it enlarges `m`, conservatively) and its
/// adjusted value is NaN; it does not affect the others' adjustments beyond that.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    // Ascending, NaN last, stable.
    order.sort_by(|&i, &j| match (p[i].is_nan(), p[j].is_nan()) {
        (false, false) => p[i].total_cmp(&p[j]),
        (a, b) => a.cmp(&b),
    });
    let mut adjusted = vec![f64::NAN; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        if p[i].is_nan() {
            continue;
        }
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_rel(a: f64, b: f64, rel: f64) {
        assert!((a - b).abs() <= rel * a.abs().max(b.abs()), "{a:e} vs {b:e}");
    }

    #[test]
    fn descriptive_statistics() {
        let x = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        assert_eq!(mean(&x), 5.0);
        assert_rel(std_dev(&x), (32.0_f64 / 7.0).sqrt(), 1e-15);
        assert_eq!(median(&x), 4.5);
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        // numpy: np.quantile([1, 2, 3, 4], [0, .1, .25, .5, 1]) = [1, 1.3, 1.75, 2.5, 4]
        let y = [4.0, 1.0, 3.0, 2.0];
        assert_eq!([0.0, 0.25, 0.5, 1.0].map(|q| quantile(&y, q)), [1.0, 1.75, 2.5, 4.0]);
        assert_rel(quantile(&y, 0.1), 1.3, 1e-15);
        // Large offset: the compensated two-pass variance keeps all digits.
        let z = [1e9 + 1.0, 1e9 + 2.0, 1e9 + 3.0];
        assert_eq!(mean(&z), 1e9 + 2.0);
        assert_eq!(std_dev(&z), 1.0);
    }

    #[test]
    fn undefined_statistics_are_nan() {
        assert!(mean(&[]).is_nan());
        assert!(std_dev(&[1.0]).is_nan());
        assert!(median(&[]).is_nan());
        assert!(median(&[1.0, f64::NAN]).is_nan());
        assert!(quantile(&[1.0, 2.0], 1.5).is_nan());
        assert!(quantile(&[1.0, 2.0], f64::NAN).is_nan());
        assert!(box_stats(&[]).is_none());
        assert!(box_stats(&[1.0, f64::NAN]).is_none());
    }

    #[test]
    fn box_stats_whiskers_and_outliers() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 30.0, -20.0];
        let b = box_stats(&x).expect("non-empty");
        // Sorted: -20, 1..9, 30; q1 at index 2.5 = 2.5, q3 at index 7.5 = 7.5, IQR = 5,
        // fences -5 and 15.
        assert_eq!((b.q1, b.median, b.q3), (2.5, 5.0, 7.5));
        assert_eq!((b.whisker_low, b.whisker_high), (1.0, 9.0));
        assert_eq!(b.outliers, vec![-20.0, 30.0]);
        assert_eq!((b.min, b.max, b.n), (-20.0, 30.0, 11));
        let one = box_stats(&[3.0]).expect("non-empty");
        assert_eq!((one.whisker_low, one.q1, one.q3, one.whisker_high), (3.0, 3.0, 3.0, 3.0));
        assert!(one.outliers.is_empty());
    }

    #[test]
    fn wilcoxon_exact_small_sample() {
        // d = 1..5, all positive: W+ = 15, W- = 0; P(W+ >= 15) = 1/32, p = 2/32.
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let w = wilcoxon_signed_rank(&x, &[0.0; 5]).expect("valid");
        assert_eq!((w.n, w.zeros, w.w_plus, w.w_minus, w.statistic), (5, 0, 15.0, 0.0, 0.0));
        assert_eq!(w.p_value, 0.0625);
        assert_eq!(w.method, WilcoxonMethod::Exact);
        assert!(w.exact && w.z.is_none());
        assert_eq!(w.rank_biserial, 1.0);
        // Swapping the samples mirrors everything but the p-value.
        let v = wilcoxon_signed_rank(&[0.0; 5], &x).expect("valid");
        assert_eq!((v.w_plus, v.w_minus, v.p_value, v.rank_biserial), (0.0, 15.0, 0.0625, -1.0));
    }

    #[test]
    fn wilcoxon_ties_zeros_and_methods() {
        // |d| = 1, 1, 2 with a zero: average ranks 1.5, 1.5, 3; conditional distribution of
        // W+ over 2^3 sign patterns: sums {0, 1.5, 1.5, 3, 3, 4.5, 4.5, 6}.
        let w = wilcoxon_signed_rank(&[1.0, -1.0, 2.0, 5.0], &[0.0, 0.0, 0.0, 5.0]).expect("valid");
        assert_eq!((w.n, w.zeros, w.w_plus, w.w_minus), (3, 1, 4.5, 1.5));
        assert_eq!(w.method, WilcoxonMethod::ExactConditional);
        // P(W+ >= 4.5) = 3/8, P(W+ <= 4.5) = 7/8: p = 6/8.
        assert_eq!(w.p_value, 0.75);
        // 14 pairs with a tie: normal approximation.
        let x: Vec<f64> = (1..=14).map(|i| if i == 2 { 1.0 } else { i as f64 }).collect();
        let w = wilcoxon_signed_rank(&x, &[0.0; 14]).expect("valid");
        assert_eq!(w.method, WilcoxonMethod::Normal);
        assert!(!w.exact && w.z.is_some_and(|z| z > 0.0));
        // 51 distinct pairs: normal approximation too.
        let x: Vec<f64> = (1..=51).map(|i| i as f64 * if i % 3 == 0 { -1.0 } else { 1.0 }).collect();
        assert_eq!(wilcoxon_signed_rank(&x, &[0.0; 51]).map(|w| w.method), Ok(WilcoxonMethod::Normal));
    }

    #[test]
    fn wilcoxon_errors() {
        assert_eq!(wilcoxon_signed_rank(&[1.0], &[1.0, 2.0]), Err(StatsError::LengthMismatch { x: 1, y: 2 }));
        assert_eq!(wilcoxon_signed_rank(&[1.0, f64::NAN], &[0.0, 0.0]), Err(StatsError::NaN { index: 1 }));
        let inf = f64::INFINITY;
        assert_eq!(wilcoxon_signed_rank(&[inf], &[inf]), Err(StatsError::NaN { index: 0 }));
        assert_eq!(wilcoxon_signed_rank(&[2.0, 3.0], &[2.0, 3.0]), Err(StatsError::NoNonzeroDifferences { n: 2 }));
        assert_eq!(wilcoxon_signed_rank(&[], &[]), Err(StatsError::NoNonzeroDifferences { n: 0 }));
        let msg = StatsError::LengthMismatch { x: 3, y: 4 }.to_string();
        assert!(msg.contains("3") && msg.contains("4"), "{msg}");
    }

    #[test]
    fn exact_p_by_enumeration() {
        // Brute force over all sign patterns of ranks with ties, against the counting DP.
        let rank2 = [3u64, 3, 6, 9, 9, 9, 14, 16];
        let n = rank2.len();
        for observed in 0..=rank2.iter().sum::<u64>() {
            let (mut le, mut ge) = (0u32, 0u32);
            for mask in 0u32..1 << n {
                let s: u64 = (0..n).filter(|i| mask >> i & 1 == 1).map(|i| rank2[i]).sum();
                le += (s <= observed) as u32;
                ge += (s >= observed) as u32;
            }
            let want = (2.0 * le.min(ge) as f64 / (1u32 << n) as f64).min(1.0);
            assert_eq!(exact_p(&rank2, observed), want, "observed {observed}");
        }
    }

    #[test]
    fn erfc_reference_values() {
        // Reference values: mpmath at 30 digits, rounded to the nearest f64.
        for (x, want) in [
            (0.0, 1.0),
            (0.5, 0.479_500_122_186_953_5),
            (1.0, 0.157_299_207_050_285_13),
            (2.0, 4.677_734_981_047_266e-3),
            (3.0, 2.209_049_699_858_544e-5),
            (5.0, 1.537_459_794_428_034_8e-12),
            (10.0, 2.088_487_583_762_545e-45),
        ] {
            assert_rel(erfc(x), want, 1e-14);
        }
        assert_rel(2.0 * normal_sf(1.959_963_984_540_054), 0.05, 1e-14);
    }

    #[test]
    fn holm_adjustment() {
        // Sorted 0.01, 0.02, 0.03, 0.5 (m = 4): 0.04, 0.06, 0.06 (monotone), 0.5.
        let adj = holm(&[0.03, 0.5, 0.01, 0.02]);
        let want = [0.06, 0.5, 0.04, 0.06];
        for (a, w) in adj.iter().zip(want) {
            assert_rel(*a, w, 1e-15);
        }
        assert_eq!(holm(&[0.6, 0.9]), vec![1.0, 1.0]);
        assert!(holm(&[]).is_empty());
        let with_nan = holm(&[0.01, f64::NAN, 0.04]);
        assert!(with_nan[1].is_nan());
        assert_rel(with_nan[0], 0.03, 1e-15);
        assert_rel(with_nan[2], 0.08, 1e-15);
    }
}

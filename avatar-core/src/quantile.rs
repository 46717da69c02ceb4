//! Quantiles by NumPy's default method (`'linear'`, Hyndman and Fan's type 7), with NumPy's exact
//! arithmetic: the one implementation in the stack. The run's metrics, the study's statistics
//! and box plots, and the benches take it; the study's committed NumPy and Matplotlib fixtures
//! check it (`study/tests/stats_scipy.rs`).

/// The `q` quantile (`0 <= q <= 1`) of ascending, NaN-free, non-empty `s`: virtual index `h = (n −
/// 1) q`, `j = ⌊h⌋`, `g = h − j`, result `s[j] + (s[j+1] − s[j]) g`, written `s[j+1] − (s[j+1] −
/// s[j]) (1 − g)` when `g >= 0.5` (as NumPy does, so the last bit agrees). Panics on empty `s`.
pub fn quantile_sorted(s: &[f64], q: f64) -> f64 {
    let n = s.len();
    let h = (n - 1) as f64 * q;
    if h >= (n - 1) as f64 {
        return s[n - 1];
    }
    let j = h.floor();
    let g = h - j;
    let (a, b) = (s[j as usize], s[j as usize + 1]);
    let diff = b - a;
    if g >= 0.5 { b - diff * (1.0 - g) } else { a + diff * g }
}

/// The `q` quantile of `x` in any order ([`quantile_sorted`] of a sorted copy): `np.quantile(x,
/// q)`. NaN if `x` is empty, contains NaN, or `q` is not in `[0, 1]`.
pub fn quantile(x: &[f64], q: f64) -> f64 {
    if !(0.0..=1.0).contains(&q) || x.is_empty() || x.iter().any(|v| v.is_nan()) {
        return f64::NAN;
    }
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    quantile_sorted(&s, q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartiles_match_numpy() {
        // np.quantile(x, [0.25, 0.5, 0.75]) for each x.
        let cases: [(&[f64], [f64; 3]); 4] = [
            (&[4.0, 1.0, 3.0, 2.0], [1.75, 2.5, 3.25]),
            (&[1.0, 2.0, 3.0, 4.0, 5.0], [2.0, 3.0, 4.0]),
            (&[7.0, 15.0, 36.0, 39.0, 40.0, 41.0], [20.25, 37.5, 39.75]),
            (&[42.0], [42.0, 42.0, 42.0]),
        ];
        for (x, want) in cases {
            assert_eq!([0.25, 0.5, 0.75].map(|q| quantile(x, q)), want, "{x:?}");
        }
        assert_eq!(quantile(&[1.0, 2.0], 1.0), 2.0);
        assert!(quantile(&[], 0.5).is_nan() && quantile(&[1.0, f64::NAN], 0.5).is_nan());
        assert!(quantile(&[1.0], 1.5).is_nan());
    }
}

//! Value axes: nice ranges, 1-2-5 tick steps and tick labels.

/// The most tick intervals an axis may have; the finest 1-2-5 step within it is used.
const MAX_INTERVALS: f64 = 8.0;
/// Fraction of the data span left free beyond the data on a side not anchored at zero.
const PADDING: f64 = 0.04;
/// More ticks than any 1-2-5 step can produce within [`MAX_INTERVALS`].
const MAX_TICKS: usize = 16;
/// Tolerance, in steps, for deciding that a value lies on a tick.
const EPSILON: f64 = 1e-9;

/// A linear value axis: its limits, its ticks and the decimals their labels need.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub ticks: Vec<f64>,
    decimals: usize,
}

impl Axis {
    /// An axis covering `[min, max]` of the data, with limits on ticks. Zero is included when the data are all
    /// of one sign and reach within half their magnitude of zero (times, errors, counts), so that boxes can be
    /// compared by length; otherwise the axis hugs the data.
    pub fn auto(min: f64, max: f64) -> Self {
        let (lo, hi) = padded_range(min, max);
        let step = nice_step(lo, hi);
        let lo = (lo / step + EPSILON).floor() * step;
        let hi = (hi / step - EPSILON).ceil() * step;
        Self::with_step(lo, hi, step)
    }

    /// An axis with the caller's limits, ticked at the nice multiples that fall inside them.
    pub fn fixed(lo: f64, hi: f64) -> Self {
        Self::with_step(lo, hi, nice_step(lo, hi))
    }

    fn with_step(lo: f64, hi: f64, step: f64) -> Self {
        let first = (lo / step - EPSILON).ceil() as i64;
        let last = (hi / step + EPSILON).floor() as i64;
        // Multiplying the index (rather than accumulating steps) keeps ticks such as 0.3 exact to the label; the
        // `take` only guards against float trouble at the edges of f64's range.
        let ticks = (first..=last).take(MAX_TICKS).map(|k| k as f64 * step).collect();
        Self { lo, hi, ticks, decimals: decimals_for(step) }
    }

    /// The label of tick value `value`, with as many decimals as the step needs and a typographic minus.
    pub fn label(&self, value: f64) -> String {
        let text = format!("{value:.*}", self.decimals);
        // "-0.0" (from a tiny negative rounding error) reads as zero.
        if text.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
            return text.trim_start_matches('-').to_owned();
        }
        text.replace('-', "\u{2212}")
    }
}

/// The data range widened to what the axis should show, before rounding to ticks.
fn padded_range(min: f64, max: f64) -> (f64, f64) {
    if !(min.is_finite() && max.is_finite() && min <= max) {
        return (0.0, 1.0);
    }
    if min == max {
        // A single value: show it against zero, or a unit range around zero itself.
        return match min {
            0.0 => (0.0, 1.0),
            v if v > 0.0 => (0.0, v * (1.0 + PADDING)),
            v => (v * (1.0 + PADDING), 0.0),
        };
    }
    let (lo, hi) = if min >= 0.0 && min <= 0.5 * max {
        (0.0, max)
    } else if max <= 0.0 && max >= 0.5 * min {
        (min, 0.0)
    } else {
        (min, max)
    };
    let pad = PADDING * (hi - lo);
    let lo = if lo == 0.0 { lo } else { lo - pad };
    let hi = if hi == 0.0 { hi } else { hi + pad };
    (lo, hi)
}

/// The finest 1-2-5 step (1, 2 or 5 times a power of ten) that covers `[lo, hi]`, rounded out to whole steps,
/// in at most [`MAX_INTERVALS`] intervals.
pub(super) fn nice_step(lo: f64, hi: f64) -> f64 {
    let span = hi - lo;
    if !(lo.is_finite() && hi.is_finite() && span > 0.0) {
        return 1.0;
    }
    let mut magnitude = 10f64.powf((span / MAX_INTERVALS).log10().floor());
    // The first decade holds a fitting step unless rounding out adds intervals; the next one always does. The
    // bound only matters for spans at the edge of f64's range, where the span itself is the step.
    for _ in 0..3 {
        for mantissa in [1.0, 2.0, 5.0] {
            let step = mantissa * magnitude;
            let intervals = (hi / step - EPSILON).ceil() - (lo / step + EPSILON).floor();
            if intervals <= MAX_INTERVALS {
                return step;
            }
        }
        magnitude *= 10.0;
    }
    span
}

/// Decimals needed to print multiples of a 1-2-5 `step` exactly: 0 for 1, 20, 500; 1 for 0.5; 2 for 0.02.
fn decimals_for(step: f64) -> usize {
    let exponent = (step.log10() + EPSILON).floor();
    if exponent >= 0.0 { 0 } else { (-exponent) as usize }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(axis: &Axis) -> Vec<String> {
        axis.ticks.iter().map(|&t| axis.label(t)).collect()
    }

    #[test]
    fn steps_are_the_finest_one_two_five_that_fit() {
        assert_eq!(nice_step(0.0, 100.0), 20.0);
        assert_eq!(nice_step(0.0, 62.0), 10.0);
        assert_eq!(nice_step(0.0, 4.0), 0.5);
        assert_eq!(nice_step(0.0, 0.03), 0.005);
        assert_eq!(nice_step(-3.2, 2.2), 1.0);
        assert_eq!(nice_step(1.0, 1.0), 1.0);
        assert_eq!(nice_step(f64::NAN, 1.0), 1.0);
    }

    #[test]
    fn positive_data_near_zero_start_at_zero() {
        let axis = Axis::auto(12.0, 58.0);
        assert_eq!((axis.lo, axis.hi), (0.0, 70.0));
        assert_eq!(labels(&axis), ["0", "10", "20", "30", "40", "50", "60", "70"]);
    }

    #[test]
    fn data_far_from_zero_hug_the_data() {
        let axis = Axis::auto(0.82, 0.97);
        assert_eq!(labels(&axis), ["0.80", "0.85", "0.90", "0.95", "1.00"]);
    }

    #[test]
    fn small_errors_get_enough_decimals() {
        let axis = Axis::auto(0.0021, 0.0123);
        assert_eq!(axis.lo, 0.0);
        assert_eq!(labels(&axis).last().map(String::as_str), Some("0.014"));
    }

    #[test]
    fn negative_values_use_a_typographic_minus_and_no_negative_zero() {
        let axis = Axis::auto(-3.0, 2.0);
        assert_eq!(labels(&axis), ["\u{2212}4", "\u{2212}3", "\u{2212}2", "\u{2212}1", "0", "1", "2", "3"]);
        let axis = Axis::fixed(-0.5, 0.5);
        assert_eq!(axis.label(-1e-17), "0.0");
    }

    #[test]
    fn fixed_range_keeps_its_limits() {
        let axis = Axis::fixed(0.0, 1.0);
        assert_eq!((axis.lo, axis.hi), (0.0, 1.0));
        assert_eq!(labels(&axis), ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
    }

    #[test]
    fn degenerate_data_still_give_an_axis() {
        assert_eq!(labels(&Axis::auto(0.0, 0.0)), ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        let axis = Axis::auto(5.0, 5.0);
        assert_eq!((axis.lo, axis.hi), (0.0, 6.0));
        let axis = Axis::auto(f64::INFINITY, f64::NEG_INFINITY);
        assert_eq!((axis.lo, axis.hi), (0.0, 1.0));
    }
}

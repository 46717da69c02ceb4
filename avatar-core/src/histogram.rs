//! A latency histogram sized once, cheap enough to record into on every 1 kHz cycle, and small:
//! its memory is all written when it is made, so a process's resident memory does not creep up as
//! new values land in untouched buckets (the soak measures that growth).
//!
//! Hand-written (rather than a crate such as `hdrhistogram`) because it sits in the 1 kHz loop:
//! recording is a branch, a division or a logarithm, and an increment, with no allocation.

/// Durations in 100 ns buckets below [`LINEAR_NS`] (exact to 0.1 us where cycle times live), in
/// buckets 1 % wide above it up to `max_us`; longer ones count as overflow (their maximum is still
/// exact). Percentiles are bucket upper edges.
#[derive(Debug, Clone)]
pub struct Histogram {
    buckets: Vec<u64>,
    overflow: u64,
    count: u64,
    max_ns: u64,
}

/// Percentiles of a [`Histogram`], microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest recorded.
    pub max: f64,
    /// Samples recorded.
    pub count: u64,
}

const BUCKET_NS: u64 = 100;

/// Below this the buckets are [`BUCKET_NS`] wide, ns.
pub const LINEAR_NS: u64 = 100_000;

const LINEAR_BUCKETS: usize = (LINEAR_NS / BUCKET_NS) as usize;

/// Width of the buckets above [`LINEAR_NS`], as a ratio of their edges.
const RATIO: f64 = 1.01;

impl Histogram {
    /// Covers 0..`max_us` (0.1 us resolution to 100 us, 1 % above); longer durations count as
    /// overflow. Allocates and writes its buckets (a few kB).
    pub fn new(max_us: u64) -> Self {
        let max_ns = max_us.saturating_mul(1000);
        let n = if max_ns <= LINEAR_NS {
            (max_ns / BUCKET_NS) as usize
        } else {
            LINEAR_BUCKETS + ((max_ns as f64 / LINEAR_NS as f64).ln() / RATIO.ln()).ceil() as usize
        };
        // Written, not zero-allocated (`vec![0; n]` may map pages that are touched only later).
        #[allow(clippy::slow_vector_initialization)]
        let buckets = {
            let mut b = Vec::with_capacity(n);
            b.resize(n, 0);
            b
        };
        Self { buckets, overflow: 0, count: 0, max_ns: 0 }
    }

    fn index(ns: u64) -> usize {
        if ns < LINEAR_NS {
            (ns / BUCKET_NS) as usize
        } else {
            LINEAR_BUCKETS + ((ns as f64 / LINEAR_NS as f64).ln() / RATIO.ln()) as usize
        }
    }

    /// The upper edge of bucket `i`, ns.
    fn upper_ns(i: usize) -> u64 {
        if i < LINEAR_BUCKETS {
            (i as u64 + 1) * BUCKET_NS
        } else {
            (LINEAR_NS as f64 * RATIO.powi((i - LINEAR_BUCKETS + 1) as i32)).ceil() as u64
        }
    }

    /// Records one duration. Allocates nothing.
    #[inline]
    pub fn record_ns(&mut self, ns: u64) {
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
        match self.buckets.get_mut(Self::index(ns)) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The duration below which `p` (0..=1) of the samples fall, us.
    pub fn percentile_us(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = ((self.count as f64) * p).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (i, b) in self.buckets.iter().enumerate() {
            seen += b;
            if seen >= target {
                return Self::upper_ns(i).min(self.max_ns) as f64 / 1000.0;
            }
        }
        self.max_ns as f64 / 1000.0
    }

    /// The non-empty buckets as `(upper edge in us, samples)`, ascending; the overflow last, at the
    /// maximum. For plots (allocates).
    pub fn bins_us(&self) -> Vec<(f64, u64)> {
        let mut out: Vec<(f64, u64)> = (self.buckets.iter().enumerate())
            .filter(|(_, n)| **n > 0)
            .map(|(i, n)| (Self::upper_ns(i) as f64 / 1000.0, *n))
            .collect();
        if self.overflow > 0 {
            out.push((self.max_ns as f64 / 1000.0, self.overflow));
        }
        out
    }

    /// p50, p99, p99.9 and max.
    pub fn summary(&self) -> Summary {
        Summary {
            p50: self.percentile_us(0.5),
            p99: self.percentile_us(0.99),
            p999: self.percentile_us(0.999),
            max: self.max_ns as f64 / 1000.0,
            count: self.count,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = Histogram::new(100);
        for us in 1..=100u64 {
            h.record_ns(us * 1000 - 50);
        }
        h.record_ns(5_000_000);
        let s = h.summary();
        assert_eq!(s.count, 101);
        assert!((s.p50 - 51.0).abs() < 0.11, "{s:?}");
        assert!((s.p99 - 100.0).abs() < 0.11, "{s:?}");
        assert_eq!(s.max, 5000.0);
        assert!((s.p999 - 5000.0).abs() < 1e-9, "{s:?}");
        let bins = h.bins_us();
        assert_eq!(bins.len(), 101, "{bins:?}");
        assert_eq!(bins.iter().map(|b| b.1).sum::<u64>(), 101);
        assert_eq!(bins.last(), Some(&(5000.0, 1)), "the overflow at the maximum");
        assert_eq!(Histogram::new(1).summary(), Summary::default());
    }

    /// Above 100 us the buckets are 1 % wide, and the whole of 10 s fits in a few kB.
    #[test]
    fn long_durations_keep_one_per_cent() {
        let mut h = Histogram::new(10_000_000);
        assert!(h.buckets.len() < 2500, "{} buckets", h.buckets.len());
        for ms in 1..=1000u64 {
            h.record_ns(ms * 1_000_000);
        }
        let s = h.summary();
        assert!((s.p50 / 500_000.0 - 1.0).abs() < 0.011, "{s:?}");
        assert!((s.p99 / 990_000.0 - 1.0).abs() < 0.011, "{s:?}");
        assert_eq!(s.max, 1_000_000.0);
        // The edges are where the index says.
        for ns in [99_999u64, 100_000, 150_000, 7_654_321, 9_999_999_999] {
            let i = Histogram::index(ns);
            assert!(Histogram::upper_ns(i) >= ns, "{ns}: bucket {i} ends at {}", Histogram::upper_ns(i));
            if i > 0 {
                assert!(Histogram::upper_ns(i - 1) <= ns + 1, "{ns}: bucket {i} starts after it");
            }
        }
    }
}

//! A latency histogram sized once, cheap enough to record into on every 1 kHz cycle.

/// Counts of durations in 100 ns buckets up to `max_us`, plus an overflow count and the exact
/// maximum. Percentiles are bucket upper edges (resolution 0.1 us).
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
    /// Largest recorded.
    pub max: f64,
    /// Samples recorded.
    pub count: u64,
}

const BUCKET_NS: u64 = 100;

impl Histogram {
    /// Covers 0..`max_us` with 0.1 us resolution; longer durations count as overflow (their
    /// maximum is still exact).
    pub fn new(max_us: u64) -> Self {
        Self { buckets: vec![0; (max_us * 1000 / BUCKET_NS) as usize], overflow: 0, count: 0, max_ns: 0 }
    }

    /// Records one duration. Allocates nothing.
    #[inline]
    pub fn record_ns(&mut self, ns: u64) {
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
        match self.buckets.get_mut((ns / BUCKET_NS) as usize) {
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
                return ((i as u64 + 1) * BUCKET_NS).min(self.max_ns) as f64 / 1000.0;
            }
        }
        self.max_ns as f64 / 1000.0
    }

    /// p50, p99 and max.
    pub fn summary(&self) -> Summary {
        Summary {
            p50: self.percentile_us(0.5),
            p99: self.percentile_us(0.99),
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
        assert_eq!(Histogram::new(1).summary(), Summary::default());
    }
}

//! Latency histograms for stage reports.

use vantage_msg::LatencySummary;

/// A latency histogram in nanoseconds, 1 µs to 100 s with three significant digits.
#[derive(Debug, Clone)]
pub struct Histogram {
    inner: hdrhistogram::Histogram<u64>,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    pub fn new() -> Self {
        let inner = hdrhistogram::Histogram::new_with_bounds(1, 100_000_000_000, 3)
            .unwrap_or_else(|_| hdrhistogram::Histogram::new(3).expect("3 significant digits are valid"));
        Histogram { inner }
    }

    pub fn record_ns(&mut self, value_ns: u64) {
        self.inner.saturating_record(value_ns.max(1));
    }

    pub fn summary(&self) -> LatencySummary {
        if self.inner.is_empty() {
            return LatencySummary::default();
        }
        LatencySummary {
            count: self.inner.len(),
            mean_ns: self.inner.mean().round() as u64,
            p50_ns: self.inner.value_at_quantile(0.5),
            p99_ns: self.inner.value_at_quantile(0.99),
            max_ns: self.inner.max(),
        }
    }
}

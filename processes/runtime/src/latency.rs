//! Latency distributions a process measures in its loop and reports at exit: the
//! simulator's scan -> wheel command, the LIDAR driver's last byte -> scan published, the
//! serial drive's scan -> motor command written. Recording never allocates (the histogram
//! is allocated once, 1 ns to 60 s at 3 significant digits).
//!
//! ```
//! use floe_runtime::latency::Latency;
//! let mut l = Latency::new();
//! for us in 1..=100 {
//!     l.record_ns(us * 1000);
//! }
//! let s = l.summary();
//! assert!((s.p50 - 50.0).abs() < 0.1 && (s.p99 - 99.0).abs() < 0.1 && s.max >= 100.0);
//! ```

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// p50 / p99 / max of a latency, microseconds; all zero when nothing was measured.
#[derive(Debug, Default, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatencySummary {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

/// A latency distribution (recorded in nanoseconds, summarised in microseconds).
#[derive(Debug, Clone)]
pub struct Latency {
    hist: Histogram<u64>,
}

impl Default for Latency {
    fn default() -> Self {
        Self::new()
    }
}

impl Latency {
    pub fn new() -> Self {
        // 1 ns .. 60 s, 3 significant digits: allocated once, recording never allocates.
        let hist = Histogram::new_with_bounds(1, 60_000_000_000, 3)
            .unwrap_or_else(|_| Histogram::new(3).expect("a 3-digit histogram"));
        Self { hist }
    }

    /// Records one latency in nanoseconds (saturating at the histogram's bound).
    pub fn record_ns(&mut self, ns: u64) {
        self.hist.saturating_record(ns.max(1));
    }

    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    pub fn summary(&self) -> LatencySummary {
        if self.hist.is_empty() {
            return LatencySummary {
                p50: 0.0,
                p99: 0.0,
                max: 0.0,
            };
        }
        let us = |ns: u64| ns as f64 / 1000.0;
        LatencySummary {
            p50: us(self.hist.value_at_quantile(0.5)),
            p99: us(self.hist.value_at_quantile(0.99)),
            max: us(self.hist.max()),
        }
    }

    pub fn reset(&mut self) {
        self.hist.reset();
    }
}

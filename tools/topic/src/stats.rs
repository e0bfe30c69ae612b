//! Sliding-window statistics for `floe topic hz`, `delay` and `bw`.
//!
//! ```
//! use floe_topic::stats::Arrivals;
//!
//! let mut a = Arrivals::new(10);
//! for k in 0..20u64 {
//!     a.push(k * 100_000_000, 1480); // 10 Hz, 1480 bytes each
//! }
//! let hz = a.rate().unwrap();
//! assert!((hz.rate_hz - 10.0).abs() < 1e-9);
//! assert_eq!(hz.window, 10);
//! assert!((a.bandwidth().unwrap().bytes_per_s - 14_800.0).abs() < 1e-6);
//! ```

use std::collections::VecDeque;

use serde_json::{Value, json};

/// Count, mean, min, max and (population) standard deviation of some values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    pub min: f64,
    pub max: f64,
    pub std: f64,
}

impl Summary {
    /// `None` for no values.
    pub fn of(values: impl Iterator<Item = f64> + Clone) -> Option<Self> {
        let n = values.clone().count();
        if n == 0 {
            return None;
        }
        let mean = values.clone().sum::<f64>() / n as f64;
        let var = values.clone().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        Some(Self {
            n,
            mean,
            min: values.clone().fold(f64::INFINITY, f64::min),
            max: values.fold(f64::NEG_INFINITY, f64::max),
            std: var.sqrt(),
        })
    }
}

/// The rate of a topic over the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rate {
    /// Samples per second.
    pub rate_hz: f64,
    /// Periods between consecutive samples, seconds.
    pub period_s: Summary,
    /// Samples in the window.
    pub window: usize,
}

impl Rate {
    pub fn to_json(&self) -> Value {
        json!({
            "rate_hz": self.rate_hz,
            "period_min_s": self.period_s.min,
            "period_max_s": self.period_s.max,
            "period_std_s": self.period_s.std,
            "window": self.window,
        })
    }
}

/// The bandwidth of a topic over the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bandwidth {
    pub bytes_per_s: f64,
    /// Sample sizes, bytes.
    pub size: Summary,
    pub window: usize,
}

/// Arrival times and sizes of the last `capacity` samples.
#[derive(Debug, Clone)]
pub struct Arrivals {
    capacity: usize,
    samples: VecDeque<(u64, usize, u64)>,
}

impl Arrivals {
    /// A window of `capacity` samples (at least 2).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(2);
        Self {
            capacity,
            samples: VecDeque::with_capacity(capacity),
        }
    }

    /// A sample arrived at `t_ns` (monotonic) with `bytes` bytes.
    pub fn push(&mut self, t_ns: u64, bytes: usize) {
        self.push_seq(t_ns, bytes, 0);
    }

    /// A sample with sequence number `seq` arrived: the rate then counts the samples the
    /// publisher sent (gaps included), not only those that reached the tap.
    pub fn push_seq(&mut self, t_ns: u64, bytes: usize, seq: u64) {
        if self.samples.len() == self.capacity {
            self.samples.pop_front();
        }
        self.samples.push_back((t_ns, bytes, seq));
    }

    /// Samples sent in the window: by sequence numbers when they all increase, else the
    /// samples received.
    fn sent_in_window(&self) -> usize {
        let received = self.samples.len().saturating_sub(1);
        let seqs_increase = self
            .samples
            .iter()
            .zip(self.samples.iter().skip(1))
            .all(|(a, b)| a.2 > 0 && b.2 > a.2);
        match (self.samples.front(), self.samples.back()) {
            (Some(a), Some(b)) if seqs_increase => (b.2 - a.2) as usize,
            _ => received,
        }
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    fn span_s(&self) -> Option<f64> {
        let (first, last) = (self.samples.front()?.0, self.samples.back()?.0);
        (self.samples.len() >= 2 && last > first).then(|| (last - first) as f64 * 1e-9)
    }

    /// Rate and period statistics; `None` with fewer than two samples.
    pub fn rate(&self) -> Option<Rate> {
        let span = self.span_s()?;
        let periods = self
            .samples
            .iter()
            .zip(self.samples.iter().skip(1))
            .map(|(a, b)| b.0.saturating_sub(a.0) as f64 * 1e-9);
        Some(Rate {
            rate_hz: self.sent_in_window() as f64 / span,
            period_s: Summary::of(periods)?,
            window: self.samples.len(),
        })
    }

    /// Bandwidth; `None` with fewer than two samples: the mean sample size times the
    /// samples sent per second (by sequence numbers, see [`Arrivals::push_seq`]).
    pub fn bandwidth(&self) -> Option<Bandwidth> {
        let span = self.span_s()?;
        let size = Summary::of(self.samples.iter().map(|s| s.1 as f64))?;
        Some(Bandwidth {
            bytes_per_s: size.mean * self.sent_in_window() as f64 / span,
            size,
            window: self.samples.len(),
        })
    }
}

/// The last `capacity` values of something (delays).
#[derive(Debug, Clone)]
pub struct Values {
    capacity: usize,
    values: VecDeque<f64>,
}

impl Values {
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            capacity,
            values: VecDeque::with_capacity(capacity),
        }
    }

    pub fn push(&mut self, v: f64) {
        if self.values.len() == self.capacity {
            self.values.pop_front();
        }
        self.values.push_back(v);
    }

    pub fn summary(&self) -> Option<Summary> {
        Summary::of(self.values.iter().copied())
    }
}

/// Bytes for humans: `1.48 KB`, `655.4 KB`, `6.55 MB` (powers of 1000, as `ros2 topic bw`).
pub fn human_bytes(b: f64) -> String {
    if b < 1000.0 {
        format!("{b:.0} B")
    } else if b < 1e6 {
        format!("{:.2} KB", b / 1e3)
    } else if b < 1e9 {
        format!("{:.2} MB", b / 1e6)
    } else {
        format!("{:.2} GB", b / 1e9)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jittered_periods() {
        let mut a = Arrivals::new(100);
        let ts = [0u64, 90, 200, 310, 400];
        for t in ts {
            a.push(t * 1_000_000, 10);
        }
        let r = a.rate().unwrap();
        assert!((r.rate_hz - 10.0).abs() < 1e-9);
        assert!((r.period_s.min - 0.09).abs() < 1e-12 && (r.period_s.max - 0.11).abs() < 1e-12);
        assert!(r.period_s.std > 0.0);
        let mut one = Arrivals::new(5);
        one.push(1, 1);
        assert!(one.rate().is_none() && one.bandwidth().is_none());
    }

    #[test]
    fn lost_samples_do_not_lower_the_rate() {
        let mut a = Arrivals::new(100);
        for (t, seq) in [(0u64, 1u64), (100, 2), (300, 4), (400, 5)] {
            a.push_seq(t * 1_000_000, 10, seq);
        }
        assert!((a.rate().unwrap().rate_hz - 10.0).abs() < 1e-9);
    }

    #[test]
    fn window_slides() {
        let mut v = Values::new(3);
        for x in [100.0, 1.0, 2.0, 3.0] {
            v.push(x);
        }
        let s = v.summary().unwrap();
        assert_eq!((s.n, s.min, s.max, s.mean), (3, 1.0, 3.0, 2.0));
        assert_eq!(human_bytes(14_800.0), "14.80 KB");
    }
}

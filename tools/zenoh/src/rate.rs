//! Per-topic export rates for slow links: `--rate grid=2,scan=10`.
//!
//! A topic with a rate is sent at most that many times a second: the newest sample when one
//! is due (also after the topic went quiet), the others dropped at the bridge, counted as
//! throttled and told to receivers so they do not count them as lost. The 64 KiB grid is
//! limited to [`DEFAULT_GRID_HZ`] unless given; every other topic goes out at the stack's own
//! rate, and the commands (goal, estop) are never limited.
//!
//! ```
//! use floe_zenoh::rate::{Rates, Throttle};
//! use shared_types::Topic;
//!
//! let rates: Rates = "scan=10, odom=50".parse().unwrap();
//! assert_eq!(rates.hz(Topic::Scan), Some(10.0));
//! assert_eq!(rates.hz(Topic::Grid), Some(2.0)); // the default
//! assert_eq!(rates.hz(Topic::Action), None);
//! assert!("lidar=3".parse::<Rates>().unwrap_err().contains("unknown topic"));
//! assert!("estop=1".parse::<Rates>().unwrap_err().contains("never rate-limited"));
//!
//! let mut t = Throttle::new(10.0);
//! assert!(t.admit(0) && !t.admit(50_000_000) && t.admit(100_000_000));
//! // a sample every 40 ms, limited to 10 Hz: on average every 100 ms
//! let mut t = Throttle::new(10.0);
//! let sent = (0..250u64).filter(|i| t.admit(i * 40_000_000)).count();
//! assert_eq!(sent, 100);
//! ```

use std::collections::BTreeMap;
use std::str::FromStr;

use shared_types::Topic;

/// The grid's rate when none is given, Hz.
pub const DEFAULT_GRID_HZ: f64 = 2.0;
/// The lowest rate accepted, Hz.
pub const MIN_HZ: f64 = 0.01;
/// The highest rate accepted, Hz.
pub const MAX_HZ: f64 = 10_000.0;

/// Export rates per topic.
#[derive(Debug, Clone, PartialEq)]
pub struct Rates(BTreeMap<Topic, f64>);

impl Default for Rates {
    fn default() -> Self {
        Self(BTreeMap::from([(Topic::Grid, DEFAULT_GRID_HZ)]))
    }
}

impl Rates {
    /// The rate of `topic`, if it has one.
    pub fn hz(&self, topic: Topic) -> Option<f64> {
        self.0.get(&topic).copied()
    }
}

impl FromStr for Rates {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let mut rates = Rates::default();
        for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
            let (topic, hz) = item
                .split_once('=')
                .ok_or_else(|| format!("{item:?} is not TOPIC=HZ (e.g. grid=2)"))?;
            let topic: Topic = topic.trim().parse().map_err(|e| format!("{e}"))?;
            if topic.is_control_input() {
                return Err(format!(
                    "{topic} is a command: it always goes out at once, never rate-limited"
                ));
            }
            let hz: f64 = hz
                .trim()
                .parse()
                .map_err(|_| format!("{topic}: {:?} is not a number", hz.trim()))?;
            if !(hz.is_finite() && (MIN_HZ..=MAX_HZ).contains(&hz)) {
                return Err(format!(
                    "{topic}: the rate must be from {MIN_HZ} to {MAX_HZ} Hz, got {hz}"
                ));
            }
            rates.0.insert(topic, hz);
        }
        Ok(rates)
    }
}

/// At most one sample per period.
#[derive(Debug, Clone, Copy)]
pub struct Throttle {
    period_ns: u64,
    last_ns: Option<u64>,
}

impl Throttle {
    /// At most `hz` samples a second.
    pub fn new(hz: f64) -> Self {
        Self {
            period_ns: (1e9 / hz) as u64,
            last_ns: None,
        }
    }

    /// Whether a sample at `now_ns` (monotonic) may go; if so, it counts as sent.
    pub fn admit(&mut self, now_ns: u64) -> bool {
        let due = self
            .last_ns
            .is_none_or(|last| now_ns.saturating_sub(last) >= self.period_ns);
        if due {
            // the next slot is one period after this one's, so that a 10 Hz topic limited
            // to 2 Hz goes out every 5th sample, not every 6th; after a pause, from now
            self.last_ns = Some(match self.last_ns {
                Some(last) if now_ns.saturating_sub(last) < 2 * self.period_ns => {
                    last + self.period_ns
                }
                _ => now_ns,
            });
        }
        due
    }
}

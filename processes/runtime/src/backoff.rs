//! [`Backoff`]: the delay between attempts to reach a device (the LIDAR driver's
//! reconnects, the serial drive's): doubling from a first delay up to a cap, back to the
//! first after a success.
//!
//! ```
//! use std::time::Duration;
//! use floe_runtime::Backoff;
//! let mut b = Backoff::new(Duration::from_millis(250), Duration::from_secs(1));
//! assert_eq!(b.next_delay(), Duration::from_millis(250));
//! assert_eq!(b.next_delay(), Duration::from_millis(500));
//! ```

use std::time::Duration;

/// The delay between attempts: doubling from `first` up to `max`, back to `first` after a
/// success.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backoff {
    first: Duration,
    max: Duration,
    next: Duration,
}

impl Backoff {
    /// Starts at `first` (at most `max`).
    pub fn new(first: Duration, max: Duration) -> Self {
        let first = first.min(max);
        Self {
            first,
            max,
            next: first,
        }
    }

    /// The delay before the next attempt (and doubles the one after).
    pub fn next_delay(&mut self) -> Duration {
        let d = self.next;
        self.next = (self.next * 2).min(self.max);
        d
    }

    /// An attempt worked: the next failure waits `first` again.
    pub fn succeeded(&mut self) {
        self.next = self.first;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_to_its_cap_and_resets() {
        let mut b = Backoff::new(Duration::from_millis(250), Duration::from_secs(2));
        let ms: Vec<u128> = (0..6).map(|_| b.next_delay().as_millis()).collect();
        assert_eq!(ms, [250, 500, 1000, 2000, 2000, 2000]);
        b.succeeded();
        assert_eq!(b.next_delay().as_millis(), 250);
    }
}

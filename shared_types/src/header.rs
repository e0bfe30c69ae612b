//! The [`Header`] every floe sample starts with, and the process-independent clock
//! [`monotonic_ns()`] its stamps are taken from.
//!
//! `stamp_ns` says when the sample's content is valid; `origin_stamp_ns` carries the stamp of
//! the scan that (transitively) caused it, so any consumer can compute the end-to-end latency
//! from the LIDAR scan to itself without a side channel.
//!
//! ```
//! use shared_types::{Header, monotonic_ns};
//!
//! let scan = Header::at(monotonic_ns());
//! // slam, policy and drive propagate the scan's stamp as the origin of what they publish
//! let action = Header::caused_by(monotonic_ns(), &scan);
//! assert_eq!(action.origin_stamp_ns, scan.stamp_ns);
//! assert!(action.latency_ns(monotonic_ns()) < 1_000_000_000);
//! ```

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use iceoryx2_bb_posix::clock::{ClockType, Time};

/// The common first field of every floe sample.
///
/// All stamps are nanoseconds of `CLOCK_MONOTONIC` (see [`monotonic_ns()`]), which is shared by
/// all processes of a host, so stamps from different processes can be subtracted. In lockstep
/// mode the simulator sets the stamps from simulated time instead; then they are comparable
/// with each other but not with [`monotonic_ns()`].
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, Hash, ZeroCopySend, PlacementDefault)]
#[type_name("floe::Header::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct Header {
    /// Per-publisher sequence number, starting at 1. Assigned by
    /// [`Publisher`](crate::Publisher) on every send (whatever the caller wrote), so gaps
    /// reveal samples lost to a full subscriber buffer; 0 means "never sent".
    pub seq: u64,
    /// When the content of the sample is valid, in monotonic nanoseconds.
    pub stamp_ns: u64,
    /// The `stamp_ns` of the scan that caused this sample (a scan's own origin is its stamp).
    pub origin_stamp_ns: u64,
}

const _: () = assert!(size_of::<Header>() == 24 && align_of::<Header>() == 8);

impl Header {
    /// A header that starts a new causal chain: its origin is its own stamp (a scan, a goal
    /// given by a user, ...).
    pub const fn at(stamp_ns: u64) -> Self {
        Self {
            seq: 0,
            stamp_ns,
            origin_stamp_ns: stamp_ns,
        }
    }

    /// A header for a sample computed from `cause`: the origin stamp is propagated.
    pub const fn caused_by(stamp_ns: u64, cause: &Header) -> Self {
        Self {
            seq: 0,
            stamp_ns,
            origin_stamp_ns: cause.origin_stamp_ns,
        }
    }

    /// [`Header::at`] the current [`monotonic_ns()`].
    pub fn now() -> Self {
        Self::at(monotonic_ns())
    }

    /// Nanoseconds from the originating scan to `now_ns` (0 if `now_ns` is earlier).
    pub const fn latency_ns(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.origin_stamp_ns)
    }
}

/// Nanoseconds of `CLOCK_MONOTONIC`: steady, and the same clock in every process of the host
/// (unlike [`std::time::Instant`], whose value cannot be sent to another process).
///
/// Does not allocate. Returns 0 only if the clock is unavailable, which Linux never reports.
pub fn monotonic_ns() -> u64 {
    match Time::now_with_clock(ClockType::Monotonic) {
        Ok(t) => t.seconds() * 1_000_000_000 + u64::from(t.nanoseconds()),
        Err(_) => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_advances_and_is_not_zero() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0);
        assert!(b >= a);
    }

    #[test]
    fn origin_propagates_through_a_chain() {
        let scan = Header::at(100);
        let grid = Header::caused_by(150, &scan);
        let action = Header::caused_by(180, &grid);
        assert_eq!(action.origin_stamp_ns, 100);
        assert_eq!(action.latency_ns(250), 150);
        assert_eq!(action.latency_ns(50), 0);
    }
}

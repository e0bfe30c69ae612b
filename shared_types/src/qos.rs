//! The one QoS table: how every topic's iceoryx2 services are sized.
//!
//! Every port of a topic is opened with the same values (`open_or_create` verifies that an
//! existing service offers at least what is requested), so a process built with an older table
//! is refused with [`OpenError::IncompatibleQos`](crate::OpenError::IncompatibleQos) instead of
//! misbehaving.
//!
//! Rules behind the numbers:
//! - `safe_overflow` is on everywhere: a full subscriber buffer drops its *oldest* sample, so a
//!   slow or stalled inspector tap can never block or slow down a publisher. Subscribers see the
//!   loss as a gap in `header.seq` ([`Subscriber::missed()`](crate::Subscriber::missed)).
//! - `max_subscribers` = the stack's own consumers + [`TAPS`] for inspectors, recorders and
//!   viewers (`floe topic echo/hz/bw`, `floe record`, the viz).
//! - `max_publishers` = 2 where one process publishes (room for a restarted process while its
//!   dead predecessor is not yet cleaned up, or a replay), more where several parties may.
//! - `max_nodes` = publishers + subscribers (a process has one node; this also bounds how many
//!   processes may hold the service open).
//! - `history` > 0 only for state-like topics a late joiner must see at once (the goal, the
//!   e-stop state, the map, the episode status); a history is delivered when the publisher next
//!   sends or calls [`Publisher::update_connections()`](crate::Publisher::update_connections).
//! - Each publisher preallocates `max_subscribers * (buffer + borrowed) + history + 2` samples in
//!   shared memory, which matters only for the 64 KiB grid (about 3.3 MiB per grid publisher).
//!
//! ```
//! use shared_types::{Topic, qos};
//!
//! let q = qos(Topic::EStop);
//! assert!(q.safe_overflow && q.history == 1);
//! assert!(Topic::all().iter().all(|t| qos(*t).max_subscribers >= 8));
//! ```

use crate::topics::Topic;

/// Subscriber slots kept free on every topic for inspector taps, recorders and viewers.
pub const TAPS: usize = 8;

/// The sizing of one topic's services.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples a subscriber buffers before the oldest is overwritten.
    pub subscriber_buffer: usize,
    /// Samples a subscriber may hold at once (a [`Sample`](crate::Sample) is a borrow).
    pub max_borrowed: usize,
    /// Past samples delivered to a subscriber that connects late.
    pub history: usize,
    /// Publishers (and notifiers of the paired event service).
    pub max_publishers: usize,
    /// Subscribers (and listeners of the paired event service).
    pub max_subscribers: usize,
    /// Nodes (processes) that may open the service.
    pub max_nodes: usize,
    /// Overwrite the oldest sample instead of blocking the publisher. Always `true`.
    pub safe_overflow: bool,
}

impl Qos {
    pub(crate) const fn new(
        subscriber_buffer: usize,
        history: usize,
        max_publishers: usize,
        consumers: usize,
    ) -> Self {
        let max_subscribers = consumers + TAPS;
        Self {
            subscriber_buffer,
            // `Subscriber::latest()` holds the newest while fetching the next, and a consumer
            // may keep the previous sample: 3 covers both.
            max_borrowed: 3,
            history,
            max_publishers,
            max_subscribers,
            max_nodes: max_publishers + max_subscribers,
            safe_overflow: true,
        }
    }
}

impl Qos {
    /// Applies these sizes to an iceoryx2 publish-subscribe service builder: floe's ports
    /// and anything that opens floe's services directly (the benchmark's raw-iceoryx2
    /// baseline) size them the same way.
    pub fn apply<T, S>(
        &self,
        builder: iceoryx2::service::builder::publish_subscribe::Builder<T, (), S>,
    ) -> iceoryx2::service::builder::publish_subscribe::Builder<T, (), S>
    where
        T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend,
        S: iceoryx2::service::Service,
    {
        builder
            .subscriber_max_buffer_size(self.subscriber_buffer)
            .subscriber_max_borrowed_samples(self.max_borrowed)
            .history_size(self.history)
            .max_publishers(self.max_publishers)
            .max_subscribers(self.max_subscribers)
            .max_nodes(self.max_nodes)
            .enable_safe_overflow(self.safe_overflow)
    }
}

/// The QoS of `topic`, from the topic table (see [`Topic`], whose rows say why).
pub const fn qos(topic: Topic) -> Qos {
    topic.qos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_sane() {
        for t in Topic::all() {
            let q = qos(*t);
            assert!(q.safe_overflow, "{t}");
            assert!(q.max_subscribers > TAPS, "{t}");
            assert!(q.history <= q.subscriber_buffer, "{t}");
            assert!(q.max_borrowed >= 2, "{t}");
            assert!(q.max_nodes >= q.max_publishers + q.max_subscribers, "{t}");
        }
    }
}

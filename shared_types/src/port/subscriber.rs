//! [`Subscriber`]: receives samples of one type from one topic, read in place in shared
//! memory as [`Sample`]s.
//!
//! A subscriber also keeps count of what it received and of what it lost: gaps in the
//! publishers' `header.seq` mean a full buffer overwrote samples (every topic has safe
//! overflow, so a slow subscriber loses its oldest samples and never blocks a publisher).
//!
//! ```
//! use shared_types::{EStop, FloeNode, Namespace};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-sub-{}", std::process::id()))?;
//! let node = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let estops = node.subscriber::<EStop>()?;
//! assert!(estops.receive()?.is_none());
//! // (a publisher must outlive the delivery)
//! let publisher = node.publisher::<EStop>()?;
//! publisher.publish_with(|e| e.engaged = 1)?;
//! let e = estops.receive()?.expect("sent above");
//! assert!(e.is_engaged());
//! assert_eq!((estops.received(), estops.missed()), (1, 0));
//! # Ok(())
//! # }
//! ```

use core::cell::Cell;
use core::fmt;
use core::ops::Deref;

use iceoryx2::port::ReceiveError as IoxReceiveError;
use iceoryx2::port::update_connections::ConnectionFailure;

use super::{Ipc, iox};
use crate::topics::{ServicePath, TopicSample};

/// Receiving failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReceiveError {
    /// iceoryx2 could not hand out a sample (e.g. more samples held than `max_borrowed`).
    #[error("cannot receive {type_name} on topic {path}: {cause}")]
    Receive {
        /// The topic.
        path: ServicePath,
        /// The sample type (for a raw tap: the type the service carries is unknown here).
        type_name: &'static str,
        /// What iceoryx2 reported.
        cause: IoxReceiveError,
    },
    /// The subscriber could not refresh its connections to the publishers.
    #[error("cannot connect the subscriber of topic {path} to its publishers: {cause}")]
    Connection {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: ConnectionFailure,
    },
}

/// Counts received and missed samples from the publishers' sequence numbers.
#[derive(Debug, Default)]
pub(super) struct SeqTracker {
    last_origin: Cell<u128>,
    last_seq: Cell<u64>,
    received: Cell<u64>,
    missed: Cell<u64>,
}

impl SeqTracker {
    /// One sample with `seq` from the publisher with id `origin`.
    pub(super) fn track(&self, origin: u128, seq: u64) {
        let last = self.last_seq.get();
        if origin == self.last_origin.get() && last != 0 && seq > last {
            self.missed
                .set(self.missed.get().saturating_add(seq - last - 1));
        }
        self.last_origin.set(origin);
        self.last_seq.set(seq);
        self.received.set(self.received.get() + 1);
    }

    pub(super) fn received(&self) -> u64 {
        self.received.get()
    }

    pub(super) fn missed(&self) -> u64 {
        self.missed.get()
    }
}

/// Receives `T` from one topic.
pub struct Subscriber<T: TopicSample> {
    path: ServicePath,
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    seq: SeqTracker,
}

impl<T: TopicSample> fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Subscriber")
            .field("path", &self.path)
            .field("type", &T::TYPE_NAME)
            .field("received", &self.seq.received())
            .field("missed", &self.seq.missed())
            .finish()
    }
}

impl<T: TopicSample> Subscriber<T> {
    pub(super) fn new(
        path: ServicePath,
        subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    ) -> Self {
        Self {
            path,
            subscriber,
            seq: SeqTracker::default(),
        }
    }

    /// The topic.
    pub fn path(&self) -> ServicePath {
        self.path
    }

    /// The oldest buffered sample, if any.
    pub fn receive(&self) -> Result<Option<Sample<T>>, ReceiveError> {
        let sample = iox(|| self.subscriber.receive()).map_err(|cause| ReceiveError::Receive {
            path: self.path,
            type_name: T::TYPE_NAME,
            cause,
        })?;
        Ok(sample.map(|inner| {
            self.seq
                .track(inner.origin().value(), inner.payload().header().seq);
            Sample { inner }
        }))
    }

    /// The newest buffered sample, dropping all older ones.
    pub fn latest(&self) -> Result<Option<Sample<T>>, ReceiveError> {
        let mut newest = None;
        while let Some(sample) = self.receive()? {
            newest = Some(sample);
        }
        Ok(newest)
    }

    /// Whether a sample is buffered.
    pub fn has_samples(&self) -> Result<bool, ReceiveError> {
        iox(|| self.subscriber.has_samples()).map_err(|cause| ReceiveError::Connection {
            path: self.path,
            cause,
        })
    }

    /// Samples received so far (including those skipped by [`latest()`](Self::latest)).
    pub fn received(&self) -> u64 {
        self.seq.received()
    }

    /// Samples lost so far: gaps in `header.seq` between consecutive samples of the same
    /// publisher (a full buffer overwrote them). Not counted across a change of publisher.
    pub fn missed(&self) -> u64 {
        self.seq.missed()
    }
}

/// A received sample, read in place in shared memory through `Deref`.
pub struct Sample<T: TopicSample> {
    inner: iceoryx2::sample::Sample<Ipc, T, ()>,
}

impl<T: TopicSample> Sample<T> {
    /// The iceoryx2 id of the publisher that sent it.
    pub fn publisher_id(&self) -> u128 {
        self.inner.origin().value()
    }
}

impl<T: TopicSample> Deref for Sample<T> {
    type Target = T;

    fn deref(&self) -> &T {
        self.inner.payload()
    }
}

impl<T: TopicSample> fmt::Debug for Sample<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.inner.payload(), f)
    }
}

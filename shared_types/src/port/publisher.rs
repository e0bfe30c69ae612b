//! [`Publisher`]: sends samples of one type on one topic, written in place in shared memory.
//!
//! A send goes through two typestates: [`Publisher::loan`] hands out an uninitialised
//! [`LoanedSample`]; initialising it ([`zeroed`](LoanedSample::zeroed),
//! [`write`](LoanedSample::write)) gives a [`ReadySample`], which [`send`](ReadySample::send)
//! sends and announces to the topic's [`Listener`](super::Listener)s. [`Publisher::publish_with`]
//! and [`Publisher::publish`] do all three steps. Failures are [`SendError`]s naming the topic.
//!
//! ```
//! use shared_types::{FloeNode, Namespace, WheelCommand};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-pub-{}", std::process::id()))?;
//! let node = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let commands = node.publisher::<WheelCommand>()?;
//! let mut cmd = commands.loan()?.zeroed();
//! cmd.left_rad_s = 1.5;
//! assert_eq!(cmd.send()?, 0); // no subscriber yet
//! assert_eq!(commands.sent(), 1);
//! # Ok(())
//! # }
//! ```

use core::cell::Cell;
use core::fmt;
use core::mem::MaybeUninit;
use core::ops::{Deref, DerefMut};

use iceoryx2::port::LoanError;
use iceoryx2::port::SendError as IoxSendError;
use iceoryx2::port::notifier::NotifierNotifyError;
use iceoryx2::port::update_connections::{ConnectionFailure, UpdateConnections};

use super::{Ipc, iox};
use crate::topics::{ServicePath, TopicSample};

/// A sample could not be loaned, sent or announced.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SendError {
    /// No sample could be loaned (all of the publisher's samples are in use).
    #[error("cannot loan a sample of {type_name} on topic {path}: {cause}")]
    Loan {
        /// The topic.
        path: ServicePath,
        /// The sample type.
        type_name: &'static str,
        /// What iceoryx2 reported.
        cause: LoanError,
    },
    /// Sending failed.
    #[error("cannot send {type_name} on topic {path}: {cause}")]
    Send {
        /// The topic.
        path: ServicePath,
        /// The sample type.
        type_name: &'static str,
        /// What iceoryx2 reported.
        cause: IoxSendError,
    },
    /// Waking the listeners failed after a successful send.
    #[error("cannot notify the listeners of topic {path}: {cause}")]
    Notify {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: NotifierNotifyError,
    },
    /// The publisher could not refresh its connections.
    #[error("cannot update the connections of the publisher on topic {path}: {cause}")]
    UpdateConnections {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: ConnectionFailure,
    },
    /// Bytes to forward are not one sample of the topic's type.
    #[error("cannot forward {found} bytes as {type_name} on topic {path}: it has {expected}")]
    Size {
        /// The topic.
        path: ServicePath,
        /// The sample type.
        type_name: &'static str,
        /// The type's size, bytes.
        expected: usize,
        /// The bytes given.
        found: usize,
    },
}

/// Sends `T` on one topic and wakes the topic's [`Listener`](super::Listener)s.
///
/// Every send sets `header.seq` to the next per-publisher sequence number (1, 2, ...).
pub struct Publisher<T: TopicSample> {
    path: ServicePath,
    publisher: iceoryx2::port::publisher::Publisher<Ipc, T, ()>,
    notifier: iceoryx2::port::notifier::Notifier<Ipc>,
    seq: Cell<u64>,
}

impl<T: TopicSample> fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Publisher")
            .field("path", &self.path)
            .field("type", &T::TYPE_NAME)
            .field("sent", &self.seq.get())
            .finish()
    }
}

impl<T: TopicSample> Publisher<T> {
    pub(super) fn new(
        path: ServicePath,
        publisher: iceoryx2::port::publisher::Publisher<Ipc, T, ()>,
        notifier: iceoryx2::port::notifier::Notifier<Ipc>,
    ) -> Self {
        Self {
            path,
            publisher,
            notifier,
            seq: Cell::new(0),
        }
    }

    /// The topic.
    pub fn path(&self) -> ServicePath {
        self.path
    }

    /// The iceoryx2 id of the port, as subscribers see it on each sample
    /// ([`RawSample::publisher_id`](crate::RawSample::publisher_id)).
    pub fn id(&self) -> u128 {
        self.publisher.id().value()
    }

    /// Samples sent so far (the `seq` of the last one).
    pub fn sent(&self) -> u64 {
        self.seq.get()
    }

    /// Loans an uninitialised sample in shared memory, to be written in place.
    pub fn loan(&self) -> Result<LoanedSample<'_, T>, SendError> {
        let sample = iox(|| self.publisher.loan_uninit()).map_err(|cause| SendError::Loan {
            path: self.path,
            type_name: T::TYPE_NAME,
            cause,
        })?;
        Ok(LoanedSample {
            sample,
            publisher: self,
        })
    }

    /// Loans a sample, zeroes it in place, lets `fill` write it, sends it and wakes the
    /// listeners. Returns the number of subscribers reached. The way to send large samples:
    /// nothing is built on the stack.
    pub fn publish_with<F: FnOnce(&mut T)>(&self, fill: F) -> Result<usize, SendError> {
        let mut sample = self.loan()?.zeroed();
        fill(&mut sample);
        sample.send()
    }

    /// Loans a sample and lets `fill` overwrite it in place, without zeroing it first, sends
    /// it and wakes the listeners. `fill` sees the loan's old bytes (zeros, or an earlier
    /// sample's) and must write every field: the way to send a large sample written whole
    /// (the 64 KiB grid), one write of its bytes instead of two.
    pub fn publish_overwrite<F: FnOnce(&mut T)>(&self, fill: F) -> Result<usize, SendError> {
        // SAFETY: every byte pattern is a valid `T` (`Pod`), and the loan's bytes are
        // initialised: iceoryx2 zero-fills a data segment when it creates it (and the
        // operating system maps shared memory zeroed), and afterwards a chunk holds an
        // earlier sample of `T`, which has no padding: never bytes Rust left uninitialised.
        let mut sample = unsafe { self.loan()?.assume_init() };
        fill(&mut sample);
        sample.send()
    }

    /// Sends a sample received from elsewhere byte for byte, its header (sequence number and
    /// stamps) included, and wakes the listeners: how a bridge mirrors another stack's topic.
    /// `bytes` must be exactly one `T` ([`SendError::Size`] otherwise); any content is a
    /// valid `T` ([`Pod`](crate::Pod)), checking values is the caller's job. The sample keeps
    /// its sender's `seq`, so [`sent()`](Self::sent) does not count it.
    pub fn forward(&self, bytes: &[u8]) -> Result<usize, SendError> {
        if bytes.len() != size_of::<T>() {
            return Err(SendError::Size {
                path: self.path,
                type_name: T::TYPE_NAME,
                expected: size_of::<T>(),
                found: bytes.len(),
            });
        }
        let mut loan = self.loan()?;
        // SAFETY: `bytes` holds exactly `size_of::<T>()` bytes (checked above) and does not
        // overlap the loan, which is aligned memory for one `T` in shared memory; after the
        // copy every byte of it is written, and every byte pattern is a valid `T` (`Pod`),
        // which is what `assume_init` requires.
        let sample = unsafe {
            core::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                loan.as_mut_ptr().cast::<u8>(),
                size_of::<T>(),
            );
            loan.assume_init()
        };
        sample.send_as_is()
    }

    /// Copies `value` into a loan, sends it and wakes the listeners.
    pub fn publish(&self, value: &T) -> Result<usize, SendError> {
        self.loan()?.write(value).send()
    }

    /// Connects subscribers that appeared since the last send and delivers their history.
    pub fn update_connections(&self) -> Result<(), SendError> {
        iox(|| self.publisher.update_connections()).map_err(|cause| SendError::UpdateConnections {
            path: self.path,
            cause,
        })
    }

    fn notify(&self) -> Result<(), SendError> {
        match iox(|| self.notifier.notify()) {
            Ok(_)
            | Err(
                NotifierNotifyError::MissedDeadline
                | NotifierNotifyError::UnableToAcquireElapsedTime,
            ) => Ok(()),
            Err(cause) => Err(SendError::Notify {
                path: self.path,
                cause,
            }),
        }
    }
}

/// A loaned, not yet initialised sample in shared memory. Initialise it with
/// [`zeroed()`](Self::zeroed), [`write()`](Self::write) or, after writing through
/// [`as_mut_ptr()`](Self::as_mut_ptr), [`assume_init()`](Self::assume_init); dropping it returns
/// the memory unsent.
pub struct LoanedSample<'p, T: TopicSample> {
    sample: iceoryx2::sample_mut_uninit::SampleMutUninit<Ipc, MaybeUninit<T>, ()>,
    publisher: &'p Publisher<T>,
}

impl<'p, T: TopicSample> LoanedSample<'p, T> {
    /// Pointer to the uninitialised payload, valid while the loan lives.
    pub fn as_mut_ptr(&mut self) -> *mut T {
        self.sample.payload_mut().as_mut_ptr()
    }

    /// Initialises the payload in place to its (all-zero) default.
    pub fn zeroed(mut self) -> ReadySample<'p, T> {
        // SAFETY: the loan is memory for exactly one `T`, aligned for `T` and not yet
        // initialised, which is what `PlacementDefault` requires; afterwards the payload is
        // fully initialised, as `assume_init` requires.
        let sample = unsafe {
            T::placement_default(self.sample.payload_mut().as_mut_ptr());
            self.sample.assume_init()
        };
        ReadySample {
            sample,
            publisher: self.publisher,
        }
    }

    /// Copies `value` into the payload (straight into shared memory, no stack temporary).
    pub fn write(mut self, value: &T) -> ReadySample<'p, T> {
        // SAFETY: `value` is a valid `T` outside the loan (the loan is not yet reachable from
        // safe code), the destination is aligned, sized memory for one `T`; after the copy the
        // payload is fully initialised, as `assume_init` requires.
        let sample = unsafe {
            core::ptr::copy_nonoverlapping(value, self.sample.payload_mut().as_mut_ptr(), 1);
            self.sample.assume_init()
        };
        ReadySample {
            sample,
            publisher: self.publisher,
        }
    }

    /// Declares the payload initialised.
    ///
    /// # Safety
    ///
    /// Every field of the payload must have been written through
    /// [`as_mut_ptr()`](Self::as_mut_ptr).
    pub unsafe fn assume_init(self) -> ReadySample<'p, T> {
        ReadySample {
            // SAFETY: guaranteed by the caller.
            sample: unsafe { self.sample.assume_init() },
            publisher: self.publisher,
        }
    }
}

/// An initialised loan, readable and writable through `Deref`, sent with [`send()`](Self::send).
pub struct ReadySample<'p, T: TopicSample> {
    sample: iceoryx2::sample_mut::SampleMut<Ipc, T, ()>,
    publisher: &'p Publisher<T>,
}

impl<T: TopicSample> ReadySample<'_, T> {
    /// Sets `header.seq`, sends, and wakes the listeners. Returns the number of subscribers
    /// reached.
    pub fn send(mut self) -> Result<usize, SendError> {
        let publisher = self.publisher;
        let seq = publisher.seq.get() + 1;
        self.sample.payload_mut().header_mut().seq = seq;
        let reached = self.send_as_is()?;
        publisher.seq.set(seq);
        Ok(reached)
    }

    /// Sends with the header as it is (a forwarded sample keeps its sender's `seq`), and
    /// wakes the listeners.
    fn send_as_is(self) -> Result<usize, SendError> {
        let publisher = self.publisher;
        let sample = self.sample;
        let reached = iox(|| sample.send()).map_err(|cause| SendError::Send {
            path: publisher.path,
            type_name: T::TYPE_NAME,
            cause,
        })?;
        publisher.notify()?;
        Ok(reached)
    }
}

impl<T: TopicSample> Deref for ReadySample<'_, T> {
    type Target = T;

    fn deref(&self) -> &T {
        self.sample.payload()
    }
}

impl<T: TopicSample> DerefMut for ReadySample<'_, T> {
    fn deref_mut(&mut self) -> &mut T {
        self.sample.payload_mut()
    }
}

//! [`Listener`]: sleeps until something is published on a topic; and [`Waiter`], the way a
//! process loop waits for its one input ([`WaitMode`]: on the event, or busy-polling).
//!
//! Waiting is event-driven by default: [`Waiter::wait`] sleeps on the topic's listener (no
//! allocation, woken by the publisher's notify). `--busy-poll` instead yields the CPU once and
//! returns, for the lowest latency: spinning without yielding collapses when more processes
//! than cores spin. A process with several inputs waits on a [`WaitSet`](super::WaitSet).
//!
//! ```
//! use core::time::Duration;
//! use shared_types::{FloeNode, Namespace, WaitMode, Waiter, WheelCommand};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-listener-{}", std::process::id()))?;
//! let node = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let woken = node.listener::<WheelCommand>()?;
//! assert_eq!(woken.try_wait()?, 0);
//! node.publisher::<WheelCommand>()?.publish_with(|_| ())?;
//! assert!(woken.timed_wait(Duration::from_secs(5))? > 0);
//!
//! assert_eq!(WaitMode::from_busy_poll(true), WaitMode::BusyPoll);
//! let waiter = Waiter::new(woken, WaitMode::Event);
//! waiter.wait(Duration::from_millis(1))?; // times out: nothing new
//! # Ok(())
//! # }
//! ```

use core::fmt;
use core::time::Duration;

use iceoryx2::port::listener::ListenerWaitError;

use super::{Ipc, iox};
use crate::topics::ServicePath;

/// Waiting failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WaitError {
    /// A wait was interrupted by a signal (e.g. Ctrl-C).
    #[error("waiting on topic {path} was interrupted by a signal")]
    Interrupted {
        /// The topic.
        path: ServicePath,
    },
    /// Waiting on a listener failed.
    #[error("cannot wait on topic {path}: {cause}")]
    Listener {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: ListenerWaitError,
    },
    /// Waiting on a [`WaitSet`](super::WaitSet) failed.
    #[error("cannot wait on the WaitSet of {topics}: {cause}")]
    WaitSet {
        /// The attached topics, comma-separated.
        topics: String,
        /// What iceoryx2 reported.
        cause: iceoryx2::waitset::WaitSetRunError,
    },
}

/// The shortest timeout [`Listener::timed_wait`] hands to iceoryx2 (see there).
pub const MIN_TIMED_WAIT: Duration = Duration::from_micros(1);

/// Wakes up when something is published on a topic. Waiting allocates nothing.
pub struct Listener {
    path: ServicePath,
    listener: iceoryx2::port::listener::Listener<Ipc>,
}

impl fmt::Debug for Listener {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Listener")
            .field("path", &self.path)
            .finish()
    }
}

impl Listener {
    pub(super) fn new(
        path: ServicePath,
        listener: iceoryx2::port::listener::Listener<Ipc>,
    ) -> Self {
        Self { path, listener }
    }

    /// The topic.
    pub fn path(&self) -> ServicePath {
        self.path
    }

    /// Waits at most `timeout` for a publish; returns the number of notifications collected
    /// (0: timed out). A timeout under a microsecond only collects what is pending.
    pub fn timed_wait(&self, timeout: Duration) -> Result<u64, WaitError> {
        if timeout < MIN_TIMED_WAIT {
            // iceoryx2 0.10 turns the timeout into a socket timeout in whole microseconds, and
            // a socket timeout of zero means "block until something arrives": a realtime loop
            // whose deadline was 0.4 us away slept forever.
            return self.try_wait();
        }
        self.map(iox(|| self.listener.timed_wait(|_| (), timeout)))
    }

    /// Waits for a publish; returns the number of notifications collected.
    pub fn blocking_wait(&self) -> Result<u64, WaitError> {
        self.map(iox(|| self.listener.blocking_wait(|_| ())))
    }

    /// Collects pending notifications without waiting.
    pub fn try_wait(&self) -> Result<u64, WaitError> {
        self.map(iox(|| self.listener.try_wait(|_| ())))
    }

    /// The iceoryx2 listener, for [`WaitSet::attach`](super::WaitSet::attach).
    pub(super) fn as_iox(&self) -> &iceoryx2::port::listener::Listener<Ipc> {
        &self.listener
    }

    fn map(&self, result: Result<u64, ListenerWaitError>) -> Result<u64, WaitError> {
        result.map_err(|cause| match cause {
            ListenerWaitError::InterruptSignal => WaitError::Interrupted { path: self.path },
            cause => WaitError::Listener {
                path: self.path,
                cause,
            },
        })
    }
}

/// How a process waits for its inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitMode {
    /// Sleep on the topic's event until a publisher notifies.
    Event,
    /// Poll, yielding the CPU between polls.
    BusyPoll,
}

impl WaitMode {
    /// `BusyPoll` if `busy` (the processes' `--busy-poll`), else `Event`.
    pub fn from_busy_poll(busy: bool) -> Self {
        if busy { Self::BusyPoll } else { Self::Event }
    }
}

/// Waits for new samples on one topic.
#[derive(Debug)]
pub struct Waiter {
    listener: Listener,
    mode: WaitMode,
}

impl Waiter {
    /// Waits on `listener` in `mode`.
    pub fn new(listener: Listener, mode: WaitMode) -> Self {
        Self { listener, mode }
    }

    /// Waits up to `timeout` for a notification (event mode), or yields once (busy-poll).
    /// The caller then polls its subscriber; either way nothing is allocated. A wait cut
    /// short by a signal is no error: the caller checks its shutdown flag next.
    pub fn wait(&self, timeout: Duration) -> Result<(), WaitError> {
        match self.mode {
            WaitMode::Event => match self.listener.timed_wait(timeout) {
                Ok(_) | Err(WaitError::Interrupted { .. }) => Ok(()),
                Err(e) => Err(e),
            },
            WaitMode::BusyPoll => {
                // Notifications of one event id coalesce in iceoryx2 (a flag, not a
                // queue), so a poller need not drain them: it only yields the CPU.
                std::thread::yield_now();
                Ok(())
            }
        }
    }
}

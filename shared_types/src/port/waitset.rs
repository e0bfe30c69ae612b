//! [`WaitSet`]: one wait on several [`Listener`]s, for a process with several inputs
//! (`floe-drive` sleeps on wheel ticks, actions and e-stops at once).
//!
//! Attach each listener ([`WaitSet::attach`], keeping the returned [`WaitSetGuard`] alive
//! while it should stay attached), then [`wait`](WaitSet::wait) with a timeout. The WaitSet
//! only says that something arrived: the caller then drains the listeners
//! ([`Listener::try_wait`]) and polls its subscribers. iceoryx2 0.10 allocates two small
//! blocks per wake-up (counted as iceoryx2's by [`alloc_count`](crate::alloc_count)).
//!
//! ```
//! use core::time::Duration;
//! use shared_types::{Action, EStop, FloeNode, Namespace};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-waitset-{}", std::process::id()))?;
//! let node = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let (actions, estops) = (node.listener::<Action>()?, node.listener::<EStop>()?);
//! let waitset = node.waitset()?;
//! let _guards = (waitset.attach(&actions)?, waitset.attach(&estops)?);
//!
//! node.publisher::<EStop>()?.publish_with(|e| e.engaged = 1)?;
//! assert_eq!(waitset.wait(Duration::from_secs(5))?, 1);
//! assert!(estops.try_wait()? > 0);
//! # Ok(())
//! # }
//! ```

use core::cell::RefCell;
use core::fmt;
use core::time::Duration;

use iceoryx2::prelude::{CallbackProgression, WaitSetBuilder};
use iceoryx2::waitset::{
    WaitSetAttachmentError, WaitSetAttachmentId, WaitSetCreateError, WaitSetRunResult,
};

use super::{FloeNode, Ipc, Listener, WaitError, iox};
use crate::topics::ServicePath;

/// A WaitSet could not be created or a listener not attached.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WaitSetError {
    /// iceoryx2 could not create the WaitSet.
    #[error("cannot create an iceoryx2 WaitSet: {0}")]
    Create(WaitSetCreateError),
    /// A listener could not be attached.
    #[error("cannot attach the listener of topic {path} to a WaitSet: {cause}")]
    Attach {
        /// The listener's topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: WaitSetAttachmentError,
    },
}

/// Waits on several [`Listener`]s at once; created by [`FloeNode::waitset()`].
pub struct WaitSet {
    waitset: iceoryx2::waitset::WaitSet<Ipc>,
    // for error messages only; filled while attaching, never in a wait
    topics: RefCell<Vec<ServicePath>>,
    /// Each attachment, in the order attached: its id and the address of its listener (a
    /// listener cannot move while attached: the guard borrows it), so that
    /// [`wait_and_consume`](Self::wait_and_consume) drains only the listeners that fired.
    attached: RefCell<Vec<(WaitSetAttachmentId<Ipc>, usize)>>,
}

impl fmt::Debug for WaitSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("WaitSet")
            .field("topics", &self.topics.borrow())
            .finish()
    }
}

/// Keeps a listener attached to a [`WaitSet`]; dropping it detaches the listener.
pub struct WaitSetGuard<'w, 'l> {
    guard: iceoryx2::waitset::WaitSetGuard<'w, 'l, Ipc>,
    path: ServicePath,
}

impl fmt::Debug for WaitSetGuard<'_, '_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("WaitSetGuard")
            .field("path", &self.path)
            .finish()
    }
}

/// A listener's identity while it is attached: its address.
fn address(listener: &Listener) -> usize {
    core::ptr::from_ref(listener) as usize
}

/// One attachment that had an event in a [`WaitSet::wait_with`].
pub struct Woken<'a> {
    id: &'a WaitSetAttachmentId<Ipc>,
}

impl Woken<'_> {
    /// Whether the event came from the listener attached by `guard`.
    pub fn is(&self, guard: &WaitSetGuard<'_, '_>) -> bool {
        self.id.has_event_from(&guard.guard)
    }
}

impl FloeNode {
    /// A WaitSet to wait on several [`Listener`]s at once. It treats signals as the node does
    /// (by default it leaves them to the process: a signal ends a wait early, as a timeout).
    pub fn waitset(&self) -> Result<WaitSet, WaitSetError> {
        let waitset = iox(|| {
            WaitSetBuilder::new()
                .signal_handling_mode(self.signal_handling)
                .create::<Ipc>()
        })
        .map_err(WaitSetError::Create)?;
        Ok(WaitSet {
            waitset,
            topics: RefCell::new(Vec::new()),
            attached: RefCell::new(Vec::new()),
        })
    }
}

impl WaitSet {
    /// Attaches `listener`: a publish on its topic ends the next [`wait`](Self::wait).
    pub fn attach<'w, 'l>(
        &'w self,
        listener: &'l Listener,
    ) -> Result<WaitSetGuard<'w, 'l>, WaitSetError> {
        let path = listener.path();
        let guard = iox(|| self.waitset.attach_notification(listener.as_iox()))
            .map_err(|cause| WaitSetError::Attach { path, cause })?;
        self.topics.borrow_mut().push(path);
        self.attached
            .borrow_mut()
            .push((WaitSetAttachmentId::from_guard(&guard), address(listener)));
        Ok(WaitSetGuard { guard, path })
    }

    /// Attaches every one of `listeners`.
    pub fn attach_all<'w, 'l>(
        &'w self,
        listeners: &'l [Listener],
    ) -> Result<Vec<WaitSetGuard<'w, 'l>>, WaitSetError> {
        listeners.iter().map(|l| self.attach(l)).collect()
    }

    /// [`wait`](Self::wait)s, then consumes the notifications of those of `listeners` that
    /// had an event (the WaitSet only says that something arrived), so the next wait sleeps
    /// until the next publish. Draining a listener that had nothing costs a system call (2-3
    /// us on a 2-core VM): `floe-drive` wakes on one of three topics at a time. A notification
    /// that arrives on another listener between the wait and the drain ends the next wait at
    /// once; the caller polls its subscribers either way, so nothing is missed. Listeners
    /// passed but not attached to this WaitSet are drained every time. Allocates nothing.
    pub fn wait_and_consume(
        &self,
        listeners: &[Listener],
        timeout: Duration,
    ) -> Result<(), WaitError> {
        let attached = self.attached.borrow();
        // bit k: attachment k had an event (attachments past the 64th count as always)
        let mut fired = 0u64;
        self.wait_with(timeout, |woken| {
            for (k, (id, _)) in attached.iter().enumerate() {
                if woken.id == id {
                    fired |= 1u64.checked_shl(k as u32).unwrap_or(0);
                }
            }
        })?;
        for l in listeners {
            let addr = address(l);
            // not attached here: no event tells, so drain it
            let (mut attached_here, mut had_event) = (false, false);
            for (k, _) in attached.iter().enumerate().filter(|(_, (_, a))| *a == addr) {
                attached_here = true;
                had_event |= k >= 64 || fired & (1u64 << k) != 0;
            }
            if !attached_here || had_event {
                l.try_wait()?;
            }
        }
        Ok(())
    }

    /// Waits at most `timeout` for a publish on any attached listener's topic; returns the
    /// number of attachments that had an event (0: timed out, or a signal arrived).
    pub fn wait(&self, timeout: Duration) -> Result<usize, WaitError> {
        self.wait_with(timeout, |_| ())
    }

    /// As [`wait`](Self::wait), handing each attachment that had an event to `on_event`
    /// (tell which with [`Woken::is`]).
    pub fn wait_with(
        &self,
        timeout: Duration,
        mut on_event: impl FnMut(Woken<'_>),
    ) -> Result<usize, WaitError> {
        let mut woken = 0;
        let result = iox(|| {
            self.waitset.wait_and_process_once_with_timeout(
                |id| {
                    woken += 1;
                    on_event(Woken { id: &id });
                    CallbackProgression::Continue
                },
                timeout,
            )
        });
        match result {
            Ok(
                WaitSetRunResult::AllEventsHandled
                | WaitSetRunResult::StopRequest
                | WaitSetRunResult::Interrupt
                | WaitSetRunResult::TerminationRequest,
            ) => Ok(woken),
            Err(cause) => Err(WaitError::WaitSet {
                topics: self.topic_list(),
                cause,
            }),
        }
    }

    fn topic_list(&self) -> String {
        let topics = self.topics.borrow();
        if topics.is_empty() {
            return "no topics".to_owned();
        }
        topics
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

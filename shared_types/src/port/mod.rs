//! The one place where floe processes open iceoryx2 ports.
//!
//! A [`FloeNode`] is an iceoryx2 node built from an in-code configuration ([`floe_config`]: no
//! config file is looked up, whatever the working directory), with quiet iceoryx2 logging
//! ([`LOG_LEVEL_ENV`] overrides it) and a sweep of dead nodes when it starts, so the resources
//! of a `SIGKILL`ed predecessor do not block a restarted process. Each [`Topic`](crate::Topic)
//! maps to the publish-subscribe service `floe/<ns>/<topic>`, sized by the
//! [`qos()`](crate::qos()) table, plus an event service of the same name: [`Publisher`]
//! notifies it after every send, and a [`Listener`] sleeps on it until samples are there.
//!
//! One file per concept: [`config`] (configuration, logging, dead-node cleanup), [`node`]
//! (the node and opening ports), [`publisher`], [`subscriber`], [`listener`] (and the
//! process loops' [`Waiter`]), [`waitset`] (waiting on several listeners), [`discovery`]
//! (listing services) and [`tap`] (the inspector's subscribers). Each operation has an error
//! type of its own ([`NodeCreateError`], [`OpenError`], [`SendError`], [`ReceiveError`],
//! [`WaitError`], [`WaitSetError`], [`DiscoveryError`], [`TapOpenError`]); all implement
//! `std::error::Error`, so binaries use `anyhow` and `?` directly.
//!
//! Every iceoryx2 call made here runs inside
//! [`alloc_count::inside_iceoryx2`](crate::alloc_count::inside_iceoryx2), so that the counting
//! allocator can tell iceoryx2's allocations from floe's own.
//!
//! ```
//! use core::time::Duration;
//! use shared_types::{FloeNode, LaserScan, Namespace, NO_RETURN};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-port-{}", std::process::id()))?;
//! let node = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let scans = node.subscriber::<LaserScan>()?;
//! let woken = node.listener::<LaserScan>()?;
//! let publisher = node.publisher::<LaserScan>()?;
//!
//! // written in place in shared memory: the closure gets a zeroed sample inside the loan
//! publisher.publish_with(|scan| {
//!     scan.header = shared_types::Header::now();
//!     scan.ranges.fill(NO_RETURN);
//! })?;
//!
//! assert!(woken.timed_wait(Duration::from_secs(5))? > 0);
//! let scan = scans.latest()?.expect("one scan was sent");
//! assert_eq!(scan.header.seq, 1);
//! assert_eq!(scan.ranges[0], NO_RETURN);
//! # Ok(())
//! # }
//! ```

pub mod claim;
pub mod config;
pub mod discovery;
pub mod listener;
pub mod node;
pub mod publisher;
pub mod subscriber;
pub mod tap;
pub mod waitset;

pub use claim::{Claim, ClaimError};
pub use config::{
    CLEANUP_WAIT, CleanupError, ConfigError, DeadNodeCleanup, LOG_LEVEL_ENV, cleanup_dead_nodes,
    floe_config,
};
pub use discovery::{DiscoveryError, PortCounts, ServiceInfo};
pub use listener::{Listener, MIN_TIMED_WAIT, WaitError, WaitMode, Waiter};
pub use node::{FloeNode, FloeNodeBuilder, NodeCreateError, OpenError};
pub use publisher::{LoanedSample, Publisher, ReadySample, SendError};
pub use subscriber::{ReceiveError, Sample, Subscriber};
pub use tap::{RawSample, RawTap, TapOpenError};
pub use waitset::{WaitSet, WaitSetError, WaitSetGuard, Woken};

/// The iceoryx2 service flavour floe uses: inter-process, ports confined to their thread.
pub type Ipc = iceoryx2::service::ipc::Service;

use crate::alloc_count::inside_iceoryx2 as iox;

//! The floe sample contract: the fixed-layout sample types every floe process exchanges over
//! iceoryx2 zero-copy shared memory, the topics they travel on, the QoS of each topic, and the
//! one module ([`port`]) through which processes open their ports.
//!
//! - Samples ([`LaserScan`], [`WheelTicks`], [`Pose2D`], [`EpisodeStatus`], [`Goal`],
//!   [`OccupancyGrid`], [`TrajectoryOccupancy`], [`Action`], [`WheelCommand`], [`EStop`]) are
//!   `#[repr(C)]`, hold only numbers and fixed arrays, start with a [`Header`] and carry a
//!   versioned iceoryx2 type name (`floe::LaserScan::v1`): a peer built with another layout
//!   version is refused with [`OpenError::IncompatibleType`]. Their `Default` is all zero.
//! - [`Topic`]s live in a [`Namespace`] as the iceoryx2 service `floe/<ns>/<topic>`.
//! - [`qos()`] is the single table of buffer sizes and port limits.
//! - With the feature `wire`, every sample has a JSON form (derived `serde` and JSON
//!   Schemas, see the `wire` module), for the tools; the on-robot processes do without.
//! - [`FloeNode`] opens [`Publisher`]s, [`Subscriber`]s and [`Listener`]s.
//!
//! ```
//! use core::time::Duration;
//! use shared_types::{FloeNode, Header, Namespace, Topic, Pose2D, WheelCommand, monotonic_ns};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-lib-{}", std::process::id()))?;
//! // usually: Namespace::from_arg_or_env(args.ns.as_deref())?
//! let node = FloeNode::builder("floe-drive").namespace(ns).create()?;
//!
//! let commands = node.publisher::<WheelCommand>()?;
//! let odom = node.publisher_on::<Pose2D>(Topic::Odom)?; // Pose2D serves several topics
//! let sim_side = node.subscriber::<WheelCommand>()?;
//! let woken = node.listener::<WheelCommand>()?;
//!
//! commands.publish(&WheelCommand {
//!     header: Header::at(monotonic_ns()),
//!     left_rad_s: 3.0,
//!     right_rad_s: 3.0,
//!     ..WheelCommand::default()
//! })?;
//! odom.publish_with(|pose| pose.x = 1.0)?;
//!
//! woken.timed_wait(Duration::from_secs(5))?;
//! let cmd = sim_side.receive()?.expect("sent above");
//! assert_eq!((cmd.header.seq, cmd.left_rad_s), (1, 3.0));
//! # Ok(())
//! # }
//! ```

/// The iceoryx2 crate floe is built on, so that every crate uses the same version.
pub use iceoryx2;

pub mod alloc_count;
pub mod drive;
pub mod episode;
pub mod grid;
pub mod header;
pub mod pairing;
pub mod people;
pub mod pod;
pub mod policy;
pub mod port;
pub mod pose;
pub mod qos;
pub mod scan;
pub mod topics;
#[cfg(feature = "wire")]
pub mod wire;

pub use drive::{EStop, TICKS_PER_REV, WheelCommand, WheelTicks};
pub use episode::{EpisodeState, EpisodeStatus, UnknownEpisodeState};
pub use grid::{GRID_CELLS, GRID_H, GRID_W, LOG_ODDS_UNKNOWN, OccupancyGrid};
pub use header::{Header, monotonic_ns};
pub use people::{MAX_PEOPLE, People, Person};
pub use pod::Pod;
pub use policy::{ACTIONS, Action, TrajectoryOccupancy};
pub use port::{
    CLEANUP_WAIT, Claim, ClaimError, CleanupError, ConfigError, DeadNodeCleanup, DiscoveryError,
    FloeNode, FloeNodeBuilder, Ipc, LOG_LEVEL_ENV, Listener, LoanedSample, MIN_TIMED_WAIT,
    NodeCreateError, OpenError, PortCounts, Publisher, RawSample, RawTap, ReadySample,
    ReceiveError, Sample, SendError, ServiceInfo, Subscriber, TapOpenError, WaitError, WaitMode,
    WaitSet, WaitSetError, WaitSetGuard, Waiter, Woken, cleanup_dead_nodes, floe_config,
};
pub use pose::{Goal, Pose2D};
pub use qos::{Qos, TAPS, qos};
pub use scan::{LaserScan, NO_RETURN, SCAN_BEAMS};
pub use topics::{
    NAMESPACE_MAX_LEN, Namespace, NamespaceError, ServicePath, Topic, TopicSample, TopicVisitor,
    UnknownTopic,
};
#[cfg(feature = "wire")]
pub use topics::{WireSample, WireVisitor};

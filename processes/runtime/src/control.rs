//! Sending one command into a running stack from the command line (`floe goal`,
//! `floe estop`): a control-input sample published once, with the publisher kept up for a
//! while so that subscribers that connect late still get it.
//!
//! iceoryx2 hands a sample (and a topic's history) to a subscriber only once the
//! publisher has seen it connect, so a tool that published and exited at once could be
//! missed by a process that is just starting. [`send_control`] publishes, then keeps
//! refreshing the publisher's connections for `hold`, and answers how many of the stack's
//! subscribers it reached.
//!
//! ```
//! use std::time::Duration;
//! use floe_runtime::control::send_control;
//! use shared_types::{EStop, Header, Namespace};
//!
//! let ns = Namespace::new(&format!("doc-control-{}", std::process::id())).unwrap();
//! let sent = send_control("floe-doc", ns, &EStop::engage(Header::now()), Duration::ZERO).unwrap();
//! assert_eq!(sent.subscribers, 0); // no stack runs in this namespace
//! ```

use std::time::{Duration, Instant};

use shared_types::{FloeNode, Namespace, NodeCreateError, OpenError, SendError, TopicSample};

/// How a [`send_control`] went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControlSent {
    /// Subscribers of the topic when the hold ended (the stack's own and inspectors').
    pub subscribers: usize,
}

/// Why a control sample could not be sent.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The node could not be created.
    #[error(transparent)]
    Node(#[from] NodeCreateError),
    /// The publisher could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The sample could not be sent.
    #[error(transparent)]
    Send(#[from] SendError),
    /// The sample type is not on a topic of the topic table.
    #[error("{0} is not the sample type of a topic")]
    NoTopic(&'static str),
}

/// Publishes `sample` on its topic in `ns` from a node named `tool`, then keeps the
/// publisher connecting for `hold`.
pub fn send_control<T: TopicSample>(
    tool: &str,
    ns: Namespace,
    sample: &T,
    hold: Duration,
) -> Result<ControlSent, ControlError> {
    let Some(topic) = T::TOPIC else {
        return Err(ControlError::NoTopic(T::TYPE_NAME));
    };
    let node = FloeNode::builder(tool).namespace(ns).create()?;
    let publisher = node.publisher::<T>()?;
    publisher.publish(sample)?;
    let until = Instant::now() + hold;
    while Instant::now() < until {
        publisher.update_connections()?;
        // A command-line tool's linger, not a stack's tick: nothing waits on it.
        std::thread::sleep(Duration::from_millis(20));
    }
    let subscribers = node.port_counts(topic).map_or(0, |c| c.subscribers);
    Ok(ControlSent { subscribers })
}

/// Largest goal coordinate accepted, metres: far beyond any map floe builds, small enough
/// that no arithmetic on it overflows into infinity.
pub const MAX_GOAL_COORDINATE_M: f64 = 1.0e6;

/// A finite goal coordinate within +-[`MAX_GOAL_COORDINATE_M`] (a clap value parser).
pub fn goal_coordinate(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !v.is_finite() {
        return Err(format!(
            "{s:?} is not finite: a goal needs finite coordinates"
        ));
    }
    if v.abs() > MAX_GOAL_COORDINATE_M {
        return Err(format!("{v} m is beyond +-{MAX_GOAL_COORDINATE_M} m"));
    }
    Ok(v)
}

/// The arguments of `floe goal` (here and through Zenoh).
#[derive(clap::Args, Debug, Clone)]
#[command(allow_negative_numbers = true)]
pub struct GoalArgs {
    /// Goal x, metres.
    #[arg(required_unless_present = "clear", value_parser = goal_coordinate)]
    pub x: Option<f64>,
    /// Goal y, metres.
    #[arg(required_unless_present = "clear", value_parser = goal_coordinate)]
    pub y: Option<f64>,
    /// No goal: the robot stops where it is and waits for the next one.
    #[arg(long, conflicts_with_all = ["x", "y"])]
    pub clear: bool,
    /// Keep the publisher up this long so late subscribers get it too, seconds.
    #[arg(long, default_value = "1", value_parser = crate::seconds)]
    pub hold: Duration,
}

impl GoalArgs {
    /// The goal sample, stamped `header`.
    pub fn sample(&self, header: shared_types::Header) -> shared_types::Goal {
        match (self.clear, self.x, self.y) {
            (false, Some(x), Some(y)) => shared_types::Goal::at(header, x, y),
            _ => shared_types::Goal::cleared(header),
        }
    }
}

/// What `floe estop` does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EStopCommand {
    /// Stop the wheels now and hold them until released.
    On,
    /// Release the e-stop.
    Off,
}

/// The arguments of `floe estop` (here and through Zenoh).
#[derive(clap::Args, Debug, Clone)]
pub struct EStopArgs {
    /// on or off.
    pub command: EStopCommand,
    /// Keep the publisher up this long so late subscribers get it too, seconds (0 to 3600).
    #[arg(long, default_value = "1", value_parser = hold_seconds)]
    pub hold: Duration,
}

fn hold_seconds(s: &str) -> Result<Duration, String> {
    crate::number_in(s, 0.0, 3600.0, "s").map(Duration::from_secs_f64)
}

impl EStopArgs {
    /// The e-stop sample, stamped `header`.
    pub fn sample(&self, header: shared_types::Header) -> shared_types::EStop {
        match self.command {
            EStopCommand::On => shared_types::EStop::engage(header),
            EStopCommand::Off => shared_types::EStop::release(header),
        }
    }
}

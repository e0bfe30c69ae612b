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

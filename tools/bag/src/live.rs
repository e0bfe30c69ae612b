//! Which topics a running stack takes as inputs, and who publishes them now: `floe replay`
//! into a namespace where a stack runs would otherwise steer the live robot with recorded
//! commands and odometry.
//!
//! ```no_run
//! use floe_bag::live::{is_stack_input, live_publishers};
//! use shared_types::{FloeNode, Namespace, Topic};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let node = FloeNode::builder("doc-live").namespace(Namespace::new("demo")?).create()?;
//! for live in live_publishers(&node, &[Topic::WheelCommand, Topic::Grid])? {
//!     println!("{} is published by {}", live.topic, live.processes());
//! }
//! assert!(is_stack_input(Topic::WheelCommand) && !is_stack_input(Topic::Grid));
//! # Ok(())
//! # }
//! ```

use shared_types::port::discovery::ServiceNode;
use shared_types::{DiscoveryError, FloeNode, ServicePath, Topic};

/// Whether some floe process subscribes to `topic`, so that a sample published on it
/// reaches a running stack's control loop (`false`: only viewers read it, e.g. the grid).
pub fn is_stack_input(topic: Topic) -> bool {
    match topic {
        Topic::WheelCommand
        | Topic::Action
        | Topic::EStop
        | Topic::WheelTicks
        | Topic::Odom
        | Topic::Scan
        | Topic::GroundTruth
        | Topic::PoseEstimate
        | Topic::TrajectoryOccupancy
        | Topic::Goal
        | Topic::Episode => true,
        Topic::Grid | Topic::People => false,
    }
}

/// A topic that has publishers now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveTopic {
    /// The topic.
    pub topic: Topic,
    /// Its publishers now.
    pub publishers: usize,
    /// The live processes that have the topic open (publishers and subscribers).
    pub nodes: Vec<ServiceNode>,
}

impl LiveTopic {
    /// The processes as one readable list: `floe-drive (pid 12), ...`.
    pub fn processes(&self) -> String {
        ServiceNode::describe(&self.nodes).unwrap_or_else(|| "an unknown process".into())
    }
}

/// The `topics` that have live publishers in `node`'s namespace, in the order given.
pub fn live_publishers(
    node: &FloeNode,
    topics: &[Topic],
) -> Result<Vec<LiveTopic>, DiscoveryError> {
    let mut live = Vec::new();
    for &topic in topics {
        let publishers = node.port_counts(topic).map_or(0, |c| c.publishers);
        if publishers == 0 {
            continue;
        }
        let nodes = node.service_nodes(ServicePath {
            ns: *node.namespace(),
            topic,
        })?;
        live.push(LiveTopic {
            topic,
            publishers,
            nodes,
        });
    }
    Ok(live)
}

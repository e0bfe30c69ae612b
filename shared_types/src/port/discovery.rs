//! Discovery: which floe services exist in a domain ([`FloeNode::list_services`],
//! [`ServiceInfo`]), how many ports they have ([`FloeNode::port_counts`], [`PortCounts`]) and
//! which nodes have one open ([`FloeNode::service_nodes`], [`ServiceNode`]).
//!
//! For the inspector (`floe topic list`), the supervisor's readiness checks and tests that
//! check nothing is left behind. None of it is meant for a per-tick loop: listing reads every
//! service's static configuration, and port counts open the service briefly.
//!
//! ```
//! use shared_types::{FloeNode, Namespace, Topic, WheelCommand};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-discovery-{}", std::process::id()))?;
//! let node = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! assert!(node.port_counts(Topic::WheelCommand).is_none());
//! let _commands = node.publisher::<WheelCommand>()?;
//! let counts = node.port_counts(Topic::WheelCommand).expect("the service exists now");
//! assert_eq!((counts.publishers, counts.subscribers), (1, 0));
//! let services = node.list_services(Some(node.namespace()))?;
//! assert_eq!(services.len(), 1);
//! assert_eq!(services[0].topic, "wheel_cmd");
//! # Ok(())
//! # }
//! ```

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;
use iceoryx2::service::{ServiceDetailsError, ServiceListError};

use super::{FloeNode, Ipc, iox};
use crate::topics::{Namespace, ServicePath, Topic, TopicSample, TopicVisitor};

/// Services or nodes could not be listed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DiscoveryError {
    /// The iceoryx2 services could not be listed.
    #[error("cannot list the iceoryx2 services: {0}")]
    ListServices(ServiceListError),
    /// The details (the nodes) of one iceoryx2 service could not be read.
    #[error("cannot read the details of service {service}: {source}")]
    ServiceDetails {
        /// The service, `floe/<ns>/<topic>`.
        service: ServicePath,
        /// What iceoryx2 reported.
        source: ServiceDetailsError,
    },
}

/// One node (process) that has a service open, found by [`FloeNode::service_nodes()`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ServiceNode {
    /// A live node with readable details.
    Alive {
        /// The node's name.
        name: String,
        /// The process id of its process.
        pid: i32,
    },
    /// A live node whose details (name, process) could not be read.
    Unreadable,
    /// A node whose process died without cleaning up.
    Dead,
}

impl ServiceNode {
    /// The live ones of `nodes` as one readable list, `floe-drive (pid 12), floe-slam (pid
    /// 13)`; `None` if there is none.
    pub fn describe(nodes: &[ServiceNode]) -> Option<String> {
        let names: Vec<String> = nodes
            .iter()
            .filter_map(|n| match n {
                ServiceNode::Alive { name, pid } => Some(format!("{name} (pid {pid})")),
                ServiceNode::Unreadable => Some("a process with unreadable details".into()),
                ServiceNode::Dead => None,
            })
            .collect();
        (!names.is_empty()).then(|| names.join(", "))
    }
}

/// Live port counts of a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PortCounts {
    /// Publishers connected now.
    pub publishers: usize,
    /// Subscribers connected now.
    pub subscribers: usize,
}

/// One floe service found by [`FloeNode::list_services()`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceInfo {
    /// The namespace (the middle of `floe/<ns>/<topic>`).
    pub namespace: String,
    /// The topic name (may be unknown to this build).
    pub topic: String,
    /// The payload type name stored in the service.
    pub type_name: String,
    /// The payload size stored in the service, bytes.
    pub payload_size: usize,
    /// Nodes (processes) that have the service open.
    pub nodes: usize,
    /// Publisher and subscriber counts; `None` if the service carries a type this build does
    /// not know or could not be opened.
    pub ports: Option<PortCounts>,
}

impl FloeNode {
    /// The floe publish-subscribe services of namespace `ns` (all namespaces if `None`) in this
    /// node's domain, sorted by namespace and topic. For the publisher and subscriber counts the
    /// node briefly opens each service.
    pub fn list_services(
        &self,
        ns: Option<&Namespace>,
    ) -> Result<Vec<ServiceInfo>, DiscoveryError> {
        let mut found = Vec::new();
        iox(|| {
            Ipc::list(self.config(), |details| {
                let name = details.static_details.name().as_str();
                let Some((namespace, topic)) = split_floe_name(name) else {
                    return CallbackProgression::Continue;
                };
                if ns.is_some_and(|ns| ns.as_str() != namespace) {
                    return CallbackProgression::Continue;
                }
                let StaticPattern::PublishSubscribe(pubsub) =
                    details.static_details.messaging_pattern()
                else {
                    return CallbackProgression::Continue;
                };
                let payload = pubsub.message_type_details().payload;
                found.push(ServiceInfo {
                    namespace: namespace.to_owned(),
                    topic: topic.to_owned(),
                    type_name: payload.type_name().to_string(),
                    payload_size: payload.size(),
                    nodes: details
                        .dynamic_details
                        .as_ref()
                        .map_or(0, |d| d.nodes.len()),
                    ports: None,
                });
                CallbackProgression::Continue
            })
        })
        .map_err(DiscoveryError::ListServices)?;

        for info in &mut found {
            let (Ok(ns), Ok(topic)) =
                (Namespace::new(&info.namespace), info.topic.parse::<Topic>())
            else {
                continue;
            };
            if topic.type_name() == info.type_name {
                info.ports = topic.visit(CountPorts {
                    node: self,
                    path: ServicePath { ns, topic },
                });
            }
        }
        found.sort_by(|a, b| (&a.namespace, &a.topic).cmp(&(&b.namespace, &b.topic)));
        Ok(found)
    }

    /// Live publisher and subscriber counts of `topic` in this node's namespace; `None` while
    /// the service does not exist (or carries a type this build does not know). It opens the
    /// service briefly: for start-up readiness checks, not for a per-tick loop.
    pub fn port_counts(&self, topic: Topic) -> Option<PortCounts> {
        topic.visit(CountPorts {
            node: self,
            path: self.path(topic),
        })
    }
}

impl FloeNode {
    /// The nodes that have the publish-subscribe service `path` open, this node excluded, in
    /// the order iceoryx2 lists them; empty while the service does not exist.
    pub fn service_nodes(&self, path: ServicePath) -> Result<Vec<ServiceNode>, DiscoveryError> {
        let name = FloeNode::service_name(path);
        self.nodes_of(&name, MessagingPattern::PublishSubscribe)
            .map_err(|source| DiscoveryError::ServiceDetails {
                service: path,
                source,
            })
    }

    /// The nodes that have the service `name` of `pattern` open, this node excluded; empty
    /// while no such service exists.
    pub(super) fn nodes_of(
        &self,
        name: &ServiceName,
        pattern: MessagingPattern,
    ) -> Result<Vec<ServiceNode>, ServiceDetailsError> {
        let Some(details) = iox(|| Ipc::details(name, self.config(), pattern))? else {
            return Ok(Vec::new());
        };
        let own = *self.node.id();
        Ok(details
            .dynamic_details
            .map(|d| d.nodes)
            .unwrap_or_default()
            .iter()
            .filter_map(|n| match n {
                NodeState::Alive(v) if *v.id() != own => {
                    Some(v.details().as_ref().map_or(ServiceNode::Unreadable, |d| {
                        ServiceNode::Alive {
                            name: d.name().as_str().to_owned(),
                            pid: d.process_id().value(),
                        }
                    }))
                }
                NodeState::Dead(_) => Some(ServiceNode::Dead),
                _ => None,
            })
            .collect())
    }
}

fn split_floe_name(name: &str) -> Option<(&str, &str)> {
    let rest = name.strip_prefix("floe/")?;
    let (ns, topic) = rest.split_once('/')?;
    (!topic.contains('/')).then_some((ns, topic))
}

struct CountPorts<'a> {
    node: &'a FloeNode,
    path: ServicePath,
}

impl TopicVisitor for CountPorts<'_> {
    type Output = Option<PortCounts>;

    fn visit<T: TopicSample>(self, _: Topic) -> Option<PortCounts> {
        let name = FloeNode::service_name(self.path);
        iox(|| {
            let service = self
                .node
                .node
                .service_builder(&name)
                .publish_subscribe::<T>()
                .open()
                .ok()?;
            let dynamic = service.dynamic_config();
            Some(PortCounts {
                publishers: dynamic.number_of_publishers(),
                subscribers: dynamic.number_of_subscribers(),
            })
        })
    }
}

//! The one place where floe processes open iceoryx2 ports.
//!
//! A [`FloeNode`] is an iceoryx2 node built from an in-code [`Config`] (no config file is
//! looked up, whatever the working directory), with quiet iceoryx2 logging
//! ([`LOG_LEVEL_ENV`] overrides it) and a sweep of dead nodes when it starts, so the resources
//! of a `SIGKILL`ed predecessor do not block a restarted process. Each [`Topic`] maps to the
//! publish-subscribe service `floe/<ns>/<topic>`, sized by the [`qos()`] table, plus an event
//! service of the same name: [`Publisher`] notifies it after every send, and a [`Listener`]
//! sleeps on it until samples are there.
//!
//! ```
//! use core::time::Duration;
//! use shared_types::{FloeNode, LaserScan, Namespace, NO_RETURN};
//!
//! # fn main() -> Result<(), shared_types::IpcError> {
//! # let ns = Namespace::new(&format!("doc-ipc-{}", std::process::id()))?;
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

use core::cell::Cell;
use core::fmt;
use core::mem::MaybeUninit;
use core::ops::{Deref, DerefMut};
use core::time::Duration;
use std::sync::Once;

use iceoryx2::node::{NodeCleanupFailure, NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::{ConnectionFailure, UpdateConnections};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::ServiceListError;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;
use iceoryx2::waitset::WaitSetCreateError;

use crate::qos::qos;
use crate::topics::{Namespace, NamespaceError, ServicePath, Topic, TopicSample, TopicVisitor};

/// The iceoryx2 service flavour floe uses: inter-process, ports confined to their thread.
pub type Ipc = iceoryx2::service::ipc::Service;

/// Environment variable with iceoryx2's log level (`trace`, `debug`, `info`, `warn`, `error`,
/// `fatal`); unset means `warn`.
pub const LOG_LEVEL_ENV: &str = "FLOE_IOX2_LOG";

/// Everything that can go wrong in [`ipc`](self), each naming what failed and where.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IpcError {
    /// The namespace is invalid.
    #[error(transparent)]
    Namespace(#[from] NamespaceError),
    /// The node name is not a valid iceoryx2 node name.
    #[error("invalid node name {name:?}: at most 128 bytes of valid UTF-8 are allowed")]
    InvalidNodeName {
        /// The rejected name.
        name: String,
    },
    /// The domain prefix cannot be part of a file name.
    #[error("invalid iceoryx2 domain prefix {prefix:?}: it must be a valid file name")]
    InvalidDomain {
        /// The rejected prefix.
        prefix: String,
    },
    /// iceoryx2 refused to create the node.
    #[error("cannot create the iceoryx2 node {name:?}: {cause}")]
    CreateNode {
        /// The node name.
        name: String,
        /// What iceoryx2 reported.
        cause: NodeCreationFailure,
    },
    /// The service exists with another payload type: a peer built from another version.
    #[error(
        "topic {path} carries another sample type or version than {expected} ({found}; a stale peer?)"
    )]
    IncompatibleType {
        /// The topic.
        path: ServicePath,
        /// The type this process wanted.
        expected: &'static str,
        /// What the existing service carries, as far as it could be read.
        found: String,
    },
    /// A sample type was opened on a topic that carries another type.
    #[error("topic {path} carries {carries}, not {requested}")]
    WrongTopic {
        /// The topic.
        path: ServicePath,
        /// The type the topic carries.
        carries: &'static str,
        /// The type that was requested.
        requested: &'static str,
    },
    /// The service exists with settings that do not cover this build's [`qos()`] table.
    #[error(
        "topic {path} exists with other QoS settings than this build's table ({cause}); a peer built from another floe version?"
    )]
    IncompatibleQos {
        /// The topic.
        path: ServicePath,
        /// The unmet requirement.
        cause: PublishSubscribeOpenError,
    },
    /// The service was created by another iceoryx2 version.
    #[error(
        "topic {path} was created with another iceoryx2 version; all floe processes must use the same one"
    )]
    VersionMismatch {
        /// The topic.
        path: ServicePath,
    },
    /// Opening or creating the publish-subscribe service failed otherwise.
    #[error("cannot open or create the publish-subscribe service of topic {path}: {cause}")]
    OpenPubSub {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: PublishSubscribeOpenOrCreateError,
    },
    /// Opening or creating the event service failed.
    #[error("cannot open or create the event service of topic {path}: {cause}")]
    OpenEvent {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: EventOpenOrCreateError,
    },
    /// A publisher could not be created (e.g. too many publishers).
    #[error("cannot create a publisher on topic {path}: {cause}")]
    CreatePublisher {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: PublisherCreateError,
    },
    /// A subscriber could not be created (e.g. too many subscribers).
    #[error("cannot create a subscriber on topic {path}: {cause}")]
    CreateSubscriber {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: SubscriberCreateError,
    },
    /// The notifier paired with a publisher could not be created.
    #[error("cannot create a notifier on topic {path}: {cause}")]
    CreateNotifier {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: NotifierCreateError,
    },
    /// A listener could not be created (e.g. too many listeners).
    #[error("cannot create a listener on topic {path}: {cause}")]
    CreateListener {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: ListenerCreateError,
    },
    /// No sample could be loaned (all of the publisher's samples are in use).
    #[error("cannot loan a sample on topic {path}: {cause}")]
    Loan {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: LoanError,
    },
    /// Sending failed.
    #[error("cannot send on topic {path}: {cause}")]
    Send {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: SendError,
    },
    /// Receiving failed (e.g. more samples held than `max_borrowed`).
    #[error("cannot receive on topic {path}: {cause}")]
    Receive {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: ReceiveError,
    },
    /// The publisher could not refresh its connections.
    #[error("cannot update the connections of topic {path}: {cause}")]
    UpdateConnections {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: ConnectionFailure,
    },
    /// Waking the listeners failed after a successful send.
    #[error("cannot notify the listeners of topic {path}: {cause}")]
    Notify {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: NotifierNotifyError,
    },
    /// A wait was interrupted by a signal (e.g. Ctrl-C).
    #[error("waiting on topic {path} was interrupted by a signal")]
    Interrupted {
        /// The topic.
        path: ServicePath,
    },
    /// Waiting failed.
    #[error("cannot wait on topic {path}: {cause}")]
    Wait {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: ListenerWaitError,
    },
    /// The iceoryx2 nodes could not be listed.
    #[error("cannot list the iceoryx2 nodes: {0}")]
    ListNodes(NodeListFailure),
    /// The iceoryx2 services could not be listed.
    #[error("cannot list the iceoryx2 services: {0}")]
    ListServices(ServiceListError),
    /// A WaitSet could not be created.
    #[error("cannot create an iceoryx2 WaitSet: {0}")]
    CreateWaitSet(WaitSetCreateError),
}

/// Sets iceoryx2's log level once per process: [`LOG_LEVEL_ENV`] or `warn`.
fn init_logging() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let level = match std::env::var(LOG_LEVEL_ENV) {
            Err(_) => LogLevel::Warn,
            Ok(v) => match v.to_ascii_lowercase().as_str() {
                "trace" => LogLevel::Trace,
                "debug" => LogLevel::Debug,
                "info" => LogLevel::Info,
                "warn" => LogLevel::Warn,
                "error" => LogLevel::Error,
                "fatal" => LogLevel::Fatal,
                _ => {
                    eprintln!(
                        "floe: ignoring {LOG_LEVEL_ENV}={v:?} (expected trace, debug, info, warn, error or fatal)"
                    );
                    LogLevel::Warn
                }
            },
        };
        // iceoryx2 falls back to its global configuration in one place floe cannot pass
        // its own to (removing a dead node whose details are unreadable), and looking that
        // up warns on stderr when no config file is found. Settle it now, quietly: the
        // fallback (iceoryx2's defaults) is only ever used for that cleanup.
        set_log_level(LogLevel::Error);
        let _ = Config::global_config();
        set_log_level(level);
    });
}

/// The iceoryx2 configuration of every floe node, built in code.
///
/// `domain` replaces iceoryx2's file prefix (`iox2_`): processes only see each other within one
/// domain, which isolates e.g. tests that must count or kill everything they created. `None`
/// is the default domain shared with iceoryx2's own tools (`iox2 service list`).
pub fn floe_config(domain: Option<&str>) -> Result<Config, IpcError> {
    let mut cfg = Config::default();
    if let Some(prefix) = domain {
        cfg.global.prefix =
            FileName::new(prefix.as_bytes()).map_err(|_| IpcError::InvalidDomain {
                prefix: prefix.to_owned(),
            })?;
    }
    // FloeNodeBuilder sweeps explicitly, to report what it removed.
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    cfg.global.node.cleanup_dead_nodes_on_destruction = true;
    cfg.global.service.cleanup_dead_nodes_on_open = true;
    Ok(cfg)
}

/// What a sweep for dead nodes did.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct DeadNodeCleanup {
    /// Dead nodes whose resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be removed (no permission, or another process is at it).
    pub failed: u64,
}

/// Removes the resources of every dead node (a process that died without cleaning up, e.g. by
/// `SIGKILL`) in `domain` (see [`floe_config()`]), without creating a node.
pub fn cleanup_dead_nodes(domain: Option<&str>) -> Result<DeadNodeCleanup, IpcError> {
    init_logging();
    let cfg = floe_config(domain)?;
    let mut report = DeadNodeCleanup::default();
    Node::<Ipc>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => report.cleaned += 1,
                Err(NodeCleanupFailure::ResourcesAlreadyCleanedUp) => (),
                Err(_) => report.failed += 1,
            }
        }
        CallbackProgression::Continue
    })
    .map_err(IpcError::ListNodes)?;
    Ok(report)
}

/// Builds a [`FloeNode`].
#[derive(Debug, Clone)]
pub struct FloeNodeBuilder {
    name: String,
    namespace: Option<Namespace>,
    domain: Option<String>,
    signal_handling: SignalHandlingMode,
}

impl FloeNodeBuilder {
    /// The namespace of the ports this node opens. Unset:
    /// [`Namespace::from_arg_or_env(None)`](Namespace::from_arg_or_env)
    /// (`$FLOE_NS`, else `default`).
    pub fn namespace(mut self, ns: Namespace) -> Self {
        self.namespace = Some(ns);
        self
    }

    /// An isolated iceoryx2 domain (file prefix), see [`floe_config()`].
    pub fn domain(mut self, prefix: &str) -> Self {
        self.domain = Some(prefix.to_owned());
        self
    }

    /// How the node's [`FloeNode::waitset()`]s (and `Node::wait`) treat `SIGINT`/`SIGTERM`:
    /// by default iceoryx2 registers handlers and reports the signal as a wait result;
    /// `Disabled` leaves signals to the process (e.g. to the `ctrlc` crate).
    pub fn signal_handling(mut self, mode: SignalHandlingMode) -> Self {
        self.signal_handling = mode;
        self
    }

    /// Creates the node and removes the resources of dead nodes in its domain.
    pub fn create(self) -> Result<FloeNode, IpcError> {
        init_logging();
        let namespace = match self.namespace {
            Some(ns) => ns,
            None => Namespace::from_arg_or_env(None)?,
        };
        let config = floe_config(self.domain.as_deref())?;
        let node_name = NodeName::new(&self.name).map_err(|_| IpcError::InvalidNodeName {
            name: self.name.clone(),
        })?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(self.signal_handling)
            .create::<Ipc>()
            .map_err(|cause| IpcError::CreateNode {
                name: self.name.clone(),
                cause,
            })?;
        let swept = node.try_cleanup_dead_nodes();
        Ok(FloeNode {
            node,
            namespace,
            signal_handling: self.signal_handling,
            startup_cleanup: DeadNodeCleanup {
                cleaned: swept.cleanups,
                failed: swept.failed_cleanups,
            },
        })
    }
}

/// One floe process's connection to iceoryx2: opens the ports of its namespace.
///
/// Ports do not borrow the node; the underlying resources live until the node and all of its
/// ports are dropped, and are then removed from shared memory. `ipc` ports must stay on the
/// thread that created them (a spawned thread that creates ports needs more than 224 KiB of
/// stack).
#[derive(Debug)]
pub struct FloeNode {
    node: Node<Ipc>,
    namespace: Namespace,
    signal_handling: SignalHandlingMode,
    startup_cleanup: DeadNodeCleanup,
}

impl FloeNode {
    /// Starts building a node called `name` (e.g. `floe-slam`; names need not be unique).
    pub fn builder(name: &str) -> FloeNodeBuilder {
        FloeNodeBuilder {
            name: name.to_owned(),
            namespace: None,
            domain: None,
            signal_handling: SignalHandlingMode::default(),
        }
    }

    /// The node's name.
    pub fn name(&self) -> &str {
        self.node.name().as_str()
    }

    /// The namespace the port constructors use.
    pub fn namespace(&self) -> &Namespace {
        &self.namespace
    }

    /// The iceoryx2 configuration in use.
    pub fn config(&self) -> &Config {
        self.node.config()
    }

    /// The underlying iceoryx2 node, for what this module does not wrap.
    pub fn iox(&self) -> &Node<Ipc> {
        &self.node
    }

    /// What the sweep for dead nodes at creation removed.
    pub fn startup_cleanup(&self) -> DeadNodeCleanup {
        self.startup_cleanup
    }

    /// Sweeps the node's domain for dead nodes again.
    pub fn cleanup_dead_nodes(&self) -> DeadNodeCleanup {
        let s = self.node.try_cleanup_dead_nodes();
        DeadNodeCleanup {
            cleaned: s.cleanups,
            failed: s.failed_cleanups,
        }
    }

    /// A publisher of `T` on its topic in this node's namespace.
    ///
    /// Types that serve several topics ([`Pose2D`](crate::Pose2D)) do not compile here; use
    /// [`FloeNode::publisher_on()`]:
    ///
    /// ```compile_fail
    /// # fn main() -> Result<(), shared_types::IpcError> {
    /// let node = shared_types::FloeNode::builder("doc").create()?;
    /// let odom = node.publisher::<shared_types::Pose2D>()?; // which of three topics?
    /// # Ok(())
    /// # }
    /// ```
    pub fn publisher<T: TopicSample>(&self) -> Result<Publisher<T>, IpcError> {
        let topic = const { own_topic::<T>() };
        self.publisher_at(self.path(topic))
    }

    /// A publisher of `T` on `topic` in this node's namespace.
    pub fn publisher_on<T: TopicSample>(&self, topic: Topic) -> Result<Publisher<T>, IpcError> {
        self.publisher_at(self.path(topic))
    }

    /// A publisher of `T` on any namespace's topic.
    pub fn publisher_at<T: TopicSample>(
        &self,
        path: ServicePath,
    ) -> Result<Publisher<T>, IpcError> {
        check_topic::<T>(path)?;
        let service = self.open_pubsub::<T>(path)?;
        let event = self.open_event(path)?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|cause| IpcError::CreatePublisher { path, cause })?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|cause| IpcError::CreateNotifier { path, cause })?;
        Ok(Publisher {
            path,
            publisher,
            notifier,
            seq: Cell::new(0),
        })
    }

    /// A subscriber of `T` on its topic in this node's namespace.
    ///
    /// Types that serve several topics ([`Pose2D`](crate::Pose2D)) do not compile here; use
    /// [`FloeNode::subscriber_on()`].
    pub fn subscriber<T: TopicSample>(&self) -> Result<Subscriber<T>, IpcError> {
        let topic = const { own_topic::<T>() };
        self.subscriber_at(self.path(topic))
    }

    /// A subscriber of `T` on `topic` in this node's namespace.
    pub fn subscriber_on<T: TopicSample>(&self, topic: Topic) -> Result<Subscriber<T>, IpcError> {
        self.subscriber_at(self.path(topic))
    }

    /// A subscriber of `T` on any namespace's topic (an inspector tap).
    pub fn subscriber_at<T: TopicSample>(
        &self,
        path: ServicePath,
    ) -> Result<Subscriber<T>, IpcError> {
        check_topic::<T>(path)?;
        let service = self.open_pubsub::<T>(path)?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|cause| IpcError::CreateSubscriber { path, cause })?;
        Ok(Subscriber {
            path,
            subscriber,
            last_origin: Cell::new(0),
            last_seq: Cell::new(0),
            received: Cell::new(0),
            missed: Cell::new(0),
        })
    }

    /// A listener woken by every publish on the topic of `T` in this node's namespace.
    pub fn listener<T: TopicSample>(&self) -> Result<Listener, IpcError> {
        let topic = const { own_topic::<T>() };
        self.listener_at(self.path(topic))
    }

    /// A listener woken by every publish on `topic` in this node's namespace.
    pub fn listener_on(&self, topic: Topic) -> Result<Listener, IpcError> {
        self.listener_at(self.path(topic))
    }

    /// A listener woken by every publish on any namespace's topic.
    pub fn listener_at(&self, path: ServicePath) -> Result<Listener, IpcError> {
        let listener = self
            .open_event(path)?
            .listener_builder()
            .create()
            .map_err(|cause| IpcError::CreateListener { path, cause })?;
        Ok(Listener { path, listener })
    }

    /// A WaitSet to wait on several [`Listener`]s at once (attach [`Listener::as_iox()`]).
    pub fn waitset(&self) -> Result<WaitSet<Ipc>, IpcError> {
        WaitSetBuilder::new()
            .signal_handling_mode(self.signal_handling)
            .create::<Ipc>()
            .map_err(IpcError::CreateWaitSet)
    }

    /// The floe publish-subscribe services of namespace `ns` (all namespaces if `None`) in this
    /// node's domain, sorted by namespace and topic. For the publisher and subscriber counts the
    /// node briefly opens each service.
    pub fn list_services(&self, ns: Option<&Namespace>) -> Result<Vec<ServiceInfo>, IpcError> {
        let mut found = Vec::new();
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
        .map_err(IpcError::ListServices)?;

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

    fn path(&self, topic: Topic) -> ServicePath {
        ServicePath {
            ns: self.namespace,
            topic,
        }
    }

    fn service_name(path: ServicePath) -> ServiceName {
        // Namespaces and topic names are short ASCII words: the name is always valid.
        match ServiceName::new(&path.to_string()) {
            Ok(name) => name,
            Err(e) => unreachable!("floe service name {path} rejected: {e}"),
        }
    }

    fn open_pubsub<T: TopicSample>(
        &self,
        path: ServicePath,
    ) -> Result<PubSubFactory<Ipc, T, ()>, IpcError> {
        let name = Self::service_name(path);
        qos(path.topic)
            .apply(self.node.service_builder(&name).publish_subscribe::<T>())
            .open_or_create()
            .map_err(|cause| self.pubsub_error::<T>(path, &name, cause))
    }

    fn open_event(&self, path: ServicePath) -> Result<EventFactory<Ipc>, IpcError> {
        let q = qos(path.topic);
        self.node
            .service_builder(&Self::service_name(path))
            .event()
            // floe notifies with the default event id only; a listener's wait then resets
            // one counter instead of one per possible id (about 1.2 us a wait saved here).
            .event_id_max_value(0)
            .max_notifiers(q.max_publishers)
            .max_listeners(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .open_or_create()
            .map_err(|cause| IpcError::OpenEvent { path, cause })
    }

    fn pubsub_error<T: TopicSample>(
        &self,
        path: ServicePath,
        name: &ServiceName,
        cause: PublishSubscribeOpenOrCreateError,
    ) -> IpcError {
        use PublishSubscribeOpenError as E;
        let PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(open) = cause else {
            return IpcError::OpenPubSub { path, cause };
        };
        match open {
            E::IncompatibleTypes => IpcError::IncompatibleType {
                path,
                expected: T::TYPE_NAME,
                found: self.describe_payload(name),
            },
            E::VersionMismatch => IpcError::VersionMismatch { path },
            E::DoesNotSupportRequestedMinBufferSize
            | E::DoesNotSupportRequestedMinHistorySize
            | E::DoesNotSupportRequestedMinSubscriberBorrowedSamples
            | E::DoesNotSupportRequestedAmountOfPublishers
            | E::DoesNotSupportRequestedAmountOfSubscribers
            | E::DoesNotSupportRequestedAmountOfNodes
            | E::IncompatibleOverflowBehavior => IpcError::IncompatibleQos { path, cause: open },
            _ => IpcError::OpenPubSub { path, cause },
        }
    }

    fn describe_payload(&self, name: &ServiceName) -> String {
        match Ipc::details(name, self.config(), MessagingPattern::PublishSubscribe) {
            Ok(Some(details)) => match details.static_details.messaging_pattern() {
                StaticPattern::PublishSubscribe(pubsub) => {
                    let p = pubsub.message_type_details().payload;
                    format!("it carries {}, {} bytes", p.type_name(), p.size())
                }
                _ => "it is no publish-subscribe service".to_owned(),
            },
            _ => "its type could not be read".to_owned(),
        }
    }
}

/// `T::TOPIC`, at compile time; a compile error for types that serve several topics.
const fn own_topic<T: TopicSample>() -> Topic {
    match T::TOPIC {
        Some(topic) => topic,
        None => panic!(
            "this sample type is published on several topics: open it with an explicit topic (`*_on`)"
        ),
    }
}

fn check_topic<T: TopicSample>(path: ServicePath) -> Result<(), IpcError> {
    // A type that names its topic may travel there (a test or a stale build may carry an
    // older version of the type); otherwise the topic's own type is required.
    if T::TOPIC == Some(path.topic) || path.topic.type_name() == T::TYPE_NAME {
        Ok(())
    } else {
        Err(IpcError::WrongTopic {
            path,
            carries: path.topic.type_name(),
            requested: T::TYPE_NAME,
        })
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

/// Sends `T` on one topic and wakes the topic's [`Listener`]s.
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
    /// The topic.
    pub fn path(&self) -> ServicePath {
        self.path
    }

    /// Samples sent so far (the `seq` of the last one).
    pub fn sent(&self) -> u64 {
        self.seq.get()
    }

    /// Loans an uninitialised sample in shared memory, to be written in place.
    pub fn loan(&self) -> Result<LoanedSample<'_, T>, IpcError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|cause| IpcError::Loan {
                path: self.path,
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
    pub fn publish_with<F: FnOnce(&mut T)>(&self, fill: F) -> Result<usize, IpcError> {
        let mut sample = self.loan()?.zeroed();
        fill(&mut sample);
        sample.send()
    }

    /// Copies `value` into a loan, sends it and wakes the listeners.
    pub fn publish(&self, value: &T) -> Result<usize, IpcError> {
        self.loan()?.write(value).send()
    }

    /// Connects subscribers that appeared since the last send and delivers their history.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.publisher
            .update_connections()
            .map_err(|cause| IpcError::UpdateConnections {
                path: self.path,
                cause,
            })
    }

    fn notify(&self) -> Result<(), IpcError> {
        match self.notifier.notify() {
            Ok(_)
            | Err(
                NotifierNotifyError::MissedDeadline
                | NotifierNotifyError::UnableToAcquireElapsedTime,
            ) => Ok(()),
            Err(cause) => Err(IpcError::Notify {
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
    pub fn send(mut self) -> Result<usize, IpcError> {
        let publisher = self.publisher;
        let seq = publisher.seq.get() + 1;
        self.sample.payload_mut().header_mut().seq = seq;
        let reached = self.sample.send().map_err(|cause| IpcError::Send {
            path: publisher.path,
            cause,
        })?;
        publisher.seq.set(seq);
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

/// Receives `T` from one topic.
pub struct Subscriber<T: TopicSample> {
    path: ServicePath,
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    last_origin: Cell<u128>,
    last_seq: Cell<u64>,
    received: Cell<u64>,
    missed: Cell<u64>,
}

impl<T: TopicSample> fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Subscriber")
            .field("path", &self.path)
            .field("type", &T::TYPE_NAME)
            .field("received", &self.received.get())
            .field("missed", &self.missed.get())
            .finish()
    }
}

impl<T: TopicSample> Subscriber<T> {
    /// The topic.
    pub fn path(&self) -> ServicePath {
        self.path
    }

    /// The oldest buffered sample, if any.
    pub fn receive(&self) -> Result<Option<Sample<T>>, IpcError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|cause| IpcError::Receive {
                path: self.path,
                cause,
            })?;
        Ok(sample.map(|inner| {
            self.track(&inner);
            Sample { inner }
        }))
    }

    /// The newest buffered sample, dropping all older ones.
    pub fn latest(&self) -> Result<Option<Sample<T>>, IpcError> {
        let mut newest = None;
        while let Some(sample) = self.receive()? {
            newest = Some(sample);
        }
        Ok(newest)
    }

    /// Whether a sample is buffered.
    pub fn has_samples(&self) -> Result<bool, IpcError> {
        self.subscriber
            .has_samples()
            .map_err(|cause| IpcError::Receive {
                path: self.path,
                cause: ReceiveError::ConnectionFailure(cause),
            })
    }

    /// Samples received so far (including those skipped by [`latest()`](Self::latest)).
    pub fn received(&self) -> u64 {
        self.received.get()
    }

    /// Samples lost so far: gaps in `header.seq` between consecutive samples of the same
    /// publisher (a full buffer overwrote them). Not counted across a change of publisher.
    pub fn missed(&self) -> u64 {
        self.missed.get()
    }

    fn track(&self, sample: &iceoryx2::sample::Sample<Ipc, T, ()>) {
        let origin = sample.origin().value();
        let seq = sample.payload().header().seq;
        let last = self.last_seq.get();
        if origin == self.last_origin.get() && last != 0 && seq > last {
            self.missed
                .set(self.missed.get().saturating_add(seq - last - 1));
        }
        self.last_origin.set(origin);
        self.last_seq.set(seq);
        self.received.set(self.received.get() + 1);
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
    /// The topic.
    pub fn path(&self) -> ServicePath {
        self.path
    }

    /// Waits at most `timeout` for a publish; returns the number of notifications collected
    /// (0: timed out). A timeout under a microsecond only collects what is pending.
    pub fn timed_wait(&self, timeout: Duration) -> Result<u64, IpcError> {
        if timeout < MIN_TIMED_WAIT {
            // iceoryx2 0.10 turns the timeout into a socket timeout in whole microseconds, and
            // a socket timeout of zero means "block until something arrives": a realtime loop
            // whose deadline was 0.4 us away slept forever.
            return self.try_wait();
        }
        self.map(self.listener.timed_wait(|_| (), timeout))
    }

    /// Waits for a publish; returns the number of notifications collected.
    pub fn blocking_wait(&self) -> Result<u64, IpcError> {
        self.map(self.listener.blocking_wait(|_| ()))
    }

    /// Collects pending notifications without waiting.
    pub fn try_wait(&self) -> Result<u64, IpcError> {
        self.map(self.listener.try_wait(|_| ()))
    }

    /// The iceoryx2 listener, to attach to a [`WaitSet`] ([`FloeNode::waitset()`]).
    pub fn as_iox(&self) -> &iceoryx2::port::listener::Listener<Ipc> {
        &self.listener
    }

    fn map(&self, result: Result<u64, ListenerWaitError>) -> Result<u64, IpcError> {
        result.map_err(|cause| match cause {
            ListenerWaitError::InterruptSignal => IpcError::Interrupted { path: self.path },
            cause => IpcError::Wait {
                path: self.path,
                cause,
            },
        })
    }
}

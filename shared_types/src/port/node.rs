//! [`FloeNode`], one process's connection to iceoryx2, and how it opens ports.
//!
//! A node is built by [`FloeNodeBuilder`] (name, namespace, domain) and opens
//! [`Publisher`]s, [`Subscriber`]s and [`Listener`]s on the topics of its namespace (or, with the
//! `*_at` constructors, of any namespace). Creating a node fails with a [`NodeCreateError`],
//! opening a port with an [`OpenError`]; a peer built with another layout version of a sample
//! type is refused with [`OpenError::IncompatibleType`], naming both types.
//!
//! iceoryx2's own signal handling is off by default
//! ([`SignalHandlingMode::Disabled`]): floe installs its own SIGINT/SIGTERM handler
//! (`floe-runtime`'s `Shutdown`), and a wait cut short by a signal returns normally.
//!
//! ```
//! use shared_types::{FloeNode, Namespace, OpenError, Topic, WheelTicks};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-node-{}", std::process::id()))?;
//! let node = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let err = node.subscriber_on::<WheelTicks>(Topic::Scan).unwrap_err();
//! assert!(matches!(err, OpenError::WrongTopic { .. }));
//! assert!(err.to_string().contains("carries floe::LaserScan"));
//! # Ok(())
//! # }
//! ```

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::NotifierCreateError;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;

use super::config::{CLEANUP_WAIT, ConfigError, DeadNodeCleanup, floe_config, init_logging};
use super::{Ipc, Listener, Publisher, Subscriber, iox};
use crate::qos::qos;
use crate::topics::{Namespace, NamespaceError, ServicePath, Topic, TopicSample};

/// A [`FloeNode`] could not be created.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NodeCreateError {
    /// The namespace (from `$FLOE_NS`) is invalid.
    #[error(transparent)]
    Namespace(#[from] NamespaceError),
    /// The node name is not a valid iceoryx2 node name.
    #[error("invalid node name {name:?}: at most 128 bytes of valid UTF-8 are allowed")]
    InvalidNodeName {
        /// The rejected name.
        name: String,
    },
    /// The configuration (domain) is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// iceoryx2 refused to create the node.
    #[error("cannot create the iceoryx2 node {name:?}: {cause}")]
    Create {
        /// The node name.
        name: String,
        /// What iceoryx2 reported.
        cause: NodeCreationFailure,
    },
}

/// A publisher, subscriber or listener could not be opened on a topic.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OpenError {
    /// The shared-memory file system has no room for the publisher's samples: creating it
    /// anyway would end in SIGBUS at the first sample written beyond the free space.
    #[error(
        "not enough shared memory for topic {path}: its publisher needs about {needed_kib} KiB, {dir} has {available_kib} KiB free (enlarge it, e.g. `docker run --shm-size 256m`, or stop other stacks)"
    )]
    OutOfSharedMemory {
        /// The topic.
        path: ServicePath,
        /// What the publisher preallocates, KiB (an estimate from the QoS table).
        needed_kib: u64,
        /// What the file system has free, KiB.
        available_kib: u64,
        /// The file system, `/dev/shm`.
        dir: &'static str,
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
    /// The service exists with settings that do not cover this build's QoS table.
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
    PubSubService {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: PublishSubscribeOpenOrCreateError,
    },
    /// Opening or creating the event service failed.
    #[error("cannot open or create the event service of topic {path}: {cause}")]
    EventService {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: EventOpenOrCreateError,
    },
    /// A publisher could not be created (e.g. too many publishers).
    #[error("cannot create a publisher of {type_name} on topic {path}: {cause}")]
    Publisher {
        /// The topic.
        path: ServicePath,
        /// The sample type.
        type_name: &'static str,
        /// What iceoryx2 reported.
        cause: PublisherCreateError,
    },
    /// A subscriber could not be created (e.g. too many subscribers).
    #[error("cannot create a subscriber of {type_name} on topic {path}: {cause}")]
    Subscriber {
        /// The topic.
        path: ServicePath,
        /// The sample type.
        type_name: &'static str,
        /// What iceoryx2 reported.
        cause: SubscriberCreateError,
    },
    /// The notifier paired with a publisher could not be created.
    #[error("cannot create a notifier on topic {path}: {cause}")]
    Notifier {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: NotifierCreateError,
    },
    /// A listener could not be created (e.g. too many listeners).
    #[error("cannot create a listener on topic {path}: {cause}")]
    Listener {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: ListenerCreateError,
    },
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

    /// How the node's [`FloeNode::waitset()`]s (and `Node::wait`) treat `SIGINT`/`SIGTERM`.
    /// The default, [`SignalHandlingMode::Disabled`], leaves signals to the process (floe's
    /// own handler); `HandleTerminationRequests` makes iceoryx2 register handlers and report
    /// the signal as a wait result.
    pub fn signal_handling(mut self, mode: SignalHandlingMode) -> Self {
        self.signal_handling = mode;
        self
    }

    /// Creates the node and removes the resources of dead nodes in its domain.
    pub fn create(self) -> Result<FloeNode, NodeCreateError> {
        init_logging();
        let namespace = match self.namespace {
            Some(ns) => ns,
            None => Namespace::from_arg_or_env(None)?,
        };
        let config = floe_config(self.domain.as_deref())?;
        let node_name =
            iox(|| NodeName::new(&self.name)).map_err(|_| NodeCreateError::InvalidNodeName {
                name: self.name.clone(),
            })?;
        let node = iox(|| {
            NodeBuilder::new()
                .name(&node_name)
                .config(&config)
                .signal_handling_mode(self.signal_handling)
                .create::<Ipc>()
        })
        .map_err(|cause| NodeCreateError::Create {
            name: self.name.clone(),
            cause,
        })?;
        let swept = iox(|| node.blocking_cleanup_dead_nodes(CLEANUP_WAIT));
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
    pub(super) node: Node<Ipc>,
    namespace: Namespace,
    pub(super) signal_handling: SignalHandlingMode,
    startup_cleanup: DeadNodeCleanup,
}

impl FloeNode {
    /// Starts building a node called `name` (e.g. `floe-slam`; names need not be unique).
    pub fn builder(name: &str) -> FloeNodeBuilder {
        FloeNodeBuilder {
            name: name.to_owned(),
            namespace: None,
            domain: None,
            signal_handling: SignalHandlingMode::Disabled,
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
        let s = iox(|| self.node.blocking_cleanup_dead_nodes(CLEANUP_WAIT));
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
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let node = shared_types::FloeNode::builder("doc").create()?;
    /// let odom = node.publisher::<shared_types::Pose2D>()?; // which of three topics?
    /// # Ok(())
    /// # }
    /// ```
    pub fn publisher<T: TopicSample>(&self) -> Result<Publisher<T>, OpenError> {
        let topic = const { own_topic::<T>() };
        self.publisher_at(self.path(topic))
    }

    /// A publisher of `T` on `topic` in this node's namespace.
    pub fn publisher_on<T: TopicSample>(&self, topic: Topic) -> Result<Publisher<T>, OpenError> {
        self.publisher_at(self.path(topic))
    }

    /// A publisher of `T` on any namespace's topic.
    pub fn publisher_at<T: TopicSample>(
        &self,
        path: ServicePath,
    ) -> Result<Publisher<T>, OpenError> {
        check_topic::<T>(path)?;
        check_shared_memory::<T>(path)?;
        let service = self.open_pubsub::<T>(path)?;
        let event = self.open_event(path)?;
        let publisher =
            iox(|| service.publisher_builder().create()).map_err(|cause| OpenError::Publisher {
                path,
                type_name: T::TYPE_NAME,
                cause,
            })?;
        let notifier = iox(|| event.notifier_builder().create())
            .map_err(|cause| OpenError::Notifier { path, cause })?;
        Ok(Publisher::new(path, publisher, notifier))
    }

    /// A subscriber of `T` on its topic in this node's namespace.
    ///
    /// Types that serve several topics ([`Pose2D`](crate::Pose2D)) do not compile here; use
    /// [`FloeNode::subscriber_on()`].
    pub fn subscriber<T: TopicSample>(&self) -> Result<Subscriber<T>, OpenError> {
        let topic = const { own_topic::<T>() };
        self.subscriber_at(self.path(topic))
    }

    /// A subscriber of `T` on `topic` in this node's namespace.
    pub fn subscriber_on<T: TopicSample>(&self, topic: Topic) -> Result<Subscriber<T>, OpenError> {
        self.subscriber_at(self.path(topic))
    }

    /// A subscriber of `T` on any namespace's topic (an inspector tap, see [`super::tap`]).
    pub fn subscriber_at<T: TopicSample>(
        &self,
        path: ServicePath,
    ) -> Result<Subscriber<T>, OpenError> {
        check_topic::<T>(path)?;
        let service = self.open_pubsub::<T>(path)?;
        let subscriber = iox(|| service.subscriber_builder().create()).map_err(|cause| {
            OpenError::Subscriber {
                path,
                type_name: T::TYPE_NAME,
                cause,
            }
        })?;
        Ok(Subscriber::new(path, subscriber))
    }

    /// A listener woken by every publish on the topic of `T` in this node's namespace.
    pub fn listener<T: TopicSample>(&self) -> Result<Listener, OpenError> {
        let topic = const { own_topic::<T>() };
        self.listener_at(self.path(topic))
    }

    /// A listener woken by every publish on `topic` in this node's namespace.
    pub fn listener_on(&self, topic: Topic) -> Result<Listener, OpenError> {
        self.listener_at(self.path(topic))
    }

    /// A listener woken by every publish on any namespace's topic.
    pub fn listener_at(&self, path: ServicePath) -> Result<Listener, OpenError> {
        let event = self.open_event(path)?;
        let listener = iox(|| event.listener_builder().create())
            .map_err(|cause| OpenError::Listener { path, cause })?;
        Ok(Listener::new(path, listener))
    }

    pub(super) fn path(&self, topic: Topic) -> ServicePath {
        ServicePath {
            ns: self.namespace,
            topic,
        }
    }

    pub(super) fn service_name(path: ServicePath) -> ServiceName {
        // Namespaces and topic names are short ASCII words: the name is always valid.
        match iox(|| ServiceName::new(&path.to_string())) {
            Ok(name) => name,
            Err(e) => unreachable!("floe service name {path} rejected: {e}"),
        }
    }

    fn open_pubsub<T: TopicSample>(
        &self,
        path: ServicePath,
    ) -> Result<PubSubFactory<Ipc, T, ()>, OpenError> {
        let name = Self::service_name(path);
        iox(|| {
            qos(path.topic)
                .apply(self.node.service_builder(&name).publish_subscribe::<T>())
                .open_or_create()
        })
        .map_err(|cause| self.pubsub_error::<T>(path, &name, cause))
    }

    fn open_event(&self, path: ServicePath) -> Result<EventFactory<Ipc>, OpenError> {
        let q = qos(path.topic);
        iox(|| {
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
        })
        .map_err(|cause| OpenError::EventService { path, cause })
    }

    fn pubsub_error<T: TopicSample>(
        &self,
        path: ServicePath,
        name: &ServiceName,
        cause: PublishSubscribeOpenOrCreateError,
    ) -> OpenError {
        use PublishSubscribeOpenError as E;
        let PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(open) = cause else {
            return OpenError::PubSubService { path, cause };
        };
        match open {
            E::IncompatibleTypes => OpenError::IncompatibleType {
                path,
                expected: T::TYPE_NAME,
                found: self.describe_payload(name),
            },
            E::VersionMismatch => OpenError::VersionMismatch { path },
            E::DoesNotSupportRequestedMinBufferSize
            | E::DoesNotSupportRequestedMinHistorySize
            | E::DoesNotSupportRequestedMinSubscriberBorrowedSamples
            | E::DoesNotSupportRequestedAmountOfPublishers
            | E::DoesNotSupportRequestedAmountOfSubscribers
            | E::DoesNotSupportRequestedAmountOfNodes
            | E::IncompatibleOverflowBehavior => OpenError::IncompatibleQos { path, cause: open },
            _ => OpenError::PubSubService { path, cause },
        }
    }

    fn describe_payload(&self, name: &ServiceName) -> String {
        match iox(|| Ipc::details(name, self.config(), MessagingPattern::PublishSubscribe)) {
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

fn check_topic<T: TopicSample>(path: ServicePath) -> Result<(), OpenError> {
    // A type that names its topic may travel there (a test or a stale build may carry an
    // older version of the type); otherwise the topic's own type is required.
    if T::TOPIC == Some(path.topic) || path.topic.type_name() == T::TYPE_NAME {
        Ok(())
    } else {
        Err(OpenError::WrongTopic {
            path,
            carries: path.topic.type_name(),
            requested: T::TYPE_NAME,
        })
    }
}

/// Where iceoryx2 keeps its shared memory on Linux.
const SHM_DIR: &str = "/dev/shm";

/// The bytes a publisher of `T` on `path` preallocates: every sample its QoS lets be in
/// flight (see the QoS table), each with a little iceoryx2 bookkeeping, and the service's
/// management segments.
pub(super) fn publisher_bytes<T: TopicSample>(path: ServicePath) -> u64 {
    let q = qos(path.topic);
    let samples = q.max_subscribers * (q.subscriber_buffer + q.max_borrowed) + q.history + 2;
    let per_sample = size_of::<T>().next_multiple_of(8) + 64;
    (samples * per_sample) as u64 + 64 * 1024
}

/// The bytes the iceoryx2 files in [`SHM_DIR`] may still claim: their size beyond the
/// blocks they hold.
fn unbacked_bytes() -> u64 {
    use std::os::unix::fs::MetadataExt;
    let Ok(dir) = std::fs::read_dir(SHM_DIR) else {
        return 0;
    };
    dir.filter_map(Result::ok)
        .filter(|e| e.file_name().as_encoded_bytes().starts_with(b"iox2_"))
        .filter_map(|e| e.metadata().ok())
        .map(|m| m.len().saturating_sub(m.blocks() * 512))
        .sum()
}

/// Refuses a publisher the shared-memory file system has no room for (checked before
/// iceoryx2 maps it: a full tmpfs maps fine and faults later).
fn check_shared_memory<T: TopicSample>(path: ServicePath) -> Result<(), OpenError> {
    let Ok(fs) = rustix::fs::statvfs(SHM_DIR) else {
        return Ok(()); // not Linux's layout: nothing to check against
    };
    // Free space minus what the existing files were promised but not yet given: mapped
    // pages are backed only when first written.
    let available = fs
        .f_bavail
        .saturating_mul(fs.f_frsize)
        .saturating_sub(unbacked_bytes());
    let needed = publisher_bytes::<T>(path);
    if available < needed {
        return Err(OpenError::OutOfSharedMemory {
            path,
            needed_kib: needed.div_ceil(1024),
            available_kib: available / 1024,
            dir: SHM_DIR,
        });
    }
    Ok(())
}

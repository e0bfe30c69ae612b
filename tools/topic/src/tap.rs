//! Taps: subscribers on topics chosen at run time that never disturb the stack.
//!
//! A tap is an ordinary iceoryx2 subscriber in one of the [`TAPS`](shared_types::TAPS) spare
//! slots every topic keeps. Every topic has safe overflow, so a slow tap loses its *oldest*
//! samples and never blocks or slows a publisher; the tap counts the loss from the gaps in
//! `header.seq`. A tap opens no listener either (a listener would make every publisher send
//! one more notification per sample): it polls, which costs the tap a little CPU and the
//! publishers nothing. The tools also put themselves into the idle scheduling class
//! ([`become_idle`](crate::become_idle)), so decoding and printing never compete with the
//! stack's processes for a core.
//!
//! [`TypedTap`] decodes samples of a type this build knows; [`RawTap`] reads the bytes of a
//! topic whose type (or version) it does not know.

use core::time::Duration;

use serde_json::Value;
use shared_types::iceoryx2::prelude::*;
use shared_types::iceoryx2::service::marker::CustomPayloadMarker;
use shared_types::iceoryx2::service::static_config::message_type_details::TypeDetail;
use shared_types::iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;
use shared_types::{
    FloeNode, Header, Ipc, IpcError, Namespace, ServiceInfo, ServicePath, Subscriber, Topic,
};

use crate::codec::{self, Codec, CodecVisitor};

/// How often a tap looks for new samples by default. Every topic buffers at least two
/// samples, so at the stack's rates (10 Hz) nothing is lost at this period.
pub const DEFAULT_POLL: Duration = Duration::from_millis(1);

/// One received sample, as a tap hands it out.
pub trait SampleView {
    /// The sample's header (for a raw tap, read from the first 24 bytes if the payload has
    /// them, as every floe sample starts with the header).
    fn header(&self) -> Header;
    /// Decoded fields; `None` for a raw tap.
    fn json(&self) -> Option<Value>;
    /// The raw payload bytes; `None` for a typed tap.
    fn bytes(&self) -> Option<&[u8]>;
    /// The typed sample (downcast it to the topic's type); `None` for a raw tap.
    fn sample(&self) -> Option<&dyn std::any::Any>;
}

/// A tap on one topic, whatever its type.
pub trait Tap {
    /// The topic.
    fn path(&self) -> ServicePath;
    /// The payload type name.
    fn type_name(&self) -> String;
    /// The payload size, bytes.
    fn payload_size(&self) -> usize;
    /// Hands every buffered sample, oldest first, to `sink`; returns how many.
    fn drain(&mut self, sink: &mut dyn FnMut(&dyn SampleView)) -> Result<usize, TapError>;
    /// Samples received so far.
    fn received(&self) -> u64;
    /// Samples lost so far (gaps in `header.seq`).
    fn missed(&self) -> u64;
}

/// What can go wrong with a tap.
#[derive(Debug)]
pub enum TapError {
    /// iceoryx2 failed.
    Ipc(IpcError),
    /// The topic carries a type this build does not know (or another version of it).
    UnknownType {
        /// The topic.
        path: ServicePath,
        /// What the service carries.
        found: String,
        /// Its payload size.
        size: usize,
        /// The type this build expects on the topic.
        expected: &'static str,
    },
    /// The topic does not exist (yet).
    NoSuchTopic {
        /// The topic.
        path: ServicePath,
    },
    /// A raw tap could not be opened.
    Raw {
        /// The topic.
        path: ServicePath,
        /// What went wrong.
        cause: String,
    },
}

impl From<IpcError> for TapError {
    fn from(e: IpcError) -> Self {
        TapError::Ipc(e)
    }
}

impl std::fmt::Display for TapError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TapError::Ipc(e) => write!(f, "{e}"),
            TapError::UnknownType {
                path,
                found,
                size,
                expected,
            } => write!(
                f,
                "topic {path} carries {found} ({size} bytes), a type this build does not know (it knows {expected}); pass --raw to see its bytes"
            ),
            TapError::NoSuchTopic { path } => write!(
                f,
                "topic {path} does not exist: nothing in namespace {} publishes or subscribes to it (is the stack running? try `floe topic list --all-ns`, or pass --wait)",
                path.ns
            ),
            TapError::Raw { path, cause } => {
                write!(f, "cannot open a raw tap on topic {path}: {cause}")
            }
        }
    }
}

impl std::error::Error for TapError {}

/// The service of `path` as it exists now, `None` if it does not exist.
pub fn find_service(node: &FloeNode, path: ServicePath) -> Result<Option<ServiceInfo>, IpcError> {
    Ok(node
        .list_services(Some(&path.ns))?
        .into_iter()
        .find(|s| s.topic == path.topic.name()))
}

/// A tap decoding samples of `T`.
pub struct TypedTap<T: Codec> {
    sub: Subscriber<T>,
}

struct Typed<'a, T: Codec>(&'a T);

impl<T: Codec> SampleView for Typed<'_, T> {
    fn header(&self) -> Header {
        *self.0.header()
    }
    fn json(&self) -> Option<Value> {
        Some(self.0.to_json())
    }
    fn bytes(&self) -> Option<&[u8]> {
        None
    }
    fn sample(&self) -> Option<&dyn std::any::Any> {
        Some(self.0)
    }
}

impl<T: Codec> TypedTap<T> {
    /// Opens a subscriber on `path` (creating the service if nobody has yet, with the QoS
    /// table's settings, exactly as the stack's own processes would).
    pub fn open(node: &FloeNode, path: ServicePath) -> Result<Self, IpcError> {
        Ok(Self {
            sub: node.subscriber_at::<T>(path)?,
        })
    }

    /// The subscriber.
    pub fn subscriber(&self) -> &Subscriber<T> {
        &self.sub
    }
}

impl<T: Codec> Tap for TypedTap<T> {
    fn path(&self) -> ServicePath {
        self.sub.path()
    }
    fn type_name(&self) -> String {
        T::TYPE_NAME.to_owned()
    }
    fn payload_size(&self) -> usize {
        size_of::<T>()
    }
    fn drain(&mut self, sink: &mut dyn FnMut(&dyn SampleView)) -> Result<usize, TapError> {
        let mut n = 0;
        while let Some(s) = self.sub.receive()? {
            sink(&Typed(&*s));
            n += 1;
        }
        Ok(n)
    }
    fn received(&self) -> u64 {
        self.sub.received()
    }
    fn missed(&self) -> u64 {
        self.sub.missed()
    }
}

struct OpenTyped<'a> {
    node: &'a FloeNode,
    path: ServicePath,
}

impl CodecVisitor for OpenTyped<'_> {
    type Output = Result<Box<dyn Tap>, IpcError>;
    fn visit<T: Codec>(self, _: Topic) -> Self::Output {
        Ok(Box::new(TypedTap::<T>::open(self.node, self.path)?))
    }
}

/// A typed tap on `path`, for the topic's own sample type.
///
/// With `must_exist`, a topic nobody has opened is [`TapError::NoSuchTopic`] (otherwise the
/// tap creates the service and waits for the stack to come). A topic that carries another
/// type is [`TapError::UnknownType`].
pub fn open_typed(
    node: &FloeNode,
    path: ServicePath,
    must_exist: bool,
) -> Result<Box<dyn Tap>, TapError> {
    let expected = path.topic.type_name();
    match find_service(node, path)? {
        None if must_exist => return Err(TapError::NoSuchTopic { path }),
        Some(info) if info.type_name != expected => {
            return Err(TapError::UnknownType {
                path,
                found: info.type_name,
                size: info.payload_size,
                expected,
            });
        }
        _ => {}
    }
    match codec::visit(path.topic, OpenTyped { node, path }) {
        Ok(t) => Ok(t),
        Err(IpcError::IncompatibleType { found, .. }) => Err(TapError::UnknownType {
            path,
            found,
            size: 0,
            expected,
        }),
        Err(e) => Err(e.into()),
    }
}

type RawSubscriber =
    shared_types::iceoryx2::port::subscriber::Subscriber<Ipc, [CustomPayloadMarker], ()>;

/// A tap that reads the payload bytes of any floe topic, whatever type it carries.
pub struct RawTap {
    path: ServicePath,
    type_name: String,
    size: usize,
    sub: RawSubscriber,
    last: Option<(u128, u64)>,
    received: u64,
    missed: u64,
}

struct RawView<'a>(&'a [u8]);

impl SampleView for RawView<'_> {
    fn header(&self) -> Header {
        let word = |i: usize| {
            self.0
                .get(i * 8..i * 8 + 8)
                .and_then(|b| b.try_into().ok())
                .map_or(0, u64::from_ne_bytes)
        };
        Header {
            seq: word(0),
            stamp_ns: word(1),
            origin_stamp_ns: word(2),
        }
    }
    fn json(&self) -> Option<Value> {
        None
    }
    fn bytes(&self) -> Option<&[u8]> {
        Some(self.0)
    }
    fn sample(&self) -> Option<&dyn std::any::Any> {
        None
    }
}

impl RawTap {
    /// Opens a raw subscriber on the existing service of `path` with the payload type the
    /// service was created with.
    pub fn open(node: &FloeNode, path: ServicePath) -> Result<Self, TapError> {
        let name = ServiceName::new(&path.to_string()).map_err(|e| TapError::Raw {
            path,
            cause: format!("{e:?}"),
        })?;
        let details = match Ipc::details(&name, node.config(), MessagingPattern::PublishSubscribe) {
            Ok(Some(d)) => d,
            Ok(None) => return Err(TapError::NoSuchTopic { path }),
            Err(e) => {
                return Err(TapError::Raw {
                    path,
                    cause: format!("{e:?}"),
                });
            }
        };
        let StaticPattern::PublishSubscribe(pubsub) = details.static_details.messaging_pattern()
        else {
            return Err(TapError::Raw {
                path,
                cause: "it is no publish-subscribe service".into(),
            });
        };
        let payload: TypeDetail = pubsub.message_type_details().payload;
        let type_name = payload.type_name().to_string();
        let size = payload.size();
        // SAFETY: the payload type details are the service's own, so the opened port reads
        // exactly the memory layout the publishers write; the tap only ever looks at the
        // bytes (`RawView`), never at a typed value.
        let service = unsafe {
            node.iox()
                .service_builder(&name)
                .publish_subscribe::<[CustomPayloadMarker]>()
                .__internal_set_payload_type_details(&payload)
        }
        .open()
        .map_err(|e| TapError::Raw {
            path,
            cause: format!("{e:?}"),
        })?;
        let sub = service
            .subscriber_builder()
            .create()
            .map_err(|e| TapError::Raw {
                path,
                cause: format!("{e:?}"),
            })?;
        Ok(Self {
            path,
            type_name,
            size,
            sub,
            last: None,
            received: 0,
            missed: 0,
        })
    }
}

impl Tap for RawTap {
    fn path(&self) -> ServicePath {
        self.path
    }
    fn type_name(&self) -> String {
        self.type_name.clone()
    }
    fn payload_size(&self) -> usize {
        self.size
    }
    fn drain(&mut self, sink: &mut dyn FnMut(&dyn SampleView)) -> Result<usize, TapError> {
        let mut n = 0;
        loop {
            let sample = self.sub.receive().map_err(|e| TapError::Raw {
                path: self.path,
                cause: format!("{e:?}"),
            })?;
            let Some(sample) = sample else { break };
            let markers = sample.payload();
            // SAFETY: `CustomPayloadMarker` is a one-byte `repr(C)` wrapper of `u8`; the
            // slice covers the sample's payload bytes, valid while `sample` lives.
            let bytes: &[u8] = unsafe {
                core::slice::from_raw_parts(markers.as_ptr().cast::<u8>(), markers.len())
            };
            let view = RawView(bytes);
            let origin = sample.origin().value();
            let seq = view.header().seq;
            if let Some((o, last)) = self.last
                && o == origin
                && last != 0
                && seq > last
            {
                self.missed += seq - last - 1;
            }
            self.last = Some((origin, seq));
            self.received += 1;
            sink(&view);
            n += 1;
        }
        Ok(n)
    }
    fn received(&self) -> u64 {
        self.received
    }
    fn missed(&self) -> u64 {
        self.missed
    }
}

/// Every floe topic of `ns` that exists now (services of namespace `ns` whose topic name
/// this build knows), sorted.
pub fn existing_topics(node: &FloeNode, ns: &Namespace) -> Result<Vec<Topic>, IpcError> {
    Ok(node
        .list_services(Some(ns))?
        .into_iter()
        .filter_map(|s| s.topic.parse().ok())
        .collect())
}

/// The iceoryx2 node of a tap: no signal handlers (the tool installs its own), in-code
/// configuration (works from any working directory).
pub fn tap_node(name: &str, ns: Namespace) -> Result<FloeNode, IpcError> {
    FloeNode::builder(name)
        .namespace(ns)
        .signal_handling(SignalHandlingMode::Disabled)
        .create()
}

//! Taps: subscribers on topics chosen at run time that never disturb the stack.
//!
//! A tap is a subscriber in one of the [`TAPS`](shared_types::TAPS) spare slots every topic
//! keeps, opened through [`shared_types::port::tap`] (the only code that opens iceoryx2 ports). Every topic has safe overflow, so a slow tap loses its *oldest*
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
use shared_types::{
    DiscoveryError, FloeNode, Header, Namespace, NodeCreateError, OpenError, ReceiveError,
    ServiceInfo, ServicePath, Subscriber, TapOpenError, Topic,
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
    /// Listing the services failed.
    Discovery(DiscoveryError),
    /// A typed tap could not be opened.
    Open(OpenError),
    /// Receiving failed.
    Receive(ReceiveError),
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
    Raw(TapOpenError),
    /// A remote tap (through Zenoh) could not be opened.
    Remote(String),
}

impl From<DiscoveryError> for TapError {
    fn from(e: DiscoveryError) -> Self {
        TapError::Discovery(e)
    }
}

impl From<OpenError> for TapError {
    fn from(e: OpenError) -> Self {
        TapError::Open(e)
    }
}

impl From<ReceiveError> for TapError {
    fn from(e: ReceiveError) -> Self {
        TapError::Receive(e)
    }
}

impl From<TapOpenError> for TapError {
    fn from(e: TapOpenError) -> Self {
        match e {
            TapOpenError::NoSuchTopic { path } => TapError::NoSuchTopic { path },
            e => TapError::Raw(e),
        }
    }
}

impl std::fmt::Display for TapError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TapError::Discovery(e) => write!(f, "{e}"),
            TapError::Open(e) => write!(f, "{e}"),
            TapError::Receive(e) => write!(f, "{e}"),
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
            TapError::Raw(e) => write!(f, "cannot open a raw tap: {e}"),
            TapError::Remote(e) => f.write_str(e),
        }
    }
}

impl std::error::Error for TapError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            TapError::Discovery(e) => e.source(),
            TapError::Open(e) => e.source(),
            TapError::Receive(e) => e.source(),
            TapError::Raw(e) => Some(e),
            TapError::UnknownType { .. } | TapError::NoSuchTopic { .. } | TapError::Remote(_) => {
                None
            }
        }
    }
}

/// The service of `path` as it exists now, `None` if it does not exist.
pub fn find_service(
    node: &FloeNode,
    path: ServicePath,
) -> Result<Option<ServiceInfo>, DiscoveryError> {
    Ok(node
        .list_services(Some(&path.ns))?
        .into_iter()
        .find(|s| s.topic == path.topic.name()))
}

/// A tap decoding samples of `T`.
pub struct TypedTap<T: Codec> {
    sub: Subscriber<T>,
}

/// A decoded sample as a [`SampleView`] (for taps that decode samples themselves).
pub struct TypedView<'a, T: Codec>(pub &'a T);

impl<T: Codec> SampleView for TypedView<'_, T> {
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
    pub fn open(node: &FloeNode, path: ServicePath) -> Result<Self, OpenError> {
        Ok(Self {
            sub: node.tap::<T>(path)?,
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
            sink(&TypedView(&*s));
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
    type Output = Result<Box<dyn Tap>, OpenError>;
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
        Err(OpenError::IncompatibleType { found, .. }) => Err(TapError::UnknownType {
            path,
            found,
            size: 0,
            expected,
        }),
        Err(e) => Err(e.into()),
    }
}

/// A tap that reads the payload bytes of any floe topic, whatever type it carries.
pub struct RawTap {
    tap: shared_types::RawTap,
}

struct RawView<'a>(&'a shared_types::RawSample);

impl SampleView for RawView<'_> {
    fn header(&self) -> Header {
        self.0.header()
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
        Ok(Self {
            tap: node.raw_tap(path)?,
        })
    }
}

impl Tap for RawTap {
    fn path(&self) -> ServicePath {
        self.tap.path()
    }
    fn type_name(&self) -> String {
        self.tap.type_name().to_owned()
    }
    fn payload_size(&self) -> usize {
        self.tap.payload_size()
    }
    fn drain(&mut self, sink: &mut dyn FnMut(&dyn SampleView)) -> Result<usize, TapError> {
        let mut n = 0;
        while let Some(sample) = self.tap.receive()? {
            sink(&RawView(&sample));
            n += 1;
        }
        Ok(n)
    }
    fn received(&self) -> u64 {
        self.tap.received()
    }
    fn missed(&self) -> u64 {
        self.tap.missed()
    }
}

/// The iceoryx2 node of a tap: no signal handlers (the tool installs its own), in-code
/// configuration (works from any working directory).
pub fn tap_node(name: &str, ns: Namespace) -> Result<FloeNode, NodeCreateError> {
    FloeNode::builder(name).namespace(ns).create()
}

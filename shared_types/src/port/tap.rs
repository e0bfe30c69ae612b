//! Taps: the inspector's subscribers on topics chosen at run time, which never disturb the
//! stack.
//!
//! A tap is a subscriber in one of the [`TAPS`](crate::TAPS) spare slots every topic keeps.
//! Every topic has safe overflow, so a slow tap loses its *oldest* samples and never blocks or
//! slows a publisher; the tap counts the loss from the gaps in `header.seq`.
//!
//! - [`FloeNode::tap`] opens a typed tap: a [`Subscriber`] of the topic's own type (creating
//!   the service with the QoS table's settings if nobody has yet, exactly as the stack's own
//!   processes would).
//! - [`FloeNode::raw_tap`] opens a [`RawTap`] on an existing service whatever type (or type
//!   version) it carries, handing out the payload bytes ([`RawSample`]).
//!
//! ```
//! use shared_types::{FloeNode, Namespace, Topic, WheelCommand};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-tap-{}", std::process::id()))?;
//! let node = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let commands = node.publisher::<WheelCommand>()?;
//! let path = commands.path();
//! let typed = node.tap::<WheelCommand>(path)?;
//! let raw = node.raw_tap(path)?;
//! assert_eq!(raw.type_name(), WheelCommand::TYPE_NAME);
//! assert_eq!(raw.payload_size(), size_of::<WheelCommand>());
//!
//! commands.publish_with(|c| c.left_rad_s = 2.0)?;
//! assert_eq!(typed.receive()?.expect("sent").left_rad_s, 2.0);
//! let bytes = raw.receive()?.expect("sent");
//! assert_eq!(bytes.len(), size_of::<WheelCommand>());
//! assert_eq!(bytes.header().seq, 1);
//! # use shared_types::TopicSample;
//! # Ok(())
//! # }
//! ```

use core::fmt;
use core::ops::Deref;

use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::prelude::*;
use iceoryx2::service::ServiceDetailsError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::marker::CustomPayloadMarker;
use iceoryx2::service::static_config::message_type_details::TypeDetail;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;

use super::subscriber::SeqTracker;
use super::{FloeNode, Ipc, OpenError, ReceiveError, Subscriber, iox};
use crate::header::Header;
use crate::topics::{ServicePath, TopicSample};

/// A raw tap could not be opened.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TapOpenError {
    /// The topic does not exist (yet).
    #[error("topic {path} does not exist")]
    NoSuchTopic {
        /// The topic.
        path: ServicePath,
    },
    /// The service's details could not be read.
    #[error("cannot read the details of topic {path}: {cause}")]
    Details {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: ServiceDetailsError,
    },
    /// The service is not a publish-subscribe service.
    #[error("topic {path} is no publish-subscribe service")]
    NotPublishSubscribe {
        /// The topic.
        path: ServicePath,
    },
    /// The service could not be opened with the payload type it carries.
    #[error("cannot open topic {path} (it carries {type_name}): {cause}")]
    Open {
        /// The topic.
        path: ServicePath,
        /// The payload type the service carries.
        type_name: String,
        /// What iceoryx2 reported.
        cause: PublishSubscribeOpenError,
    },
    /// No subscriber could be created (all tap slots taken?).
    #[error("cannot create a raw subscriber on topic {path}: {cause}")]
    Subscriber {
        /// The topic.
        path: ServicePath,
        /// What iceoryx2 reported.
        cause: SubscriberCreateError,
    },
}

impl FloeNode {
    /// A typed tap on `path` (any namespace): a subscriber of `T` in one of the topic's spare
    /// slots. It fails with [`OpenError::IncompatibleType`] if the topic carries another
    /// version of the type: open a [`raw_tap`](Self::raw_tap) then.
    pub fn tap<T: TopicSample>(&self, path: ServicePath) -> Result<Subscriber<T>, OpenError> {
        self.subscriber_at(path)
    }

    /// A raw tap on the existing service of `path`, opened with the payload type the service
    /// was created with, whatever it is.
    pub fn raw_tap(&self, path: ServicePath) -> Result<RawTap, TapOpenError> {
        let name = Self::service_name(path);
        let details =
            match iox(|| Ipc::details(&name, self.config(), MessagingPattern::PublishSubscribe)) {
                Ok(Some(d)) => d,
                Ok(None) => return Err(TapOpenError::NoSuchTopic { path }),
                Err(cause) => return Err(TapOpenError::Details { path, cause }),
            };
        let StaticPattern::PublishSubscribe(pubsub) = details.static_details.messaging_pattern()
        else {
            return Err(TapOpenError::NotPublishSubscribe { path });
        };
        let payload: TypeDetail = pubsub.message_type_details().payload;
        let type_name = payload.type_name().to_string();
        let size = payload.size();
        // SAFETY: the payload type details are the service's own, so the opened port reads
        // exactly the memory layout the publishers write; the tap only ever hands out the
        // bytes (`RawSample`), never a typed value.
        let builder = unsafe {
            self.node
                .service_builder(&name)
                .publish_subscribe::<[CustomPayloadMarker]>()
                .__internal_set_payload_type_details(&payload)
        };
        let service = iox(|| builder.open()).map_err(|cause| TapOpenError::Open {
            path,
            type_name: type_name.clone(),
            cause,
        })?;
        let sub = iox(|| service.subscriber_builder().create())
            .map_err(|cause| TapOpenError::Subscriber { path, cause })?;
        Ok(RawTap {
            path,
            type_name,
            size,
            sub,
            seq: SeqTracker::default(),
        })
    }
}

/// A tap that reads the payload bytes of a floe topic, whatever type it carries.
pub struct RawTap {
    path: ServicePath,
    type_name: String,
    size: usize,
    sub: iceoryx2::port::subscriber::Subscriber<Ipc, [CustomPayloadMarker], ()>,
    seq: SeqTracker,
}

impl fmt::Debug for RawTap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RawTap")
            .field("path", &self.path)
            .field("type", &self.type_name)
            .field("size", &self.size)
            .finish()
    }
}

impl RawTap {
    /// The topic.
    pub fn path(&self) -> ServicePath {
        self.path
    }

    /// The payload type name the service carries.
    pub fn type_name(&self) -> &str {
        &self.type_name
    }

    /// The payload size the service carries, bytes.
    pub fn payload_size(&self) -> usize {
        self.size
    }

    /// The oldest buffered sample's bytes, if any.
    pub fn receive(&self) -> Result<Option<RawSample>, ReceiveError> {
        let sample = iox(|| self.sub.receive()).map_err(|cause| ReceiveError::Receive {
            path: self.path,
            type_name: "raw bytes",
            cause,
        })?;
        Ok(sample.map(|inner| {
            let raw = RawSample { inner };
            self.seq.track(raw.publisher_id(), raw.header().seq);
            raw
        }))
    }

    /// Samples received so far.
    pub fn received(&self) -> u64 {
        self.seq.received()
    }

    /// Samples lost so far (gaps in `header.seq`, read from the first bytes).
    pub fn missed(&self) -> u64 {
        self.seq.missed()
    }
}

/// The payload bytes of one sample of a [`RawTap`], read in place through `Deref`.
pub struct RawSample {
    inner: iceoryx2::sample::Sample<Ipc, [CustomPayloadMarker], ()>,
}

impl RawSample {
    /// The iceoryx2 id of the publisher that sent it.
    pub fn publisher_id(&self) -> u128 {
        self.inner.origin().value()
    }

    /// The sample's [`Header`], read from the first 24 bytes (every floe sample starts with
    /// it); fields the payload is too short for read as zero.
    pub fn header(&self) -> Header {
        let bytes: &[u8] = self;
        let word = |i: usize| {
            bytes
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
}

impl Deref for RawSample {
    type Target = [u8];

    fn deref(&self) -> &[u8] {
        let markers = self.inner.payload();
        // SAFETY: `CustomPayloadMarker` is a one-byte `repr(C)` wrapper of `u8` (iceoryx2's
        // marker for untyped payloads); the slice covers the sample's payload bytes and lives
        // as long as `self`, which holds the sample.
        unsafe { core::slice::from_raw_parts(markers.as_ptr().cast::<u8>(), markers.len()) }
    }
}

impl fmt::Debug for RawSample {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RawSample")
            .field("len", &self.len())
            .field("header", &self.header())
            .finish()
    }
}

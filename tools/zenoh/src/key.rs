//! Where floe samples live in Zenoh: key expressions and encodings.
//!
//! A topic of namespace `ns` is the key `floe/<ns>/<topic>`: what the robot's bridge exports
//! (the robot's state, its goal and e-stop included). Commands *to* the robot travel on
//! `floe/<ns>/cmd/<topic>` (goal, estop), which only the robot's bridge takes in: a state
//! sample is never mistaken for a command, and two bridges never echo each other. A payload
//! is the sample's bytes in floe's fixed layout (the `#[repr(C)]` struct, little-endian; see
//! [`crate::layout`]), and its encoding is `application/octet-stream` with the versioned type
//! name as schema (`application/octet-stream;floe::LaserScan::v1`), so that a receiver
//! refuses a type or version it does not know. An attachment of 24 bytes tells which
//! publisher sent the sample and how many of its samples the bridge dropped before it
//! ([`Provenance`]), so that a receiver counts real losses only. Each exporting bridge
//! answers queries on `floe/<ns>/@bridge` with what it exports (a verbatim chunk: no
//! wildcard subscription to `floe/<ns>/*` ever matches it).
//!
//! ```
//! use floe_zenoh::key::{Provenance, bridge_key, command_key, encoding, topic_key, type_name, split_key};
//! use shared_types::{Namespace, Topic};
//!
//! let ns = Namespace::new("robot1").unwrap();
//! assert_eq!(topic_key(&ns, Topic::Scan), "floe/robot1/scan");
//! assert_eq!(command_key(&ns, Topic::Goal), "floe/robot1/cmd/goal");
//! assert_eq!(split_key("floe/robot1/cmd/goal"), Some(("robot1", "goal")));
//! let p = Provenance { publisher: 7, dropped: 3 };
//! assert_eq!(Provenance::from_bytes(&p.to_bytes()), Some(p));
//! assert_eq!(bridge_key(&ns), "floe/robot1/@bridge");
//! assert_eq!(split_key("floe/robot1/scan"), Some(("robot1", "scan")));
//! let e = encoding("floe::LaserScan::v1");
//! assert_eq!(e.to_string(), "application/octet-stream;floe::LaserScan::v1");
//! assert_eq!(type_name(&e).as_deref(), Some("floe::LaserScan::v1"));
//! ```

use shared_types::{Namespace, Topic};
use zenoh::bytes::Encoding;

/// The first chunk of every floe key.
pub const ROOT: &str = "floe";

/// Every bridge's description, in every namespace.
pub const EVERY_BRIDGE: &str = "floe/*/@bridge";

/// The key of `topic` in namespace `ns`: `floe/<ns>/<topic>`.
pub fn topic_key(ns: &Namespace, topic: Topic) -> String {
    format!("{ROOT}/{ns}/{topic}")
}

/// Where commands to namespace `ns` go: `floe/<ns>/cmd/<topic>` (goal, estop).
pub fn command_key(ns: &Namespace, topic: Topic) -> String {
    format!("{ROOT}/{ns}/cmd/{topic}")
}

/// Every topic of namespace `ns`: `floe/<ns>/*` (not the commands, one level deeper).
pub fn namespace_topics(ns: &Namespace) -> String {
    format!("{ROOT}/{ns}/*")
}

/// Where the bridge of namespace `ns` describes itself: `floe/<ns>/@bridge`.
pub fn bridge_key(ns: &Namespace) -> String {
    format!("{ROOT}/{ns}/@bridge")
}

/// The namespace and topic words of a key `floe/<ns>/<topic>` or `floe/<ns>/cmd/<topic>`.
pub fn split_key(key: &str) -> Option<(&str, &str)> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let (ns, topic) = rest.split_once('/')?;
    let topic = topic.strip_prefix("cmd/").unwrap_or(topic);
    (!topic.contains('/')).then_some((ns, topic))
}

/// Who sent a sample and what the bridge dropped before it: the attachment of every
/// exported sample, 24 bytes little-endian (the publisher's iceoryx2 id as u128, then u64).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Provenance {
    /// The id of the publisher that sent the sample in its namespace.
    pub publisher: u128,
    /// Samples of that publisher the bridge dropped on purpose since the one it sent
    /// before (the rate limit): not a loss.
    pub dropped: u64,
}

impl Provenance {
    /// The attachment's bytes.
    pub fn to_bytes(self) -> [u8; 24] {
        let mut b = [0; 24];
        b[..16].copy_from_slice(&self.publisher.to_le_bytes());
        b[16..].copy_from_slice(&self.dropped.to_le_bytes());
        b
    }

    /// Read from an attachment's bytes (exactly 24).
    pub fn from_bytes(b: &[u8]) -> Option<Self> {
        let b: &[u8; 24] = b.try_into().ok()?;
        let (id, dropped) = b.split_at(16);
        Some(Self {
            publisher: u128::from_le_bytes(id.try_into().ok()?),
            dropped: u64::from_le_bytes(dropped.try_into().ok()?),
        })
    }
}

/// The encoding of a sample of `type_name`.
pub fn encoding(type_name: &str) -> Encoding {
    Encoding::APPLICATION_OCTET_STREAM.with_schema(type_name)
}

/// The type name an encoding carries (its schema), if any.
pub fn type_name(encoding: &Encoding) -> Option<String> {
    let text = encoding.to_string();
    let (_, schema) = text.split_once(';')?;
    (!schema.is_empty()).then(|| schema.to_owned())
}

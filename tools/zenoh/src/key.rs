//! Where floe samples live in Zenoh: key expressions and encodings.
//!
//! A topic of namespace `ns` is the key `floe/<ns>/<topic>`; its payload is the sample's
//! bytes in floe's fixed layout (the `#[repr(C)]` struct, little-endian, see the README's
//! layout table), and its encoding is `application/octet-stream` with the versioned type
//! name as schema (`application/octet-stream;floe::LaserScan::v1`), so that a receiver
//! refuses a type or version it does not know. Each exporting bridge answers queries on
//! `floe/<ns>/@bridge` with what it exports (a verbatim chunk: no wildcard subscription to
//! `floe/<ns>/*` ever matches it).
//!
//! ```
//! use floe_zenoh::key::{bridge_key, encoding, topic_key, type_name, split_key};
//! use shared_types::{Namespace, Topic};
//!
//! let ns = Namespace::new("robot1").unwrap();
//! assert_eq!(topic_key(&ns, Topic::Scan), "floe/robot1/scan");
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

/// Every topic of namespace `ns`: `floe/<ns>/*`.
pub fn namespace_topics(ns: &Namespace) -> String {
    format!("{ROOT}/{ns}/*")
}

/// Where the bridge of namespace `ns` describes itself: `floe/<ns>/@bridge`.
pub fn bridge_key(ns: &Namespace) -> String {
    format!("{ROOT}/{ns}/@bridge")
}

/// The namespace and topic words of a key `floe/<ns>/<topic>`.
pub fn split_key(key: &str) -> Option<(&str, &str)> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let (ns, topic) = rest.split_once('/')?;
    (!topic.contains('/')).then_some((ns, topic))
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

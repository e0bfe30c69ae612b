//! What a bridge takes in from Zenoh, checked before it touches a stack.
//!
//! Every sample that arrives is checked for its type ([`check_type`]: the encoding names the
//! topic's floe type and version, the payload has exactly its size) and, for the command
//! topics, for its values ([`check_values`]: a goal's coordinates finite and within
//! +-1e6 m, or both NaN, which is "no goal"; an e-stop's `engaged` 0 or 1). An exporting
//! bridge imports only the command topics ([`IMPORTED`]) and at most `max_hz` of each a
//! second ([`ImportGate`]); an e-stop that engages always passes (stopping must never wait
//! for a rate limit), releases are rate-limited. Every refusal has a [`Refusal`] kind;
//! [`Refusals`] logs the first of each kind and counts the rest.
//!
//! ```
//! use floe_zenoh::check::{ImportGate, Refusal};
//! use shared_types::{EStop, Goal, Header, Pod, Topic};
//!
//! let mut gate = ImportGate::new(5.0);
//! let goal = Goal::at(Header::default(), 2.0, 1.0);
//! assert_eq!(gate.admit(Topic::Goal, Some("floe::Goal::v1"), goal.as_bytes(), 0), Ok(()));
//! // 0.1 s later: faster than 5 Hz
//! assert_eq!(gate.admit(Topic::Goal, Some("floe::Goal::v1"), goal.as_bytes(), 100_000_000),
//!     Err(Refusal::TooFast { max_hz: 5.0 }));
//! let nan = Goal::at(Header::default(), f64::NAN, 1.0);
//! assert_eq!(gate.admit(Topic::Goal, Some("floe::Goal::v1"), nan.as_bytes(), 1_000_000_000),
//!     Err(Refusal::NotFinite { field: "x" }));
//! assert!(matches!(gate.admit(Topic::Goal, Some("floe::Goal::v0"), goal.as_bytes(), 2_000_000_000),
//!     Err(Refusal::OtherVersion { .. })));
//! assert!(matches!(gate.admit(Topic::Scan, Some("floe::LaserScan::v1"), &[0; 1480], 0),
//!     Err(Refusal::NotImported(_))));
//! let stop = EStop::engage(Header::default());
//! assert_eq!(gate.admit(Topic::EStop, Some("floe::EStop::v1"), stop.as_bytes(), 0), Ok(()));
//! ```

use std::collections::BTreeMap;

use floe_runtime::control::MAX_GOAL_COORDINATE_M;
use shared_types::{EStop, Goal, Pod, Topic};

/// The topics an exporting bridge takes in: the commands people send a robot.
pub const IMPORTED: [Topic; 2] = [Topic::Goal, Topic::EStop];

/// Why a sample from Zenoh was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// The key names no floe topic.
    UnknownTopic(String),
    /// The topic is not one a bridge imports.
    NotImported(Topic),
    /// The encoding carries no type name.
    NoTypeName,
    /// The type name is not the topic's type.
    UnknownType {
        /// What the sample says it is.
        found: String,
        /// The topic's type.
        expected: &'static str,
    },
    /// The topic's type, another version of it.
    OtherVersion {
        /// What the sample says it is.
        found: String,
        /// The version this build has.
        expected: &'static str,
    },
    /// The payload is not one sample of the type.
    WrongSize {
        /// Bytes received.
        found: usize,
        /// The type's size.
        expected: usize,
    },
    /// A coordinate is NaN or infinite (a goal with both NaN is "no goal" and passes).
    NotFinite {
        /// The field.
        field: &'static str,
    },
    /// A value is beyond its range.
    OutOfRange {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// An integer field holds a value it cannot have.
    BadValue {
        /// The field.
        field: &'static str,
        /// Its value.
        value: u64,
    },
    /// Samples of the topic came faster than the rate limit.
    TooFast {
        /// The limit.
        max_hz: f64,
    },
    /// The bridge's queue of arrived samples was full (it was flooded).
    Backlog,
}

impl Refusal {
    /// A short name of the kind of refusal (one log line per kind, counts per kind).
    pub const fn kind(&self) -> &'static str {
        match self {
            Self::UnknownTopic(_) => "unknown-topic",
            Self::NotImported(_) => "not-imported",
            Self::NoTypeName => "no-type-name",
            Self::UnknownType { .. } => "unknown-type",
            Self::OtherVersion { .. } => "other-version",
            Self::WrongSize { .. } => "wrong-size",
            Self::NotFinite { .. } => "not-finite",
            Self::OutOfRange { .. } => "out-of-range",
            Self::BadValue { .. } => "bad-value",
            Self::TooFast { .. } => "too-fast",
            Self::Backlog => "backlog",
        }
    }
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::UnknownTopic(t) => write!(f, "{t:?} is no floe topic"),
            Self::NotImported(t) => write!(
                f,
                "topic {t} is not imported (only goal and estop are taken in)"
            ),
            Self::NoTypeName => f.write_str(
                "the encoding names no type (expected application/octet-stream;floe::<Type>::v<N>)",
            ),
            // `found` comes from the network: quoted, so it cannot span lines
            Self::UnknownType { found, expected } => {
                write!(f, "it is a {found:?}, the topic carries {expected}")
            }
            Self::OtherVersion { found, expected } => write!(
                f,
                "it is {found:?}, this build has {expected} (a peer built from another floe version)"
            ),
            Self::WrongSize { found, expected } => {
                write!(f, "it has {found} bytes, the type has {expected}")
            }
            Self::NotFinite { field } => write!(f, "{field} is not finite"),
            Self::OutOfRange { field, value } => write!(f, "{field} = {value} is out of range"),
            Self::BadValue { field, value } => write!(f, "{field} = {value} is not allowed"),
            Self::TooFast { max_hz } => write!(f, "more than {max_hz} a second"),
            Self::Backlog => f.write_str("the bridge's queue of arrived samples was full"),
        }
    }
}

/// The type and version part of a type name: `floe::Goal::v1` -> (`floe::Goal`, `v1`).
fn split_version(type_name: &str) -> (&str, &str) {
    type_name.rsplit_once("::").unwrap_or((type_name, ""))
}

/// Checks that a sample claiming `type_name` with `len` bytes is one of `topic`'s type.
pub fn check_type(topic: Topic, type_name: Option<&str>, len: usize) -> Result<(), Refusal> {
    let expected = topic.type_name();
    let found = type_name.ok_or(Refusal::NoTypeName)?;
    if found != expected {
        let (base, _) = split_version(found);
        return Err(if base == split_version(expected).0 {
            Refusal::OtherVersion {
                found: found.to_owned(),
                expected,
            }
        } else {
            Refusal::UnknownType {
                found: found.to_owned(),
                expected,
            }
        });
    }
    let size = topic.payload_size();
    if len != size {
        return Err(Refusal::WrongSize {
            found: len,
            expected: size,
        });
    }
    Ok(())
}

/// Checks the values of a command sample (goal, e-stop) of the right type and size; other
/// topics pass.
pub fn check_values(topic: Topic, bytes: &[u8]) -> Result<(), Refusal> {
    let wrong = || Refusal::WrongSize {
        found: bytes.len(),
        expected: topic.payload_size(),
    };
    match topic {
        Topic::Goal => {
            let goal = Goal::from_bytes(bytes).ok_or_else(wrong)?;
            if goal.is_clear() {
                return Ok(());
            }
            for (field, v) in [("x", goal.x), ("y", goal.y)] {
                if !v.is_finite() {
                    return Err(Refusal::NotFinite { field });
                }
                if v.abs() > MAX_GOAL_COORDINATE_M {
                    return Err(Refusal::OutOfRange { field, value: v });
                }
            }
            Ok(())
        }
        Topic::EStop => {
            let stop = EStop::from_bytes(bytes).ok_or_else(wrong)?;
            if stop.engaged > 1 {
                return Err(Refusal::BadValue {
                    field: "engaged",
                    value: u64::from(stop.engaged),
                });
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// The checks of an exporting bridge's imports: the allow-list, type, values and rate.
#[derive(Debug, Clone)]
pub struct ImportGate {
    max_hz: f64,
    last_ns: BTreeMap<Topic, u64>,
}

impl ImportGate {
    /// At most `max_hz` samples of each imported topic a second.
    pub fn new(max_hz: f64) -> Self {
        Self {
            max_hz,
            last_ns: BTreeMap::new(),
        }
    }

    /// Whether a sample of `topic` that says it is `type_name`, arriving at `now_ns`
    /// (monotonic), may be imported.
    pub fn admit(
        &mut self,
        topic: Topic,
        type_name: Option<&str>,
        bytes: &[u8],
        now_ns: u64,
    ) -> Result<(), Refusal> {
        if !IMPORTED.contains(&topic) {
            return Err(Refusal::NotImported(topic));
        }
        check_type(topic, type_name, bytes.len())?;
        check_values(topic, bytes)?;
        let engages =
            topic == Topic::EStop && EStop::from_bytes(bytes).is_some_and(|s| s.engaged == 1);
        if engages {
            // stopping never waits: not rate-limited, and not counted against releases
            return Ok(());
        }
        let period_ns = (1e9 / self.max_hz) as u64;
        let too_soon = self
            .last_ns
            .get(&topic)
            .is_some_and(|&last| now_ns.saturating_sub(last) < period_ns);
        if too_soon {
            return Err(Refusal::TooFast {
                max_hz: self.max_hz,
            });
        }
        self.last_ns.insert(topic, now_ns);
        Ok(())
    }
}

/// Refusals counted per kind; the first of each kind is logged.
#[derive(Debug, Clone, Default)]
pub struct Refusals {
    counts: BTreeMap<&'static str, u64>,
}

impl Refusals {
    /// Counts `why`; returns whether it is the first of its kind (to be logged).
    pub fn count(&mut self, why: &Refusal) -> bool {
        let n = self.counts.entry(why.kind()).or_default();
        *n += 1;
        *n == 1
    }

    /// Adds `n` refusals of `why`'s kind that were not seen one by one (a full queue);
    /// returns whether they are the first of their kind.
    pub fn count_many(&mut self, why: &Refusal, n: u64) -> bool {
        if n == 0 {
            return false;
        }
        let c = self.counts.entry(why.kind()).or_default();
        let first = *c == 0;
        *c += n;
        first
    }

    /// The counts per kind.
    pub fn counts(&self) -> &BTreeMap<&'static str, u64> {
        &self.counts
    }

    /// All refusals.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::Header;

    #[test]
    fn types_sizes_and_versions_are_told_apart() {
        assert_eq!(
            check_type(Topic::Scan, Some("floe::LaserScan::v1"), 1480),
            Ok(())
        );
        assert_eq!(
            check_type(Topic::Scan, None, 1480),
            Err(Refusal::NoTypeName)
        );
        assert_eq!(
            check_type(Topic::Scan, Some("floe::LaserScan::v1"), 1479),
            Err(Refusal::WrongSize {
                found: 1479,
                expected: 1480
            })
        );
        assert!(matches!(
            check_type(Topic::Scan, Some("floe::LaserScan::v2"), 1480),
            Err(Refusal::OtherVersion { .. })
        ));
        assert!(matches!(
            check_type(Topic::Scan, Some("floe::Goal::v1"), 40),
            Err(Refusal::UnknownType { .. })
        ));
        assert!(matches!(
            check_type(Topic::Odom, Some("std::String"), 64),
            Err(Refusal::UnknownType { .. })
        ));
        for t in Topic::all() {
            assert_eq!(
                check_type(*t, Some(t.type_name()), t.payload_size()),
                Ok(())
            );
        }
    }

    #[test]
    fn command_values_are_checked() {
        let h = Header::default();
        let ok = |g: Goal| check_values(Topic::Goal, g.as_bytes());
        assert_eq!(ok(Goal::at(h, 1.0, -2.0)), Ok(()));
        assert_eq!(ok(Goal::cleared(h)), Ok(()));
        assert_eq!(
            ok(Goal::at(h, 1.0, f64::INFINITY)),
            Err(Refusal::NotFinite { field: "y" })
        );
        assert!(matches!(
            ok(Goal::at(h, 2e6, 0.0)),
            Err(Refusal::OutOfRange { field: "x", .. })
        ));
        let mut stop = EStop::engage(h);
        assert_eq!(check_values(Topic::EStop, stop.as_bytes()), Ok(()));
        stop.engaged = 7;
        assert_eq!(
            check_values(Topic::EStop, stop.as_bytes()),
            Err(Refusal::BadValue {
                field: "engaged",
                value: 7
            })
        );
    }

    #[test]
    fn an_engaging_estop_is_never_rate_limited_a_release_is() {
        let mut gate = ImportGate::new(1.0);
        let on = EStop::engage(Header::default());
        let off = EStop::release(Header::default());
        let t = Some("floe::EStop::v1");
        assert_eq!(gate.admit(Topic::EStop, t, off.as_bytes(), 0), Ok(()));
        for i in 1..100 {
            assert_eq!(gate.admit(Topic::EStop, t, on.as_bytes(), i), Ok(()));
        }
        assert_eq!(
            gate.admit(Topic::EStop, t, off.as_bytes(), 100),
            Err(Refusal::TooFast { max_hz: 1.0 })
        );
        assert_eq!(
            gate.admit(Topic::EStop, t, off.as_bytes(), 1_000_000_000),
            Ok(())
        );
        let mut r = Refusals::default();
        assert!(r.count(&Refusal::Backlog));
        assert!(!r.count(&Refusal::Backlog));
        assert!(!r.count_many(&Refusal::Backlog, 3));
        assert_eq!(r.total(), 5);
    }
}

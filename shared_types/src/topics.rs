//! Where samples travel: the [`Namespace`] that isolates one stack from another, the closed set
//! of [`Topic`]s, and [`TopicSample`], which ties each sample type to its topic.
//!
//! Every topic lives in the iceoryx2 service `floe/<namespace>/<topic>` (a publish-subscribe
//! service plus an event service of the same name for wake-ups). Two stacks, or two parallel
//! tests, with different namespaces never see each other's samples.
//!
//! ```
//! use shared_types::{LaserScan, Namespace, Topic, TopicSample};
//!
//! let ns: Namespace = "robot-1".parse().unwrap();
//! assert_eq!(Topic::Scan.service_name(&ns), "floe/robot-1/scan");
//! assert_eq!(LaserScan::TOPIC, Some(Topic::Scan));
//! assert_eq!(Topic::Scan.type_name(), "floe::LaserScan::v1");
//! assert_eq!("wheel_cmd".parse::<Topic>(), Ok(Topic::WheelCommand));
//!
//! assert!(Namespace::new("no spaces").unwrap_err().to_string().contains("' '"));
//! ```

use core::fmt;
use core::str::FromStr;

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

use crate::drive::{EStop, WheelCommand, WheelTicks};
use crate::episode::EpisodeStatus;
use crate::grid::OccupancyGrid;
use crate::header::Header;
use crate::people::People;
use crate::policy::{Action, TrajectoryOccupancy};
use crate::pose::{Goal, Pose2D};
use crate::qos::Qos;
use crate::scan::LaserScan;

/// Longest namespace, in bytes.
pub const NAMESPACE_MAX_LEN: usize = 64;

/// The validated name of one floe stack: 1 to 64 ASCII letters, digits, `-` or `_`.
///
/// A fixed-capacity value (no heap), so it is `Copy` and cheap to put into errors.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Namespace {
    len: u8,
    bytes: [u8; NAMESPACE_MAX_LEN],
}

/// Where a rejected namespace came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NamespaceOrigin {
    /// Passed in directly (e.g. `--ns`).
    Given,
    /// Read from the environment variable [`Namespace::ENV`].
    Env,
}

impl fmt::Display for NamespaceOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NamespaceOrigin::Given => Ok(()),
            NamespaceOrigin::Env => write!(f, " (from ${})", Namespace::ENV),
        }
    }
}

/// What is wrong with a rejected namespace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NamespaceProblem {
    /// The name is empty.
    Empty,
    /// The name has more than [`NAMESPACE_MAX_LEN`] bytes.
    TooLong(usize),
    /// The name contains a character other than ASCII letters, digits, `-` and `_`.
    InvalidChar {
        /// The offending character.
        ch: char,
        /// Its byte offset.
        at: usize,
    },
    /// The environment variable is not valid Unicode.
    NotUnicode,
}

impl fmt::Display for NamespaceProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NamespaceProblem::Empty => f.write_str("it is empty"),
            NamespaceProblem::TooLong(n) => {
                write!(
                    f,
                    "it has {n} characters, at most {NAMESPACE_MAX_LEN} are allowed"
                )
            }
            NamespaceProblem::InvalidChar { ch, at } => {
                write!(f, "character {ch:?} at position {at} is not allowed")
            }
            NamespaceProblem::NotUnicode => f.write_str("it is not valid Unicode"),
        }
    }
}

/// A namespace was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "invalid namespace {value:?}{origin}: {problem} (use 1 to {NAMESPACE_MAX_LEN} ASCII letters, digits, '-' or '_')"
)]
pub struct NamespaceError {
    /// The rejected text (lossy if it was not Unicode).
    pub value: String,
    /// Where it came from.
    pub origin: NamespaceOrigin,
    /// What is wrong with it.
    pub problem: NamespaceProblem,
}

impl Namespace {
    /// The environment variable consulted by [`Namespace::from_arg_or_env()`].
    pub const ENV: &'static str = "FLOE_NS";
    /// The namespace used when neither an argument nor [`Namespace::ENV`] gives one.
    pub const DEFAULT: &'static str = "default";

    /// Validates `name`.
    pub fn new(name: &str) -> Result<Self, NamespaceError> {
        Self::validate(name, NamespaceOrigin::Given)
    }

    /// The namespace from a command-line argument if given, else from `$FLOE_NS` if set, else
    /// `"default"`.
    pub fn from_arg_or_env(arg: Option<&str>) -> Result<Self, NamespaceError> {
        if let Some(arg) = arg {
            return Self::new(arg);
        }
        match std::env::var_os(Self::ENV) {
            None => Ok(Self::default()),
            Some(v) => match v.to_str() {
                Some(s) => Self::validate(s, NamespaceOrigin::Env),
                None => Err(NamespaceError {
                    value: v.to_string_lossy().into_owned(),
                    origin: NamespaceOrigin::Env,
                    problem: NamespaceProblem::NotUnicode,
                }),
            },
        }
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        // Only ASCII bytes are ever stored, so this cannot fail.
        core::str::from_utf8(&self.bytes[..usize::from(self.len)]).unwrap_or("")
    }

    fn validate(name: &str, origin: NamespaceOrigin) -> Result<Self, NamespaceError> {
        let fail = |problem| {
            Err(NamespaceError {
                value: name.to_owned(),
                origin,
                problem,
            })
        };
        if name.is_empty() {
            return fail(NamespaceProblem::Empty);
        }
        if let Some((at, ch)) = name
            .char_indices()
            .find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '-' || *c == '_'))
        {
            return fail(NamespaceProblem::InvalidChar { ch, at });
        }
        if name.len() > NAMESPACE_MAX_LEN {
            return fail(NamespaceProblem::TooLong(name.len()));
        }
        let mut bytes = [0; NAMESPACE_MAX_LEN];
        bytes[..name.len()].copy_from_slice(name.as_bytes());
        Ok(Self {
            len: name.len() as u8,
            bytes,
        })
    }
}

impl Default for Namespace {
    fn default() -> Self {
        match Self::new(Self::DEFAULT) {
            Ok(ns) => ns,
            Err(_) => unreachable!("the default namespace is valid"),
        }
    }
}

impl FromStr for Namespace {
    type Err = NamespaceError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::new(s)
    }
}

impl fmt::Display for Namespace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl fmt::Debug for Namespace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Namespace({:?})", self.as_str())
    }
}

/// The topic table: every topic of a floe stack, with its name, sample type, QoS and
/// whether it is a control input. Everything that lists topics is generated from it: the
/// [`Topic`] enum, [`Topic::all()`], [`Topic::name()`], [`Topic::visit()`] (and with the
/// `serde` feature [`Topic::visit_wire()`]), [`qos()`](crate::qos()) and
/// [`Topic::is_control_input()`].
///
/// QoS columns: `qos(subscriber buffer, history, publishers, the stack's own subscribers)`;
/// [`TAPS`](crate::TAPS) subscriber slots are added for inspectors (see [`mod@crate::qos`] for the
/// rules, the comment of each row for the reason).
macro_rules! topic_table {
    ($(
        $(#[$doc:meta])*
        $variant:ident = $name:literal: $sample:ty,
            qos($buffer:literal, $history:literal, $publishers:literal, $consumers:literal),
            control_input: $control:literal,
            why: $why:literal;
    )*) => {
        /// Every topic of a floe stack: the topic table.
        ///
        /// | topic | sample | subscriber buffer | history | publishers | subscribers | control input | why |
        /// |---|---|---|---|---|---|---|---|
        $(
            #[doc = concat!(
                "| `", $name, "` | [`", stringify!($sample), "`] | ", stringify!($buffer), " | ",
                stringify!($history), " | ", stringify!($publishers), " | ", stringify!($consumers),
                " + 8 | ", stringify!($control), " | ", $why, " |"
            )]
        )*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Topic {
            $($(#[$doc])* $variant,)*
        }

        impl Topic {
            const ALL: [Topic; [$($name),*].len()] = [$(Topic::$variant),*];

            /// The topic's name, the last element of its service name.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Topic::$variant => $name,)*
                }
            }

            /// The QoS of the topic's services (see [`mod@crate::qos`]).
            pub const fn qos(self) -> Qos {
                match self {
                    $(Topic::$variant => Qos::new($buffer, $history, $publishers, $consumers),)*
                }
            }

            /// Whether the topic is a control input: commands that people and tools
            /// outside the stack send into it (the goal, the e-stop), several parties may
            /// publish on it, and a late-starting process must see the last command.
            pub const fn is_control_input(self) -> bool {
                match self {
                    $(Topic::$variant => $control,)*
                }
            }

            /// Runs `visitor` with the sample type of this topic, for code that picks the
            /// topic at run time (an inspector tapping `floe topic echo scan`).
            pub fn visit<V: TopicVisitor>(self, visitor: V) -> V::Output {
                match self {
                    $(Topic::$variant => visitor.visit::<$sample>(self),)*
                }
            }

            /// Like [`Topic::visit()`], with the sample type's JSON form
            /// ([`WireSample`]).
            #[cfg(feature = "wire")]
            pub fn visit_wire<V: WireVisitor>(self, visitor: V) -> V::Output {
                match self {
                    $(Topic::$variant => visitor.visit::<$sample>(self),)*
                }
            }
        }
    };
}

topic_table! {
    /// [`LaserScan`], from `floe-sim`.
    Scan = "scan": LaserScan, qos(4, 0, 2, 2), control_input: false,
        why: "slam, policy; realtime consumers want the newest, 4 rides out a hiccup";
    /// [`WheelTicks`], from `floe-sim`.
    WheelTicks = "wheel_ticks": WheelTicks, qos(4, 0, 2, 1), control_input: false,
        why: "drive; counts are cumulative, a lost sample loses nothing";
    /// [`Pose2D`], the simulator's true pose, from `floe-sim`.
    GroundTruth = "ground_truth": Pose2D, qos(4, 0, 2, 2), control_input: false,
        why: "evaluator, viz";
    /// [`People`], the simulator's walking people (ground truth), from `floe-sim`.
    People = "people": People, qos(4, 0, 2, 2), control_input: false,
        why: "viz, the live view; ground truth, simulator only";
    /// [`EpisodeStatus`], from `floe-sim`.
    Episode = "episode": EpisodeStatus, qos(8, 1, 2, 2), control_input: false,
        why: "supervisor, evaluator; terminal states must not be overwritten by a slow reader, late joiners see the current episode";
    /// [`OccupancyGrid`], from `floe-slam`.
    Grid = "grid": OccupancyGrid, qos(2, 1, 2, 2), control_input: false,
        why: "viz, `floe map`; 64 KiB, only the newest matters, late viewers get the current map";
    /// [`TrajectoryOccupancy`], from `floe-slam`.
    TrajectoryOccupancy = "trajectory_occupancy": TrajectoryOccupancy, qos(4, 0, 2, 1), control_input: false,
        why: "policy";
    /// [`Pose2D`], the SLAM estimate, from `floe-slam`.
    PoseEstimate = "pose_estimate": Pose2D, qos(4, 0, 2, 1), control_input: false,
        why: "policy";
    /// [`Pose2D`], wheel odometry, from `floe-drive`.
    Odom = "odom": Pose2D, qos(4, 0, 2, 2), control_input: false,
        why: "slam, policy";
    /// [`Goal`], from the supervisor, a scenario or a user.
    Goal = "goal": Goal, qos(4, 1, 4, 2), control_input: true,
        why: "policy, slam; set by supervisor, scenario, CLI or viz; late joiners must know the goal";
    /// [`Action`], from `floe-policy`.
    Action = "action": Action, qos(4, 0, 2, 1), control_input: false,
        why: "drive";
    /// [`WheelCommand`], from `floe-drive`.
    WheelCommand = "wheel_cmd": WheelCommand, qos(4, 0, 2, 1), control_input: false,
        why: "sim";
    /// [`EStop`], from anyone who may stop the robot.
    EStop = "estop": EStop, qos(8, 1, 4, 1), control_input: true,
        why: "drive; several sources (CLI, supervisor, viz); engage and release both matter; a restarted drive must see a latched stop";
}

/// A topic name that is not one of [`Topic::all()`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownTopic(pub String);

impl fmt::Display for UnknownTopic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown topic {:?} (known: ", self.0)?;
        for (i, t) in Topic::all().iter().enumerate() {
            let sep = if i == 0 { "" } else { ", " };
            write!(f, "{sep}{t}")?;
        }
        f.write_str(")")
    }
}

impl std::error::Error for UnknownTopic {}

/// Generic code run for the sample type of a topic chosen at run time; see [`Topic::visit()`].
pub trait TopicVisitor {
    /// What the visit returns.
    type Output;
    /// Called with `T` = the sample type of `topic`.
    fn visit<T: TopicSample>(self, topic: Topic) -> Self::Output;
}

/// A sample type with its JSON form (feature `wire`): `serde` derives and a derived JSON
/// Schema (see [`crate::wire`]). Every sample type of the topic table is one.
#[cfg(feature = "wire")]
pub trait WireSample:
    TopicSample + serde::Serialize + serde::de::DeserializeOwned + schemars::JsonSchema
{
}

#[cfg(feature = "wire")]
impl<T> WireSample for T where
    T: TopicSample + serde::Serialize + serde::de::DeserializeOwned + schemars::JsonSchema
{
}

/// Generic code run for the sample type of a topic chosen at run time, with its JSON form;
/// see [`Topic::visit_wire()`] (feature `wire`).
#[cfg(feature = "wire")]
pub trait WireVisitor {
    /// What the visit returns.
    type Output;
    /// Called with `T` = the sample type of `topic`.
    fn visit<T: WireSample>(self, topic: Topic) -> Self::Output;
}

impl Topic {
    /// All topics.
    pub const fn all() -> &'static [Topic] {
        &Self::ALL
    }

    /// The iceoryx2 type name of the topic's sample type (e.g. `floe::LaserScan::v1`).
    pub fn type_name(self) -> &'static str {
        struct TypeName;
        impl TopicVisitor for TypeName {
            type Output = &'static str;
            fn visit<T: TopicSample>(self, _: Topic) -> &'static str {
                T::TYPE_NAME
            }
        }
        self.visit(TypeName)
    }

    /// Size of the topic's sample type in bytes.
    pub fn payload_size(self) -> usize {
        struct Size;
        impl TopicVisitor for Size {
            type Output = usize;
            fn visit<T: TopicSample>(self, _: Topic) -> usize {
                size_of::<T>()
            }
        }
        self.visit(Size)
    }

    /// The iceoryx2 service name, `floe/<ns>/<topic>`.
    pub fn service_name(self, ns: &Namespace) -> String {
        ServicePath {
            ns: *ns,
            topic: self,
        }
        .to_string()
    }
}

impl fmt::Display for Topic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Topic {
    type Err = UnknownTopic;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .iter()
            .copied()
            .find(|t| t.name() == s)
            .ok_or_else(|| UnknownTopic(s.to_owned()))
    }
}

/// One topic in one namespace: the iceoryx2 service `floe/<ns>/<topic>`. `Copy`, no heap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ServicePath {
    /// The stack.
    pub ns: Namespace,
    /// The topic.
    pub topic: Topic,
}

impl fmt::Display for ServicePath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "floe/{}/{}", self.ns, self.topic)
    }
}

/// A floe sample type: `#[repr(C)]`, plain numbers and fixed arrays without padding (so
/// [`Pod`](crate::Pod): its bytes are its wire form), starting with a [`Header`], with an
/// explicit, versioned iceoryx2 type name.
pub trait TopicSample:
    fmt::Debug + Copy + Default + ZeroCopySend + PlacementDefault + crate::Pod + Send + 'static
{
    /// The iceoryx2 type name; equal to the `#[type_name]` of the `ZeroCopySend` derive.
    const TYPE_NAME: &'static str;
    /// The topic the type travels on, or `None` if it serves several ([`Pose2D`]); such types
    /// are opened with an explicit topic.
    const TOPIC: Option<Topic>;
    /// The common header.
    fn header(&self) -> &Header;
    /// The common header, mutable.
    fn header_mut(&mut self) -> &mut Header;
}

macro_rules! topic_sample {
    ($ty:ty, $name:literal, $topic:expr) => {
        impl TopicSample for $ty {
            const TYPE_NAME: &'static str = $name;
            const TOPIC: Option<Topic> = $topic;
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        }
    };
}

topic_sample!(LaserScan, "floe::LaserScan::v1", Some(Topic::Scan));
topic_sample!(WheelTicks, "floe::WheelTicks::v1", Some(Topic::WheelTicks));
topic_sample!(Pose2D, "floe::Pose2D::v1", None);
topic_sample!(
    EpisodeStatus,
    "floe::EpisodeStatus::v1",
    Some(Topic::Episode)
);
topic_sample!(OccupancyGrid, "floe::OccupancyGrid::v1", Some(Topic::Grid));
topic_sample!(
    TrajectoryOccupancy,
    "floe::TrajectoryOccupancy::v1",
    Some(Topic::TrajectoryOccupancy)
);
topic_sample!(Goal, "floe::Goal::v1", Some(Topic::Goal));
topic_sample!(People, "floe::People::v1", Some(Topic::People));
topic_sample!(Action, "floe::Action::v1", Some(Topic::Action));
topic_sample!(
    WheelCommand,
    "floe::WheelCommand::v1",
    Some(Topic::WheelCommand)
);
topic_sample!(EStop, "floe::EStop::v1", Some(Topic::EStop));

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back() {
        for t in Topic::all() {
            assert_eq!(t.name().parse::<Topic>(), Ok(*t));
        }
        assert_eq!(Topic::all().len(), 13);
        let control: Vec<Topic> = Topic::all()
            .iter()
            .copied()
            .filter(|t| t.is_control_input())
            .collect();
        assert_eq!(control, [Topic::Goal, Topic::EStop]);
        let err = "lidar".parse::<Topic>().unwrap_err().to_string();
        assert!(
            err.contains("\"lidar\"") && err.contains("wheel_cmd"),
            "{err}"
        );
    }

    #[test]
    fn type_names_match_the_derive() {
        struct Check;
        impl TopicVisitor for Check {
            type Output = ();
            fn visit<T: TopicSample>(self, topic: Topic) {
                // SAFETY: `type_name` is only `unsafe` because iceoryx2 trusts it for type
                // compatibility; reading it has no precondition.
                let derived = unsafe { <T as ZeroCopySend>::type_name() };
                assert_eq!(derived, T::TYPE_NAME, "{topic}");
                assert!(T::TYPE_NAME.starts_with("floe::") && T::TYPE_NAME.contains("::v"));
                assert!(T::TOPIC.is_none_or(|t| t == topic), "{topic}");
                assert_eq!(align_of::<T>(), 8);
            }
        }
        for t in Topic::all() {
            t.visit(Check);
        }
        assert_eq!(Topic::Grid.payload_size(), 56 + 256 * 256);
    }

    #[test]
    fn namespace_validation_is_clear() {
        assert_eq!(Namespace::new("a-B_9").unwrap().as_str(), "a-B_9");
        assert_eq!(Namespace::new(&"x".repeat(64)).unwrap().as_str().len(), 64);
        assert_eq!(Namespace::default().as_str(), "default");

        let cases: [(&str, &str); 5] = [
            ("", "it is empty"),
            ("a b", "character ' ' at position 1"),
            ("ns/2", "character '/' at position 2"),
            ("grüße", "character 'ü' at position 2"),
            (&"y".repeat(65), "it has 65 characters, at most 64"),
        ];
        for (bad, why) in cases {
            let msg = Namespace::new(bad).unwrap_err().to_string();
            assert!(msg.starts_with("invalid namespace "), "{msg}");
            assert!(msg.contains(why), "{bad:?}: {msg}");
            assert!(msg.contains("ASCII letters, digits, '-' or '_'"), "{msg}");
        }
        assert_eq!(
            Namespace::from_arg_or_env(Some("given")).unwrap().as_str(),
            "given"
        );
        assert!(Namespace::from_arg_or_env(Some("bad ns")).is_err());
    }
}

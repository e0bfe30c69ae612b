//! One conversion from floe's samples to Foxglove's messages: `floe record` writes what it
//! gives into an MCAP file and `floe view` sends the same messages live, so a recording and
//! the live view look the same.
//!
//! A [`Converter`] takes the samples of a namespace as they arrive and hands out
//! [`Message`]s: one per sample on the topic's own channel ([`crate::message_json_at`]), and
//! derived ones that need several topics:
//!
//! - `/tf` (`foxglove.FrameTransform`): the frame tree `map` -> `odom` -> `base_link` ->
//!   `laser`. `odom` -> `base_link` is the odometry, `map` -> `odom` the pose estimate's
//!   correction of it (the estimate composed with the inverse of the latest odometry), and
//!   `base_link` -> `laser` the sensor's mounting (floe's LIDAR sits at the robot's centre),
//!   sent with every odometry sample so that a viewer that joins late gets it too.
//! - `/scene` (`foxglove.SceneUpdate`): the robot's footprint, the goal region, and the five
//!   candidate trajectories coloured by their Priority/Support occupancy with the chosen one
//!   highlighted (at each decision); in the simulator also the walking people (the `people`
//!   topic's ground truth) as standing cylinders.
//!
//! Times: floe's stamps are CLOCK_MONOTONIC nanoseconds; every Foxglove `timestamp` and every
//! log time is the wall-clock time of that stamp ([`WallClock`]: the offset taken once per
//! run), and the raw stamp stays in the message's `floe_header`.
//!
//! ```
//! use floe_bag::convert::{Channel, Converter, SceneGeometry, WallClock};
//! use shared_types::{Goal, Header, Topic};
//!
//! let clock = WallClock::from_offset(1_000);
//! let mut conv = Converter::new(clock, SceneGeometry::default());
//! let goal = Goal::at(Header::at(5), 2.0, 1.0);
//! let mut out = Vec::new();
//! conv.convert(Topic::Goal, &goal, &mut |m| out.push(m));
//! assert_eq!(out[0].channel, Channel::Topic(Topic::Goal));
//! assert_eq!(out[0].log_time, 1_005);
//! assert_eq!(out[1].channel, Channel::Scene); // the goal region
//! assert_eq!(out[1].json["entities"][0]["id"], "goal");
//! ```

use std::any::Any;
use std::collections::BTreeMap;
use std::time::{SystemTime, UNIX_EPOCH};

use serde::Serialize;
use serde_json::Value;
use shared_types::{
    ACTIONS, Action, Goal, Namespace, People, Pose2D, Topic, TrajectoryOccupancy, monotonic_ns,
};
use sim::scenario::Scenario;
use sim::trajectory::{HORIZON_S, Trajectories};

use crate::foxglove::{
    self, Color, CubePrimitive, CylinderPrimitive, FrameTransform, KeyValuePair, LinePrimitive,
    Pose, SceneEntity, SceneEntityDeletion, SceneUpdate, TextPrimitive, Vector3,
};
use crate::{ChannelSpec, foxglove_json_schema, message_json_at, to_value};

/// The fixed world frame: the map SLAM-lite builds (the simulator's world frame).
pub const MAP_FRAME: &str = "map";
/// The odometry frame (the start pose's, drifting with the wheel odometry).
pub const ODOM_FRAME: &str = "odom";
/// The robot's body frame.
pub const BASE_FRAME: &str = "base_link";
/// The LIDAR's frame.
pub const LASER_FRAME: &str = "laser";

/// The wall clock of a run: monotonic stamps plus the offset of CLOCK_REALTIME against
/// CLOCK_MONOTONIC, taken once (so that a clock step during the run does not reorder
/// messages).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WallClock {
    unix_at_monotonic_zero_ns: u64,
}

impl WallClock {
    /// Stamps as they are (Foxglove then shows 1970 plus the time since boot).
    pub const MONOTONIC: Self = Self::from_offset(0);

    /// The offset now.
    pub fn now() -> Self {
        let unix = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        Self::from_offset(unix.saturating_sub(monotonic_ns()))
    }

    /// A clock whose monotonic zero was `unix_at_monotonic_zero_ns` after the Unix epoch.
    pub const fn from_offset(unix_at_monotonic_zero_ns: u64) -> Self {
        Self {
            unix_at_monotonic_zero_ns,
        }
    }

    /// The wall-clock time of the monotonic zero, nanoseconds since the Unix epoch.
    pub const fn offset_ns(self) -> u64 {
        self.unix_at_monotonic_zero_ns
    }

    /// The wall-clock time of a monotonic stamp, nanoseconds since the Unix epoch.
    pub const fn wall_ns(self, stamp_ns: u64) -> u64 {
        stamp_ns.saturating_add(self.unix_at_monotonic_zero_ns)
    }

    /// [`WallClock::wall_ns`] as Foxglove's `time`.
    pub const fn time(self, stamp_ns: u64) -> foxglove::Time {
        foxglove::Time::from_ns(self.wall_ns(stamp_ns))
    }
}

/// Where a converted message goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Channel {
    /// The topic's own channel, `/<topic>`.
    Topic(Topic),
    /// The frame tree, `/tf`.
    Tf,
    /// The scene, `/scene`.
    Scene,
}

impl Channel {
    /// The channel's name (the MCAP topic, the Foxglove channel topic).
    pub fn name(self) -> String {
        match self {
            Channel::Topic(t) => format!("/{}", t.name()),
            Channel::Tf => crate::TF_TOPIC.to_owned(),
            Channel::Scene => SCENE_TOPIC.to_owned(),
        }
    }

    /// The channel's name, schema and metadata for namespace `ns`.
    pub fn spec(self, ns: &Namespace) -> ChannelSpec {
        match self {
            Channel::Topic(t) => crate::channel_spec(t, ns),
            Channel::Tf => derived_spec(self, "foxglove.FrameTransform"),
            Channel::Scene => derived_spec(self, "foxglove.SceneUpdate"),
        }
    }
}

/// The channel of the scene.
pub const SCENE_TOPIC: &str = "/scene";

fn derived_spec(channel: Channel, schema_name: &str) -> ChannelSpec {
    ChannelSpec {
        mcap_topic: channel.name(),
        schema_name: schema_name.to_owned(),
        schema: foxglove_json_schema(schema_name),
        metadata: BTreeMap::new(),
    }
}

/// The derived channels that converting `topics` feeds: `/tf` from the odometry or the pose
/// estimate, `/scene` from the decisions or the goal.
pub fn derived_channels(topics: &[Topic]) -> Vec<Channel> {
    let mut v = Vec::new();
    if topics.contains(&Topic::Odom) || topics.contains(&Topic::PoseEstimate) {
        v.push(Channel::Tf);
    }
    if [Topic::Action, Topic::Goal, Topic::People]
        .iter()
        .any(|t| topics.contains(t))
    {
        v.push(Channel::Scene);
    }
    v
}

/// What the scene needs that no sample carries: the robot's size, the goal tolerance and the
/// candidate trajectories (in the robot's frame).
#[derive(Debug, Clone)]
pub struct SceneGeometry {
    /// Body length along x, metres.
    pub robot_length: f64,
    /// Body width along y, metres.
    pub robot_width: f64,
    /// Radius of the goal region, metres.
    pub goal_tolerance: f64,
    /// The candidate trajectories, as SLAM-lite samples them.
    pub trajectories: Trajectories,
}

impl SceneGeometry {
    /// The geometry of `scenario`'s robot and goal.
    pub fn of(scenario: &Scenario) -> Self {
        Self {
            robot_length: f64::from(scenario.robot.length),
            robot_width: f64::from(scenario.robot.width),
            goal_tolerance: f64::from(scenario.goal_tolerance),
            ..Self::default()
        }
    }
}

impl Default for SceneGeometry {
    /// The paper's robot and a 0.35 m goal tolerance.
    fn default() -> Self {
        let robot = sim::robot::RobotParams::default();
        Self {
            robot_length: f64::from(robot.length),
            robot_width: f64::from(robot.width),
            goal_tolerance: 0.35,
            trajectories: Trajectories::new(HORIZON_S, 0.1),
        }
    }
}

/// One converted message.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// Where it goes.
    pub channel: Channel,
    /// Its log time: the wall-clock time of the sample's stamp, nanoseconds since the epoch.
    pub log_time: u64,
    /// The sample's sequence number (low 32 bits).
    pub sequence: u32,
    /// The JSON message.
    pub json: Value,
}

/// The converter of one run: the clock, the scene's geometry, and the latest samples the
/// derived messages combine.
#[derive(Debug, Clone)]
pub struct Converter {
    clock: WallClock,
    geometry: SceneGeometry,
    odom: Option<Pose2D>,
    occupancy: Option<TrajectoryOccupancy>,
    goal: Option<Goal>,
}

impl Converter {
    /// A converter on `clock` drawing the scene with `geometry`.
    pub fn new(clock: WallClock, geometry: SceneGeometry) -> Self {
        Self {
            clock,
            geometry,
            odom: None,
            occupancy: None,
            goal: None,
        }
    }

    /// The clock.
    pub fn clock(&self) -> WallClock {
        self.clock
    }

    /// Converts one sample of `topic` (`sample` is the topic's sample type; anything else is
    /// ignored) and hands every resulting message to `out`: the sample's own first.
    pub fn convert(&mut self, topic: Topic, sample: &dyn Any, out: &mut dyn FnMut(Message)) {
        self.convert_wanted(topic, sample, &|_| true, out);
    }

    /// [`Converter::convert`], building only the messages of the channels `wanted` picks (a
    /// live view skips the channels nobody subscribed to); the state that derived messages
    /// combine is kept either way.
    pub fn convert_wanted(
        &mut self,
        topic: Topic,
        sample: &dyn Any,
        wanted: &dyn Fn(Channel) -> bool,
        out: &mut dyn FnMut(Message),
    ) {
        let Some(header) = crate::sample_header(topic, sample) else {
            return;
        };
        let (stamp, sequence) = (header.stamp_ns, header.seq as u32);
        let log_time = self.clock.wall_ns(stamp);
        let mut emit = |channel, json: &dyn Fn() -> Value| {
            if wanted(channel) {
                out(Message {
                    channel,
                    log_time,
                    sequence,
                    json: json(),
                })
            }
        };
        let clock = self.clock;
        emit(Channel::Topic(topic), &|| {
            message_json_at(topic, sample, clock).unwrap_or(Value::Null)
        });
        match topic {
            Topic::Odom => {
                if let Some(p) = sample.downcast_ref::<Pose2D>() {
                    self.odom = Some(*p);
                    emit(Channel::Tf, &|| {
                        self.transform(stamp, ODOM_FRAME, BASE_FRAME, pose_of(p))
                    });
                    emit(Channel::Tf, &|| {
                        self.transform(stamp, BASE_FRAME, LASER_FRAME, (0.0, 0.0, 0.0))
                    });
                }
            }
            Topic::PoseEstimate => {
                if let Some(p) = sample.downcast_ref::<Pose2D>() {
                    let correction = map_to_odom(pose_of(p), self.odom.as_ref().map(pose_of));
                    emit(Channel::Tf, &|| {
                        self.transform(stamp, MAP_FRAME, ODOM_FRAME, correction)
                    });
                    if self.odom.is_none() {
                        // no odometry: the estimate places the robot directly
                        emit(Channel::Tf, &|| {
                            self.transform(stamp, ODOM_FRAME, BASE_FRAME, pose_of(p))
                        });
                    }
                }
            }
            Topic::TrajectoryOccupancy => {
                if let Some(o) = sample.downcast_ref::<TrajectoryOccupancy>() {
                    self.occupancy = Some(*o);
                }
            }
            Topic::Action => {
                if let Some(a) = sample.downcast_ref::<Action>() {
                    emit(Channel::Scene, &|| to_value(&self.decision_scene(a)));
                }
            }
            Topic::People => {
                if let Some(p) = sample.downcast_ref::<People>() {
                    emit(Channel::Scene, &|| to_value(&self.people_scene(p)));
                }
            }
            Topic::Goal => {
                if let Some(g) = sample.downcast_ref::<Goal>() {
                    self.goal = Some(*g);
                    emit(Channel::Scene, &|| to_value(&self.goal_scene(stamp)));
                }
            }
            _ => {}
        }
    }

    fn transform(
        &self,
        stamp: u64,
        parent: &'static str,
        child: &'static str,
        (x, y, theta): (f64, f64, f64),
    ) -> Value {
        let pose = Pose::planar(x, y, theta);
        to_value(&FrameTransform {
            timestamp: self.clock.time(stamp),
            parent_frame_id: parent,
            child_frame_id: child,
            translation: pose.position,
            rotation: pose.orientation,
        })
    }

    /// The goal region, or its deletion once the goal is cleared.
    fn goal_scene(&self, stamp: u64) -> SceneUpdate {
        let time = self.clock.time(stamp);
        match self.goal.filter(|g| g.is_target()) {
            Some(g) => SceneUpdate {
                deletions: Vec::new(),
                entities: vec![self.goal_entity(time, &g)],
            },
            None => SceneUpdate {
                deletions: vec![SceneEntityDeletion {
                    timestamp: time,
                    deletion_type: 0,
                    id: "goal".into(),
                }],
                entities: Vec::new(),
            },
        }
    }

    /// The walking people (the simulator's ground truth): standing cylinders, world frame.
    fn people_scene(&self, p: &People) -> SceneUpdate {
        let time = self.clock.time(p.header.stamp_ns);
        let mut e = SceneEntity::new(time, MAP_FRAME, "people");
        e.frame_locked = false;
        for person in p.shown() {
            let mut pose = Pose::planar(f64::from(person.x), f64::from(person.y), 0.0);
            pose.position.z = PERSON_HEIGHT / 2.0;
            let d = 2.0 * f64::from(person.radius);
            e.cylinders.push(CylinderPrimitive {
                pose,
                size: Vector3 {
                    x: d,
                    y: d,
                    z: PERSON_HEIGHT,
                },
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: PERSON_COLOR,
            });
        }
        e.metadata.push(KeyValuePair {
            key: "people".into(),
            value: p.count.to_string(),
        });
        SceneUpdate {
            deletions: Vec::new(),
            entities: vec![e],
        }
    }

    fn goal_entity(&self, time: foxglove::Time, g: &Goal) -> SceneEntity {
        let mut e = SceneEntity::new(time, MAP_FRAME, "goal");
        e.frame_locked = false;
        let d = 2.0 * self.geometry.goal_tolerance;
        e.cylinders.push(CylinderPrimitive {
            pose: Pose::planar(g.x, g.y, 0.0),
            size: Vector3 {
                x: d,
                y: d,
                z: 0.02,
            },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: GOAL_COLOR,
        });
        e.texts.push(text(
            Pose::planar(g.x, g.y, 0.0),
            format!("goal ({:.2}, {:.2})", g.x, g.y),
        ));
        e
    }

    /// The robot and its five candidate trajectories at decision `a` (with the goal region
    /// again, for a viewer that joined after the goal was set).
    fn decision_scene(&self, a: &Action) -> SceneUpdate {
        let time = self.clock.time(a.header.stamp_ns);
        let mut robot = SceneEntity::new(time, BASE_FRAME, "robot");
        robot.cubes.push(CubePrimitive {
            pose: Pose {
                position: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 0.05,
                },
                ..Pose::planar(0.0, 0.0, 0.0)
            },
            size: Vector3 {
                x: self.geometry.robot_length,
                y: self.geometry.robot_width,
                z: 0.1,
            },
            color: ROBOT_COLOR,
        });
        let mut entities = vec![robot, self.trajectories_entity(time, a)];
        if let Some(g) = self.goal.filter(|g| g.is_target()) {
            entities.push(self.goal_entity(time, &g));
        }
        SceneUpdate {
            deletions: Vec::new(),
            entities,
        }
    }

    fn trajectories_entity(&self, time: foxglove::Time, a: &Action) -> SceneEntity {
        let mut e = SceneEntity::new(time, BASE_FRAME, "trajectories");
        let occupancy = self.occupancy.unwrap_or_default();
        for i in 0..ACTIONS {
            let (priority, support) = (occupancy.priority[i], occupancy.support[i]);
            let class = TrajectoryClass::of(priority, support, a.is_masked(i));
            let chosen = a.index as usize == i;
            let mut points = vec![Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.03,
            }];
            points.extend(
                self.geometry
                    .trajectories
                    .samples(i)
                    .iter()
                    .map(|p| Vector3 {
                        x: f64::from(p.x),
                        y: f64::from(p.y),
                        z: 0.03,
                    }),
            );
            let end = *points.last().unwrap_or(&points[0]);
            let mut color = class.color();
            if !chosen {
                color.a = 0.55;
            }
            e.lines.push(LinePrimitive {
                line_type: 0,
                pose: Pose::planar(0.0, 0.0, 0.0),
                thickness: if chosen { 0.06 } else { 0.02 },
                scale_invariant: false,
                points,
                color,
                colors: [],
                indices: [],
            });
            e.texts.push(text(
                Pose::planar(end.x, end.y, 0.0),
                format!(
                    "{}{i} q={:.2} P={:.2} S={:.2}{}",
                    if chosen { "> " } else { "" },
                    a.q_values[i],
                    priority,
                    support,
                    if class == TrajectoryClass::Vetoed {
                        " vetoed"
                    } else {
                        ""
                    }
                ),
            ));
            e.metadata.push(KeyValuePair {
                key: format!("action{i}"),
                value: class.name().into(),
            });
        }
        e.metadata.push(KeyValuePair {
            key: "chosen".into(),
            value: if a.index as usize >= ACTIONS {
                "hold".into()
            } else {
                a.index.to_string()
            },
        });
        e
    }
}

/// How a candidate trajectory is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrajectoryClass {
    /// No occupied voxel along it: green.
    Free,
    /// Occupied Support voxels (farther from the path) only: amber.
    Support,
    /// Occupied Priority voxels (close to the path): red.
    Priority,
    /// The safety shield vetoed it: grey.
    Vetoed,
}

impl TrajectoryClass {
    /// The class of a trajectory with these occupancies.
    pub fn of(priority: f32, support: f32, vetoed: bool) -> Self {
        if vetoed {
            Self::Vetoed
        } else if priority > 0.0 {
            Self::Priority
        } else if support > 0.0 {
            Self::Support
        } else {
            Self::Free
        }
    }

    /// Its name in the entity's metadata.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Free => "free",
            Self::Support => "support",
            Self::Priority => "priority",
            Self::Vetoed => "vetoed",
        }
    }

    /// Its colour.
    pub const fn color(self) -> Color {
        match self {
            Self::Free => Color::rgba(0.16, 0.75, 0.30, 1.0),
            Self::Support => Color::rgba(0.98, 0.66, 0.10, 1.0),
            Self::Priority => Color::rgba(0.90, 0.16, 0.16, 1.0),
            Self::Vetoed => Color::rgba(0.55, 0.55, 0.55, 1.0),
        }
    }
}

const ROBOT_COLOR: Color = Color::rgba(0.20, 0.45, 0.95, 0.8);
const GOAL_COLOR: Color = Color::rgba(0.10, 0.80, 0.35, 0.35);
const PERSON_COLOR: Color = Color::rgba(0.60, 0.40, 0.90, 0.8);
/// How tall the scene draws a person, metres.
const PERSON_HEIGHT: f64 = 1.7;

fn text(pose: Pose, text: String) -> TextPrimitive {
    TextPrimitive {
        pose,
        billboard: true,
        font_size: 12.0,
        scale_invariant: true,
        color: Color::rgba(1.0, 1.0, 1.0, 0.9),
        text,
    }
}

fn pose_of(p: &Pose2D) -> (f64, f64, f64) {
    (p.x, p.y, p.theta)
}

/// `map` -> `odom`: the estimate `map_base` composed with the inverse of the odometry
/// `odom_base` (identity when there is no odometry).
pub fn map_to_odom(
    (ex, ey, et): (f64, f64, f64),
    odom: Option<(f64, f64, f64)>,
) -> (f64, f64, f64) {
    let Some((ox, oy, ot)) = odom else {
        return (0.0, 0.0, 0.0);
    };
    let theta = et - ot;
    let (s, c) = theta.sin_cos();
    (ex - (c * ox - s * oy), ey - (s * ox + c * oy), theta)
}

/// Serialises a converted message's JSON (floe's messages are plain numbers, strings and
/// arrays: this cannot fail).
pub fn to_bytes(v: &impl Serialize) -> Vec<u8> {
    serde_json::to_vec(v).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::Header;

    fn compose(a: (f64, f64, f64), b: (f64, f64, f64)) -> (f64, f64, f64) {
        let (s, c) = a.2.sin_cos();
        (a.0 + c * b.0 - s * b.1, a.1 + s * b.0 + c * b.1, a.2 + b.2)
    }

    #[test]
    fn map_to_odom_composes_back_to_the_estimate() {
        let est = (2.0, -1.0, 0.7);
        let odom = (1.5, -0.4, 0.2);
        let m = map_to_odom(est, Some(odom));
        let back = compose(m, odom);
        assert!((back.0 - est.0).abs() < 1e-12 && (back.1 - est.1).abs() < 1e-12);
        assert!((back.2 - est.2).abs() < 1e-12);
        assert_eq!(map_to_odom(est, None), (0.0, 0.0, 0.0));
    }

    #[test]
    fn frames_and_wall_clock_times() {
        let clock = WallClock::from_offset(1_700_000_000_000_000_000);
        let mut conv = Converter::new(clock, SceneGeometry::default());
        let mut out = Vec::new();
        let odom = Pose2D {
            header: Header::at(42),
            x: 1.0,
            ..Pose2D::default()
        };
        conv.convert(Topic::Odom, &odom, &mut |m| out.push(m));
        let est = Pose2D {
            header: Header::at(43),
            x: 1.5,
            ..Pose2D::default()
        };
        conv.convert(Topic::PoseEstimate, &est, &mut |m| out.push(m));
        let tf: Vec<_> = out.iter().filter(|m| m.channel == Channel::Tf).collect();
        let edges: Vec<_> = tf
            .iter()
            .map(|m| {
                (
                    m.json["parent_frame_id"].as_str().unwrap().to_owned(),
                    m.json["child_frame_id"].as_str().unwrap().to_owned(),
                )
            })
            .collect();
        assert_eq!(
            edges,
            [
                ("odom", "base_link"),
                ("base_link", "laser"),
                ("map", "odom")
            ]
            .map(|(a, b)| (a.to_owned(), b.to_owned()))
        );
        assert_eq!(tf[2].json["translation"]["x"], 0.5);
        assert_eq!(out[0].log_time, 1_700_000_000_000_000_042);
        assert_eq!(out[0].json["timestamp"]["sec"], 1_700_000_000);
        assert_eq!(out[0].json["timestamp"]["nsec"], 42);
        assert_eq!(
            out[0].json["floe_header"]["stamp_ns"], 42,
            "the raw stamp is kept"
        );
        assert_eq!(out[0].json["frame_id"], "odom");
    }

    #[test]
    fn a_decision_draws_five_trajectories_and_highlights_the_chosen_one() {
        let mut conv = Converter::new(WallClock::MONOTONIC, SceneGeometry::default());
        let mut out = Vec::new();
        let occ = TrajectoryOccupancy {
            priority: [0.0, 0.4, 0.0, 0.0, 0.0],
            support: [0.0, 0.0, 0.2, 0.0, 0.0],
            ..TrajectoryOccupancy::default()
        };
        conv.convert(Topic::TrajectoryOccupancy, &occ, &mut |m| out.push(m));
        conv.convert(Topic::Goal, &Goal::at(Header::at(1), 3.0, 0.0), &mut |m| {
            out.push(m)
        });
        let action = Action {
            index: 3,
            shield_mask: 1 << 4,
            ..Action::default()
        };
        out.clear();
        conv.convert(Topic::Action, &action, &mut |m| out.push(m));
        let scene = &out
            .iter()
            .find(|m| m.channel == Channel::Scene)
            .unwrap()
            .json;
        let ents = scene["entities"].as_array().unwrap();
        let ids: Vec<_> = ents.iter().map(|e| e["id"].as_str().unwrap()).collect();
        assert_eq!(ids, ["robot", "trajectories", "goal"]);
        let lines = ents[1]["lines"].as_array().unwrap();
        assert_eq!(lines.len(), ACTIONS);
        let thick: Vec<_> = lines
            .iter()
            .map(|l| l["thickness"].as_f64().unwrap())
            .collect();
        assert!(thick[3] > thick[0] && thick[0] == thick[1]);
        let classes: Vec<_> = ents[1]["metadata"]
            .as_array()
            .unwrap()
            .iter()
            .map(|kv| kv["value"].as_str().unwrap())
            .collect();
        assert_eq!(
            classes,
            ["free", "priority", "support", "free", "vetoed", "3"]
        );
        assert!(lines[0]["points"].as_array().unwrap().len() > 10);

        // clearing the goal deletes its region
        out.clear();
        conv.convert(Topic::Goal, &Goal::cleared(Header::at(9)), &mut |m| {
            out.push(m)
        });
        assert_eq!(out[1].json["deletions"][0]["id"], "goal");
        assert!(out[1].json["entities"].as_array().unwrap().is_empty());
    }

    #[test]
    fn people_stand_in_the_scene_where_the_simulator_has_them() {
        let mut conv = Converter::new(WallClock::from_offset(0), SceneGeometry::default());
        let mut people = shared_types::People {
            header: Header::at(7),
            ..Default::default()
        };
        people.set(&[
            shared_types::Person {
                x: 2.0,
                y: 1.0,
                radius: 0.25,
                speed: 0.8,
            },
            shared_types::Person {
                x: -1.0,
                y: 3.0,
                radius: 0.3,
                speed: 0.0,
            },
        ]);
        let mut out = Vec::new();
        conv.convert(Topic::People, &people, &mut |m| out.push(m));
        assert_eq!(out.len(), 2, "its own JSON and the scene");
        let e = &out[1].json["entities"][0];
        assert_eq!(
            (e["id"].as_str(), e["frame_id"].as_str()),
            (Some("people"), Some("map"))
        );
        let c = e["cylinders"].as_array().unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(c[1]["pose"]["position"]["x"], -1.0);
        assert!((c[1]["size"]["x"].as_f64().unwrap() - 0.6).abs() < 1e-6);
        assert!(
            c[0]["pose"]["position"]["z"].as_f64().unwrap() > 0.0,
            "standing on the floor"
        );
    }
}

//! # floe-bag: floe topics to and from MCAP files
//!
//! `floe record` writes, `floe replay` reads. The files are MCAP with lz4-compressed chunks,
//! a summary and indexes, so Foxglove opens them directly (and seeks in them); every
//! message is JSON (`message_encoding = "json"`) with a JSON Schema (`jsonschema`).
//!
//! ## Channels
//!
//! One channel per recorded topic, named `/<topic>`, with the metadata `floe_topic`,
//! `floe_type` (the versioned sample type), `floe_namespace` and `payload_size`. Where one of
//! Foxglove's well-known schemas fits, the channel uses it and the message carries its
//! fields, next to every floe field:
//!
//! | topic | schema | Foxglove fields (frame) |
//! |---|---|---|
//! | `scan` | `foxglove.LaserScan` | `timestamp`, `frame_id` (`laser`), `pose`, `start_angle`, `end_angle`, `ranges`, `intensities` |
//! | `ground_truth`, `pose_estimate`, `goal` | `foxglove.PoseInFrame` | `timestamp`, `frame_id` (`map`), `pose` (yaw as a quaternion) |
//! | `odom` | `foxglove.PoseInFrame` | `timestamp`, `frame_id` (`odom`), `pose` |
//! | `grid` | `foxglove.Grid` | `timestamp`, `frame_id` (`map`), `pose` (the lower-left corner), `column_count`, `cell_size`, `row_stride`, `cell_stride`, `fields` (`log_odds`, `int8`), `data` (base64) |
//! | the others | the floe type name, e.g. `floe::WheelTicks::v1` | (plain JSON with the type's derived JSON Schema, see [`floe_topic::codec`]) |
//!
//! Derived channels (no `floe_topic`; replay ignores them), from [`convert`]: `/tf`
//! (`foxglove.FrameTransform`, the frames `map` -> `odom` -> `base_link` -> `laser`) when
//! the odometry or the pose estimate is recorded, so that Foxglove's 3D panel places the
//! scans on the grid; `/scene` (`foxglove.SceneUpdate`: robot, goal region, the candidate
//! trajectories by Priority/Support) when the actions or the goal are recorded.
//!
//! On those channels floe's header is called `floe_header` (Foxglove takes any message with a
//! top-level `header` for a ROS message). A scan's no-returns are `null` (JSON has no
//! infinity), which Foxglove reads as 0: such beams are drawn at the sensor.
//!
//! Log times and Foxglove `timestamp`s are wall-clock: the samples' `header.stamp_ns`
//! (CLOCK_MONOTONIC, as in the stack) plus the offset of the wall clock taken once when the
//! recording starts ([`WallClock`]), so a recording lines up with other logs of the same day;
//! the raw stamp stays in `floe_header`. Publish times are when the recorder received the
//! message (wall-clock too); the MCAP sequence is `header.seq` (low 32 bits). The `floe`
//! metadata record holds the namespace and that offset (`unix_time_at_monotonic_zero_ns`).
//!
//! [`RecordingWriter`] writes such files (`floe record`), [`read_recording`] reads them back
//! (`floe replay`) without trusting any length in them (a damaged file is read up to the
//! damage, [`Stopped`] says where); [`check`] refuses decoded samples the stack's processes
//! would refuse; [`live`] tells which topics a running stack takes as control inputs;
//! [`foxglove`] holds Foxglove's message types. Chunks are read lz4, zstd or uncompressed.
//!
//! ```
//! use floe_bag::{RecordingWriter, message_json, read_recording};
//! use floe_topic::codec::Codec;
//! use shared_types::{Header, Namespace, Topic, WheelTicks};
//!
//! let ns = Namespace::new("doc").unwrap();
//! let mut file = std::io::Cursor::new(Vec::new());
//! let mut w = RecordingWriter::create(&mut file, &ns, &[Topic::WheelTicks], 0).unwrap();
//! let ticks = WheelTicks { header: Header::at(5), left_ticks: -3, ..WheelTicks::default() };
//! let data = serde_json::to_vec(&message_json(Topic::WheelTicks, &ticks).unwrap()).unwrap();
//! w.write(Topic::WheelTicks, 1, 5, 6, &data).unwrap();
//! w.finish().unwrap();
//!
//! let read = read_recording(file.get_ref(), &[]).unwrap();
//! assert_eq!(read.messages.len(), 1);
//! assert_eq!(WheelTicks::from_json_slice(&read.messages[0].data).unwrap(), ticks);
//! ```

use std::any::Any;
use std::collections::BTreeMap;
use std::io::{Seek, Write};

use base64::Engine as _;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};
use serde::Serialize;
use serde_json::{Map, Value};
use shared_types::{
    Goal, Header, LaserScan, Namespace, OccupancyGrid, Pose2D, SCAN_BEAMS, Topic, wire,
};

use floe_topic::codec::{self, Codec, CodecVisitor};

pub use convert::WallClock;
use convert::{Channel, derived_channels};

pub mod check;
pub mod convert;
pub mod foxglove;
pub mod live;
mod read;
pub mod recorder;

pub use foxglove::json_schema as foxglove_json_schema;
pub use read::{
    MAX_RECORD_BYTES, ReadError, ReadProblem, RecordedMessage, Recording, Stopped, read_recording,
};

/// The message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// The schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Bytes of messages after which `floe record` closes a chunk.
pub const RECORDER_CHUNK_BYTES: u64 = 4 * 1024 * 1024;
/// The MCAP topic of the derived transform channel.
pub const TF_TOPIC: &str = "/tf";

/// An `mcap` error with its causes: the crate's own message says "I/O error" and leaves out
/// which one ("No space left on device").
pub fn mcap_error_text(e: &mcap::McapError) -> String {
    let mut text = e.to_string();
    let mut cause = std::error::Error::source(e);
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

/// How a floe topic is written into an MCAP file.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSpec {
    /// The MCAP channel topic, `/<topic>`.
    pub mcap_topic: String,
    /// The schema name (`foxglove.LaserScan`, or the floe type name).
    pub schema_name: String,
    /// The JSON Schema.
    pub schema: Value,
    /// Channel metadata (`floe_topic`, `floe_type`, `floe_namespace`, `payload_size`).
    pub metadata: BTreeMap<String, String>,
}

/// Which Foxglove schema a topic uses, if any.
pub fn foxglove_schema(topic: Topic) -> Option<&'static str> {
    match topic {
        Topic::Scan => Some("foxglove.LaserScan"),
        Topic::GroundTruth | Topic::Odom | Topic::PoseEstimate | Topic::Goal => {
            Some("foxglove.PoseInFrame")
        }
        Topic::Grid => Some("foxglove.Grid"),
        _ => None,
    }
}

struct PlainSchema;
impl CodecVisitor for PlainSchema {
    type Output = Value;
    fn visit<T: Codec>(self, _: Topic) -> Value {
        T::schema()
    }
}

/// The channel of `topic` recorded from namespace `ns`.
pub fn channel_spec(topic: Topic, ns: &Namespace) -> ChannelSpec {
    let metadata = BTreeMap::from([
        ("floe_topic".to_owned(), topic.name().to_owned()),
        ("floe_type".to_owned(), topic.type_name().to_owned()),
        ("floe_namespace".to_owned(), ns.as_str().to_owned()),
        ("payload_size".to_owned(), topic.payload_size().to_string()),
    ]);
    let (schema_name, schema) = match foxglove_schema(topic) {
        Some(name) => (name.to_owned(), foxglove_json_schema(name)),
        None => (
            topic.type_name().to_owned(),
            codec::visit(topic, PlainSchema),
        ),
    };
    ChannelSpec {
        mcap_topic: format!("/{}", topic.name()),
        schema_name,
        schema,
        metadata,
    }
}

// ---------------------------------------------------------------- messages

/// Foxglove's `time` as JSON.
pub fn time_json(ns: u64) -> Value {
    to_value(&foxglove::Time::from_ns(ns))
}

pub(crate) fn to_value(v: &impl Serialize) -> Value {
    // floe's messages are plain numbers, strings and arrays: serialisation cannot fail
    serde_json::to_value(v).unwrap_or(Value::Null)
}

/// `sample`'s own fields with the Foxglove message's next to them; floe's `header` becomes
/// `floe_header`.
fn on_foxglove_channel(sample: &impl Codec, foxglove: &impl Serialize) -> Value {
    let mut m = match sample.to_json() {
        Value::Object(m) => m,
        _ => Map::new(),
    };
    if let Some(h) = m.remove("header") {
        // Foxglove takes any message with a top-level `header` for a ROS message
        m.insert("floe_header".into(), h);
    }
    if let Value::Object(f) = to_value(foxglove) {
        m.extend(f);
    }
    Value::Object(m)
}

/// The JSON message of one sample of `topic` with its stamps as Foxglove times on the
/// monotonic clock (see [`message_json_at`]).
pub fn message_json(topic: Topic, sample: &dyn Any) -> Option<Value> {
    message_json_at(topic, sample, WallClock::MONOTONIC)
}

/// The header of `sample`, a sample of `topic` (`None` if it is not one).
pub fn sample_header(topic: Topic, sample: &dyn Any) -> Option<Header> {
    struct Head<'a>(&'a dyn Any);
    impl CodecVisitor for Head<'_> {
        type Output = Option<Header>;
        fn visit<T: Codec>(self, _: Topic) -> Option<Header> {
            self.0.downcast_ref::<T>().map(|s| *s.header())
        }
    }
    codec::visit(topic, Head(sample))
}

/// The JSON message of one sample of `topic` (`sample` is the topic's sample type; `None` if
/// it is not), its Foxglove times on `clock`.
pub fn message_json_at(topic: Topic, sample: &dyn Any, clock: WallClock) -> Option<Value> {
    match topic {
        Topic::Scan => {
            let s = sample.downcast_ref::<LaserScan>()?;
            let end = s.angle_min + (SCAN_BEAMS - 1) as f32 * s.angle_increment;
            let scan = foxglove::LaserScan {
                timestamp: clock.time(s.header.stamp_ns),
                frame_id: convert::LASER_FRAME,
                pose: foxglove::Pose::planar(0.0, 0.0, 0.0),
                start_angle: s.angle_min,
                end_angle: end,
                intensities: [],
            };
            Some(on_foxglove_channel(s, &scan))
        }
        Topic::GroundTruth | Topic::Odom | Topic::PoseEstimate => {
            let p = sample.downcast_ref::<Pose2D>()?;
            let frame = if topic == Topic::Odom {
                convert::ODOM_FRAME
            } else {
                convert::MAP_FRAME
            };
            Some(on_foxglove_channel(
                p,
                &pose_in_frame(clock, frame, &p.header, p.x, p.y, p.theta),
            ))
        }
        Topic::Goal => {
            let g = sample.downcast_ref::<Goal>()?;
            Some(on_foxglove_channel(
                g,
                &pose_in_frame(clock, convert::MAP_FRAME, &g.header, g.x, g.y, 0.0),
            ))
        }
        Topic::Grid => sample
            .downcast_ref::<OccupancyGrid>()
            .map(|g| grid_json(g, clock)),
        _ => {
            struct Plain<'a>(&'a dyn Any);
            impl CodecVisitor for Plain<'_> {
                type Output = Option<Value>;
                fn visit<T: Codec>(self, _: Topic) -> Option<Value> {
                    self.0.downcast_ref::<T>().map(Codec::to_json)
                }
            }
            codec::visit(topic, Plain(sample))
        }
    }
}

fn pose_in_frame(
    clock: WallClock,
    frame_id: &'static str,
    h: &Header,
    x: f64,
    y: f64,
    theta: f64,
) -> foxglove::PoseInFrame {
    foxglove::PoseInFrame {
        timestamp: clock.time(h.stamp_ns),
        frame_id,
        pose: foxglove::Pose::planar(x, y, theta),
    }
}

/// The grid on its `foxglove.Grid` channel: floe's fields but the cells, which travel once,
/// as Foxglove's `data` (the cells in use).
#[derive(Serialize)]
struct GridMessage<'a> {
    floe_header: &'a Header,
    width: u32,
    height: u32,
    #[serde(serialize_with = "wire::float::serialize")]
    resolution_m: f32,
    #[serde(serialize_with = "wire::float::serialize")]
    origin_x: f64,
    #[serde(serialize_with = "wire::float::serialize")]
    origin_y: f64,
    #[serde(flatten)]
    foxglove: foxglove::Grid,
}

fn grid_json(g: &OccupancyGrid, clock: WallClock) -> Value {
    let bytes: Vec<u8> = g.cells_in_use().iter().map(|c| *c as u8).collect();
    let res = f64::from(g.resolution_m);
    to_value(&GridMessage {
        floe_header: &g.header,
        width: g.width,
        height: g.height,
        resolution_m: g.resolution_m,
        origin_x: g.origin_x,
        origin_y: g.origin_y,
        foxglove: foxglove::Grid {
            timestamp: clock.time(g.header.stamp_ns),
            frame_id: convert::MAP_FRAME,
            pose: foxglove::Pose::planar(g.origin_x, g.origin_y, 0.0),
            column_count: g.width,
            cell_size: foxglove::Vector2 { x: res, y: res },
            row_stride: g.width,
            cell_stride: 1,
            fields: [foxglove::PackedElementField {
                name: "log_odds",
                offset: 0,
                numeric_type: foxglove::INT8,
            }],
            data: base64::engine::general_purpose::STANDARD.encode(&bytes),
        },
    })
}

/// The floe topic of a recorded channel, from its metadata: `Ok(None)` for a channel floe
/// did not record from a topic (`/tf`), `Err` for a floe channel this build cannot replay
/// (unknown topic, another type version).
pub fn channel_topic(metadata: &BTreeMap<String, String>) -> Result<Option<Topic>, String> {
    let Some(name) = metadata.get("floe_topic") else {
        return Ok(None);
    };
    let topic: Topic = name
        .parse()
        .map_err(|e: shared_types::UnknownTopic| e.to_string())?;
    match metadata.get("floe_type") {
        Some(t) if t == topic.type_name() => Ok(Some(topic)),
        Some(t) => Err(format!(
            "topic {topic} was recorded as {t}; this build publishes {} on it",
            topic.type_name()
        )),
        None => Err(format!("channel of topic {topic} has no floe_type")),
    }
}

// ---------------------------------------------------------------- writing

/// An MCAP file being recorded: lz4 chunks, one channel per topic plus the derived channels
/// ([`convert::derived_channels`]), the `floe` metadata record.
pub struct RecordingWriter<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: BTreeMap<Channel, u16>,
}

impl<W: Write + Seek> RecordingWriter<W> {
    /// Starts a recording of `topics` of namespace `ns` into `w`;
    /// `unix_time_at_monotonic_zero_ns` dates it.
    pub fn create(
        w: W,
        ns: &Namespace,
        topics: &[Topic],
        unix_time_at_monotonic_zero_ns: u64,
    ) -> Result<Self, mcap::McapError> {
        Self::create_with(
            w,
            ns,
            topics,
            unix_time_at_monotonic_zero_ns,
            Some(Compression::Lz4),
            RECORDER_CHUNK_BYTES,
        )
    }

    /// [`RecordingWriter::create`] with another chunk compression (`None`: uncompressed
    /// chunks) and chunk size (bytes of messages after which a chunk is closed).
    pub fn create_with(
        w: W,
        ns: &Namespace,
        topics: &[Topic],
        unix_time_at_monotonic_zero_ns: u64,
        compression: Option<Compression>,
        chunk_bytes: u64,
    ) -> Result<Self, mcap::McapError> {
        let options = WriteOptions::new()
            .compression(compression)
            .profile("")
            .chunk_size(Some(chunk_bytes));
        let mut writer = options.create(w)?;
        writer.write_metadata(&Metadata {
            name: "floe".into(),
            metadata: BTreeMap::from([
                ("namespace".into(), ns.to_string()),
                ("clock".into(), "CLOCK_MONOTONIC".into()),
                (
                    "unix_time_at_monotonic_zero_ns".into(),
                    unix_time_at_monotonic_zero_ns.to_string(),
                ),
                (
                    "recorder".into(),
                    format!("floe-record {}", env!("CARGO_PKG_VERSION")),
                ),
            ]),
        })?;
        let mut channels = BTreeMap::new();
        let all = topics.iter().map(|t| Channel::Topic(*t));
        for channel in all.chain(derived_channels(topics)) {
            let spec = channel.spec(ns);
            let sid = writer.add_schema(
                &spec.schema_name,
                SCHEMA_ENCODING,
                spec.schema.to_string().as_bytes(),
            )?;
            let id = writer.add_channel(sid, &spec.mcap_topic, MESSAGE_ENCODING, &spec.metadata)?;
            channels.insert(channel, id);
        }
        Ok(Self { writer, channels })
    }

    /// Writes one message of `topic` (its JSON, [`message_json`]); a topic that is not
    /// recorded is ignored.
    pub fn write(
        &mut self,
        topic: Topic,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), mcap::McapError> {
        self.write_to(
            Channel::Topic(topic),
            sequence,
            log_time,
            publish_time,
            data,
        )
        .map(|_| ())
    }

    /// Writes one message on `channel`; `false` if the channel is not recorded.
    pub fn write_to(
        &mut self,
        channel: Channel,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<bool, mcap::McapError> {
        let Some(&channel_id) = self.channels.get(&channel) else {
            return Ok(false);
        };
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence,
                log_time,
                publish_time,
            },
            data,
        )?;
        Ok(true)
    }

    /// Whether `channel` is recorded.
    pub fn records(&self, channel: Channel) -> bool {
        self.channels.contains_key(&channel)
    }

    /// Closes the current chunk and flushes the output: everything written so far survives a
    /// kill (`Ok` only once it reached the output).
    pub fn flush(&mut self) -> Result<(), mcap::McapError> {
        self.writer.flush()
    }

    /// Writes the summary and indexes and flushes them into the output, which it hands back
    /// (to sync a file, say): `Ok` only once every byte reached it.
    pub fn finish(mut self) -> Result<W, mcap::McapError> {
        self.writer.finish()?;
        let mut w = self.writer.into_inner();
        w.flush()?;
        Ok(w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_has_a_channel_and_round_trips() {
        let ns = Namespace::new("t").unwrap();
        for t in Topic::all() {
            let c = channel_spec(*t, &ns);
            assert_eq!(c.mcap_topic, format!("/{t}"));
            assert_eq!(channel_topic(&c.metadata), Ok(Some(*t)));
            assert!(c.schema["properties"].is_object(), "{t}");
        }
        let scan = LaserScan {
            angle_min: -1.0,
            angle_increment: 0.01,
            ..LaserScan::default()
        };
        let v = message_json(Topic::Scan, &scan as &dyn Any).unwrap();
        assert_eq!(v["ranges"].as_array().unwrap().len(), 360);
        assert_eq!(v["frame_id"], "laser");
        assert_eq!(v["start_angle"], -1.0);
        assert_eq!(v["intensities"], serde_json::json!([]));
        assert!(v.get("header").is_none() && v["floe_header"].is_object());
        assert!(message_json(Topic::Scan, &Goal::default() as &dyn Any).is_none());

        let mut meta = channel_spec(Topic::Scan, &ns).metadata;
        meta.insert("floe_type".into(), "floe::LaserScan::v0".into());
        assert!(channel_topic(&meta).unwrap_err().contains("v0"));
        assert_eq!(channel_topic(&BTreeMap::new()), Ok(None));
    }

    #[test]
    fn grid_message_is_a_foxglove_grid() {
        std::thread::Builder::new()
            .stack_size(32 << 20)
            .spawn(|| {
                let mut g = OccupancyGrid::new_boxed();
                g.set_geometry(0.05, -6.4, -6.4);
                g.cells[5] = 44;
                let v = message_json(Topic::Grid, &*g as &dyn Any).unwrap();
                assert_eq!(v["fields"][0]["type"], 2);
                assert_eq!(v["cell_size"]["x"], f64::from(0.05f32));
                assert!(v.get("cells").is_none() && v.get("header").is_none());
                assert_eq!(v["data"].as_str().unwrap().len(), 65536 / 3 * 4 + 4);
                let back = OccupancyGrid::from_json(&v).unwrap();
                assert!(back == *g);
            })
            .unwrap()
            .join()
            .unwrap();
    }

    #[test]
    fn pose_message_carries_a_yaw() {
        let p = Pose2D {
            x: 1.0,
            theta: core::f64::consts::PI,
            ..Pose2D::default()
        };
        let v = message_json(Topic::Odom, &p as &dyn Any).unwrap();
        assert_eq!(v["frame_id"], "odom");
        assert_eq!(v["pose"]["position"]["x"], 1.0);
        assert!((v["pose"]["orientation"]["z"].as_f64().unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(v["timestamp"], serde_json::json!({"sec": 0, "nsec": 0}));
    }
}

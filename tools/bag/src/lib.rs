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
//! | `scan` | `foxglove.LaserScan` | `timestamp`, `frame_id` (`base_link`), `pose`, `start_angle`, `end_angle`, `ranges`, `intensities` |
//! | `ground_truth`, `odom`, `pose_estimate`, `goal` | `foxglove.PoseInFrame` | `timestamp`, `frame_id` (`world`), `pose` (yaw as a quaternion) |
//! | `grid` | `foxglove.Grid` | `timestamp`, `frame_id` (`world`), `pose` (the lower-left corner), `column_count`, `cell_size`, `row_stride`, `cell_stride`, `fields` (`log_odds`, `int8`), `data` (base64) |
//! | the others | the floe type name, e.g. `floe::WheelTicks::v1` | (plain JSON, see [`floe_topic::codec`]) |
//!
//! When `pose_estimate` is recorded, a derived channel `/tf` (`foxglove.FrameTransform`,
//! `world` -> `base_link`) lets Foxglove's 3D panel place the scans on the grid; it carries
//! no `floe_topic` and replay ignores it.
//!
//! On those channels floe's header is called `floe_header` (Foxglove takes any message with a
//! top-level `header` for a ROS message). A scan's no-returns are `null` (JSON has no
//! infinity), which Foxglove reads as 0: such beams are drawn at the sensor.
//!
//! Log times are the samples' `header.stamp_ns` (CLOCK_MONOTONIC, as in the stack), publish
//! times when the recorder received them; the MCAP sequence is `header.seq` (low 32 bits).
//! The `floe` metadata record holds the namespace and the wall-clock time of the monotonic
//! clock's zero (`unix_time_at_monotonic_zero_ns`), to date a recording.

use std::any::Any;
use std::collections::BTreeMap;

use serde_json::{Map, Value, json};
use shared_types::{Goal, LaserScan, Namespace, OccupancyGrid, Pose2D, SCAN_BEAMS, Topic};

use floe_topic::codec::{self, Codec, CodecVisitor, OccupancyGridExt, f32_json, f64_json};

/// The message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// The schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// The MCAP topic of the derived transform channel.
pub const TF_TOPIC: &str = "/tf";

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
        T::json_schema()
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

// ---------------------------------------------------------------- Foxglove schemas

fn time_schema() -> Value {
    json!({"type": "object", "title": "time", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}})
}

fn vector3_schema() -> Value {
    json!({"title": "foxglove.Vector3", "type": "object", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}},
        "required": ["x", "y", "z"]})
}

fn quaternion_schema() -> Value {
    json!({"title": "foxglove.Quaternion", "type": "object", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"},
        "w": {"type": "number"}}, "required": ["x", "y", "z", "w"]})
}

fn pose_schema() -> Value {
    json!({"title": "foxglove.Pose", "type": "object", "properties": {
        "position": vector3_schema(), "orientation": quaternion_schema()},
        "required": ["position", "orientation"]})
}

/// The JSON Schema of one of Foxglove's well-known message types that floe writes
/// (`foxglove.LaserScan`, `foxglove.PoseInFrame`, `foxglove.Grid`,
/// `foxglove.FrameTransform`), as Foxglove's schema repository defines them (the optional
/// `message_id` and `lineage` left out). Floe's own fields travel next to them; the schemas
/// allow additional properties.
pub fn foxglove_json_schema(name: &str) -> Value {
    let (description, props, required): (&str, Value, Value) = match name {
        "foxglove.LaserScan" => (
            "A single scan from a planar laser range-finder",
            json!({
                "timestamp": time_schema(),
                "frame_id": {"type": "string"},
                "pose": pose_schema(),
                "start_angle": {"type": "number", "description": "Bearing of first point, in radians"},
                "end_angle": {"type": "number", "description": "Bearing of last point, in radians"},
                "ranges": {"type": "array", "items": {"type": "number"}},
                "intensities": {"type": "array", "items": {"type": "number"}},
            }),
            json!([
                "timestamp",
                "frame_id",
                "pose",
                "start_angle",
                "end_angle",
                "ranges",
                "intensities"
            ]),
        ),
        "foxglove.PoseInFrame" => (
            "A timestamped pose for an object or reference frame in 3D space",
            json!({"timestamp": time_schema(), "frame_id": {"type": "string"}, "pose": pose_schema()}),
            json!(["timestamp", "frame_id", "pose"]),
        ),
        "foxglove.Grid" => (
            "A 2D grid of data",
            json!({
                "timestamp": time_schema(),
                "frame_id": {"type": "string"},
                "pose": pose_schema(),
                "column_count": {"type": "integer", "minimum": 0},
                "cell_size": {"title": "foxglove.Vector2", "type": "object", "properties": {
                    "x": {"type": "number"}, "y": {"type": "number"}}},
                "row_stride": {"type": "integer", "minimum": 0},
                "cell_stride": {"type": "integer", "minimum": 0},
                "fields": {"type": "array", "items": {
                    "title": "foxglove.PackedElementField", "type": "object", "properties": {
                        "name": {"type": "string"},
                        "offset": {"type": "integer", "minimum": 0},
                        "type": {"title": "foxglove.NumericType", "oneOf": [
                            {"title": "UNKNOWN", "const": 0}, {"title": "UINT8", "const": 1},
                            {"title": "INT8", "const": 2}, {"title": "UINT16", "const": 3},
                            {"title": "INT16", "const": 4}, {"title": "UINT32", "const": 5},
                            {"title": "INT32", "const": 6}, {"title": "FLOAT32", "const": 7},
                            {"title": "FLOAT64", "const": 8}]}}}},
                "data": {"type": "string", "contentEncoding": "base64"},
            }),
            json!([]),
        ),
        "foxglove.FrameTransform" => (
            "A transform between two reference frames in 3D space",
            json!({
                "timestamp": time_schema(),
                "parent_frame_id": {"type": "string"},
                "child_frame_id": {"type": "string"},
                "translation": vector3_schema(),
                "rotation": quaternion_schema(),
            }),
            json!([
                "timestamp",
                "parent_frame_id",
                "child_frame_id",
                "translation",
                "rotation"
            ]),
        ),
        _ => return json!({}),
    };
    json!({"title": name, "description": description, "type": "object",
        "properties": props, "required": required})
}

// ---------------------------------------------------------------- messages

/// Foxglove's `time`: seconds and nanoseconds.
pub fn time_json(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn yaw_quaternion(theta: f64) -> Value {
    let (s, c) = if theta.is_finite() {
        (theta * 0.5).sin_cos()
    } else {
        (0.0, 1.0)
    };
    json!({"x": 0.0, "y": 0.0, "z": s, "w": c})
}

fn pose_json(x: f64, y: f64, theta: f64) -> Value {
    json!({"position": {"x": f64_json(x), "y": f64_json(y), "z": 0.0},
        "orientation": yaw_quaternion(theta)})
}

fn insert(v: &mut Value, fields: Value) {
    if let (Value::Object(m), Value::Object(f)) = (v, fields) {
        m.extend(f);
    }
}

/// The JSON message of one sample of `topic` (`sample` is the topic's sample type; `None` if
/// it is not).
pub fn message_json(topic: Topic, sample: &dyn Any) -> Option<Value> {
    let mut v = plain_or_foxglove(topic, sample)?;
    if foxglove_schema(topic).is_some()
        && let Value::Object(m) = &mut v
        && let Some(h) = m.remove("header")
    {
        // Foxglove takes any message with a top-level `header` for a ROS message
        m.insert("floe_header".into(), h);
    }
    Some(v)
}

fn plain_or_foxglove(topic: Topic, sample: &dyn Any) -> Option<Value> {
    match topic {
        Topic::Scan => {
            let s = sample.downcast_ref::<LaserScan>()?;
            let mut v = s.to_json();
            let end = s.angle_min + (SCAN_BEAMS - 1) as f32 * s.angle_increment;
            insert(
                &mut v,
                json!({
                    "timestamp": time_json(s.header.stamp_ns),
                    "frame_id": "base_link",
                    "pose": pose_json(0.0, 0.0, 0.0),
                    "start_angle": f32_json(s.angle_min),
                    "end_angle": f32_json(end),
                    "intensities": [],
                }),
            );
            Some(v)
        }
        Topic::GroundTruth | Topic::Odom | Topic::PoseEstimate => {
            let p = sample.downcast_ref::<Pose2D>()?;
            let mut v = p.to_json();
            insert(
                &mut v,
                json!({"timestamp": time_json(p.header.stamp_ns), "frame_id": "world",
                    "pose": pose_json(p.x, p.y, p.theta)}),
            );
            Some(v)
        }
        Topic::Goal => {
            let g = sample.downcast_ref::<Goal>()?;
            let mut v = g.to_json();
            insert(
                &mut v,
                json!({"timestamp": time_json(g.header.stamp_ns), "frame_id": "world",
                    "pose": pose_json(g.x, g.y, 0.0)}),
            );
            Some(v)
        }
        Topic::Grid => sample.downcast_ref::<OccupancyGrid>().map(grid_json),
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

/// The grid as `foxglove.Grid` plus floe's fields (the cells only once, as `data`).
fn grid_json(g: &OccupancyGrid) -> Value {
    let n = g.in_use();
    let bytes: Vec<u8> = g.cells[..n].iter().map(|c| *c as u8).collect();
    let mut m = Map::new();
    m.insert("header".into(), codec::header_json(&g.header));
    m.insert("width".into(), g.width.into());
    m.insert("height".into(), g.height.into());
    m.insert("resolution_m".into(), f32_json(g.resolution_m));
    m.insert("origin_x".into(), f64_json(g.origin_x));
    m.insert("origin_y".into(), f64_json(g.origin_y));
    m.insert("timestamp".into(), time_json(g.header.stamp_ns));
    m.insert("frame_id".into(), "world".into());
    m.insert("pose".into(), pose_json(g.origin_x, g.origin_y, 0.0));
    m.insert("column_count".into(), g.width.into());
    let res = f32_json(g.resolution_m);
    m.insert("cell_size".into(), json!({"x": res, "y": res}));
    m.insert("row_stride".into(), g.width.into());
    m.insert("cell_stride".into(), 1.into());
    m.insert(
        "fields".into(),
        json!([{"name": "log_odds", "offset": 0, "type": 2}]),
    );
    m.insert("data".into(), codec::base64_encode(&bytes).into());
    Value::Object(m)
}

/// The `/tf` message for a pose estimate: `world` -> `base_link`.
pub fn transform_json(p: &Pose2D) -> Value {
    json!({
        "timestamp": time_json(p.header.stamp_ns),
        "parent_frame_id": "world",
        "child_frame_id": "base_link",
        "translation": {"x": f64_json(p.x), "y": f64_json(p.y), "z": 0.0},
        "rotation": yaw_quaternion(p.theta),
    })
}

/// The header of a recorded message (`header`, or `floe_header` on Foxglove-schema
/// channels), if it has one.
pub fn message_header(v: &Value) -> Option<shared_types::Header> {
    codec::decode_header(v).ok()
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
        let mut g = OccupancyGrid::new_boxed();
        g.set_geometry(0.05, -6.4, -6.4);
        g.cells[5] = 44;
        let v = message_json(Topic::Grid, &*g as &dyn Any).unwrap();
        assert_eq!(v["fields"][0]["type"], 2);
        let mut back = OccupancyGrid::new_boxed();
        back.decode_from(&v).unwrap();
        assert!(*back == *g);

        let scan = LaserScan {
            angle_min: -1.0,
            angle_increment: 0.01,
            ..LaserScan::default()
        };
        let v = message_json(Topic::Scan, &scan as &dyn Any).unwrap();
        assert_eq!(v["ranges"].as_array().unwrap().len(), 360);
        assert_eq!(v["frame_id"], "base_link");
        assert!(v.get("header").is_none() && v["floe_header"].is_object());
        assert!(message_json(Topic::Scan, &g as &dyn Any).is_none());

        let mut meta = channel_spec(Topic::Scan, &ns).metadata;
        meta.insert("floe_type".into(), "floe::LaserScan::v0".into());
        assert!(channel_topic(&meta).unwrap_err().contains("v0"));
        assert_eq!(channel_topic(&BTreeMap::new()), Ok(None));
    }

    #[test]
    fn quaternion_is_a_yaw() {
        let q = yaw_quaternion(core::f64::consts::PI);
        assert!((q["z"].as_f64().unwrap() - 1.0).abs() < 1e-12);
        assert!(q["w"].as_f64().unwrap().abs() < 1e-12);
    }
}

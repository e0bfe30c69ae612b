//! Foxglove's well-known message types that floe writes (`foxglove.LaserScan`,
//! `foxglove.PoseInFrame`, `foxglove.Grid`, `foxglove.FrameTransform`), as serde structs, and
//! their JSON Schemas as Foxglove's schema repository defines them.
//!
//! These are conversions of floe's samples into Foxglove's vocabulary (a yaw becomes a
//! quaternion, a stamp a `time`), not floe's own form: a message on a Foxglove channel
//! carries these fields next to every floe field (see [`crate::message_json`]).
//!
//! ```
//! use floe_bag::foxglove::{Pose, Time};
//!
//! assert_eq!(Time::from_ns(1_500_000_000), Time { sec: 1, nsec: 500_000_000 });
//! let q = Pose::planar(1.0, 2.0, core::f64::consts::PI).orientation;
//! assert!((q.z - 1.0).abs() < 1e-12 && q.w.abs() < 1e-12);
//! ```

use serde::Serialize;
use serde_json::{Value, json};
use shared_types::wire;

/// Foxglove's `time`: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds within the second.
    pub nsec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the clock's zero.
    pub const fn from_ns(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `foxglove.Vector2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector2 {
    /// x.
    #[serde(serialize_with = "wire::float::serialize")]
    pub x: f64,
    /// y.
    #[serde(serialize_with = "wire::float::serialize")]
    pub y: f64,
}

/// `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector3 {
    /// x.
    #[serde(serialize_with = "wire::float::serialize")]
    pub x: f64,
    /// y.
    #[serde(serialize_with = "wire::float::serialize")]
    pub y: f64,
    /// z.
    #[serde(serialize_with = "wire::float::serialize")]
    pub z: f64,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Quaternion {
    /// A rotation by `theta` radians about z (the identity for a non-finite angle).
    pub fn yaw(theta: f64) -> Self {
        let (z, w) = if theta.is_finite() {
            (theta * 0.5).sin_cos()
        } else {
            (0.0, 1.0)
        };
        Self {
            x: 0.0,
            y: 0.0,
            z,
            w,
        }
    }
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// The planar pose `(x, y, theta)`.
    pub fn planar(x: f64, y: f64, theta: f64) -> Self {
        Self {
            position: Vector3 { x, y, z: 0.0 },
            orientation: Quaternion::yaw(theta),
        }
    }
}

/// `foxglove.LaserScan` (without `ranges`, which floe's scan carries under the same name).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LaserScan {
    /// When the scan was taken.
    pub timestamp: Time,
    /// The sensor's frame.
    pub frame_id: &'static str,
    /// The sensor's pose in that frame.
    pub pose: Pose,
    /// Bearing of the first beam, radians.
    #[serde(serialize_with = "wire::float::serialize")]
    pub start_angle: f32,
    /// Bearing of the last beam, radians.
    #[serde(serialize_with = "wire::float::serialize")]
    pub end_angle: f32,
    /// Intensities (floe measures none).
    pub intensities: [f32; 0],
}

/// `foxglove.PoseInFrame`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseInFrame {
    /// When the pose was valid.
    pub timestamp: Time,
    /// The frame.
    pub frame_id: &'static str,
    /// The pose.
    pub pose: Pose,
}

/// `foxglove.PackedElementField`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PackedElementField {
    /// The field's name.
    pub name: &'static str,
    /// Byte offset within a cell.
    pub offset: u32,
    /// `foxglove.NumericType` (2 = INT8).
    #[serde(rename = "type")]
    pub numeric_type: u32,
}

/// `foxglove.NumericType` INT8.
pub const INT8: u32 = 2;

/// `foxglove.Grid` (floe's grid: one `int8` log-odds per cell).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid {
    /// When the map was valid.
    pub timestamp: Time,
    /// The frame.
    pub frame_id: &'static str,
    /// The lower-left corner of cell (0, 0).
    pub pose: Pose,
    /// Cells per row.
    pub column_count: u32,
    /// Edge lengths of a cell, metres.
    pub cell_size: Vector2,
    /// Bytes per row.
    pub row_stride: u32,
    /// Bytes per cell.
    pub cell_stride: u32,
    /// What a cell holds.
    pub fields: [PackedElementField; 1],
    /// The cells, base64.
    pub data: String,
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    /// When the transform was valid.
    pub timestamp: Time,
    /// The parent frame.
    pub parent_frame_id: &'static str,
    /// The child frame.
    pub child_frame_id: &'static str,
    /// Translation of the child in the parent.
    pub translation: Vector3,
    /// Rotation of the child in the parent.
    pub rotation: Quaternion,
}

// ---------------------------------------------------------------- schemas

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
pub fn json_schema(name: &str) -> Value {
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

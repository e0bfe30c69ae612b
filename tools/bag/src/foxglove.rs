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

/// `foxglove.Color`, components in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

impl Color {
    /// The colour `(r, g, b, a)`.
    pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Self {
        Self { r, g, b, a }
    }
}

/// Foxglove's `duration`: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nsec: u32,
}

/// `foxglove.CubePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CubePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Edge lengths.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// `foxglove.CylinderPrimitive` (a disc when flat).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CylinderPrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Bounding box: diameter in x and y, height in z.
    pub size: Vector3,
    /// Radius scale at the bottom.
    pub bottom_scale: f64,
    /// Radius scale at the top.
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// `foxglove.LinePrimitive` (floe draws line strips).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    /// `foxglove.LinePrimitive.Type` (0 = LINE_STRIP).
    #[serde(rename = "type")]
    pub line_type: u32,
    /// Origin of the points.
    pub pose: Pose,
    /// Width, metres (pixels when `scale_invariant`).
    pub thickness: f64,
    /// Width in pixels rather than metres.
    pub scale_invariant: bool,
    /// The points.
    pub points: Vec<Vector3>,
    /// One colour for the whole line.
    pub color: Color,
    /// Per-point colours (unused).
    pub colors: [Color; 0],
    /// Indices into `points` (unused: the points in order).
    pub indices: [u32; 0],
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextPrimitive {
    /// Where the text is anchored.
    pub pose: Pose,
    /// Always face the camera.
    pub billboard: bool,
    /// Font size (pixels when `scale_invariant`).
    pub font_size: f64,
    /// Size in pixels rather than metres.
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// The text.
    pub text: String,
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `foxglove.SceneEntity`: the primitives floe draws (cubes, cylinders, lines, texts); the
/// other primitive lists are empty.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    /// When the entity is valid.
    pub timestamp: Time,
    /// The frame its primitives are in.
    pub frame_id: &'static str,
    /// Replaces an earlier entity of the same id.
    pub id: String,
    /// How long it stays shown (0: until replaced or deleted).
    pub lifetime: Duration,
    /// Follow the frame as it moves rather than stay where it was drawn.
    pub frame_locked: bool,
    /// Free-form metadata.
    pub metadata: Vec<KeyValuePair>,
    /// Arrows (unused).
    pub arrows: [u8; 0],
    /// Cubes.
    pub cubes: Vec<CubePrimitive>,
    /// Spheres (unused).
    pub spheres: [u8; 0],
    /// Cylinders.
    pub cylinders: Vec<CylinderPrimitive>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Triangles (unused).
    pub triangles: [u8; 0],
    /// Texts.
    pub texts: Vec<TextPrimitive>,
    /// Models (unused).
    pub models: [u8; 0],
}

impl SceneEntity {
    /// An entity `id` in `frame_id` at `timestamp` with no primitives yet.
    pub fn new(timestamp: Time, frame_id: &'static str, id: &str) -> Self {
        Self {
            timestamp,
            frame_id,
            id: id.to_owned(),
            lifetime: Duration { sec: 0, nsec: 0 },
            frame_locked: true,
            metadata: Vec::new(),
            arrows: [],
            cubes: Vec::new(),
            spheres: [],
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: [],
            texts: Vec::new(),
            models: [],
        }
    }
}

/// `foxglove.SceneEntityDeletion`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntityDeletion {
    /// Entities older than this are deleted.
    pub timestamp: Time,
    /// `foxglove.SceneEntityDeletion.Type` (0 = MATCHING_ID).
    #[serde(rename = "type")]
    pub deletion_type: u32,
    /// The entity to delete.
    pub id: String,
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    /// Entities to delete.
    pub deletions: Vec<SceneEntityDeletion>,
    /// Entities to add or replace.
    pub entities: Vec<SceneEntity>,
}

// ---------------------------------------------------------------- schemas

fn color_schema() -> Value {
    json!({"title": "foxglove.Color", "type": "object", "properties": {
        "r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"},
        "a": {"type": "number"}}})
}

fn scene_entity_schema() -> Value {
    let list = |title: &str, props: Value| json!({"type": "array", "items": {"title": title, "type": "object", "properties": props}});
    let point = vector3_schema();
    json!({"title": "foxglove.SceneEntity", "type": "object", "properties": {
        "timestamp": time_schema(),
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": {"type": "object", "title": "duration", "properties": {
            "sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0}}},
        "frame_locked": {"type": "boolean"},
        "metadata": list("foxglove.KeyValuePair", json!({"key": {"type": "string"}, "value": {"type": "string"}})),
        "arrows": {"type": "array", "items": {"title": "foxglove.ArrowPrimitive", "type": "object"}},
        "cubes": list("foxglove.CubePrimitive", json!({"pose": pose_schema(), "size": vector3_schema(), "color": color_schema()})),
        "spheres": {"type": "array", "items": {"title": "foxglove.SpherePrimitive", "type": "object"}},
        "cylinders": list("foxglove.CylinderPrimitive", json!({"pose": pose_schema(), "size": vector3_schema(),
            "bottom_scale": {"type": "number"}, "top_scale": {"type": "number"}, "color": color_schema()})),
        "lines": list("foxglove.LinePrimitive", json!({
            "type": {"title": "foxglove.LinePrimitive.Type", "oneOf": [
                {"title": "LINE_STRIP", "const": 0}, {"title": "LINE_LOOP", "const": 1},
                {"title": "LINE_LIST", "const": 2}]},
            "pose": pose_schema(), "thickness": {"type": "number"},
            "scale_invariant": {"type": "boolean"},
            "points": {"type": "array", "items": point}, "color": color_schema(),
            "colors": {"type": "array", "items": color_schema()},
            "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}})),
        "triangles": {"type": "array", "items": {"title": "foxglove.TriangleListPrimitive", "type": "object"}},
        "texts": list("foxglove.TextPrimitive", json!({"pose": pose_schema(), "billboard": {"type": "boolean"},
            "font_size": {"type": "number"}, "scale_invariant": {"type": "boolean"},
            "color": color_schema(), "text": {"type": "string"}})),
        "models": {"type": "array", "items": {"title": "foxglove.ModelPrimitive", "type": "object"}},
    }})
}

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
/// `foxglove.FrameTransform`, `foxglove.SceneUpdate`), as Foxglove's schema repository defines them (the optional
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
        "foxglove.SceneUpdate" => (
            "An update to the entities displayed in a 3D scene",
            json!({
                "deletions": {"type": "array", "items": {
                    "title": "foxglove.SceneEntityDeletion", "type": "object", "properties": {
                        "timestamp": time_schema(),
                        "type": {"title": "foxglove.SceneEntityDeletion.Type", "oneOf": [
                            {"title": "MATCHING_ID", "const": 0}, {"title": "ALL", "const": 1}]},
                        "id": {"type": "string"}}}},
                "entities": {"type": "array", "items": scene_entity_schema()},
            }),
            json!(["deletions", "entities"]),
        ),
        _ => return json!({}),
    };
    json!({"title": name, "description": description, "type": "object",
        "properties": props, "required": required})
}

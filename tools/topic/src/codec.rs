//! The JSON form of every floe sample: what `floe topic echo --json` prints, what
//! `floe record` writes into MCAP files (plus Foxglove's fields, see `floe-bag`) and what
//! `floe replay` reads back.
//!
//! - Every field of the `#[repr(C)]` struct appears under its Rust name; the header as
//!   `{"seq", "stamp_ns", "origin_stamp_ns"}`; `_pad` fields are left out.
//! - `f32` values are written with their shortest round-trip decimal (`0.1`, not
//!   `0.10000000149011612`) and read back bit for bit; JSON has no infinity or NaN, so
//!   non-finite values are `null` (a scan's no-return `+inf` is `null`, read back as `+inf`;
//!   any other `null` float reads back as NaN).
//! - In MCAP messages that follow one of Foxglove's schemas the header is `floe_header`
//!   (Foxglove takes a message with a top-level `header` for a ROS message); reading accepts
//!   both.
//! - The grid's cells are an array of `width * height` log-odds (`cells`), or, in MCAP files,
//!   the base64 string `data` of Foxglove's `foxglove.Grid` (one `int8` per cell); reading
//!   accepts both.
//!
//! ```
//! use floe_topic::codec::Codec;
//! use shared_types::{LaserScan, NO_RETURN};
//!
//! let mut scan = LaserScan::default();
//! scan.ranges[0] = 0.1;
//! scan.ranges[1] = NO_RETURN;
//! let json = scan.to_json();
//! assert_eq!(json["ranges"][0], serde_json::json!(0.1));
//! assert!(json["ranges"][1].is_null());
//!
//! let mut back = LaserScan::default();
//! back.decode_from(&json).unwrap();
//! assert_eq!(back, scan);
//! ```

use serde_json::{Map, Value, json};
use shared_types::{
    ACTIONS, Action, EStop, EpisodeStatus, GRID_CELLS, Goal, Header, LaserScan, NO_RETURN,
    OccupancyGrid, Pose2D, SCAN_BEAMS, Topic, TopicSample, TrajectoryOccupancy, WheelCommand,
    WheelTicks,
};

/// A JSON value could not be read back into a sample.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DecodeError {
    /// The field at fault (dotted path).
    pub field: String,
    /// What is wrong with it.
    pub problem: String,
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.problem)
    }
}

impl std::error::Error for DecodeError {}

fn err(field: &str, problem: impl Into<String>) -> DecodeError {
    DecodeError {
        field: field.to_owned(),
        problem: problem.into(),
    }
}

/// A floe sample type with a JSON form.
pub trait Codec: TopicSample {
    /// Every field, as JSON.
    fn to_json(&self) -> Value;
    /// Overwrites `self` with the fields of `v` (extra fields are ignored, missing ones are
    /// an error). Written in place, so a 64 KiB grid is decoded straight into a loan.
    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError>;
    /// A JSON Schema (draft 2020-12) of [`Codec::to_json`]'s output.
    fn json_schema() -> Value;
}

/// Generic code run for the sample type of a topic chosen at run time, with [`Codec`].
pub trait CodecVisitor {
    /// What the visit returns.
    type Output;
    /// Called with `T` = the sample type of `topic`.
    fn visit<T: Codec>(self, topic: Topic) -> Self::Output;
}

/// Runs `visitor` with the sample type of `topic` (like [`Topic::visit`], with [`Codec`]).
pub fn visit<V: CodecVisitor>(topic: Topic, visitor: V) -> V::Output {
    match topic {
        Topic::Scan => visitor.visit::<LaserScan>(topic),
        Topic::WheelTicks => visitor.visit::<WheelTicks>(topic),
        Topic::GroundTruth | Topic::PoseEstimate | Topic::Odom => visitor.visit::<Pose2D>(topic),
        Topic::Episode => visitor.visit::<EpisodeStatus>(topic),
        Topic::Grid => visitor.visit::<OccupancyGrid>(topic),
        Topic::TrajectoryOccupancy => visitor.visit::<TrajectoryOccupancy>(topic),
        Topic::Goal => visitor.visit::<Goal>(topic),
        Topic::Action => visitor.visit::<Action>(topic),
        Topic::WheelCommand => visitor.visit::<WheelCommand>(topic),
        Topic::EStop => visitor.visit::<EStop>(topic),
    }
}

// ---------------------------------------------------------------- numbers

/// An `f32` as JSON: its shortest round-trip decimal; `null` if not finite.
pub fn f32_json(x: f32) -> Value {
    if x.is_finite() {
        // `Display` of f32 is the shortest decimal that reads back as the same f32; as an
        // f64 it prints the same digits.
        let f: f64 = x.to_string().parse().unwrap_or(f64::from(x));
        Value::from(f)
    } else {
        Value::Null
    }
}

/// An `f64` as JSON; `null` if not finite.
pub fn f64_json(x: f64) -> Value {
    if x.is_finite() {
        Value::from(x)
    } else {
        Value::Null
    }
}

fn field<'a>(v: &'a Value, key: &str) -> Result<&'a Value, DecodeError> {
    match v {
        Value::Object(m) => m.get(key).ok_or_else(|| err(key, "missing")),
        _ => Err(err(key, "the message is not a JSON object")),
    }
}

fn as_f32(v: &Value, name: &str, null: f32) -> Result<f32, DecodeError> {
    match v {
        Value::Null => Ok(null),
        Value::Number(n) => {
            let f = n.as_f64().ok_or_else(|| err(name, "not a number"))?;
            // The shortest f64 decimal of a value written by `f32_json` is the f32's decimal:
            // parse it as f32 directly (no double rounding).
            Ok(f.to_string().parse::<f32>().unwrap_or(f as f32))
        }
        other => Err(err(name, format!("expected a number, got {other}"))),
    }
}

fn get_f32(v: &Value, key: &str) -> Result<f32, DecodeError> {
    as_f32(field(v, key)?, key, f32::NAN)
}

fn get_f64(v: &Value, key: &str) -> Result<f64, DecodeError> {
    match field(v, key)? {
        Value::Null => Ok(f64::NAN),
        Value::Number(n) => n.as_f64().ok_or_else(|| err(key, "not a number")),
        other => Err(err(key, format!("expected a number, got {other}"))),
    }
}

fn get_u64(v: &Value, key: &str) -> Result<u64, DecodeError> {
    field(v, key)?
        .as_u64()
        .ok_or_else(|| err(key, "expected an unsigned integer"))
}

fn get_u32(v: &Value, key: &str) -> Result<u32, DecodeError> {
    u32::try_from(get_u64(v, key)?).map_err(|_| err(key, "does not fit into 32 bits"))
}

fn get_i64(v: &Value, key: &str) -> Result<i64, DecodeError> {
    field(v, key)?
        .as_i64()
        .ok_or_else(|| err(key, "expected an integer"))
}

fn get_f32_array<const N: usize>(
    v: &Value,
    key: &str,
    null: f32,
    out: &mut [f32; N],
) -> Result<(), DecodeError> {
    let arr = field(v, key)?
        .as_array()
        .ok_or_else(|| err(key, "expected an array"))?;
    if arr.len() != N {
        return Err(err(key, format!("expected {N} values, got {}", arr.len())));
    }
    for (i, (o, x)) in out.iter_mut().zip(arr).enumerate() {
        *o = as_f32(x, &format!("{key}.{i}"), null)?;
    }
    Ok(())
}

fn f32_array(xs: &[f32]) -> Value {
    Value::Array(xs.iter().map(|x| f32_json(*x)).collect())
}

// ---------------------------------------------------------------- header

/// The header as JSON.
pub fn header_json(h: &Header) -> Value {
    json!({"seq": h.seq, "stamp_ns": h.stamp_ns, "origin_stamp_ns": h.origin_stamp_ns})
}

/// Reads the `header` object of a message (`floe_header` in MCAP messages that follow one of
/// Foxglove's schemas, where a top-level `header` would make Foxglove take them for ROS
/// messages).
pub fn decode_header(v: &Value) -> Result<Header, DecodeError> {
    let h = match v.get("floe_header") {
        Some(h) if v.get("header").is_none() => h,
        _ => field(v, "header")?,
    };
    let sub = |e: DecodeError| err(&format!("header.{}", e.field), e.problem);
    Ok(Header {
        seq: get_u64(h, "seq").map_err(sub)?,
        stamp_ns: get_u64(h, "stamp_ns").map_err(sub)?,
        origin_stamp_ns: get_u64(h, "origin_stamp_ns").map_err(sub)?,
    })
}

fn object(header: &Header, fields: Vec<(&str, Value)>) -> Value {
    let mut m = Map::new();
    m.insert("header".into(), header_json(header));
    for (k, v) in fields {
        m.insert(k.into(), v);
    }
    Value::Object(m)
}

// ---------------------------------------------------------------- schemas

fn header_schema() -> Value {
    json!({
        "type": "object",
        "description": "Common header: per-publisher sequence number, CLOCK_MONOTONIC stamps in ns",
        "properties": {
            "seq": {"type": "integer", "minimum": 0},
            "stamp_ns": {"type": "integer", "minimum": 0},
            "origin_stamp_ns": {"type": "integer", "minimum": 0,
                "description": "stamp of the scan that caused this sample"}
        },
        "required": ["seq", "stamp_ns", "origin_stamp_ns"]
    })
}

/// A JSON Schema object for a floe type: `header` plus `props` (name, schema), all required.
fn schema(title: &str, description: &str, props: &[(&str, Value)]) -> Value {
    let mut p = Map::new();
    p.insert("header".into(), header_schema());
    let mut required = vec![Value::from("header")];
    for (k, v) in props {
        p.insert((*k).into(), v.clone());
        required.push(Value::from(*k));
    }
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": Value::Object(p),
        "required": required,
    })
}

fn num(description: &str) -> Value {
    json!({"type": ["number", "null"], "description": description})
}

fn int(description: &str) -> Value {
    json!({"type": "integer", "description": description})
}

fn nums(n: usize, description: &str) -> Value {
    json!({"type": "array", "items": {"type": ["number", "null"]}, "minItems": n, "maxItems": n,
        "description": description})
}

// ---------------------------------------------------------------- the types

impl Codec for LaserScan {
    fn to_json(&self) -> Value {
        object(
            &self.header,
            vec![
                ("angle_min", f32_json(self.angle_min)),
                ("angle_increment", f32_json(self.angle_increment)),
                ("range_min", f32_json(self.range_min)),
                ("range_max", f32_json(self.range_max)),
                ("ranges", f32_array(&self.ranges)),
            ],
        )
    }

    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        self.header = decode_header(v)?;
        self.angle_min = get_f32(v, "angle_min")?;
        self.angle_increment = get_f32(v, "angle_increment")?;
        self.range_min = get_f32(v, "range_min")?;
        self.range_max = get_f32(v, "range_max")?;
        get_f32_array(v, "ranges", NO_RETURN, &mut self.ranges)
    }

    fn json_schema() -> Value {
        schema(
            Self::TYPE_NAME,
            "One 360-beam LIDAR revolution (robot frame, REP 103)",
            &[
                ("angle_min", num("angle of beam 0, rad")),
                ("angle_increment", num("angle between beams, rad")),
                ("range_min", num("m")),
                ("range_max", num("m")),
                (
                    "ranges",
                    nums(SCAN_BEAMS, "m; null = no return (+inf) or not finite"),
                ),
            ],
        )
    }
}

impl Codec for WheelTicks {
    fn to_json(&self) -> Value {
        object(
            &self.header,
            vec![
                ("left_ticks", self.left_ticks.into()),
                ("right_ticks", self.right_ticks.into()),
                ("tick", self.tick.into()),
                ("dt_s", f32_json(self.dt_s)),
                ("episode", self.episode.into()),
            ],
        )
    }

    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        self.header = decode_header(v)?;
        self.left_ticks = get_i64(v, "left_ticks")?;
        self.right_ticks = get_i64(v, "right_ticks")?;
        self.tick = get_u64(v, "tick")?;
        self.dt_s = get_f32(v, "dt_s")?;
        self.episode = get_u32(v, "episode")?;
        Ok(())
    }

    fn json_schema() -> Value {
        schema(
            Self::TYPE_NAME,
            "Cumulative wheel encoder counts (1200 ticks per revolution)",
            &[
                ("left_ticks", int("ticks since start")),
                ("right_ticks", int("ticks since start")),
                ("tick", int("simulator tick")),
                ("dt_s", num("control period, s")),
                ("episode", int("episode number")),
            ],
        )
    }
}

impl Codec for Pose2D {
    fn to_json(&self) -> Value {
        object(
            &self.header,
            vec![
                ("x", f64_json(self.x)),
                ("y", f64_json(self.y)),
                ("theta", f64_json(self.theta)),
                ("v", f64_json(self.v)),
                ("omega", f64_json(self.omega)),
            ],
        )
    }

    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        self.header = decode_header(v)?;
        self.x = get_f64(v, "x")?;
        self.y = get_f64(v, "y")?;
        self.theta = get_f64(v, "theta")?;
        self.v = get_f64(v, "v")?;
        self.omega = get_f64(v, "omega")?;
        Ok(())
    }

    fn json_schema() -> Value {
        schema(
            Self::TYPE_NAME,
            "Planar pose and body velocities (world frame, REP 103)",
            &[
                ("x", num("m")),
                ("y", num("m")),
                ("theta", num("rad, counter-clockwise from x")),
                ("v", num("forward velocity, m/s")),
                ("omega", num("angular velocity, rad/s")),
            ],
        )
    }
}

impl Codec for EpisodeStatus {
    fn to_json(&self) -> Value {
        let state_name = self
            .episode_state()
            .map_or("unknown", |s| s.name())
            .to_owned();
        object(
            &self.header,
            vec![
                ("episode", self.episode.into()),
                ("state", self.state.into()),
                ("state_name", state_name.into()),
                ("ticks", self.ticks.into()),
                ("sim_time_s", f64_json(self.sim_time_s)),
                ("path_length_m", f64_json(self.path_length_m)),
                ("distance_to_goal_m", f64_json(self.distance_to_goal_m)),
                ("min_clearance_m", f64_json(self.min_clearance_m)),
                ("e2e_p50_us", f64_json(self.e2e_p50_us)),
                ("e2e_p99_us", f64_json(self.e2e_p99_us)),
                ("e2e_max_us", f64_json(self.e2e_max_us)),
            ],
        )
    }

    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        self.header = decode_header(v)?;
        self.episode = get_u32(v, "episode")?;
        self.state = get_u32(v, "state")?;
        self.ticks = get_u64(v, "ticks")?;
        self.sim_time_s = get_f64(v, "sim_time_s")?;
        self.path_length_m = get_f64(v, "path_length_m")?;
        self.distance_to_goal_m = get_f64(v, "distance_to_goal_m")?;
        self.min_clearance_m = get_f64(v, "min_clearance_m")?;
        self.e2e_p50_us = get_f64(v, "e2e_p50_us")?;
        self.e2e_p99_us = get_f64(v, "e2e_p99_us")?;
        self.e2e_max_us = get_f64(v, "e2e_max_us")?;
        Ok(())
    }

    fn json_schema() -> Value {
        schema(
            Self::TYPE_NAME,
            "The simulator's running account of the current episode",
            &[
                ("episode", int("from 0")),
                ("state", int("0 running, 1 goal, 2 collision, 3 timeout")),
                ("state_name", json!({"type": "string"})),
                ("ticks", int("ticks so far")),
                ("sim_time_s", num("s")),
                ("path_length_m", num("m")),
                ("distance_to_goal_m", num("m")),
                ("min_clearance_m", num("m")),
                ("e2e_p50_us", num("scan-to-wheel-command latency, us")),
                ("e2e_p99_us", num("us")),
                ("e2e_max_us", num("us")),
            ],
        )
    }
}

impl Codec for OccupancyGrid {
    fn to_json(&self) -> Value {
        let n = self.in_use();
        object(
            &self.header,
            vec![
                ("width", self.width.into()),
                ("height", self.height.into()),
                ("resolution_m", f32_json(self.resolution_m)),
                ("origin_x", f64_json(self.origin_x)),
                ("origin_y", f64_json(self.origin_y)),
                (
                    "cells",
                    Value::Array(self.cells[..n].iter().map(|c| (*c).into()).collect()),
                ),
            ],
        )
    }

    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        self.header = decode_header(v)?;
        self.width = get_u32(v, "width")?;
        self.height = get_u32(v, "height")?;
        self.resolution_m = get_f32(v, "resolution_m")?;
        self.origin_x = get_f64(v, "origin_x")?;
        self.origin_y = get_f64(v, "origin_y")?;
        self._pad = 0;
        let n = self.width as usize * self.height as usize;
        if n > GRID_CELLS {
            return Err(err(
                "width",
                format!(
                    "{} x {} cells exceed the grid's {GRID_CELLS}",
                    self.width, self.height
                ),
            ));
        }
        self.cells.fill(0);
        let cells = &mut self.cells[..n];
        match v.get("cells") {
            Some(Value::Array(arr)) => {
                if arr.len() != n {
                    return Err(err(
                        "cells",
                        format!("expected {n} values, got {}", arr.len()),
                    ));
                }
                for (i, (c, x)) in cells.iter_mut().zip(arr).enumerate() {
                    *c = x
                        .as_i64()
                        .and_then(|x| i8::try_from(x).ok())
                        .ok_or_else(|| err(&format!("cells.{i}"), "expected an int8"))?;
                }
            }
            Some(_) => return Err(err("cells", "expected an array")),
            None => {
                let data = field(v, "data")?
                    .as_str()
                    .ok_or_else(|| err("data", "expected a base64 string"))?;
                let stride = v
                    .get("cell_stride")
                    .and_then(Value::as_u64)
                    .map_or(1, |s| s as usize);
                let bytes = base64_decode(data).ok_or_else(|| err("data", "invalid base64"))?;
                if stride == 0 || bytes.len() != n * stride {
                    return Err(err(
                        "data",
                        format!(
                            "expected {n} cells of {stride} bytes, got {} bytes",
                            bytes.len()
                        ),
                    ));
                }
                for (c, b) in cells.iter_mut().zip(bytes.chunks_exact(stride)) {
                    *c = b[0] as i8;
                }
            }
        }
        Ok(())
    }

    fn json_schema() -> Value {
        schema(
            Self::TYPE_NAME,
            "SLAM-lite occupancy grid: log-odds per cell (0 unknown, > 0 occupied, < 0 free), row-major from (origin_x, origin_y)",
            &[
                ("width", int("cells per row")),
                ("height", int("rows")),
                ("resolution_m", num("cell edge, m")),
                (
                    "origin_x",
                    num("world x of cell (0, 0)'s lower-left corner, m"),
                ),
                ("origin_y", num("world y, m")),
                (
                    "cells",
                    json!({"type": "array", "items": {"type": "integer", "minimum": -128, "maximum": 127}}),
                ),
            ],
        )
    }
}

impl OccupancyGridExt for OccupancyGrid {
    fn in_use(&self) -> usize {
        (self.width as usize * self.height as usize).min(GRID_CELLS)
    }
}

/// The part of the grid's cell array in use.
pub trait OccupancyGridExt {
    /// `width * height`, at most [`GRID_CELLS`].
    fn in_use(&self) -> usize;
}

impl Codec for TrajectoryOccupancy {
    fn to_json(&self) -> Value {
        object(
            &self.header,
            vec![
                ("priority", f32_array(&self.priority)),
                ("support", f32_array(&self.support)),
            ],
        )
    }

    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        self.header = decode_header(v)?;
        get_f32_array(v, "priority", f32::NAN, &mut self.priority)?;
        get_f32_array(v, "support", f32::NAN, &mut self.support)
    }

    fn json_schema() -> Value {
        schema(
            Self::TYPE_NAME,
            "Occupancy of each candidate trajectory's Priority and Support cells, per action",
            &[
                (
                    "priority",
                    nums(ACTIONS, "probability in [0, 1] per action"),
                ),
                ("support", nums(ACTIONS, "probability in [0, 1] per action")),
            ],
        )
    }
}

impl Codec for Goal {
    fn to_json(&self) -> Value {
        object(
            &self.header,
            vec![("x", f64_json(self.x)), ("y", f64_json(self.y))],
        )
    }

    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        self.header = decode_header(v)?;
        self.x = get_f64(v, "x")?;
        self.y = get_f64(v, "y")?;
        Ok(())
    }

    fn json_schema() -> Value {
        schema(
            Self::TYPE_NAME,
            "The navigation target (world frame)",
            &[("x", num("m")), ("y", num("m"))],
        )
    }
}

impl Codec for Action {
    fn to_json(&self) -> Value {
        object(
            &self.header,
            vec![
                ("index", self.index.into()),
                ("shield_mask", self.shield_mask.into()),
                ("v", f32_json(self.v)),
                ("omega", f32_json(self.omega)),
                ("q_values", f32_array(&self.q_values)),
            ],
        )
    }

    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        self.header = decode_header(v)?;
        self.index = get_u32(v, "index")?;
        self.shield_mask = get_u32(v, "shield_mask")?;
        self.v = get_f32(v, "v")?;
        self.omega = get_f32(v, "omega")?;
        get_f32_array(v, "q_values", f32::NAN, &mut self.q_values)?;
        self._pad = 0;
        Ok(())
    }

    fn json_schema() -> Value {
        schema(
            Self::TYPE_NAME,
            "The policy's decision",
            &[
                ("index", int("chosen action, 0..4")),
                (
                    "shield_mask",
                    int("bit a: action a masked by the safety shield"),
                ),
                ("v", num("m/s")),
                ("omega", num("rad/s")),
                ("q_values", nums(ACTIONS, "per action")),
            ],
        )
    }
}

impl Codec for WheelCommand {
    fn to_json(&self) -> Value {
        object(
            &self.header,
            vec![
                ("left_rad_s", f32_json(self.left_rad_s)),
                ("right_rad_s", f32_json(self.right_rad_s)),
                ("flags", self.flags.into()),
            ],
        )
    }

    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        self.header = decode_header(v)?;
        self.left_rad_s = get_f32(v, "left_rad_s")?;
        self.right_rad_s = get_f32(v, "right_rad_s")?;
        self.flags = get_u32(v, "flags")?;
        self._pad = 0;
        Ok(())
    }

    fn json_schema() -> Value {
        schema(
            Self::TYPE_NAME,
            "Wheel speed set-points after the drive's limits",
            &[
                ("left_rad_s", num("rad/s")),
                ("right_rad_s", num("rad/s")),
                ("flags", int("bit 0 watchdog stop, bit 1 e-stop latched")),
            ],
        )
    }
}

impl Codec for EStop {
    fn to_json(&self) -> Value {
        object(&self.header, vec![("engaged", self.engaged.into())])
    }

    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        self.header = decode_header(v)?;
        self.engaged = get_u32(v, "engaged")?;
        self._pad = 0;
        Ok(())
    }

    fn json_schema() -> Value {
        schema(
            Self::TYPE_NAME,
            "Emergency stop request",
            &[("engaged", int("1 latches the e-stop, 0 releases it"))],
        )
    }
}

// ---------------------------------------------------------------- base64

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 with padding (what JSON-encoded Foxglove `bytes` fields use).
pub fn base64_encode(bytes: &[u8]) -> String {
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        out.push(B64[(n >> 18) as usize & 63] as char);
        out.push(B64[(n >> 12) as usize & 63] as char);
        out.push(if c.len() > 1 {
            B64[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if c.len() > 2 {
            B64[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

/// Decodes standard base64 (padding optional); `None` if it is not base64.
pub fn base64_decode(s: &str) -> Option<Vec<u8>> {
    fn val(c: u8) -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    }
    let s = s.trim_end_matches('=').as_bytes();
    if s.len() % 4 == 1 {
        return None;
    }
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    for c in s.chunks(4) {
        let mut n = 0u32;
        for (i, b) in c.iter().enumerate() {
            n |= val(*b)? << (18 - 6 * i);
        }
        out.push((n >> 16) as u8);
        if c.len() > 2 {
            out.push((n >> 8) as u8);
        }
        if c.len() > 3 {
            out.push(n as u8);
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    struct RoundTrip;
    impl CodecVisitor for RoundTrip {
        type Output = ();
        fn visit<T: Codec>(self, topic: Topic) {
            // a sample with distinct non-zero values in every byte-sized field is hard to
            // build generically: check the default and the schema's required keys instead
            let mut s = T::default();
            s.header_mut().seq = 7;
            s.header_mut().stamp_ns = u64::MAX - 3;
            s.header_mut().origin_stamp_ns = 12;
            let j = s.to_json();
            let mut back = T::default();
            back.decode_from(&j)
                .unwrap_or_else(|e| panic!("{topic}: {e}"));
            assert_eq!(format!("{back:?}"), format!("{s:?}"), "{topic}");
            let schema = T::json_schema();
            for k in schema["required"].as_array().unwrap() {
                assert!(j.get(k.as_str().unwrap()).is_some(), "{topic}: {k}");
            }
        }
    }

    #[test]
    fn every_type_round_trips() {
        for t in Topic::all() {
            visit(*t, RoundTrip);
        }
    }

    #[test]
    fn floats_are_exact_and_short() {
        for x in [
            0.1f32,
            1.0e-7,
            3.4028235e38,
            -0.0,
            12.345678,
            f32::MIN_POSITIVE,
        ] {
            let j = f32_json(x);
            assert_eq!(as_f32(&j, "x", 0.0).unwrap().to_bits(), x.to_bits(), "{x}");
        }
        assert_eq!(f32_json(0.1).to_string(), "0.1");
        assert!(f32_json(f32::NAN).is_null());
    }

    #[test]
    fn grid_reads_cells_or_base64() {
        let mut g = OccupancyGrid::new_boxed();
        g.set_geometry(0.05, -6.4, 1.0);
        g.cells[0] = -40;
        g.cells[GRID_CELLS - 1] = 60;
        let j = g.to_json();
        let mut back = OccupancyGrid::new_boxed();
        back.decode_from(&j).unwrap();
        assert!(*back == *g);
        let mut m = j.as_object().unwrap().clone();
        m.remove("cells");
        let bytes: Vec<u8> = g.cells.iter().map(|c| *c as u8).collect();
        m.insert("data".into(), base64_encode(&bytes).into());
        let mut back = OccupancyGrid::new_boxed();
        back.decode_from(&Value::Object(m)).unwrap();
        assert!(*back == *g);
    }

    #[test]
    fn base64_matches_the_rfc() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64_encode(raw.as_bytes()), enc);
            assert_eq!(base64_decode(enc).unwrap(), raw.as_bytes());
        }
        assert_eq!(base64_decode("Zm9v!"), None);
    }

    #[test]
    fn bad_messages_name_the_field() {
        let mut s = LaserScan::default();
        let e = s.decode_from(&json!({"header": {"seq": 1}})).unwrap_err();
        assert_eq!(e.field, "header.stamp_ns");
        let mut j = LaserScan::default().to_json();
        j["ranges"] = json!([1.0]);
        assert!(s.decode_from(&j).unwrap_err().to_string().contains("360"));
        assert!(s.decode_from(&json!(3)).is_err());
    }
}

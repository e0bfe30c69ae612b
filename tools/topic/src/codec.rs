//! The JSON form of every floe sample: what `floe topic echo --json` prints, what
//! `floe record` writes into MCAP files (plus Foxglove's fields, see `floe-bag`) and what
//! `floe replay` reads back.
//!
//! The form is derived: the sample types' `serde` derives and JSON Schemas (feature `wire`
//! of `shared_types`, helpers in [`shared_types::wire`]). [`Codec`] is implemented for every
//! sample type; [`visit`] picks the type of a topic chosen at run time, from the topic table.
//!
//! - Every field of the `#[repr(C)]` struct appears under its Rust name; the header as
//!   `{"seq", "stamp_ns", "origin_stamp_ns"}`; `_pad` fields are left out; the episode
//!   status adds `state_name`.
//! - `f32` values are written with their shortest round-trip decimal (`0.1`, not
//!   `0.10000000149011612`) and read back bit for bit; JSON has no infinity or NaN, so
//!   non-finite values are `null` (a scan's no-return `+inf` is `null`, read back as `+inf`;
//!   any other `null` float reads back as NaN).
//! - In MCAP messages that follow one of Foxglove's schemas the header is `floe_header`
//!   (Foxglove takes a message with a top-level `header` for a ROS message); reading accepts
//!   both.
//! - The grid's cells are an array of log-odds (`cells`), or, in MCAP files, the base64
//!   string `data` of Foxglove's `foxglove.Grid` (one `int8` per cell, the `width * height`
//!   cells in use); reading accepts both.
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
//! let back = LaserScan::from_json(&json).unwrap();
//! assert_eq!(back, scan);
//! assert_eq!(LaserScan::schema()["title"], "floe::LaserScan::v1");
//! ```

use schemars::generate::SchemaSettings;
use serde::Deserialize;
use serde_json::Value;
use shared_types::{Header, Topic, WireSample, WireVisitor};

/// A JSON message could not be read back into a sample.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("field `{field}`: {problem}")]
pub struct DecodeError {
    /// The field at fault (dotted path, `.` for the message itself).
    pub field: String,
    /// What is wrong with it.
    pub problem: String,
}

impl<E: std::fmt::Display> From<serde_path_to_error::Error<E>> for DecodeError {
    fn from(e: serde_path_to_error::Error<E>) -> Self {
        DecodeError {
            field: e.path().to_string(),
            problem: e.inner().to_string(),
        }
    }
}

/// A floe sample type with a JSON form; implemented for every [`WireSample`].
pub trait Codec: WireSample {
    /// Every field, as JSON.
    fn to_json(&self) -> Value {
        // A sample's serialisation cannot fail: plain numbers and arrays, string keys.
        serde_json::to_value(self).unwrap_or(Value::Null)
    }

    /// The sample in `v` (unknown fields are ignored, missing ones are an error).
    fn from_json(v: &Value) -> Result<Self, DecodeError> {
        Ok(serde_path_to_error::deserialize(v)?)
    }

    /// The sample in the JSON text `bytes`.
    fn from_json_slice(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut de = serde_json::Deserializer::from_slice(bytes);
        let sample = serde_path_to_error::deserialize(&mut de)?;
        de.end().map_err(|e| DecodeError {
            field: ".".into(),
            problem: e.to_string(),
        })?;
        Ok(sample)
    }

    /// Overwrites `self` with the sample in `v` (e.g. a shared-memory loan).
    fn decode_from(&mut self, v: &Value) -> Result<(), DecodeError> {
        *self = Self::from_json(v)?;
        Ok(())
    }

    /// The JSON Schema (draft 2020-12, derived, subschemas inlined) of
    /// [`Codec::to_json`]'s output, titled with the versioned type name.
    fn schema() -> Value {
        let mut schema = SchemaSettings::draft2020_12()
            .with(|s| s.inline_subschemas = true)
            .into_generator()
            .into_root_schema_for::<Self>();
        schema.insert("title".into(), Self::TYPE_NAME.into());
        schema.to_value()
    }
}

impl<T: WireSample> Codec for T {}

/// Generic code run for the sample type of a topic chosen at run time, with [`Codec`].
pub trait CodecVisitor {
    /// What the visit returns.
    type Output;
    /// Called with `T` = the sample type of `topic`.
    fn visit<T: Codec>(self, topic: Topic) -> Self::Output;
}

/// Runs `visitor` with the sample type of `topic` (from the topic table, see
/// [`Topic::visit_wire`]).
pub fn visit<V: CodecVisitor>(topic: Topic, visitor: V) -> V::Output {
    struct Adapter<V>(V);
    impl<V: CodecVisitor> WireVisitor for Adapter<V> {
        type Output = V::Output;
        fn visit<T: WireSample>(self, topic: Topic) -> V::Output {
            self.0.visit::<T>(topic)
        }
    }
    topic.visit_wire(Adapter(visitor))
}

/// The header as JSON.
pub fn header_json(h: &Header) -> Value {
    serde_json::to_value(h).unwrap_or(Value::Null)
}

/// Reads the `header` object of a message (`floe_header` in MCAP messages that follow one of
/// Foxglove's schemas, where a top-level `header` would make Foxglove take them for ROS
/// messages).
pub fn decode_header(v: &Value) -> Result<Header, DecodeError> {
    let (key, h) = match (v.get("header"), v.get("floe_header")) {
        (Some(h), _) => ("header", h),
        (None, Some(h)) => ("floe_header", h),
        (None, None) => {
            return Err(DecodeError {
                field: "header".into(),
                problem: "missing".into(),
            });
        }
    };
    Header::deserialize(h).map_err(|e| DecodeError {
        field: key.into(),
        problem: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use shared_types::{EpisodeStatus, GRID_CELLS, LaserScan, OccupancyGrid};

    struct RoundTrip;
    impl CodecVisitor for RoundTrip {
        type Output = ();
        fn visit<T: Codec>(self, topic: Topic) {
            let mut s = T::default();
            s.header_mut().seq = 7;
            s.header_mut().stamp_ns = u64::MAX - 3;
            s.header_mut().origin_stamp_ns = 12;
            let j = s.to_json();
            let back = T::from_json(&j).unwrap_or_else(|e| panic!("{topic}: {e}"));
            assert_eq!(format!("{back:?}"), format!("{s:?}"), "{topic}");
            // the schema describes exactly the fields written
            let schema = T::schema();
            assert_eq!(schema["title"], T::TYPE_NAME, "{topic}");
            let props = schema["properties"].as_object().unwrap();
            let fields = j.as_object().unwrap();
            assert_eq!(
                props.keys().collect::<Vec<_>>(),
                fields.keys().collect::<Vec<_>>(),
                "{topic}"
            );
            for k in schema["required"].as_array().unwrap() {
                assert!(j.get(k.as_str().unwrap()).is_some(), "{topic}: {k}");
            }
            assert!(
                !schema.to_string().contains("$ref"),
                "{topic}: inlined: {schema}"
            );
        }
    }

    #[test]
    fn json_is_what_users_saw_before() {
        let mut e = EpisodeStatus {
            state: 2,
            min_clearance_m: f64::INFINITY,
            sim_time_s: 0.25,
            ..EpisodeStatus::default()
        };
        let j = e.to_json();
        assert_eq!(j["state"], 2);
        assert_eq!(j["state_name"], "collision");
        assert!(j["min_clearance_m"].is_null());
        assert_eq!(j["sim_time_s"], 0.25);
        assert_eq!(
            j["header"],
            json!({"seq": 0, "stamp_ns": 0, "origin_stamp_ns": 0})
        );
        e.state = 9;
        assert_eq!(e.to_json()["state_name"], "unknown");
        let back = EpisodeStatus::from_json(&j).unwrap();
        assert_eq!(back.state, 2);
        assert!(back.min_clearance_m.is_nan(), "null reads back as NaN");

        let scan = LaserScan {
            angle_increment: 0.1,
            ..LaserScan::default()
        };
        let text = serde_json::to_string(&scan).unwrap();
        assert!(text.contains("\"angle_increment\":0.1,"), "{text}");
        assert_eq!(LaserScan::from_json_slice(text.as_bytes()).unwrap(), scan);
        assert!(!text.contains("_pad"));
    }

    /// Runs `f` on a thread with a large stack: a grid decodes through 64 KiB values, which
    /// in unoptimised builds need more than a test thread's 2 MiB.
    fn with_big_stack(f: impl FnOnce() + Send + 'static) {
        std::thread::Builder::new()
            .stack_size(32 << 20)
            .spawn(f)
            .unwrap()
            .join()
            .unwrap();
    }

    #[test]
    fn every_type_round_trips() {
        with_big_stack(|| {
            for t in Topic::all() {
                visit(*t, RoundTrip);
            }
        });
    }

    #[test]
    fn grid_reads_cells_or_base64() {
        with_big_stack(grid_reads_cells_or_base64_);
    }

    fn grid_reads_cells_or_base64_() {
        use base64::Engine as _;
        let mut g = OccupancyGrid::new_boxed();
        g.set_geometry(0.05, -6.4, 1.0);
        g.cells[0] = -40;
        g.cells[GRID_CELLS - 1] = 60;
        let j = g.to_json();
        assert_eq!(j["cells"].as_array().unwrap().len(), GRID_CELLS);
        let back = OccupancyGrid::from_json(&j).unwrap();
        assert!(back == *g);
        let mut m = j.as_object().unwrap().clone();
        m.remove("cells");
        let bytes: Vec<u8> = g.cells.iter().map(|c| *c as u8).collect();
        m.insert(
            "data".into(),
            base64::engine::general_purpose::STANDARD
                .encode(&bytes)
                .into(),
        );
        let back = OccupancyGrid::from_json(&Value::Object(m.clone())).unwrap();
        assert!(back == *g);
        m.insert("data".into(), "Zm9v!".into());
        let e = OccupancyGrid::from_json(&Value::Object(m)).unwrap_err();
        assert_eq!(e.field, "data", "{e}");
        assert!(e.problem.contains("base64"), "{e}");
    }

    #[test]
    fn bad_messages_name_the_field() {
        let e = LaserScan::from_json(&json!({"header": {"seq": 1}})).unwrap_err();
        assert_eq!(e.field, "header", "{e}");
        assert!(e.problem.contains("stamp_ns"), "{e}");
        let mut j = LaserScan::default().to_json();
        j["ranges"] = json!([1.0]);
        let e = LaserScan::from_json(&j).unwrap_err();
        assert_eq!(e.field, "ranges");
        assert!(e.to_string().contains("360"), "{e}");
        j["ranges"] = LaserScan::default().to_json()["ranges"].clone();
        j["range_max"] = json!("far");
        assert_eq!(LaserScan::from_json(&j).unwrap_err().field, "range_max");
        assert!(LaserScan::from_json(&json!(3)).is_err());
        assert!(LaserScan::from_json_slice(b"{").is_err());
    }

    #[test]
    fn the_header_may_be_floe_header() {
        let h = Header {
            seq: 1,
            stamp_ns: 2,
            origin_stamp_ns: 3,
        };
        let mut j = LaserScan::default().to_json();
        let inner = j.as_object_mut().unwrap().remove("header").unwrap();
        j["floe_header"] = header_json(&h);
        assert_eq!(decode_header(&j), Ok(h));
        assert_eq!(LaserScan::from_json(&j).unwrap().header, h);
        j["header"] = inner;
        assert!(LaserScan::from_json(&j).is_err(), "both: ambiguous");
        assert_eq!(decode_header(&json!({})).unwrap_err().field, "header");
    }
}

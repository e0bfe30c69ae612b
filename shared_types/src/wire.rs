//! The JSON form of the samples (feature `wire`): the field-level `serde` helpers the sample
//! types' derives use, where JSON needs more than the default.
//!
//! - Floats: JSON has no infinity or NaN, so a non-finite value is `null`. `null` reads back
//!   as NaN, except in a scan's `ranges`, where it is the no-return `+inf`
//!   ([`NO_RETURN`](crate::NO_RETURN)), the only non-finite value a healthy scan holds.
//! - `f32` values are written as their shortest round-trip decimal (`0.1`, not
//!   `0.10000000149011612`, also through a `serde_json::Value`) and read back bit for bit.
//! - Fixed arrays of any length (serde's own stop at 32): the 360 ranges, the 65,536 grid
//!   cells. The grid's cells read as an array of log-odds or as the base64 string of one
//!   byte per cell (what Foxglove's `foxglove.Grid` calls `data`).
//! - [`EpisodeStatus`](crate::EpisodeStatus) writes the name of its state (`state_name`) next
//!   to the number; reading ignores it.
//!
//! The helpers never allocate for a float (the decimal is formatted on the stack).
//!
//! ```
//! use shared_types::{LaserScan, NO_RETURN};
//!
//! let mut scan = LaserScan::default();
//! scan.angle_increment = 0.1;
//! scan.ranges[1] = NO_RETURN;
//! scan.ranges[2] = f32::NAN; // garbage: written as null, read as no-return
//! let json = serde_json::to_value(&scan).unwrap();
//! assert_eq!(json["angle_increment"], serde_json::json!(0.1));
//! assert!(json["ranges"][1].is_null());
//!
//! let back: LaserScan = serde_json::from_value(json).unwrap();
//! assert_eq!(back.angle_increment.to_bits(), 0.1f32.to_bits());
//! assert_eq!(back.ranges[1], NO_RETURN);
//! assert_eq!(back.ranges[2], NO_RETURN);
//! ```

use core::fmt::{self, Write as _};

use base64::Engine as _;
use schemars::{JsonSchema, Schema, SchemaGenerator, json_schema};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::ser::{SerializeTuple, Serializer};
use serde::{Deserialize, Serialize};

/// A float as floe writes it into JSON.
pub trait WireFloat: Copy {
    /// The JSON number (`None`: not finite, written as `null`).
    fn to_wire(self) -> Option<f64>;
    /// The value of a JSON number; `null` is `if_null`.
    fn from_wire(v: Option<f64>, if_null: Self) -> Self;
    /// NaN.
    const NAN: Self;
}

/// A decimal formatted on the stack.
struct Digits {
    buf: [u8; 40],
    len: usize,
}

impl Digits {
    fn of(x: impl fmt::LowerExp) -> Self {
        let mut d = Digits {
            buf: [0; 40],
            len: 0,
        };
        // `{:e}` without a precision is the shortest decimal that reads back as `x`; at most
        // 24 characters for an f64, so the buffer never overflows.
        let _ = write!(d, "{x:e}");
        d
    }

    fn as_str(&self) -> &str {
        core::str::from_utf8(&self.buf[..self.len]).unwrap_or("")
    }
}

impl fmt::Write for Digits {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let end = self.len + s.len();
        let dst = self.buf.get_mut(self.len..end).ok_or(fmt::Error)?;
        dst.copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

impl WireFloat for f32 {
    fn to_wire(self) -> Option<f64> {
        // The f64 nearest to the f32's shortest decimal prints as that decimal.
        self.is_finite()
            .then(|| Digits::of(self).as_str().parse().unwrap_or(f64::from(self)))
    }

    fn from_wire(v: Option<f64>, if_null: Self) -> Self {
        let Some(v) = v else { return if_null };
        let narrow = v as f32;
        if f64::from(narrow) == v || !v.is_finite() {
            return narrow;
        }
        // Parse the decimal as an f32 directly: rounding it to f64 and then to f32 could
        // round twice.
        Digits::of(v).as_str().parse().unwrap_or(narrow)
    }

    const NAN: Self = f32::NAN;
}

impl WireFloat for f64 {
    fn to_wire(self) -> Option<f64> {
        self.is_finite().then_some(self)
    }

    fn from_wire(v: Option<f64>, if_null: Self) -> Self {
        v.unwrap_or(if_null)
    }

    const NAN: Self = f64::NAN;
}

/// One float: non-finite as `null`, `null` read as NaN (`#[serde(with = "wire::float")]`).
pub mod float {
    use super::*;

    /// Writes `x` (non-finite: `null`).
    pub fn serialize<F: WireFloat, S: Serializer>(x: &F, s: S) -> Result<S::Ok, S::Error> {
        x.to_wire().serialize(s)
    }

    /// Reads a number or `null` (NaN).
    pub fn deserialize<'de, F: WireFloat, D: Deserializer<'de>>(d: D) -> Result<F, D::Error> {
        Option::<f64>::deserialize(d).map(|v| F::from_wire(v, F::NAN))
    }
}

fn serialize_floats<S: Serializer, const N: usize>(xs: &[f32; N], s: S) -> Result<S::Ok, S::Error> {
    let mut t = s.serialize_tuple(N)?;
    for x in xs {
        t.serialize_element(&x.to_wire())?;
    }
    t.end()
}

struct FloatsVisitor<const N: usize>(f32);

impl<'de, const N: usize> Visitor<'de> for FloatsVisitor<N> {
    type Value = [f32; N];

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "an array of {N} numbers or nulls")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f32; N], A::Error> {
        let mut out = [0.0; N];
        for (i, o) in out.iter_mut().enumerate() {
            let v: Option<f64> = seq
                .next_element()?
                .ok_or_else(|| de::Error::invalid_length(i, &self))?;
            *o = f32::from_wire(v, self.0);
        }
        if seq.next_element::<de::IgnoredAny>()?.is_some() {
            return Err(de::Error::invalid_length(N + 1, &self));
        }
        Ok(out)
    }
}

/// An array of `f32` of any length: non-finite as `null`, `null` read as NaN.
pub mod floats {
    use super::*;

    /// Writes every value (non-finite: `null`).
    pub fn serialize<S: Serializer, const N: usize>(
        xs: &[f32; N],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        serialize_floats(xs, s)
    }

    /// Reads exactly `N` numbers or `null`s (NaN).
    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<[f32; N], D::Error> {
        d.deserialize_seq(FloatsVisitor::<N>(f32::NAN))
    }
}

/// A scan's ranges: non-finite as `null`, `null` read as the no-return `+inf`.
pub mod ranges {
    use super::*;

    /// Writes every range (non-finite: `null`), as [`super::floats`] does.
    pub use super::floats::serialize;

    /// Reads exactly `N` numbers or `null`s ([`NO_RETURN`](crate::NO_RETURN)).
    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<[f32; N], D::Error> {
        d.deserialize_seq(FloatsVisitor::<N>(crate::NO_RETURN))
    }

    /// The schema: `N` numbers or `null`s.
    pub fn schema<const N: usize>(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "array",
            "items": {"type": ["number", "null"], "format": "float"},
            "minItems": N,
            "maxItems": N,
        })
    }
}

/// The grid's cells: written as an array of log-odds; read from such an array or from the
/// base64 string of one byte per cell (`foxglove.Grid`'s `data`). Either may hold fewer
/// cells than the grid (the cells in use, `width * height`); the rest read as unknown (0).
pub mod cells {
    use super::*;

    /// Writes every cell as an integer.
    pub fn serialize<S: Serializer, const N: usize>(
        cells: &[i8; N],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(N)?;
        for c in cells {
            t.serialize_element(c)?;
        }
        t.end()
    }

    struct CellsVisitor<const N: usize>;

    impl<'de, const N: usize> Visitor<'de> for CellsVisitor<N> {
        type Value = [i8; N];

        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(
                f,
                "at most {N} log-odds: an array of int8, or a base64 string of one byte per cell"
            )
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[i8; N], A::Error> {
            let mut out = [crate::LOG_ODDS_UNKNOWN; N];
            let mut n = 0;
            while let Some(c) = seq.next_element::<i8>()? {
                *out.get_mut(n)
                    .ok_or_else(|| de::Error::invalid_length(n + 1, &self))? = c;
                n += 1;
            }
            Ok(out)
        }

        fn visit_str<E: de::Error>(self, s: &str) -> Result<[i8; N], E> {
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(s)
                .map_err(|e| E::custom(format_args!("invalid base64: {e}")))?;
            if bytes.len() > N {
                return Err(E::invalid_length(bytes.len(), &self));
            }
            let mut out = [crate::LOG_ODDS_UNKNOWN; N];
            for (o, b) in out.iter_mut().zip(bytes) {
                *o = b as i8;
            }
            Ok(out)
        }
    }

    /// Reads an array of at most `N` int8, or a base64 string of at most `N` bytes.
    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<[i8; N], D::Error> {
        d.deserialize_any(CellsVisitor::<N>)
    }

    /// The schema: log-odds in `[-128, 127]`.
    pub fn schema<const N: usize>(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "array",
            "items": {"type": "integer", "format": "int8", "minimum": -128, "maximum": 127},
            "maxItems": N,
        })
    }
}

/// [`EpisodeStatus::state`](crate::EpisodeStatus::state) with its name next to it
/// (`#[serde(flatten, with = "wire::episode_state")]`).
pub mod episode_state {
    use super::*;
    use crate::EpisodeState;

    #[derive(Serialize)]
    struct Written {
        state: u32,
        state_name: &'static str,
    }

    #[derive(Deserialize)]
    struct Read {
        state: u32,
    }

    /// Writes `state` and `state_name` (`unknown` for a number that is no state).
    pub fn serialize<S: Serializer>(state: &u32, s: S) -> Result<S::Ok, S::Error> {
        Written {
            state: *state,
            state_name: EpisodeState::try_from(*state).map_or("unknown", EpisodeState::name),
        }
        .serialize(s)
    }

    /// Reads `state` (the name is ignored).
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
        Read::deserialize(d).map(|r| r.state)
    }

    /// The schema of the two fields.
    #[derive(JsonSchema)]
    #[allow(dead_code)]
    pub struct Fields {
        /// 0 running, 1 goal, 2 collision, 3 timeout.
        state: u32,
        /// `running`, `goal`, `collision`, `timeout`, or `unknown`.
        state_name: String,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_is_short_and_exact() {
        for x in [
            0.1f32,
            1.0e-7,
            3.4028235e38,
            -0.0,
            12.345678,
            f32::MIN_POSITIVE,
            1.0e-45,
            -f32::from_bits(5),
            16_777_217.0,
        ] {
            let w = x.to_wire().unwrap();
            assert_eq!(f32::from_wire(Some(w), 0.0).to_bits(), x.to_bits(), "{x}");
            let text = serde_json::to_string(&w).unwrap();
            let back: f64 = serde_json::from_str(&text).unwrap();
            assert_eq!(
                f32::from_wire(Some(back), 0.0).to_bits(),
                x.to_bits(),
                "{x}"
            );
        }
        assert_eq!(serde_json::to_string(&0.1f32.to_wire()).unwrap(), "0.1");
        assert_eq!(f32::NAN.to_wire(), None);
        assert_eq!(f32::INFINITY.to_wire(), None);
        assert!(f32::from_wire(None, f32::NAN).is_nan());
        assert_eq!(f64::from_wire(Some(0.1), 0.0), 0.1);
    }

    #[test]
    fn every_f32_bit_pattern_sampled_round_trips() {
        // a stride through all 2^32 patterns, finite ones only
        let mut bits = 1u32;
        while let Some(next) = bits.checked_add(65_521) {
            let x = f32::from_bits(bits);
            if x.is_finite() {
                let w = x.to_wire().unwrap();
                assert_eq!(f32::from_wire(Some(w), 0.0).to_bits(), bits, "{x:e}");
            }
            bits = next;
        }
    }
}

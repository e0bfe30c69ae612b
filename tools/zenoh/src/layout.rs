//! The byte layout of every floe sample type, as the bridge sends it: the `#[repr(C)]`
//! struct's bytes on a little-endian host (x86_64, aarch64), no padding. A receiver in any
//! language decodes a payload with these offsets (`docs/NETWORK.md` shows the table, and a
//! test keeps it equal to [`markdown`]).
//!
//! ```
//! use floe_zenoh::layout::{layouts, markdown};
//!
//! let scan = layouts().into_iter().find(|l| l.type_name == "floe::LaserScan::v1").unwrap();
//! assert_eq!(scan.size, 1480);
//! assert_eq!(scan.fields.iter().find(|f| f.name == "ranges").unwrap().offset, 40);
//! assert!(markdown().contains("| `floe::Goal::v1` | 40 |"));
//! ```

use core::mem::offset_of;

use shared_types::{
    Action, EStop, EpisodeStatus, Goal, LaserScan, OccupancyGrid, People, Person, Pose2D, Topic,
    TopicSample, TrajectoryOccupancy, WheelCommand, WheelTicks,
};

/// One field: its name, byte offset and little-endian type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// The Rust field name.
    pub name: &'static str,
    /// Bytes from the start of the sample.
    pub offset: usize,
    /// Its size, bytes.
    pub bytes: usize,
    /// `u64`, `f32`, `f32 x 360`, ... (little-endian).
    pub kind: &'static str,
}

/// One sample type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    /// The versioned type name (the Zenoh encoding's schema).
    pub type_name: &'static str,
    /// The topics that carry it.
    pub topics: Vec<&'static str>,
    /// Its size, bytes.
    pub size: usize,
    /// Its fields after the 24-byte header, in order.
    pub fields: Vec<Field>,
}

macro_rules! layout {
    ($ty:ty; $($field:ident: $kind:literal),* $(,)?) => {
        Layout {
            type_name: <$ty as TopicSample>::TYPE_NAME,
            topics: Topic::all()
                .iter()
                .filter(|t| t.type_name() == <$ty as TopicSample>::TYPE_NAME)
                .map(|t| t.name())
                .collect(),
            size: size_of::<$ty>(),
            fields: vec![$(Field {
                name: stringify!($field),
                offset: offset_of!($ty, $field),
                bytes: size_of_val(&<$ty>::default().$field),
                kind: $kind,
            }),*],
        }
    };
}

/// Every sample type's layout, in the topic table's order.
pub fn layouts() -> Vec<Layout> {
    vec![
        layout!(LaserScan; angle_min: "f32", angle_increment: "f32", range_min: "f32",
            range_max: "f32", ranges: "f32 x 360 (no return: +inf)"),
        layout!(WheelTicks; left_ticks: "i64", right_ticks: "i64", tick: "u64", dt_s: "f32",
            episode: "u32"),
        layout!(Pose2D; x: "f64", y: "f64", theta: "f64", v: "f64", omega: "f64"),
        layout!(People; count: "u32", _pad: "u32", people: "16 x (x, y, radius, speed: f32)"),
        layout!(EpisodeStatus; episode: "u32", state: "u32 (0 running, 1 goal, 2 collision, 3 timeout)",
            ticks: "u64", sim_time_s: "f64", path_length_m: "f64", distance_to_goal_m: "f64",
            min_clearance_m: "f64", e2e_p50_us: "f64", e2e_p99_us: "f64", e2e_max_us: "f64"),
        layout!(OccupancyGrid; width: "u32", height: "u32", resolution_m: "f32", _pad: "u32",
            origin_x: "f64", origin_y: "f64", cells: "i8 x 65536 (log-odds, row-major)"),
        layout!(TrajectoryOccupancy; priority: "f32 x 5", support: "f32 x 5"),
        layout!(Goal; x: "f64 (both NaN: no goal)", y: "f64"),
        layout!(Action; index: "u32", shield_mask: "u32", v: "f32", omega: "f32",
            q_values: "f32 x 5", _pad: "u32"),
        layout!(WheelCommand; left_rad_s: "f32", right_rad_s: "f32", flags: "u32", _pad: "u32"),
        layout!(EStop; engaged: "u32 (0 or 1)", _pad: "u32"),
    ]
}

/// The layouts as the Markdown table `docs/NETWORK.md` shows.
pub fn markdown() -> String {
    let mut s = String::from(
        "| type | size | topics | fields after the header: offset name (type) |\n|---|---|---|---|\n",
    );
    for l in layouts() {
        let fields: Vec<String> = l
            .fields
            .iter()
            .map(|f| format!("{} `{}` ({})", f.offset, f.name, f.kind))
            .collect();
        let topics: Vec<String> = l.topics.iter().map(|t| format!("`{t}`")).collect();
        s.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            l.type_name,
            l.size,
            topics.join(", "),
            fields.join("; ")
        ));
    }
    s
}

// a person's four f32: the table's "16 x (x, y, radius, speed)"
const _: () = assert!(size_of::<Person>() == 16 && offset_of!(Person, speed) == 12);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_type_is_laid_out_and_its_fields_fill_it() {
        let all = layouts();
        for t in Topic::all() {
            assert!(
                all.iter()
                    .any(|l| l.type_name == t.type_name() && l.size == t.payload_size()),
                "{t}"
            );
        }
        for l in &all {
            // the fields follow the header and each other without a gap, to the end
            let mut at = 24;
            for f in &l.fields {
                assert_eq!(f.offset, at, "{} {}", l.type_name, f.name);
                at += f.bytes;
            }
            assert_eq!(at, l.size, "{}: the fields fill it", l.type_name);
        }
    }
}

//! Random, non-zero samples of every topic round-trip through their JSON form and through an
//! MCAP file (`floe record`'s writer, then the reader `floe replay` uses), field by field:
//! integers exactly, floats bit for bit (NaN included).
//!
//! What JSON cannot carry is generated as the codec maps it: a non-finite float is `null`,
//! which reads back as NaN (a scan's ranges: as the no-return `+inf`), so the floats drawn
//! are finite values of every kind and NaN, in ranges finite values and `+inf`. On the `foxglove.Grid`
//! channel only the `width * height` cells in use travel; the rest read back as unknown.

use std::any::Any;
use std::io::Cursor;

use floe_bag::{RecordingWriter, message_json, read_recording};
use floe_topic::codec::{self, Codec, CodecVisitor};
use proptest::prelude::*;
use shared_types::{
    ACTIONS, Action, EStop, EpisodeStatus, GRID_CELLS, Goal, Header, LaserScan, Namespace,
    OccupancyGrid, People, Person, Pose2D, SCAN_BEAMS, Topic, TrajectoryOccupancy, WheelCommand,
    WheelTicks,
};

// ---------------------------------------------------------------- field-by-field bits

/// A field's value as bit patterns, so that floats compare bitwise.
trait Bits {
    fn bits(&self, name: &str, out: &mut Vec<(String, u64)>);
}

macro_rules! int_bits {
    ($($t:ty),*) => {$(
        impl Bits for $t {
            fn bits(&self, name: &str, out: &mut Vec<(String, u64)>) {
                out.push((name.to_owned(), *self as u64));
            }
        }
    )*};
}
int_bits!(u32, u64, i64, i8);

impl Bits for f32 {
    fn bits(&self, name: &str, out: &mut Vec<(String, u64)>) {
        out.push((name.to_owned(), u64::from(self.to_bits())));
    }
}

impl Bits for f64 {
    fn bits(&self, name: &str, out: &mut Vec<(String, u64)>) {
        out.push((name.to_owned(), self.to_bits()));
    }
}

impl<T: Bits, const N: usize> Bits for [T; N] {
    fn bits(&self, name: &str, out: &mut Vec<(String, u64)>) {
        for (i, x) in self.iter().enumerate() {
            x.bits(&format!("{name}.{i}"), out);
        }
    }
}

impl Bits for Header {
    fn bits(&self, name: &str, out: &mut Vec<(String, u64)>) {
        let Header {
            seq,
            stamp_ns,
            origin_stamp_ns,
        } = self;
        seq.bits(&format!("{name}.seq"), out);
        stamp_ns.bits(&format!("{name}.stamp_ns"), out);
        origin_stamp_ns.bits(&format!("{name}.origin_stamp_ns"), out);
    }
}

/// Every field of a sample type. The destructuring names every field: a field added to a
/// type and not here does not compile.
macro_rules! sample_bits {
    ($($t:ident { $($f:ident),* $(,)? })*) => {$(
        impl Bits for $t {
            fn bits(&self, _: &str, out: &mut Vec<(String, u64)>) {
                let $t { $($f),* } = self;
                $($f.bits(stringify!($f), out);)*
            }
        }
    )*};
}

sample_bits! {
    LaserScan { header, angle_min, angle_increment, range_min, range_max, ranges }
    WheelTicks { header, left_ticks, right_ticks, tick, dt_s, episode }
    Pose2D { header, x, y, theta, v, omega }
    EpisodeStatus {
        header, episode, state, ticks, sim_time_s, path_length_m, distance_to_goal_m,
        min_clearance_m, e2e_p50_us, e2e_p99_us, e2e_max_us,
    }
    OccupancyGrid { header, width, height, resolution_m, _pad, origin_x, origin_y, cells }
    TrajectoryOccupancy { header, priority, support }
    Goal { header, x, y }
    Action { header, index, shield_mask, v, omega, q_values, _pad }
    WheelCommand { header, left_rad_s, right_rad_s, flags, _pad }
    EStop { header, engaged, _pad }
    Person { x, y, radius, speed }
    People { header, count, _pad, people }
}

fn fields(x: &impl Bits) -> Vec<(String, u64)> {
    let mut out = Vec::new();
    x.bits("", &mut out);
    out
}

/// Asserts `a` and `b` agree field by field, naming the first field that differs.
fn assert_same(what: &str, a: &impl Bits, b: &impl Bits) {
    let (fa, fb) = (fields(a), fields(b));
    assert_eq!(fa.len(), fb.len(), "{what}");
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(x, y, "{what}: field {} differs", x.0);
    }
}

// ---------------------------------------------------------------- strategies

/// Finite floats of every kind (normal, subnormal, zero, both signs), and sometimes NaN.
fn f32_any() -> impl Strategy<Value = f32> {
    use proptest::num::f32::{NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    prop_oneof![
        9 => POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO,
        1 => Just(f32::NAN),
    ]
}

fn f64_any() -> impl Strategy<Value = f64> {
    use proptest::num::f64::{NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    prop_oneof![
        9 => POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO,
        1 => Just(f64::NAN),
    ]
}

/// A range: any finite float, or the no-return `+inf` (in ranges `null` is `+inf`, so a NaN
/// range reads back as a no-return).
fn range_any() -> impl Strategy<Value = f32> {
    use proptest::num::f32::{NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    prop_oneof![
        4 => POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO,
        1 => Just(f32::INFINITY),
    ]
}

fn header() -> impl Strategy<Value = Header> {
    (any::<u64>(), any::<u64>(), any::<u64>()).prop_map(|(seq, stamp_ns, origin_stamp_ns)| Header {
        seq,
        stamp_ns,
        origin_stamp_ns,
    })
}

fn f32_array<const N: usize>(each: impl Strategy<Value = f32>) -> impl Strategy<Value = [f32; N]> {
    proptest::collection::vec(each, N).prop_map(|v| {
        let mut a = [0.0; N];
        a.copy_from_slice(&v);
        a
    })
}

fn scan() -> impl Strategy<Value = LaserScan> {
    (
        header(),
        [f32_any(), f32_any(), f32_any(), f32_any()],
        f32_array::<SCAN_BEAMS>(range_any()),
    )
        .prop_map(|(header, [a, b, c, d], ranges)| LaserScan {
            header,
            angle_min: a,
            angle_increment: b,
            range_min: c,
            range_max: d,
            ranges,
        })
}

fn wheel_ticks() -> impl Strategy<Value = WheelTicks> {
    (
        header(),
        any::<i64>(),
        any::<i64>(),
        any::<u64>(),
        f32_any(),
        any::<u32>(),
    )
        .prop_map(
            |(header, left_ticks, right_ticks, tick, dt_s, episode)| WheelTicks {
                header,
                left_ticks,
                right_ticks,
                tick,
                dt_s,
                episode,
            },
        )
}

fn pose() -> impl Strategy<Value = Pose2D> {
    (
        header(),
        [f64_any(), f64_any(), f64_any(), f64_any(), f64_any()],
    )
        .prop_map(|(header, [x, y, theta, v, omega])| Pose2D {
            header,
            x,
            y,
            theta,
            v,
            omega,
        })
}

fn episode() -> impl Strategy<Value = EpisodeStatus> {
    (
        header(),
        any::<u32>(),
        prop_oneof![0u32..4, any::<u32>()],
        any::<u64>(),
        proptest::collection::vec(f64_any(), 7),
    )
        .prop_map(|(header, episode, state, ticks, f)| EpisodeStatus {
            header,
            episode,
            state,
            ticks,
            sim_time_s: f[0],
            path_length_m: f[1],
            distance_to_goal_m: f[2],
            min_clearance_m: f[3],
            e2e_p50_us: f[4],
            e2e_p99_us: f[5],
            e2e_max_us: f[6],
        })
}

/// Grid fields but the cells, and a seed the cells are drawn from (65,536 cells drawn one by
/// one would make every case slow).
/// header, width, height, resolution_m, origin_x, origin_y, cell seed.
type GridFields = (Header, u32, u32, f32, f64, f64, u64);

fn grid() -> impl Strategy<Value = GridFields> {
    (
        header(),
        prop_oneof![Just(256u32), 0u32..=300],
        prop_oneof![Just(256u32), 0u32..=300],
        f32_any(),
        f64_any(),
        f64_any(),
        any::<u64>(),
    )
}

fn build_grid(
    (header, width, height, resolution_m, origin_x, origin_y, seed): GridFields,
) -> Box<OccupancyGrid> {
    let mut g = OccupancyGrid::new_boxed();
    g.header = header;
    g.width = width;
    g.height = height;
    g.resolution_m = resolution_m;
    g.origin_x = origin_x;
    g.origin_y = origin_y;
    let mut state = seed | 1;
    for c in g.cells.iter_mut() {
        // xorshift64: every byte value, in a different order per seed
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        *c = (state >> 56) as i8;
    }
    g
}

fn trajectory_occupancy() -> impl Strategy<Value = TrajectoryOccupancy> {
    (
        header(),
        f32_array::<ACTIONS>(f32_any()),
        f32_array::<ACTIONS>(f32_any()),
    )
        .prop_map(|(header, priority, support)| TrajectoryOccupancy {
            header,
            priority,
            support,
        })
}

fn goal() -> impl Strategy<Value = Goal> {
    (header(), f64_any(), f64_any()).prop_map(|(header, x, y)| Goal { header, x, y })
}

fn action() -> impl Strategy<Value = Action> {
    (
        header(),
        any::<u32>(),
        any::<u32>(),
        f32_any(),
        f32_any(),
        f32_array::<ACTIONS>(f32_any()),
    )
        .prop_map(|(header, index, shield_mask, v, omega, q_values)| Action {
            header,
            index,
            shield_mask,
            v,
            omega,
            q_values,
            _pad: 0,
        })
}

fn wheel_command() -> impl Strategy<Value = WheelCommand> {
    (header(), f32_any(), f32_any(), any::<u32>()).prop_map(
        |(header, left_rad_s, right_rad_s, flags)| WheelCommand {
            header,
            left_rad_s,
            right_rad_s,
            flags,
            _pad: 0,
        },
    )
}

fn people() -> impl Strategy<Value = People> {
    let person =
        (f32_any(), f32_any(), f32_any(), f32_any()).prop_map(|(x, y, radius, speed)| Person {
            x,
            y,
            radius,
            speed,
        });
    (header(), any::<u32>(), prop::array::uniform16(person)).prop_map(|(header, count, people)| {
        People {
            header,
            count,
            _pad: 0,
            people,
        }
    })
}

fn estop() -> impl Strategy<Value = EStop> {
    (header(), any::<u32>()).prop_map(|(header, engaged)| EStop {
        header,
        engaged,
        _pad: 0,
    })
}

// ---------------------------------------------------------------- the round trips

/// One sample of every topic.
#[derive(Debug)]
struct Samples {
    scan: LaserScan,
    wheel_ticks: WheelTicks,
    poses: [Pose2D; 3],
    episode: EpisodeStatus,
    grid: Box<OccupancyGrid>,
    trajectory_occupancy: TrajectoryOccupancy,
    goal: Goal,
    action: Action,
    wheel_command: WheelCommand,
    estop: EStop,
    people: People,
}

impl Samples {
    fn of(&self, topic: Topic) -> &dyn Any {
        match topic {
            Topic::Scan => &self.scan,
            Topic::WheelTicks => &self.wheel_ticks,
            Topic::GroundTruth => &self.poses[0],
            Topic::PoseEstimate => &self.poses[1],
            Topic::Odom => &self.poses[2],
            Topic::Episode => &self.episode,
            Topic::Grid => &*self.grid,
            Topic::TrajectoryOccupancy => &self.trajectory_occupancy,
            Topic::Goal => &self.goal,
            Topic::Action => &self.action,
            Topic::WheelCommand => &self.wheel_command,
            Topic::EStop => &self.estop,
            Topic::People => &self.people,
        }
    }
}

/// Decodes `json` as the sample type of `topic` and compares it with `expected`.
struct Check<'a> {
    what: &'static str,
    expected: &'a dyn Any,
    json: &'a [u8],
}

impl CodecVisitor for Check<'_> {
    type Output = ();
    fn visit<T: Codec>(self, topic: Topic) {
        let expected = self
            .expected
            .downcast_ref::<T>()
            .unwrap_or_else(|| panic!("{topic}: not its sample type"));
        let back =
            T::from_json_slice(self.json).unwrap_or_else(|e| panic!("{} {topic}: {e}", self.what));
        let ctx = format!("{} {topic}", self.what);
        assert_bits::<T>(&ctx, expected, &back);
        // through a `serde_json::Value` as well (what `floe topic echo` prints)
        let v = expected.to_json();
        let back = T::from_json(&v).unwrap_or_else(|e| panic!("{ctx} (value): {e}"));
        assert_bits::<T>(&format!("{ctx} (value)"), expected, &back);
    }
}

fn assert_bits<T: Any>(what: &str, a: &T, b: &T) {
    let a = a as &dyn Any;
    let b = b as &dyn Any;
    macro_rules! try_types {
        ($($t:ty),*) => {$(
            if let (Some(a), Some(b)) = (a.downcast_ref::<$t>(), b.downcast_ref::<$t>()) {
                return assert_same(what, a, b);
            }
        )*};
    }
    try_types!(
        LaserScan,
        WheelTicks,
        Pose2D,
        EpisodeStatus,
        OccupancyGrid,
        TrajectoryOccupancy,
        Goal,
        Action,
        WheelCommand,
        EStop,
        People
    );
    panic!("{what}: no field list for this type");
}

fn round_trip(s: &Samples) {
    // JSON: the sample's own form
    for &topic in Topic::all() {
        let expected = s.of(topic);
        let json = message_json_plain(topic, expected);
        codec::visit(
            topic,
            Check {
                what: "json",
                expected,
                json: &json,
            },
        );
    }

    // MCAP: floe record's writer, the reader floe replay uses
    let ns = Namespace::new("props").unwrap();
    let mut file = Cursor::new(Vec::new());
    let mut w = RecordingWriter::create(&mut file, &ns, Topic::all(), 1).unwrap();
    for (i, &topic) in Topic::all().iter().enumerate() {
        let v = message_json(topic, s.of(topic)).unwrap();
        let data = serde_json::to_vec(&v).unwrap();
        w.write(topic, i as u32, i as u64, 0, &data).unwrap();
    }
    w.finish().unwrap();
    let read = read_recording(file.get_ref(), &[]).unwrap();
    assert!(read.warnings.is_empty(), "{:?}", read.warnings);
    assert_eq!(read.messages.len(), Topic::all().len());
    // only the grid's cells in use travel on the foxglove.Grid channel
    let mut grid_in_file = s.grid.clone();
    let n = grid_in_file.cells_in_use().len();
    grid_in_file.cells[n..].fill(0);
    for m in &read.messages {
        let expected = if m.topic == Topic::Grid {
            &*grid_in_file as &dyn Any
        } else {
            s.of(m.topic)
        };
        codec::visit(
            m.topic,
            Check {
                what: "mcap",
                expected,
                json: &m.data,
            },
        );
    }
}

/// The JSON text of a sample's own form (as `floe topic echo --json` prints it).
fn message_json_plain(topic: Topic, sample: &dyn Any) -> Vec<u8> {
    struct Plain<'a>(&'a dyn Any);
    impl CodecVisitor for Plain<'_> {
        type Output = Vec<u8>;
        fn visit<T: Codec>(self, _: Topic) -> Vec<u8> {
            serde_json::to_vec(self.0.downcast_ref::<T>().unwrap()).unwrap()
        }
    }
    codec::visit(topic, Plain(sample))
}

fn samples() -> impl Strategy<Value = Samples> {
    (
        (
            scan(),
            wheel_ticks(),
            [pose(), pose(), pose()],
            episode(),
            grid(),
        ),
        (
            trajectory_occupancy(),
            goal(),
            action(),
            wheel_command(),
            estop(),
            people(),
        ),
    )
        .prop_map(
            |(
                (scan, wheel_ticks, poses, episode, grid),
                (trajectory_occupancy, goal, action, wheel_command, estop, people),
            )| Samples {
                scan,
                wheel_ticks,
                poses,
                episode,
                grid: build_grid(grid),
                trajectory_occupancy,
                goal,
                action,
                wheel_command,
                estop,
                people,
            },
        )
}

#[test]
fn random_samples_round_trip_through_json_and_mcap() {
    // a grid decodes through 64 KiB values: more stack than a test thread's 2 MiB in
    // unoptimised builds
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(|| {
            let config = ProptestConfig {
                cases: 24,
                failure_persistence: None,
                ..ProptestConfig::default()
            };
            proptest!(config, |(s in samples())| {
                round_trip(&s);
            });
        })
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn the_cells_beyond_width_times_height_are_not_zero_in_a_case() {
    // the strategy really fills every cell (the MCAP expectation zeroes the unused ones)
    let g = build_grid((Header::default(), 1, 1, 0.0, 0.0, 0.0, 7));
    assert!(g.cells[1..].iter().filter(|c| **c != 0).count() > GRID_CELLS / 2);
}

//! Recordings built in the tests with `floe record`'s writer: several topics, messages in
//! stamp order, chunked as asked.

#![allow(dead_code)] // each test binary uses part of it

use std::any::Any;
use std::io::Cursor;

use floe_bag::{RecordingWriter, message_json};
use mcap::Compression;
use shared_types::{
    Action, EpisodeStatus, Header, LaserScan, Namespace, Pose2D, SCAN_BEAMS, Topic, WheelCommand,
    WheelTicks,
};

/// The topics [`recording`] writes, in the order it cycles through them.
pub const TOPICS: [Topic; 6] = [
    Topic::Scan,
    Topic::WheelTicks,
    Topic::Odom,
    Topic::Action,
    Topic::Episode,
    Topic::WheelCommand,
];

/// The JSON message of sample `i` of `topic`, stamped `stamp_ns`.
pub fn message(topic: Topic, i: u64, stamp_ns: u64) -> Vec<u8> {
    let header = Header {
        seq: i,
        stamp_ns,
        origin_stamp_ns: stamp_ns,
    };
    let x = i as f64 * 0.01;
    let sample: Box<dyn Any> = match topic {
        Topic::Scan => {
            let mut s = LaserScan {
                header,
                angle_min: -3.1,
                angle_increment: 6.2 / SCAN_BEAMS as f32,
                range_min: 0.1,
                range_max: 10.0,
                ..LaserScan::default()
            };
            for (k, r) in s.ranges.iter_mut().enumerate() {
                *r = 0.5 + ((k as u64 * 7 + i * 13) % 900) as f32 * 0.01;
            }
            Box::new(s)
        }
        Topic::WheelTicks => Box::new(WheelTicks {
            header,
            left_ticks: i as i64 * 3,
            right_ticks: i as i64 * 4,
            tick: i,
            dt_s: 0.05,
            ..WheelTicks::default()
        }),
        Topic::Odom => Box::new(Pose2D {
            header,
            x,
            y: -x,
            theta: 0.1,
            v: 0.2,
            omega: 0.0,
        }),
        Topic::Action => Box::new(Action {
            header,
            index: (i % 5) as u32,
            v: 0.2,
            ..Action::default()
        }),
        Topic::Episode => Box::new(EpisodeStatus {
            header,
            ticks: i,
            ..EpisodeStatus::default()
        }),
        Topic::WheelCommand => Box::new(WheelCommand {
            header,
            left_rad_s: 1.0,
            right_rad_s: 1.5,
            ..WheelCommand::default()
        }),
        other => panic!("no sample for {other}"),
    };
    let v = message_json(topic, sample.as_ref()).expect("the topic's sample type");
    serde_json::to_vec(&v).unwrap()
}

/// A recording of `n` messages cycling through [`TOPICS`], 10 ms apart, compressed with
/// `compression` in chunks of about `chunk_bytes`.
pub fn recording(compression: Option<Compression>, chunk_bytes: u64, n: u64) -> Vec<u8> {
    let ns = Namespace::new("hostile").unwrap();
    let mut file = Cursor::new(Vec::new());
    let mut w =
        RecordingWriter::create_with(&mut file, &ns, &TOPICS, 0, compression, chunk_bytes).unwrap();
    for i in 0..n {
        let topic = TOPICS[(i % TOPICS.len() as u64) as usize];
        let stamp = 1_000_000_000 + i * 10_000_000;
        w.write(topic, i as u32, stamp, stamp, &message(topic, i, stamp))
            .unwrap();
    }
    w.finish().unwrap();
    file.into_inner()
}

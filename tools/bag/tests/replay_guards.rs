//! `floe replay` and `floe record` against hostile input and live stacks, as processes:
//! a damaged recording replays up to the damage and fails with one line saying where; a
//! zstd recording replays; a gap of an hour is shortened; a namespace where a stack runs is
//! refused (with `--force`, only view-only topics go out); a recorder whose disk fills up
//! counts only what reached the file; absurd flag values are refused with a range message.

mod common;

use std::any::Any;
use std::io::Cursor;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use floe_bag::{RecordingWriter, message_json, read_recording};
use floe_tests::{temp_dir, unique_ns};
use mcap::Compression;
use serde_json::Value;
use shared_types::{
    FloeNode, LaserScan, Namespace, OccupancyGrid, SCAN_BEAMS, Topic, WheelCommand, WheelTicks,
};

const RECORD: &str = env!("CARGO_BIN_EXE_floe-record");
const REPLAY: &str = env!("CARGO_BIN_EXE_floe-replay");

/// Runs `bin` to its end (killed after 60 s).
fn run(bin: &str, args: &[&str]) -> Output {
    let mut child = Command::new(bin)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{bin}: {e}"));
    let end = Instant::now() + Duration::from_secs(60);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > end {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{bin} {args:?} did not finish within 60 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> String {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p.display().to_string()
}

fn published(summary: &Value) -> u64 {
    summary["published"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum()
}

/// Replays `file` into a fresh namespace as fast as it goes; (exit code, stderr, summary).
fn replay_fast(file: &str, extra: &[&str]) -> (Option<i32>, String, Value) {
    let ns = unique_ns("guard");
    let mut args = vec![
        file, "--ns", &ns, "--speed", "1000", "--delay", "0", "--linger", "0", "--json",
    ];
    args.extend_from_slice(extra);
    let o = run(REPLAY, &args);
    let err = text(&o.stderr);
    assert!(
        !err.contains("panicked") && !err.contains("memory allocation"),
        "{err}"
    );
    let summary = serde_json::from_slice(&o.stdout).unwrap_or(Value::Null);
    (o.status.code(), err, summary)
}

#[test]
fn a_damaged_recording_replays_up_to_the_damage_and_says_where() {
    let dir = temp_dir("damaged");
    let file = common::recording(Some(Compression::Lz4), 32 * 1024, 300);
    let summary = mcap::Summary::read(&file).unwrap().unwrap();
    let third = summary.chunk_indexes[2].chunk_start_offset as usize;
    let all = read_recording(&file, &[]).unwrap().messages.len();

    // 64 flipped bytes inside the third chunk's data; a chunk claiming an absurd size
    let mut flipped = file.clone();
    for b in &mut flipped[third + 200..third + 264] {
        *b ^= 0x5a;
    }
    let mut huge = file.clone();
    huge[third + 9 + 16..third + 9 + 24].copy_from_slice(&103_880_775_479_283_259u64.to_le_bytes());
    for (name, bytes) in [("flipped.mcap", flipped), ("huge.mcap", huge)] {
        let path = write(dir.path(), name, &bytes);
        let before = read_recording(&bytes, &[]).unwrap().messages.len();
        assert!(before > 0 && before < all, "{name}: {before} of {all}");
        let (code, err, summary) = replay_fast(&path, &[]);
        assert_eq!(code, Some(1), "{name}: {err}");
        let errors: Vec<&str> = err.lines().filter(|l| l.contains("error")).collect();
        assert_eq!(errors.len(), 1, "{name}: one line: {err}");
        let line = errors[0];
        assert!(
            line.contains(&path)
                && line.contains(&format!("at byte {third}"))
                && line.contains("damaged"),
            "{name}: {line}"
        );
        assert_eq!(published(&summary), before as u64, "{name}: {summary}");
    }
}

#[test]
fn a_zstd_recording_replays() {
    let dir = temp_dir("zstd");
    let file = common::recording(Some(Compression::Zstd), 16 * 1024, 120);
    let summary = mcap::Summary::read(&file).unwrap().unwrap();
    assert!(summary.chunk_indexes.len() > 1);
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
    let read = read_recording(&file, &[]).unwrap();
    assert!(read.stopped.is_none());
    assert_eq!(read.messages.len(), 120);

    let path = write(dir.path(), "zstd.mcap", &file);
    let (code, err, summary) = replay_fast(&path, &[]);
    assert_eq!(code, Some(0), "{err}");
    for t in common::TOPICS {
        assert_eq!(summary["published"][t.name()], 20, "{t}: {summary}");
    }
}

/// A recording of `wheel_ticks` at these log times.
fn ticks_at(stamps: &[u64]) -> Vec<u8> {
    let ns = Namespace::new("gap").unwrap();
    let mut file = Cursor::new(Vec::new());
    let mut w = RecordingWriter::create(&mut file, &ns, &[Topic::WheelTicks], 0).unwrap();
    for (i, &s) in stamps.iter().enumerate() {
        w.write(
            Topic::WheelTicks,
            i as u32,
            s,
            s,
            &common::message(Topic::WheelTicks, i as u64, s),
        )
        .unwrap();
    }
    w.finish().unwrap();
    file.into_inner()
}

#[test]
fn a_gap_of_an_hour_is_shortened_and_said_so() {
    let dir = temp_dir("gap");
    let hour = 3_600_000_000_000u64;
    let path = write(
        dir.path(),
        "gap.mcap",
        &ticks_at(&[1_000_000_000, 1_000_000_000 + hour, 1_010_000_000 + hour]),
    );
    for (extra, most) in [(&[][..], 5.0), (&["--max-gap", "0.5"][..], 0.5)] {
        let ns = unique_ns("gap");
        let mut args = vec![
            path.as_str(),
            "--ns",
            &ns,
            "--delay",
            "0",
            "--linger",
            "0",
            "--json",
        ];
        args.extend_from_slice(extra);
        let started = Instant::now();
        let o = run(REPLAY, &args);
        let took = started.elapsed().as_secs_f64();
        let err = text(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(took < most + 10.0, "{extra:?}: {took} s");
        let summary: Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(summary["published"]["wheel_ticks"], 3, "{summary}");
        assert_eq!(summary["shortened_gaps"], 1, "{summary}");
        assert!(summary["seconds"].as_f64().unwrap() >= most * 0.9);
        assert!(
            err.contains("shortening 1 gaps longer than") && err.contains("3600.0 s"),
            "{err}"
        );
    }
}

/// A recording of wheel commands and grids (what a stack publishes and only viewers read).
fn commands_and_grids() -> Vec<u8> {
    std::thread::Builder::new()
        .stack_size(32 << 20)
        .spawn(|| {
            let ns = Namespace::new("live").unwrap();
            let mut file = Cursor::new(Vec::new());
            let topics = [Topic::Grid, Topic::WheelCommand];
            let mut w = RecordingWriter::create(&mut file, &ns, &topics, 0).unwrap();
            let mut grid = OccupancyGrid::new_boxed();
            grid.set_geometry(0.05, -6.4, -6.4);
            for i in 0..6u64 {
                let stamp = 1_000_000_000 + i * 10_000_000;
                let topic = if i % 2 == 0 {
                    grid.header.stamp_ns = stamp;
                    grid.header.origin_stamp_ns = stamp;
                    let v = message_json(Topic::Grid, &*grid as &dyn Any).unwrap();
                    w.write(
                        Topic::Grid,
                        i as u32,
                        stamp,
                        stamp,
                        &serde_json::to_vec(&v).unwrap(),
                    )
                    .unwrap();
                    continue;
                } else {
                    Topic::WheelCommand
                };
                w.write(
                    topic,
                    i as u32,
                    stamp,
                    stamp,
                    &common::message(topic, i, stamp),
                )
                .unwrap();
            }
            w.finish().unwrap();
            file.into_inner()
        })
        .unwrap()
        .join()
        .unwrap()
}

#[test]
fn replay_into_a_live_namespace_is_refused_and_forced_replays_only_view_topics() {
    let dir = temp_dir("live");
    let path = write(dir.path(), "live.mcap", &commands_and_grids());
    let name = unique_ns("live");
    let ns = Namespace::new(&name).unwrap();
    // the "stack": a drive publishing wheel commands
    let drive = FloeNode::builder("test-live-drive")
        .namespace(ns)
        .create()
        .unwrap();
    let _commands = drive.publisher::<WheelCommand>().unwrap();
    let viewer = FloeNode::builder("test-live-viewer")
        .namespace(ns)
        .create()
        .unwrap();
    let seen = viewer.subscriber::<WheelCommand>().unwrap();

    let base = [
        path.as_str(),
        "--ns",
        &name,
        "--speed",
        "100",
        "--delay",
        "0.2",
        "--linger",
        "0.2",
        "--json",
    ];
    let o = run(REPLAY, &base);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let line = err.lines().find(|l| l.contains("error")).unwrap();
    assert!(
        line.contains(&name) && line.contains("wheel_cmd") && line.contains("test-live-drive"),
        "{line}"
    );
    assert!(seen.receive().unwrap().is_none(), "nothing was replayed");

    let mut forced = base.to_vec();
    forced.push("--force");
    let o = run(REPLAY, &forced);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    let summary: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        summary["published"],
        serde_json::json!({"grid": 3}),
        "{summary}"
    );
    assert_eq!(
        summary["not_replayed_live_topics"],
        serde_json::json!(["wheel_cmd"])
    );
    assert!(err.contains("not replaying wheel_cmd"), "{err}");
    assert!(
        seen.receive().unwrap().is_none(),
        "no wheel command reached the stack"
    );

    // an empty namespace: everything, as before
    let fresh = unique_ns("empty");
    let mut into_empty = base.to_vec();
    into_empty[2] = &fresh;
    let o = run(REPLAY, &into_empty);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let summary: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        summary["published"],
        serde_json::json!({"grid": 3, "wheel_cmd": 3})
    );
}

/// Publishes scans in `ns` until dropped.
/// Runs until dropped.
struct ScanSource {
    _thread: floe_tests::Background,
}

impl ScanSource {
    fn start(ns: &str, period: Duration) -> Self {
        let ns = Namespace::new(ns).unwrap();
        let (ready, is_ready) = std::sync::mpsc::channel();
        let thread = floe_tests::Background::spawn(0, move |stop| {
            // iceoryx2 ports stay on the thread that opened them
            let node = FloeNode::builder("test-scan-source")
                .namespace(ns)
                .create()
                .unwrap();
            let publisher = node.publisher::<LaserScan>().unwrap();
            ready.send(()).unwrap();
            let mut i = 0u64;
            while !stop() {
                let mut scan = LaserScan {
                    range_min: 0.1,
                    range_max: 10.0,
                    angle_increment: 0.01,
                    ..LaserScan::default()
                };
                scan.header.stamp_ns = shared_types::monotonic_ns();
                for (k, r) in scan.ranges.iter_mut().enumerate().take(SCAN_BEAMS) {
                    // little repetition: lz4 keeps most of it
                    *r = ((k as u64 * 2_654_435_761 + i * 40_503) % 99_991) as f32 * 1e-4;
                }
                let _ = publisher.publish(&scan);
                i += 1;
                std::thread::sleep(period);
            }
        });
        is_ready.recv().expect("the scan publisher opens");
        Self { _thread: thread }
    }
}

#[test]
fn a_recorder_whose_disk_fills_counts_only_what_reached_the_file() {
    let dir = temp_dir("full");
    let ns = unique_ns("full");
    let _scans = ScanSource::start(&ns, Duration::from_millis(10));

    // /dev/full: nothing reaches it
    let o = run(
        RECORD,
        &[
            "--ns",
            &ns,
            "scan",
            "-o",
            "/dev/full",
            "--force",
            "--duration",
            "2",
        ],
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("/dev/full") && err.contains("space"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    // a file that may grow to 1000 KiB: the disk fills after a few seconds of scans
    let out = dir.path().join("full.mcap");
    let o = Command::new("sh")
        .args([
            "-c",
            "trap '' XFSZ; ulimit -f 2000; exec \"$0\" \"$@\"",
            RECORD,
            "--ns",
            &ns,
            "scan",
            "-o",
            &out.display().to_string(),
            "--duration",
            "30",
            "--no-idle",
            "--json",
        ])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let summary: Value = serde_json::from_slice(&o.stdout).expect("a summary");
    let written = summary["topics"]["scan"]["messages"].as_u64().unwrap();
    let not_written = summary["topics"]["scan"]["not_written"].as_u64().unwrap();
    assert!(not_written > 0, "{summary}");
    assert!(summary["error"].is_string(), "{summary}");
    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.len() <= 2000 * 512);
    assert!(written > 0, "the first flushes succeeded: {summary}");
    let readable = read_recording(&bytes, &[]).unwrap().messages.len() as u64;
    assert!(
        written <= readable && readable <= written + not_written,
        "{written} counted as written, {readable} in the file: {summary}"
    );
}

#[test]
fn absurd_durations_and_speeds_are_refused_with_a_range() {
    let ns = unique_ns("flags");
    let out = "/nonexistent/x.mcap";
    for (bin, flag, value) in [
        (RECORD, "--duration", "1e300"),
        (RECORD, "--duration", "-1"),
        (RECORD, "--duration", "0"),
        (RECORD, "--duration", "nan"),
        (RECORD, "--poll-ms", "0"),
        (RECORD, "--poll-ms", "-5"),
        (RECORD, "--poll-ms", "1e300"),
        (REPLAY, "--speed", "1e-300"),
        (REPLAY, "--speed", "-2"),
        (REPLAY, "--speed", "inf"),
        (REPLAY, "--max-gap", "0"),
        (REPLAY, "--max-gap", "-1"),
        (REPLAY, "--max-gap", "1e300"),
        (REPLAY, "--delay", "-1"),
        (REPLAY, "--linger", "1e9"),
    ] {
        let args: Vec<&str> = if bin == RECORD {
            vec!["--ns", &ns, "scan", "-o", out, flag, value]
        } else {
            vec![out, "--ns", &ns, flag, value]
        };
        let o = run(bin, &args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(
            err.contains(flag) && err.contains("must be from") && !err.contains("panicked"),
            "{flag} {value}: {err}"
        );
    }
    // not a recording: a device is refused, not read without end
    let o = run(REPLAY, &["/dev/zero", "--ns", &ns]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("not a regular file"));
    // in range: accepted (then the missing file is the error)
    let o = run(
        REPLAY,
        &[
            out,
            "--ns",
            &ns,
            "--speed",
            "0.001",
            "--max-gap",
            "31536000",
        ],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("cannot read"));
    let _ = WheelTicks::default();
}

#[test]
fn samples_the_processes_would_refuse_are_skipped_and_counted() {
    let bytes = std::thread::Builder::new()
        .stack_size(32 << 20)
        .spawn(|| {
            let ns = Namespace::new("refused").unwrap();
            let mut file = Cursor::new(Vec::new());
            let topics = [Topic::Grid, Topic::Odom];
            let mut w = RecordingWriter::create(&mut file, &ns, &topics, 0).unwrap();
            let mut grid = OccupancyGrid::new_boxed();
            grid.set_geometry(0.05, -6.4, -6.4);
            let good = message_json(Topic::Grid, &*grid as &dyn Any).unwrap();
            let mut bad = good.clone();
            bad["cell_stride"] = 1e18.into();
            let mut too_wide = good.clone();
            too_wide["width"] = 100_000.into();
            let pose = |x: f64| {
                let p = shared_types::Pose2D {
                    x,
                    ..Default::default()
                };
                message_json(Topic::Odom, &p as &dyn Any).unwrap()
            };
            for (i, (topic, v)) in [
                (Topic::Grid, bad),
                (Topic::Grid, good),
                (Topic::Grid, too_wide),
                (Topic::Odom, pose(f64::NAN)),
                (Topic::Odom, pose(1.0)),
            ]
            .into_iter()
            .enumerate()
            {
                let stamp = 1_000_000_000 + i as u64 * 1_000_000;
                w.write(
                    topic,
                    i as u32,
                    stamp,
                    stamp,
                    &serde_json::to_vec(&v).unwrap(),
                )
                .unwrap();
            }
            w.finish().unwrap();
            file.into_inner()
        })
        .unwrap()
        .join()
        .unwrap();
    let dir = temp_dir("refused");
    let path = write(dir.path(), "refused.mcap", &bytes);
    let (code, err, summary) = replay_fast(&path, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(
        summary["published"],
        serde_json::json!({"grid": 1, "odom": 1}),
        "{summary}"
    );
    assert_eq!(
        summary["refused"],
        serde_json::json!({"grid": 2, "odom": 1}),
        "{summary}"
    );
    assert!(
        err.contains("skipped 2 refused grid messages (first: the grid's cell_stride is"),
        "{err}"
    );
    assert!(
        err.contains("skipped 1 refused odom messages (first: x is NaN"),
        "{err}"
    );
}

//! `floe topic` against a running stack (started by the test, in its own namespace), against
//! nothing, and against a topic carrying a type version this build does not know.

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use floe_tests::{Processes, unique_ns};
use serde_json::Value;
use shared_types::iceoryx2::prelude::*;
use shared_types::{Ipc, floe_config};

const TOPIC: &str = env!("CARGO_BIN_EXE_floe-topic");

/// Runs `floe-topic` with `args`, killing it after `timeout`.
fn topic(args: &[&str], timeout: Duration) -> Output {
    let mut child = Command::new(TOPIC)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start floe-topic");
    let end = Instant::now() + timeout;
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > end {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "floe-topic {args:?} did not finish within {timeout:?}; stderr: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json_lines(o: &Output) -> Vec<Value> {
    stdout(o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

const STACK_TOPICS: [(&str, &str); 11] = [
    ("scan", "floe::LaserScan::v1"),
    ("wheel_ticks", "floe::WheelTicks::v1"),
    ("ground_truth", "floe::Pose2D::v1"),
    ("episode", "floe::EpisodeStatus::v1"),
    ("goal", "floe::Goal::v1"),
    ("grid", "floe::OccupancyGrid::v1"),
    ("trajectory_occupancy", "floe::TrajectoryOccupancy::v1"),
    ("pose_estimate", "floe::Pose2D::v1"),
    ("odom", "floe::Pose2D::v1"),
    ("wheel_cmd", "floe::WheelCommand::v1"),
    ("action", "floe::Action::v1"),
];

#[test]
fn inspector_against_a_running_stack() {
    let stack = Processes::realtime_stack("inspect");
    let ns = stack.ns.clone();
    let ns = ns.as_str();
    let t = Duration::from_secs(60);

    // echo --count 3 --json: three decoded scans of 360 ranges, in order (waits for the
    // stack to come up)
    let o = topic(
        &[
            "--ns",
            ns,
            "echo",
            "scan",
            "--count",
            "3",
            "--json",
            "--wait",
            "--duration",
            "40",
        ],
        t,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let scans = json_lines(&o);
    assert_eq!(scans.len(), 3, "{}", stdout(&o));
    for s in &scans {
        assert_eq!(s["ranges"].as_array().unwrap().len(), 360);
        assert!(s["range_max"].as_f64().unwrap() > 1.0);
    }
    let seqs: Vec<u64> = scans
        .iter()
        .map(|s| s["header"]["seq"].as_u64().unwrap())
        .collect();
    assert!(seqs.windows(2).all(|w| w[1] > w[0]), "{seqs:?}");

    // list: every topic of the four processes, with its type, size and a publisher
    let o = topic(&["--ns", ns, "list", "--json"], t);
    assert!(o.status.success(), "{}", stderr(&o));
    let list = &json_lines(&o)[0];
    for (name, ty) in STACK_TOPICS {
        let row = list
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["topic"] == name)
            .unwrap_or_else(|| panic!("{name} missing from {list}"));
        assert_eq!(row["type"], ty, "{row}");
        assert_eq!(row["known"], true);
        assert_eq!(row["publishers"], 1, "{row}");
        assert_eq!(row["namespace"], ns);
        assert!(row["payload_size"].as_u64().unwrap() >= 32);
    }
    let o = topic(&["--ns", ns, "list"], t);
    let table = stdout(&o);
    for (name, ty) in STACK_TOPICS {
        assert!(
            table.lines().any(|l| l.starts_with(name) && l.contains(ty)),
            "{table}"
        );
    }
    let o = topic(&["--ns", ns, "list", "--all-ns", "--rate"], t);
    let table = stdout(&o);
    assert!(
        table.starts_with("NAMESPACE") && table.contains(" Hz"),
        "{table}"
    );

    // hz: the configured 10 Hz within 10 %
    let o = topic(
        &["--ns", ns, "hz", "scan", "--duration", "3.2", "--json"],
        t,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let reports = json_lines(&o);
    let last = reports
        .iter()
        .rev()
        .find(|r| r.get("rate_hz").is_some())
        .unwrap();
    let hz = last["rate_hz"].as_f64().unwrap();
    assert!((hz - 10.0).abs() < 1.0, "{reports:?}");
    assert!(last["window"].as_u64().unwrap() >= 20, "{last}");
    assert!(last["period_max_s"].as_f64().unwrap() < 0.2, "{last}");

    // --field picks one field
    let o = topic(
        &[
            "--ns", ns, "echo", "scan", "-n", "1", "--json", "--field", "ranges",
        ],
        t,
    );
    assert_eq!(json_lines(&o)[0].as_array().unwrap().len(), 360);
    let o = topic(
        &["--ns", ns, "echo", "scan", "-n", "1", "--field", "nope"],
        t,
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no field \"nope\""), "{}", stderr(&o));

    // human-readable echo of the grid: a summary of its 65536 cells
    let o = topic(&["--ns", ns, "echo", "grid", "-n", "1"], t);
    let text = stdout(&o);
    assert!(
        text.contains("width: 256") && text.contains("<65536 values"),
        "{text}"
    );

    // info: who has the topic open
    let o = topic(&["--ns", ns, "info", "scan", "--json"], t);
    let info = &json_lines(&o)[0];
    assert_eq!(info["publishers"], 1);
    let nodes: Vec<&str> = info["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["name"].as_str().unwrap())
        .collect();
    assert!(
        nodes.contains(&"floe-sim") && nodes.contains(&"floe-slam"),
        "{info}"
    );

    // delay and bw report something sane
    let o = topic(
        &["--ns", ns, "delay", "action", "--duration", "1.5", "--json"],
        t,
    );
    let d = json_lines(&o);
    let d = d
        .iter()
        .rev()
        .find(|r| r.get("delay_mean_s").is_some())
        .unwrap();
    assert!(d["delay_mean_s"].as_f64().unwrap() < 0.1, "{d}");
    assert!(d["origin_delay_mean_s"].as_f64().unwrap() >= d["delay_mean_s"].as_f64().unwrap());
    let o = topic(
        &["--ns", ns, "bw", "scan", "--duration", "1.5", "--json"],
        t,
    );
    let b = json_lines(&o);
    let b = b
        .iter()
        .rev()
        .find(|r| r.get("bytes_per_s").is_some())
        .unwrap();
    let bw = b["bytes_per_s"].as_f64().unwrap();
    assert!((bw - 14_800.0).abs() < 2_000.0, "{b}");

    // bad input: one clear line, non-zero exit, no panic
    for (args, want) in [
        (vec!["--ns", ns, "echo", "lidar"], "unknown topic \"lidar\""),
        (vec!["--ns", "bad ns", "list"], "invalid namespace"),
        (vec!["--ns", ns, "echo", "scan", "--count", "0"], "--count"),
        (vec!["--ns", ns, "hz", "scan", "--window", "1"], "--window"),
    ] {
        let o = topic(&args, t);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let e = stderr(&o);
        assert!(e.contains(want) && e.lines().count() == 1, "{args:?}: {e}");
    }
}

#[test]
fn nothing_running_is_said_plainly() {
    let ns = unique_ns("empty");
    let t = Duration::from_secs(30);
    let o = topic(&["--ns", &ns, "list"], t);
    assert!(o.status.success());
    assert!(stdout(&o).contains("nothing is running"), "{}", stdout(&o));
    let o = topic(&["--ns", &ns, "list", "--json"], t);
    assert_eq!(stdout(&o).trim(), "[]");
    let o = topic(&["--ns", &ns, "echo", "scan"], t);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
    let o = topic(&["--ns", &ns, "info", "grid"], t);
    assert_eq!(o.status.code(), Some(1));
    // --wait gives up at --duration
    let o = topic(
        &[
            "--ns",
            &ns,
            "echo",
            "scan",
            "--wait",
            "--duration",
            "0.3",
            "-n",
            "1",
        ],
        t,
    );
    assert_eq!(o.status.code(), Some(1));
}

/// A scan from a future build: another layout, another version.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("floe::LaserScan::v99")]
struct FutureScan {
    seq: u64,
    stamp_ns: u64,
    origin_stamp_ns: u64,
    extra: [u8; 16],
}

#[test]
fn an_unknown_type_version_is_named_and_shown_raw() {
    let ns = unique_ns("v99");
    let cfg = floe_config(None).unwrap();
    let node = NodeBuilder::new().config(&cfg).create::<Ipc>().unwrap();
    let name = ServiceName::new(&format!("floe/{ns}/scan")).unwrap();
    let service = node
        .service_builder(&name)
        .publish_subscribe::<FutureScan>()
        .open_or_create()
        .unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    let t = Duration::from_secs(30);

    let o = topic(&["--ns", &ns, "list"], t);
    assert!(
        stdout(&o).contains("floe::LaserScan::v99 (unknown to this build)"),
        "{}",
        stdout(&o)
    );
    let o = topic(&["--ns", &ns, "echo", "scan", "-n", "1"], t);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("floe::LaserScan::v99 (40 bytes)") && e.contains("--raw"),
        "{e}"
    );

    let mut child = Command::new(TOPIC)
        .args(["--ns", &ns, "echo", "scan", "--raw", "--json", "-n", "2"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let end = Instant::now() + t;
    let mut k = 0u64;
    while child.try_wait().unwrap().is_none() {
        assert!(Instant::now() < end, "echo --raw did not finish");
        k += 1;
        let sample = FutureScan {
            seq: k,
            stamp_ns: 1000 + k,
            origin_stamp_ns: 1000 + k,
            extra: [0xab; 16],
        };
        publisher.send_copy(sample).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let lines = json_lines(&o);
    assert_eq!(lines.len(), 2);
    for l in &lines {
        assert_eq!(l["type"], "floe::LaserScan::v99");
        assert_eq!(l["size"], 40);
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(l["bytes"].as_str().unwrap())
            .unwrap();
        assert_eq!(bytes.len(), 40);
        assert_eq!(&bytes[24..], &[0xab; 16], "{l}");
        assert_eq!(
            l["header"]["stamp_ns"],
            1000 + l["header"]["seq"].as_u64().unwrap()
        );
    }
}

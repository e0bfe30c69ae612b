//! `floe record` while a stack runs, the file read back with the `mcap` crate, and
//! `floe replay` into a fresh namespace reproducing the samples.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use floe_tests::{Processes, signal, temp_dir, unique_ns};
use serde_json::Value;
use shared_types::{FloeNode, LaserScan, Namespace};

const RECORD: &str = env!("CARGO_BIN_EXE_floe-record");
const REPLAY: &str = env!("CARGO_BIN_EXE_floe-replay");

/// Waits until scans flow in `ns`.
fn wait_for_scans(ns: &str) {
    let ns = Namespace::new(ns).unwrap();
    let node = FloeNode::builder("test-wait")
        .namespace(ns)
        .create()
        .unwrap();
    let sub = node.subscriber::<LaserScan>().unwrap();
    let end = Instant::now() + Duration::from_secs(60);
    while sub.receive().unwrap().is_none() {
        assert!(Instant::now() < end, "no scans in {ns}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A child killed (SIGINT, then SIGKILL) on drop.
struct Bg(Option<Child>);

impl Bg {
    fn spawn(bin: &str, args: &[&str]) -> Self {
        Self(Some(
            Command::new(bin)
                .args(args)
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap_or_else(|e| panic!("{bin}: {e}")),
        ))
    }

    /// Waits for a stderr line containing `what`.
    fn wait_stderr(&mut self, what: &str) {
        let child = self.0.as_mut().unwrap();
        let err = child.stderr.take().unwrap();
        let mut lines = BufReader::new(err).lines();
        loop {
            match lines.next() {
                Some(Ok(l)) if l.contains(what) => break,
                Some(Ok(_)) => continue,
                _ => panic!("no {what:?} on stderr"),
            }
        }
        // keep draining stderr so the child never blocks on it
        std::thread::spawn(move || for _ in lines {});
    }

    fn finish(mut self, timeout: Duration) -> Output {
        let mut child = self.0.take().unwrap();
        let end = Instant::now() + timeout;
        while child.try_wait().unwrap().is_none() {
            if Instant::now() > end {
                let _ = child.kill();
                panic!("child did not finish within {timeout:?}");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        child.wait_with_output().unwrap()
    }

    fn interrupt(self, timeout: Duration) -> Output {
        signal(self.0.as_ref().unwrap().id(), "INT");
        self.finish(timeout)
    }
}

impl Drop for Bg {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn run(bin: &str, args: &[&str]) -> Output {
    Bg::spawn(bin, args).finish(Duration::from_secs(60))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Messages per MCAP channel topic, in file order: (log_time, sequence, JSON).
fn read_messages(path: &Path) -> BTreeMap<String, Vec<(u64, u32, Value)>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(u64, u32, Value)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.sequence, v));
    }
    out
}

const SCHEMAS: [(&str, &str); 15] = [
    ("/scan", "foxglove.LaserScan"),
    ("/grid", "foxglove.Grid"),
    ("/ground_truth", "foxglove.PoseInFrame"),
    ("/odom", "foxglove.PoseInFrame"),
    ("/pose_estimate", "foxglove.PoseInFrame"),
    ("/goal", "foxglove.PoseInFrame"),
    ("/wheel_ticks", "floe::WheelTicks::v1"),
    ("/episode", "floe::EpisodeStatus::v1"),
    ("/trajectory_occupancy", "floe::TrajectoryOccupancy::v1"),
    ("/action", "floe::Action::v1"),
    ("/wheel_cmd", "floe::WheelCommand::v1"),
    ("/estop", "floe::EStop::v1"),
    ("/people", "floe::People::v1"),
    ("/tf", "foxglove.FrameTransform"),
    ("/scene", "foxglove.SceneUpdate"),
];

/// floe's header: `header`, or `floe_header` on Foxglove-schema channels.
fn header(v: &Value) -> &Value {
    v.get("header").unwrap_or(&v["floe_header"])
}

/// A message without what differs between two recordings of the same samples: the
/// sequence number and the wall-clock `timestamp` (each recorder takes its own
/// monotonic -> wall-clock offset; the floe stamp it derives from is compared).
fn without_seq(mut v: Value) -> Value {
    if let Some(o) = v.as_object_mut() {
        o.remove("timestamp");
    }
    let key = if v.get("header").is_some() {
        "header"
    } else {
        "floe_header"
    };
    v[key]["seq"] = Value::Null;
    v
}

#[test]
fn record_read_back_and_replay() {
    let stack = Processes::realtime_stack("bag");
    let ns = stack.ns.clone();
    wait_for_scans(&ns);
    let dir = temp_dir("bag");
    let f1 = dir.path().join("run.mcap");
    let f1s = f1.display().to_string();

    // a recorder killed outright still leaves a readable file (chunks are closed every second)
    let killed = dir.path().join("killed.mcap");
    let mut k = Bg::spawn(
        RECORD,
        &[
            "--ns",
            &ns,
            "scan",
            "odom",
            "-o",
            &killed.display().to_string(),
        ],
    );
    k.wait_stderr("recording");

    // record everything while the stack runs
    let o = run(
        RECORD,
        &[
            "--ns",
            &ns,
            "--all",
            "-o",
            &f1s,
            "--duration",
            "2.5",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let summary: Value = serde_json::from_slice(&o.stdout).unwrap();
    signal(k.0.as_ref().unwrap().id(), "KILL");
    let _ = k.finish(Duration::from_secs(10));

    // read back: channels, schemas, every sample in order
    let bytes = std::fs::read(&f1).unwrap();
    let s = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary: the file was closed properly");
    assert!(s.chunk_indexes.iter().all(|c| c.compression == "lz4"));
    assert!(!s.chunk_indexes.is_empty());
    let channels: BTreeMap<String, (String, String, String)> = s
        .channels
        .values()
        .map(|c| {
            let schema = c.schema.as_ref().unwrap();
            (
                c.topic.clone(),
                (
                    schema.name.clone(),
                    schema.encoding.clone(),
                    c.message_encoding.clone(),
                ),
            )
        })
        .collect();
    assert_eq!(channels.len(), SCHEMAS.len(), "{channels:?}");
    for (topic, schema) in SCHEMAS {
        let (name, enc, msg_enc) = &channels[topic];
        assert_eq!(
            (name.as_str(), enc.as_str(), msg_enc.as_str()),
            (schema, "jsonschema", "json"),
            "{topic}"
        );
    }
    let msgs = read_messages(&f1);
    // log times are wall-clock: every stamp moved by the one offset of the recording
    let offset = {
        let (log_time, _, v) = &msgs["/scan"][0];
        log_time - header(v)["stamp_ns"].as_u64().unwrap()
    };
    let unix_now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let offset_now = unix_now - shared_types::monotonic_ns();
    assert!(
        offset.abs_diff(offset_now) < 60_000_000_000,
        "offset {offset} is the wall clock's ({offset_now})"
    );
    for (topic, stats) in summary["topics"].as_object().unwrap() {
        let recorded = stats["messages"].as_u64().unwrap();
        let missed = stats["missed"].as_u64().unwrap();
        let got = msgs
            .get(&format!("/{topic}"))
            .map_or(&[][..], Vec::as_slice);
        assert_eq!(got.len() as u64, recorded, "{topic}: every recorded sample");
        if topic == "estop" {
            continue;
        }
        assert!(recorded >= 15, "{topic}: only {recorded} samples in 2.5 s");
        let mut gaps = 0;
        for w in got.windows(2) {
            let (a, b) = (header(&w[0].2), header(&w[1].2));
            let (sa, sb) = (a["seq"].as_u64().unwrap(), b["seq"].as_u64().unwrap());
            assert!(sb > sa, "{topic}: seq {sa} then {sb}");
            gaps += sb - sa - 1;
            assert!(w[1].0 >= w[0].0, "{topic}: log times in order");
        }
        assert_eq!(gaps, missed, "{topic}: gaps are the counted misses");
        for (log_time, seq, v) in got {
            assert_eq!(
                *log_time,
                header(v)["stamp_ns"].as_u64().unwrap() + offset,
                "{topic}"
            );
            assert_eq!(u64::from(*seq), header(v)["seq"].as_u64().unwrap());
        }
    }
    let scan = &msgs["/scan"][0].2;
    assert_eq!(scan["ranges"].as_array().unwrap().len(), 360);
    assert_eq!(scan["frame_id"], "laser");
    assert!(
        scan.get("header").is_none(),
        "Foxglove would take it for a ROS scan"
    );
    assert_eq!(
        scan["timestamp"]["sec"],
        (header(scan)["stamp_ns"].as_u64().unwrap() + offset) / 1_000_000_000
    );
    let grid = &msgs["/grid"][0].2;
    assert_eq!(grid["column_count"], 256);
    assert_eq!(grid["data"].as_str().unwrap().len(), 65536 / 3 * 4 + 4);
    // per odometry sample odom -> base_link -> laser, per estimate map -> odom (and
    // odom -> base_link from the estimate while no odometry has come yet)
    let tf_count = |parent: &str, child: &str| {
        msgs["/tf"]
            .iter()
            .filter(|m| m.2["parent_frame_id"] == parent && m.2["child_frame_id"] == child)
            .count()
    };
    let (odom, estimates) = (msgs["/odom"].len(), msgs["/pose_estimate"].len());
    assert_eq!(tf_count("base_link", "laser"), odom);
    assert_eq!(tf_count("map", "odom"), estimates);
    let base = tf_count("odom", "base_link");
    assert!(
        (odom..=odom + estimates).contains(&base),
        "{base} odom -> base_link"
    );
    assert_eq!(msgs["/tf"].len(), odom + estimates + base);
    let goals = msgs.get("/goal").map_or(0, Vec::len);
    let people = msgs.get("/people").map_or(0, Vec::len);
    assert_eq!(msgs["/scene"].len(), msgs["/action"].len() + goals + people);
    let scene = &msgs["/scene"]
        .iter()
        .rev()
        .find(|m| m.2["entities"].as_array().unwrap().len() > 1)
        .unwrap()
        .2;
    assert_eq!(scene["entities"][1]["lines"].as_array().unwrap().len(), 5);

    // replay into a fresh namespace, recorded again there: the same samples
    let fresh = unique_ns("fresh");
    let f2 = dir.path().join("again.mcap");
    let mut again = Bg::spawn(
        RECORD,
        &[
            "--ns",
            &fresh,
            "--all",
            "-o",
            &f2.display().to_string(),
            "--json",
        ],
    );
    again.wait_stderr("recording");
    let o = run(REPLAY, &[&f1s, "--ns", &fresh, "--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let replayed: Value = serde_json::from_slice(&o.stdout).unwrap();
    let o = again.interrupt(Duration::from_secs(20));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let summary2: Value = serde_json::from_slice(&o.stdout).unwrap();
    let msgs2 = read_messages(&f2);
    for (topic, stats) in summary["topics"].as_object().unwrap() {
        let n = stats["messages"].as_u64().unwrap();
        if n == 0 {
            continue;
        }
        assert_eq!(replayed["published"][topic], n, "{topic}");
        let a: Vec<Value> = msgs[&format!("/{topic}")]
            .iter()
            .map(|m| without_seq(m.2.clone()))
            .collect();
        let b: Vec<Value> = msgs2
            .get(&format!("/{topic}"))
            .map_or(&[][..], Vec::as_slice)
            .iter()
            .map(|m| without_seq(m.2.clone()))
            .collect();
        // The second recorder is a tap like any other: on a loaded machine it may lose
        // samples (counted). What it got is the recording, in order, less exactly those.
        let missed = summary2["topics"][topic]["missed"].as_u64().unwrap() as usize;
        assert_eq!(a.len(), b.len() + missed, "{topic}");
        assert!(
            b.len() * 10 >= a.len() * 9,
            "{topic}: {} of {}",
            b.len(),
            a.len()
        );
        let mut rest = a.iter();
        for (i, x) in b.iter().enumerate() {
            assert!(
                rest.any(|y| y == x),
                "{topic}: replayed sample {i} is not the recorded one"
            );
        }
        if missed == 0 {
            assert!(a == b, "{topic}");
        }
    }

    // the killed recorder's file replays up to its last closed chunk
    let o = run(
        REPLAY,
        &[
            &killed.display().to_string(),
            "--ns",
            &unique_ns("killed"),
            "--speed",
            "100",
            "--linger",
            "0",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(r["published"]["scan"].as_u64().unwrap() >= 5, "{r}");
}

#[test]
fn bad_input_is_one_clear_line() {
    let dir = temp_dir("badbag");
    let garbage = dir.path().join("garbage.mcap");
    std::fs::write(&garbage, b"\x89MCAP0\r\n this is not mcap").unwrap();
    let g = garbage.display().to_string();
    let ns = unique_ns("bad");
    let out = dir.path().join("x.mcap").display().to_string();
    for (bin, args, want, code) in [
        (REPLAY, vec![g.as_str(), "--ns", &ns], "no floe messages", 1),
        (
            REPLAY,
            vec!["/nonexistent.mcap"],
            "cannot read /nonexistent.mcap",
            1,
        ),
        // refused where the flag is parsed, with clap's usage-error status
        (REPLAY, vec![g.as_str(), "--speed", "0"], "--speed", 2),
        (REPLAY, vec![g.as_str(), "lidar"], "unknown topic", 1),
        (RECORD, vec!["-o", &out, "--ns", &ns], "--all", 1),
        (
            RECORD,
            vec!["-o", &out, "--ns", &ns, "lidar"],
            "unknown topic",
            1,
        ),
        (RECORD, vec!["-o", &g, "--ns", &ns, "scan"], "exists", 1),
    ] {
        let o = run(bin, &args);
        assert_eq!(o.status.code(), Some(code), "{args:?}");
        let e = text(&o.stderr);
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(!e.contains("panicked"), "{e}");
    }
    let not_mcap = dir.path().join("text.mcap");
    std::fs::write(&not_mcap, "hello").unwrap();
    let o = run(REPLAY, &[&not_mcap.display().to_string()]);
    assert!(text(&o.stderr).contains("not an MCAP file"));
}

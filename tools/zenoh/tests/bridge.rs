//! `floe bridge` between namespaces over loopback TCP (multicast scouting off, a port of
//! its own per test): every topic through two bridges bit for bit, imports checked,
//! a bridge killed and restarted, two robots listed from one laptop, and the tools
//! (`floe topic`, `floe record`, `floe goal`, `floe estop` given `--zenoh`) through a bridge.

use std::net::TcpListener;
use std::time::{Duration, Instant};

use floe_tests::{Pace, Processes, signal, wait_until};
use serde_json::Value;
use shared_types::{
    EStop, FloeNode, Goal, Header, LaserScan, Namespace, Pod, Publisher, ServicePath, Subscriber,
    Topic, TopicSample, TopicVisitor,
};
use zenoh::Wait;

/// A port nothing listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// An exporting bridge of `ns` listening on `port` (its report on stdout at exit).
fn export_bridge(p: &mut Processes, ns: &str, port: u16, extra: &[&str]) -> u32 {
    let ep = endpoint(port);
    let mut args = vec![
        "bridge",
        "--ns",
        ns,
        "--listen",
        &ep,
        "--no-multicast",
        "--json",
        // at normal priority: on a loaded test machine the idle class starves it
        "--no-idle",
    ];
    args.extend_from_slice(extra);
    p.spawn_plain("floe-zenoh", &args)
}

/// A bridge mirroring `remote` into `ns`, connected to `port`.
fn mirror_bridge(p: &mut Processes, ns: &str, remote: &str, port: u16) -> u32 {
    let ep = endpoint(port);
    p.spawn_plain(
        "floe-zenoh",
        &[
            "bridge",
            "--ns",
            ns,
            "--mirror",
            remote,
            "--connect",
            &ep,
            "--no-multicast",
            "--json",
            "--no-idle",
        ],
    )
}

fn node(name: &str, ns: &str) -> FloeNode {
    FloeNode::builder(name)
        .namespace(Namespace::new(ns).unwrap())
        .create()
        .unwrap()
}

/// Bytes of one sample of `T`, every byte set from `seed` (a valid goal and e-stop, whose
/// values the bridges check).
fn sample_bytes<T: TopicSample>(seed: u64) -> Vec<u8> {
    let mut v = T::default();
    let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    for b in v.as_bytes_mut() {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        *b = (x >> 24) as u8;
    }
    let mut bytes = v.as_bytes().to_vec();
    match T::TOPIC {
        Some(Topic::Goal) => {
            let header = Header::from_bytes(&bytes[..24]).unwrap();
            bytes = Goal::at(header, 1.25, -3.5).as_bytes().to_vec();
        }
        Some(Topic::EStop) => {
            let header = Header::from_bytes(&bytes[..24]).unwrap();
            bytes = EStop::engage(header).as_bytes().to_vec();
        }
        _ => {}
    }
    bytes
}

/// One topic's end to end check: a publisher in A sending exact bytes, a subscriber in B.
trait RoundTrip {
    fn send(&self);
    /// The bytes of a received sample, if one came.
    fn received(&self) -> Option<Vec<u8>>;
    fn sent_bytes(&self) -> &[u8];
}

struct Typed<T: TopicSample> {
    tx: Publisher<T>,
    rx: Subscriber<T>,
    bytes: Vec<u8>,
}

impl<T: TopicSample> RoundTrip for Typed<T> {
    fn send(&self) {
        self.tx.forward(&self.bytes).unwrap();
    }
    fn received(&self) -> Option<Vec<u8>> {
        let mut last = None;
        while let Some(s) = self.rx.receive().unwrap() {
            last = Some(s.as_bytes().to_vec());
        }
        last
    }
    fn sent_bytes(&self) -> &[u8] {
        &self.bytes
    }
}

struct OpenRoundTrip<'a> {
    a: &'a FloeNode,
    b: &'a FloeNode,
    ns_a: Namespace,
    ns_b: Namespace,
}

impl TopicVisitor for OpenRoundTrip<'_> {
    type Output = Box<dyn RoundTrip>;
    fn visit<T: TopicSample>(self, topic: Topic) -> Box<dyn RoundTrip> {
        let tx = self
            .a
            .publisher_at::<T>(ServicePath {
                ns: self.ns_a,
                topic,
            })
            .unwrap();
        let rx = self
            .b
            .tap::<T>(ServicePath {
                ns: self.ns_b,
                topic,
            })
            .unwrap();
        Box::new(Typed {
            tx,
            rx,
            bytes: sample_bytes::<T>(topic as u64 + 1),
        })
    }
}

#[test]
fn every_topic_arrives_bit_for_bit_through_two_bridges() {
    let mut p = Processes::new("zb-a");
    let ns_a = p.ns.clone();
    let ns_b = floe_tests::unique_ns("zb-b");
    let port = free_port();
    // the grid at the stack's own pace: this test sends one every 100 ms
    export_bridge(&mut p, &ns_a, port, &["--rate", "grid=100"]);
    mirror_bridge(&mut p, &ns_b, &ns_a, port);
    let a = node("zb-test-a", &ns_a);
    let b = node("zb-test-b", &ns_b);
    let checks: Vec<(Topic, Box<dyn RoundTrip>)> = Topic::all()
        .iter()
        .map(|&t| {
            let v = OpenRoundTrip {
                a: &a,
                b: &b,
                ns_a: Namespace::new(&ns_a).unwrap(),
                ns_b: Namespace::new(&ns_b).unwrap(),
            };
            (t, t.visit(v))
        })
        .collect();
    let mut arrived: Vec<Option<Vec<u8>>> = vec![None; checks.len()];
    wait_until(
        Duration::from_secs(60),
        "a sample of every topic to come through both bridges",
        || {
            for ((_, c), got) in checks.iter().zip(arrived.iter_mut()) {
                if got.is_none() {
                    c.send();
                    *got = c.received();
                }
            }
            std::thread::sleep(Duration::from_millis(100));
            arrived.iter().all(Option::is_some)
        },
    );
    for ((topic, c), got) in checks.iter().zip(&arrived) {
        let got = got.as_ref().unwrap();
        assert_eq!(got.len(), topic.payload_size(), "{topic}");
        assert!(got == c.sent_bytes(), "{topic}: the bytes differ");
    }
    // and back: a goal set in the mirror's namespace reaches the robot's, once (the two
    // bridges do not echo it between them)
    let goal_in_a = a
        .tap::<Goal>(ServicePath {
            ns: Namespace::new(&ns_a).unwrap(),
            topic: Topic::Goal,
        })
        .unwrap();
    let goal_b = b
        .publisher_at::<Goal>(ServicePath {
            ns: Namespace::new(&ns_b).unwrap(),
            topic: Topic::Goal,
        })
        .unwrap();
    goal_b
        .publish(&Goal::at(Header::now(), 4.25, -1.5))
        .unwrap();
    let mut came = 0;
    let mut count = || {
        while let Some(g) = goal_in_a.receive().unwrap() {
            came += usize::from((g.x, g.y) == (4.25, -1.5));
        }
        came
    };
    wait_until(
        Duration::from_secs(20),
        "the mirror's goal in the robot's namespace",
        || count() > 0,
    );
    let until = Instant::now() + Duration::from_millis(1500);
    while Instant::now() < until {
        count();
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(count(), 1, "the goal came once");
    drop((goal_in_a, goal_b, checks, a, b));
    let stops = p.stop_all(Duration::from_secs(10));
    assert!(
        stops.iter().all(|(_, code)| *code == Some(0)),
        "both bridges exit 0 on SIGINT: {stops:?}"
    );
}

fn zenoh_peer(port: u16) -> zenoh::Session {
    let tools = floe_zenoh::session::ToolZenoh {
        zenoh: vec![endpoint(port)],
        ..Default::default()
    };
    floe_zenoh::session::open(tools.config().unwrap()).unwrap()
}

fn put(session: &zenoh::Session, key: &str, type_name: &str, bytes: Vec<u8>) {
    session
        .put(key, bytes)
        .encoding(floe_zenoh::key::encoding(type_name))
        .wait()
        .unwrap();
}

#[test]
fn imports_are_checked_and_refused_and_the_stack_goes_on() {
    let mut p = Processes::realtime_stack("zb-imp");
    let ns = p.ns.clone();
    let port = free_port();
    let bridge = export_bridge(&mut p, &ns, port, &["--max-import-hz", "5"]);
    let n = node("zb-test-imp", &ns);
    let goals = n
        .tap::<Goal>(ServicePath {
            ns: Namespace::new(&ns).unwrap(),
            topic: Topic::Goal,
        })
        .unwrap();
    let mut pace = Pace::new(&n, &ns);
    let z = zenoh_peer(port);
    let goal_key = format!("floe/{ns}/cmd/goal");
    // a valid goal, once the bridge's subscriber is matched
    let publisher = z
        .declare_publisher(goal_key.clone())
        .encoding(floe_zenoh::key::encoding("floe::Goal::v1"))
        .wait()
        .unwrap();
    wait_until(Duration::from_secs(30), "the bridge to subscribe", || {
        publisher.matching_status().wait().unwrap().matching()
    });
    pace.watch(Duration::from_millis(500));
    let good = Goal::at(Header::default(), 2.5, 1.5);
    publisher.put(good.as_bytes().to_vec()).wait().unwrap();
    let mut got_good = false;
    wait_until(Duration::from_secs(10), "the good goal", || {
        pace.drain();
        while let Some(g) = goals.receive().unwrap() {
            got_good |= g.x == 2.5 && g.y == 1.5;
        }
        got_good
    });
    // then the bad ones (each a goal of 7.5, 7.5 but for its fault), and a flood
    let marked = Goal::at(Header::default(), 7.5, 7.5);
    let nan = Goal::at(Header::default(), f64::NAN, 7.5);
    put(
        &z,
        &goal_key,
        "floe::Goal::v1",
        marked.as_bytes()[..39].to_vec(),
    );
    put(&z, &goal_key, "floe::Scan::v1", marked.as_bytes().to_vec());
    put(&z, &goal_key, "floe::Goal::v0", marked.as_bytes().to_vec());
    put(&z, &goal_key, "floe::Goal::v1", nan.as_bytes().to_vec());
    let mut bad_stop = EStop::engage(Header::default());
    bad_stop.engaged = 9;
    put(
        &z,
        &format!("floe/{ns}/cmd/estop"),
        "floe::EStop::v1",
        bad_stop.as_bytes().to_vec(),
    );
    // only goal and estop are taken in: a wheel command sent to the robot goes nowhere,
    // on the command key or the topic's own
    let wheels = n
        .tap::<shared_types::WheelCommand>(ServicePath {
            ns: Namespace::new(&ns).unwrap(),
            topic: Topic::WheelCommand,
        })
        .unwrap();
    let spin = shared_types::WheelCommand {
        left_rad_s: 99.0,
        ..Default::default()
    };
    for k in [
        format!("floe/{ns}/cmd/wheel_cmd"),
        format!("floe/{ns}/wheel_cmd"),
    ] {
        put(&z, &k, "floe::WheelCommand::v1", spin.as_bytes().to_vec());
    }
    // the goal topic buffers 4 samples: drain it as the flood goes on
    let mut arrived = Vec::new();
    let take = |arrived: &mut Vec<(f64, f64)>, pace: &mut Pace| {
        pace.drain();
        while let Some(g) = goals.receive().unwrap() {
            arrived.push((g.x, g.y));
        }
    };
    // 300 goals over about 1.5 s (a sender's pace, not a wait for anything)
    let flood_at = Instant::now();
    for i in 0..300 {
        let g = Goal::at(Header::default(), 3.0, 1.0 + f64::from(i) * 1e-3);
        publisher.put(g.as_bytes().to_vec()).wait().unwrap();
        take(&mut arrived, &mut pace);
        std::thread::sleep(Duration::from_millis(5));
    }
    let flood_took = flood_at.elapsed();
    let until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < until {
        take(&mut arrived, &mut pace);
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        arrived
            .iter()
            .all(|(x, y)| x.is_finite() && y.is_finite() && *x != 7.5 && *y != 7.5),
        "no refused goal reached the stack: {arrived:?}"
    );
    while let Some(w) = wheels.receive().unwrap() {
        assert_ne!(
            w.left_rad_s, 99.0,
            "a wheel command came in through the bridge"
        );
    }
    let flood_in = arrived.iter().filter(|(x, _)| *x == 3.0).count();
    // 5 Hz over the flood's duration, +1 for its first
    let allowed = 1 + (flood_took.as_secs_f64() * 5.0).ceil() as usize;
    assert!(
        (2..=allowed).contains(&flood_in),
        "the flood of 300 in {flood_took:?} is rate-limited to 5 Hz: {flood_in} got in"
    );
    pace.assert_undisturbed("the bridge refused samples and a flood");
    drop(publisher);
    let _ = z.close().wait();
    signal(bridge, "INT");
    let (code, out) = p.wait_output("floe-zenoh", Duration::from_secs(20));
    assert_eq!(code, Some(0), "{out}");
    let report: Value = serde_json::from_str(out.trim()).expect("the bridge's JSON report");
    let refused = &report["refused"];
    for kind in [
        "wrong-size",
        "unknown-type",
        "other-version",
        "not-finite",
        "bad-value",
    ] {
        assert_eq!(refused[kind], 1, "{kind}: {report}");
    }
    let too_fast =
        refused["too-fast"].as_u64().unwrap_or(0) + refused["backlog"].as_u64().unwrap_or(0);
    assert_eq!(
        too_fast as usize + flood_in,
        300,
        "every flooded goal is imported or refused and counted: {report}"
    );
    assert!(report["imported"].get("wheel_cmd").is_none(), "{report}");
    drop((wheels, goals, pace, n));
}

#[test]
fn a_killed_bridge_comes_back_and_the_stack_never_waits_for_it() {
    let mut p = Processes::realtime_stack("zb-kill");
    let ns = p.ns.clone();
    let ns_b = floe_tests::unique_ns("zb-kill-b");
    let port = free_port();
    let exporter = export_bridge(&mut p, &ns, port, &[]);
    mirror_bridge(&mut p, &ns_b, &ns, port);
    let n = node("zb-test-kill", &ns);
    let mut pace = Pace::new(&n, &ns);
    let b = node("zb-test-kill-b", &ns_b);
    let scans = b
        .tap::<LaserScan>(ServicePath {
            ns: Namespace::new(&ns_b).unwrap(),
            topic: Topic::Scan,
        })
        .unwrap();
    // the stack's decisions are watched all along
    let scans_arrive = |what: &str, pace: &mut Pace| {
        while scans.receive().unwrap().is_some() {}
        wait_until(Duration::from_secs(60), what, || {
            pace.drain();
            scans
                .receive()
                .unwrap()
                .is_some_and(|s| s.ranges.len() == 360)
        });
    };
    scans_arrive("scans through both bridges", &mut pace);
    pace.watch(Duration::from_millis(500));
    pace.assert_undisturbed("the bridges started");
    // slow: the bridge stopped for 1.5 s
    signal(exporter, "STOP");
    pace.watch(Duration::from_millis(1500));
    signal(exporter, "CONT");
    pace.assert_undisturbed("the bridge was stopped");
    scans_arrive("scans again after the bridge went on", &mut pace);
    // gone: killed outright, and started again on the same port
    signal(exporter, "KILL");
    pace.watch(Duration::from_millis(1500));
    pace.assert_undisturbed("the bridge was killed");
    export_bridge(&mut p, &ns, port, &[]);
    scans_arrive("scans from the restarted bridge", &mut pace);
    pace.watch(Duration::from_millis(500));
    pace.assert_undisturbed("the bridge was restarted");
    drop((scans, b, pace, n));
    p.stop_all(Duration::from_secs(10));
}

/// Publishes a scan and an odometry sample in `ns` every 100 ms while it lives.
fn fake_robot(ns: &str) -> floe_tests::Background {
    let ns = Namespace::new(ns).unwrap();
    floe_tests::Background::spawn(1 << 20, move |stop| {
        let n = FloeNode::builder("zb-robot")
            .namespace(ns)
            .create()
            .unwrap();
        let scan = n.publisher::<LaserScan>().unwrap();
        let odom = n.publisher_on::<shared_types::Pose2D>(Topic::Odom).unwrap();
        while !stop() {
            scan.publish_with(|s| s.ranges = [1.0; 360]).unwrap();
            odom.publish_with(|o| o.x = 1.0).unwrap();
            std::thread::sleep(Duration::from_millis(100));
        }
    })
}

#[test]
fn two_robots_are_listed_from_one_laptop() {
    let mut p = Processes::new("zb-r1");
    let r1 = p.ns.clone();
    let r2 = floe_tests::unique_ns("zb-r2");
    let _robots = (fake_robot(&r1), fake_robot(&r2));
    let p1 = free_port();
    let p2 = loop {
        let p = free_port();
        if p != p1 {
            break p;
        }
    };
    export_bridge(&mut p, &r1, p1, &[]);
    let ep1 = endpoint(p1);
    export_bridge(&mut p, &r2, p2, &["--connect", &ep1]);
    let mut seen = Vec::new();
    wait_until(
        Duration::from_secs(60),
        "both robots in one floe topic list --zenoh",
        || {
            // the inspector hands --zenoh over to floe-zenoh
            let (code, out, err) =
                Processes::run_to_end("floe-topic", &["list", "--zenoh", &ep1, "--json"], &[]);
            if code != Some(0) {
                assert!(err.contains("no floe bridge"), "{err}");
                return false;
            }
            let v: Value = serde_json::from_str(out.trim()).unwrap();
            seen =
                v.as_array()
                    .unwrap()
                    .iter()
                    .filter(|b| {
                        b["topics"].as_array().unwrap().iter().any(|t| {
                            t["topic"] == "scan" && t["type_name"] == "floe::LaserScan::v1"
                        })
                    })
                    .map(|b| b["namespace"].as_str().unwrap().to_owned())
                    .collect();
            seen.contains(&r1) && seen.contains(&r2)
        },
    );
    // and the table names both
    let (code, out, _) = Processes::run_to_end("floe-topic", &["list", "--zenoh", &ep1], &[]);
    assert_eq!(code, Some(0));
    assert!(out.contains(&r1) && out.contains(&r2), "{out}");
    p.stop_all(Duration::from_secs(10));
}

#[test]
fn the_tools_read_and_command_a_robot_through_its_bridge() {
    let mut p = Processes::realtime_stack("zb-tools");
    let ns = p.ns.clone();
    let port = free_port();
    let ep = endpoint(port);
    export_bridge(&mut p, &ns, port, &[]);
    let n = node("zb-test-tools", &ns);
    let path = |topic| ServicePath {
        ns: Namespace::new(&ns).unwrap(),
        topic,
    };
    let goals = n.tap::<Goal>(path(Topic::Goal)).unwrap();
    let stops = n.tap::<EStop>(path(Topic::EStop)).unwrap();
    // the bridge is up once it answers a listing
    wait_until(Duration::from_secs(60), "the bridge to answer", || {
        let (code, _, _) = Processes::run_to_end(
            "floe-zenoh",
            &["topic", "list", "--zenoh", &ep, "--ns", &ns],
            &[],
        );
        code == Some(0)
    });
    // a namespace no bridge exports is one clear error, not a silent wait
    let (code, _, err) = Processes::run_to_end(
        "floe-topic",
        &["echo", "--zenoh", &ep, "--ns", "nobody-here", "scan"],
        &[],
    );
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("no bridge of namespace nobody-here"), "{err}");

    // echo: two scans of 360 ranges
    let (code, out, err) = Processes::run_to_end(
        "floe-topic",
        &[
            "echo",
            "--zenoh",
            &ep,
            "--ns",
            &ns,
            "scan",
            "-n",
            "2",
            "--json",
            "--duration",
            "60",
        ],
        &[],
    );
    assert_eq!(code, Some(0), "{err}");
    let lines: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert!(
        lines
            .iter()
            .all(|l| l["ranges"].as_array().unwrap().len() == 360)
    );

    // hz: the stack's 10 Hz
    let (code, out, err) = Processes::run_to_end(
        "floe-topic",
        &[
            "hz",
            "--zenoh",
            &ep,
            "--ns",
            &ns,
            "odom",
            "--duration",
            "4",
            "--json",
        ],
        &[],
    );
    assert_eq!(code, Some(0), "{err}");
    let last: Value = serde_json::from_str(out.lines().last().expect("a report")).unwrap();
    let rate = last["rate_hz"].as_f64().unwrap();
    assert!((9.0..=11.0).contains(&rate), "{last}");

    // goal and e-stop through the bridge
    let (code, _, err) =
        Processes::run_to_end("floe-goal", &["--zenoh", &ep, "--ns", &ns, "2", "1.5"], &[]);
    assert_eq!(code, Some(0), "{err}");
    let (code, _, err) =
        Processes::run_to_end("floe-estop", &["--zenoh", &ep, "--ns", &ns, "on"], &[]);
    assert_eq!(code, Some(0), "{err}");
    let mut goal_in = false;
    let mut stop_in = false;
    wait_until(Duration::from_secs(10), "the goal and the e-stop", || {
        while let Some(g) = goals.receive().unwrap() {
            goal_in |= (g.x, g.y) == (2.0, 1.5);
        }
        while let Some(s) = stops.receive().unwrap() {
            stop_in |= s.engaged == 1;
        }
        goal_in && stop_in
    });

    // a recording of the remote robot
    let dir = floe_tests::temp_dir("zb-rec");
    let file = dir.path().join("remote.mcap");
    let f = file.to_str().unwrap();
    let (code, _, err) = Processes::run_to_end(
        "floe-record",
        &[
            "--zenoh",
            &ep,
            "--ns",
            &ns,
            "-o",
            f,
            "--duration",
            "3",
            "scan",
            "odom",
        ],
        &[],
    );
    assert_eq!(code, Some(0), "{err}");
    let bytes = std::fs::read(&file).unwrap();
    let recording = floe_bag::read_recording(&bytes, &[Topic::Scan, Topic::Odom]).unwrap();
    let scans = recording
        .messages
        .iter()
        .filter(|m| m.topic == Topic::Scan)
        .count();
    assert!(scans >= 20, "about 30 scans in 3 s: {scans}");

    // nothing listens there: one clear line, a failure status
    let nowhere = endpoint(free_port());
    let (code, _, err) = Processes::run_to_end(
        "floe-goal",
        &["--zenoh", &nowhere, "--ns", &ns, "1", "1"],
        &[],
    );
    assert_ne!(code, Some(0));
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.starts_with("floe goal: error:"), "{err}");
    drop((goals, stops, n));
    p.stop_all(Duration::from_secs(10));
}

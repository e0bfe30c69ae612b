//! End-to-end tests of the floe IPC layer over real iceoryx2 shared memory.
//!
//! Every test uses its own namespace (process id + counter), so the tests run in parallel
//! with each other and with other test binaries. Tests that count or kill what they created
//! also use their own iceoryx2 domain (file prefix). Some tests run this test binary again as
//! a child process (`child_process`, ignored when run directly).

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use shared_types::iceoryx2::prelude::{
    CallbackProgression, Node, NodeState, PlacementDefault, ZeroCopySend,
};
use shared_types::*;

/// Generous: a loaded CI machine with 2 cores must never time out.
const WAIT: Duration = Duration::from_secs(20);

static COUNTER: AtomicU32 = AtomicU32::new(0);

fn unique_ns(tag: &str) -> Namespace {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    Namespace::new(&format!("t-{tag}-{}-{n}", std::process::id())).unwrap()
}

fn unique_domain() -> String {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("iox2_flt{}x{n}_", std::process::id())
}

fn node(ns: Namespace) -> FloeNode {
    FloeNode::builder("floe-test")
        .namespace(ns)
        .create()
        .unwrap()
}

fn node_in(ns: Namespace, domain: &str) -> FloeNode {
    FloeNode::builder("floe-test")
        .namespace(ns)
        .domain(domain)
        .create()
        .unwrap()
}

// ---------------------------------------------------------------------------------------------
// Deterministic content for every sample type.

trait Fixture: TopicSample + PartialEq {
    fn fill(&mut self, k: u64);
}

fn header(k: u64) -> Header {
    Header {
        seq: 0,
        stamp_ns: 1_000 + k,
        origin_stamp_ns: 900 + k,
    }
}

impl Fixture for LaserScan {
    fn fill(&mut self, k: u64) {
        self.header = header(k);
        self.angle_min = -core::f32::consts::PI;
        self.angle_increment = core::f32::consts::TAU / SCAN_BEAMS as f32;
        self.range_min = 0.15;
        self.range_max = 12.0;
        for (i, r) in self.ranges.iter_mut().enumerate() {
            *r = if i % 7 == 0 {
                NO_RETURN
            } else {
                i as f32 * 0.01 + k as f32
            };
        }
    }
}

impl Fixture for WheelTicks {
    fn fill(&mut self, k: u64) {
        self.header = header(k);
        self.left_ticks = 1_200 * k as i64 + 5;
        self.right_ticks = -7 * k as i64;
        self.tick = 3 * k;
        self.dt_s = 0.1;
    }
}

impl Fixture for Pose2D {
    fn fill(&mut self, k: u64) {
        self.header = header(k);
        self.x = k as f64 + 0.5;
        self.y = -(k as f64);
        self.theta = 0.25;
        self.v = 0.15;
        self.omega = -0.75;
    }
}

impl Fixture for EpisodeStatus {
    fn fill(&mut self, k: u64) {
        self.header = header(k);
        self.episode = 3;
        self.state = EpisodeState::Collision as u32;
        self.ticks = 1_234 + k;
        self.sim_time_s = 12.5;
        self.path_length_m = 17.129;
        self.distance_to_goal_m = 0.2;
        self.min_clearance_m = 0.05;
        self.e2e_p50_us = 80.0;
        self.e2e_p99_us = 250.0;
        self.e2e_max_us = 900.0;
    }
}

impl Fixture for Goal {
    fn fill(&mut self, k: u64) {
        self.header = header(k);
        self.x = 11.0;
        self.y = 11.0 + k as f64;
    }
}

impl Fixture for OccupancyGrid {
    fn fill(&mut self, k: u64) {
        self.header = header(k);
        self.set_geometry(0.05, -6.4, -6.4);
        for (i, c) in self.cells.iter_mut().enumerate() {
            *c = ((i * 31 + k as usize) % 251) as u8 as i8;
        }
    }
}

impl Fixture for TrajectoryOccupancy {
    fn fill(&mut self, k: u64) {
        self.header = header(k);
        for a in 0..ACTIONS {
            self.priority[a] = a as f32 * 0.1 + k as f32;
            self.support[a] = a as f32 * 0.2 - k as f32;
        }
    }
}

impl Fixture for Action {
    fn fill(&mut self, k: u64) {
        self.header = header(k);
        self.index = 2;
        self.shield_mask = 0b10001;
        self.v = 0.15;
        self.omega = 0.0;
        self.q_values = [0.1, 0.2, 0.9 + k as f32, -0.3, 0.0];
    }
}

impl Fixture for WheelCommand {
    fn fill(&mut self, k: u64) {
        self.header = header(k);
        self.left_rad_s = 3.0;
        self.right_rad_s = -1.5 - k as f32;
        self.flags = WheelCommand::WATCHDOG_STOP | WheelCommand::ESTOP_LATCHED;
    }
}

impl Fixture for EStop {
    fn fill(&mut self, k: u64) {
        *self = EStop::engage(header(k));
    }
}

/// Calls `$f::<Type>(topic, args...)` for every topic.
macro_rules! for_each_topic {
    ($f:ident($($arg:expr),*)) => {
        $f::<LaserScan>(Topic::Scan $(, $arg)*);
        $f::<WheelTicks>(Topic::WheelTicks $(, $arg)*);
        $f::<Pose2D>(Topic::GroundTruth $(, $arg)*);
        $f::<EpisodeStatus>(Topic::Episode $(, $arg)*);
        $f::<OccupancyGrid>(Topic::Grid $(, $arg)*);
        $f::<TrajectoryOccupancy>(Topic::TrajectoryOccupancy $(, $arg)*);
        $f::<Pose2D>(Topic::PoseEstimate $(, $arg)*);
        $f::<Pose2D>(Topic::Odom $(, $arg)*);
        $f::<Goal>(Topic::Goal $(, $arg)*);
        $f::<Action>(Topic::Action $(, $arg)*);
        $f::<WheelCommand>(Topic::WheelCommand $(, $arg)*);
        $f::<EStop>(Topic::EStop $(, $arg)*);
    };
}

/// A different `k` per topic, so that a mix-up between topics is caught.
fn k_of(topic: Topic) -> u64 {
    Topic::all().iter().position(|t| *t == topic).unwrap() as u64 + 1
}

fn expected<T: Fixture>(topic: Topic, seq: u64) -> T {
    let mut v = T::default();
    v.fill(k_of(topic));
    v.header_mut().seq = seq;
    v
}

fn expect_received<T: Fixture>(topic: Topic, sub: &Subscriber<T>, listener: &Listener, seq: u64) {
    assert!(
        listener.timed_wait(WAIT).unwrap() > 0,
        "{topic}: no wake-up"
    );
    let got = sub
        .receive()
        .unwrap()
        .unwrap_or_else(|| panic!("{topic}: no sample"));
    assert_eq!(*got, expected::<T>(topic, seq), "{topic}");
}

// ---------------------------------------------------------------------------------------------
// Child processes: this binary, run again with `FLOE_TEST_ROLE` set.

const CHILD_TEST: &str = "child_process";

#[test]
#[ignore = "run as a child process by the other tests"]
fn child_process() {
    let Ok(role) = std::env::var("FLOE_TEST_ROLE") else {
        return;
    };
    // The namespace comes from FLOE_NS, the builder's default.
    let mut builder = FloeNode::builder("floe-test-child");
    if let Ok(domain) = std::env::var("FLOE_TEST_DOMAIN") {
        builder = builder.domain(&domain);
    }
    let node = builder.create().unwrap();
    match role.as_str() {
        "publish_all" => {
            fn publish_one<T: Fixture>(
                topic: Topic,
                node: &FloeNode,
                keep: &mut Vec<Box<dyn std::any::Any>>,
            ) {
                let publisher = node.publisher_on::<T>(topic).unwrap();
                assert_eq!(publisher.publish_with(|s| s.fill(k_of(topic))).unwrap(), 1);
                keep.push(Box::new(publisher));
            }
            // the publishers (and their data segments) live until the parent has read
            let mut publishers = Vec::new();
            for_each_topic!(publish_one(&node, &mut publishers));
            println!("FLOE-CHILD:SENT");
            // wait until the parent closes our stdin
            let _ = std::io::stdin().read_to_end(&mut Vec::new());
            drop(publishers);
        }
        "hold" => {
            let publisher = node.publisher::<LaserScan>().unwrap();
            let _subscriber = node.subscriber::<LaserScan>().unwrap();
            let _listener = node.listener::<LaserScan>().unwrap();
            publisher.publish_with(|s| s.fill(1)).unwrap();
            println!("FLOE-CHILD:READY");
            // blocks until killed
            let _ = std::io::stdin().read_to_end(&mut Vec::new());
            unreachable!("the parent kills this process");
        }
        other => panic!("unknown role {other}"),
    }
}

struct Child {
    process: std::process::Child,
    lines: mpsc::Receiver<String>,
}

impl Child {
    fn spawn(role: &str, ns: &Namespace, domain: Option<&str>) -> Self {
        let mut cmd = Command::new(std::env::current_exe().unwrap());
        cmd.args([
            CHILD_TEST,
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("FLOE_TEST_ROLE", role)
        .env("FLOE_NS", ns.as_str())
        .env_remove("FLOE_TEST_DOMAIN")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped());
        if let Some(domain) = domain {
            cmd.env("FLOE_TEST_DOMAIN", domain);
        }
        let mut process = cmd.spawn().unwrap();
        let stdout = process.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Self { process, lines }
    }

    fn expect(&mut self, marker: &str) {
        loop {
            match self.lines.recv_timeout(WAIT) {
                Ok(line) if line.contains(marker) => return,
                Ok(_) => continue,
                Err(e) => panic!("child did not print {marker}: {e}"),
            }
        }
    }

    /// Closes the child's stdin and expects a clean exit.
    fn finish(mut self) {
        drop(self.process.stdin.take());
        let status = self.process.wait().unwrap();
        assert!(status.success(), "child failed: {status}");
    }

    /// SIGKILL, the way a crash leaves things.
    fn kill(mut self) {
        self.process.kill().unwrap();
        self.process.wait().unwrap();
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.process.kill();
        let _ = self.process.wait();
    }
}

// ---------------------------------------------------------------------------------------------
// Shared-memory bookkeeping.

fn files_with_prefix(prefix: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, prefix: &str, recurse: bool, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if entry.file_name().to_string_lossy().starts_with(prefix) {
                out.push(path.clone());
            }
            if recurse && path.is_dir() {
                walk(&path, prefix, recurse, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(Path::new("/dev/shm"), prefix, false, &mut out);
    walk(Path::new("/tmp/iceoryx2"), prefix, true, &mut out);
    out
}

/// Removes the domain's `.global_mgmt` segment, a 16-byte node counter that iceoryx2 keeps
/// per domain and version on purpose (it never removes it itself), and returns the files that
/// remained besides it. Only this test uses the domain, so removing the counter is safe.
fn leftovers_besides_node_counter(domain: &str) -> Vec<PathBuf> {
    let (counter, rest): (Vec<_>, Vec<_>) = files_with_prefix(domain)
        .into_iter()
        .partition(|f| f.to_string_lossy().ends_with(".global_mgmt"));
    for f in counter {
        std::fs::remove_file(f).unwrap();
    }
    rest
}

fn node_states(domain: &str) -> (usize, usize) {
    let (mut alive, mut dead) = (0, 0);
    Node::<Ipc>::list(&floe_config(Some(domain)).unwrap(), |state| {
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(_) => dead += 1,
            _ => (),
        }
        CallbackProgression::Continue
    })
    .unwrap();
    (alive, dead)
}

// ---------------------------------------------------------------------------------------------
// The tests.

#[test]
fn every_sample_round_trips_between_two_nodes() {
    let ns = unique_ns("rt");
    let tx = node(ns);
    let rx = node(ns);
    fn one<T: Fixture>(topic: Topic, tx: &FloeNode, rx: &FloeNode) {
        let sub = rx.subscriber_on::<T>(topic).unwrap();
        let woken = rx.listener_on(topic).unwrap();
        let publisher = tx.publisher_on::<T>(topic).unwrap();

        // written in place through the loan (the 64 KiB grid included)
        assert_eq!(publisher.publish_with(|s| s.fill(k_of(topic))).unwrap(), 1);
        expect_received(topic, &sub, &woken, 1);

        // copied from a value; the publisher overwrites seq
        let mut value = expected::<T>(topic, 77);
        value.header_mut().seq = 77;
        publisher.publish(&value).unwrap();
        expect_received(topic, &sub, &woken, 2);
        assert_eq!(publisher.sent(), 2);
        assert_eq!((sub.received(), sub.missed()), (2, 0));
    }
    for_each_topic!(one(&tx, &rx));
}

#[test]
fn every_sample_round_trips_between_two_processes() {
    let ns = unique_ns("xp");
    let rx = node(ns);
    fn open<T: Fixture>(topic: Topic, rx: &FloeNode, ports: &mut Vec<Box<dyn FnOnce()>>) {
        let sub = rx.subscriber_on::<T>(topic).unwrap();
        let woken = rx.listener_on(topic).unwrap();
        ports.push(Box::new(move || expect_received(topic, &sub, &woken, 1)));
    }
    let mut checks: Vec<Box<dyn FnOnce()>> = Vec::new();
    for_each_topic!(open(&rx, &mut checks));

    let mut child = Child::spawn("publish_all", &ns, None);
    child.expect("FLOE-CHILD:SENT");
    for check in checks {
        check();
    }
    child.finish();
}

#[test]
fn large_sample_is_written_through_the_loan() {
    let ns = unique_ns("loan");
    let node = node(ns);
    let sub = node.subscriber::<OccupancyGrid>().unwrap();
    let publisher = node.publisher::<OccupancyGrid>().unwrap();

    let mut loan = publisher.loan().unwrap();
    assert!(loan.as_mut_ptr().is_aligned());
    let mut grid = loan.zeroed();
    assert!(grid.cells.iter().all(|c| *c == LOG_ODDS_UNKNOWN));
    grid.set_geometry(0.1, 0.0, 0.0);
    *grid.cell_mut(255, 255).unwrap() = -42;
    grid.send().unwrap();

    let got = sub.receive().unwrap().unwrap();
    assert_eq!(got.cell(255, 255), Some(-42));
    assert_eq!(got.cells[GRID_CELLS - 1], -42);
    assert_eq!(got.header.seq, 1);

    // an unsent loan is returned
    drop(publisher.loan().unwrap());
    assert!(sub.receive().unwrap().is_none());
}

#[test]
fn a_large_sample_overwritten_in_place_arrives_whole() {
    let ns = unique_ns("overwrite");
    let node = node(ns);
    let sub = node.subscriber::<OccupancyGrid>().unwrap();
    let publisher = node.publisher::<OccupancyGrid>().unwrap();
    let mut map = OccupancyGrid::new_boxed();
    for k in 1..=3u64 {
        map.fill(k);
        publisher.publish_overwrite(|g| *g = *map).unwrap();
        let got = sub.receive().unwrap().unwrap();
        assert_eq!(got.header.seq, k, "the send numbers it");
        assert_eq!(got.header.stamp_ns, map.header.stamp_ns);
        assert_eq!(got.cells[..], map.cells[..], "round {k}");
        assert_eq!(got.origin_x, map.origin_x);
    }
    // a fill that writes one cell keeps what the loan held: zeros or an earlier grid, never
    // anything else (every byte pattern of a grid is a grid)
    publisher.publish_overwrite(|g| g.cells[7] = 9).unwrap();
    let got = sub.receive().unwrap().unwrap();
    assert_eq!(got.cells[7], 9);
    assert_eq!(got.header.seq, 4);
}

/// The scan's layout under an older version of its type name (same size).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::LaserScan::v0")]
struct LaserScanV0 {
    scan: LaserScan,
}

// SAFETY: a `LaserScan` (itself `Pod`) and nothing else.
unsafe impl shared_types::Pod for LaserScanV0 {}

impl TopicSample for LaserScanV0 {
    const TYPE_NAME: &'static str = "floe::LaserScan::v0";
    const TOPIC: Option<Topic> = Some(Topic::Scan);
    fn header(&self) -> &Header {
        &self.scan.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.scan.header
    }
}

#[test]
fn a_stale_type_version_is_refused_with_a_clear_error() {
    let ns = unique_ns("stale");
    let stale = node(ns);
    let current = node(ns);
    let _old_publisher = stale.publisher::<LaserScanV0>().unwrap();

    let err = current.subscriber::<LaserScan>().unwrap_err();
    assert!(matches!(
        err,
        OpenError::IncompatibleType {
            expected: "floe::LaserScan::v1",
            ..
        }
    ));
    assert_eq!(
        err.to_string(),
        format!(
            "topic floe/{ns}/scan carries another sample type or version than floe::LaserScan::v1 \
             (it carries floe::LaserScan::v0, 1480 bytes; a stale peer?)"
        )
    );
    assert!(matches!(
        current.publisher::<LaserScan>().unwrap_err(),
        OpenError::IncompatibleType { .. }
    ));
    // listeners are typeless and still work; other topics are unaffected
    current.listener::<LaserScan>().unwrap();
    current.subscriber::<WheelTicks>().unwrap();
}

#[test]
fn a_type_on_a_foreign_topic_is_refused() {
    let node = node(unique_ns("wrong"));
    node.publisher_on::<Pose2D>(Topic::Odom).unwrap();
    let err = node.publisher_on::<Pose2D>(Topic::Scan).unwrap_err();
    assert!(matches!(err, OpenError::WrongTopic { .. }));
    assert!(
        err.to_string()
            .ends_with("/scan carries floe::LaserScan::v1, not floe::Pose2D::v1"),
        "{err}"
    );
}

#[test]
fn namespaces_isolate() {
    let (ns_a, ns_b) = (unique_ns("iso-a"), unique_ns("iso-b"));
    let a = node(ns_a);
    let b = node(ns_b);
    let sub_a = a.subscriber::<Goal>().unwrap();
    let woken_a = a.listener::<Goal>().unwrap();
    let sub_b = b.subscriber::<Goal>().unwrap();
    let woken_b = b.listener::<Goal>().unwrap();

    let publisher = a.publisher::<Goal>().unwrap();
    assert_eq!(publisher.publish_with(|g| g.fill(1)).unwrap(), 1);

    // delivery is done when `publish` returns: A has it, so B would have it too by now
    assert!(woken_a.timed_wait(WAIT).unwrap() > 0);
    assert!(sub_a.receive().unwrap().is_some());
    assert_eq!(woken_b.try_wait().unwrap(), 0);
    assert!(sub_b.receive().unwrap().is_none());

    // and the other way round
    // (a publisher must outlive the delivery: iceoryx2 drops what a publisher sent if it
    // disappears before the subscriber connected to it)
    let publisher_b = b.publisher::<Goal>().unwrap();
    publisher_b.publish_with(|g| g.fill(2)).unwrap();
    assert!(woken_b.timed_wait(WAIT).unwrap() > 0);
    assert_eq!(sub_b.receive().unwrap().unwrap().y, 13.0);
    assert!(sub_a.receive().unwrap().is_none());
}

#[test]
fn bad_namespaces_are_rejected_clearly() {
    let err = Namespace::new("my robot").unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid namespace \"my robot\": character ' ' at position 2 is not allowed \
         (use 1 to 64 ASCII letters, digits, '-' or '_')"
    );
    assert!(
        Namespace::new("")
            .unwrap_err()
            .to_string()
            .contains("it is empty")
    );
    assert!(Namespace::new("a/b").is_err());
    assert!(Namespace::new(&"n".repeat(65)).is_err());
    let err: NodeCreateError = Namespace::new("ü").unwrap_err().into();
    assert!(err.to_string().starts_with("invalid namespace \"ü\""));
}

#[test]
fn a_listener_wakes_up_on_publish_from_another_thread() {
    let ns = unique_ns("wake");
    let node = node(ns);
    let sub = node.subscriber::<EStop>().unwrap();
    let woken = node.listener::<EStop>().unwrap();

    // nothing published yet: the wait times out
    assert_eq!(woken.timed_wait(Duration::from_millis(20)).unwrap(), 0);
    // so does a wait shorter than a microsecond (iceoryx2 0.10 alone would block for good:
    // its socket timeout of zero microseconds means "no timeout")
    for t in [
        Duration::ZERO,
        Duration::from_nanos(1),
        Duration::from_nanos(999),
    ] {
        assert_eq!(woken.timed_wait(t).unwrap(), 0, "{t:?}");
    }

    let (go, go_rx) = mpsc::channel::<()>();
    let (done, done_rx) = mpsc::channel::<()>();
    let publisher_thread = std::thread::Builder::new()
        .stack_size(1 << 20) // creating ports needs more than 224 KiB
        .spawn(move || {
            let node = FloeNode::builder("floe-test-thread")
                .namespace(ns)
                .create()
                .unwrap();
            let publisher = node.publisher::<EStop>().unwrap();
            go_rx.recv().unwrap();
            publisher.publish(&EStop::engage(Header::now())).unwrap();
            // the publisher must outlive the delivery
            done_rx.recv().unwrap();
        })
        .unwrap();

    go.send(()).unwrap();
    assert!(woken.timed_wait(WAIT).unwrap() > 0);
    assert!(sub.receive().unwrap().unwrap().is_engaged());
    done.send(()).unwrap();
    publisher_thread.join().unwrap();
}

#[test]
fn overwritten_samples_are_counted_as_missed() {
    let node = node(unique_ns("miss"));
    let sub = node.subscriber::<LaserScan>().unwrap();
    let publisher = node.publisher::<LaserScan>().unwrap();
    let buffer = qos(Topic::Scan).subscriber_buffer as u64;

    publisher.publish_with(|s| s.fill(1)).unwrap();
    assert_eq!(sub.receive().unwrap().unwrap().header.seq, 1);
    for _ in 0..10 {
        publisher.publish_with(|s| s.fill(1)).unwrap();
    }
    let newest = sub.latest().unwrap().unwrap();
    assert_eq!(newest.header.seq, 11);
    assert_eq!(sub.received(), 1 + buffer);
    assert_eq!(sub.missed(), 10 - buffer);
}

#[test]
fn services_are_listed_with_their_ports() {
    let ns = unique_ns("list");
    let other = unique_ns("list-other");
    let node = node(ns);
    let _publisher = node.publisher::<LaserScan>().unwrap();
    let _s1 = node.subscriber::<LaserScan>().unwrap();
    let _s2 = node.subscriber::<LaserScan>().unwrap();
    let _odom = node.subscriber_on::<Pose2D>(Topic::Odom).unwrap();
    let _elsewhere = node
        .publisher_at::<Goal>(ServicePath {
            ns: other,
            topic: Topic::Goal,
        })
        .unwrap();

    let services = node.list_services(Some(&ns)).unwrap();
    let summary: Vec<_> = services
        .iter()
        .map(|s| {
            (
                s.topic.as_str(),
                s.type_name.as_str(),
                s.payload_size,
                s.ports,
            )
        })
        .collect();
    assert_eq!(
        summary,
        [
            (
                "odom",
                "floe::Pose2D::v1",
                64,
                Some(PortCounts {
                    publishers: 0,
                    subscribers: 1
                })
            ),
            (
                "scan",
                "floe::LaserScan::v1",
                1480,
                Some(PortCounts {
                    publishers: 1,
                    subscribers: 2
                })
            ),
        ]
    );
    assert!(
        services
            .iter()
            .all(|s| s.namespace == ns.as_str() && s.nodes >= 1)
    );

    let all = node.list_services(None).unwrap();
    assert!(
        all.iter()
            .any(|s| s.namespace == other.as_str() && s.topic == "goal")
    );
}

#[test]
fn no_shared_memory_is_left_behind() {
    let domain = unique_domain();
    let ns = unique_ns("shm");
    assert!(files_with_prefix(&domain).is_empty());
    {
        let a = node_in(ns, &domain);
        let b = node_in(ns, &domain);
        let sub = b.subscriber::<OccupancyGrid>().unwrap();
        let woken = b.listener::<OccupancyGrid>().unwrap();
        let publisher = a.publisher::<OccupancyGrid>().unwrap();
        publisher.publish_with(|g| g.fill(1)).unwrap();
        assert!(woken.timed_wait(WAIT).unwrap() > 0);
        let sample = sub.receive().unwrap().unwrap();
        assert_eq!(sample.header.seq, 1);

        let files = files_with_prefix(&domain);
        assert!(
            files.iter().any(|f| f.starts_with("/dev/shm")),
            "the test must see the domain's shared memory: {files:?}"
        );
        // the node is dropped before its ports: they keep it alive until they are gone
        drop(a);
        drop(sample);
    }
    let left = leftovers_besides_node_counter(&domain);
    assert!(left.is_empty(), "left behind: {left:?}");
    assert!(files_with_prefix(&domain).is_empty());
}

#[test]
fn dead_nodes_are_cleaned_up() {
    let domain = unique_domain();
    let ns = unique_ns("dead");

    // a process dies by SIGKILL while holding a node, ports and shared memory
    let mut child = Child::spawn("hold", &ns, Some(&domain));
    child.expect("FLOE-CHILD:READY");
    child.kill();
    assert_eq!(node_states(&domain), (0, 1));
    assert!(!files_with_prefix(&domain).is_empty());

    // the next node in the domain removes it on start
    let survivor = node_in(ns, &domain);
    assert_eq!(
        survivor.startup_cleanup(),
        DeadNodeCleanup {
            cleaned: 1,
            failed: 0
        }
    );
    assert_eq!(node_states(&domain), (1, 0));

    // ... and an explicit sweep works without creating a node
    let mut child = Child::spawn("hold", &ns, Some(&domain));
    child.expect("FLOE-CHILD:READY");
    child.kill();
    assert_eq!(node_states(&domain), (1, 1));
    assert_eq!(
        cleanup_dead_nodes(Some(&domain)).unwrap(),
        DeadNodeCleanup {
            cleaned: 1,
            failed: 0
        }
    );
    assert_eq!(survivor.cleanup_dead_nodes(), DeadNodeCleanup::default());

    // the dead processes' services are usable again, and nothing is left once all are gone
    let publisher = survivor.publisher::<LaserScan>().unwrap();
    let sub = survivor.subscriber::<LaserScan>().unwrap();
    publisher.publish_with(|s| s.fill(2)).unwrap();
    assert_eq!(sub.receive().unwrap().unwrap().header.seq, 1);
    drop((publisher, sub, survivor));
    let left = leftovers_besides_node_counter(&domain);
    assert!(left.is_empty(), "left behind: {left:?}");
    assert!(files_with_prefix(&domain).is_empty());
}

#[test]
fn a_late_subscriber_gets_the_history_once_the_publisher_updates() {
    let node = node(unique_ns("hist"));
    let publisher = node.publisher::<Goal>().unwrap();
    publisher
        .publish_with(|g| g.fill(k_of(Topic::Goal)))
        .unwrap();

    // history is pushed by the publisher: on its next send or update_connections()
    let late = node.subscriber::<Goal>().unwrap();
    assert!(late.receive().unwrap().is_none());
    publisher.update_connections().unwrap();
    assert_eq!(
        *late.receive().unwrap().unwrap(),
        expected::<Goal>(Topic::Goal, 1)
    );
    assert_eq!(qos(Topic::Goal).history, 1);
}

#[test]
fn a_waitset_waits_on_several_topics() {
    let node = node(unique_ns("ws"));
    let scans = node.listener::<LaserScan>().unwrap();
    let estops = node.listener::<EStop>().unwrap();
    let estop_sub = node.subscriber::<EStop>().unwrap();
    let publisher = node.publisher::<EStop>().unwrap();

    let waitset = node.waitset().unwrap();
    let scan_guard = waitset.attach(&scans).unwrap();
    let estop_guard = waitset.attach(&estops).unwrap();

    publisher.publish(&EStop::release(Header::now())).unwrap();
    let mut woke = Vec::new();
    let n = waitset
        .wait_with(WAIT, |w| woke.push((w.is(&scan_guard), w.is(&estop_guard))))
        .unwrap();
    assert_eq!(woke, [(false, true)]);
    assert_eq!(n, 1);
    assert!(estops.try_wait().unwrap() > 0);
    assert!(!estop_sub.receive().unwrap().unwrap().is_engaged());
}

#[test]
fn wait_and_consume_drains_the_listeners_that_fired_and_only_those() {
    let node = node(unique_ns("wsc"));
    let scans = node.listener::<LaserScan>().unwrap();
    let estops = node.listener::<EStop>().unwrap();
    let actions = node.listener::<Action>().unwrap();
    let (estop_pub, action_pub) = (
        node.publisher::<EStop>().unwrap(),
        node.publisher::<Action>().unwrap(),
    );
    let waitset = node.waitset().unwrap();
    let listeners = [scans, estops, actions];
    let _guards = waitset.attach_all(&listeners).unwrap();

    // one topic fired: it is drained, so the next wait sleeps (times out)
    estop_pub.publish(&EStop::release(Header::now())).unwrap();
    waitset.wait_and_consume(&listeners, WAIT).unwrap();
    assert_eq!(listeners[1].try_wait().unwrap(), 0, "drained");
    assert_eq!(waitset.wait(Duration::from_millis(20)).unwrap(), 0);

    // two fired: both drained in one call
    estop_pub.publish(&EStop::release(Header::now())).unwrap();
    action_pub.publish_with(|a| a.index = 1).unwrap();
    // both notifications are pending before the wait (they were sent first)
    waitset.wait_and_consume(&listeners, WAIT).unwrap();
    assert_eq!(listeners[1].try_wait().unwrap(), 0);
    assert_eq!(listeners[2].try_wait().unwrap(), 0);
    assert_eq!(waitset.wait(Duration::from_millis(20)).unwrap(), 0);

    // a listener passed but not attached is drained every time
    let extra = node.listener::<Action>().unwrap();
    action_pub.publish_with(|a| a.index = 2).unwrap();
    waitset
        .wait_and_consume(std::slice::from_ref(&extra), WAIT)
        .unwrap();
    assert_eq!(extra.try_wait().unwrap(), 0, "drained though not attached");
    // the attached action listener fired and was not passed: still pending
    assert!(waitset.wait(Duration::from_millis(20)).unwrap() > 0);
}

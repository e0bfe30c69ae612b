//! `floe view` against a running stack: a WebSocket client speaking Foxglove's protocol (the
//! SDK's subprotocol `foxglove.sdk.v1`) sees every topic, decodes the scan, the grid and the
//! scene, and publishes goals that reach the stack (or are refused).

use std::net::TcpListener;
use std::path::Path;
use std::time::{Duration, Instant};

use floe_foxglove_client::{Event, FoxgloveClient};
use floe_tests::{Pace, Processes, signal, wait_until};
use serde_json::Value;
use shared_types::{FloeNode, Goal, Namespace, Pose2D, Topic};

/// A 6 m x 3 m room, no obstacles, one person standing in a corner (the robot's goals
/// come from the client).
const ROOM: &str = r#"
name = "view-room"
description = "a 6 m x 3 m room"
[world]
size = [6.0, 3.0]
[start]
position = [1.0, 1.0]
yaw_deg = 0.0
[goal]
position = [5.0, 0.5]
tolerance = 0.35
[episode]
max_sim_seconds = 120.0
[[person]]
speed = 0.3
route = [[5.5, 2.6]]
"#;

/// A port nothing listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn connect(port: u16) -> FoxgloveClient {
    let url = format!("ws://127.0.0.1:{port}");
    let mut client = None;
    wait_until(
        Duration::from_secs(60),
        "floe view to accept a client",
        || {
            client = FoxgloveClient::connect(&url, Duration::from_secs(5)).ok();
            client.is_some()
        },
    );
    client.unwrap()
}

/// The stack on `scenario` (DWA, holding at its goal) in a namespace of its own.
fn stack(tag: &str, scenario: &Path) -> Processes {
    let s = scenario.to_str().unwrap();
    let mut p = Processes::new(tag);
    p.spawn("floe-drive", &["--scenario", s]);
    p.spawn("floe-slam", &["--scenario", s]);
    p.spawn(
        "floe-policy",
        &["--scenario", s, "--policy", "dwa", "--hold-at-goal"],
    );
    p.spawn("floe-sim", &["--scenario", s]);
    p
}

/// The next message on subscription `sub` within `timeout`, as JSON.
fn next_message(c: &mut FoxgloveClient, sub: u32, timeout: Duration) -> Value {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Some(Event::Message {
            subscription,
            payload,
            ..
        }) = c.next_event(Duration::from_millis(200)).unwrap()
            && subscription == sub
        {
            return serde_json::from_slice(&payload).unwrap();
        }
    }
    panic!("no message on subscription {sub} in {timeout:?}");
}

#[test]
fn the_view_serves_every_topic_and_its_scene() {
    let dir = floe_tests::temp_dir("view");
    let scenario = dir.path().join("room.toml");
    std::fs::write(&scenario, ROOM).unwrap();
    let mut p = stack("view", &scenario);
    let port = free_port();
    let bind = format!("127.0.0.1:{port}");
    p.spawn("floe-view", &["--bind", &bind, "--grid-hz", "5"]);
    let mut c = connect(port);
    assert_eq!(c.server_info["op"], "serverInfo");
    let caps = c.server_info["capabilities"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert!(
        !caps.iter().any(|v| v == "clientPublish"),
        "no client publishing without --allow-publish: {caps:?}"
    );
    // every floe topic, with its schema, and the derived channels
    c.wait_for_channel("/scene", Duration::from_secs(10))
        .unwrap();
    for t in Topic::all() {
        let ch = c
            .channel(&format!("/{t}"))
            .unwrap_or_else(|| panic!("no channel for {t}"));
        assert_eq!(ch.encoding, "json");
        let expected = floe_bag::channel_spec(*t, &Namespace::new("x").unwrap()).schema_name;
        assert_eq!(ch.schema_name, expected, "{t}");
        let schema: Value = serde_json::from_str(&ch.schema).unwrap();
        assert!(schema["properties"].is_object(), "{t}: a JSON Schema");
    }
    assert_eq!(
        c.channel("/tf").unwrap().schema_name,
        "foxglove.FrameTransform"
    );
    assert_eq!(
        c.channel("/scene").unwrap().schema_name,
        "foxglove.SceneUpdate"
    );

    let id = |c: &FoxgloveClient, t: &str| c.channel(t).unwrap().id;
    let subs = [
        (1, id(&c, "/scan")),
        (2, id(&c, "/grid")),
        (3, id(&c, "/scene")),
    ];
    c.subscribe(&subs).unwrap();
    let scan = next_message(&mut c, 1, Duration::from_secs(20));
    assert_eq!(scan["ranges"].as_array().unwrap().len(), 360);
    assert_eq!(scan["frame_id"], "laser");
    let stamp = scan["floe_header"]["stamp_ns"].as_u64().unwrap();
    let wall = scan["timestamp"]["sec"].as_u64().unwrap();
    let unix_now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs();
    assert!(
        wall.abs_diff(unix_now) < 60 && wall > stamp / 1_000_000_000,
        "wall-clock time {wall}, not the monotonic stamp"
    );
    let grid = next_message(&mut c, 2, Duration::from_secs(20));
    assert_eq!(grid["column_count"], 256);
    assert_eq!(grid["height"], 256);
    let data = grid["data"].as_str().unwrap();
    assert_eq!(
        data.len(),
        65536_usize.div_ceil(3) * 4,
        "256 x 256 cells, base64"
    );
    let mut person = None;
    let scene = loop {
        let s = next_message(&mut c, 3, Duration::from_secs(20));
        let entities = s["entities"].as_array().unwrap();
        if let Some(p) = entities.iter().find(|e| e["id"] == "people") {
            person = Some(p["cylinders"][0]["pose"]["position"].clone());
        }
        if entities.len() >= 2 && person.is_some() {
            break s;
        }
    };
    // the simulator's ground truth: the person where the scenario stands them
    let at = person.unwrap();
    assert!((at["x"].as_f64().unwrap() - 5.5).abs() < 1e-3, "{at}");
    assert!((at["y"].as_f64().unwrap() - 2.6).abs() < 1e-3, "{at}");
    let trajectories = scene["entities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == "trajectories")
        .expect("the candidate trajectories");
    assert_eq!(trajectories["lines"].as_array().unwrap().len(), 5);
    assert_eq!(trajectories["frame_id"], "base_link");

    // publishing is refused without --allow-publish
    c.advertise(7, "/goal", "json", "").unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut refused = false;
    while Instant::now() < deadline && !refused {
        if let Some(Event::Text(v)) = c.next_event(Duration::from_millis(200)).unwrap() {
            refused = v["op"] == "status"
                && v["message"]
                    .as_str()
                    .is_some_and(|m| m.contains("clientPublish"));
        }
    }
    assert!(refused, "the server says it takes no client messages");
    c.close();
    let stopped = p.stop_all(Duration::from_secs(10));
    let view = stopped.iter().find(|(name, _)| name == "floe-view");
    assert_eq!(
        view.and_then(|v| v.1),
        Some(0),
        "floe view exits cleanly on SIGINT"
    );
}

#[test]
fn goals_from_foxglove_reach_the_stack_and_bad_ones_are_refused() {
    let dir = floe_tests::temp_dir("view-goal");
    let scenario = dir.path().join("room.toml");
    std::fs::write(&scenario, ROOM).unwrap();
    // the emulated robot (real drivers on emulated devices), standing still without a goal
    let mut p = Processes::new("view-goal");
    let launch = Path::new(env!("CARGO_MANIFEST_DIR")).join("../launch/robot-emulated.toml");
    let devices = dir.path().join("dev");
    let trajectory = dir.path().join("trajectory.csv");
    let set = |k: &str, v: &Path| format!("{k}={}", v.display());
    let sets = [
        format!("ns={}", p.ns),
        set("scenario", &scenario),
        set("devices", &devices),
        set("trajectory", &trajectory),
        "goal_flag=--no-goal".to_owned(),
    ];
    let mut args = vec![launch.to_str().unwrap(), "--no-color"];
    for s in &sets {
        args.extend(["--set", s.as_str()]);
    }
    p.spawn_merged("floe-launch", &args);
    let ns = Namespace::new(&p.ns).unwrap();
    let port = free_port();
    let bind = format!("127.0.0.1:{port}");
    let view = p.spawn("floe-view", &["--bind", &bind, "--allow-publish"]);
    let node = FloeNode::builder("test-view-goal")
        .namespace(ns)
        .create()
        .unwrap();
    let goals = node.subscriber_on::<Goal>(Topic::Goal).unwrap();
    let truth = node.subscriber_on::<Pose2D>(Topic::GroundTruth).unwrap();
    let mut pace = Pace::new(&node, &p.ns);

    let mut c = connect(port);
    let caps = c.server_info["capabilities"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert!(caps.iter().any(|v| v == "clientPublish"), "{caps:?}");
    // the grid (the map's bounds) must have reached the view before a goal can be checked
    c.wait_for_channel("/grid", Duration::from_secs(10))
        .unwrap();
    c.advertise(
        1,
        "/move_base_simple/goal",
        "json",
        "geometry_msgs/PoseStamped",
    )
    .unwrap();

    // refused: NaN, outside the map, not a goal topic; the stack runs on
    c.publish(
        1,
        br#"{"pose": {"position": {"x": NaN, "y": 1.0, "z": 0}}}"#,
    )
    .unwrap();
    c.publish(
        1,
        br#"{"pose": {"position": {"x": 500.0, "y": 500.0, "z": 0}}}"#,
    )
    .unwrap();
    c.advertise(2, "/cmd_vel", "json", "").unwrap();
    c.publish(2, br#"{"x": 1.0, "y": 1.0}"#).unwrap();

    // the robot stands still with no goal; then a goal up and to the left
    let start = {
        let mut last = None;
        wait_until(Duration::from_secs(30), "ground truth", || {
            while let Some(s) = truth.receive().unwrap() {
                last = Some(*s);
            }
            last.is_some()
        });
        last.unwrap()
    };
    let (gx, gy) = (3.5, 2.2);
    // the map's bounds arrive with the first grid: retry until the goal is taken
    let mut got: Option<Goal> = None;
    let mut refused_arrived = false;
    wait_until(
        Duration::from_secs(30),
        "the goal on the goal topic",
        || {
            c.publish(
            1,
            format!(r#"{{"header": {{"frame_id": "map"}}, "pose": {{"position": {{"x": {gx}, "y": {gy}, "z": 0}}, "orientation": {{"x": 0, "y": 0, "z": 0, "w": 1}}}}}}"#)
                .as_bytes(),
        )
        .unwrap();
            std::thread::sleep(Duration::from_millis(600));
            while let Some(g) = goals.receive().unwrap() {
                refused_arrived |= !g.x.is_finite() || g.x > 100.0;
                if g.is_target() && (g.x, g.y) == (gx, gy) {
                    got = Some(*g);
                }
            }
            got.is_some()
        },
    );
    assert!(
        got.is_some() && !refused_arrived,
        "only the good goal reached the stack"
    );
    // the robot turns towards it and gets closer
    let bearing = (gy - start.y).atan2(gx - start.x);
    let mut turned = false;
    let mut closer = false;
    wait_until(
        Duration::from_secs(60),
        "the robot to head for the goal",
        || {
            while let Some(s) = truth.receive().unwrap() {
                let err = (s.theta - bearing + std::f64::consts::PI)
                    .rem_euclid(2.0 * std::f64::consts::PI)
                    - std::f64::consts::PI;
                turned |= s.theta > 0.15 && err.abs() < 0.5;
                let d0 = (gx - start.x).hypot(gy - start.y);
                closer |= (gx - s.x).hypot(gy - s.y) < d0 - 0.5;
            }
            turned && closer
        },
    );

    // killing the client and then the view never disturbs the stack: no gap in its actions
    pace.restart();
    drop(c); // the client vanishes without a close frame
    pace.watch(Duration::from_secs(2));
    signal(view, "KILL");
    pace.watch(Duration::from_secs(2));
    pace.assert_undisturbed("the client and the view went away");
    // a new view on the same port serves again (and sweeps the killed one's node)
    p.spawn("floe-view", &["--bind", &bind]);
    let c = connect(port);
    c.close();
    drop((goals, truth, pace, node));
    p.stop_all(Duration::from_secs(10));
}

#[test]
fn floe_up_view_serves_the_stack_it_starts() {
    let mut p = Processes::new("up-view");
    let port = free_port();
    let bind = format!("127.0.0.1:{port}");
    let ns = p.ns.clone();
    p.spawn_plain(
        "floe",
        &[
            "up",
            "--headless",
            "--json",
            "--ns",
            &ns,
            "--view",
            &bind,
            "--speed",
            "4",
        ],
    );
    let mut c = connect(port);
    c.wait_for_channel("/scan", Duration::from_secs(10))
        .unwrap();
    let scan = c.channel("/scan").unwrap().id;
    c.subscribe(&[(1, scan)]).unwrap();
    let msg = next_message(&mut c, 1, Duration::from_secs(20));
    assert_eq!(msg["ranges"].as_array().unwrap().len(), 360);
    c.close();
    // the view never holds the stack back: the episode ends at the goal, and the view with it
    let (code, out) = p.wait_output("floe", Duration::from_secs(120));
    assert_eq!(code, Some(0), "{out}");
    let v: Value = serde_json::from_str(out.trim()).expect("one JSON summary");
    assert_eq!(v["outcome"], "goal", "{v}");
}

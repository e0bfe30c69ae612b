//! The paper's robot, emulated: `floe launch launch/robot-emulated.toml` runs floe-lidar,
//! floe-slam (asynchronous sensors), floe-policy (holding at the goal) and floe-drive
//! (`--motors serial:...`) against the RPLIDAR and the motor controller that floe-sim
//! emulates on pseudo-terminals, in real time. Each test runs in its own namespace and
//! device directory, and watches the robot's true motion on `ground_truth`.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use floe_sim::EpisodeSummary;
use floe_tests::{Background, Processes};
use shared_types::{FloeNode, Namespace, Pose2D, Topic};
use sim::episode::Outcome;

/// A 6 m x 3 m room, no obstacles, the goal 3 m ahead: about 20 s of driving at 0.15 m/s.
const ROOM: &str = r#"
name = "robot-room"
description = "a 6 m x 3 m room, the goal 3 m ahead"
[world]
size = [6.0, 3.0]
[start]
position = [1.0, 1.5]
yaw_deg = 0.0
[goal]
position = [4.0, 1.5]
tolerance = 0.35
[episode]
max_sim_seconds = 75.0
"#;

fn launch_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../launch/robot-emulated.toml")
}

/// One ground-truth sample: seconds since the first, x, y, forward speed.
#[derive(Debug, Clone, Copy)]
struct Truth {
    t: f64,
    x: f64,
    y: f64,
    v: f64,
}

/// Records `ground_truth` of `ns` on a thread of its own.
fn record_truth(ns: &str) -> (Background, Arc<Mutex<Vec<Truth>>>) {
    let samples = Arc::new(Mutex::new(Vec::new()));
    let out = samples.clone();
    let ns = Namespace::new(ns).unwrap();
    let worker = Background::spawn(1 << 20, move |stop| {
        let node = FloeNode::builder("test-truth")
            .namespace(ns)
            .create()
            .unwrap();
        let sub = node.subscriber_on::<Pose2D>(Topic::GroundTruth).unwrap();
        let mut first = None;
        while !stop() {
            while let Some(p) = sub.receive().unwrap() {
                let t0 = *first.get_or_insert(p.header.stamp_ns);
                let t = p.header.stamp_ns.saturating_sub(t0) as f64 * 1e-9;
                out.lock().unwrap().push(Truth {
                    t,
                    x: p.x,
                    y: p.y,
                    v: p.v,
                });
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    });
    (worker, samples)
}

/// The JSON line a process of the stack printed (floe launch prefixes `name | `).
fn report(out: &str, process: &str) -> serde_json::Value {
    let prefix = format!("{process} | {{");
    let line = out
        .lines()
        .map(str::trim_start)
        .find(|l| l.starts_with(&prefix))
        .unwrap_or_else(|| panic!("no report of {process} in:\n{out}"));
    serde_json::from_str(&line[process.len() + 3..]).unwrap()
}

/// Starts the emulated robot in a namespace of its own; `extra` are `--set k=v` pairs.
fn start(procs: &mut Processes, dir: &Path, extra: &[(&str, &str)]) {
    let scenario = dir.join("room.toml");
    std::fs::write(&scenario, ROOM).unwrap();
    let mut args = vec![launch_file().display().to_string(), "--no-color".into()];
    let mut set = |k: &str, v: String| {
        args.push("--set".into());
        args.push(format!("{k}={v}"));
    };
    set("ns", procs.ns.clone());
    set("scenario", scenario.display().to_string());
    set("devices", dir.join("dev").display().to_string());
    set(
        "trajectory",
        dir.join("trajectory.csv").display().to_string(),
    );
    for (k, v) in extra {
        set(k, v.to_string());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    procs.spawn_merged("floe-launch", &args);
}

/// Samples within [from, to) seconds.
fn window(samples: &[Truth], from: f64, to: f64) -> Vec<Truth> {
    samples
        .iter()
        .copied()
        .filter(|s| s.t >= from && s.t < to)
        .collect()
}

#[test]
fn the_emulated_robot_reaches_the_goal_through_the_real_drivers() {
    let dir = floe_tests::temp_dir("robot-goal");
    let mut procs = Processes::new("robot-goal");
    let (recorder, truth) = record_truth(&procs.ns);
    start(&mut procs, dir.path(), &[]);
    let (code, out) = procs.wait_output("floe-launch", Duration::from_secs(120));
    drop(recorder);
    assert_eq!(code, Some(0), "{out}");
    let summary_line = out
        .lines()
        .map(str::trim_start)
        .find_map(|l| l.strip_prefix("robot | ").filter(|j| j.starts_with('{')))
        .unwrap_or_else(|| panic!("no summary in:\n{out}"));
    let summary = EpisodeSummary::from_json_line(summary_line).unwrap();
    assert_eq!(summary.outcome, Outcome::Goal, "{out}");
    // The path depends on the phase between revolutions, encoder readings and ticks, which
    // differs every run: 1.08 to 1.30 measured on 2 cores under the parallel suite. The bound
    // catches a robot that circles or backs off, not a timing-dependent detour.
    let ratio = summary.path_length_m / 3.0;
    assert!(ratio < 1.6, "path ratio {ratio:.3}: {out}");
    // every revolution filled all 360 beams, the policy's 24 among them
    let lidar = report(&out, "lidar");
    let revolutions = lidar["fill"]["revolutions"].as_u64().unwrap();
    assert!(revolutions > 50, "{lidar}");
    assert_eq!(
        lidar["fill"]["all_policy_beams"].as_u64(),
        Some(revolutions),
        "{lidar}"
    );
    assert_eq!(lidar["fill"]["min_covered"].as_u64(), Some(360), "{lidar}");
    assert_eq!(lidar["bad_nodes"].as_u64(), Some(0), "{lidar}");
    // the drive commanded at the PID rate, read the encoders at the launch file's 100 Hz,
    // and lost the link at most once, getting it back
    let drive = report(&out, "drive");
    let seconds = summary.sim_time_s;
    let rate = |what: &str| drive["link"][what].as_f64().unwrap() / seconds;
    assert!(
        (rate("frames") - 30.0).abs() < 3.0,
        "{drive} in {seconds} s"
    );
    assert!(
        (rate("encoder_reads") - 100.0).abs() < 10.0,
        "{drive} in {seconds} s"
    );
    // A reply timeout drops the link and the drive reconnects (after a 250 ms back-off).
    // Under the parallel suite on 2 cores one scheduling stall held a reply past the 50 ms
    // timeout once (1 in about 3,300 exchanges); a second timed-out exchange, or a link that
    // did not come back, is a fault.
    let timeouts = drive["link"]["timeouts"].as_u64().unwrap();
    assert!(timeouts <= 1, "{drive}");
    assert_eq!(
        drive["link"]["connects"].as_u64(),
        Some(1 + timeouts),
        "{drive}"
    );
    assert_eq!(drive["link"]["garbled"].as_u64(), Some(0), "{drive}");
    assert!(drive["scan_to_motor_command_us"]["p50"].as_f64().unwrap() > 0.0);
    let truth = truth.lock().unwrap();
    let last = truth.last().expect("ground truth was published");
    assert!((last.x - 4.0).hypot(last.y - 1.5) < 0.4, "{last:?}");
    // nothing left behind: the device links are gone with the emulator (a link whose pty
    // is gone would not `exists()`: ask for the link itself)
    assert!(std::fs::symlink_metadata(dir.path().join("dev/rplidar")).is_err());
    assert!(std::fs::symlink_metadata(dir.path().join("dev/motors")).is_err());
}

#[test]
fn device_faults_stop_the_wheels_and_the_drivers_recover() {
    let dir = floe_tests::temp_dir("robot-faults");
    let mut procs = Processes::new("robot-faults");
    let (recorder, truth) = record_truth(&procs.ns);
    // express mode; the LIDAR's pty closed for 2 s, garbage for 1.5 s, a health error; the
    // motor controller silent for 2.5 s
    let faults = "--fault=lidar-close@4+2,lidar-garbage@9+1.5,lidar-health@13,motor-silent@17+2.5";
    start(
        &mut procs,
        dir.path(),
        &[("lidar_mode", "express"), ("faults", faults)],
    );
    let (code, out) = procs.wait_output("floe-launch", Duration::from_secs(150));
    drop(recorder);
    assert_eq!(code, Some(0), "{out}");
    let lidar = report(&out, "lidar");
    assert!(
        lidar["failures"].as_u64().unwrap() >= 3,
        "close, garbage or silence, health: {lidar}"
    );
    assert!(
        lidar["bad_nodes"].as_u64().unwrap() + lidar["sync_failures"].as_u64().unwrap() > 0,
        "{lidar}"
    );
    let drive = report(&out, "drive");
    assert!(drive["link"]["timeouts"].as_u64().unwrap() >= 1, "{drive}");
    assert!(drive["link"]["connects"].as_u64().unwrap() >= 2, "{drive}");
    let truth = truth.lock().unwrap();
    // the wheels stand still while a device is away (watchdog 0.5 s and the ramp down),
    // and move again after
    for (what, from, to) in [
        ("LIDAR closed", 4.0, 6.0),
        ("controller silent", 17.0, 19.5),
    ] {
        // moving when the fault came, so that standing still says something
        let before = window(&truth, from - 1.0, from);
        assert!(
            before.iter().any(|s| s.v > 0.05),
            "{what}: not moving before the fault"
        );
        let still = window(&truth, from + 1.5, to);
        assert!(!still.is_empty(), "no ground truth in {from}..{to} s");
        let fastest = still.iter().map(|s| s.v.abs()).fold(0.0, f64::max);
        assert!(
            fastest < 0.01,
            "{what}: the robot moved at {fastest} m/s in {from}+1.5..{to} s"
        );
        let moving = window(&truth, to + 0.5, to + 5.0);
        assert!(
            moving.iter().any(|s| s.v > 0.05),
            "{what}: the robot did not move again"
        );
    }
    let last = truth.last().unwrap();
    assert!(
        (last.x - 4.0).hypot(last.y - 1.5) < 0.4,
        "goal not reached: {last:?}\n{out}"
    );
}

#[test]
fn floe_goal_redirects_the_robot_and_refuses_a_nan_goal() {
    let dir = floe_tests::temp_dir("robot-goal-cli");
    let mut procs = Processes::new("robot-goal-cli");
    let (recorder, truth) = record_truth(&procs.ns);
    start(&mut procs, dir.path(), &[("goal_flag", "--no-goal")]);
    let ns = procs.ns.clone();
    let goal = |x: &str, y: &str| {
        Processes::run_to_end("floe-goal", &[x, y, "--ns", &ns, "--hold", "0.5"], &[])
    };
    // a NaN goal is refused with a clear line, before anything is sent
    let (code, _, err) = goal("nan", "1.0");
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("is not finite"), "{err}");
    // no goal yet: the robot stands
    floe_tests::wait_until(Duration::from_secs(30), "the stack to run", || {
        truth.lock().unwrap().len() > 60
    });
    let sent = goal("4.5", "1.5");
    assert_eq!(sent.0, Some(0), "{sent:?}");
    let start_x = truth.lock().unwrap().first().unwrap().x;
    floe_tests::wait_until(
        Duration::from_secs(40),
        "the robot to head for (4.5, 1.5)",
        || {
            truth
                .lock()
                .unwrap()
                .last()
                .is_some_and(|s| s.x > start_x + 0.6)
        },
    );
    // redirected behind it: it turns round, drives there and holds
    let sent = goal("1.2", "2.2");
    assert_eq!(sent.0, Some(0), "{sent:?}");
    floe_tests::wait_until(
        Duration::from_secs(60),
        "the robot to reach (1.2, 2.2)",
        || {
            truth
                .lock()
                .unwrap()
                .last()
                .is_some_and(|s| (s.x - 1.2).hypot(s.y - 2.2) < 0.4)
        },
    );
    // held there: standing still 2 s later
    let reached = truth.lock().unwrap().last().unwrap().t;
    floe_tests::wait_until(Duration::from_secs(10), "2 s at the goal", || {
        truth
            .lock()
            .unwrap()
            .last()
            .is_some_and(|s| s.t > reached + 2.0)
    });
    let held = window(&truth.lock().unwrap(), reached + 1.5, f64::INFINITY);
    assert!(
        held.iter().all(|s| s.v.abs() < 0.01),
        "not holding: {:?}",
        held.last()
    );
    let furthest = truth
        .lock()
        .unwrap()
        .iter()
        .map(|s| s.x)
        .fold(0.0, f64::max);
    assert!(furthest < 3.6, "went on to the first goal: x = {furthest}");
    drop(recorder);
    let stopped = procs.stop_all(Duration::from_secs(5));
    assert!(
        stopped
            .iter()
            .all(|(_, c)| *c == Some(0) || *c == Some(130)),
        "{stopped:?}"
    );
    assert!(std::fs::symlink_metadata(dir.path().join("dev/rplidar")).is_err());
}

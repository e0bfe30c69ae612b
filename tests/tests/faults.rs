//! Faults, checked from outside through the topics, with the stack under the supervisor
//! (`floe up`) in realtime.

use std::time::Duration;

use floe_tests::{Processes, find_pid, signal, wait_until};
use shared_types::{FloeNode, Namespace, Subscriber, WheelCommand, WheelTicks};

struct Tap {
    _node: FloeNode,
    cmds: Subscriber<WheelCommand>,
    ticks: Subscriber<WheelTicks>,
    tick: u64,
    dt: f64,
    last: Option<(u64, WheelCommand)>,
    /// (tick, publication stamp) of every wheel_ticks sample seen.
    stamps: Vec<(u64, u64)>,
}

impl Tap {
    fn new(ns: &str) -> Self {
        let node = FloeNode::builder("test-tap")
            .namespace(Namespace::new(ns).unwrap())
            .create()
            .unwrap();
        Self {
            cmds: node.subscriber().unwrap(),
            ticks: node.subscriber().unwrap(),
            _node: node,
            tick: 0,
            dt: 0.1,
            last: None,
            stamps: Vec::new(),
        }
    }

    /// Folds in what arrived; returns the commands seen, each with the sim tick current then.
    fn poll(&mut self) -> Vec<(u64, WheelCommand)> {
        while let Some(t) = self.ticks.receive().unwrap() {
            self.tick = t.tick;
            self.dt = t.dt_s as f64;
            self.stamps.push((t.tick, t.header.stamp_ns));
        }
        let mut out = Vec::new();
        while let Some(c) = self.cmds.receive().unwrap() {
            out.push((self.tick, *c));
            self.last = Some((self.tick, *c));
        }
        out
    }

    /// Simulator ticks published in the wall-clock interval (from_ns, to_ns].
    fn ticks_between(&self, from_ns: u64, to_ns: u64) -> u64 {
        self.stamps
            .iter()
            .filter(|(_, s)| *s > from_ns && *s <= to_ns)
            .count() as u64
    }

    fn wait_cmd(
        &mut self,
        timeout: Duration,
        what: &str,
        pred: impl Fn(&WheelCommand) -> bool,
    ) -> u64 {
        let mut hit = None;
        wait_until(timeout, what, || {
            hit = self
                .poll()
                .into_iter()
                .find(|(_, c)| pred(c))
                .map(|(t, _)| t);
            hit.is_some()
        });
        hit.unwrap()
    }
}

fn moving(c: &WheelCommand) -> bool {
    !c.watchdog_stop() && c.left_rad_s.abs() + c.right_rad_s.abs() > 1.0
}

fn up(stack: &mut Processes, scenario: &str) {
    let ns = stack.ns.clone();
    stack.spawn_plain(
        "floe",
        &[
            "up",
            "--headless",
            "--json",
            "--speed",
            "4",
            "--scenario",
            scenario,
            "--ns",
            &ns,
            "-o",
            "/dev/null",
        ],
    );
}

#[test]
fn sigkill_of_the_policy_stops_the_wheels_in_time_and_the_restart_recovers() {
    let mut stack = Processes::new("kill-policy");
    up(&mut stack, "club-room");
    let mut tap = Tap::new(&stack.ns);
    tap.wait_cmd(Duration::from_secs(30), "the robot moving", moving);
    // Let it drive a little, then kill the policy.
    let start = tap.tick;
    wait_until(Duration::from_secs(10), "5 more ticks", || {
        tap.poll();
        tap.tick >= start + 5
    });
    let pid = find_pid("floe-policy", &stack.ns).expect("floe-policy runs");
    let killed_ns = shared_types::monotonic_ns();
    signal(pid, "KILL");
    let killed_at = tap.tick;
    // The stop time counts simulator ticks from the kill to the drive's zero command,
    // both by their CLOCK_MONOTONIC stamps (immune to when this tap polls).
    let mut zero_ns = None;
    wait_until(
        Duration::from_secs(10),
        "the watchdog's zero command",
        || {
            zero_ns = tap
                .poll()
                .into_iter()
                .find(|(_, c)| c.watchdog_stop() && c.left_rad_s == 0.0 && c.right_rad_s == 0.0)
                .map(|(_, c)| c.header.stamp_ns);
            zero_ns.is_some()
        },
    );
    let stop_s = tap.ticks_between(killed_ns, zero_ns.unwrap()) as f64 * tap.dt;
    eprintln!("watchdog: wheels at zero {stop_s:.2} s (simulated) after SIGKILL of the policy");
    assert!(
        stop_s <= 0.5 + tap.dt + 1e-6,
        "wheels at zero only {stop_s} s after the kill (timeout 0.5 s + one tick)"
    );
    // The supervisor restarts the policy; the robot moves again.
    let restarted_at = tap.wait_cmd(Duration::from_secs(20), "the robot moving again", moving);
    let new_pid = find_pid("floe-policy", &stack.ns).expect("restarted");
    assert_ne!(new_pid, pid);
    eprintln!(
        "restart: moving again {:.2} s (simulated) after the kill",
        (restarted_at - killed_at) as f64 * tap.dt
    );
    let (code, out) = stack.wait_output("floe", Duration::from_secs(120));
    let v: serde_json::Value =
        serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert_eq!(v["outcome"], "goal", "{out}");
    assert_eq!(code, Some(0));
}

#[test]
fn sigstop_of_the_policy_holds_the_robot_and_it_recovers() {
    let mut stack = Processes::new("stop-policy");
    up(&mut stack, "club-room");
    let mut tap = Tap::new(&stack.ns);
    tap.wait_cmd(Duration::from_secs(30), "the robot moving", moving);
    let pid = find_pid("floe-policy", &stack.ns).expect("floe-policy runs");
    signal(pid, "STOP");
    tap.wait_cmd(
        Duration::from_secs(5),
        "the watchdog holding the robot",
        |c| c.watchdog_stop() && c.left_rad_s == 0.0 && c.right_rad_s == 0.0,
    );
    std::thread::sleep(Duration::from_secs(1));
    // While stopped, nothing but watchdog zeros.
    for (_, c) in tap.poll() {
        assert!(
            c.watchdog_stop() && c.left_rad_s == 0.0 && c.right_rad_s == 0.0,
            "{c:?}"
        );
    }
    signal(pid, "CONT");
    tap.wait_cmd(Duration::from_secs(10), "the robot moving again", moving);
    assert_eq!(
        find_pid("floe-policy", &stack.ns),
        Some(pid),
        "the same process carried on"
    );
    // The stack recovers: the episode runs to its end and floe up reports it. (Whether the
    // robot then reaches the goal depends on where the person walking through the room is
    // when the robot moves again: the freeze shifts the robot's timing against hers, and
    // the DQN is not collision-free in club-room, 99 % over 100 seeds. The SIGKILL test
    // checks the goal.)
    let (code, out) = stack.wait_output("floe", Duration::from_secs(120));
    let v: serde_json::Value =
        serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    let outcome = v["outcome"].as_str().unwrap_or_default();
    assert!(outcome == "goal" || outcome == "collision", "{out}");
    assert_eq!(code, Some(if outcome == "goal" { 0 } else { 3 }), "{out}");
}

#[test]
fn sigkill_of_drive_and_slam_restarts_them_and_of_the_sim_stops_the_stack() {
    let mut stack = Processes::new("kill-each");
    up(&mut stack, "paper-case1");
    let mut tap = Tap::new(&stack.ns);
    tap.wait_cmd(Duration::from_secs(30), "the robot moving", moving);
    for p in ["floe-drive", "floe-slam"] {
        let pid = find_pid(p, &stack.ns).unwrap_or_else(|| panic!("{p} runs"));
        signal(pid, "KILL");
        wait_until(Duration::from_secs(10), &format!("{p} restarted"), || {
            find_pid(p, &stack.ns).is_some_and(|new| new != pid)
        });
        tap.wait_cmd(
            Duration::from_secs(20),
            &format!("the robot moving after {p} restarted"),
            moving,
        );
    }
    let sim = find_pid("floe-sim", &stack.ns).expect("floe-sim runs");
    signal(sim, "KILL");
    let (code, out) = stack.wait_output("floe", Duration::from_secs(20));
    assert_ne!(
        code,
        Some(0),
        "a killed critical process fails the run: {out}"
    );
    for p in ["floe-drive", "floe-slam", "floe-policy", "floe-sim"] {
        assert_eq!(
            find_pid(p, &stack.ns),
            None,
            "{p} still running after the stack stopped"
        );
    }
}

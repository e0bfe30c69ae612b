//! The stack in realtime, checked from outside through its topics.

use std::time::{Duration, Instant};

use floe_launch::stack::{Node, Stack};
use floe_runtime::ClockMode;
use floe_tests::Processes;
use shared_types::{FloeNode, Namespace, WheelCommand};

fn start_realtime(tag: &str) -> Stack {
    let mut stack = floe_tests::stack(tag)
        .policy("dwa")
        .trajectory(false)
        .args(Node::Sim, ["--speed", "4", "--max-sim-seconds", "200"])
        .start()
        .unwrap_or_else(|e| panic!("{e}"));
    stack
        .start_sim(ClockMode::Realtime, 0, 1)
        .unwrap_or_else(|e| panic!("{e}"));
    stack
}

fn tap(ns: &str) -> FloeNode {
    FloeNode::builder("test-tap")
        .namespace(Namespace::new(ns).unwrap())
        .create()
        .unwrap()
}

/// Waits until `pred` holds for a received wheel command, or panics after `timeout`.
fn wait_cmd(
    sub: &shared_types::Subscriber<WheelCommand>,
    timeout: Duration,
    what: &str,
    pred: impl Fn(&WheelCommand) -> bool,
) -> WheelCommand {
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        while let Some(c) = sub.receive().unwrap() {
            if pred(&c) {
                return *c;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("no wheel command {what} within {timeout:?}");
}

#[test]
fn an_estop_holds_the_wheels_at_zero_until_released() {
    let stack = start_realtime("estop");
    let node = tap(stack.namespace());
    let cmds = node.subscriber::<WheelCommand>().unwrap();
    wait_cmd(&cmds, Duration::from_secs(20), "moving", |c| {
        c.left_rad_s.abs() + c.right_rad_s.abs() > 1.0
    });

    let (code, _, err) = Processes::run_to_end(
        "floe-estop",
        &["on", "--ns", stack.namespace(), "--hold", "0.3"],
        &[],
    );
    assert_eq!(code, Some(0), "{err}");
    wait_cmd(
        &cmds,
        Duration::from_secs(2),
        "with the e-stop latched",
        |c| c.estop_latched(),
    );
    // From now on, for a second of wall time (4 s simulated), every command is zero.
    let until = Instant::now() + Duration::from_secs(1);
    let mut seen = 0;
    while Instant::now() < until {
        while let Some(c) = cmds.receive().unwrap() {
            assert_eq!(
                (c.left_rad_s, c.right_rad_s),
                (0.0, 0.0),
                "moving under e-stop: {:?}",
                *c
            );
            assert!(c.estop_latched());
            seen += 1;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        seen > 10,
        "the drive keeps commanding while latched ({seen})"
    );

    let (code, _, err) = Processes::run_to_end(
        "floe-estop",
        &["off", "--ns", stack.namespace(), "--hold", "0.3"],
        &[],
    );
    assert_eq!(code, Some(0), "{err}");
    wait_cmd(
        &cmds,
        Duration::from_secs(3),
        "moving again after release",
        |c| !c.estop_latched() && c.left_rad_s.abs() + c.right_rad_s.abs() > 1.0,
    );
}

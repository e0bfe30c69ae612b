//! Missions: the real four-process stack in lockstep with the shipped DQN reaches the
//! goal without collision, and its exit summary's path length equals the in-process
//! composition's for the same seed. hallway-payload is the hallway with 20 kg aboard: the
//! wheels slip, encoder odometry drifts, and SLAM-lite's scan matching keeps the pose.

use floe_pipeline::{InProcessStack, StackOptions};
use sim::episode::Outcome;
use sim::scenario::Scenario;

fn mission(scenario: &str, seed: u64) {
    let ep = floe_tests::run_lockstep(scenario, seed, "dqn");
    let (summary, traj) = (&ep.summary, &ep.trajectory);
    assert_eq!(
        summary.outcome,
        Outcome::Goal,
        "{scenario} seed {seed}: {summary:?}"
    );
    assert!(summary.min_clearance_m > 0.0);
    let stack = InProcessStack::new(
        Scenario::load(scenario).unwrap(),
        floe_policy::load_policy("dqn").unwrap(),
        StackOptions::default(),
    )
    .unwrap();
    let run = stack.run_episode(seed, 0);
    assert_eq!(
        summary.path_length_m, run.summary.path_length_m,
        "{scenario}"
    );
    assert_eq!(traj.len(), run.trajectory.len(), "{scenario}");
}

#[test]
fn paper_case1() {
    mission("paper-case1", 0);
}

#[test]
fn paper_case2() {
    mission("paper-case2", 0);
}

#[test]
fn club_room() {
    mission("club-room", 0);
}

#[test]
fn hallway() {
    mission("hallway", 0);
}

#[test]
fn hallway_payload() {
    mission("hallway-payload", 0);
}

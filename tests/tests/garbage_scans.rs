//! Scans with NaN, infinite, negative and huge ranges never put a NaN or an out-of-limit
//! value into the wheel commands: as a property of the step functions, and through the
//! real SLAM-lite, policy and drive processes.

use std::time::Duration;

use floe_drive::{Drive, DriveConfig};
use floe_slam::{Slam, SlamConfig};
use floe_tests::wait_until;
use proptest::prelude::*;
use shared_types::{
    EpisodeStatus, FloeNode, Goal, Header, LaserScan, Namespace, Pose2D, Topic, WheelCommand,
    WheelTicks, monotonic_ns,
};
use sim::geometry::{Pose2, Vec2};
use sim::kinematics::EncoderTicks;
use sim::scenario::Scenario;

fn range() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(-0.0f32),
        -1e30f32..0.0,
        0.0f32..0.2,
        0.2f32..12.0,
        12.0f32..1e30,
        any::<f32>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]
    #[test]
    fn any_scan_gives_finite_in_limit_wheels(ranges in proptest::collection::vec(range(), 360), x in -50.0f32..50.0, th in -10.0f32..10.0) {
        let s = Scenario::load("paper-case1").unwrap();
        let mut slam = Slam::new(SlamConfig::default(), s.lidar, s.robot, s.start).unwrap();
        let mut drive = Drive::new(s.robot, DriveConfig::default(), s.start);
        let scan: [f32; 360] = ranges.try_into().unwrap();
        for policy in ["dwa", "dqn", "ql"] {
            let p = floe_policy::load_policy(policy).unwrap();
            let pose = Pose2::new(x, 1.0, th);
            let out = slam.step(&scan, pose);
            let d = floe_policy::decide_from_scan(&p, &scan, out.pose, Vec2::new(11.0, 11.0), &s.lidar, (&out.priority, &out.support), Some(Default::default()));
            prop_assert!(d.v.is_finite() && d.omega.is_finite());
            let cmd = drive.command_for_action(0.0, d.v, d.omega, s.dt);
            for w in [cmd.wheels.left, cmd.wheels.right] {
                prop_assert!(w.is_finite() && w.abs() <= s.robot.max_wheel_speed, "{policy}: {w}");
            }
        }
    }
}

#[test]
fn garbage_scans_into_the_running_processes_never_reach_the_wheels() {
    let stack = floe_tests::stack("garbage")
        .policy("dwa")
        .start()
        .unwrap_or_else(|e| panic!("{e}"));
    let node = FloeNode::builder("test-fake-sim")
        .namespace(Namespace::new(stack.namespace()).unwrap())
        .create()
        .unwrap();
    let cmds = node.subscriber::<WheelCommand>().unwrap();
    let scans = node.publisher::<LaserScan>().unwrap();
    let status = node.publisher::<EpisodeStatus>().unwrap();
    let goals = node.publisher::<Goal>().unwrap();
    let truth = node.publisher_on::<Pose2D>(Topic::GroundTruth).unwrap();
    let ticks = node.publisher::<WheelTicks>().unwrap();
    wait_until(Duration::from_secs(30), "the processes' publishers", || {
        [
            Topic::WheelCommand,
            Topic::TrajectoryOccupancy,
            Topic::Action,
        ]
        .iter()
        .all(|t| node.port_counts(*t).is_some_and(|c| c.publishers > 0))
    });
    let s = Scenario::load("paper-case1").unwrap();
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    let specials = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        -5.0,
        1e30,
        0.0,
        0.01,
        3.0,
    ];
    let mut seen = 0usize;
    let mut actions = 0usize;
    for k in 0..300u64 {
        let stamp = monotonic_ns();
        let scan_h = Header::at(stamp);
        let caused = Header::caused_by(stamp, &scan_h);
        scans
            .publish_with(|sc| {
                sc.header = scan_h;
                sc.range_max = 12.0;
                sc.range_min = 0.15;
                for r in sc.ranges.iter_mut() {
                    let v = next();
                    *r = if v % 3 == 0 {
                        specials[(v >> 8) as usize % specials.len()]
                    } else {
                        f32::from_bits((v >> 16) as u32)
                    };
                }
            })
            .unwrap();
        status.publish_with(|st| st.header = caused).unwrap();
        goals
            .publish_with(|g| {
                g.header = caused;
                g.x = 11.0;
                g.y = 11.0;
            })
            .unwrap();
        truth
            .publish_with(|p| {
                p.header = caused;
                p.x = 1.0;
                p.y = 1.0;
                p.theta = 0.7;
            })
            .unwrap();
        ticks
            .publish_with(|t| {
                t.header = caused;
                let e = EncoderTicks {
                    left: (k * 37) as i64,
                    right: (k * 41) as i64,
                };
                t.left_ticks = e.left;
                t.right_ticks = e.right;
                t.tick = k;
                t.dt_s = s.dt;
            })
            .unwrap();
        // Wait for the wheel command this scan caused (lockstep-style), then check it.
        let mut got = false;
        let _ = wait_until_opt(Duration::from_secs(5), || {
            while let Some(c) = cmds.receive().unwrap() {
                seen += 1;
                for w in [c.left_rad_s, c.right_rad_s] {
                    assert!(
                        w.is_finite() && w.abs() <= s.robot.max_wheel_speed,
                        "tick {k}: wheel command {w}"
                    );
                }
                if c.header.origin_stamp_ns == stamp {
                    got = true;
                    actions += 1;
                }
            }
            got
        });
    }
    assert!(
        actions >= 290,
        "the policy kept deciding on garbage: {actions} of 300 ticks ({seen} commands)"
    );
}

fn wait_until_opt(timeout: Duration, mut pred: impl FnMut() -> bool) -> bool {
    let until = std::time::Instant::now() + timeout;
    while !pred() {
        if std::time::Instant::now() > until {
            return false;
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    true
}

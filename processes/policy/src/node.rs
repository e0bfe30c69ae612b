//! [`PolicyNode`]: the `floe-policy` process's logic, one input sample at a time.
//!
//! `scan`, `pose_estimate` and `goal` are kept (the last few scans and poses, by origin
//! stamp; the newest finite goal). A `trajectory_occupancy` sample makes one decision: with
//! the scan and pose estimate of the same origin stamp (lockstep: the same tick), or, when
//! the inputs run on clocks of their own, the newest of each at or before the occupancy's
//! origin. Until a goal, a scan and a pose estimate are there it decides nothing.
//!
//! On a robot ([`PolicyNode::hold_at_goal`]) the node also stops on arrival: once the pose
//! estimate is within the tolerance of the goal it answers [`Action::hold`] (stand still)
//! until the next goal comes, and a cleared goal ([`Goal::cleared`], `floe goal --clear`)
//! holds the robot too. In the simulator the episode ends at the goal instead, so this is
//! off there and the lockstep decisions stay what they were.
//!
//! Nothing allocates per call.
//!
//! ```
//! use floe_policy::{PolicyNode, load_policy};
//! use shared_types::{Goal, Header, LaserScan, Pose2D, TrajectoryOccupancy};
//! use sim::lidar::LidarParams;
//!
//! let mut node = PolicyNode::new(load_policy("dwa").unwrap(), LidarParams::default(), None);
//! let scan = LaserScan { header: Header::at(100), ..LaserScan::default() };
//! let tick = |stamp| Header::caused_by(stamp, &scan.header);
//! node.on_scan(&scan);
//! node.on_goal(&Goal { header: tick(101), x: 5.0, y: 1.0 });
//! let occupancy = TrajectoryOccupancy { header: tick(103), ..TrajectoryOccupancy::default() };
//! assert!(node.on_trajectory_occupancy(&occupancy).is_none()); // no pose estimate yet
//! node.on_pose_estimate(&Pose2D { header: tick(102), x: 1.0, y: 1.0, ..Pose2D::default() });
//! let action = node.on_trajectory_occupancy(&occupancy).unwrap();
//! assert_eq!(action.header.origin_stamp_ns, 100);
//! assert!(action.index < 5);
//! ```

use shared_types::pairing::OriginRing;
use shared_types::{Action, Goal, Header, LaserScan, Pose2D, TrajectoryOccupancy, monotonic_ns};
use sim::geometry::{Pose2, Vec2};
use sim::lidar::{LidarParams, SCAN_BEAMS};

use crate::Policy;
use crate::shield::ShieldParams;

/// Scans and pose estimates kept for pairing.
pub const INPUTS_KEPT: usize = 4;

/// The policy process's state between samples.
#[derive(Debug, Clone)]
pub struct PolicyNode {
    policy: Policy,
    lidar: LidarParams,
    shield: Option<ShieldParams>,
    goal: Option<Vec2>,
    /// The goal tolerance, metres, when the node stops on arrival.
    hold_tolerance: Option<f32>,
    /// Whether the robot reached the current goal (or it was cleared): hold until the next.
    holding: bool,
    scans: Box<OriginRing<[f32; SCAN_BEAMS], INPUTS_KEPT>>,
    poses: OriginRing<Pose2, INPUTS_KEPT>,
}

impl PolicyNode {
    /// `policy` deciding on observations of this LIDAR; `shield: None` is `--no-shield`.
    pub fn new(policy: Policy, lidar: LidarParams, shield: Option<ShieldParams>) -> Self {
        Self {
            policy,
            lidar,
            shield,
            goal: None,
            hold_tolerance: None,
            holding: false,
            scans: Box::new(OriginRing::new([f32::INFINITY; SCAN_BEAMS])),
            poses: OriginRing::new(Pose2::default()),
        }
    }

    /// Stops on arrival (within `tolerance` metres of the goal) and on a cleared goal, and
    /// holds until the next goal: the robot's behaviour, where no episode ends at the goal.
    pub fn hold_at_goal(mut self, tolerance: f32) -> Self {
        self.hold_tolerance = Some(tolerance);
        self
    }

    /// A `scan` sample.
    pub fn on_scan(&mut self, scan: &LaserScan) {
        self.scans.push_with(scan.header.origin_stamp_ns, |r| {
            r.copy_from_slice(&scan.ranges)
        });
    }

    /// A `pose_estimate` sample.
    pub fn on_pose_estimate(&mut self, pose: &Pose2D) {
        let p = Pose2::new(pose.x as f32, pose.y as f32, pose.theta as f32);
        self.poses.push(pose.header.origin_stamp_ns, p);
    }

    /// A `goal` sample: a target replaces the goal (and ends a hold); a cleared goal removes
    /// it; a malformed one (a single NaN or an infinity) is ignored, the previous one stays.
    pub fn on_goal(&mut self, goal: &Goal) {
        if goal.is_target() {
            self.goal = Some(Vec2::new(goal.x as f32, goal.y as f32));
            self.holding = false;
        } else if goal.is_clear() {
            self.goal = None;
            self.holding = true;
        }
    }

    /// A `trajectory_occupancy` sample: the `action` it causes, or `None` while the goal,
    /// or a scan or pose estimate at or before its origin, is missing.
    pub fn on_trajectory_occupancy(&mut self, occupancy: &TrajectoryOccupancy) -> Option<Action> {
        let origin = occupancy.header.origin_stamp_ns;
        let header = Header::caused_by(monotonic_ns(), &occupancy.header);
        if self.holding && self.hold_tolerance.is_some() {
            return Some(Action::hold(header));
        }
        let goal = self.goal?;
        let pose = *self.poses.at_or_before(origin)?;
        if let Some(tolerance) = self.hold_tolerance
            && pose.distance_to(goal) <= tolerance
        {
            self.holding = true;
            return Some(Action::hold(header));
        }
        let scan = self.scans.at_or_before(origin)?;
        let d = crate::decide_from_scan(
            &self.policy,
            scan,
            pose,
            goal,
            &self.lidar,
            (&occupancy.priority, &occupancy.support),
            self.shield,
        );
        Some(d.to_action(header))
    }

    pub fn policy(&self) -> &Policy {
        &self.policy
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dwa::DwaParams;

    fn node() -> PolicyNode {
        PolicyNode::new(
            Policy::Dwa(DwaParams::default()),
            LidarParams::default(),
            Some(ShieldParams::default()),
        )
    }

    fn scan(origin: u64, range: f32) -> LaserScan {
        let mut s = LaserScan {
            header: Header::at(origin),
            ..LaserScan::default()
        };
        s.ranges = [range; SCAN_BEAMS];
        s
    }

    fn pose(origin: u64, x: f64) -> Pose2D {
        Pose2D {
            header: Header::at(origin),
            x,
            y: 1.0,
            ..Pose2D::default()
        }
    }

    fn occupancy(origin: u64, priority: [f32; 5]) -> TrajectoryOccupancy {
        TrajectoryOccupancy {
            header: Header::at(origin),
            priority,
            ..TrajectoryOccupancy::default()
        }
    }

    fn goal() -> Goal {
        Goal {
            x: 6.0,
            y: 1.0,
            ..Goal::default()
        }
    }

    #[test]
    fn waits_for_goal_scan_and_pose() {
        let mut n = node();
        let occ = occupancy(100, [0.0; 5]);
        assert!(n.on_trajectory_occupancy(&occ).is_none());
        n.on_scan(&scan(100, 5.0));
        assert!(n.on_trajectory_occupancy(&occ).is_none());
        n.on_pose_estimate(&pose(100, 1.0));
        assert!(n.on_trajectory_occupancy(&occ).is_none(), "no goal yet");
        n.on_goal(&Goal {
            x: f64::NAN,
            ..goal()
        });
        assert!(
            n.on_trajectory_occupancy(&occ).is_none(),
            "a NaN goal is no goal"
        );
        n.on_goal(&goal());
        let a = n.on_trajectory_occupancy(&occ).unwrap();
        assert_eq!(a.header.origin_stamp_ns, 100);
        // inputs all newer than the occupancy: nothing to decide with
        assert!(
            n.on_trajectory_occupancy(&occupancy(99, [0.0; 5]))
                .is_none()
        );
    }

    #[test]
    fn holds_at_the_goal_until_the_next_one() {
        let mut n = node().hold_at_goal(0.3);
        n.on_goal(&goal()); // (6, 1)
        n.on_scan(&scan(100, 5.0));
        n.on_pose_estimate(&pose(100, 1.0));
        let far = n
            .on_trajectory_occupancy(&occupancy(100, [0.0; 5]))
            .unwrap();
        assert!(far.index < Action::HOLD && far.v > 0.0);
        // within the tolerance: stand still, and keep standing even if the pose drifts out
        n.on_scan(&scan(200, 5.0));
        n.on_pose_estimate(&pose(200, 5.8));
        let at = n
            .on_trajectory_occupancy(&occupancy(200, [0.0; 5]))
            .unwrap();
        assert_eq!((at.index, at.v, at.omega), (Action::HOLD, 0.0, 0.0));
        assert_eq!(at.header.origin_stamp_ns, 200);
        n.on_pose_estimate(&pose(300, 5.0));
        let still = n
            .on_trajectory_occupancy(&occupancy(300, [0.0; 5]))
            .unwrap();
        assert_eq!(still.index, Action::HOLD);
        // a new goal: drive again; a cleared goal: hold; a malformed one changes nothing
        n.on_goal(&Goal::at(Header::at(301), 1.0, 1.0));
        let back = n
            .on_trajectory_occupancy(&occupancy(300, [0.0; 5]))
            .unwrap();
        assert!(back.index < Action::HOLD);
        n.on_goal(&Goal::at(Header::at(302), f64::NAN, 1.0));
        let same = n
            .on_trajectory_occupancy(&occupancy(300, [0.0; 5]))
            .unwrap();
        assert_eq!(same.q_values, back.q_values);
        n.on_goal(&Goal::cleared(Header::at(303)));
        let cleared = n
            .on_trajectory_occupancy(&occupancy(300, [0.0; 5]))
            .unwrap();
        assert_eq!(cleared.index, Action::HOLD);
    }

    #[test]
    fn without_hold_a_goal_reached_is_still_driven_to() {
        let mut n = node();
        n.on_goal(&goal());
        n.on_scan(&scan(200, 5.0));
        n.on_pose_estimate(&pose(200, 5.9));
        let a = n
            .on_trajectory_occupancy(&occupancy(200, [0.0; 5]))
            .unwrap();
        assert!(a.index < Action::HOLD);
    }

    #[test]
    fn decides_with_the_inputs_of_its_origin() {
        let mut n = node();
        n.on_goal(&goal());
        // two ticks' inputs, then the older tick's occupancy
        n.on_scan(&scan(100, 5.0));
        n.on_pose_estimate(&pose(100, 1.0));
        n.on_scan(&scan(200, 0.5));
        n.on_pose_estimate(&pose(200, 5.9));
        let blocked = [0.0, 0.0, 0.9, 0.0, 0.0];
        let a = n.on_trajectory_occupancy(&occupancy(100, blocked)).unwrap();
        let want = crate::decide_from_scan(
            n.policy(),
            &[5.0; SCAN_BEAMS],
            Pose2::new(1.0, 1.0, 0.0),
            Vec2::new(6.0, 1.0),
            &LidarParams::default(),
            (&blocked, &[0.0; 5]),
            Some(ShieldParams::default()),
        );
        assert_eq!(a, want.to_action(a.header));
        assert_eq!(a.shield_mask, 1 << 2);
        // an occupancy between the two ticks uses the older inputs too
        let b = n.on_trajectory_occupancy(&occupancy(150, blocked)).unwrap();
        assert_eq!(b.q_values, a.q_values);
    }
}

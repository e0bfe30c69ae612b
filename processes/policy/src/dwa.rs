//! The classical baseline `--policy dwa`: a Dynamic-Window-Approach-style scorer over the
//! same five candidate trajectories the learned policies choose from.
//!
//! Each action's trajectory ([`sim::trajectory`]) is placed at the pose estimate. Its goal
//! terms are scored at its pose `e` after [`CLEARANCE_LOOK_S`] (1 s; the hard turns spin
//! through 4.5 rad in the full 3 s, so a 3 s end pose says little about where they head),
//! its occupancy terms over the whole [`HORIZON_S`] that SLAM-lite labels, and (in
//! [`DwaParams::scores_with_clearance`], what `--policy dwa` uses) the LIDAR's free
//! distance in the direction it heads:
//!
//! ```text
//! score(a) = w_progress  * (d(pose, goal) - d(e, goal)) / (LINEAR_SPEED * 1 s)
//!          + w_heading   * (1 - |bearing of the goal seen from e| / pi)
//!          + w_clearance * min(free distance within 20 deg of e's heading, 3 m) / 3 m
//!          - w_priority  * priority[a]
//!          - w_support   * support[a]
//! ```
//!
//! A memoryless one-tick scorer like this one dithers left and right in front of an
//! obstacle dead ahead with the goal behind it (the hallway's cargo box): that is the
//! baseline's known weakness, measured by `floe eval`, not papered over.
//!
//! The progress term is in [-1, 1] (1: the whole trajectory length gained towards the
//! goal), the heading term in [0, 1] (1: facing the goal at the end), and the occupancies
//! in [0, 1] (non-finite reads as 1, fully occupied: the safe side). The default weights
//! are **progress 1.0, heading 0.5, clearance 1.0, priority 2.0, support 0.5**: a fully occupied Priority
//! band (2.0) outweighs the best possible goal terms (1.5), as the DWA's clearance term
//! vetoes a colliding arc; the Support band only tilts the choice away from near misses.
//! The score vector is shaped like Q-values (higher is better) so it is published the
//! same way.
//!
//! ```
//! use floe_policy::dwa::DwaParams;
//! use sim::geometry::{Pose2, Vec2};
//! let dwa = DwaParams::default();
//! let s = dwa.scores(Pose2::default(), Vec2::new(5.0, 0.0), &[0.0; 5], &[0.0; 5]);
//! let best = (0..5).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap();
//! assert_eq!(best, 2, "goal straight ahead: drive straight");
//! ```

use std::f32::consts::PI;

use sim::geometry::{Pose2, Vec2};
use sim::robot::{LINEAR_SPEED, N_ACTIONS};
use sim::trajectory::{HORIZON_S, Trajectories};

/// DWA weights and the end pose of each candidate trajectory (robot frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DwaParams {
    /// Weight of the progress towards the goal.
    pub w_progress: f32,
    /// Weight of the heading alignment with the goal at the trajectory's end.
    pub w_heading: f32,
    /// Penalty weight of the Priority occupancy.
    pub w_priority: f32,
    /// Penalty weight of the Support occupancy.
    pub w_support: f32,
    /// End pose of each action's trajectory in the robot frame.
    pub end_poses: [Pose2; N_ACTIONS],
    /// Length of the straight trajectory, metres (normalises the progress term).
    pub path_length: f32,
    /// Weight of the free space the LIDAR sees in each action's direction.
    pub w_clearance: f32,
    /// Heading of each action's trajectory after [`CLEARANCE_LOOK_S`], robot frame.
    pub look_headings: [f32; N_ACTIONS],
}

/// Where the clearance term looks: the heading each action has after this long, seconds.
pub const CLEARANCE_LOOK_S: f32 = 1.0;
/// Beams within this angle of an action's look heading count for its clearance, radians.
pub const CLEARANCE_CONE: f32 = 0.35;
/// Free space beyond this distance counts no more, metres.
pub const CLEARANCE_CAP_M: f32 = 3.0;

impl Default for DwaParams {
    fn default() -> Self {
        Self::from_trajectories(&Trajectories::new(HORIZON_S, 0.1))
    }
}

impl DwaParams {
    /// Default weights, end poses taken from `trajectories`.
    pub fn from_trajectories(trajectories: &Trajectories) -> Self {
        let k = ((CLEARANCE_LOOK_S / trajectories.step_s()).round() as usize).max(1);
        let end_poses = std::array::from_fn(|a| {
            let s = trajectories.samples(a);
            s.get(k - 1).or(s.last()).copied().unwrap_or_default()
        });
        let n = k.min(trajectories.samples(2).len()) as f32;
        let look_headings = std::array::from_fn(|a| {
            let s = trajectories.samples(a);
            s.get(k - 1).or(s.last()).map_or(0.0, |p| p.theta)
        });
        Self {
            w_clearance: 1.0,
            look_headings,
            w_progress: 1.0,
            w_heading: 0.5,
            w_priority: 2.0,
            w_support: 0.5,
            end_poses,
            path_length: (LINEAR_SPEED * n * trajectories.step_s()).max(1e-3),
        }
    }

    /// The score of every action (higher is better). Allocates nothing.
    pub fn scores(
        &self,
        pose: Pose2,
        goal: Vec2,
        priority: &[f32; N_ACTIONS],
        support: &[f32; N_ACTIONS],
    ) -> [f32; N_ACTIONS] {
        let d_now = pose.distance_to(goal);
        std::array::from_fn(|a| {
            let end = Trajectories::to_world(pose, self.end_poses[a]);
            let progress = (d_now - end.distance_to(goal)) / self.path_length;
            let heading = 1.0 - end.bearing_to(goal).abs() / PI;
            self.w_progress * progress + self.w_heading * heading
                - self.w_priority * occupancy(priority[a])
                - self.w_support * occupancy(support[a])
        })
    }
}

impl DwaParams {
    /// [`scores`](Self::scores) plus the clearance term: for each action, the free distance
    /// the LIDAR sees within [`CLEARANCE_CONE`] of the heading it will have after
    /// [`CLEARANCE_LOOK_S`], capped at [`CLEARANCE_CAP_M`] and scaled to [0, 1]. `obs` is the
    /// floe-obs-v1 observation (its first 24 values are ranges / 12 m). This is the
    /// classical DWA's "distance to obstacle" term: it steers towards open space before
    /// the Priority band (which reaches only 0.8 m ahead) sees anything.
    pub fn scores_with_clearance(
        &self,
        obs: &[f32; sim::observation::OBS_LEN],
        pose: Pose2,
        goal: Vec2,
        priority: &[f32; N_ACTIONS],
        support: &[f32; N_ACTIONS],
    ) -> [f32; N_ACTIONS] {
        let mut s = self.scores(pose, goal, priority, support);
        for (a, score) in s.iter_mut().enumerate() {
            let mut free = CLEARANCE_CAP_M;
            for (k, &beam) in sim::observation::POLICY_BEAMS.iter().enumerate() {
                let angle = sim::lidar::beam_angle(beam);
                if sim::geometry::wrap_angle(angle - self.look_headings[a]).abs() <= CLEARANCE_CONE
                {
                    let r = if obs[k].is_finite() {
                        obs[k] * 12.0
                    } else {
                        0.0
                    };
                    free = free.min(r.max(0.0));
                }
            }
            *score += self.w_clearance * free / CLEARANCE_CAP_M;
        }
        s
    }
}

/// An occupancy value as the scorer uses it: clamped to [0, 1], non-finite as 1.
fn occupancy(v: f32) -> f32 {
    if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn best(s: &[f32; N_ACTIONS]) -> usize {
        (0..N_ACTIONS)
            .max_by(|&a, &b| s[a].total_cmp(&s[b]))
            .unwrap()
    }

    #[test]
    fn goal_ahead_goes_straight() {
        let dwa = DwaParams::default();
        let pose = Pose2::new(1.0, 1.0, 0.3);
        let goal = pose.transform_point(Vec2::new(4.0, 0.0));
        let s = dwa.scores(pose, goal, &[0.0; 5], &[0.0; 5]);
        assert_eq!(best(&s), 2, "{s:?}");
        assert!(s.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn goal_left_turns_left_and_right_turns_right() {
        let dwa = DwaParams::default();
        for bearing in [1.0f32, 1.6, 2.5, 3.0] {
            let goal = Vec2::new(5.0 * bearing.cos(), 5.0 * bearing.sin());
            let s = dwa.scores(Pose2::default(), goal, &[0.0; 5], &[0.0; 5]);
            assert!(matches!(best(&s), 3 | 4), "bearing {bearing}: {s:?}");
            let mirrored = Vec2::new(goal.x, -goal.y);
            let s = dwa.scores(Pose2::default(), mirrored, &[0.0; 5], &[0.0; 5]);
            assert!(matches!(best(&s), 0 | 1), "bearing -{bearing}: {s:?}");
        }
    }

    #[test]
    fn blocked_straight_picks_another() {
        let dwa = DwaParams::default();
        let mut priority = [0.0; 5];
        priority[2] = 1.0;
        let s = dwa.scores(Pose2::default(), Vec2::new(5.0, 0.0), &priority, &[0.0; 5]);
        assert_ne!(best(&s), 2, "{s:?}");
        // support alone tilts the choice
        let mut support = [0.0; 5];
        support[3] = 1.0;
        let s2 = dwa.scores(Pose2::default(), Vec2::new(5.0, 0.0), &priority, &support);
        assert!(s2[3] < s[3]);
        // unknown occupancy reads as occupied
        let s3 = dwa.scores(
            Pose2::default(),
            Vec2::new(5.0, 0.0),
            &[0.0, 0.0, f32::NAN, 0.0, 0.0],
            &[0.0; 5],
        );
        assert_eq!(s3[2], s[2]);
    }
}

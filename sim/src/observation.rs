//! The policy's 28-value observation, computed by the same function in training and on
//! the robot.
//!
//! Layout `floe-obs-v1` (TurtleBot3's DQN state, which the paper's 28 inputs follow):
//!
//! | index  | value                                                                  |
//! |--------|------------------------------------------------------------------------|
//! | 0..24  | ranges of scan beams 0, 15, 30, ..., 345 (from -180 deg, every 15 deg), sanitised, divided by `range_max` |
//! | 24     | distance to the goal / `GOAL_DISTANCE_SCALE` (not clamped below 1; capped at 4) |
//! | 25     | bearing of the goal relative to the heading / pi, in (-1, 1]           |
//! | 26     | the smallest of the 24 ranges / `range_max`                            |
//! | 27     | the bearing of that beam / pi                                          |
//!
//! The pose it uses is the robot's own estimate (odometry), never the ground truth: the
//! deployed robot has nothing else.
//!
//! ```
//! use sim::observation::{observation, POLICY_BEAMS, OBS_LEN};
//! use sim::lidar::LidarParams;
//! use sim::geometry::{Pose2, Vec2};
//! let beams = [6.0f32; POLICY_BEAMS.len()];
//! let obs = observation(&beams, Pose2::new(0.0, 0.0, 0.0), Vec2::new(0.0, 5.0), &LidarParams::default());
//! assert_eq!(obs.len(), OBS_LEN);
//! assert!((obs[0] - 0.5).abs() < 1e-6);
//! assert!((obs[25] - 0.5).abs() < 1e-6, "goal 90 degrees to the left");
//! ```

use std::f32::consts::PI;

use crate::geometry::{Pose2, Vec2};
use crate::lidar::{LidarParams, SCAN_BEAMS, beam_angle};

/// Length of the observation vector.
pub const OBS_LEN: usize = 28;

/// Name and version of the layout; policy files carry it and a mismatch is refused.
pub const OBS_LAYOUT: &str = "floe-obs-v1";

/// Number of scan beams the policy sees.
pub const N_POLICY_BEAMS: usize = 24;

/// The scan beams the policy sees: every 15th of the 360.
pub const POLICY_BEAMS: [usize; N_POLICY_BEAMS] = {
    let mut b = [0usize; N_POLICY_BEAMS];
    let mut i = 0;
    while i < N_POLICY_BEAMS {
        b[i] = i * (SCAN_BEAMS / N_POLICY_BEAMS);
        i += 1;
    }
    b
};

/// Distances to the goal are divided by this, metres.
pub const GOAL_DISTANCE_SCALE: f32 = 10.0;

/// Picks the policy beams out of a full scan.
pub fn policy_beams(scan: &[f32; SCAN_BEAMS]) -> [f32; N_POLICY_BEAMS] {
    let mut out = [0.0; N_POLICY_BEAMS];
    for (o, &i) in out.iter_mut().zip(POLICY_BEAMS.iter()) {
        *o = scan[i];
    }
    out
}

/// The observation from the 24 policy-beam ranges (raw, as published), the robot's
/// pose estimate and the goal. Every output is finite whatever the ranges hold.
pub fn observation(
    beams: &[f32; N_POLICY_BEAMS],
    pose: Pose2,
    goal: Vec2,
    lidar: &LidarParams,
) -> [f32; OBS_LEN] {
    let mut obs = [0.0f32; OBS_LEN];
    let mut min_r = f32::INFINITY;
    let mut min_i = 0usize;
    for (k, &r) in beams.iter().enumerate() {
        let r = lidar.sanitize(r);
        obs[k] = r / lidar.range_max;
        if r < min_r {
            min_r = r;
            min_i = k;
        }
    }
    let d = pose.distance_to(goal);
    obs[24] = if d.is_finite() {
        (d / GOAL_DISTANCE_SCALE).min(4.0)
    } else {
        4.0
    };
    let b = pose.bearing_to(goal);
    obs[25] = if b.is_finite() { b / PI } else { 0.0 };
    obs[26] = min_r / lidar.range_max;
    obs[27] = beam_angle(POLICY_BEAMS[min_i]) / PI;
    obs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beams_are_every_fifteenth_and_include_straight_ahead() {
        assert_eq!(POLICY_BEAMS[0], 0);
        assert_eq!(POLICY_BEAMS[23], 345);
        assert!(POLICY_BEAMS.contains(&180));
    }

    #[test]
    fn garbage_ranges_give_a_finite_observation() {
        let mut beams = [1.0f32; N_POLICY_BEAMS];
        beams[0] = f32::NAN;
        beams[1] = f32::INFINITY;
        beams[2] = -3.0;
        beams[3] = 1e30;
        let obs = observation(
            &beams,
            Pose2::new(1.0, 1.0, 0.0),
            Vec2::new(1.0, 1.0),
            &LidarParams::default(),
        );
        assert!(obs.iter().all(|v| v.is_finite()), "{obs:?}");
        assert!(obs.iter().all(|v| (-1.0..=4.0).contains(v)));
        // NaN and negative read as the closest possible: the minimum is among them.
        assert!((obs[26] - 0.15 / 12.0).abs() < 1e-6);
    }

    #[test]
    fn nearest_beam_and_its_bearing() {
        let mut beams = [5.0f32; N_POLICY_BEAMS];
        beams[12] = 0.5; // beam 180: straight ahead
        let obs = observation(
            &beams,
            Pose2::default(),
            Vec2::new(3.0, 0.0),
            &LidarParams::default(),
        );
        assert!((obs[26] - 0.5 / 12.0).abs() < 1e-6);
        assert!(obs[27].abs() < 1e-6);
        assert!((obs[24] - 0.3).abs() < 1e-6);
        assert!(obs[25].abs() < 1e-6);
    }
}

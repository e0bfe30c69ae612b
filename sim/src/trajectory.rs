//! The robot's candidate trajectories: each of the five actions held for a horizon,
//! sampled from the kinematic model (the paper's offline stage).
//!
//! Sample poses are in the robot frame (the robot at the origin facing +x), so they are
//! computed once and placed at the robot's pose at run time. SLAM-lite labels the cells
//! around them "Priority"/"Support"; the DWA baseline scores where they end.
//!
//! ```
//! use sim::trajectory::{Trajectories, HORIZON_S};
//! let t = Trajectories::new(HORIZON_S, 0.1);
//! let straight = t.samples(2);
//! let end = straight.last().unwrap();
//! assert!((end.x - 0.15 * HORIZON_S).abs() < 1e-4 && end.y.abs() < 1e-6);
//! assert!(t.samples(4).last().unwrap().y > 0.0, "action 4 turns left");
//! ```

use crate::geometry::Pose2;
use crate::kinematics::integrate_arc;
use crate::robot::{N_ACTIONS, action_twist};

/// How far ahead the candidate trajectories look, seconds.
pub const HORIZON_S: f32 = 3.0;

/// Sample poses of each action's trajectory, robot frame, first sample at t = step.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectories {
    samples: [Vec<Pose2>; N_ACTIONS],
    step_s: f32,
}

impl Trajectories {
    /// Samples every `step_s` seconds up to `horizon_s`.
    pub fn new(horizon_s: f32, step_s: f32) -> Self {
        let n = (horizon_s / step_s).round().max(1.0) as usize;
        let samples = std::array::from_fn(|a| {
            let (v, omega) = action_twist(a);
            let mut p = Pose2::default();
            (0..n)
                .map(|_| {
                    p = integrate_arc(p, v, omega, step_s);
                    p
                })
                .collect()
        });
        Self { samples, step_s }
    }

    /// The sample poses of action `a` (robot frame).
    pub fn samples(&self, a: usize) -> &[Pose2] {
        &self.samples[a]
    }

    /// The longest distance the robot's centre travels along any trajectory, metres.
    pub fn path_length_m(&self) -> f32 {
        (0..N_ACTIONS)
            .map(|a| action_twist(a).0.abs() * self.step_s * self.samples[a].len() as f32)
            .fold(0.0, f32::max)
    }

    pub fn step_s(&self) -> f32 {
        self.step_s
    }

    /// A robot-frame sample placed in the world at `pose`.
    pub fn to_world(pose: Pose2, sample: Pose2) -> Pose2 {
        let p = pose.transform_point(sample.position());
        Pose2::new(
            p.x,
            p.y,
            crate::geometry::wrap_angle(pose.theta + sample.theta),
        )
    }
}

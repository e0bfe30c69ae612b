//! Differential-drive kinematics: wheel response, exact arc integration, encoders, odometry.
//!
//! The wheels follow their commanded speed with a first-order lag whose time constant
//! grows with payload (`RobotParams::effective_time_constant`), and may slip: the ground
//! speed of a wheel is its rotation speed times `1 - s`, `s = |N(0, slip_std)|`. Encoders
//! count wheel rotation, so odometry drifts from the truth exactly where the wheels slip.
//!
//! ```
//! use sim::kinematics::{DiffDrive, Odometry};
//! use sim::robot::{RobotParams, WheelSpeeds};
//! use sim::geometry::Pose2;
//! use sim::noise::Noise;
//! let robot = RobotParams { wheel_time_constant: 0.0, ..RobotParams::default() };
//! let mut drive = DiffDrive::new(Pose2::default());
//! let mut odom = Odometry::new(Pose2::default());
//! odom.update(&robot, drive.ticks(&robot)); // the first call latches the counters
//! let (l, r) = robot.wheel_speeds(0.15, 0.0);
//! for tick in 0..10 {
//!     drive.advance(&robot, WheelSpeeds { left: l, right: r }, 0.1, &Noise::new(0), tick);
//! }
//! assert!((drive.pose.x - 0.15).abs() < 1e-5);
//! let est = odom.update(&robot, drive.ticks(&robot));
//! assert!((est.x - 0.15).abs() < 2e-3);
//! ```

use crate::geometry::{Pose2, wrap_angle};
use crate::noise::{Noise, Stream};
use crate::robot::{RobotParams, WheelSpeeds};

/// Physics sub-steps per control tick (the wheel lag is integrated at this rate).
pub const SUBSTEPS: u32 = 4;

/// The physical state of the robot's base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffDrive {
    /// Ground-truth pose.
    pub pose: Pose2,
    /// Actual wheel rotation speeds, rad/s.
    pub wheels: WheelSpeeds,
    /// Accumulated wheel rotation, radians (what the encoders count).
    pub wheel_angle: [f64; 2],
    /// Ground-truth body twist over the last sub-step (v m/s, omega rad/s).
    pub twist: (f32, f32),
}

/// Moves a pose along a constant-twist arc for `dt` seconds (exact, not Euler).
pub fn integrate_arc(pose: Pose2, v: f32, omega: f32, dt: f32) -> Pose2 {
    let dtheta = omega * dt;
    let (x, y) = if dtheta.abs() < 1e-6 {
        // Second-order midpoint: exact in the limit and free of 0/0.
        let mid = pose.theta + 0.5 * dtheta;
        (pose.x + v * dt * mid.cos(), pose.y + v * dt * mid.sin())
    } else {
        let r = v / omega;
        let t1 = pose.theta + dtheta;
        (
            pose.x + r * (t1.sin() - pose.theta.sin()),
            pose.y - r * (t1.cos() - pose.theta.cos()),
        )
    };
    Pose2::new(x, y, wrap_angle(pose.theta + dtheta))
}

impl DiffDrive {
    pub fn new(pose: Pose2) -> Self {
        Self {
            pose,
            wheels: WheelSpeeds::ZERO,
            wheel_angle: [0.0; 2],
            twist: (0.0, 0.0),
        }
    }

    /// Cumulative encoder ticks (left, right).
    pub fn ticks(&self, robot: &RobotParams) -> EncoderTicks {
        let per_tick = std::f64::consts::TAU / robot.ticks_per_rev as f64;
        EncoderTicks {
            left: (self.wheel_angle[0] / per_tick).floor() as i64,
            right: (self.wheel_angle[1] / per_tick).floor() as i64,
        }
    }

    /// Advances the base by one control period `dt` under the wheel command `cmd`.
    /// `tick` indexes the slip noise, so the same episode seed gives the same slip.
    pub fn advance(
        &mut self,
        robot: &RobotParams,
        cmd: WheelSpeeds,
        dt: f32,
        noise: &Noise,
        tick: u64,
    ) {
        let h = dt / SUBSTEPS as f32;
        let tau = robot.effective_time_constant();
        let alpha = if tau <= 0.0 {
            1.0
        } else {
            1.0 - (-h / tau).exp()
        };
        let slip_std = robot.effective_slip_std();
        for sub in 0..SUBSTEPS {
            self.wheels.left += (cmd.left - self.wheels.left) * alpha;
            self.wheels.right += (cmd.right - self.wheels.right) * alpha;
            let (mut gl, mut gr) = (self.wheels.left, self.wheels.right);
            if slip_std > 0.0 {
                let k = tick * SUBSTEPS as u64 + sub as u64;
                let sl = (noise.gaussian(Stream::Slip, k, 0) * slip_std)
                    .abs()
                    .min(0.5);
                let sr = (noise.gaussian(Stream::Slip, k, 1) * slip_std)
                    .abs()
                    .min(0.5);
                gl *= 1.0 - sl;
                gr *= 1.0 - sr;
            }
            let (v, omega) = robot.twist(gl, gr);
            self.pose = integrate_arc(self.pose, v, omega, h);
            self.twist = (v, omega);
            self.wheel_angle[0] += self.wheels.left as f64 * h as f64;
            self.wheel_angle[1] += self.wheels.right as f64 * h as f64;
        }
    }
}

/// Cumulative encoder counts of both wheels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EncoderTicks {
    pub left: i64,
    pub right: i64,
}

/// Dead reckoning from encoder ticks (what the drive publishes as odometry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    x: f64,
    y: f64,
    theta: f64,
    last: Option<EncoderTicks>,
    /// Body twist estimated over the last update (v, omega), per update.
    pub delta: (f64, f64),
}

impl Odometry {
    /// Starts dead reckoning at a known pose (the scenario's start).
    pub fn new(start: Pose2) -> Self {
        Self {
            x: start.x as f64,
            y: start.y as f64,
            theta: start.theta as f64,
            last: None,
            delta: (0.0, 0.0),
        }
    }

    /// Integrates the motion since the previous ticks and returns the new estimate.
    /// The first call only latches the counters.
    pub fn update(&mut self, robot: &RobotParams, ticks: EncoderTicks) -> Pose2 {
        if let Some(prev) = self.last {
            let m = robot.metres_per_tick();
            let dl = (ticks.left - prev.left) as f64 * m;
            let dr = (ticks.right - prev.right) as f64 * m;
            let ds = 0.5 * (dl + dr);
            let dtheta = (dr - dl) / robot.track_width as f64;
            let mid = self.theta + 0.5 * dtheta;
            self.x += ds * mid.cos();
            self.y += ds * mid.sin();
            self.theta = wrap_angle_f64(self.theta + dtheta);
            self.delta = (ds, dtheta);
        }
        self.last = Some(ticks);
        self.pose()
    }

    /// Forgets the previous counters, so the next update only latches them again: after a
    /// motor controller reconnected (its counters may have been reset or jumped).
    pub fn relatch(&mut self) {
        self.last = None;
        self.delta = (0.0, 0.0);
    }

    /// The current estimate.
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x as f32, self.y as f32, self.theta as f32)
    }

    /// The current estimate in double precision (x, y, theta).
    pub fn pose_f64(&self) -> (f64, f64, f64) {
        (self.x, self.y, self.theta)
    }
}

fn wrap_angle_f64(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let mut a = a % TAU;
    if a <= -PI {
        a += TAU;
    } else if a > PI {
        a -= TAU;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::LINEAR_SPEED;

    fn ideal() -> RobotParams {
        RobotParams {
            wheel_time_constant: 0.0,
            time_constant_per_kg: 0.0,
            ..RobotParams::default()
        }
    }

    #[test]
    fn constant_twist_follows_the_closed_form_arc() {
        let robot = ideal();
        for &omega in &[-1.5f32, -0.75, 0.75, 1.5] {
            let start = Pose2::new(1.0, 1.0, 0.3);
            let mut d = DiffDrive::new(start);
            let (l, r) = robot.wheel_speeds(LINEAR_SPEED, omega);
            let t = 2.0f32;
            for k in 0..20 {
                d.advance(
                    &robot,
                    WheelSpeeds { left: l, right: r },
                    0.1,
                    &Noise::new(0),
                    k,
                );
            }
            // Closed form: the circle of radius v/omega about the centre of curvature.
            let rad = LINEAR_SPEED / omega;
            let cx = start.x - rad * start.theta.sin();
            let cy = start.y + rad * start.theta.cos();
            let th = start.theta + omega * t;
            let (ex, ey) = (cx + rad * th.sin(), cy - rad * th.cos());
            assert!(
                (d.pose.x - ex).abs() < 1e-4,
                "omega {omega}: x {} vs {ex}",
                d.pose.x
            );
            assert!(
                (d.pose.y - ey).abs() < 1e-4,
                "omega {omega}: y {} vs {ey}",
                d.pose.y
            );
            assert!((wrap_angle(d.pose.theta - th)).abs() < 1e-4);
        }
    }

    #[test]
    fn turning_in_place_does_not_translate() {
        let robot = ideal();
        let mut d = DiffDrive::new(Pose2::new(2.0, 3.0, 0.0));
        let (l, r) = robot.wheel_speeds(0.0, 1.0);
        for k in 0..10 {
            d.advance(
                &robot,
                WheelSpeeds { left: l, right: r },
                0.1,
                &Noise::new(0),
                k,
            );
        }
        assert!((d.pose.x - 2.0).abs() < 1e-6 && (d.pose.y - 3.0).abs() < 1e-6);
        assert!((d.pose.theta - 1.0).abs() < 1e-5);
    }

    #[test]
    fn wheel_lag_is_first_order() {
        let robot = RobotParams::default();
        let tau = robot.effective_time_constant();
        let mut d = DiffDrive::new(Pose2::default());
        let cmd = WheelSpeeds {
            left: 3.0,
            right: 3.0,
        };
        // After exactly tau seconds a first-order system reaches 1 - 1/e of its step.
        d.advance(&robot, cmd, tau, &Noise::new(0), 0);
        let expected = 3.0 * (1.0 - (-1.0f32).exp());
        assert!(
            (d.wheels.left - expected).abs() < 1e-5,
            "{} vs {expected}",
            d.wheels.left
        );
    }

    #[test]
    fn odometry_tracks_the_truth_without_slip_and_drifts_with_it() {
        let run = |payload: f32| {
            let robot = RobotParams {
                payload_kg: payload,
                ..RobotParams::default()
            };
            let mut d = DiffDrive::new(Pose2::default());
            let mut odom = Odometry::new(Pose2::default());
            odom.update(&robot, d.ticks(&robot));
            let (l, r) = robot.wheel_speeds(0.15, 0.5);
            for k in 0..200 {
                d.advance(
                    &robot,
                    WheelSpeeds { left: l, right: r },
                    0.1,
                    &Noise::new(3),
                    k,
                );
                odom.update(&robot, d.ticks(&robot));
            }
            let e = odom.pose();
            ((e.x - d.pose.x).hypot(e.y - d.pose.y), d.ticks(&robot))
        };
        let (err0, ticks) = run(0.0);
        assert!(err0 < 0.01, "odometry error without slip {err0}");
        assert!(ticks.right > ticks.left);
        let (err20, _) = run(20.0);
        assert!(
            err20 > err0,
            "slip must make odometry drift: {err20} <= {err0}"
        );
    }
}

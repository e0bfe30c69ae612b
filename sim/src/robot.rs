//! The paper's robot: body, wheels, encoders, and its five discrete actions.
//!
//! The body is a 0.70 m x 0.50 m rectangle centred on the wheel axle midpoint (the
//! LIDAR sits there too), with 0.10 m wheels and 1200-tick encoders. The track width
//! (distance between the wheels) is not in the paper; floe uses 0.42 m, which fits
//! inside the 0.50 m body.
//!
//! ```
//! use sim::robot::{RobotParams, ACTIONS, action_twist};
//! let robot = RobotParams::default();
//! let (v, omega) = action_twist(4);
//! assert_eq!((v, omega), (0.15, 1.5));
//! let (left, right) = robot.wheel_speeds(v, omega);
//! assert!(right > left, "a positive omega turns left (REP 103)");
//! assert_eq!(ACTIONS.len(), 5);
//! ```

use crate::geometry::Vec2;

/// Forward speed of every action, m/s (the paper's constant 0.15 m/s).
pub const LINEAR_SPEED: f32 = 0.15;

/// Angular velocity of each action, rad/s, in the order of the paper's Table 1.
///
/// floe follows REP 103: positive omega turns left (counter-clockwise). So action 0
/// (-1.5 rad/s) turns right and action 4 (+1.5 rad/s) turns left; the paper's Figure 7
/// calls action 0 "left", which is the same set of values with the opposite sign naming.
pub const ACTIONS: [f32; 5] = [-1.5, -0.75, 0.0, 0.75, 1.5];

/// Number of discrete actions.
pub const N_ACTIONS: usize = ACTIONS.len();

/// (v, omega) of a discrete action; an out-of-range index means "stop".
pub fn action_twist(index: usize) -> (f32, f32) {
    match ACTIONS.get(index) {
        Some(&omega) => (LINEAR_SPEED, omega),
        None => (0.0, 0.0),
    }
}

/// Physical parameters of the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// Body length along x, metres.
    pub length: f32,
    /// Body width along y, metres.
    pub width: f32,
    /// Wheel diameter, metres.
    pub wheel_diameter: f32,
    /// Distance between the two wheels' contact points, metres.
    pub track_width: f32,
    /// Encoder ticks per wheel revolution.
    pub ticks_per_rev: u32,
    /// Wheel speed limit, rad/s.
    pub max_wheel_speed: f32,
    /// Wheel acceleration limit the drive applies, rad/s^2.
    pub max_wheel_accel: f32,
    /// Time constant of the unloaded wheels' first-order response to a command, s.
    pub wheel_time_constant: f32,
    /// Extra time constant per kilogram of payload, s/kg.
    pub time_constant_per_kg: f32,
    /// Standard deviation of the unloaded wheels' slip (fraction of wheel speed lost).
    pub slip_std: f32,
    /// Extra slip standard deviation per kilogram of payload.
    pub slip_std_per_kg: f32,
    /// Payload carried, kg.
    pub payload_kg: f32,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            length: 0.70,
            width: 0.50,
            wheel_diameter: 0.10,
            track_width: 0.42,
            ticks_per_rev: 1200,
            max_wheel_speed: 12.0,
            max_wheel_accel: 100.0,
            wheel_time_constant: 0.05,
            time_constant_per_kg: 0.005,
            slip_std: 0.0,
            slip_std_per_kg: 0.002,
            payload_kg: 0.0,
        }
    }
}

impl RobotParams {
    pub fn wheel_radius(&self) -> f32 {
        self.wheel_diameter * 0.5
    }

    /// Half extents of the footprint rectangle.
    pub fn half_extents(&self) -> Vec2 {
        Vec2::new(self.length * 0.5, self.width * 0.5)
    }

    /// Radius of the circle that encloses the footprint (it sweeps this when turning in place).
    pub fn circumscribed_radius(&self) -> f32 {
        self.half_extents().length()
    }

    /// Radius of the largest circle inside the footprint.
    pub fn inscribed_radius(&self) -> f32 {
        self.length.min(self.width) * 0.5
    }

    /// Time constant of the wheels' response with the current payload, s.
    pub fn effective_time_constant(&self) -> f32 {
        self.wheel_time_constant + self.time_constant_per_kg * self.payload_kg
    }

    /// Slip standard deviation with the current payload.
    pub fn effective_slip_std(&self) -> f32 {
        self.slip_std + self.slip_std_per_kg * self.payload_kg
    }

    /// Metres travelled per encoder tick.
    pub fn metres_per_tick(&self) -> f64 {
        std::f64::consts::PI * self.wheel_diameter as f64 / self.ticks_per_rev as f64
    }

    /// Inverse kinematics: body twist (v m/s, omega rad/s) to (left, right) wheel speeds, rad/s.
    pub fn wheel_speeds(&self, v: f32, omega: f32) -> (f32, f32) {
        let half_track = self.track_width * 0.5;
        let r = self.wheel_radius();
        ((v - omega * half_track) / r, (v + omega * half_track) / r)
    }

    /// Forward kinematics: (left, right) wheel speeds, rad/s, to body twist (v, omega).
    pub fn twist(&self, left: f32, right: f32) -> (f32, f32) {
        let r = self.wheel_radius();
        (
            (left + right) * 0.5 * r,
            (right - left) * r / self.track_width,
        )
    }
}

/// A wheel speed command, rad/s per wheel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelSpeeds {
    pub left: f32,
    pub right: f32,
}

impl WheelSpeeds {
    pub const ZERO: Self = Self {
        left: 0.0,
        right: 0.0,
    };
}

/// Applies the drive's speed and acceleration limits: the command that goes to the motors
/// when `target` is wanted, `previous` was sent last, and `dt` seconds have passed.
///
/// Non-finite targets are treated as zero, so nothing but a finite in-limit value ever
/// leaves this function. The drive process and the in-process `Env` both call it, so a
/// policy trained in-process sees the dynamics the deployed robot has.
pub fn limit_wheel_speeds(
    robot: &RobotParams,
    previous: WheelSpeeds,
    target: WheelSpeeds,
    dt: f32,
) -> WheelSpeeds {
    let max_step = robot.max_wheel_accel * dt.max(0.0);
    let limit = |prev: f32, want: f32| {
        let want = if want.is_finite() { want } else { 0.0 };
        let prev = if prev.is_finite() { prev } else { 0.0 };
        let want = want.clamp(-robot.max_wheel_speed, robot.max_wheel_speed);
        (prev + (want - prev).clamp(-max_step, max_step))
            .clamp(-robot.max_wheel_speed, robot.max_wheel_speed)
    };
    WheelSpeeds {
        left: limit(previous.left, target.left),
        right: limit(previous.right, target.right),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_forward_kinematics_agree() {
        let r = RobotParams::default();
        for &omega in &ACTIONS {
            let (l, rr) = r.wheel_speeds(LINEAR_SPEED, omega);
            let (v, w) = r.twist(l, rr);
            assert!((v - LINEAR_SPEED).abs() < 1e-6);
            assert!((w - omega).abs() < 1e-5);
        }
    }

    #[test]
    fn every_action_fits_the_wheel_limits() {
        let r = RobotParams::default();
        for i in 0..N_ACTIONS {
            let (v, w) = action_twist(i);
            let (l, rr) = r.wheel_speeds(v, w);
            assert!(l.abs() <= r.max_wheel_speed && rr.abs() <= r.max_wheel_speed);
        }
        assert_eq!(action_twist(9), (0.0, 0.0));
    }

    #[test]
    fn limiter_caps_speed_and_acceleration_and_rejects_nan() {
        let r = RobotParams::default();
        let out = limit_wheel_speeds(
            &r,
            WheelSpeeds::ZERO,
            WheelSpeeds {
                left: 100.0,
                right: f32::NAN,
            },
            0.1,
        );
        assert!((out.left - r.max_wheel_accel * 0.1).abs() < 1e-5);
        assert_eq!(out.right, 0.0);
        let mut cmd = WheelSpeeds::ZERO;
        for _ in 0..100 {
            cmd = limit_wheel_speeds(
                &r,
                cmd,
                WheelSpeeds {
                    left: -1e9,
                    right: f32::INFINITY,
                },
                0.1,
            );
        }
        assert_eq!(cmd.left, -r.max_wheel_speed);
        assert_eq!(cmd.right, 0.0);
    }

    #[test]
    fn payload_slows_the_wheels_and_adds_slip() {
        let mut r = RobotParams::default();
        let (tau0, slip0) = (r.effective_time_constant(), r.effective_slip_std());
        r.payload_kg = 20.0;
        assert!(r.effective_time_constant() > 2.0 * tau0);
        assert!(r.effective_slip_std() > slip0);
    }
}

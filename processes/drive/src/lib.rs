//! The motor drive's logic as a pure step: action -> (v, omega) -> left/right wheel
//! speeds for the paper's geometry under speed and acceleration limits; a watchdog that
//! ramps the wheels to zero when no fresh action arrives within its timeout; a latching
//! e-stop; odometry integrated from encoder ticks.
//!
//! Time is whatever clock is active: simulated seconds in lockstep, monotonic seconds in
//! realtime. [`DriveNode`] (in `node.rs`) is the process's logic one sample at a time;
//! the process (`main.rs`) only moves samples in and out.
//!
//! ```
//! use floe_drive::{Drive, DriveConfig};
//! use sim::robot::RobotParams;
//! use sim::geometry::Pose2;
//! let mut drive = Drive::new(RobotParams::default(), DriveConfig::default(), Pose2::default());
//! drive.on_action(0.0, 0.15, 0.0);
//! let out = drive.step(0.1, 0.1);
//! assert!(out.wheels.left > 0.0 && !out.watchdog_stop);
//! let later = drive.step(5.0, 0.1); // no fresh action for 4.9 s
//! assert!(later.watchdog_stop);
//! ```

pub mod node;
pub mod serial;

pub use node::DriveNode;

use sim::geometry::Pose2;
use sim::kinematics::{EncoderTicks, Odometry};
use sim::robot::{RobotParams, WheelSpeeds, limit_wheel_speeds};

/// Drive settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveConfig {
    /// No fresh action for this long (active clock, seconds): ramp to zero.
    pub watchdog_timeout_s: f64,
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            watchdog_timeout_s: 0.5,
        }
    }
}

/// What the drive sends to the motors after one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveOutput {
    pub wheels: WheelSpeeds,
    /// The watchdog is holding the wheels (ramping to or at zero).
    pub watchdog_stop: bool,
    /// The e-stop is latched: wheels at zero until released.
    pub estop: bool,
}

impl DriveOutput {
    /// The flag word of the `WheelCommand` sample (bit 0 watchdog, bit 1 e-stop).
    pub fn flags(&self) -> u32 {
        (self.watchdog_stop as u32) | ((self.estop as u32) << 1)
    }
}

/// The drive's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
    robot: RobotParams,
    config: DriveConfig,
    target: WheelSpeeds,
    sent: WheelSpeeds,
    last_action_s: Option<f64>,
    last_command_s: f64,
    estop: bool,
    odometry: Odometry,
}

impl Drive {
    pub fn new(robot: RobotParams, config: DriveConfig, start: Pose2) -> Self {
        Self {
            robot,
            config,
            target: WheelSpeeds::ZERO,
            sent: WheelSpeeds::ZERO,
            last_action_s: None,
            last_command_s: f64::NEG_INFINITY,
            estop: false,
            odometry: Odometry::new(start),
        }
    }

    /// A fresh action (v m/s, omega rad/s) at time `now_s`. Non-finite values mean stop.
    pub fn on_action(&mut self, now_s: f64, v: f32, omega: f32) {
        let (v, omega) = if v.is_finite() && omega.is_finite() {
            (v, omega)
        } else {
            (0.0, 0.0)
        };
        let (left, right) = self.robot.wheel_speeds(v, omega);
        self.target = WheelSpeeds { left, right };
        self.last_action_s = Some(now_s);
    }

    /// Engages (latches) or releases the e-stop.
    pub fn on_estop(&mut self, engaged: bool) {
        self.estop = engaged;
        if engaged {
            self.target = WheelSpeeds::ZERO;
            self.sent = WheelSpeeds::ZERO;
        }
    }

    /// Encoder counts from the base; returns the odometry estimate.
    pub fn on_ticks(&mut self, ticks: EncoderTicks) -> Pose2 {
        self.odometry.update(&self.robot, ticks)
    }

    /// The wheels were stopped outside the ramp (a real base's watchdog stop, a motor
    /// controller that reconnected): the next command ramps up from rest.
    pub fn stopped(&mut self) {
        self.target = WheelSpeeds::ZERO;
        self.sent = WheelSpeeds::ZERO;
    }

    /// The encoder counters start again (a motor controller reconnected): the next counts
    /// are a new baseline, not motion.
    pub fn relatch_encoders(&mut self) {
        self.odometry.relatch();
    }

    /// A new episode: dead reckoning restarts at `start` (the initial pose is given, as
    /// `initialpose` is in ROS), the wheels start from rest and no action is pending. A
    /// latched e-stop stays latched.
    pub fn start_episode(&mut self, start: Pose2) {
        *self = Self {
            estop: self.estop,
            ..Self::new(self.robot, self.config, start)
        };
    }

    /// The robot the drive drives.
    pub fn robot(&self) -> &RobotParams {
        &self.robot
    }

    pub fn odometry(&self) -> &Odometry {
        &self.odometry
    }

    /// Whether the watchdog holds the wheels at time `now_s`.
    pub fn watchdog_expired(&self, now_s: f64) -> bool {
        self.last_action_s
            .is_none_or(|t| now_s - t > self.config.watchdog_timeout_s)
    }

    /// A fresh action at `now_s` and the command it gives at once (one control period `dt_s`).
    pub fn command_for_action(&mut self, now_s: f64, v: f32, omega: f32, dt_s: f32) -> DriveOutput {
        self.on_action(now_s, v, omega);
        self.last_command_s = now_s;
        self.step(now_s, dt_s)
    }

    /// Called on every encoder sample at `now_s`: while the watchdog holds the wheels, the
    /// command to send this period (ramping to zero), at most once per `dt_s`; else `None`.
    pub fn watchdog_command(&mut self, now_s: f64, dt_s: f32) -> Option<DriveOutput> {
        if self.watchdog_expired(now_s) && now_s - self.last_command_s >= dt_s as f64 * 0.999 {
            self.last_command_s = now_s;
            Some(self.step(now_s, dt_s))
        } else {
            None
        }
    }

    /// The wheel command at time `now_s`, `dt_s` after the previous one.
    pub fn step(&mut self, now_s: f64, dt_s: f32) -> DriveOutput {
        if self.estop {
            self.sent = WheelSpeeds::ZERO;
            return DriveOutput {
                wheels: self.sent,
                watchdog_stop: false,
                estop: true,
            };
        }
        let watchdog_stop = self.watchdog_expired(now_s);
        let want = if watchdog_stop {
            WheelSpeeds::ZERO
        } else {
            self.target
        };
        self.sent = limit_wheel_speeds(&self.robot, self.sent, want, dt_s);
        DriveOutput {
            wheels: self.sent,
            watchdog_stop,
            estop: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive() -> Drive {
        Drive::new(
            RobotParams::default(),
            DriveConfig::default(),
            Pose2::default(),
        )
    }

    #[test]
    fn wheels_respect_speed_and_acceleration_limits() {
        let mut d = drive();
        let r = RobotParams::default();
        d.on_action(0.0, 5.0, 40.0); // far beyond the wheels
        let mut prev = WheelSpeeds::ZERO;
        for k in 1..100 {
            let out = d.step(k as f64 * 0.01, 0.01);
            assert!(
                out.wheels.left.abs() <= r.max_wheel_speed
                    && out.wheels.right.abs() <= r.max_wheel_speed
            );
            assert!((out.wheels.left - prev.left).abs() <= r.max_wheel_accel * 0.01 + 1e-4);
            prev = out.wheels;
            d.on_action(k as f64 * 0.01, 5.0, 40.0);
        }
        assert_eq!(prev.right, r.max_wheel_speed);
    }

    #[test]
    fn watchdog_ramps_to_zero_after_the_timeout() {
        let mut d = drive();
        d.on_action(0.0, 0.15, 1.5);
        let mut out = d.step(0.1, 0.1);
        for k in 2..=5 {
            out = d.step(k as f64 * 0.1, 0.1);
        }
        assert!(!out.watchdog_stop && out.wheels.right > 0.0);
        // 0.6 s without a fresh action: the watchdog takes over and ramps down.
        let first = d.step(0.6, 0.1);
        assert!(first.watchdog_stop);
        let max_step = RobotParams::default().max_wheel_accel * 0.1;
        assert!(out.wheels.right - first.wheels.right <= max_step + 1e-4);
        let mut last = first;
        for k in 7..30 {
            last = d.step(k as f64 * 0.1, 0.1);
        }
        assert_eq!(last.wheels, WheelSpeeds::ZERO);
        // A fresh action releases it.
        d.on_action(3.0, 0.15, 0.0);
        assert!(!d.step(3.1, 0.1).watchdog_stop);
    }

    #[test]
    fn estop_latches_until_released() {
        let mut d = drive();
        d.on_action(0.0, 0.15, 0.0);
        d.step(0.1, 0.1);
        d.on_estop(true);
        for k in 0..5 {
            d.on_action(0.2 + k as f64 * 0.1, 0.15, 0.0);
            let out = d.step(0.2 + k as f64 * 0.1, 0.1);
            assert!(out.estop && out.wheels == WheelSpeeds::ZERO && out.flags() == 2);
        }
        d.on_estop(false);
        d.on_action(1.0, 0.15, 0.0);
        assert!(d.step(1.1, 0.1).wheels.left > 0.0);
    }

    #[test]
    fn nan_actions_stop_the_wheels() {
        let mut d = drive();
        d.on_action(0.0, f32::NAN, 1.0);
        let out = d.step(0.1, 0.1);
        assert_eq!(out.wheels, WheelSpeeds::ZERO);
    }

    #[test]
    fn same_commands_as_the_env_limiter() {
        // The drive's command for an action equals what Env::step applies.
        let r = RobotParams::default();
        let mut d = drive();
        let mut env_cmd = WheelSpeeds::ZERO;
        for (k, &a) in [4usize, 4, 2, 0, 1, 3].iter().enumerate() {
            let (v, w) = sim::robot::action_twist(a);
            d.on_action(k as f64 * 0.1, v, w);
            let out = d.step(k as f64 * 0.1, 0.1);
            let (l, rr) = r.wheel_speeds(v, w);
            env_cmd = limit_wheel_speeds(&r, env_cmd, WheelSpeeds { left: l, right: rr }, 0.1);
            assert_eq!(out.wheels, env_cmd);
        }
    }
}

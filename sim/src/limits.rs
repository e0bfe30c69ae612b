//! The ranges floe accepts for the robot's, the sensor's and the episode's parameters: one
//! table that the scenario reader (`floe scenario check`, every process loading a scenario)
//! and the processes' own checks (floe-slam's `Slam::new`) share, so a value one accepts the
//! other cannot refuse. The bounds are physical sanity, not tuning: a 1000 m LIDAR range, a
//! 10 m robot, a millisecond tick, a day of simulated time.
//!
//! ```
//! use sim::lidar::LidarParams;
//! use sim::limits::{Limit, check_lidar};
//!
//! assert!(check_lidar(&LidarParams::default()).is_ok());
//! let far = LidarParams { range_max: 3e38, ..LidarParams::default() };
//! let e = check_lidar(&far).unwrap_err();
//! assert_eq!(e.field, "lidar.range_max");
//! assert_eq!(e.to_string(), "lidar.range_max must be from 0 (exclusive) to 1000 m, got 3e38");
//! assert!(Limit::EPISODE_DT.check(1e-30).is_err());
//! ```

use crate::lidar::LidarParams;
use crate::robot::RobotParams;

/// The range of one parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// Its name in files and messages, e.g. `lidar.range_max`.
    pub field: &'static str,
    pub min: f32,
    /// Whether `min` itself is allowed.
    pub min_inclusive: bool,
    pub max: f32,
    /// The unit in messages (`" m"`, `" s"`, `""`).
    pub unit: &'static str,
}

/// A parameter outside its [`Limit`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} {}", self.requirement())]
pub struct LimitError {
    pub field: &'static str,
    pub min: f32,
    pub min_inclusive: bool,
    pub max: f32,
    pub unit: &'static str,
    pub value: f32,
}

const fn limit(
    field: &'static str,
    min: f32,
    min_inclusive: bool,
    max: f32,
    unit: &'static str,
) -> Limit {
    Limit {
        field,
        min,
        min_inclusive,
        max,
        unit,
    }
}

impl LimitError {
    /// What the value must be, and what it was: `must be from 0 (exclusive) to 1000 m, got 3e38`.
    pub fn requirement(&self) -> String {
        let excl = if self.min_inclusive {
            ""
        } else {
            " (exclusive)"
        };
        format!(
            "must be from {}{excl} to {}{}, got {:?}",
            self.min, self.max, self.unit, self.value
        )
    }
}

impl Limit {
    pub const LIDAR_RANGE_MIN: Limit = limit("lidar.range_min", 0.0, false, 100.0, " m");
    pub const LIDAR_RANGE_MAX: Limit = limit("lidar.range_max", 0.0, false, 1000.0, " m");
    pub const LIDAR_NOISE_STD: Limit = limit("lidar.noise_std", 0.0, true, 1.0, " m");
    pub const ROBOT_LENGTH: Limit = limit("robot.length", 0.01, true, 10.0, " m");
    pub const ROBOT_WIDTH: Limit = limit("robot.width", 0.01, true, 10.0, " m");
    pub const ROBOT_PAYLOAD_KG: Limit = limit("robot.payload_kg", 0.0, true, 1000.0, " kg");
    pub const ROBOT_SLIP_STD: Limit = limit("robot.slip_std", 0.0, true, 1.0, "");
    pub const ROBOT_MAX_WHEEL_SPEED: Limit =
        limit("robot.max_wheel_speed", 0.0, false, 100.0, " rad/s");
    pub const ROBOT_MAX_WHEEL_ACCEL: Limit =
        limit("robot.max_wheel_accel", 0.0, false, 1000.0, " rad/s^2");
    pub const ROBOT_WHEEL_TIME_CONSTANT: Limit =
        limit("robot.wheel_time_constant", 0.0, true, 10.0, " s");
    /// A tick of a millisecond to a second.
    pub const EPISODE_DT: Limit = limit("episode.dt", 0.001, true, 1.0, " s");
    /// At most a day of simulated time.
    pub const EPISODE_MAX_SIM_SECONDS: Limit =
        limit("episode.max_sim_seconds", 0.0, false, 86_400.0, " s");
    /// Up to 5 m: a goal region larger than that is not a target.
    pub const GOAL_TOLERANCE: Limit = limit("goal.tolerance", 0.0, false, 5.0, " m");
    pub const PERSON_RADIUS: Limit = limit("person[].radius", 0.0, false, 2.0, " m");
    pub const PERSON_SPEED: Limit = limit("person[].speed", 0.0, true, 3.0, " m/s");

    /// Whether `value` is finite and within the range.
    pub fn contains(&self, value: f32) -> bool {
        value.is_finite()
            && value <= self.max
            && (value > self.min || (self.min_inclusive && value == self.min))
    }

    /// `Ok` if [`contains`](Self::contains), else the error naming the field and the range.
    pub fn check(&self, value: f32) -> Result<(), LimitError> {
        if self.contains(value) {
            Ok(())
        } else {
            Err(self.error(value))
        }
    }

    fn error(&self, value: f32) -> LimitError {
        LimitError {
            field: self.field,
            min: self.min,
            min_inclusive: self.min_inclusive,
            max: self.max,
            unit: self.unit,
            value,
        }
    }
}

/// The most ticks an episode may last (`max_sim_seconds / dt`): every accepted scenario
/// ends, in a bounded time.
pub const MAX_EPISODE_TICKS: u64 = 10_000_000;

/// Checks a LIDAR's parameters (and that the minimum range is below the maximum).
pub fn check_lidar(l: &LidarParams) -> Result<(), LimitError> {
    Limit::LIDAR_RANGE_MIN.check(l.range_min)?;
    Limit::LIDAR_RANGE_MAX.check(l.range_max)?;
    Limit::LIDAR_NOISE_STD.check(l.noise_std)?;
    if l.range_max <= l.range_min {
        return Err(LimitError {
            // above the minimum range
            min: l.range_min,
            ..Limit::LIDAR_RANGE_MAX.error(l.range_max)
        });
    }
    Ok(())
}

/// Checks a robot's parameters.
pub fn check_robot(r: &RobotParams) -> Result<(), LimitError> {
    Limit::ROBOT_LENGTH.check(r.length)?;
    Limit::ROBOT_WIDTH.check(r.width)?;
    Limit::ROBOT_PAYLOAD_KG.check(r.payload_kg)?;
    Limit::ROBOT_SLIP_STD.check(r.slip_std)?;
    Limit::ROBOT_MAX_WHEEL_SPEED.check(r.max_wheel_speed)?;
    Limit::ROBOT_MAX_WHEEL_ACCEL.check(r.max_wheel_accel)?;
    Limit::ROBOT_WHEEL_TIME_CONSTANT.check(r.wheel_time_constant)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_pass_and_edges_are_where_they_say() {
        assert!(check_lidar(&LidarParams::default()).is_ok());
        assert!(check_robot(&RobotParams::default()).is_ok());
        let l = Limit::EPISODE_DT;
        assert!(l.contains(0.001) && l.contains(1.0) && !l.contains(1.0001));
        assert!(!l.contains(0.0009) && !l.contains(f32::NAN));
        let r = Limit::LIDAR_RANGE_MAX;
        assert!(!r.contains(0.0) && r.contains(1000.0) && !r.contains(f32::INFINITY));
        let inverted = LidarParams {
            range_min: 5.0,
            range_max: 4.0,
            ..LidarParams::default()
        };
        let e = check_lidar(&inverted).unwrap_err().to_string();
        assert!(
            e.contains("lidar.range_max must be from 5 (exclusive)"),
            "{e}"
        );
    }
}

//! The 360-beam 2-D LIDAR (an RPLIDAR-A2-class unit), ray-cast with parry2d.
//!
//! Conventions (the same in the `LaserScan` sample): beam `i` points at
//! `ANGLE_MIN + i * ANGLE_INCREMENT` in the robot frame (x forward, y left, CCW
//! positive), so beam 180 looks straight ahead and beam 270 to the left. A range is the
//! distance from the robot's centre; Gaussian noise of `noise_std` is added to every hit.
//! **No return** (nothing within `range_max`) is `f32::INFINITY`. A hit the noise would
//! put below `range_min` reads `range_min`, one it would push past `range_max` reads
//! `range_max`.
//!
//! ```
//! use sim::lidar::{beam_angle, SCAN_BEAMS};
//! assert_eq!(SCAN_BEAMS, 360);
//! assert!(beam_angle(180).abs() < 1e-6);
//! assert!((beam_angle(270) - std::f32::consts::FRAC_PI_2).abs() < 1e-5);
//! ```

use std::f32::consts::{PI, TAU};

/// Beams per scan: the sample contract's (`shared_types::SCAN_BEAMS`, the length of a
/// `LaserScan`'s ranges), so the simulated LIDAR and the wire format cannot disagree.
pub use shared_types::SCAN_BEAMS;
/// Angle of beam 0 in the robot frame, radians.
pub const ANGLE_MIN: f32 = -PI;
/// Angle between consecutive beams, radians.
pub const ANGLE_INCREMENT: f32 = TAU / SCAN_BEAMS as f32;

/// Sensor parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LidarParams {
    pub range_min: f32,
    pub range_max: f32,
    /// Standard deviation of the range noise, metres.
    pub noise_std: f32,
}

impl Default for LidarParams {
    fn default() -> Self {
        Self {
            range_min: 0.15,
            range_max: 12.0,
            noise_std: 0.01,
        }
    }
}

/// The angle of beam `i` in the robot frame.
pub fn beam_angle(i: usize) -> f32 {
    ANGLE_MIN + i as f32 * ANGLE_INCREMENT
}

/// Unit direction of every beam in the robot frame, computed once.
pub fn beam_directions() -> [(f32, f32); SCAN_BEAMS] {
    let mut d = [(0.0, 0.0); SCAN_BEAMS];
    for (i, slot) in d.iter_mut().enumerate() {
        let (s, c) = beam_angle(i).sin_cos();
        *slot = (c, s);
    }
    d
}

impl LidarParams {
    /// The reading reported for a true distance `truth` (`None`: nothing hit) and noise `n ~ N(0,1)`.
    pub fn reading(&self, truth: Option<f32>, n: f32) -> f32 {
        match truth {
            Some(t) if t <= self.range_max => {
                (t + n * self.noise_std).clamp(self.range_min, self.range_max)
            }
            _ => f32::INFINITY,
        }
    }

    /// A range as a consumer should use it: any value a broken or hostile publisher
    /// might send becomes a number in `[range_min, range_max]`. No-return (+inf) and
    /// anything beyond range reads as `range_max`; NaN, negative or below-minimum
    /// readings read as `range_min` (unknown is treated as close: the safe side).
    pub fn sanitize(&self, r: f32) -> f32 {
        if r.is_nan() || r < self.range_min {
            self.range_min
        } else if r > self.range_max {
            self.range_max
        } else {
            r
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readings_follow_the_convention() {
        let p = LidarParams::default();
        assert_eq!(p.reading(None, 0.0), f32::INFINITY);
        assert_eq!(p.reading(Some(13.0), 0.0), f32::INFINITY);
        assert_eq!(p.reading(Some(0.1), 0.0), p.range_min);
        assert_eq!(p.reading(Some(11.999), 10.0), p.range_max);
        assert!((p.reading(Some(2.0), 1.0) - 2.01).abs() < 1e-6);
    }

    #[test]
    fn sanitize_maps_every_float_into_range() {
        let p = LidarParams::default();
        for r in [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -1.0,
            0.0,
            1e30,
            5.0,
            f32::MIN_POSITIVE,
        ] {
            let s = p.sanitize(r);
            assert!(s >= p.range_min && s <= p.range_max, "{r} -> {s}");
        }
        assert_eq!(p.sanitize(5.0), 5.0);
    }
}

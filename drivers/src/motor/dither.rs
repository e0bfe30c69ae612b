//! Wheel speeds in rad/s to the integer ticks per PID frame that `m` takes.
//!
//! The firmware's speed target is a whole number of encoder ticks per PID frame; with
//! 1200 ticks per revolution at 30 Hz one tick per frame is 2π / 1200 × 30 ≈ 0.157 rad/s,
//! so rounding each frame's speed on its own would make every speed below 0.08 rad/s
//! zero and quantise the rest in 0.157 rad/s steps. [`TickDither`] instead carries each
//! wheel's rounding remainder into the next frame (first-order sigma-delta), so the mean
//! over many frames is the speed asked for, within one tick over the whole run.
//!
//! ```
//! use floe_devices::motor::TickDither;
//!
//! let mut dither = TickDither::new(1200, 30.0);
//! // 0.05 rad/s is a third of a tick per frame: one tick every three frames.
//! let ticks: Vec<i32> = (0..6).map(|_| dither.next_frame(0.05, 0.0).0).collect();
//! assert_eq!(ticks.iter().sum::<i32>(), 2);
//! ```

use core::f64::consts::TAU;

/// Converts wheel speeds to ticks per frame, carrying the fractional remainder.
#[derive(Clone, Debug, PartialEq)]
pub struct TickDither {
    ticks_per_rad_frame: f64,
    left_remainder: f64,
    right_remainder: f64,
}

impl TickDither {
    /// For an encoder of `ticks_per_rev` ticks per wheel revolution and a PID at
    /// `pid_rate_hz` frames per second (the firmware's `PID_RATE`, 30).
    ///
    /// A zero or non-finite rate gives a dither that always answers 0 (no frames, no
    /// motion) rather than a division by zero.
    pub fn new(ticks_per_rev: u32, pid_rate_hz: f64) -> Self {
        let ticks_per_rad_frame = f64::from(ticks_per_rev) / TAU / pid_rate_hz;
        Self {
            ticks_per_rad_frame: if ticks_per_rad_frame.is_finite() {
                ticks_per_rad_frame
            } else {
                0.0
            },
            left_remainder: 0.0,
            right_remainder: 0.0,
        }
    }

    /// Ticks per frame for one wheel speed of 1 rad/s.
    pub fn ticks_per_rad_frame(&self) -> f64 {
        self.ticks_per_rad_frame
    }

    /// The `m` arguments for this frame, for wheel speeds in rad/s.
    ///
    /// A non-finite speed gives 0 for that wheel and drops its remainder.
    pub fn next_frame(&mut self, left_rad_s: f64, right_rad_s: f64) -> (i32, i32) {
        let k = self.ticks_per_rad_frame;
        (
            Self::step(&mut self.left_remainder, left_rad_s * k),
            Self::step(&mut self.right_remainder, right_rad_s * k),
        )
    }

    /// Drops the carried remainders (after a stop, so an old fraction does not leak into
    /// the next motion).
    pub fn reset(&mut self) {
        self.left_remainder = 0.0;
        self.right_remainder = 0.0;
    }

    fn step(remainder: &mut f64, ticks: f64) -> i32 {
        let wanted = ticks + *remainder;
        if !wanted.is_finite() {
            *remainder = 0.0;
            return 0;
        }
        let limit = f64::from(i32::MAX);
        let rounded = wanted.round();
        let sent = rounded.clamp(-limit, limit);
        // After saturation the remainder would grow without bound: drop it, so that a
        // speed back in range is followed at once.
        *remainder = if sent == rounded { wanted - sent } else { 0.0 };
        sent as i32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RAD_PER_TICK_FRAME: f64 = TAU / 1200.0 * 30.0;

    fn mean_speed(dither: &mut TickDither, left: f64, right: f64, frames: usize) -> (f64, f64) {
        let (mut sum_l, mut sum_r) = (0i64, 0i64);
        for _ in 0..frames {
            let (l, r) = dither.next_frame(left, right);
            sum_l += i64::from(l);
            sum_r += i64::from(r);
        }
        let to_speed = |sum: i64| sum as f64 / frames as f64 * RAD_PER_TICK_FRAME;
        (to_speed(sum_l), to_speed(sum_r))
    }

    #[test]
    fn one_tick_per_frame_is_about_0_157_rad_s() {
        let dither = TickDither::new(1200, 30.0);
        assert!((1.0 / dither.ticks_per_rad_frame() - 0.157).abs() < 0.001);
        assert!((RAD_PER_TICK_FRAME - 0.15708).abs() < 1e-4);
    }

    #[test]
    fn the_mean_speed_is_the_speed_asked_for() {
        for speed in [0.01, 0.05, 0.1, 0.2345, 1.0, 3.3, -0.07, -2.5] {
            let mut dither = TickDither::new(1200, 30.0);
            let frames = 3000;
            let (l, r) = mean_speed(&mut dither, speed, -speed, frames);
            // Within one tick over the whole run.
            let tolerance = RAD_PER_TICK_FRAME / frames as f64;
            assert!((l - speed).abs() <= tolerance, "{speed}: mean {l}");
            assert!((r + speed).abs() <= tolerance, "{speed}: mean {r}");
        }
    }

    #[test]
    fn each_frame_is_within_one_tick_of_the_exact_value() {
        let mut dither = TickDither::new(1200, 30.0);
        for i in 0..500 {
            let speed = (i as f64 * 0.1).sin() * 2.0;
            let exact = speed * dither.ticks_per_rad_frame();
            let (l, _) = dither.next_frame(speed, 0.0);
            assert!((f64::from(l) - exact).abs() <= 1.0, "frame {i}");
        }
    }

    #[test]
    fn reset_drops_the_remainder() {
        let mut dither = TickDither::new(1200, 30.0);
        let _ = dither.next_frame(0.07, 0.07);
        dither.reset();
        assert_eq!(dither, TickDither::new(1200, 30.0));
    }

    #[test]
    fn bad_input_gives_zero_not_a_panic() {
        let mut dither = TickDither::new(1200, 30.0);
        assert_eq!(dither.next_frame(f64::NAN, f64::INFINITY), (0, 0));
        assert_eq!(dither.next_frame(1e300, -1e300), (i32::MAX, -i32::MAX));
        // Back in range at once: no wound-up remainder.
        assert_eq!(dither.next_frame(0.0, 0.0), (0, 0));
        let mut dead = TickDither::new(1200, 0.0);
        assert_eq!(dead.next_frame(1.0, 1.0), (0, 0));
    }
}

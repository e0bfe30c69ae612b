//! One revolution of samples, and floe's 360 beams made from it.
//!
//! A [`Revolution`] holds the samples from one start flag up to (not including) the next;
//! it is complete only when that next start flag arrives, so half a revolution never
//! becomes a scan. Its capacity ([`REVOLUTION_CAPACITY`]) covers express mode (about 400
//! samples at 10 Hz) with room for slow spins; extra samples are counted and dropped.
//!
//! floe's scan is 360 beams, beam `i` at floe angle `-180 deg + i deg`, counter-clockwise
//! (REP 103). The device reports clockwise angles, so a sample at device angle `a` (after
//! [`BeamConfig::flip`], which mirrors it to `-a`) lies at floe angle `mount_yaw - a`.
//!
//! The fill rule ([`fill_beams`]): with `n` samples in the revolution the mean spacing is
//! `360/n` degrees; every sample covers the beams whose centre lies within
//! `max(0.5, 180/n)` degrees of it (so it always covers the beam it falls into), and each
//! beam takes the range of its nearest covering sample. A sample below
//! [`BeamConfig::min_quality`], with distance 0, or outside
//! `[range_min_m, range_max_m]` is "no return" and still wins the beams it is nearest to
//! (the device looked there and saw nothing): those beams are `f32::INFINITY`, as are
//! beams no sample covers. At the A2's 200 samples per revolution every beam is covered
//! (half spacing 0.9 deg); gaps from lost nodes leave uncovered beams.
//!
//! ```
//! use floe_devices::rplidar::protocol::Sample;
//! use floe_devices::rplidar::revolution::{fill_beams, BeamConfig, Revolution};
//!
//! let mut rev = Revolution::new();
//! for k in 0..200 {
//!     let s = Sample { angle_deg: k as f32 * 1.8, distance_mm: 2000.0, quality: 40, start: k == 0 };
//!     rev.push(s);
//! }
//! let mut beams = [0.0f32; 360];
//! let fill = fill_beams(&rev, &BeamConfig::default(), &mut beams);
//! assert_eq!((fill.covered, fill.returns), (360, 360));
//! assert!(beams.iter().all(|&r| (r - 2.0).abs() < 1e-6));
//! ```

use super::protocol::Sample;

/// Samples a [`Revolution`] holds.
pub const REVOLUTION_CAPACITY: usize = 1024;
/// floe's beams per scan.
pub const BEAMS: usize = 360;

/// The samples of one revolution, in arrival order.
#[derive(Clone, Debug)]
pub struct Revolution {
    samples: [Sample; REVOLUTION_CAPACITY],
    len: usize,
    dropped: u32,
}

impl Default for Revolution {
    fn default() -> Self {
        Revolution::new()
    }
}

impl Revolution {
    /// An empty revolution.
    pub fn new() -> Revolution {
        Revolution {
            samples: [Sample::default(); REVOLUTION_CAPACITY],
            len: 0,
            dropped: 0,
        }
    }

    /// Empties it.
    pub fn clear(&mut self) {
        self.len = 0;
        self.dropped = 0;
    }

    /// Appends a sample; `false` (and counted) when full.
    pub fn push(&mut self, s: Sample) -> bool {
        match self.samples.get_mut(self.len) {
            Some(slot) => {
                *slot = s;
                self.len += 1;
                true
            }
            None => {
                self.dropped = self.dropped.saturating_add(1);
                false
            }
        }
    }

    /// The samples.
    pub fn samples(&self) -> &[Sample] {
        self.samples.get(..self.len).unwrap_or(&[])
    }

    /// Number of samples held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds no sample.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Samples dropped because it was full.
    pub fn dropped(&self) -> u32 {
        self.dropped
    }
}

/// How device samples become floe beams.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeamConfig {
    /// Yaw of the device's 0 degree direction in the robot frame (radians, CCW).
    pub mount_yaw_rad: f32,
    /// The device is mounted upside down: its angles are mirrored.
    pub flip: bool,
    /// Samples below this quality are no return.
    pub min_quality: u8,
    /// Shorter ranges are no return (metres).
    pub range_min_m: f32,
    /// Longer ranges are no return (metres).
    pub range_max_m: f32,
}

impl Default for BeamConfig {
    /// Mounted straight, quality at least 1, the A2M8's 0.15 to 12 m.
    fn default() -> Self {
        BeamConfig {
            mount_yaw_rad: 0.0,
            flip: false,
            min_quality: 1,
            range_min_m: 0.15,
            range_max_m: 12.0,
        }
    }
}

/// How many beams [`fill_beams`] set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BeamFill {
    /// Beams some sample covered (finite or no return).
    pub covered: usize,
    /// Beams with a finite range.
    pub returns: usize,
}

/// floe angle in degrees, [-180, 180), of a device angle.
pub fn floe_angle_deg(device_deg: f32, cfg: &BeamConfig) -> f32 {
    let a = if cfg.flip { -device_deg } else { device_deg };
    wrap_deg(cfg.mount_yaw_rad.to_degrees() - a)
}

/// Wraps degrees into [-180, 180).
pub fn wrap_deg(a: f32) -> f32 {
    let w = (a + 180.0).rem_euclid(360.0) - 180.0;
    // rem_euclid can round up to exactly 360 for tiny negative inputs.
    if w >= 180.0 { w - 360.0 } else { w }
}

/// The beam index nearest a floe angle (degrees).
pub fn beam_of(floe_deg: f32) -> usize {
    let i = (wrap_deg(floe_deg) + 180.0).round() as i64;
    i.rem_euclid(BEAMS as i64) as usize
}

/// Fills `beams` from `rev` (see the module doc for the rule); returns what was filled.
pub fn fill_beams(rev: &Revolution, cfg: &BeamConfig, beams: &mut [f32; BEAMS]) -> BeamFill {
    beams.fill(f32::INFINITY);
    let n = rev.len();
    if n == 0 {
        return BeamFill {
            covered: 0,
            returns: 0,
        };
    }
    // A little slack so that a beam exactly half a spacing from two samples is covered.
    let reach = (180.0 / n as f32).max(0.5) + 1e-3;
    let mut best = [f32::INFINITY; BEAMS];
    for s in rev.samples() {
        if !s.angle_deg.is_finite() {
            continue;
        }
        let theta = floe_angle_deg(s.angle_deg, cfg);
        let m = s.distance_mm / 1000.0;
        let valid = s.quality >= cfg.min_quality
            && s.distance_mm > 0.0
            && m >= cfg.range_min_m
            && m <= cfg.range_max_m;
        let range = if valid { m } else { f32::INFINITY };
        let centre = theta + 180.0;
        let lo = (centre - reach).ceil() as i64;
        let hi = (centre + reach).floor() as i64;
        for k in lo..=hi {
            let idx = k.rem_euclid(BEAMS as i64) as usize;
            let d = (centre - k as f32).abs();
            if let (Some(b), Some(r)) = (best.get_mut(idx), beams.get_mut(idx))
                && d < *b
            {
                *b = d;
                *r = range;
            }
        }
    }
    BeamFill {
        covered: best.iter().filter(|d| d.is_finite()).count(),
        returns: beams.iter().filter(|r| r.is_finite()).count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rev_of(n: usize, range_mm: impl Fn(f32) -> f32) -> Revolution {
        let mut rev = Revolution::new();
        for k in 0..n {
            let a = k as f32 * 360.0 / n as f32;
            rev.push(Sample {
                angle_deg: a,
                distance_mm: range_mm(a),
                quality: 30,
                start: k == 0,
            });
        }
        rev
    }

    #[test]
    fn a_wall_at_200_samples_fills_every_beam() {
        // Offset the sample grid by a third of a degree so that samples are not on beams.
        let mut rev = Revolution::new();
        for k in 0..200 {
            let a = (k as f32 * 1.8 + 0.33) % 360.0;
            rev.push(Sample {
                angle_deg: a,
                distance_mm: 3000.0,
                quality: 15,
                start: k == 0,
            });
        }
        let mut beams = [0.0; BEAMS];
        let fill = fill_beams(&rev, &BeamConfig::default(), &mut beams);
        assert_eq!(
            fill,
            BeamFill {
                covered: 360,
                returns: 360
            }
        );
        for i in (0..360).step_by(15) {
            assert!((beams[i] - 3.0).abs() < 1e-6, "beam {i}: {}", beams[i]);
        }
    }

    #[test]
    fn angles_map_counter_clockwise_with_mount_and_flip() {
        let cfg = BeamConfig::default();
        // Device 90 deg clockwise is floe -90 deg: beam 90.
        assert_eq!(beam_of(floe_angle_deg(90.0, &cfg)), 90);
        assert_eq!(beam_of(floe_angle_deg(0.0, &cfg)), 180);
        assert_eq!(beam_of(floe_angle_deg(180.0, &cfg)), 0);
        let flipped = BeamConfig { flip: true, ..cfg };
        assert_eq!(beam_of(floe_angle_deg(90.0, &flipped)), 270);
        let mounted = BeamConfig {
            mount_yaw_rad: std::f32::consts::FRAC_PI_2,
            ..cfg
        };
        assert_eq!(beam_of(floe_angle_deg(0.0, &mounted)), 270);
        assert_eq!(beam_of(179.6), 0);
        assert_eq!(
            (wrap_deg(180.0), wrap_deg(-180.0), wrap_deg(540.5)),
            (-180.0, -180.0, -179.5)
        );
    }

    #[test]
    fn nearest_sample_wins_and_bad_samples_are_no_return() {
        // Device 0-180 deg at 2 m, 180-360 deg at 20 m (beyond range).
        let rev = rev_of(360, |a| if a < 180.0 { 2000.0 } else { 20_000.0 });
        let mut beams = [0.0; BEAMS];
        let fill = fill_beams(&rev, &BeamConfig::default(), &mut beams);
        assert_eq!(fill.covered, 360);
        assert_eq!(fill.returns, 180);
        // Device 90 deg -> floe -90 -> beam 90: 2 m. Device 270 -> beam 270: no return.
        assert_eq!(beams[90], 2.0);
        assert_eq!(beams[270], f32::INFINITY);

        // Samples every 1.8 deg; beam 179 (floe -1 deg, device 1 deg) is nearest a
        // low-quality sample added there, and only that beam is.
        let mut rev = rev_of(200, |_| 1000.0);
        rev.push(Sample {
            angle_deg: 1.0,
            distance_mm: 1000.0,
            quality: 5,
            start: false,
        });
        let cfg = BeamConfig {
            min_quality: 10,
            ..BeamConfig::default()
        };
        let fill = fill_beams(&rev, &cfg, &mut beams);
        assert_eq!(
            fill,
            BeamFill {
                covered: 360,
                returns: 359
            }
        );
        assert_eq!(beams[179], f32::INFINITY);
        assert_eq!((beams[178], beams[180]), (1.0, 1.0));
    }

    #[test]
    fn sparse_revolutions_leave_gaps_and_capacity_is_bounded() {
        let mut rev = Revolution::new();
        rev.push(Sample {
            angle_deg: 0.0,
            distance_mm: 1000.0,
            quality: 10,
            start: true,
        });
        rev.push(Sample {
            angle_deg: 90.0,
            distance_mm: 0.0,
            quality: 10,
            start: false,
        });
        let mut beams = [0.0; BEAMS];
        // Two samples: reach 90 deg each.
        let fill = fill_beams(&rev, &BeamConfig::default(), &mut beams);
        // Sample 0 (floe 0) covers beams 90..=270, the no-return one (floe -90) 0..=180;
        // beams nearer floe -90 than floe 0 are no return, the tie at 135 keeps the first.
        assert_eq!(
            fill,
            BeamFill {
                covered: 271,
                returns: 136
            }
        );
        let mut empty = Revolution::new();
        assert_eq!(
            fill_beams(&empty, &BeamConfig::default(), &mut beams).covered,
            0
        );
        for _ in 0..REVOLUTION_CAPACITY + 5 {
            empty.push(Sample::default());
        }
        assert_eq!((empty.len(), empty.dropped()), (REVOLUTION_CAPACITY, 5));
        empty.clear();
        assert!(empty.is_empty());
    }
}

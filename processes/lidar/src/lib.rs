//! `floe-lidar`'s logic: an RPLIDAR revolution becomes one [`LaserScan`] in floe's frame,
//! stamped on the host's monotonic clock; the driver's start sequence; the back-off between
//! attempts; and the run's report.
//!
//! The process (`main.rs`) opens the serial port, runs [`start_device`] (stop, health,
//! info, motor, scan), then turns every complete revolution into a scan with
//! [`ScanWriter::write`] and publishes it. Anything that goes wrong with the device (a
//! health error, a port that vanishes, silence, garbage) ends the attempt with one line;
//! the next attempt comes after a [`floe_runtime::Backoff`] delay, and the process keeps
//! running.
//!
//! # Stamps
//! The protocol carries no time. A scan's stamp is the host's monotonic clock just after the
//! read that delivered the byte completing the revolution, minus the wire time of the frame
//! that carried it (a 5-byte node, or in express mode an 84-byte capsule plus the capsule
//! of samples that is decoded one capsule late), so it is the time of the revolution's
//! last sample to within the port's latency. The revolution itself spans the 0.1 s before
//! that at 10 Hz: a scan is not an instant, and SLAM-lite takes the pose at the stamp.
//!
//! ```
//! use floe_devices::rplidar::{BeamConfig, Revolution, RevolutionEnd, Sample, ScanMode};
//! use floe_lidar::ScanWriter;
//! use shared_types::LaserScan;
//!
//! let mut rev = Revolution::new();
//! for k in 0..200 {
//!     rev.push(Sample { angle_deg: k as f32 * 1.8, distance_mm: 2000.0, quality: 40, start: k == 0 });
//! }
//! let end = RevolutionEnd { last_byte_ns: 1_000_000_000, samples: 200, dropped: 0, skipped_revolutions: 0 };
//! let writer = ScanWriter::new(BeamConfig::default(), 115_200, ScanMode::Standard);
//! let mut scan = LaserScan::default();
//! let fill = writer.write(&rev, &end, &mut scan);
//! assert_eq!(fill.returns, 360);
//! assert_eq!(scan.header.stamp_ns, 1_000_000_000 - 434_027); // 50 bits at 115200 baud
//! assert_eq!(scan.header.origin_stamp_ns, scan.header.stamp_ns);
//! ```

use floe_devices::rplidar::protocol::{CAPSULE_LEN, NODE_LEN};
use floe_devices::rplidar::{
    BeamConfig, BeamFill, DeviceInfo, Dtr, Health, Lidar, LidarError, Revolution, RevolutionEnd,
    ScanMode, fill_beams,
};
use shared_types::{Header, LaserScan};
use sim::lidar::{ANGLE_INCREMENT, ANGLE_MIN};

/// Turns revolutions into scans.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanWriter {
    beams: BeamConfig,
    /// Nanoseconds from the last sample of a revolution to the last byte that completed it.
    delay_ns: u64,
}

impl ScanWriter {
    /// Scans of a device mounted and filtered as `beams` say, on a port at `baud`, in `mode`.
    pub fn new(beams: BeamConfig, baud: u32, mode: ScanMode) -> Self {
        let bits = |bytes: usize| bytes as u64 * 10 * 1_000_000_000 / u64::from(baud.max(1));
        let delay_ns = match mode {
            ScanMode::Standard => bits(NODE_LEN),
            // a capsule's samples are decoded when the next capsule arrives
            ScanMode::Express => bits(2 * CAPSULE_LEN),
        };
        Self { beams, delay_ns }
    }

    /// Writes the scan of `rev` into `scan` (header, geometry, ranges); returns how many
    /// beams were covered and how many have a return.
    pub fn write(&self, rev: &Revolution, end: &RevolutionEnd, scan: &mut LaserScan) -> BeamFill {
        let stamp = end.last_byte_ns.saturating_sub(self.delay_ns);
        scan.header = Header::at(stamp);
        scan.angle_min = ANGLE_MIN;
        scan.angle_increment = ANGLE_INCREMENT;
        scan.range_min = self.beams.range_min_m;
        scan.range_max = self.beams.range_max_m;
        fill_beams(rev, &self.beams, &mut scan.ranges)
    }
}

/// Fewest samples a revolution must have to become a scan (an A2 at 15 Hz in standard
/// mode gives about 130).
pub const MIN_REVOLUTION_SAMPLES: usize = 50;

/// Widest gap between neighbouring samples a revolution may have, degrees.
pub const MAX_REVOLUTION_GAP_DEG: f32 = 30.0;

/// Whether a revolution looks like one turn of the device: enough samples, spread round
/// the circle. A node has only two check bits, so garbage (a wrong baud rate) passes them
/// now and then, start flags included: without this, two lucky nodes would make a scan
/// whose 360 beams the fill rule stretches them over.
pub fn plausible_revolution(rev: &Revolution) -> bool {
    let samples = rev.samples();
    if samples.len() < MIN_REVOLUTION_SAMPLES {
        return false;
    }
    let mut angles = [0.0f32; floe_devices::rplidar::revolution::REVOLUTION_CAPACITY];
    let n = samples.len().min(angles.len());
    for (a, s) in angles.iter_mut().zip(samples) {
        *a = if s.angle_deg.is_finite() {
            s.angle_deg.rem_euclid(360.0)
        } else {
            f32::NAN
        };
    }
    let angles = &mut angles[..n];
    if angles.iter().any(|a| a.is_nan()) {
        return false;
    }
    angles.sort_unstable_by(|a, b| a.total_cmp(b));
    let wrap = angles[0] + 360.0 - angles[n - 1];
    let widest = angles.windows(2).map(|w| w[1] - w[0]).fold(wrap, f32::max);
    widest <= MAX_REVOLUTION_GAP_DEG
}

/// What a started device said about itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Started {
    pub info: DeviceInfo,
    /// `Health::Warning` is reported and scanned through; an error never gets here.
    pub health: Health,
    /// The motor is driven by PWM (accessory board) rather than DTR.
    pub pwm_motor: bool,
}

/// Why a start failed.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The device reports a health error: it was reset, the next attempt starts again.
    #[error("the lidar reports a health error (code 0x{0:04X}); it was reset")]
    HealthError(u16),
    /// The device did not answer as it should.
    #[error(transparent)]
    Device(#[from] LidarError),
}

/// The start sequence: stop whatever runs, health (an error -> reset, [`StartError`]),
/// info, motor on (PWM if the accessory board says so, else DTR), scan in `mode`.
pub fn start_device<P: std::io::Read + std::io::Write + Dtr>(
    lidar: &mut Lidar<P>,
    mode: ScanMode,
) -> Result<Started, StartError> {
    lidar.stop()?;
    let health = lidar.health()?;
    if let Health::Error(code) = health {
        lidar.reset()?;
        return Err(StartError::HealthError(code));
    }
    let info = lidar.info()?;
    let pwm_motor = lidar.accessory_board_pwm()?;
    lidar.start_motor()?;
    lidar.start_scan(mode)?;
    Ok(Started {
        info,
        health,
        pwm_motor,
    })
}

/// Beams filled per revolution: the fewest and the sum (for the mean).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct FillStats {
    pub revolutions: u64,
    pub min_covered: usize,
    pub min_returns: usize,
    pub sum_covered: u64,
    pub sum_returns: u64,
    /// Revolutions in which every one of the policy's 24 beams (every 15th) had a return.
    pub all_policy_beams: u64,
}

impl FillStats {
    /// Counts one revolution's fill and its scan.
    pub fn record(&mut self, fill: BeamFill, ranges: &[f32]) {
        if self.revolutions == 0 {
            self.min_covered = fill.covered;
            self.min_returns = fill.returns;
        }
        self.revolutions += 1;
        self.min_covered = self.min_covered.min(fill.covered);
        self.min_returns = self.min_returns.min(fill.returns);
        self.sum_covered += fill.covered as u64;
        self.sum_returns += fill.returns as u64;
        if ranges.iter().step_by(15).all(|r| r.is_finite()) {
            self.all_policy_beams += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use floe_devices::rplidar::{EmulatedConfig, EmulatedLidar, Sample};

    #[test]
    fn only_whole_turns_are_revolutions() {
        let rev = |n: usize, step: f32| {
            let mut r = Revolution::new();
            for k in 0..n {
                r.push(Sample {
                    angle_deg: k as f32 * step,
                    distance_mm: 1000.0,
                    quality: 40,
                    start: k == 0,
                });
            }
            r
        };
        assert!(plausible_revolution(&rev(200, 1.8)));
        assert!(!plausible_revolution(&rev(2, 1.8)), "two lucky nodes");
        assert!(!plausible_revolution(&rev(100, 1.8)), "half a turn");
        assert!(plausible_revolution(&rev(60, 6.0)));
        let mut nan = rev(200, 1.8);
        nan.push(Sample {
            angle_deg: f32::NAN,
            distance_mm: 1.0,
            quality: 1,
            start: false,
        });
        assert!(!plausible_revolution(&nan));
    }

    #[test]
    fn a_revolution_becomes_a_scan_in_floes_frame() {
        // one return straight ahead of the device (device angle 0) at 1.5 m, the rest far
        let mut rev = Revolution::new();
        for k in 0..200 {
            let d = if k == 0 { 1500.0 } else { 0.0 };
            rev.push(Sample {
                angle_deg: k as f32 * 1.8,
                distance_mm: d,
                quality: 40,
                start: k == 0,
            });
        }
        let end = RevolutionEnd {
            last_byte_ns: 50_000_000,
            samples: 200,
            dropped: 0,
            skipped_revolutions: 0,
        };
        let w = ScanWriter::new(BeamConfig::default(), 256_000, ScanMode::Express);
        let mut scan = LaserScan::default();
        let fill = w.write(&rev, &end, &mut scan);
        assert_eq!(fill.covered, 360);
        // floe's beam 180 is straight ahead (angle 0)
        assert_eq!(scan.ranges[180], 1.5);
        assert!(scan.ranges[90].is_infinite() && scan.ranges[270].is_infinite());
        assert_eq!(
            scan.header.stamp_ns,
            50_000_000 - 2 * 84 * 10 * 1_000_000_000 / 256_000
        );
        let mut stats = FillStats::default();
        stats.record(fill, &scan.ranges);
        assert_eq!(
            (stats.min_returns, stats.all_policy_beams),
            (fill.returns, 0)
        );
        let _ = EmulatedLidar::new(EmulatedConfig::default());
    }
}

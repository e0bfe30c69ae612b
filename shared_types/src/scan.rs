//! [`LaserScan`]: one 360-beam revolution of the 2D LIDAR.
//!
//! Beam `i` points at `angle_min + i * angle_increment` radians in the robot frame
//! (REP 103: x forward, y left, counter-clockwise positive). A beam without a return carries
//! [`NO_RETURN`] (`f32::INFINITY`). Consumers must not trust the numbers blindly: a broken
//! publisher may send NaN, negative or huge ranges, so read beams through
//! [`LaserScan::range()`], which only yields finite ranges inside `[range_min, range_max]`.
//!
//! ```
//! use shared_types::{LaserScan, NO_RETURN, SCAN_BEAMS};
//!
//! let mut scan = LaserScan::default();
//! scan.angle_min = 0.0;
//! scan.angle_increment = core::f32::consts::TAU / SCAN_BEAMS as f32;
//! scan.range_min = 0.15;
//! scan.range_max = 12.0;
//! scan.ranges.fill(NO_RETURN);
//! scan.ranges[90] = 2.5; // something 2.5 m to the left
//! scan.ranges[91] = f32::NAN; // garbage from a broken driver
//!
//! assert_eq!(scan.range(90), Some(2.5));
//! assert_eq!(scan.range(0), None); // no return
//! assert_eq!(scan.range(91), None); // garbage is ignored
//! assert!((scan.beam_angle(90) - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
//! ```

#[cfg(feature = "wire")]
use crate::wire;
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

use crate::header::Header;

/// Number of beams in a [`LaserScan`].
pub const SCAN_BEAMS: usize = 360;

/// The range of a beam that saw nothing within `range_max`.
pub const NO_RETURN: f32 = f32::INFINITY;

/// One LIDAR revolution, published by `floe-sim` on [`Topic::Scan`](crate::Topic::Scan).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::LaserScan::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct LaserScan {
    /// Common header; `origin_stamp_ns == stamp_ns` for a scan.
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// Angle of beam 0 in the robot frame, radians (CCW positive, 0 = forward).
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub angle_min: f32,
    /// Angle between two consecutive beams, radians.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub angle_increment: f32,
    /// Shortest range the sensor can measure, metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub range_min: f32,
    /// Longest range the sensor can measure, metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub range_max: f32,
    /// Measured ranges in metres; [`NO_RETURN`] (`f32::INFINITY`) where no echo came back.
    #[cfg_attr(
        feature = "wire",
        serde(with = "crate::wire::ranges"),
        schemars(schema_with = "crate::wire::ranges::schema::<SCAN_BEAMS>")
    )]
    pub ranges: [f32; SCAN_BEAMS],
}

const _: () = assert!(size_of::<LaserScan>() == 1480 && align_of::<LaserScan>() == 8);

impl Default for LaserScan {
    /// All zero (as written by [`LoanedSample::zeroed()`](crate::LoanedSample::zeroed)).
    fn default() -> Self {
        Self {
            header: Header::default(),
            angle_min: 0.0,
            angle_increment: 0.0,
            range_min: 0.0,
            range_max: 0.0,
            ranges: [0.0; SCAN_BEAMS],
        }
    }
}

impl LaserScan {
    /// Angle of beam `i` in the robot frame, radians.
    pub fn beam_angle(&self, i: usize) -> f32 {
        self.angle_min + i as f32 * self.angle_increment
    }

    /// The range of beam `i` if it is a plausible measurement: finite and inside
    /// `[range_min, range_max]`. `None` for no-returns, NaN, negative or out-of-range values
    /// and for `i >= SCAN_BEAMS`.
    pub fn range(&self, i: usize) -> Option<f32> {
        let r = *self.ranges.get(i)?;
        (r.is_finite() && r >= self.range_min && r <= self.range_max).then_some(r)
    }
}

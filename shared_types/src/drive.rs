//! The wheel interface: encoder [`WheelTicks`] from the (simulated) base, [`WheelCommand`]s from
//! `floe-drive`, and the latching [`EStop`].
//!
//! ```
//! use shared_types::{EStop, Header, TICKS_PER_REV, WheelCommand, WheelTicks};
//!
//! let ticks = WheelTicks { header: Header::at(0), left_ticks: 600, right_ticks: -1200, ..Default::default() };
//! assert_eq!(ticks.left_ticks as f64 / TICKS_PER_REV as f64, 0.5); // half a revolution
//!
//! let stop = EStop::engage(Header::at(1));
//! assert!(stop.is_engaged());
//!
//! let mut cmd = WheelCommand::default();
//! cmd.flags |= WheelCommand::ESTOP_LATCHED;
//! assert!(cmd.estop_latched() && !cmd.watchdog_stop());
//! ```

#[cfg(feature = "wire")]
use crate::wire;
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

use crate::header::Header;

/// Encoder ticks per wheel revolution.
pub const TICKS_PER_REV: i64 = 1200;

/// Cumulative encoder counts of both wheels (forward rotation counts up), on
/// [`Topic::WheelTicks`](crate::Topic::WheelTicks). Cumulative, so a lost sample loses no
/// distance.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::WheelTicks::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct WheelTicks {
    /// Common header.
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// Left wheel, ticks since start ([`TICKS_PER_REV`] per revolution).
    pub left_ticks: i64,
    /// Right wheel, ticks since start.
    pub right_ticks: i64,
    /// The simulator's tick that produced these counts: with `dt_s`, the active clock
    /// (simulated time `tick * dt_s`) that `floe-drive`'s watchdog runs on.
    pub tick: u64,
    /// The control period, seconds (the drive's limiter steps by exactly this in lockstep).
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub dt_s: f32,
    /// The episode these counts belong to (a new episode re-initialises odometry).
    pub episode: u32,
}

const _: () = assert!(size_of::<WheelTicks>() == 56 && align_of::<WheelTicks>() == 8);

/// Wheel speed set-points after `floe-drive`'s speed and acceleration limits, on
/// [`Topic::WheelCommand`](crate::Topic::WheelCommand).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::WheelCommand::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct WheelCommand {
    /// Common header (origin: the scan behind the action that led to this command).
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// Left wheel angular velocity, rad/s (positive drives forward).
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub left_rad_s: f32,
    /// Right wheel angular velocity, rad/s (positive drives forward).
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub right_rad_s: f32,
    /// [`WheelCommand::WATCHDOG_STOP`] | [`WheelCommand::ESTOP_LATCHED`].
    pub flags: u32,
    /// Always 0.
    #[cfg_attr(feature = "wire", serde(skip))]
    pub _pad: u32,
}

const _: () = assert!(size_of::<WheelCommand>() == 40 && align_of::<WheelCommand>() == 8);

impl WheelCommand {
    /// Flag bit 0: no fresh action within the watchdog timeout, the wheels ramp to zero.
    pub const WATCHDOG_STOP: u32 = 1 << 0;
    /// Flag bit 1: an e-stop is latched, the wheels are held at zero.
    pub const ESTOP_LATCHED: u32 = 1 << 1;

    /// Whether the watchdog stop is active.
    pub fn watchdog_stop(&self) -> bool {
        self.flags & Self::WATCHDOG_STOP != 0
    }

    /// Whether an e-stop is latched.
    pub fn estop_latched(&self) -> bool {
        self.flags & Self::ESTOP_LATCHED != 0
    }
}

/// Emergency stop request on [`Topic::EStop`](crate::Topic::EStop): `engaged == 1` latches the
/// stop, `engaged == 0` releases it. Any value other than 0 is treated as engaged.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::EStop::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct EStop {
    /// Common header.
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// 1 latches the e-stop, 0 releases it.
    pub engaged: u32,
    /// Always 0.
    #[cfg_attr(feature = "wire", serde(skip))]
    pub _pad: u32,
}

const _: () = assert!(size_of::<EStop>() == 32 && align_of::<EStop>() == 8);

impl EStop {
    /// A request that latches the e-stop.
    pub const fn engage(header: Header) -> Self {
        Self {
            header,
            engaged: 1,
            _pad: 0,
        }
    }

    /// A request that releases the e-stop.
    pub const fn release(header: Header) -> Self {
        Self {
            header,
            engaged: 0,
            _pad: 0,
        }
    }

    /// Whether this request engages the e-stop (fail-safe: anything but 0 does).
    pub const fn is_engaged(&self) -> bool {
        self.engaged != 0
    }
}

//! The ROSArduinoBridge motor-controller protocol that ros2_control's
//! `diffdrive_arduino` speaks, both ends: [`Controller`] for the host, and
//! [`EmulatedController`] (the firmware's command handling, integer PID and 2 s
//! auto-stop) for tests and the emulated robot.
//!
//! - [`protocol`]: command formatting and reply parsing (fixed buffers).
//! - [`lines`]: reply lines with a length cap and resync.
//! - [`command_parser`]: the firmware's byte-by-byte command parser.
//! - [`dither`]: wheel speeds in rad/s to integer ticks per PID frame, remainder carried.
//! - [`controller`]: the host side over any `Read + Write` port.
//! - [`device`]: the emulated controller.
//!
//! ```
//! use floe_devices::motor::{EmulatedController, EmulatedParams};
//!
//! let mut device = EmulatedController::new(EmulatedParams::default());
//! let mut reply = Vec::new();
//! device.set_encoder_counts(1200, -600);
//! device.feed(b"e\r", 0.0, &mut reply).unwrap();
//! assert_eq!(reply, b"1200 -600\r\n");
//! ```

pub mod command_parser;
pub mod controller;
pub mod device;
pub mod dither;
pub mod escape;
pub mod lines;
pub mod protocol;

#[cfg(test)]
mod proptests;
#[cfg(test)]
mod pty_tests;

pub use controller::{Controller, ControllerStats, EncoderCounts, MotorError, MotorPort};
pub use device::{
    DeviceStats, EmulatedController, EmulatedParams, MAX_PWM, Pwm, pwm_to_wheel_speed,
};
pub use dither::TickDither;
pub use protocol::{Command, PidGains, Reply, ReplyError};

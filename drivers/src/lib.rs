//! floe's device protocols, both ends of each wire: the host side that floe's drivers
//! (`floe-lidar`, `floe-drive --motors serial:...`) speak, and the device side that the
//! emulated robot speaks over pseudo-terminals for tests and demos.
//!
//! - [`rplidar`]: Slamtec RPLIDAR A2 (requests, response descriptors, standard scan nodes,
//!   express scan capsules, a revolution turned into floe's 360 beams).
//! - [`motor`]: the ROSArduinoBridge ASCII protocol of `diffdrive_arduino` (encoders, speed
//!   targets per PID frame, raw PWM, the firmware's 2 s auto-stop).
//! - [`serial`]: opening a serial port, and pseudo-terminal pairs for emulated devices.
//!
//! Nothing here trusts the other end: every byte stream, reply and timeout is bad input
//! that gives an error value, never a panic.

pub mod motor;
pub mod rplidar;
pub mod serial;

//! The Slamtec RPLIDAR A2 serial protocol, host side and emulated device side.
//!
//! - [`protocol`]: constants, request encoding, descriptors, reply payloads, nodes,
//!   capsules.
//! - [`decode`]: the streaming decoder (bytes in any chunking, events out, resync,
//!   counters).
//! - [`revolution`]: a revolution of samples and floe's 360 beams made from it.
//! - [`driver`]: [`driver::Lidar`], the host side over a port.
//! - [`device`]: [`device::EmulatedLidar`], the device side for tests and the emulator.
//!
//! ```
//! use floe_devices::rplidar::{protocol::Request, Decoder};
//! assert_eq!(Request::Stop.encode().as_bytes(), &[0xA5, 0x25]);
//! assert!(!Decoder::new().is_scanning());
//! ```

pub mod decode;
pub mod device;
pub mod driver;
pub mod protocol;
pub mod revolution;

pub use decode::{Counters, Decoder, Event};
pub use device::{EmulatedConfig, EmulatedLidar};
pub use driver::{Dtr, Lidar, LidarConfig, LidarError, RevolutionEnd, ScanMode};
pub use protocol::{DeviceInfo, Health, Sample};
pub use revolution::{BeamConfig, BeamFill, Revolution, fill_beams};

#[cfg(test)]
mod proptests;
#[cfg(test)]
mod pty_tests;

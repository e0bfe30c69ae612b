//! Serial ports: opening a real one (8N1, no flow control), and pseudo-terminal pairs
//! through which an emulated device looks like one.
//!
//! ```
//! use std::io::{Read, Write};
//! use std::time::Duration;
//!
//! let mut pty = floe_devices::serial::pty_pair()?;
//! let mut host = floe_devices::serial::open(&pty.slave_path, 115_200, Duration::from_millis(500))?;
//! pty.master.write_all(b"hi")?;
//! let mut buf = [0u8; 2];
//! host.read_exact(&mut buf)?;
//! assert_eq!(&buf, b"hi");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::io;
use std::time::Duration;

use serialport::{DataBits, FlowControl, Parity, SerialPort, StopBits, TTYPort};

use crate::rplidar::driver::Dtr;

/// Opening a port or creating a pty failed.
#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    /// The port would not open or configure.
    #[error("opening serial port {path} at {baud} baud failed: {source}")]
    Open {
        /// The device path.
        path: String,
        /// The baud rate asked for.
        baud: u32,
        /// Why.
        source: serialport::Error,
    },
    /// `posix_openpt` and friends failed.
    #[error("creating a pseudo-terminal pair failed: {0}")]
    Pty(serialport::Error),
    /// The pty's slave has no path.
    #[error("the pseudo-terminal's slave side has no device path")]
    PtyName,
}

/// Opens `path` at `baud`, 8N1, no flow control, reads timing out after `read_timeout`.
pub fn open(path: &str, baud: u32, read_timeout: Duration) -> Result<TTYPort, SerialError> {
    serialport::new(path, baud)
        .data_bits(DataBits::Eight)
        .parity(Parity::None)
        .stop_bits(StopBits::One)
        .flow_control(FlowControl::None)
        .timeout(read_timeout)
        .open_native()
        .map_err(|source| SerialError::Open {
            path: path.to_string(),
            baud,
            source,
        })
}

/// A pseudo-terminal pair: the emulated device uses `master`; a host opens `slave_path`
/// (or uses `slave`, which keeps the pty alive while the host re-opens it).
pub struct PtyPair {
    /// The device end.
    pub master: TTYPort,
    /// The host end, already open.
    pub slave: TTYPort,
    /// The host end's device path (e.g. `/dev/pts/3`).
    pub slave_path: String,
}

/// Creates a pseudo-terminal pair (raw mode; reads time out after 100 ms by default,
/// change with `serialport::SerialPort::set_timeout`).
pub fn pty_pair() -> Result<PtyPair, SerialError> {
    let (master, slave) = TTYPort::pair().map_err(SerialError::Pty)?;
    let slave_path = slave.name().ok_or(SerialError::PtyName)?;
    Ok(PtyPair {
        master,
        slave,
        slave_path,
    })
}

impl Dtr for TTYPort {
    /// Fails with ENOTTY on a pty.
    fn set_dtr(&mut self, level: bool) -> io::Result<()> {
        self.write_data_terminal_ready(level)
            .map_err(io::Error::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};

    #[test]
    fn open_names_the_path() {
        let e = open("/dev/floe-no-such-port", 115_200, Duration::from_millis(10)).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("/dev/floe-no-such-port") && text.contains("115200"),
            "{text}"
        );
    }

    #[test]
    fn pty_pair_carries_bytes_both_ways_and_has_no_dtr() {
        let mut p = pty_pair().unwrap();
        assert!(p.slave_path.starts_with("/dev/"));
        p.slave.write_all(&[0xA5, 0x25]).unwrap();
        let mut b = [0u8; 2];
        p.master.read_exact(&mut b).unwrap();
        assert_eq!(b, [0xA5, 0x25]);
        p.master.write_all(&[0x00, 0xFF]).unwrap();
        p.slave.read_exact(&mut b).unwrap();
        assert_eq!(b, [0x00, 0xFF]);
        assert!(p.slave.set_dtr(true).is_err());
        p.slave.set_timeout(Duration::from_millis(5)).unwrap();
        let e = p.slave.read(&mut b).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::TimedOut);
    }
}

//! The RPLIDAR serial protocol's wire formats: request encoding and parsing, response
//! descriptors, the single-reply payloads (info, health, sample rate, accessory-board
//! flag), standard scan nodes and express scan capsules.
//!
//! Requests are `A5 cmd` or, when `cmd & 0x80` is set, `A5 cmd size payload checksum`
//! with the checksum the XOR of every byte before it (the `A5` included). Replies start
//! with a 7-byte descriptor `A5 5A len(u32 LE: low 30 bits length, high 2 bits send
//! mode) type`.
//!
//! ```
//! use floe_devices::rplidar::protocol::{Request, Descriptor, SendMode, answer};
//!
//! assert_eq!(Request::GetHealth.encode().as_bytes(), &[0xA5, 0x52]);
//! // SET_MOTOR_PWM 660: A5 F0 02 94 02 checksum
//! let pwm = Request::SetMotorPwm(660).encode();
//! assert_eq!(pwm.as_bytes(), &[0xA5, 0xF0, 0x02, 0x94, 0x02, 0xA5 ^ 0xF0 ^ 0x02 ^ 0x94 ^ 0x02]);
//!
//! let d = Descriptor { len: 5, mode: SendMode::Multiple, data_type: answer::MEASUREMENT };
//! assert_eq!(Descriptor::parse(&d.encode()), Some(d));
//! ```

use std::fmt;

/// First byte of every request.
pub const REQUEST_SYNC: u8 = 0xA5;
/// The two first bytes of every response descriptor.
pub const DESCRIPTOR_SYNC: [u8; 2] = [0xA5, 0x5A];
/// A response descriptor's size in bytes.
pub const DESCRIPTOR_LEN: usize = 7;
/// A standard scan node's size in bytes.
pub const NODE_LEN: usize = 5;
/// An express scan capsule's size in bytes.
pub const CAPSULE_LEN: usize = 84;
/// Samples in one express capsule (16 cabins of two).
pub const CAPSULE_SAMPLES: usize = 32;
/// The longest request this crate encodes (`A5 cmd size` + 5 payload bytes + checksum).
pub const MAX_ENCODED_REQUEST: usize = 9;
/// Command bit saying a size, payload and checksum follow.
pub const CMD_HAS_PAYLOAD: u8 = 0x80;
/// One full turn in q6 fixed point (degrees * 64).
pub const ANGLE_360_Q6: u32 = 360 << 6;
/// The PWM the SDK uses to start the A2's motor through the accessory board.
pub const DEFAULT_MOTOR_PWM: u16 = 660;
/// Accessory-board flag bit: the motor speed is set by `SET_MOTOR_PWM` (else by DTR).
pub const ACC_BOARD_MOTOR_PWM: u32 = 0x1;

/// Command bytes (`sl_lidar_cmd.h`).
pub mod cmd {
    /// Stop scanning (no reply).
    pub const STOP: u8 = 0x25;
    /// Reboot the core (no reply; the firmware prints a text banner).
    pub const RESET: u8 = 0x40;
    /// Standard scan (reply: multiple MEASUREMENT nodes).
    pub const SCAN: u8 = 0x20;
    /// Express scan (payload: working mode + 4 reserved bytes).
    pub const EXPRESS_SCAN: u8 = 0x82;
    /// Device info.
    pub const GET_INFO: u8 = 0x50;
    /// Device health.
    pub const GET_HEALTH: u8 = 0x52;
    /// Sample durations of the scan modes.
    pub const GET_SAMPLERATE: u8 = 0x59;
    /// Accessory-board flags (payload: u32 reserved).
    pub const GET_ACC_BOARD_FLAG: u8 = 0xFF;
    /// Motor PWM through the accessory board (payload: u16 LE).
    pub const SET_MOTOR_PWM: u8 = 0xF0;
}

/// Response descriptor data types (`sl_lidar_protocol.h` / `sl_lidar_cmd.h`).
pub mod answer {
    /// Device info, 20 bytes.
    pub const INFO: u8 = 0x04;
    /// Device health, 3 bytes.
    pub const HEALTH: u8 = 0x06;
    /// Sample rate, 4 bytes.
    pub const SAMPLERATE: u8 = 0x15;
    /// Standard scan nodes, 5 bytes each.
    pub const MEASUREMENT: u8 = 0x81;
    /// Express scan capsules, 84 bytes each.
    pub const MEASUREMENT_CAPSULED: u8 = 0x82;
    /// Accessory-board flags, 4 bytes.
    pub const ACC_BOARD_FLAG: u8 = 0xFF;
}

/// Payload lengths of the single replies.
pub mod reply_len {
    /// [`super::DeviceInfo`].
    pub const INFO: u32 = 20;
    /// [`super::Health`].
    pub const HEALTH: u32 = 3;
    /// [`super::SampleRate`].
    pub const SAMPLERATE: u32 = 4;
    /// The accessory-board flag word.
    pub const ACC_BOARD_FLAG: u32 = 4;
}

/// A request the host sends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Request {
    /// `STOP`.
    Stop,
    /// `RESET`.
    Reset,
    /// `SCAN` (standard mode).
    Scan,
    /// `EXPRESS_SCAN` in working mode 0 (legacy express).
    ExpressScan,
    /// `GET_INFO`.
    GetInfo,
    /// `GET_HEALTH`.
    GetHealth,
    /// `GET_SAMPLERATE`.
    GetSampleRate,
    /// `GET_ACC_BOARD_FLAG`.
    GetAccBoardFlag,
    /// `SET_MOTOR_PWM` with the PWM value (0 stops the motor).
    SetMotorPwm(u16),
}

/// An encoded request in a fixed buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EncodedRequest {
    buf: [u8; MAX_ENCODED_REQUEST],
    len: usize,
}

impl EncodedRequest {
    /// The bytes to write.
    pub fn as_bytes(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }
}

impl Request {
    /// The command byte.
    pub fn command(&self) -> u8 {
        match self {
            Request::Stop => cmd::STOP,
            Request::Reset => cmd::RESET,
            Request::Scan => cmd::SCAN,
            Request::ExpressScan => cmd::EXPRESS_SCAN,
            Request::GetInfo => cmd::GET_INFO,
            Request::GetHealth => cmd::GET_HEALTH,
            Request::GetSampleRate => cmd::GET_SAMPLERATE,
            Request::GetAccBoardFlag => cmd::GET_ACC_BOARD_FLAG,
            Request::SetMotorPwm(_) => cmd::SET_MOTOR_PWM,
        }
    }

    /// Encodes the request (sync, command, and for payload commands size, payload, XOR
    /// checksum).
    pub fn encode(&self) -> EncodedRequest {
        let mut payload = [0u8; 5];
        let payload_len = match self {
            // Working mode 0 and four reserved zero bytes.
            Request::ExpressScan => 5,
            // A reserved u32.
            Request::GetAccBoardFlag => 4,
            Request::SetMotorPwm(pwm) => {
                payload[..2].copy_from_slice(&pwm.to_le_bytes());
                2
            }
            _ => 0,
        };
        let mut buf = [0u8; MAX_ENCODED_REQUEST];
        buf[0] = REQUEST_SYNC;
        buf[1] = self.command();
        if payload_len == 0 {
            return EncodedRequest { buf, len: 2 };
        }
        buf[2] = payload_len as u8;
        buf[3..3 + payload_len].copy_from_slice(&payload[..payload_len]);
        let end = 3 + payload_len;
        buf[end] = buf[..end].iter().fold(0, |a, b| a ^ b);
        EncodedRequest { buf, len: end + 1 }
    }
}

/// How a reply's payload repeats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SendMode {
    /// One payload of `len` bytes.
    Single,
    /// Payloads of `len` bytes until the host stops the device.
    Multiple,
    /// The reserved modes 2 and 3.
    Reserved(u8),
}

/// A response descriptor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Descriptor {
    /// Payload length (30 bits).
    pub len: u32,
    /// Send mode (2 bits).
    pub mode: SendMode,
    /// Data type (see [`answer`]).
    pub data_type: u8,
}

impl Descriptor {
    /// Parses 7 bytes; `None` unless they start with `A5 5A`.
    pub fn parse(b: &[u8; DESCRIPTOR_LEN]) -> Option<Descriptor> {
        if b[..2] != DESCRIPTOR_SYNC {
            return None;
        }
        let word = u32::from_le_bytes([b[2], b[3], b[4], b[5]]);
        let mode = match word >> 30 {
            0 => SendMode::Single,
            1 => SendMode::Multiple,
            m => SendMode::Reserved(m as u8),
        };
        Some(Descriptor {
            len: word & 0x3FFF_FFFF,
            mode,
            data_type: b[6],
        })
    }

    /// Encodes the descriptor (a length above 30 bits is truncated to 30 bits).
    pub fn encode(&self) -> [u8; DESCRIPTOR_LEN] {
        let mode: u32 = match self.mode {
            SendMode::Single => 0,
            SendMode::Multiple => 1,
            SendMode::Reserved(m) => u32::from(m & 3),
        };
        let word = (self.len & 0x3FFF_FFFF) | (mode << 30);
        let w = word.to_le_bytes();
        [0xA5, 0x5A, w[0], w[1], w[2], w[3], self.data_type]
    }
}

impl fmt::Display for Descriptor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "type 0x{:02X}, {:?}, {} bytes",
            self.data_type, self.mode, self.len
        )
    }
}

/// A reply payload that does not parse.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    /// The payload is shorter or longer than the reply needs.
    #[error("{what} payload is {got} bytes, expected {expected}")]
    Length {
        /// Which reply.
        what: &'static str,
        /// Bytes received.
        got: usize,
        /// Bytes expected.
        expected: usize,
    },
    /// A health status other than 0, 1, 2.
    #[error("health status {0} is none of 0 (good), 1 (warning), 2 (error)")]
    HealthStatus(u8),
}

fn exact<const N: usize>(what: &'static str, p: &[u8]) -> Result<[u8; N], ProtocolError> {
    <[u8; N]>::try_from(p).map_err(|_| ProtocolError::Length {
        what,
        got: p.len(),
        expected: N,
    })
}

/// `GET_INFO`'s reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceInfo {
    /// Model id (high nibble: series, 2 = A2; low nibble: sub-model).
    pub model: u8,
    /// Firmware minor version.
    pub firmware_minor: u8,
    /// Firmware major version.
    pub firmware_major: u8,
    /// Hardware revision.
    pub hardware: u8,
    /// Serial number.
    pub serial: [u8; 16],
}

impl DeviceInfo {
    /// Parses the 20-byte payload.
    pub fn parse(p: &[u8]) -> Result<DeviceInfo, ProtocolError> {
        let b: [u8; 20] = exact("info", p)?;
        let mut serial = [0u8; 16];
        serial.copy_from_slice(&b[4..20]);
        Ok(DeviceInfo {
            model: b[0],
            firmware_minor: b[1],
            firmware_major: b[2],
            hardware: b[3],
            serial,
        })
    }

    /// The 20-byte payload.
    pub fn encode(&self) -> [u8; 20] {
        let mut b = [0u8; 20];
        b[0] = self.model;
        b[1] = self.firmware_minor;
        b[2] = self.firmware_major;
        b[3] = self.hardware;
        b[4..].copy_from_slice(&self.serial);
        b
    }
}

impl fmt::Display for DeviceInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "RPLIDAR model 0x{:02X} (A{}M{}), firmware {}.{:02}, hardware {}, serial ",
            self.model,
            self.model >> 4,
            self.model & 0xF,
            self.firmware_major,
            self.firmware_minor,
            self.hardware
        )?;
        for b in &self.serial {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

/// `GET_HEALTH`'s reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Health {
    /// Status 0.
    Good,
    /// Status 1 with the error code.
    Warning(u16),
    /// Status 2 with the error code: the device stops scanning (protection stop).
    Error(u16),
}

impl Health {
    /// Parses the 3-byte payload.
    pub fn parse(p: &[u8]) -> Result<Health, ProtocolError> {
        let b: [u8; 3] = exact("health", p)?;
        let code = u16::from_le_bytes([b[1], b[2]]);
        match b[0] {
            0 => Ok(Health::Good),
            1 => Ok(Health::Warning(code)),
            2 => Ok(Health::Error(code)),
            s => Err(ProtocolError::HealthStatus(s)),
        }
    }

    /// The 3-byte payload.
    pub fn encode(&self) -> [u8; 3] {
        let (s, c) = match *self {
            Health::Good => (0, 0u16),
            Health::Warning(c) => (1, c),
            Health::Error(c) => (2, c),
        };
        let c = c.to_le_bytes();
        [s, c[0], c[1]]
    }
}

impl fmt::Display for Health {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Health::Good => write!(f, "good"),
            Health::Warning(c) => write!(f, "warning (code 0x{c:04X})"),
            Health::Error(c) => write!(f, "error (code 0x{c:04X})"),
        }
    }
}

/// `GET_SAMPLERATE`'s reply: the time per sample of each mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SampleRate {
    /// Microseconds per standard-mode sample.
    pub standard_us: u16,
    /// Microseconds per express-mode sample.
    pub express_us: u16,
}

impl SampleRate {
    /// Parses the 4-byte payload.
    pub fn parse(p: &[u8]) -> Result<SampleRate, ProtocolError> {
        let b: [u8; 4] = exact("sample rate", p)?;
        Ok(SampleRate {
            standard_us: u16::from_le_bytes([b[0], b[1]]),
            express_us: u16::from_le_bytes([b[2], b[3]]),
        })
    }

    /// The 4-byte payload.
    pub fn encode(&self) -> [u8; 4] {
        let s = self.standard_us.to_le_bytes();
        let e = self.express_us.to_le_bytes();
        [s[0], s[1], e[0], e[1]]
    }
}

/// Parses the accessory-board flag word.
pub fn parse_acc_board_flag(p: &[u8]) -> Result<u32, ProtocolError> {
    exact::<4>("accessory-board flag", p).map(u32::from_le_bytes)
}

/// One measurement in the device's own terms.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Device angle in degrees, [0, 360), clockwise as the device reports it.
    pub angle_deg: f32,
    /// Distance in millimetres, 0 = no return.
    pub distance_mm: f32,
    /// Quality (6 bits in standard mode; express mode gives 47 for a return, else 0).
    pub quality: u8,
    /// First sample of a new revolution.
    pub start: bool,
}

/// A standard scan node in raw fixed point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Node {
    /// Quality, 6 bits.
    pub quality: u8,
    /// Start of a new revolution.
    pub start: bool,
    /// Angle in q6 degrees, 15 bits.
    pub angle_q6: u16,
    /// Distance in q2 millimetres, 0 = no return.
    pub distance_q2: u16,
}

impl Node {
    /// Parses 5 bytes; `None` when the start bit and its inverse agree or the check bit
    /// is clear.
    pub fn parse(b: &[u8; NODE_LEN]) -> Option<Node> {
        if !node_byte0_ok(b[0]) || !node_byte1_ok(b[1]) {
            return None;
        }
        Some(Node {
            quality: b[0] >> 2,
            start: b[0] & 1 == 1,
            angle_q6: u16::from_le_bytes([b[1], b[2]]) >> 1,
            distance_q2: u16::from_le_bytes([b[3], b[4]]),
        })
    }

    /// Encodes (quality above 6 bits and angle above 15 bits are truncated).
    pub fn encode(&self) -> [u8; NODE_LEN] {
        let s = u8::from(self.start);
        let a = ((self.angle_q6 << 1) | 1).to_le_bytes();
        let d = self.distance_q2.to_le_bytes();
        [
            (self.quality << 2) | ((s ^ 1) << 1) | s,
            a[0],
            a[1],
            d[0],
            d[1],
        ]
    }

    /// The node as a [`Sample`].
    pub fn sample(&self) -> Sample {
        Sample {
            angle_deg: f32::from(self.angle_q6) / 64.0,
            distance_mm: f32::from(self.distance_q2) / 4.0,
            quality: self.quality,
            start: self.start,
        }
    }
}

/// Byte 0 of a node: the start bit and its inverse differ.
pub fn node_byte0_ok(b: u8) -> bool {
    (b & 1) ^ ((b >> 1) & 1) == 1
}

/// Byte 1 of a node: the check bit is set.
pub fn node_byte1_ok(b: u8) -> bool {
    b & 1 == 1
}

/// One cabin of an express capsule: two distances whose low 2 bits carry the high bits of
/// the angle offsets, and the offsets' low nibbles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cabin {
    /// `distance_angle_1`, `distance_angle_2`: distance in mm << 2 | offset bits 4-5.
    pub distance_angle: [u16; 2],
    /// Offset low nibbles: sample 1 in bits 0-3, sample 2 in bits 4-7.
    pub offset_angles_q3: u8,
}

impl Cabin {
    /// A cabin from two distances (mm, clipped to 14 bits) and angle offsets (q3 degrees,
    /// 6 bits) that the host subtracts from the interpolated angle.
    pub fn new(distance_mm: [u16; 2], offset_q3: [u8; 2]) -> Cabin {
        let da = |i: usize| (distance_mm[i].min(0x3FFF) << 2) | u16::from((offset_q3[i] >> 4) & 3);
        Cabin {
            distance_angle: [da(0), da(1)],
            offset_angles_q3: (offset_q3[0] & 0xF) | ((offset_q3[1] & 0xF) << 4),
        }
    }

    /// Distance of sample `i` (0 or 1) in q2 mm, as the SDK reads it (low 2 bits cleared).
    pub fn distance_q2(&self, i: usize) -> u16 {
        self.distance_angle.get(i).map_or(0, |d| d & 0xFFFC)
    }

    /// Angle offset of sample `i` (0 or 1) in q3 degrees.
    pub fn offset_q3(&self, i: usize) -> u8 {
        let low = if i == 0 {
            self.offset_angles_q3 & 0xF
        } else {
            self.offset_angles_q3 >> 4
        };
        let high = self.distance_angle.get(i).map_or(0, |d| (d & 3) as u8);
        low | (high << 4)
    }
}

/// Why 84 bytes are not a capsule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CapsuleError {
    /// The high nibbles of bytes 0 and 1 are not 0xA and 0x5.
    Sync,
    /// The checksum nibbles do not match the XOR of bytes 2..84.
    Checksum,
}

/// An express scan capsule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Capsule {
    /// Angle of the capsule's first sample, q6 degrees (15 bits).
    pub start_angle_q6: u16,
    /// The first capsule after the scan started.
    pub start: bool,
    /// The 16 cabins.
    pub cabins: [Cabin; 16],
}

/// Byte 0 of a capsule: high nibble 0xA.
pub fn capsule_byte0_ok(b: u8) -> bool {
    b >> 4 == 0xA
}

/// Byte 1 of a capsule: high nibble 0x5.
pub fn capsule_byte1_ok(b: u8) -> bool {
    b >> 4 == 0x5
}

impl Capsule {
    /// Parses 84 bytes, checking the sync nibbles and the checksum.
    pub fn parse(b: &[u8; CAPSULE_LEN]) -> Result<Capsule, CapsuleError> {
        if !capsule_byte0_ok(b[0]) || !capsule_byte1_ok(b[1]) {
            return Err(CapsuleError::Sync);
        }
        let want = (b[0] & 0xF) | ((b[1] & 0xF) << 4);
        let got = b[2..].iter().fold(0u8, |a, x| a ^ x);
        if want != got {
            return Err(CapsuleError::Checksum);
        }
        let sa = u16::from_le_bytes([b[2], b[3]]);
        let mut cabins = [Cabin::default(); 16];
        for (cabin, c) in cabins.iter_mut().zip(b[4..].chunks_exact(5)) {
            if let [d1a, d1b, d2a, d2b, off] = *c {
                *cabin = Cabin {
                    distance_angle: [
                        u16::from_le_bytes([d1a, d1b]),
                        u16::from_le_bytes([d2a, d2b]),
                    ],
                    offset_angles_q3: off,
                };
            }
        }
        Ok(Capsule {
            start_angle_q6: sa & 0x7FFF,
            start: sa & 0x8000 != 0,
            cabins,
        })
    }

    /// Encodes the capsule with its sync nibbles and checksum.
    pub fn encode(&self) -> [u8; CAPSULE_LEN] {
        let mut b = [0u8; CAPSULE_LEN];
        let sa = (self.start_angle_q6 & 0x7FFF) | if self.start { 0x8000 } else { 0 };
        b[2..4].copy_from_slice(&sa.to_le_bytes());
        for (c, cabin) in b[4..].chunks_exact_mut(5).zip(&self.cabins) {
            c[..2].copy_from_slice(&cabin.distance_angle[0].to_le_bytes());
            c[2..4].copy_from_slice(&cabin.distance_angle[1].to_le_bytes());
            c[4] = cabin.offset_angles_q3;
        }
        let sum = b[2..].iter().fold(0u8, |a, x| a ^ x);
        b[0] = 0xA0 | (sum & 0xF);
        b[1] = 0x50 | (sum >> 4);
        b
    }

    /// The capsule's 32 samples, their angles interpolated from this capsule's start angle
    /// to `next_start_q6` (the next capsule's), minus each sample's offset, as the SDK's
    /// `_capsuleToNormal` does. A sample is a revolution start when its interpolated angle
    /// is the first at or past 0 degrees (the SDK flags the sample before it).
    pub fn samples(&self, next_start_q6: u16) -> [Sample; CAPSULE_SAMPLES] {
        let mut out = [Sample::default(); CAPSULE_SAMPLES];
        let full_q16: i64 = i64::from(ANGLE_360_Q6) << 10;
        let start_q16 = i64::from(self.start_angle_q6 % ANGLE_360_Q6 as u16) << 10;
        let next_q16 = i64::from(next_start_q6 % ANGLE_360_Q6 as u16) << 10;
        let mut diff = next_q16 - start_q16;
        if diff < 0 {
            diff += full_q16;
        }
        let inc = diff / CAPSULE_SAMPLES as i64;
        let mut cur = start_q16;
        for (k, s) in out.iter_mut().enumerate() {
            let cabin = self.cabins.get(k / 2).copied().unwrap_or_default();
            let off_q16 = i64::from(cabin.offset_q3(k % 2)) << 13;
            let angle_q16 = (cur - off_q16).rem_euclid(full_q16);
            let wrapped = cur % full_q16;
            let dist_q2 = cabin.distance_q2(k % 2);
            *s = Sample {
                angle_deg: (angle_q16 as f64 / 65536.0) as f32,
                distance_mm: f32::from(dist_q2) / 4.0,
                quality: if dist_q2 > 0 { 0x2F } else { 0 },
                start: inc > 0 && wrapped < inc,
            };
            cur += inc;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xor(b: &[u8]) -> u8 {
        b.iter().fold(0, |a, x| a ^ x)
    }

    #[test]
    fn requests_encode_as_the_sdk_does() {
        assert_eq!(Request::Stop.encode().as_bytes(), &[0xA5, 0x25]);
        assert_eq!(Request::Reset.encode().as_bytes(), &[0xA5, 0x40]);
        assert_eq!(Request::Scan.encode().as_bytes(), &[0xA5, 0x20]);
        assert_eq!(Request::GetInfo.encode().as_bytes(), &[0xA5, 0x50]);
        assert_eq!(Request::GetSampleRate.encode().as_bytes(), &[0xA5, 0x59]);
        let e = Request::ExpressScan.encode();
        assert_eq!(&e.as_bytes()[..8], &[0xA5, 0x82, 5, 0, 0, 0, 0, 0]);
        assert_eq!(e.as_bytes()[8], xor(&e.as_bytes()[..8]));
        let a = Request::GetAccBoardFlag.encode();
        assert_eq!(a.as_bytes().len(), 8);
        assert_eq!(
            xor(a.as_bytes()),
            0,
            "checksum makes the XOR of all bytes 0"
        );
        assert_eq!(xor(Request::SetMotorPwm(1023).encode().as_bytes()), 0);
    }

    #[test]
    fn descriptor_round_trip_and_rejects() {
        let d = Descriptor {
            len: 20,
            mode: SendMode::Single,
            data_type: answer::INFO,
        };
        assert_eq!(d.encode(), [0xA5, 0x5A, 20, 0, 0, 0, 0x04]);
        assert_eq!(Descriptor::parse(&d.encode()), Some(d));
        let m = Descriptor {
            len: 84,
            mode: SendMode::Multiple,
            data_type: 0x82,
        };
        assert_eq!(m.encode(), [0xA5, 0x5A, 84, 0, 0, 0x40, 0x82]);
        assert_eq!(Descriptor::parse(&[0xA5, 0x5B, 0, 0, 0, 0, 0]), None);
        let r = Descriptor::parse(&[0xA5, 0x5A, 1, 0, 0, 0xC0, 0]);
        assert_eq!(r.map(|d| d.mode), Some(SendMode::Reserved(3)));
    }

    #[test]
    fn payloads_round_trip_and_lengths_are_checked() {
        let info = DeviceInfo {
            model: 0x28,
            firmware_minor: 29,
            firmware_major: 1,
            hardware: 7,
            serial: [0xAB; 16],
        };
        assert_eq!(DeviceInfo::parse(&info.encode()), Ok(info));
        let text = info.to_string();
        assert!(text.contains("A2M8") && text.contains("1.29") && text.contains("hardware 7"));
        assert!(text.ends_with(&"AB".repeat(16)));
        assert!(matches!(
            DeviceInfo::parse(&[0; 19]),
            Err(ProtocolError::Length { got: 19, .. })
        ));
        for h in [Health::Good, Health::Warning(3), Health::Error(0x8001)] {
            assert_eq!(Health::parse(&h.encode()), Ok(h));
        }
        assert_eq!(
            Health::parse(&[3, 0, 0]),
            Err(ProtocolError::HealthStatus(3))
        );
        let r = SampleRate {
            standard_us: 500,
            express_us: 250,
        };
        assert_eq!(SampleRate::parse(&r.encode()), Ok(r));
        assert_eq!(parse_acc_board_flag(&[1, 0, 0, 0]), Ok(1));
        assert!(parse_acc_board_flag(&[1, 0, 0]).is_err());
    }

    #[test]
    fn nodes_round_trip_and_checks() {
        let n = Node {
            quality: 47,
            start: true,
            angle_q6: 359 * 64,
            distance_q2: 4000,
        };
        let b = n.encode();
        assert_eq!(Node::parse(&b), Some(n));
        let s = n.sample();
        assert_eq!(
            (s.angle_deg, s.distance_mm, s.quality, s.start),
            (359.0, 1000.0, 47, true)
        );
        let mut bad = b;
        bad[0] |= 3;
        assert_eq!(Node::parse(&bad), None);
        let mut bad = b;
        bad[1] &= !1;
        assert_eq!(Node::parse(&bad), None);
    }

    #[test]
    fn capsules_round_trip_checksum_and_interpolation() {
        let mut cabins = [Cabin::default(); 16];
        for (i, c) in cabins.iter_mut().enumerate() {
            *c = Cabin::new([i as u16 * 10 + 1, 0], [0, 0]);
        }
        let c = Capsule {
            start_angle_q6: 350 * 64,
            start: false,
            cabins,
        };
        let b = c.encode();
        assert_eq!(Capsule::parse(&b), Ok(c));
        let mut bad = b;
        bad[40] ^= 1;
        assert_eq!(Capsule::parse(&bad), Err(CapsuleError::Checksum));
        bad[0] = 0x10;
        assert_eq!(Capsule::parse(&bad), Err(CapsuleError::Sync));
        // 350 -> 14 degrees: 24 degrees over 32 samples, 0.75 each, wrapping at sample 14.
        let s = c.samples(14 * 64);
        assert!((s[1].angle_deg - 350.75).abs() < 1e-3);
        assert!((s[14].angle_deg - 0.5).abs() < 1e-3, "{}", s[14].angle_deg);
        let starts: Vec<usize> = (0..32).filter(|&k| s[k].start).collect();
        assert_eq!(starts, vec![14]);
        assert_eq!((s[2].distance_mm, s[2].quality), (11.0, 47));
        assert_eq!((s[3].distance_mm, s[3].quality), (0.0, 0));
        // An offset is subtracted from the interpolated angle.
        let mut o = c;
        o.cabins[0] = Cabin::new([5, 5], [8, 63]);
        assert_eq!(o.cabins[0].offset_q3(1), 63);
        let s = o.samples(14 * 64);
        assert!((s[0].angle_deg - 349.0).abs() < 1e-3);
        assert!((s[1].angle_deg - (350.75 - 63.0 / 8.0)).abs() < 1e-3);
    }
}

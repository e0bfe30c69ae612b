//! The ROSArduinoBridge wire format: commands the host sends, replies the firmware prints.
//!
//! Commands are one letter, up to two space-separated arguments and a `\r`
//! (`e\r`, `r\r`, `m 5 -5\r`, `o 120 120\r`, `u 20:12:0:50\r`). Replies are lines printed
//! with `Serial.println`, so they end in `\r\n`: `"L R"` (the two cumulative encoder
//! counts, signed decimal) for `e`, `"OK"` for the others, `"Invalid Command"` for
//! anything the firmware does not know.
//!
//! Formatting is into a fixed buffer ([`CommandBytes`], [`ReplyBytes`]); parsing a reply
//! line ([`parse_reply`]) is strict and gives a [`ReplyError`] that quotes the offending
//! bytes, escaped and truncated.
//!
//! ```
//! use floe_devices::motor::protocol::{parse_reply, Command, Reply, ReplyError};
//!
//! let cmd = Command::MotorSpeeds { left: 5, right: -3 };
//! assert_eq!(cmd.encode().as_bytes(), b"m 5 -3\r");
//!
//! assert_eq!(parse_reply(b"1200 -7\r"), Ok(Reply::Encoders { left: 1200, right: -7 }));
//! assert_eq!(parse_reply(b"OK\r"), Ok(Reply::Ok));
//! assert_eq!(parse_reply(b"Invalid Command\r"), Err(ReplyError::InvalidCommand));
//! let err = parse_reply(b"12x4 5").unwrap_err();
//! assert_eq!(err.to_string(), "left encoder count \"12x4\": byte 'x' is not a digit");
//! ```

use core::fmt::{self, Write as _};

use super::escape::EscapedBytes;

/// The line the firmware prints for a command it does not know.
pub const INVALID_COMMAND: &[u8] = b"Invalid Command";

/// The firmware's default serial speed (`BAUDRATE`).
pub const DEFAULT_BAUD: u32 = 57_600;

/// The PID gains of the firmware's integer PID (`u Kp:Kd:Ki:Ko`); the output change per
/// frame is `(Kp * error - Kd * d_input + ITerm) / Ko`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PidGains {
    /// Proportional gain (firmware default 20).
    pub kp: i32,
    /// Derivative gain, on the measured input (firmware default 12).
    pub kd: i32,
    /// Integral gain (firmware default 0).
    pub ki: i32,
    /// Output divisor (firmware default 50).
    pub ko: i32,
}

impl Default for PidGains {
    /// The firmware's defaults: Kp 20, Kd 12, Ki 0, Ko 50.
    fn default() -> Self {
        Self {
            kp: 20,
            kd: 12,
            ki: 0,
            ko: 50,
        }
    }
}

/// One command of the subset floe uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// `e`: read both encoders; the reply is `"L R"`.
    ReadEncoders,
    /// `r`: zero both encoders (and the PID state); the reply is `"OK"`.
    ResetEncoders,
    /// `m L R`: target encoder ticks per PID frame for each wheel; `m 0 0` stops.
    MotorSpeeds {
        /// Left wheel target, ticks per PID frame.
        left: i32,
        /// Right wheel target, ticks per PID frame.
        right: i32,
    },
    /// `o L R`: raw PWM for each motor, PID off.
    RawPwm {
        /// Left motor PWM (the firmware's motor driver clamps it to ±255).
        left: i32,
        /// Right motor PWM.
        right: i32,
    },
    /// `u Kp:Kd:Ki:Ko`: new PID gains.
    UpdatePid(PidGains),
}

impl Command {
    /// The command's letter on the wire.
    pub fn letter(&self) -> char {
        match self {
            Self::ReadEncoders => 'e',
            Self::ResetEncoders => 'r',
            Self::MotorSpeeds { .. } => 'm',
            Self::RawPwm { .. } => 'o',
            Self::UpdatePid(_) => 'u',
        }
    }

    /// The command's bytes, `\r` included.
    pub fn encode(&self) -> CommandBytes {
        let mut out = CommandBytes {
            bytes: FixedLine::new(),
        };
        // Cannot fail: the longest command (`u` with four i32::MIN) is 50 bytes.
        let _ = match *self {
            Self::ReadEncoders => out.bytes.write_str("e\r"),
            Self::ResetEncoders => out.bytes.write_str("r\r"),
            Self::MotorSpeeds { left, right } => write!(out.bytes, "m {left} {right}\r"),
            Self::RawPwm { left, right } => write!(out.bytes, "o {left} {right}\r"),
            Self::UpdatePid(PidGains { kp, kd, ki, ko }) => {
                write!(out.bytes, "u {kp}:{kd}:{ki}:{ko}\r")
            }
        };
        out
    }
}

/// A fixed-size byte line written with `core::fmt` (no allocation).
#[derive(Clone, Copy)]
struct FixedLine {
    buf: [u8; 64],
    len: usize,
}

impl FixedLine {
    const fn new() -> Self {
        Self {
            buf: [0; 64],
            len: 0,
        }
    }

    fn as_bytes(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }

    fn push_bytes(&mut self, bytes: &[u8]) -> fmt::Result {
        let slot = self
            .buf
            .get_mut(self.len..self.len + bytes.len())
            .ok_or(fmt::Error)?;
        slot.copy_from_slice(bytes);
        self.len += bytes.len();
        Ok(())
    }
}

impl fmt::Write for FixedLine {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.push_bytes(s.as_bytes())
    }
}

/// An encoded command, in a fixed buffer.
#[derive(Clone, Copy)]
pub struct CommandBytes {
    bytes: FixedLine,
}

impl CommandBytes {
    /// The bytes to write, ending in `\r`.
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.as_bytes()
    }
}

impl fmt::Debug for CommandBytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&EscapedBytes::new(self.as_bytes()), f)
    }
}

/// A reply the host understands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reply {
    /// `"L R"`: cumulative encoder counts since power-up or the last `r`.
    Encoders {
        /// Left encoder count.
        left: i64,
        /// Right encoder count.
        right: i64,
    },
    /// `"OK"`.
    Ok,
}

impl Reply {
    /// The reply as the firmware prints it (`Serial.println`: `\r\n` included).
    pub fn encode(&self) -> ReplyBytes {
        let mut out = ReplyBytes {
            bytes: FixedLine::new(),
        };
        // Cannot fail: the longest reply (two i64::MIN) is 42 bytes.
        let _ = match *self {
            Self::Encoders { left, right } => write!(out.bytes, "{left} {right}\r\n"),
            Self::Ok => out.bytes.write_str("OK\r\n"),
        };
        out
    }
}

impl fmt::Display for Reply {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Encoders { left, right } => write!(f, "encoder counts {left} {right}"),
            Self::Ok => f.write_str("OK"),
        }
    }
}

/// An encoded reply line, in a fixed buffer.
#[derive(Clone, Copy)]
pub struct ReplyBytes {
    bytes: FixedLine,
}

impl ReplyBytes {
    /// The `"Invalid Command\r\n"` line.
    pub fn invalid_command() -> Self {
        let mut out = Self {
            bytes: FixedLine::new(),
        };
        let _ = out.bytes.push_bytes(INVALID_COMMAND);
        let _ = out.bytes.push_bytes(b"\r\n");
        out
    }

    /// The bytes to write, ending in `\r\n`.
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.as_bytes()
    }

    /// The bytes, for fault injection that garbles them in place.
    pub(crate) fn as_mut_bytes(&mut self) -> &mut [u8] {
        let len = self.bytes.len;
        self.bytes.buf.get_mut(..len).unwrap_or(&mut [])
    }
}

impl fmt::Debug for ReplyBytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&EscapedBytes::new(self.as_bytes()), f)
    }
}

/// Which wheel a number belonged to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wheel {
    /// The left wheel (first number).
    Left,
    /// The right wheel (second number).
    Right,
}

impl fmt::Display for Wheel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Left => "left",
            Self::Right => "right",
        })
    }
}

/// What was wrong with a decimal number.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum NumberError {
    /// No digits at all.
    #[error("no digits")]
    Empty,
    /// A byte that is not a digit (nor a leading `-`).
    #[error("byte {} is not a digit", EscapedChar(*.0))]
    NotDigit(u8),
    /// More than fits in an i64.
    #[error("does not fit in 64 bits")]
    Overflow,
}

/// Quotes one byte as `'x'` / `'\x07'`.
struct EscapedChar(u8);

impl fmt::Display for EscapedChar {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "'{}'", self.0.escape_ascii())
    }
}

/// Why a reply line is not one the host understands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    /// An empty line.
    #[error("empty reply line")]
    Empty,
    /// The firmware said `Invalid Command`: it did not understand what we sent.
    #[error("the controller answered \"Invalid Command\"")]
    InvalidCommand,
    /// Neither `OK` nor two numbers.
    #[error("unrecognised reply {line}")]
    Unrecognised {
        /// The line, escaped and truncated.
        line: EscapedBytes,
    },
    /// Space-separated fields, but not two of them.
    #[error("encoder reply {line} has {fields} fields, not 2")]
    FieldCount {
        /// How many space-separated fields there were.
        fields: usize,
        /// The line, escaped and truncated.
        line: EscapedBytes,
    },
    /// An encoder count that is not a signed decimal i64.
    #[error("{wheel} encoder count {text}: {reason}")]
    BadCount {
        /// Which count.
        wheel: Wheel,
        /// The field, escaped and truncated.
        text: EscapedBytes,
        /// What was wrong with it.
        reason: NumberError,
    },
    /// A line longer than the reader's cap (the rest up to the next `\n` is skipped).
    #[error("reply line longer than {cap} bytes, starting {start}")]
    TooLong {
        /// The cap.
        cap: usize,
        /// The line's first bytes, escaped and truncated.
        start: EscapedBytes,
    },
    /// A well-formed reply of the wrong kind for the command (e.g. `OK` to `e`).
    #[error("expected {expected}, got {got}")]
    Mismatch {
        /// What the command should have got.
        expected: &'static str,
        /// What came.
        got: Reply,
    },
}

/// Parses one reply line (without its `\n`; one trailing `\r` is allowed and dropped).
///
/// Strict: `OK`, or exactly two signed decimal numbers separated by one space, as the
/// firmware prints them.
pub fn parse_reply(line: &[u8]) -> Result<Reply, ReplyError> {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    if line.is_empty() {
        return Err(ReplyError::Empty);
    }
    if line == b"OK" {
        return Ok(Reply::Ok);
    }
    if line == INVALID_COMMAND {
        return Err(ReplyError::InvalidCommand);
    }
    let fields = line.split(|&b| b == b' ').count();
    if fields == 1 {
        // A lone number is not an encoder reply either, but say it is unrecognised
        // rather than blaming a missing field, unless it looks like a count.
        if !line
            .first()
            .is_some_and(|b| b.is_ascii_digit() || *b == b'-')
        {
            return Err(ReplyError::Unrecognised {
                line: EscapedBytes::new(line),
            });
        }
    }
    if fields != 2 {
        return Err(ReplyError::FieldCount {
            fields,
            line: EscapedBytes::new(line),
        });
    }
    let mut parts = line.splitn(2, |&b| b == b' ');
    let left_text = parts.next().unwrap_or(&[]);
    let right_text = parts.next().unwrap_or(&[]);
    let count = |wheel, text: &[u8]| {
        parse_i64(text).map_err(|reason| ReplyError::BadCount {
            wheel,
            text: EscapedBytes::new(text),
            reason,
        })
    };
    Ok(Reply::Encoders {
        left: count(Wheel::Left, left_text)?,
        right: count(Wheel::Right, right_text)?,
    })
}

/// A strict signed decimal: an optional `-`, then one or more digits, nothing else.
fn parse_i64(text: &[u8]) -> Result<i64, NumberError> {
    let (negative, digits) = match text.strip_prefix(b"-") {
        Some(rest) => (true, rest),
        None => (false, text),
    };
    if digits.is_empty() {
        return Err(NumberError::Empty);
    }
    // Accumulate negatively so that i64::MIN parses.
    let mut value: i64 = 0;
    for &b in digits {
        if !b.is_ascii_digit() {
            return Err(NumberError::NotDigit(b));
        }
        let digit = i64::from(b - b'0');
        value = value
            .checked_mul(10)
            .and_then(|v| v.checked_sub(digit))
            .ok_or(NumberError::Overflow)?;
    }
    if negative {
        Ok(value)
    } else {
        value.checked_neg().ok_or(NumberError::Overflow)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_encode_as_the_firmware_expects() {
        assert_eq!(Command::ReadEncoders.encode().as_bytes(), b"e\r");
        assert_eq!(Command::ResetEncoders.encode().as_bytes(), b"r\r");
        assert_eq!(
            Command::MotorSpeeds { left: 0, right: 0 }
                .encode()
                .as_bytes(),
            b"m 0 0\r"
        );
        assert_eq!(
            Command::RawPwm {
                left: -255,
                right: 255
            }
            .encode()
            .as_bytes(),
            b"o -255 255\r"
        );
        assert_eq!(
            Command::UpdatePid(PidGains::default()).encode().as_bytes(),
            b"u 20:12:0:50\r"
        );
    }

    #[test]
    fn the_longest_command_fits() {
        let all_min = PidGains {
            kp: i32::MIN,
            kd: i32::MIN,
            ki: i32::MIN,
            ko: i32::MIN,
        };
        let bytes = Command::UpdatePid(all_min).encode();
        assert_eq!(
            bytes.as_bytes(),
            b"u -2147483648:-2147483648:-2147483648:-2147483648\r"
        );
    }

    #[test]
    fn replies_encode_as_serial_println() {
        assert_eq!(Reply::Ok.encode().as_bytes(), b"OK\r\n");
        let extreme = Reply::Encoders {
            left: i64::MIN,
            right: i64::MAX,
        };
        assert_eq!(
            extreme.encode().as_bytes(),
            b"-9223372036854775808 9223372036854775807\r\n"
        );
        assert_eq!(
            ReplyBytes::invalid_command().as_bytes(),
            b"Invalid Command\r\n"
        );
    }

    #[test]
    fn replies_round_trip() {
        for reply in [
            Reply::Ok,
            Reply::Encoders { left: 0, right: 0 },
            Reply::Encoders {
                left: -1,
                right: 123_456_789,
            },
            Reply::Encoders {
                left: i64::MIN,
                right: i64::MAX,
            },
        ] {
            let bytes = reply.encode();
            let line = bytes.as_bytes().strip_suffix(b"\n").unwrap_or(&[]);
            assert_eq!(parse_reply(line), Ok(reply));
        }
    }

    #[test]
    fn bad_replies_say_what_was_wrong() {
        assert_eq!(parse_reply(b""), Err(ReplyError::Empty));
        assert_eq!(parse_reply(b"\r"), Err(ReplyError::Empty));
        assert_eq!(
            parse_reply(b"Ok").map_err(|e| e.to_string()),
            Err("unrecognised reply \"Ok\"".into())
        );
        assert_eq!(
            parse_reply(b"1 2 3").map_err(|e| e.to_string()),
            Err("encoder reply \"1 2 3\" has 3 fields, not 2".into())
        );
        assert_eq!(
            parse_reply(b"12").map_err(|e| e.to_string()),
            Err("encoder reply \"12\" has 1 fields, not 2".into())
        );
        assert_eq!(
            parse_reply(b"1  2").map_err(|e| e.to_string()),
            Err("encoder reply \"1  2\" has 3 fields, not 2".into())
        );
        assert_eq!(
            parse_reply(b"- 2").map_err(|e| e.to_string()),
            Err("left encoder count \"-\": no digits".into())
        );
        assert_eq!(
            parse_reply(b"1 \x072").map_err(|e| e.to_string()),
            Err("right encoder count \"\\x072\": byte '\\x07' is not a digit".into())
        );
        assert_eq!(
            parse_reply(b"9223372036854775808 0").map_err(|e| e.to_string()),
            Err("left encoder count \"9223372036854775808\": does not fit in 64 bits".into())
        );
        assert_eq!(
            parse_reply(b"1 2\r\r").map_err(|e| e.to_string()),
            Err("right encoder count \"2\\r\": byte '\\r' is not a digit".into())
        );
    }

    #[test]
    fn i64_extremes_parse() {
        assert_eq!(parse_i64(b"-9223372036854775808"), Ok(i64::MIN));
        assert_eq!(parse_i64(b"9223372036854775807"), Ok(i64::MAX));
        assert_eq!(parse_i64(b"-0"), Ok(0));
        assert_eq!(parse_i64(b"+1"), Err(NumberError::NotDigit(b'+')));
    }
}

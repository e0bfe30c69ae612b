//! The firmware's command parser, byte by byte, for the emulated controller.
//!
//! ROSArduinoBridge reads one character at a time: `\r` runs the command and starts
//! afresh; the first space moves on to the first argument, the second to the second
//! (so `m  5` with two spaces leaves the first argument empty), further spaces are
//! ignored; any other byte before the first space *replaces* the
//! command letter (the last one wins), after it is appended to the current argument.
//! Arguments become numbers with C `atoi` (leading sign, digits, stop at the first other
//! byte, no digits is 0). [`CommandParser`] does the same, with two differences where the
//! firmware has undefined behaviour: an argument longer than the firmware's 31 bytes, and
//! a `u` without four `:`-separated gains, are [`InvalidCommand`]s here (the firmware
//! would overrun a buffer or read uninitialised memory). Numbers saturate at the i32
//! range (the firmware's `atoi` is 16-bit on AVR boards and 32-bit on ARM and ESP32).
//!
//! ```
//! use floe_devices::motor::command_parser::{CommandParser, InvalidCommand};
//! use floe_devices::motor::protocol::Command;
//!
//! let mut parser = CommandParser::new();
//! let mut parsed = Vec::new();
//! for &b in b"m 5 -5\rx\re\r" {
//!     parsed.extend(parser.push(b));
//! }
//! assert_eq!(parsed, vec![
//!     Ok(Command::MotorSpeeds { left: 5, right: -5 }),
//!     Err(InvalidCommand::Unknown(b'x')),
//!     Ok(Command::ReadEncoders),
//! ]);
//! ```

use super::escape::EscapedBytes;
use super::protocol::{Command, PidGains};

/// The firmware's argument buffers are `char[32]`: 31 bytes and the terminating NUL.
pub const ARG_CAP: usize = 31;

/// Why a command line was answered with `Invalid Command`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum InvalidCommand {
    /// A bare `\r` (no command letter).
    #[error("empty command")]
    Empty,
    /// A letter the emulated firmware does not implement.
    #[error("unknown command letter '{}'", .0.escape_ascii())]
    Unknown(u8),
    /// An argument longer than [`ARG_CAP`] bytes.
    #[error("argument longer than {ARG_CAP} bytes")]
    ArgumentTooLong,
    /// `u` without exactly four `:`-separated gains.
    #[error("PID gains {0} are not four ':'-separated numbers")]
    BadPidGains(EscapedBytes),
}

/// A firmware argument buffer.
#[derive(Clone, Copy, Debug)]
struct Arg {
    bytes: [u8; ARG_CAP],
    len: usize,
}

impl Arg {
    const EMPTY: Self = Self {
        bytes: [0; ARG_CAP],
        len: 0,
    };

    /// Appends a byte; false if the buffer is full.
    fn push(&mut self, byte: u8) -> bool {
        match self.bytes.get_mut(self.len) {
            Some(slot) => {
                *slot = byte;
                self.len += 1;
                true
            }
            None => false,
        }
    }

    fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..self.len).unwrap_or(&[])
    }
}

/// Parses the host's byte stream the way the firmware does; see the module docs.
#[derive(Clone, Debug)]
pub struct CommandParser {
    letter: Option<u8>,
    /// 0 while reading the letter, then 1 and 2 for the arguments.
    arg: u8,
    argv1: Arg,
    argv2: Arg,
    overflow: bool,
}

impl Default for CommandParser {
    fn default() -> Self {
        Self::new()
    }
}

impl CommandParser {
    /// A parser at the start of a command.
    pub const fn new() -> Self {
        Self {
            letter: None,
            arg: 0,
            argv1: Arg::EMPTY,
            argv2: Arg::EMPTY,
            overflow: false,
        }
    }

    /// Takes one byte; at `\r` gives the command, or why it is invalid.
    pub fn push(&mut self, byte: u8) -> Option<Result<Command, InvalidCommand>> {
        match byte {
            b'\r' => {
                let parsed = self.finish();
                *self = Self::new();
                Some(parsed)
            }
            b' ' => {
                self.arg = (self.arg + 1).min(2);
                None
            }
            _ => {
                let fits = match self.arg {
                    0 => {
                        self.letter = Some(byte);
                        true
                    }
                    1 => self.argv1.push(byte),
                    _ => self.argv2.push(byte),
                };
                self.overflow |= !fits;
                None
            }
        }
    }

    fn finish(&self) -> Result<Command, InvalidCommand> {
        let letter = self.letter.ok_or(InvalidCommand::Empty)?;
        if self.overflow {
            return Err(InvalidCommand::ArgumentTooLong);
        }
        let arg1 = atoi(self.argv1.as_bytes());
        let arg2 = atoi(self.argv2.as_bytes());
        match letter {
            b'e' => Ok(Command::ReadEncoders),
            b'r' => Ok(Command::ResetEncoders),
            b'm' => Ok(Command::MotorSpeeds {
                left: arg1,
                right: arg2,
            }),
            b'o' => Ok(Command::RawPwm {
                left: arg1,
                right: arg2,
            }),
            b'u' => pid_gains(self.argv1.as_bytes())
                .map(Command::UpdatePid)
                .ok_or_else(|| {
                    InvalidCommand::BadPidGains(EscapedBytes::new(self.argv1.as_bytes()))
                }),
            other => Err(InvalidCommand::Unknown(other)),
        }
    }
}

/// `Kp:Kd:Ki:Ko` split like the firmware's `strtok_r` (empty tokens skipped).
fn pid_gains(text: &[u8]) -> Option<PidGains> {
    let mut tokens = text
        .split(|&b| b == b':')
        .filter(|t| !t.is_empty())
        .map(atoi);
    let gains = PidGains {
        kp: tokens.next()?,
        kd: tokens.next()?,
        ki: tokens.next()?,
        ko: tokens.next()?,
    };
    tokens.next().is_none().then_some(gains)
}

/// C `atoi`: leading whitespace, an optional sign, digits up to the first other byte;
/// no digits is 0. Saturates at the i32 range instead of C's undefined overflow.
pub fn atoi(text: &[u8]) -> i32 {
    let mut rest = text;
    while let Some((&b, tail)) = rest.split_first() {
        if !matches!(b, b' ' | b'\t' | b'\n' | b'\x0b' | b'\x0c' | b'\r') {
            break;
        }
        rest = tail;
    }
    let negative = match rest.first() {
        Some(b'-') => true,
        Some(b'+') => false,
        _ => {
            return digits_value(rest, false);
        }
    };
    digits_value(rest.get(1..).unwrap_or(&[]), negative)
}

fn digits_value(text: &[u8], negative: bool) -> i32 {
    let mut value: i64 = 0;
    for &b in text {
        if !b.is_ascii_digit() {
            break;
        }
        // Saturate well past the i32 range, then clamp once.
        value = (value * 10 + i64::from(b - b'0')).min(i64::from(u32::MAX));
    }
    let value = if negative { -value } else { value };
    value.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(bytes: &[u8]) -> Vec<Result<Command, InvalidCommand>> {
        let mut parser = CommandParser::new();
        bytes.iter().filter_map(|&b| parser.push(b)).collect()
    }

    #[test]
    fn the_commands_floe_sends_parse() {
        assert_eq!(
            parse(b"e\rr\rm 0 0\ro -255 255\ru 20:12:0:50\r"),
            vec![
                Ok(Command::ReadEncoders),
                Ok(Command::ResetEncoders),
                Ok(Command::MotorSpeeds { left: 0, right: 0 }),
                Ok(Command::RawPwm {
                    left: -255,
                    right: 255
                }),
                Ok(Command::UpdatePid(PidGains::default())),
            ]
        );
    }

    #[test]
    fn the_firmware_quirks_are_kept() {
        // The last letter before the first space wins.
        assert_eq!(parse(b"xe\r"), vec![Ok(Command::ReadEncoders)]);
        // A stray '\n' (from a host sending "\r\n") is overwritten by the next letter.
        assert_eq!(parse(b"\ne\r"), vec![Ok(Command::ReadEncoders)]);
        // But '\n' after the letter is the letter.
        assert_eq!(parse(b"e\n\r"), vec![Err(InvalidCommand::Unknown(b'\n'))]);
        // Every space moves on an argument: a doubled one leaves the first empty (0);
        // past the second, spaces are dropped and a third argument is glued on.
        assert_eq!(
            parse(b"m  3   4 5\r"),
            vec![Ok(Command::MotorSpeeds {
                left: 0,
                right: 345
            })]
        );
        assert_eq!(
            parse(b"m 3 4 5\r"),
            vec![Ok(Command::MotorSpeeds { left: 3, right: 45 })]
        );
        // atoi: garbage is 0, digits stop at the first other byte.
        assert_eq!(
            parse(b"m abc 12xyz\r"),
            vec![Ok(Command::MotorSpeeds { left: 0, right: 12 })]
        );
        // Arguments to e are ignored.
        assert_eq!(parse(b"e 1 2\r"), vec![Ok(Command::ReadEncoders)]);
    }

    #[test]
    fn invalid_lines_say_why() {
        assert_eq!(parse(b"\r"), vec![Err(InvalidCommand::Empty)]);
        assert_eq!(parse(b" 1 2\r"), vec![Err(InvalidCommand::Empty)]);
        assert_eq!(parse(b"q\r"), vec![Err(InvalidCommand::Unknown(b'q'))]);
        let long = [b"m ".as_slice(), &[b'1'; 40], b"\r"].concat();
        assert_eq!(parse(&long), vec![Err(InvalidCommand::ArgumentTooLong)]);
        assert!(matches!(
            parse(b"u 1:2:3\r").as_slice(),
            [Err(InvalidCommand::BadPidGains(_))]
        ));
        assert!(matches!(
            parse(b"u 1:2:3:4:5\r").as_slice(),
            [Err(InvalidCommand::BadPidGains(_))]
        ));
        assert_eq!(
            parse(b"u 1::2:3:4\r"),
            vec![Ok(Command::UpdatePid(PidGains {
                kp: 1,
                kd: 2,
                ki: 3,
                ko: 4
            }))]
        );
    }

    #[test]
    fn atoi_matches_c() {
        assert_eq!(atoi(b""), 0);
        assert_eq!(atoi(b"-"), 0);
        assert_eq!(atoi(b"\t-12"), -12);
        assert_eq!(atoi(b"+7x"), 7);
        assert_eq!(atoi(b"99999999999999999999999"), i32::MAX);
        assert_eq!(atoi(b"-99999999999999999999999"), i32::MIN);
    }
}

//! The host side: one command, one reply line, within a timeout, over any port.
//!
//! Each call discards stale input (a late reply to an earlier command would otherwise be
//! taken for this one's), writes the command, and reads until one reply line has come or
//! the reply timeout has passed. Whatever the other end sends, the result is a value:
//! [`MotorError::Timeout`] when no line came in time, [`MotorError::Garbled`] when the
//! line is not the reply the command expects, [`MotorError::Io`] when the port failed;
//! each also counts in [`ControllerStats`].
//!
//! The port's own `read` must return within a short time with
//! [`ErrorKind::TimedOut`] (or `WouldBlock`) when nothing
//! came, as `serialport` ports do: the reply timeout is checked between reads, so a port
//! read timeout of a few milliseconds keeps the overshoot small.
//!
//! ```
//! use std::time::Duration;
//! use floe_devices::motor::{Controller, EmulatedController, EmulatedParams, EncoderCounts};
//! use serialport::{SerialPort, TTYPort};
//!
//! let (mut host, mut device_port) = TTYPort::pair()?;
//! host.set_timeout(Duration::from_millis(5))?;
//! device_port.set_timeout(Duration::from_millis(5))?;
//! // The emulated firmware on its own thread: answer one command, then hand the port
//! // back (closing it at once could lose the reply on its way).
//! let device = std::thread::spawn(move || -> std::io::Result<TTYPort> {
//!     use std::io::Read;
//!     let mut device = EmulatedController::new(EmulatedParams::default());
//!     device.set_encoder_counts(42, -42);
//!     let mut buf = [0u8; 64];
//!     loop {
//!         match device_port.read(&mut buf) {
//!             Ok(n) => {
//!                 device.feed(&buf[..n], 0.0, &mut device_port)?;
//!                 if buf[..n].contains(&b'\r') { return Ok(device_port); }
//!             }
//!             Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
//!             Err(e) => return Err(e),
//!         }
//!     }
//! });
//! let mut controller = Controller::new(host, Duration::from_millis(500));
//! assert_eq!(controller.read_encoders()?, EncoderCounts { left: 42, right: -42 });
//! let _device_port = device.join().unwrap()?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::io::{self, ErrorKind, Read, Write};
use std::time::{Duration, Instant};

use super::lines::LineReader;
use super::protocol::{Command, PidGains, Reply, ReplyError, parse_reply};

/// A port the controller can talk over: `Read + Write`, and a way to drop stale input.
pub trait MotorPort: Read + Write {
    /// Discards whatever has been received and not read yet.
    fn discard_input(&mut self) -> io::Result<()>;
}

impl MotorPort for serialport::TTYPort {
    fn discard_input(&mut self) -> io::Result<()> {
        serialport::SerialPort::clear(self, serialport::ClearBuffer::Input).map_err(io::Error::from)
    }
}

impl MotorPort for Box<dyn serialport::SerialPort> {
    fn discard_input(&mut self) -> io::Result<()> {
        self.clear(serialport::ClearBuffer::Input)
            .map_err(io::Error::from)
    }
}

/// Both encoders' cumulative counts, as the firmware reports them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct EncoderCounts {
    /// Left encoder ticks.
    pub left: i64,
    /// Right encoder ticks.
    pub right: i64,
}

/// Why a command got no usable reply.
#[derive(Debug, thiserror::Error)]
pub enum MotorError {
    /// No complete reply line within the reply timeout.
    #[error("no reply to '{command}' within {timeout:?}")]
    Timeout {
        /// The command letter.
        command: char,
        /// The reply timeout.
        timeout: Duration,
    },
    /// A reply line that is not the one the command expects.
    #[error("bad reply to '{command}': {reason}")]
    Garbled {
        /// The command letter.
        command: char,
        /// What was wrong with the line.
        reason: ReplyError,
    },
    /// The port failed (or closed) while sending the command or reading the reply.
    #[error("serial I/O failed for '{command}': {source}")]
    Io {
        /// The command letter.
        command: char,
        /// The port's error.
        source: io::Error,
    },
}

/// Counts of what happened to the commands sent so far.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct ControllerStats {
    /// Commands answered as expected.
    pub ok: u64,
    /// Commands without a reply in time.
    pub timeouts: u64,
    /// Commands with a bad reply.
    pub garbled: u64,
    /// Commands that failed on the port.
    pub io_errors: u64,
}

/// The host side of the ROSArduinoBridge protocol over a port `P`.
#[derive(Debug)]
pub struct Controller<P> {
    port: P,
    reply_timeout: Duration,
    reader: LineReader,
    stats: ControllerStats,
}

impl<P: MotorPort> Controller<P> {
    /// A controller waiting up to `reply_timeout` for each reply (the firmware answers
    /// within a few milliseconds; a reply line takes about 0.2 ms per byte at 57600 baud).
    pub fn new(port: P, reply_timeout: Duration) -> Self {
        Self {
            port,
            reply_timeout,
            reader: LineReader::new(),
            stats: ControllerStats::default(),
        }
    }

    /// `e`: both encoder counts.
    pub fn read_encoders(&mut self) -> Result<EncoderCounts, MotorError> {
        let command = Command::ReadEncoders;
        let reply = self.transact(command)?;
        match reply {
            Reply::Encoders { left, right } => {
                self.stats.ok += 1;
                Ok(EncoderCounts { left, right })
            }
            got => Err(self.mismatch(command, "encoder counts", got)),
        }
    }

    /// `m L R`: target ticks per PID frame for each wheel.
    pub fn set_ticks_per_frame(&mut self, left: i32, right: i32) -> Result<(), MotorError> {
        self.expect_ok(Command::MotorSpeeds { left, right })
    }

    /// `m 0 0`: stop (the firmware also resets its PID).
    pub fn stop(&mut self) -> Result<(), MotorError> {
        self.set_ticks_per_frame(0, 0)
    }

    /// `r`: zero both encoder counts.
    pub fn reset_encoders(&mut self) -> Result<(), MotorError> {
        self.expect_ok(Command::ResetEncoders)
    }

    /// `o L R`: raw PWM for each motor, PID off until the next `m`.
    pub fn raw_pwm(&mut self, left: i32, right: i32) -> Result<(), MotorError> {
        self.expect_ok(Command::RawPwm { left, right })
    }

    /// `u Kp:Kd:Ki:Ko`: new PID gains.
    pub fn update_pid(&mut self, gains: PidGains) -> Result<(), MotorError> {
        self.expect_ok(Command::UpdatePid(gains))
    }

    /// What happened to the commands so far.
    pub fn stats(&self) -> ControllerStats {
        self.stats
    }

    /// The port, e.g. to change its settings.
    pub fn port_mut(&mut self) -> &mut P {
        &mut self.port
    }

    /// Gives the port back.
    pub fn into_port(self) -> P {
        self.port
    }

    fn expect_ok(&mut self, command: Command) -> Result<(), MotorError> {
        match self.transact(command)? {
            Reply::Ok => {
                self.stats.ok += 1;
                Ok(())
            }
            got => Err(self.mismatch(command, "OK", got)),
        }
    }

    fn mismatch(&mut self, command: Command, expected: &'static str, got: Reply) -> MotorError {
        self.stats.garbled += 1;
        MotorError::Garbled {
            command: command.letter(),
            reason: ReplyError::Mismatch { expected, got },
        }
    }

    /// Sends `command` and reads one reply line; every failure is counted here.
    fn transact(&mut self, command: Command) -> Result<Reply, MotorError> {
        let result = self.send_and_read(command);
        if let Err(error) = &result {
            match error {
                MotorError::Timeout { .. } => self.stats.timeouts += 1,
                MotorError::Garbled { .. } => self.stats.garbled += 1,
                MotorError::Io { .. } => self.stats.io_errors += 1,
            }
        }
        result
    }

    fn send_and_read(&mut self, command: Command) -> Result<Reply, MotorError> {
        let letter = command.letter();
        let io = |source| MotorError::Io {
            command: letter,
            source,
        };
        self.port.discard_input().map_err(io)?;
        self.reader.clear();
        let bytes = command.encode();
        self.port.write_all(bytes.as_bytes()).map_err(io)?;
        self.port.flush().map_err(io)?;

        let deadline = Instant::now() + self.reply_timeout;
        let mut chunk = [0u8; 64];
        loop {
            if Instant::now() >= deadline {
                return Err(MotorError::Timeout {
                    command: letter,
                    timeout: self.reply_timeout,
                });
            }
            let n = match self.port.read(&mut chunk) {
                Ok(0) => {
                    return Err(io(io::Error::new(
                        ErrorKind::UnexpectedEof,
                        "the port reached end of file",
                    )));
                }
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                    ) =>
                {
                    continue;
                }
                Err(e) => return Err(io(e)),
            };
            // Bytes after the reply line in the same chunk can only be stale by the next
            // command, which discards them anyway.
            for &byte in chunk.get(..n).unwrap_or(&[]) {
                if let Some(line) = self.reader.push(byte) {
                    return line
                        .and_then(parse_reply)
                        .map_err(|reason| MotorError::Garbled {
                            command: letter,
                            reason,
                        });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;

    /// A scripted port: what the host writes is recorded; reads serve the queued reply
    /// chunks one per call, then time out.
    #[derive(Default)]
    struct ScriptedPort {
        written: Vec<u8>,
        stale: Vec<u8>,
        replies: VecDeque<Vec<u8>>,
        fail_reads: Option<ErrorKind>,
    }

    impl Read for ScriptedPort {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if let Some(kind) = self.fail_reads {
                return Err(io::Error::new(kind, "scripted failure"));
            }
            if !self.stale.is_empty() {
                let n = self.stale.len().min(buf.len());
                buf[..n].copy_from_slice(&self.stale[..n]);
                self.stale.drain(..n);
                return Ok(n);
            }
            match self.replies.pop_front() {
                Some(chunk) => {
                    let n = chunk.len().min(buf.len());
                    buf[..n].copy_from_slice(&chunk[..n]);
                    if n < chunk.len() {
                        self.replies.push_front(chunk[n..].to_vec());
                    }
                    Ok(n)
                }
                None => Err(io::Error::new(ErrorKind::TimedOut, "nothing")),
            }
        }
    }

    impl Write for ScriptedPort {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            self.written.extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl MotorPort for ScriptedPort {
        fn discard_input(&mut self) -> io::Result<()> {
            self.stale.clear();
            Ok(())
        }
    }

    fn controller(replies: &[&[u8]]) -> Controller<ScriptedPort> {
        let port = ScriptedPort {
            replies: replies.iter().map(|r| r.to_vec()).collect(),
            ..ScriptedPort::default()
        };
        Controller::new(port, Duration::from_millis(50))
    }

    #[test]
    fn each_call_sends_its_command_and_parses_its_reply() {
        let mut c = controller(&[b"10 -20\r\n", b"OK\r\n", b"OK\r\n", b"OK\r\n", b"OK\r\n"]);
        assert_eq!(
            c.read_encoders().unwrap(),
            EncoderCounts {
                left: 10,
                right: -20
            }
        );
        c.set_ticks_per_frame(3, -4).unwrap();
        c.stop().unwrap();
        c.reset_encoders().unwrap();
        c.raw_pwm(100, -100).unwrap();
        assert_eq!(c.port_mut().written, b"e\rm 3 -4\rm 0 0\rr\ro 100 -100\r");
        assert_eq!(c.stats().ok, 5);
    }

    #[test]
    fn replies_split_into_single_bytes_are_assembled() {
        let mut c = controller(&[b"1", b"2", b" ", b"3", b"\r", b"\n"]);
        assert_eq!(
            c.read_encoders().unwrap(),
            EncoderCounts { left: 12, right: 3 }
        );
    }

    #[test]
    fn stale_input_is_discarded_before_the_command() {
        let mut c = controller(&[b"5 6\r\n"]);
        c.port_mut().stale = b"OK\r\n99 99\r\n".to_vec();
        assert_eq!(
            c.read_encoders().unwrap(),
            EncoderCounts { left: 5, right: 6 }
        );
    }

    #[test]
    fn a_partial_line_from_before_is_not_glued_to_the_reply() {
        // The first reply is cut short (its rest never comes): a timeout; the next
        // command's reply must not be appended to the fragment.
        let mut c = controller(&[b"12"]);
        assert!(matches!(
            c.read_encoders(),
            Err(MotorError::Timeout { command: 'e', .. })
        ));
        c.port_mut().replies.push_back(b"3 4\r\n".to_vec());
        assert_eq!(
            c.read_encoders().unwrap(),
            EncoderCounts { left: 3, right: 4 }
        );
    }

    #[test]
    fn no_reply_is_a_timeout_within_the_timeout() {
        let mut c = controller(&[]);
        let start = Instant::now();
        let err = c.stop().unwrap_err();
        let took = start.elapsed();
        assert!(
            matches!(err, MotorError::Timeout { command: 'm', .. }),
            "{err}"
        );
        assert!(took >= Duration::from_millis(50) && took < Duration::from_millis(500));
        assert_eq!(c.stats().timeouts, 1);
    }

    #[test]
    fn wrong_or_bad_replies_are_garbled() {
        let mut c = controller(&[
            b"OK\r\n",
            b"1 2\r\n",
            b"Invalid Command\r\n",
            b"\xff\xfe\r\n",
        ]);
        let err = c.read_encoders().unwrap_err();
        assert_eq!(
            err.to_string(),
            "bad reply to 'e': expected encoder counts, got OK"
        );
        let err = c.stop().unwrap_err();
        assert_eq!(
            err.to_string(),
            "bad reply to 'm': expected OK, got encoder counts 1 2"
        );
        let err = c.reset_encoders().unwrap_err();
        assert!(matches!(
            err,
            MotorError::Garbled {
                command: 'r',
                reason: ReplyError::InvalidCommand
            }
        ));
        let err = c.read_encoders().unwrap_err();
        assert_eq!(
            err.to_string(),
            "bad reply to 'e': unrecognised reply \"\\xff\\xfe\""
        );
        assert_eq!(c.stats().garbled, 4);
        assert_eq!(c.stats().ok, 0);
    }

    #[test]
    fn an_endless_line_is_garbled_not_a_hang() {
        let mut c = controller(&[&[b'7'; 500]]);
        assert!(matches!(
            c.read_encoders(),
            Err(MotorError::Garbled {
                reason: ReplyError::TooLong { .. },
                ..
            })
        ));
    }

    #[test]
    fn port_failures_are_io_errors() {
        let mut c = controller(&[]);
        c.port_mut().fail_reads = Some(ErrorKind::BrokenPipe);
        assert!(matches!(
            c.read_encoders(),
            Err(MotorError::Io { command: 'e', .. })
        ));
        assert_eq!(c.stats().io_errors, 1);
    }
}

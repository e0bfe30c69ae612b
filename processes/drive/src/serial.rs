//! The drive's serial motors: a ROSArduinoBridge motor controller (`--motors
//! serial:/dev/ttyACM0[,baud=57600]`) instead of the simulator's wheels.
//!
//! [`MotorsArg`] is the flag's value. [`SerialMotors`] owns the link: the drive reads the
//! encoders (`e`) at the PID rate (30 Hz) or faster, and every PID frame sends the wheel
//! target (`m L R`, ticks per frame, the fraction carried from frame to frame by a
//! [`TickDither`] so the mean speed is what was asked); a new command goes out at once. Whatever goes wrong on the
//! line (no reply in time, a garbled reply, the port gone) counts as an error, the
//! motors are commanded to zero if the line still takes it, and the link is dropped and
//! opened again after a back-off: the drive keeps running, its watchdog and e-stop still
//! answer, and nothing reaches the wheels until the controller answers again. The
//! firmware stops the motors by itself 2 s after its last command, so a drive that died
//! leaves a robot that stops.
//!
//! ```
//! use floe_drive::serial::MotorsArg;
//! assert_eq!("sim".parse::<MotorsArg>().unwrap(), MotorsArg::Sim);
//! let arg: MotorsArg = "serial:/dev/ttyACM0,baud=115200".parse().unwrap();
//! assert_eq!(arg, MotorsArg::Serial { path: "/dev/ttyACM0".into(), baud: 115_200 });
//! assert!("serial:".parse::<MotorsArg>().is_err());
//! ```

use std::str::FromStr;
use std::time::{Duration, Instant};

use floe_devices::motor::{Controller, EncoderCounts, MotorError, TickDither};
use floe_devices::serial::{self, SerialError};
use floe_runtime::Backoff;
use serialport::TTYPort;
use sim::robot::WheelSpeeds;

/// The default baud rate of the ROSArduinoBridge firmware.
pub const DEFAULT_BAUD: u32 = 57_600;

/// The firmware's PID rate, frames per second.
pub const PID_RATE_HZ: f64 = 30.0;

/// Where the wheel commands go.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum MotorsArg {
    /// The simulator's wheels (`wheel_cmd` -> floe-sim, `wheel_ticks` <- floe-sim).
    #[default]
    Sim,
    /// A ROSArduinoBridge motor controller on a serial port.
    Serial { path: String, baud: u32 },
}

impl FromStr for MotorsArg {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "sim" {
            return Ok(Self::Sim);
        }
        let Some(rest) = s.strip_prefix("serial:") else {
            return Err(format!(
                "{s:?}: expected `sim` or `serial:PATH[,baud=N]` (e.g. serial:/dev/ttyACM0,baud=57600)"
            ));
        };
        let mut parts = rest.split(',');
        let path = parts.next().unwrap_or_default();
        if path.is_empty() {
            return Err(format!("{s:?}: the serial port's path is missing"));
        }
        let mut baud = DEFAULT_BAUD;
        for opt in parts {
            match opt.split_once('=') {
                Some(("baud", v)) => {
                    baud = v
                        .parse()
                        .ok()
                        .filter(|b| (1200..=4_000_000).contains(b))
                        .ok_or_else(|| format!("{s:?}: baud {v:?} is not 1200 ..= 4000000"))?;
                }
                _ => return Err(format!("{s:?}: unknown option {opt:?} (known: baud=N)")),
            }
        }
        Ok(Self::Serial {
            path: path.to_owned(),
            baud,
        })
    }
}

/// What the link counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkStats {
    pub frames: u64,
    pub encoder_reads: u64,
    pub commands_sent: u64,
    pub timeouts: u64,
    pub garbled: u64,
    pub io_errors: u64,
    pub connects: u64,
    pub failed_connects: u64,
}

/// A failure on the link, for the one line the drive prints.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error(transparent)]
    Open(#[from] SerialError),
    #[error(transparent)]
    Motor(#[from] MotorError),
}

/// The motor controller link.
pub struct SerialMotors {
    path: String,
    baud: u32,
    reply_timeout: Duration,
    controller: Option<Controller<TTYPort>>,
    dither: TickDither,
    target: WheelSpeeds,
    /// A command went out in the current frame already (the dither steps once a frame).
    sent_this_frame: bool,
    retry_at: Instant,
    backoff: Backoff,
    stats: LinkStats,
}

impl SerialMotors {
    /// A link to the controller at `path`; nothing is opened until [`SerialMotors::connect`].
    pub fn new(path: &str, baud: u32, ticks_per_rev: u32, reply_timeout: Duration) -> Self {
        Self {
            path: path.to_owned(),
            baud,
            reply_timeout,
            controller: None,
            dither: TickDither::new(ticks_per_rev, PID_RATE_HZ),
            target: WheelSpeeds::ZERO,
            sent_this_frame: false,
            retry_at: Instant::now(),
            backoff: Backoff::new(Duration::from_millis(250), Duration::from_secs(4)),
            stats: LinkStats::default(),
        }
    }

    pub fn is_connected(&self) -> bool {
        self.controller.is_some()
    }

    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// Opens the port if it is closed and the back-off allows; `Ok(true)` when it just
    /// connected (the encoder counts start a new baseline then).
    pub fn connect(&mut self, now: Instant) -> Result<bool, LinkError> {
        if self.controller.is_some() || now < self.retry_at {
            return Ok(false);
        }
        // Reads return within 2 ms, so a reply's timeout overshoots by that much at most.
        match serial::open(&self.path, self.baud, Duration::from_millis(2)) {
            Ok(port) => {
                let mut c = Controller::new(port, self.reply_timeout);
                // Whatever it did before: stand still until told otherwise.
                self.dither.reset();
                self.target = WheelSpeeds::ZERO;
                if let Err(e) = c.stop() {
                    self.stats.failed_connects += 1;
                    self.fail(now);
                    return Err(e.into());
                }
                self.controller = Some(c);
                self.stats.connects += 1;
                self.backoff.succeeded();
                Ok(true)
            }
            Err(e) => {
                self.stats.failed_connects += 1;
                self.fail(now);
                Err(e.into())
            }
        }
    }

    /// Reads the encoders (`e`); `Ok(None)` while the link is down.
    pub fn read_encoders(&mut self, now: Instant) -> Result<Option<EncoderCounts>, LinkError> {
        let Some(c) = self.controller.as_mut() else {
            return Ok(None);
        };
        match c.read_encoders() {
            Ok(counts) => {
                self.stats.encoder_reads += 1;
                Ok(Some(counts))
            }
            Err(e) => Err(self.failed(now, e)),
        }
    }

    /// The start of a PID frame: unless a command went out in the last frame, sends the
    /// target again (the dither's next frame; it also feeds the firmware's 2 s auto-stop).
    pub fn pid_frame(&mut self, now: Instant) -> Result<(), LinkError> {
        if self.controller.is_none() {
            return Ok(());
        }
        self.stats.frames += 1;
        if !std::mem::take(&mut self.sent_this_frame) {
            self.send(now)?;
        }
        Ok(())
    }

    /// A new wheel command: sent at once.
    pub fn command(&mut self, wheels: WheelSpeeds, now: Instant) -> Result<bool, LinkError> {
        self.target = wheels;
        if wheels == WheelSpeeds::ZERO {
            // Standing still carries no fraction into the next motion.
            self.dither.reset();
        }
        if self.controller.is_none() {
            return Ok(false);
        }
        self.send(now)?;
        self.sent_this_frame = true;
        Ok(true)
    }

    fn send(&mut self, now: Instant) -> Result<(), LinkError> {
        let (l, r) = self
            .dither
            .next_frame(self.target.left as f64, self.target.right as f64);
        let Some(c) = self.controller.as_mut() else {
            return Ok(());
        };
        match c.set_ticks_per_frame(l, r) {
            Ok(()) => {
                self.stats.commands_sent += 1;
                Ok(())
            }
            Err(e) => Err(self.failed(now, e)),
        }
    }

    /// Counts `e`, commands zero if the line still takes it, and drops the link.
    fn failed(&mut self, now: Instant, e: MotorError) -> LinkError {
        match &e {
            MotorError::Timeout { .. } => self.stats.timeouts += 1,
            MotorError::Garbled { .. } => self.stats.garbled += 1,
            MotorError::Io { .. } => self.stats.io_errors += 1,
        }
        // A controller that answered wrongly may still take `m 0 0`; one that timed out
        // would only hold the loop (and the e-stop) for another reply timeout.
        if let Some(mut c) = self.controller.take()
            && !matches!(e, MotorError::Timeout { .. })
        {
            let _ = c.stop();
        }
        self.fail(now);
        e.into()
    }

    fn fail(&mut self, now: Instant) {
        self.controller = None;
        self.retry_at = now + self.backoff.next_delay();
    }

    /// Commands zero and closes the link (at exit).
    pub fn stop(&mut self) {
        if let Some(mut c) = self.controller.take() {
            let _ = c.stop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motors_arg_errors_say_what_is_wrong() {
        let e = |s: &str| s.parse::<MotorsArg>().unwrap_err();
        assert!(e("usb").contains("expected `sim` or `serial:PATH"));
        assert!(e("serial:").contains("path is missing"));
        assert!(e("serial:/dev/x,baud=12").contains("baud \"12\""));
        assert!(e("serial:/dev/x,speed=1").contains("unknown option"));
        assert_eq!(
            "serial:/dev/x".parse::<MotorsArg>().unwrap(),
            MotorsArg::Serial {
                path: "/dev/x".into(),
                baud: DEFAULT_BAUD
            }
        );
    }

    #[test]
    fn a_missing_port_fails_and_backs_off() {
        let mut m = SerialMotors::new(
            "/dev/floe-no-such-tty",
            DEFAULT_BAUD,
            1200,
            Duration::from_millis(50),
        );
        let t0 = Instant::now();
        assert!(m.connect(t0).is_err());
        // within the back-off nothing is tried
        assert!(matches!(m.connect(t0), Ok(false)));
        assert_eq!(m.stats().failed_connects, 1);
        assert!(m.connect(t0 + Duration::from_millis(300)).is_err());
        assert_eq!(m.stats().failed_connects, 2);
        assert!(matches!(m.command(WheelSpeeds::ZERO, t0), Ok(false)));
        assert!(matches!(m.read_encoders(t0), Ok(None)));
        assert!(m.pid_frame(t0).is_ok());
    }
}

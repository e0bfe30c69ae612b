//! The emulated motor controller: ROSArduinoBridge's command handling, integer PID and
//! auto-stop, for tests and the emulated robot.
//!
//! The emulator's world calls [`EmulatedController::set_encoder_counts`] with the wheels'
//! encoder counts, [`EmulatedController::pid_frame`] at the PID rate (30 Hz), and turns the
//! returned [`Pwm`] into wheel speeds with [`pwm_to_wheel_speed`]; bytes from the host go
//! to [`EmulatedController::feed`], which writes the replies. Time is the caller's
//! `now_s`, so tests can drive it by hand.
//!
//! As the firmware does:
//! - `m L R` sets the targets (ticks per frame) and turns the PID on; `m 0 0` stops at
//!   once (PWM 0, PID reset, PID off).
//! - `o L R` sets raw PWM (clamped to ±255 as the motor drivers do), resets the PID and
//!   turns it off.
//! - `r` zeroes the reported counts (an offset from the world's counts) and resets the PID.
//! - The PID is the firmware's: on the per-frame tick delta `input`, with integer
//!   arithmetic, `output += (Kp * (target - input) - Kd * (input - prev_input) + ITerm)
//!   / Ko` (C division, truncating), clamped to ±255, `ITerm += Ki * error` only while
//!   not clamped. With the default gains (Kp 20, Ko 50, Ki 0) an error of 2 ticks or
//!   less changes nothing, so the speed settles up to about 2 ticks per frame off target
//!   (the closed-loop tests measure it).
//! - More than `auto_stop_s` (2 s) after the last `m` or `o`: PWM 0, targets 0, PID off.
//! - Unknown or malformed lines are answered `Invalid Command`.
//!
//! ```
//! use floe_devices::motor::{EmulatedController, EmulatedParams, Pwm};
//!
//! let mut device = EmulatedController::new(EmulatedParams::default());
//! let mut reply = Vec::new();
//! device.feed(b"o 100 -100\r", 0.0, &mut reply).unwrap();
//! assert_eq!(reply, b"OK\r\n");
//! assert_eq!(device.pid_frame(1.0), Pwm { left: 100, right: -100 });
//! // Nothing for over 2 s: the firmware stops the motors by itself.
//! assert_eq!(device.pid_frame(2.1), Pwm { left: 0, right: 0 });
//! ```

use std::io::{self, Write};

use super::command_parser::CommandParser;
use super::protocol::{Command, PidGains, Reply, ReplyBytes};

/// The firmware's `MAX_PWM`: the PID output and the motor drivers' clamp.
pub const MAX_PWM: i32 = 255;

/// The emulated controller's configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmulatedParams {
    /// Encoder ticks per wheel revolution (floe's robot: 1200).
    pub ticks_per_rev: u32,
    /// The PID rate (`PID_RATE`, 30 Hz); the emulator calls `pid_frame` this often.
    pub pid_rate_hz: f64,
    /// `AUTO_STOP_INTERVAL` in seconds (2 s).
    pub auto_stop_s: f64,
    /// The PID gains at power-up (the firmware's defaults).
    pub gains: PidGains,
}

impl Default for EmulatedParams {
    fn default() -> Self {
        Self {
            ticks_per_rev: 1200,
            pid_rate_hz: 30.0,
            auto_stop_s: 2.0,
            gains: PidGains::default(),
        }
    }
}

impl EmulatedParams {
    /// Seconds between PID frames.
    pub fn frame_period_s(&self) -> f64 {
        1.0 / self.pid_rate_hz
    }

    /// The encoder count for a wheel turned by `angle_rad` from zero (whole ticks,
    /// rounded down as a quadrature counter counts).
    pub fn counts_for_angle(&self, angle_rad: f64) -> i64 {
        let ticks = (angle_rad * f64::from(self.ticks_per_rev) / core::f64::consts::TAU).floor();
        // `as` saturates and maps NaN to 0: a broken world gives a frozen encoder.
        ticks as i64
    }
}

/// PWM for both motors, in [-255, 255].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Pwm {
    /// Left motor.
    pub left: i32,
    /// Right motor.
    pub right: i32,
}

/// A simple DC motor: the commanded wheel speed is proportional to PWM,
/// `pwm / 255 * max_wheel_speed_rad_s` (PWM clamped to ±255).
pub fn pwm_to_wheel_speed(pwm: i32, max_wheel_speed_rad_s: f64) -> f64 {
    f64::from(pwm.clamp(-MAX_PWM, MAX_PWM)) / f64::from(MAX_PWM) * max_wheel_speed_rad_s
}

/// Counts of what the emulated controller received.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct DeviceStats {
    /// Commands carried out.
    pub commands: u64,
    /// Lines answered `Invalid Command`.
    pub invalid: u64,
}

/// The firmware's per-motor PID state (`SetPointInfo`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct MotorPid {
    target_ticks_per_frame: i64,
    encoder: i64,
    prev_encoder: i64,
    prev_input: i64,
    i_term: i64,
    output: i64,
}

impl MotorPid {
    /// `resetPID` for one motor: no target, no history, the encoder as it is now.
    fn reset(&mut self, encoder: i64) {
        *self = Self {
            encoder,
            prev_encoder: encoder,
            ..Self::default()
        };
    }

    /// `doPID`: one frame of the firmware's incremental integer PID.
    fn step(&mut self, gains: PidGains) {
        let input = self.encoder.saturating_sub(self.prev_encoder);
        let error = self.target_ticks_per_frame.saturating_sub(input);
        let numerator = i64::from(gains.kp)
            .saturating_mul(error)
            .saturating_sub(
                i64::from(gains.kd).saturating_mul(input.saturating_sub(self.prev_input)),
            )
            .saturating_add(self.i_term);
        // C integer division truncates toward zero, as `/` does; Ko 0 (which would
        // crash an AVR's division) gives no change.
        let delta = numerator.checked_div(i64::from(gains.ko)).unwrap_or(0);
        self.prev_encoder = self.encoder;
        let output = delta.saturating_add(self.output);
        let max = i64::from(MAX_PWM);
        self.output = if output >= max {
            max
        } else if output <= -max {
            -max
        } else {
            // Integrate only while not saturated (the firmware's anti-windup).
            self.i_term = self
                .i_term
                .saturating_add(i64::from(gains.ki).saturating_mul(error));
            output
        };
        self.prev_input = input;
    }
}

/// The emulated ROSArduinoBridge controller; see the module docs.
#[derive(Clone, Debug)]
pub struct EmulatedController {
    params: EmulatedParams,
    gains: PidGains,
    parser: CommandParser,
    /// The world's counts, and the offset the last `r` took off them.
    world_counts: (i64, i64),
    offset: (i64, i64),
    left: MotorPid,
    right: MotorPid,
    /// The firmware's `moving`: PID on.
    moving: bool,
    pwm: Pwm,
    last_motor_command_s: Option<f64>,
    silent: bool,
    garbled: bool,
    stats: DeviceStats,
}

impl EmulatedController {
    /// A controller just after power-up: counts 0, PID off, motors stopped.
    pub fn new(params: EmulatedParams) -> Self {
        Self {
            params,
            gains: params.gains,
            parser: CommandParser::new(),
            world_counts: (0, 0),
            offset: (0, 0),
            left: MotorPid::default(),
            right: MotorPid::default(),
            moving: false,
            pwm: Pwm::default(),
            last_motor_command_s: None,
            silent: false,
            garbled: false,
            stats: DeviceStats::default(),
        }
    }

    /// The configuration.
    pub fn params(&self) -> &EmulatedParams {
        &self.params
    }

    /// Takes bytes from the host (any chunking), carries out each complete command and
    /// writes its reply to `reply`. Only errors from `reply` are returned.
    pub fn feed<W: Write>(&mut self, bytes: &[u8], now_s: f64, reply: &mut W) -> io::Result<()> {
        for &byte in bytes {
            let Some(parsed) = self.parser.push(byte) else {
                continue;
            };
            let line = match parsed {
                Ok(command) => {
                    self.stats.commands += 1;
                    self.execute(command, now_s)
                }
                Err(_) => {
                    self.stats.invalid += 1;
                    ReplyBytes::invalid_command()
                }
            };
            self.send(line, reply)?;
        }
        self.check_auto_stop(now_s);
        Ok(())
    }

    /// The world's encoder counts for both wheels (cumulative ticks), each frame.
    pub fn set_encoder_counts(&mut self, left: i64, right: i64) {
        self.world_counts = (left, right);
    }

    /// The counts `e` reports: the world's minus what the last `r` took off.
    pub fn encoder_counts(&self) -> (i64, i64) {
        (
            self.world_counts.0.wrapping_sub(self.offset.0),
            self.world_counts.1.wrapping_sub(self.offset.1),
        )
    }

    /// One PID frame (`updatePID`) at time `now_s`, on the counts last set; returns the
    /// motor PWM.
    pub fn pid_frame(&mut self, now_s: f64) -> Pwm {
        self.check_auto_stop(now_s);
        let (left, right) = self.encoder_counts();
        self.left.encoder = left;
        self.right.encoder = right;
        if !self.moving {
            // The firmware resets once when the motion ends, using the previous input
            // as the sign that it has not yet.
            if self.left.prev_input != 0 || self.right.prev_input != 0 {
                self.reset_pid();
            }
            return self.pwm;
        }
        self.right.step(self.gains);
        self.left.step(self.gains);
        self.pwm = Pwm {
            left: clamp_pwm(self.left.output),
            right: clamp_pwm(self.right.output),
        };
        self.pwm
    }

    /// The PWM the motors have now.
    pub fn pwm(&self) -> Pwm {
        self.pwm
    }

    /// Whether the PID is on (after a non-zero `m`, until a stop or auto-stop).
    pub fn is_moving(&self) -> bool {
        self.moving
    }

    /// The targets of the last `m`, ticks per frame (0 after a stop).
    pub fn targets(&self) -> (i64, i64) {
        (
            self.left.target_ticks_per_frame,
            self.right.target_ticks_per_frame,
        )
    }

    /// The PID gains in use.
    pub fn gains(&self) -> PidGains {
        self.gains
    }

    /// What was received so far.
    pub fn stats(&self) -> DeviceStats {
        self.stats
    }

    /// Fault injection: carry out commands but answer nothing (a broken TX line).
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    /// Fault injection: answer with each reply's bytes corrupted (line ends kept, so the
    /// host sees whole but unreadable lines).
    pub fn set_garbled(&mut self, garbled: bool) {
        self.garbled = garbled;
    }

    fn execute(&mut self, command: Command, now_s: f64) -> ReplyBytes {
        match command {
            Command::ReadEncoders => {
                let (left, right) = self.encoder_counts();
                return Reply::Encoders { left, right }.encode();
            }
            Command::ResetEncoders => {
                self.offset = self.world_counts;
                self.reset_pid();
            }
            Command::MotorSpeeds { left, right } => {
                self.last_motor_command_s = Some(now_s);
                if left == 0 && right == 0 {
                    self.pwm = Pwm::default();
                    self.reset_pid();
                    self.moving = false;
                } else {
                    self.moving = true;
                }
                self.left.target_ticks_per_frame = i64::from(left);
                self.right.target_ticks_per_frame = i64::from(right);
            }
            Command::RawPwm { left, right } => {
                self.last_motor_command_s = Some(now_s);
                self.reset_pid();
                self.moving = false;
                self.pwm = Pwm {
                    left: left.clamp(-MAX_PWM, MAX_PWM),
                    right: right.clamp(-MAX_PWM, MAX_PWM),
                };
            }
            Command::UpdatePid(gains) => self.gains = gains,
        }
        Reply::Ok.encode()
    }

    fn send<W: Write>(&self, mut line: ReplyBytes, reply: &mut W) -> io::Result<()> {
        if self.silent {
            return Ok(());
        }
        if self.garbled {
            for byte in line.as_mut_bytes() {
                if !matches!(byte, b'\r' | b'\n') {
                    // High bit set: never a digit, space or letter of a valid reply.
                    *byte |= 0x80;
                }
            }
        }
        reply.write_all(line.as_bytes())
    }

    /// `resetPID` for both motors.
    fn reset_pid(&mut self) {
        let (left, right) = self.encoder_counts();
        self.left.reset(left);
        self.right.reset(right);
    }

    fn check_auto_stop(&mut self, now_s: f64) {
        let Some(last) = self.last_motor_command_s else {
            return;
        };
        // Strictly more than the interval, as the firmware's `>`.
        if now_s - last > self.params.auto_stop_s {
            self.pwm = Pwm::default();
            self.moving = false;
            self.left.target_ticks_per_frame = 0;
            self.right.target_ticks_per_frame = 0;
        }
    }
}

fn clamp_pwm(output: i64) -> i32 {
    // The PID already clamps to ±255; this only makes the narrowing obviously lossless.
    output.clamp(-i64::from(MAX_PWM), i64::from(MAX_PWM)) as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(device: &mut EmulatedController, bytes: &[u8], now_s: f64) -> Vec<u8> {
        let mut reply = Vec::new();
        device.feed(bytes, now_s, &mut reply).unwrap();
        reply
    }

    #[test]
    fn encoders_are_reported_and_reset() {
        let mut d = EmulatedController::new(EmulatedParams::default());
        d.set_encoder_counts(1000, -250);
        assert_eq!(feed(&mut d, b"e\r", 0.0), b"1000 -250\r\n");
        assert_eq!(feed(&mut d, b"r\r", 0.0), b"OK\r\n");
        assert_eq!(feed(&mut d, b"e\r", 0.0), b"0 0\r\n");
        d.set_encoder_counts(1010, -260);
        assert_eq!(feed(&mut d, b"e\r", 0.0), b"10 -10\r\n");
    }

    #[test]
    fn any_chunking_gives_the_same_replies() {
        let stream = b"e\rm 3 4\rq\r\re\r";
        let mut whole = EmulatedController::new(EmulatedParams::default());
        let expected = feed(&mut whole, stream, 0.0);
        assert_eq!(
            expected,
            b"0 0\r\nOK\r\nInvalid Command\r\nInvalid Command\r\n0 0\r\n"
        );
        for chunk in 1..stream.len() {
            let mut d = EmulatedController::new(EmulatedParams::default());
            let mut out = Vec::new();
            for part in stream.chunks(chunk) {
                out.extend(feed(&mut d, part, 0.0));
            }
            assert_eq!(out, expected, "chunks of {chunk}");
        }
        assert_eq!(
            whole.stats(),
            DeviceStats {
                commands: 3,
                invalid: 2
            }
        );
    }

    #[test]
    fn m_turns_the_pid_on_and_m_0_0_stops_at_once() {
        let mut d = EmulatedController::new(EmulatedParams::default());
        assert_eq!(feed(&mut d, b"m 10 -10\r", 0.0), b"OK\r\n");
        assert!(d.is_moving());
        assert_eq!(d.targets(), (10, -10));
        // Wheels still: error 10 ticks, output += 20 * 10 / 50 = 4 per frame.
        assert_eq!(d.pid_frame(0.0), Pwm { left: 4, right: -4 });
        assert_eq!(d.pid_frame(0.033), Pwm { left: 8, right: -8 });
        feed(&mut d, b"m 0 0\r", 0.05);
        assert!(!d.is_moving());
        assert_eq!(d.pwm(), Pwm::default());
        assert_eq!(d.pid_frame(0.066), Pwm::default());
    }

    #[test]
    fn the_pid_is_the_firmwares_integer_pid() {
        let mut d = EmulatedController::new(EmulatedParams::default());
        feed(&mut d, b"m 5 5\r", 0.0);
        // Frame 1: input 0, error 5: (100 - 0) / 50 = 2.
        assert_eq!(d.pid_frame(0.0).left, 2);
        // Frame 2: input 7, error -2, d_input 7: (-40 - 84) / 50 = -2 (truncated).
        d.set_encoder_counts(7, 0);
        let pwm = d.pid_frame(0.033);
        assert_eq!(pwm.left, 0);
        assert_eq!(pwm.right, 4);
        // Frame 3: input 2, error 3, d_input -5: (60 + 60) / 50 = 2.
        d.set_encoder_counts(9, 0);
        assert_eq!(d.pid_frame(0.066).left, 2);
        // Within 2 ticks of the target nothing changes (20 * 2 / 50 == 0).
        d.set_encoder_counts(13, 0);
        assert_eq!(d.pid_frame(0.1).left, 2);
        d.set_encoder_counts(17, 0);
        assert_eq!(d.pid_frame(0.133).left, 2);
    }

    #[test]
    fn the_output_is_clamped_to_255() {
        let mut d = EmulatedController::new(EmulatedParams::default());
        feed(&mut d, b"m 1000 -1000\r", 0.0);
        for i in 0..20 {
            d.pid_frame(f64::from(i) / 30.0);
        }
        assert_eq!(
            d.pwm(),
            Pwm {
                left: 255,
                right: -255
            }
        );
    }

    #[test]
    fn o_sets_raw_pwm_clamped_and_the_pid_leaves_it_alone() {
        let mut d = EmulatedController::new(EmulatedParams::default());
        feed(&mut d, b"m 10 10\r", 0.0);
        d.pid_frame(0.0);
        assert_eq!(feed(&mut d, b"o 300 -80\r", 0.1), b"OK\r\n");
        assert!(!d.is_moving());
        assert_eq!(d.targets(), (0, 0));
        d.set_encoder_counts(50, 50);
        assert_eq!(
            d.pid_frame(0.2),
            Pwm {
                left: 255,
                right: -80
            }
        );
        assert_eq!(
            d.pid_frame(1.0),
            Pwm {
                left: 255,
                right: -80
            }
        );
    }

    #[test]
    fn auto_stop_fires_strictly_after_2_s_without_a_motor_command() {
        let mut d = EmulatedController::new(EmulatedParams::default());
        feed(&mut d, b"m 5 5\r", 10.0);
        let mut now = 10.0;
        while now <= 12.0 {
            d.pid_frame(now);
            now += 0.25;
        }
        assert!(d.is_moving());
        assert_ne!(d.pwm(), Pwm::default());
        // Encoder reads do not count as motor commands.
        feed(&mut d, b"e\r", 12.0);
        assert_eq!(d.pid_frame(12.01), Pwm::default());
        assert!(!d.is_moving());
        assert_eq!(d.targets(), (0, 0));
        // A new m starts again.
        feed(&mut d, b"m 5 5\r", 13.0);
        assert!(d.is_moving());
        assert_ne!(d.pid_frame(13.0), Pwm::default());
    }

    #[test]
    fn auto_stop_also_ends_raw_pwm() {
        let mut d = EmulatedController::new(EmulatedParams::default());
        feed(&mut d, b"o 100 100\r", 0.0);
        assert_eq!(d.pid_frame(2.0).left, 100);
        assert_eq!(d.pid_frame(2.001), Pwm::default());
    }

    #[test]
    fn silent_carries_out_but_does_not_answer() {
        let mut d = EmulatedController::new(EmulatedParams::default());
        d.set_silent(true);
        assert!(feed(&mut d, b"o 10 10\re\r", 0.0).is_empty());
        assert_eq!(
            d.pwm(),
            Pwm {
                left: 10,
                right: 10
            }
        );
        d.set_silent(false);
        assert_eq!(feed(&mut d, b"e\r", 0.0), b"0 0\r\n");
    }

    #[test]
    fn garbled_replies_keep_their_line_ends_only() {
        let mut d = EmulatedController::new(EmulatedParams::default());
        d.set_garbled(true);
        let out = feed(&mut d, b"e\r", 0.0);
        assert_eq!(out, b"\xb0\xa0\xb0\r\n");
        assert!(super::super::protocol::parse_reply(&out[..out.len() - 1]).is_err());
    }

    #[test]
    fn u_sets_the_gains() {
        let mut d = EmulatedController::new(EmulatedParams::default());
        assert_eq!(feed(&mut d, b"u 50:12:1:50\r", 0.0), b"OK\r\n");
        assert_eq!(
            d.gains(),
            PidGains {
                kp: 50,
                kd: 12,
                ki: 1,
                ko: 50
            }
        );
        // Ko 0 does not divide by zero.
        feed(&mut d, b"u 1:1:1:0\rm 5 5\r", 0.0);
        assert_eq!(d.pid_frame(0.0), Pwm::default());
    }

    #[test]
    fn pwm_maps_to_wheel_speed() {
        assert_eq!(pwm_to_wheel_speed(255, 10.0), 10.0);
        assert_eq!(pwm_to_wheel_speed(-510, 10.0), -10.0);
        assert!((pwm_to_wheel_speed(51, 10.0) - 2.0).abs() < 1e-12);
        let p = EmulatedParams::default();
        assert_eq!(p.counts_for_angle(core::f64::consts::TAU), 1200);
        assert_eq!(p.counts_for_angle(-0.001), -1);
        assert_eq!(p.counts_for_angle(f64::NAN), 0);
    }

    /// The closed loop: the firmware's PID driving a first-order wheel (time constant
    /// 0.1 s, 10 rad/s at full PWM), stepped at 30 Hz. Returns the mean ticks per frame
    /// over the last `frames / 2` frames.
    fn closed_loop(gains: PidGains, target: i32, frames: usize) -> f64 {
        let params = EmulatedParams {
            gains,
            ..EmulatedParams::default()
        };
        let mut d = EmulatedController::new(params);
        let dt = params.frame_period_s();
        let tau = 0.1;
        let max_speed = 10.0;
        let (mut angle, mut speed) = (0.0f64, 0.0f64);
        let mut counts = Vec::with_capacity(frames);
        let mut now = 0.0;
        let mut reply = Vec::new();
        for frame in 0..frames {
            if frame % 30 == 0 {
                // Keep the auto-stop away, as the host's 30 Hz `m` does.
                let cmd = Command::MotorSpeeds {
                    left: target,
                    right: target,
                };
                d.feed(cmd.encode().as_bytes(), now, &mut reply).unwrap();
            }
            let count = params.counts_for_angle(angle);
            counts.push(count);
            d.set_encoder_counts(count, count);
            let pwm = d.pid_frame(now);
            let commanded = pwm_to_wheel_speed(pwm.left, max_speed);
            // First-order wheel, integrated in substeps.
            let substeps = 10;
            let h = dt / f64::from(substeps);
            for _ in 0..substeps {
                speed += (commanded - speed) * (1.0 - (-h / tau).exp());
                angle += speed * h;
            }
            now += dt;
        }
        let half = frames / 2;
        (counts[frames - 1] - counts[half]) as f64 / (frames - 1 - half) as f64
    }

    #[test]
    fn closed_loop_with_the_default_gains_settles_in_the_dead_band() {
        let mean = closed_loop(PidGains::default(), 5, 900);
        eprintln!("default gains: mean {mean} ticks/frame for a target of 5");
        // The firmware's defaults change nothing for errors of 2 ticks or less, and
        // the speed settles below the target (measured: about 4.2 ticks per frame).
        assert!((3.0..=5.0).contains(&mean), "mean {mean} ticks/frame");
    }

    #[test]
    fn closed_loop_with_an_integral_term_tracks_within_10_percent() {
        let gains = PidGains {
            ki: 1,
            ..PidGains::default()
        };
        let mean = closed_loop(gains, 5, 900);
        eprintln!("Ki 1: mean {mean} ticks/frame for a target of 5");
        assert!((mean - 5.0).abs() <= 0.5, "mean {mean} ticks/frame");
        let gains = PidGains {
            kp: 50,
            ..PidGains::default()
        };
        let mean = closed_loop(gains, 5, 900);
        eprintln!("Kp 50: mean {mean} ticks/frame for a target of 5");
        assert!((mean - 5.0).abs() <= 0.5, "mean {mean} ticks/frame");
    }
}

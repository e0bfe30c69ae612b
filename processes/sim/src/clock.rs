//! [`SimClock`]: when the simulator steps, and with which wheel command.
//!
//! - *Lockstep*: tick k is applied with the wheel command whose origin stamp is tick k's
//!   scan stamp (the command the scan caused); watchdog and e-stop commands start chains of
//!   their own and are never taken for it. No such command within the stall timeout (wall
//!   time) is a stall.
//! - *Realtime*: tick k is applied at its deadline, `(k + 1) x dt / speed` wall seconds
//!   after the episode started, with the newest command received by then (held from tick to
//!   tick, zero at the start of an episode).
//!
//! Either way the end-to-end latency (scan published -> the command it caused received) of
//! each command caused by a scan goes into a [`Latency`] histogram.
//!
//! The clock does not wait itself: the main hands it every command as it arrives and asks
//! [`SimClock::poll`] what to do, which says apply, wait (how long at most), or stalled.
//!
//! ```
//! use std::time::{Duration, Instant};
//! use floe_sim::clock::{ClockStep, SimClock};
//! use shared_types::{Header, WheelCommand};
//!
//! let mut clock = SimClock::lockstep(Duration::from_secs(10));
//! let t0 = Instant::now();
//! clock.start_episode(t0);
//! clock.start_tick(0, 1_000, t0);
//! assert!(matches!(clock.poll(t0), ClockStep::Wait(_)));
//! let scan = Header::at(1_000);
//! let watchdog = WheelCommand { header: Header::at(1_500), ..WheelCommand::default() };
//! clock.on_wheel_command(&watchdog, 1_600);
//! assert!(matches!(clock.poll(t0), ClockStep::Wait(_))); // not this tick's command
//! let cmd = WheelCommand { header: Header::caused_by(2_000, &scan), left_rad_s: 1.0, right_rad_s: 1.0, ..WheelCommand::default() };
//! clock.on_wheel_command(&cmd, 2_100);
//! let ClockStep::Apply(wheels) = clock.poll(t0) else { panic!() };
//! assert_eq!(wheels.left, 1.0);
//! assert_eq!(clock.latency().count(), 1);
//! ```

use std::time::{Duration, Instant};

use shared_types::WheelCommand;
use sim::robot::WheelSpeeds;

use crate::{Latency, SimCore};

/// The longest single wait [`SimClock::poll`] asks for, so a main notices a shutdown request.
pub const MAX_WAIT: Duration = Duration::from_millis(100);

/// How the clock steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClockPolicy {
    /// Wait for the command of each tick's scan; give up after `stall_timeout` without it.
    Lockstep { stall_timeout: Duration },
    /// Follow the wall clock, `speed` simulated seconds per wall second, ticks `dt_s` apart.
    Realtime { dt_s: f64, speed: f64 },
}

/// What the main does next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClockStep {
    /// Apply these wheel speeds (sanitised: finite) and advance one tick.
    Apply(WheelSpeeds),
    /// Wait for a wheel command at most this long, then poll again.
    Wait(Duration),
    /// Lockstep: no command for `tick` within `seconds` of wall time.
    Stalled { tick: u64, seconds: f64 },
}

/// The simulator's clock: the tick under way, the command for it, the latency histogram.
#[derive(Debug, Clone)]
pub struct SimClock {
    policy: ClockPolicy,
    latency: Latency,
    episode_started: Instant,
    tick: u64,
    tick_started: Instant,
    /// The scan stamp of the tick under way (the origin its command carries).
    stamp_ns: u64,
    /// Lockstep: the command of the tick under way, once it came.
    found: Option<WheelSpeeds>,
    /// Realtime: the newest command.
    newest: WheelSpeeds,
}

impl SimClock {
    pub fn new(policy: ClockPolicy) -> Self {
        let now = Instant::now();
        Self {
            policy,
            latency: Latency::new(),
            episode_started: now,
            tick: 0,
            tick_started: now,
            stamp_ns: 0,
            found: None,
            newest: WheelSpeeds::ZERO,
        }
    }

    /// [`ClockPolicy::Lockstep`].
    pub fn lockstep(stall_timeout: Duration) -> Self {
        Self::new(ClockPolicy::Lockstep { stall_timeout })
    }

    /// [`ClockPolicy::Realtime`]; `speed` must be positive (the main checks its flag).
    pub fn realtime(dt_s: f64, speed: f64) -> Self {
        Self::new(ClockPolicy::Realtime { dt_s, speed })
    }

    pub fn policy(&self) -> ClockPolicy {
        self.policy
    }

    /// A new episode starts at `now`: the latency histogram restarts, the wheels from rest.
    pub fn start_episode(&mut self, now: Instant) {
        self.latency.reset();
        self.episode_started = now;
        self.newest = WheelSpeeds::ZERO;
        self.found = None;
    }

    /// Tick `tick` was published at `now`, its scan stamped `stamp_ns`.
    pub fn start_tick(&mut self, tick: u64, stamp_ns: u64, now: Instant) {
        self.tick = tick;
        self.stamp_ns = stamp_ns;
        self.tick_started = now;
        self.found = None;
    }

    /// A `wheel_cmd` sample received at `now_ns` (monotonic).
    pub fn on_wheel_command(&mut self, cmd: &WheelCommand, now_ns: u64) {
        let wheels = SimCore::command_of(cmd.left_rad_s, cmd.right_rad_s);
        let origin = cmd.header.origin_stamp_ns;
        match self.policy {
            ClockPolicy::Lockstep { .. } => {
                if origin == self.stamp_ns {
                    if self.found.is_none() {
                        self.latency.record_ns(now_ns.saturating_sub(origin));
                    }
                    self.found = Some(wheels);
                }
            }
            ClockPolicy::Realtime { .. } => {
                if origin != cmd.header.stamp_ns {
                    // caused by a scan (not a watchdog or e-stop command)
                    self.latency.record_ns(now_ns.saturating_sub(origin));
                }
                self.newest = wheels;
            }
        }
    }

    /// What to do at `now`: apply a command, wait, or give up (lockstep stall).
    pub fn poll(&self, now: Instant) -> ClockStep {
        match self.policy {
            ClockPolicy::Lockstep { stall_timeout } => match self.found {
                Some(wheels) => ClockStep::Apply(wheels),
                None if now.saturating_duration_since(self.tick_started) > stall_timeout => {
                    ClockStep::Stalled {
                        tick: self.tick,
                        seconds: stall_timeout.as_secs_f64(),
                    }
                }
                None => ClockStep::Wait(MAX_WAIT),
            },
            ClockPolicy::Realtime { dt_s, speed } => {
                let due_s = (self.tick + 1) as f64 * dt_s / speed;
                // a deadline beyond what Instant holds never comes: keep waiting
                let Some(deadline) = Duration::try_from_secs_f64(due_s.max(0.0))
                    .ok()
                    .and_then(|d| self.episode_started.checked_add(d))
                else {
                    return ClockStep::Wait(MAX_WAIT);
                };
                if now >= deadline {
                    ClockStep::Apply(self.newest)
                } else {
                    ClockStep::Wait((deadline - now).min(MAX_WAIT))
                }
            }
        }
    }

    /// The end-to-end latency recorded this episode.
    pub fn latency(&self) -> &Latency {
        &self.latency
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::Header;

    fn cmd(origin: u64, stamp: u64, left: f32) -> WheelCommand {
        WheelCommand {
            header: Header {
                seq: 0,
                stamp_ns: stamp,
                origin_stamp_ns: origin,
            },
            left_rad_s: left,
            right_rad_s: left,
            ..WheelCommand::default()
        }
    }

    #[test]
    fn lockstep_applies_the_command_of_the_ticks_scan() {
        let mut c = SimClock::lockstep(Duration::from_secs(10));
        let t0 = Instant::now();
        c.start_episode(t0);
        c.start_tick(0, 100, t0);
        c.on_wheel_command(&cmd(50, 60, 9.0), 110); // an older tick's
        c.on_wheel_command(&cmd(120, 120, 8.0), 125); // the watchdog's
        assert_eq!(c.poll(t0), ClockStep::Wait(MAX_WAIT));
        c.on_wheel_command(&cmd(100, 130, 2.0), 140);
        c.on_wheel_command(&cmd(130, 130, 7.0), 150); // a later watchdog changes nothing
        assert_eq!(
            c.poll(t0),
            ClockStep::Apply(WheelSpeeds {
                left: 2.0,
                right: 2.0
            })
        );
        assert_eq!(c.latency().count(), 1);
        assert_eq!(c.latency().summary().max, 0.04); // 40 ns
        // the next tick waits for its own command again
        c.start_tick(1, 200, t0);
        assert_eq!(c.poll(t0), ClockStep::Wait(MAX_WAIT));
        c.on_wheel_command(&cmd(200, 210, f32::NAN), 220);
        assert_eq!(
            c.poll(t0),
            ClockStep::Apply(WheelSpeeds {
                left: 0.0,
                right: 0.0
            })
        );
    }

    #[test]
    fn lockstep_stalls_without_the_command() {
        let mut c = SimClock::lockstep(Duration::from_millis(500));
        let t0 = Instant::now();
        c.start_episode(t0);
        c.start_tick(7, 100, t0);
        assert_eq!(
            c.poll(t0 + Duration::from_millis(400)),
            ClockStep::Wait(MAX_WAIT)
        );
        assert_eq!(
            c.poll(t0 + Duration::from_millis(600)),
            ClockStep::Stalled {
                tick: 7,
                seconds: 0.5
            }
        );
    }

    #[test]
    fn realtime_applies_the_newest_command_at_each_deadline() {
        let mut c = SimClock::realtime(0.1, 2.0); // a tick every 50 ms of wall time
        let t0 = Instant::now();
        c.start_episode(t0);
        c.start_tick(0, 100, t0);
        assert_eq!(
            c.poll(t0 + Duration::from_millis(20)),
            ClockStep::Wait(Duration::from_millis(30))
        );
        assert_eq!(
            c.poll(t0 + Duration::from_millis(50)),
            ClockStep::Apply(WheelSpeeds::ZERO)
        );
        c.on_wheel_command(&cmd(100, 130, 1.0), 140);
        c.on_wheel_command(&cmd(150, 150, 0.5), 160); // the watchdog's: newest, no latency
        assert_eq!(c.latency().count(), 1);
        c.start_tick(1, 200, t0 + Duration::from_millis(50));
        assert!(matches!(
            c.poll(t0 + Duration::from_millis(60)),
            ClockStep::Wait(_)
        ));
        // the newest command is held (a watchdog command is a command too)
        assert_eq!(
            c.poll(t0 + Duration::from_millis(100)),
            ClockStep::Apply(WheelSpeeds {
                left: 0.5,
                right: 0.5
            })
        );
        c.start_episode(t0 + Duration::from_secs(1));
        c.start_tick(0, 300, t0 + Duration::from_secs(1));
        assert_eq!(
            c.poll(t0 + Duration::from_millis(1050)),
            ClockStep::Apply(WheelSpeeds::ZERO)
        );
        assert_eq!(c.latency().count(), 0);
    }
}

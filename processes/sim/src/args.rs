//! `floe-sim`'s flags ([`SimArgs`]): the common process flags plus the world's seed, the
//! clock and the run's length.
//!
//! ```
//! use clap::Parser;
//! use floe_sim::SimArgs;
//! let args = SimArgs::try_parse_from(["floe-sim", "--clock", "lockstep", "--seed", "4"]).unwrap();
//! assert_eq!((args.seed, args.episodes), (4, 1));
//! assert!(SimArgs::try_parse_from(["floe-sim", "--speed", "0"]).is_err());
//! for huge in [["--speed", "1e9"], ["--ready-timeout", "1e300"], ["--stall-timeout", "NaN"]] {
//!     let e = SimArgs::try_parse_from(["floe-sim", huge[0], huge[1]]).unwrap_err();
//!     assert!(e.to_string().contains("must be from"), "{e}");
//! }
//! let e = SimArgs::try_parse_from(["floe-sim", "--speed", "-1"]).unwrap_err();
//! assert!(e.to_string().contains("must be from 0.001 to 1000"), "{e}");
//! ```

use std::time::Duration;

use clap::Parser;
use floe_runtime::{ClockMode, ProcessArgs, positive_f32, seconds_f64, speed_factor};
use sim::scenario::Scenario;

use crate::{SimClock, SimCore};

#[derive(Parser, Debug)]
#[command(name = "floe-sim", version, about = "The simulated world and LIDAR as a floe process")]
#[command(allow_negative_numbers = true)]
pub struct SimArgs {
    #[command(flatten)]
    pub common: ProcessArgs,
    /// Seed of the first episode (episode k uses seed + k).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// realtime (wall clock times --speed) or lockstep (deterministic).
    #[arg(long, default_value = "realtime")]
    pub clock: ClockMode,
    /// Realtime speed factor (simulated seconds per wall second, 0.001 to 1000).
    #[arg(long, default_value_t = 1.0, value_parser = speed_factor)]
    pub speed: f64,
    /// Episodes to run back to back.
    #[arg(long, default_value_t = 1)]
    pub episodes: u32,
    /// Override the scenario's timeout, simulated seconds.
    #[arg(long, value_parser = positive_f32)]
    pub max_sim_seconds: Option<f32>,
    /// Seconds to wait for floe-drive, floe-slam and floe-policy to open their ports.
    #[arg(long, default_value_t = 30.0, value_parser = seconds_f64)]
    pub ready_timeout: f64,
    /// Start at once, without waiting for the other processes.
    #[arg(long)]
    pub no_wait_ready: bool,
    /// Lockstep: give up when no wheel command arrives for this many wall seconds.
    #[arg(long, default_value_t = 10.0, value_parser = seconds_f64)]
    pub stall_timeout: f64,
    /// Stop after this many ticks in all (summed over episodes; the episode then under way
    /// is reported as it stands). For soak runs.
    #[arg(long)]
    pub max_total_ticks: Option<u64>,
    /// Write the ground-truth trajectory here as CSV (episode,tick,x,y,theta; exact f32 values).
    #[arg(long)]
    pub trajectory: Option<std::path::PathBuf>,
    /// Emulate the paper's robot instead: an RPLIDAR and a ROSArduinoBridge motor
    /// controller on pseudo-terminals linked as DIR/rplidar and DIR/motors, for floe-lidar
    /// and `floe-drive --motors serial:DIR/motors` (real time, one episode).
    #[arg(long, value_name = "DIR")]
    pub emulate: Option<std::path::PathBuf>,
    /// With --emulate: device faults, KIND@START[+DURATION] in seconds (lidar-close,
    /// lidar-health, lidar-garbage, motor-silent, motor-garbled); repeatable or
    /// comma-separated.
    #[arg(long, requires = "emulate", value_delimiter = ',')]
    pub fault: Vec<crate::emulate::Fault>,
    /// With --emulate: do not publish the scenario's goal (set one with `floe goal`).
    #[arg(long, requires = "emulate")]
    pub no_goal: bool,
}

impl SimArgs {
    /// The world to run: `--scenario` (its timeout replaced by `--max-sim-seconds`), or a
    /// new generated world every episode for `random`.
    pub fn core(&self) -> Result<SimCore, floe_runtime::FileError> {
        if self.common.scenario == crate::RANDOM_PER_EPISODE {
            return Ok(SimCore::random_worlds(self.seed));
        }
        let mut scenario = Scenario::load(&self.common.scenario)?;
        if let Some(t) = self.max_sim_seconds {
            scenario.max_sim_seconds = t;
        }
        Ok(SimCore::new(scenario, self.seed))
    }

    /// The clock `--clock` asks for, for a world stepping `dt_s` simulated seconds a tick.
    pub fn clock(&self, dt_s: f64) -> SimClock {
        match self.clock {
            ClockMode::Lockstep => SimClock::lockstep(seconds(self.stall_timeout)),
            ClockMode::Realtime => SimClock::realtime(dt_s, self.speed),
        }
    }

    /// How long to wait for the other processes' ports.
    pub fn ready_timeout(&self) -> Duration {
        seconds(self.ready_timeout)
    }

    /// Whether `ticks` (summed over episodes) reached `--max-total-ticks`.
    pub fn out_of_ticks(&self, ticks: u64) -> bool {
        self.max_total_ticks.is_some_and(|m| ticks >= m)
    }
}

/// A flag's seconds as a duration (the flags' parser bounds them).
fn seconds(s: f64) -> Duration {
    Duration::from_secs_f64(s.clamp(floe_runtime::MIN_SECONDS, floe_runtime::MAX_SECONDS))
}

//! `floe-sim`'s flags ([`SimArgs`]): the common process flags plus the world's seed, the
//! clock and the run's length.
//!
//! ```
//! use clap::Parser;
//! use floe_sim::SimArgs;
//! let args = SimArgs::try_parse_from(["floe-sim", "--clock", "lockstep", "--seed", "4"]).unwrap();
//! assert_eq!((args.seed, args.episodes), (4, 1));
//! assert!(SimArgs::try_parse_from(["floe-sim", "--speed", "0"]).is_err());
//! ```

use clap::Parser;
use floe_runtime::{ClockMode, ProcessArgs, positive_f32, positive_f64};

#[derive(Parser, Debug)]
#[command(
    name = "floe-sim",
    version,
    about = "The simulated world and LIDAR as a floe process"
)]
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
    /// Realtime speed factor (simulated seconds per wall second).
    #[arg(long, default_value_t = 1.0, value_parser = positive_f64)]
    pub speed: f64,
    /// Episodes to run back to back.
    #[arg(long, default_value_t = 1)]
    pub episodes: u32,
    /// Override the scenario's timeout, simulated seconds.
    #[arg(long, value_parser = positive_f32)]
    pub max_sim_seconds: Option<f32>,
    /// Seconds to wait for floe-drive, floe-slam and floe-policy to open their ports.
    #[arg(long, default_value_t = 30.0, value_parser = positive_f64)]
    pub ready_timeout: f64,
    /// Start at once, without waiting for the other processes.
    #[arg(long)]
    pub no_wait_ready: bool,
    /// Lockstep: give up when no wheel command arrives for this many wall seconds.
    #[arg(long, default_value_t = 10.0, value_parser = positive_f64)]
    pub stall_timeout: f64,
    /// Stop after this many ticks in all (summed over episodes; the episode then under way
    /// is reported as it stands). For soak runs.
    #[arg(long)]
    pub max_total_ticks: Option<u64>,
    /// Write the ground-truth trajectory here as CSV (episode,tick,x,y,theta; exact f32 values).
    #[arg(long)]
    pub trajectory: Option<std::path::PathBuf>,
}

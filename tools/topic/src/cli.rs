//! The command line of `floe topic`: global flags, the subcommands and their options.
//!
//! ```
//! use clap::Parser;
//! use floe_topic::cli::{Cli, Command};
//! let cli = Cli::parse_from(["floe topic", "--ns", "lab", "hz", "scan", "--window", "10"]);
//! assert_eq!(cli.ns.as_deref(), Some("lab"));
//! let Command::Hz(o) = cli.command else { unreachable!() };
//! assert_eq!((o.tap.topic.as_str(), o.window), ("scan", 10));
//! ```

use clap::{Args, Parser, Subcommand};

// `floe topic`: global flags and the subcommand.
#[derive(Parser, Debug)]
#[command(
    name = "floe topic",
    version,
    about = "Inspect live floe topics without disturbing the stack",
    long_about = "Inspect live floe topics without disturbing the stack: a tap takes one of the spare \
subscriber slots every topic keeps, polls (no wake-up events for the publishers to send) and, \
when it falls behind, loses its oldest samples (counted as missed) instead of holding anyone up.",
    after_help = "Across the network: floe topic list|echo|hz|delay|bw --zenoh tcp/HOST:7447 ... reads a robot through its bridge."
)]
pub struct Cli {
    /// Namespace of the stack (default: $FLOE_NS, else "default").
    #[arg(long, global = true)]
    pub ns: Option<String>,
    /// Run at normal priority. By default a tap runs in the idle scheduling class, so it only
    /// uses CPU time the stack leaves (under full load it then loses samples, counted as
    /// missed, rather than slowing the stack).
    #[arg(long, global = true)]
    pub no_idle: bool,
    #[command(subcommand)]
    pub command: Command,
}

// Options of every command that taps one topic.
#[derive(Args, Clone, Debug)]
pub struct TapOpts {
    /// The topic (scan, wheel_ticks, ground_truth, episode, grid, trajectory_occupancy,
    /// pose_estimate, odom, goal, action, wheel_cmd, estop).
    pub topic: String,
    /// Wait for the topic to appear instead of failing when it does not exist.
    #[arg(long)]
    pub wait: bool,
    /// Stop after this many seconds.
    #[arg(long, value_parser = floe_runtime::seconds_f64, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Poll period of the tap, milliseconds.
    #[arg(long, default_value_t = 1.0, value_parser = floe_runtime::milliseconds, allow_negative_numbers = true)]
    pub poll_ms: f64,
}

// Options of the statistics commands (hz, delay, bw).
#[derive(Args, Clone, Debug)]
pub struct StatOpts {
    #[command(flatten)]
    pub tap: TapOpts,
    /// Samples in the sliding window.
    #[arg(long, default_value_t = 100)]
    pub window: usize,
    /// Seconds between reports.
    #[arg(long, default_value_t = 1.0, value_parser = floe_runtime::seconds_f64, allow_negative_numbers = true)]
    pub interval: f64,
    /// One JSON object per report.
    #[arg(long)]
    pub json: bool,
}

// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Every floe topic of the namespace: type and version, size, publishers, subscribers.
    List {
        /// Every namespace, not just one.
        #[arg(long)]
        all_ns: bool,
        /// Also measure each topic's rate (taps every topic for --rate-window seconds).
        #[arg(long)]
        rate: bool,
        /// Seconds to measure rates over.
        #[arg(long, default_value_t = 1.0, value_parser = floe_runtime::seconds_f64, allow_negative_numbers = true)]
        rate_window: f64,
        /// JSON array instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// One topic: its type, size, QoS, and the processes that have it open.
    Info {
        /// The topic.
        topic: String,
        /// JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Print samples as they arrive, decoded.
    Echo {
        #[command(flatten)]
        tap: TapOpts,
        /// Stop after this many samples.
        #[arg(long, short = 'n')]
        count: Option<u64>,
        /// One JSON object per line.
        #[arg(long)]
        json: bool,
        /// Print only this field (dotted path: ranges, header.stamp_ns, ranges.180).
        #[arg(long)]
        field: Option<String>,
        /// Print the raw payload bytes (works for any type, even one this build does not know).
        #[arg(long)]
        raw: bool,
    },
    /// Rate of a topic: samples per second, min/max/std of the period over a window.
    Hz(StatOpts),
    /// Age of each sample when it arrives, from its header stamp (and from its origin scan).
    Delay(StatOpts),
    /// Bandwidth of a topic.
    Bw(StatOpts),
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn defaults() {
        let cli = Cli::parse_from(["floe topic", "echo", "scan"]);
        let Command::Echo {
            tap,
            count,
            json,
            field,
            raw,
        } = cli.command
        else {
            panic!("not echo");
        };
        assert_eq!(tap.poll_ms, 1.0);
        assert!(!tap.wait && tap.duration.is_none() && count.is_none());
        assert!(!json && field.is_none() && !raw);
    }
}

//! The command line of `floe map` and its checks.
//!
//! ```
//! use clap::Parser;
//! use floe_map::cli::Args;
//! let args = Args::parse_from(["floe map", "--cols", "4"]);
//! assert_eq!(args.check().unwrap_err().to_string(), "--cols must be within [8, 1000], got 4");
//! ```

use std::path::PathBuf;

use clap::{Parser, ValueEnum};
use shared_types::Topic;

use crate::error::MapError;

/// Which pose the robot is drawn at.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PoseSource {
    /// SLAM's pose estimate (the pose the grid was built from).
    PoseEstimate,
    /// The simulator's ground truth.
    GroundTruth,
    /// Wheel odometry.
    Odom,
}

impl PoseSource {
    /// The topic that carries this pose.
    pub fn topic(self) -> Topic {
        match self {
            PoseSource::PoseEstimate => Topic::PoseEstimate,
            PoseSource::GroundTruth => Topic::GroundTruth,
            PoseSource::Odom => Topic::Odom,
        }
    }
}

// `floe map`'s flags.
#[derive(Parser, Debug)]
#[command(
    name = "floe map",
    version,
    about = "The SLAM-lite grid, the robot, its candidate trajectories (coloured by Priority/Support occupancy) and the goal",
    long_about = "The SLAM-lite grid, the robot, its five candidate trajectories and the goal. With -o, \
waits for the grid and the robot's pose and writes a PNG: trajectories are coloured by their Priority \
occupancy from green (clear) to red (blocked), over a band coloured by their Support occupancy; the chosen \
action is thicker, shield-masked actions dashed. Without -o, a live text view (Ctrl-C to stop)."
)]
pub struct Args {
    /// Namespace of the stack (default: $FLOE_NS, else "default").
    #[arg(long)]
    pub ns: Option<String>,
    /// Write a PNG here and exit.
    #[arg(long, short = 'o')]
    pub output: Option<PathBuf>,
    /// Print one text frame and exit.
    #[arg(long)]
    pub once: bool,
    /// Width of the text view, characters.
    #[arg(long, default_value_t = 96)]
    pub cols: usize,
    /// Seconds between text frames.
    #[arg(long, default_value_t = 0.5, value_parser = floe_runtime::seconds_f64, allow_negative_numbers = true)]
    pub interval: f64,
    /// Colour the text view (default: when stdout is a terminal).
    #[arg(long)]
    pub color: Option<bool>,
    /// Which pose to draw the robot and its trajectories at.
    #[arg(long, value_enum, default_value = "pose-estimate")]
    pub pose: PoseSource,
    /// Seconds to wait for the grid and the pose.
    #[arg(long, default_value_t = 10.0, value_parser = floe_runtime::seconds_f64, allow_negative_numbers = true)]
    pub timeout: f64,
    /// With -o: print what was drawn as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Run at normal priority (by default in the idle scheduling class, like every tap).
    #[arg(long)]
    pub no_idle: bool,
}

impl Args {
    /// Checks `--timeout`, `--interval` and `--cols`.
    pub fn check(&self) -> Result<(), MapError> {
        if !(self.timeout.is_finite() && self.timeout > 0.0) {
            return Err(MapError::Timeout(self.timeout));
        }
        if !(self.interval.is_finite() && self.interval >= 0.02) {
            return Err(MapError::Interval(self.interval));
        }
        if !(8..=1000).contains(&self.cols) {
            return Err(MapError::Cols(self.cols));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Args::command().debug_assert();
    }

    #[test]
    fn checks() {
        let parse = |extra: &[&str]| Args::parse_from(["floe map"].iter().chain(extra));
        assert!(parse(&[]).check().is_ok());
        // durations are bounded where they are parsed
        for t in ["0", "-1", "1e300", "NaN"] {
            assert!(
                Args::try_parse_from(["floe map", "--timeout", t]).is_err(),
                "{t}"
            );
        }
        assert!(matches!(
            parse(&["--interval", "0.01"]).check(),
            Err(MapError::Interval(_))
        ));
        assert!(matches!(
            parse(&["--cols", "1001"]).check(),
            Err(MapError::Cols(1001))
        ));
        assert_eq!(parse(&["--pose", "odom"]).pose.topic(), Topic::Odom);
        assert_eq!(parse(&[]).pose.topic(), Topic::PoseEstimate);
    }
}

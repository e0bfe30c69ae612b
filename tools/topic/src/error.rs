//! [`CommandError`]: why a `floe topic` command failed, each variant worded as the tool
//! prints it after `floe topic: error: `.
//!
//! ```
//! use floe_topic::error::CommandError;
//! assert_eq!(CommandError::Window.to_string(), "--window must be at least 2");
//! ```

use shared_types::{DiscoveryError, ServicePath, UnknownTopic};

use crate::tap::TapError;

/// Why a `floe topic` command failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CommandError {
    /// The topic name is not one of floe's topics.
    #[error("{0}")]
    UnknownTopic(#[from] UnknownTopic),
    /// Services could not be listed.
    #[error("{0}")]
    Discovery(#[from] DiscoveryError),
    /// A tap could not be opened or read.
    #[error("{0}")]
    Tap(#[from] TapError),
    /// `--rate-window` out of range.
    #[error("--rate-window must be within (0, 3600] s, got {0}")]
    RateWindow(f64),
    /// `--poll-ms` out of range.
    #[error("--poll-ms must be within (0, 1000], got {0}")]
    PollMs(f64),
    /// `--duration` not positive.
    #[error("--duration must be positive, got {0}")]
    Duration(f64),
    /// `--wait` gave up after `--duration`.
    #[error("topic {path} did not appear within --duration {duration_s} s")]
    TopicDidNotAppear {
        /// The topic waited for.
        path: ServicePath,
        /// `--duration`, seconds.
        duration_s: f64,
    },
    /// `--count 0`.
    #[error("--count must be at least 1")]
    Count,
    /// `--field` together with `--raw`.
    #[error("--field needs decoded samples; it cannot be combined with --raw")]
    FieldWithRaw,
    /// `--field` names no field of the sample.
    #[error("no field {field:?} in {type_name} (fields: {fields})")]
    NoSuchField {
        /// The dotted path asked for.
        field: String,
        /// The sample type.
        type_name: String,
        /// The sample's fields, comma-separated.
        fields: String,
    },
    /// Fewer than `--count` samples arrived within `--duration`.
    #[error("only {printed} of {count} samples arrived within --duration")]
    TooFewSamples {
        /// Samples printed.
        printed: u64,
        /// `--count`.
        count: u64,
    },
    /// `--window` below 2.
    #[error("--window must be at least 2")]
    Window,
    /// `--interval` below 0.01 s (or not a number).
    #[error("--interval must be at least 0.01 s, got {0}")]
    Interval(f64),
}

/// How a command that runs until stopped ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// It finished (its count, its duration, or a closed stdout).
    Finished,
    /// Ctrl-C (or SIGTERM) stopped it: the tool exits with 130.
    Interrupted,
}

//! # floe-launch: the supervisor
//!
//! - [`launch_file`]: launch files (TOML), checked whole before anything starts.
//! - [`supervisor`]: start in order with readiness, multiplex output, restart by policy,
//!   shut down gracefully, report.
//! - [`up`]: `floe up`, the main job: the embedded [`DEFAULT_LAUNCH`] with a live status
//!   line, a summary and a trajectory picture.
//!
//! ```
//! for binary in ["floe-sim", "floe-drive", "floe-slam", "floe-policy"] {
//!     assert!(floe_launch::DEFAULT_LAUNCH.contains(&format!("binary = \"{binary}\"")));
//! }
//! ```

pub mod launch_file;
pub mod supervisor;
pub mod up;

/// The launch file `floe up` runs (`floe launch --print-default` prints it).
pub const DEFAULT_LAUNCH: &str = include_str!("../launch/default.toml");

//! # floe-launch: the supervisor
//!
//! - [`launch_file`]: launch files (TOML), checked whole before anything starts.
//! - [`supervisor`]: start in order with readiness, multiplex output, restart by policy,
//!   shut down gracefully, report.
//! - [`up`]: `floe up`, the main job: the embedded [`DEFAULT_LAUNCH`] with a live status
//!   line, a summary and a trajectory picture (feature `up`, on by default).
//! - [`process`]: one child process in its own process group, and the one way to stop
//!   processes (SIGINT -> SIGTERM -> SIGKILL, reaped).
//! - [`rt`]: a process's real-time settings (CPU affinity, scheduling class, `mlockall`),
//!   applied as it starts.
//! - [`stack`]: the four floe processes started from a program (tests, `floe eval --ipc`,
//!   `floe bench`): lockstep episodes with typed summaries and trajectories.
//!
//! ```
//! for binary in ["floe-sim", "floe-drive", "floe-slam", "floe-policy"] {
//!     assert!(floe_launch::DEFAULT_LAUNCH.contains(&format!("binary = \"{binary}\"")));
//! }
//! ```

pub mod launch_file;
pub mod process;
pub mod rt;
pub mod stack;
pub mod supervisor;
#[cfg(feature = "up")]
pub mod up;

/// The launch file `floe up` runs (`floe launch --print-default` prints it).
pub const DEFAULT_LAUNCH: &str = include_str!("../launch/default.toml");

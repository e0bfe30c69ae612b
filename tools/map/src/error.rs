//! [`MapError`]: why `floe map` failed, each variant worded as the tool prints it after
//! `floe map: error: `.
//!
//! ```
//! use floe_map::error::MapError;
//! assert_eq!(MapError::Timeout(0.0).to_string(), "--timeout must be positive, got 0");
//! ```

use shared_types::{Namespace, NamespaceError, NodeCreateError, OpenError, ReceiveError};
use viz::VizError;

/// Why `floe map` failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MapError {
    /// `--ns` (or `$FLOE_NS`) is not a valid namespace.
    #[error("{0}")]
    Namespace(#[from] NamespaceError),
    /// `--timeout` not positive.
    #[error("--timeout must be positive, got {0}")]
    Timeout(f64),
    /// `--interval` below 0.02 s (or not a number).
    #[error("--interval must be at least 0.02 s, got {0}")]
    Interval(f64),
    /// `--cols` out of range.
    #[error("--cols must be within [8, 1000], got {0}")]
    Cols(usize),
    /// The tap node could not be created.
    #[error("{0}")]
    Node(#[from] NodeCreateError),
    /// A tap could not be opened.
    #[error("{0}")]
    Open(#[from] OpenError),
    /// A tap could not be read.
    #[error("{0}")]
    Receive(#[from] ReceiveError),
    /// No grid arrived within `--timeout`.
    #[error(
        "no grid on floe/{ns}/grid within {timeout_s} s (is floe-slam running in namespace {ns}? `floe topic list --all-ns` shows what runs)"
    )]
    NoGrid {
        /// The namespace looked in.
        ns: Namespace,
        /// `--timeout`, seconds.
        timeout_s: f64,
    },
    /// The picture could not be drawn or written.
    #[error("{0}")]
    Picture(#[from] VizError),
}

//! The iceoryx2 configuration of every floe node, iceoryx2's log level, and the sweep for
//! dead nodes.
//!
//! floe builds its iceoryx2 [`Config`] in code ([`floe_config`]), so no process depends on a
//! config file or on its working directory. A *domain* (iceoryx2's file prefix) isolates
//! groups of processes, e.g. tests that must count or kill everything they created.
//!
//! ```
//! use shared_types::{ConfigError, cleanup_dead_nodes, floe_config};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! assert!(floe_config(Some("floe_doc_")).is_ok());
//! assert!(matches!(floe_config(Some("a/b")), Err(ConfigError::InvalidDomain { .. })));
//! let swept = cleanup_dead_nodes(Some(&format!("floe_doc_{}_", std::process::id())))?;
//! assert_eq!(swept.failed, 0);
//! # Ok(())
//! # }
//! ```

use std::sync::Once;
use std::time::Duration;

use iceoryx2::node::{NodeCleanupFailure, NodeListFailure};
use iceoryx2::prelude::*;

use super::{Ipc, iox};

/// Environment variable with iceoryx2's log level (`trace`, `debug`, `info`, `warn`, `error`,
/// `fatal`); unset means `warn`.
pub const LOG_LEVEL_ENV: &str = "FLOE_IOX2_LOG";

/// The configuration could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The domain prefix cannot be part of a file name.
    #[error("invalid iceoryx2 domain prefix {prefix:?}: it must be a valid file name")]
    InvalidDomain {
        /// The rejected prefix.
        prefix: String,
    },
}

/// [`cleanup_dead_nodes`] failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CleanupError {
    /// The configuration of the domain could not be built.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The iceoryx2 nodes of the domain could not be listed.
    #[error("cannot list the iceoryx2 nodes to sweep dead ones: {0}")]
    ListNodes(NodeListFailure),
}

/// Sets iceoryx2's log level once per process: [`LOG_LEVEL_ENV`] or `warn`.
pub(super) fn init_logging() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let level = match std::env::var(LOG_LEVEL_ENV) {
            Err(_) => LogLevel::Warn,
            Ok(v) => match v.to_ascii_lowercase().as_str() {
                "trace" => LogLevel::Trace,
                "debug" => LogLevel::Debug,
                "info" => LogLevel::Info,
                "warn" => LogLevel::Warn,
                "error" => LogLevel::Error,
                "fatal" => LogLevel::Fatal,
                _ => {
                    eprintln!(
                        "floe: ignoring {LOG_LEVEL_ENV}={v:?} (expected trace, debug, info, warn, error or fatal)"
                    );
                    LogLevel::Warn
                }
            },
        };
        // iceoryx2 falls back to its global configuration in one place floe cannot pass
        // its own to (removing a dead node whose details are unreadable), and looking that
        // up warns on stderr when no config file is found. Settle it now, quietly: the
        // fallback (iceoryx2's defaults) is only ever used for that cleanup.
        iox(|| {
            set_log_level(LogLevel::Error);
            let _ = Config::global_config();
            set_log_level(level);
        });
    });
}

/// The iceoryx2 configuration of every floe node, built in code.
///
/// `domain` replaces iceoryx2's file prefix (`iox2_`): processes only see each other within one
/// domain, which isolates e.g. tests that must count or kill everything they created. `None`
/// is the default domain shared with iceoryx2's own tools (`iox2 service list`).
pub fn floe_config(domain: Option<&str>) -> Result<Config, ConfigError> {
    iox(|| {
        let mut cfg = Config::default();
        if let Some(prefix) = domain {
            cfg.global.prefix =
                FileName::new(prefix.as_bytes()).map_err(|_| ConfigError::InvalidDomain {
                    prefix: prefix.to_owned(),
                })?;
        }
        // FloeNodeBuilder sweeps explicitly, to report what it removed.
        cfg.global.node.cleanup_dead_nodes_on_creation = false;
        cfg.global.node.cleanup_dead_nodes_on_destruction = true;
        cfg.global.service.cleanup_dead_nodes_on_open = true;
        Ok(cfg)
    })
}

/// How long a sweep waits for a dead node that another thread or process is already removing.
///
/// iceoryx2 lets one thread per process remove dead nodes at a time (a process-wide flag, not a
/// per-node lock), so a sweep that does not wait reports a node as failed whenever any other
/// thread of the process happens to be removing any dead node, even in another domain. iceoryx2
/// polls every millisecond while it waits; sweeps run at start-up or on request, never in a tick.
pub const CLEANUP_WAIT: Duration = Duration::from_millis(250);

/// What a sweep for dead nodes did.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct DeadNodeCleanup {
    /// Dead nodes whose resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be removed (no permission, or another thread or process still
    /// at it after [`CLEANUP_WAIT`]).
    pub failed: u64,
}

/// Removes the resources of every dead node (a process that died without cleaning up, e.g. by
/// `SIGKILL`) in `domain` (see [`floe_config()`]), without creating a node. A node that another
/// thread or process is removing is waited for, up to [`CLEANUP_WAIT`].
pub fn cleanup_dead_nodes(domain: Option<&str>) -> Result<DeadNodeCleanup, CleanupError> {
    init_logging();
    let cfg = floe_config(domain)?;
    let mut report = DeadNodeCleanup::default();
    iox(|| {
        Node::<Ipc>::list(&cfg, |state| {
            if let NodeState::Dead(view) = state {
                match view.blocking_remove_stale_resources(CLEANUP_WAIT) {
                    Ok(()) => report.cleaned += 1,
                    Err(NodeCleanupFailure::ResourcesAlreadyCleanedUp) => (),
                    Err(_) => report.failed += 1,
                }
            }
            CallbackProgression::Continue
        })
    })
    .map_err(CleanupError::ListNodes)?;
    Ok(report)
}

//! [`Shutdown`]: the flag a process loop checks, set by SIGINT/SIGTERM.
//!
//! There is one handler per process, so there is one flag per process: every
//! [`Shutdown::install`] returns the same process-wide flag, which the one handler sets.
//! [`Shutdown::manual`] is a flag of its own that no signal sets (for in-process use and
//! tests).
//!
//! ```
//! use floe_runtime::Shutdown;
//! let (a, b) = (Shutdown::install(), Shutdown::install());
//! a.request();
//! assert!(b.requested(), "one process, one flag");
//! assert!(!Shutdown::manual().requested());
//! ```

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// Set when the process is asked to stop (SIGINT or SIGTERM), or by [`request`](Self::request).
#[derive(Debug, Clone)]
pub struct Shutdown(Arc<AtomicBool>);

/// The process-wide flag the signal handler sets.
static SIGNALLED: OnceLock<Arc<AtomicBool>> = OnceLock::new();

impl Shutdown {
    /// Installs the SIGINT/SIGTERM handler on the first call; every call returns the same
    /// process-wide flag, set by that handler. If the handler cannot be installed (another
    /// crate installed one first) the process still gets the flag, and says so on stderr.
    pub fn install() -> Self {
        let flag = SIGNALLED.get_or_init(|| {
            let flag = Arc::new(AtomicBool::new(false));
            let set = Arc::clone(&flag);
            if let Err(e) = ctrlc::set_handler(move || set.store(true, Ordering::SeqCst)) {
                eprintln!("floe: cannot install the SIGINT/SIGTERM handler: {e}");
            }
            flag
        });
        Self(Arc::clone(flag))
    }

    /// A flag no signal sets (for tests and in-process use).
    pub fn manual() -> Self {
        Self(Arc::new(AtomicBool::new(false)))
    }

    /// Whether a stop was asked for.
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Asks for a stop (as a signal would).
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

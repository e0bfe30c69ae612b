//! What every floe process and tool `main` shares, beyond the sample contract: a shutdown
//! flag set by SIGINT/SIGTERM ([`Shutdown`]), the `main` of a process ([`process_main`]) and of
//! a tool ([`tool_main`]), the clock mode ([`ClockMode`]), and RFC 3339 stamps
//! ([`utc_rfc3339`]).
//!
//! ```
//! use floe_runtime::{ClockMode, Shutdown, utc_rfc3339};
//! use std::time::{Duration, UNIX_EPOCH};
//!
//! assert_eq!("lockstep".parse::<ClockMode>().unwrap(), ClockMode::Lockstep);
//! assert!("sometimes".parse::<ClockMode>().is_err());
//!
//! let stop = Shutdown::manual();
//! assert!(!stop.requested());
//! stop.request();
//! assert!(stop.requested());
//!
//! let at = UNIX_EPOCH + Duration::from_secs(1_700_000_000);
//! assert_eq!(utc_rfc3339(at), "2023-11-14T22:13:20Z");
//! ```

mod args;
mod backoff;
mod clock;
pub mod control;
mod file_error;
pub mod latency;
mod main_fn;
pub mod output;
mod read_capped;
pub mod remote;
mod shutdown;
mod stamp;

pub use args::{
    MAX_SECONDS, MAX_SPEED, MIN_SECONDS, MIN_SPEED, NamespaceArg, ProcessArgs, at_least_one,
    milliseconds, number_in, positive_f32, positive_f64, seconds, seconds_f64, speed_factor,
    unit_interval_f32,
};
pub use backoff::Backoff;
pub use clock::{ClockMode, UnknownClockMode};
pub use file_error::{FileError, line_col};
pub use main_fn::{process_main, tool_main};
pub use read_capped::read_capped;
pub use shutdown::Shutdown;
pub use stamp::{now_utc_rfc3339, utc_rfc3339};

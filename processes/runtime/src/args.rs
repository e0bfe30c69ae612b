//! The flags every floe process takes ([`ProcessArgs`], flattened into each process's own
//! clap struct) and the value parsers that check numbers where clap reads them, so a bad
//! value is refused with clap's one-line error naming the flag.
//!
//! ```
//! use clap::Parser;
//! use floe_runtime::{ProcessArgs, positive_f64};
//!
//! #[derive(Parser)]
//! struct Args {
//!     #[command(flatten)]
//!     common: ProcessArgs,
//!     #[arg(long, default_value_t = 0.5, value_parser = positive_f64)]
//!     watchdog_timeout: f64,
//! }
//!
//! let args = Args::try_parse_from(["floe-drive", "--ns", "demo", "--busy-poll"]).unwrap();
//! assert_eq!(args.common.namespace().unwrap().as_str(), "demo");
//! assert_eq!(args.common.scenario, "paper-case1");
//! assert!(Args::try_parse_from(["floe-drive", "--watchdog-timeout", "-1"]).is_err());
//! assert!(Args::try_parse_from(["floe-drive", "--ns", "no/slash"]).is_err());
//! ```

use std::path::PathBuf;

use shared_types::alloc_count::LoopStats;
use shared_types::{Namespace, NamespaceError, WaitMode};

/// `--ns`: the namespace flag of every floe process and tool (checked where it is parsed).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct NamespaceArg {
    /// Topic namespace (default: $FLOE_NS, else "default").
    #[arg(long, value_parser = Namespace::new)]
    pub ns: Option<Namespace>,
}

impl NamespaceArg {
    /// `--ns` if given, else `$FLOE_NS`, else `default`.
    pub fn namespace(&self) -> Result<Namespace, NamespaceError> {
        match self.ns {
            Some(ns) => Ok(ns),
            None => Namespace::from_arg_or_env(None),
        }
    }
}

/// `--ns`, `--scenario`, `--busy-poll`, `--stats`: the flags of every floe process.
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    #[command(flatten)]
    pub ns: NamespaceArg,
    /// The scenario: a built-in, random:SEED or a TOML file (floe-sim also takes
    /// `random`: a new generated world every episode). The other processes take the
    /// robot's and sensor's parameters from it.
    #[arg(long, default_value = "paper-case1")]
    pub scenario: String,
    /// Poll (yielding) instead of sleeping on iceoryx2 events.
    #[arg(long)]
    pub busy_poll: bool,
    /// Write steady-state loop statistics (ticks, heap allocations inside and outside
    /// iceoryx2, resident memory) as JSON here at exit.
    #[arg(long)]
    pub stats: Option<PathBuf>,
}

impl ProcessArgs {
    /// `--ns` if given, else `$FLOE_NS`, else `default`.
    pub fn namespace(&self) -> Result<Namespace, NamespaceError> {
        self.ns.namespace()
    }

    /// Event-driven unless `--busy-poll`.
    pub fn wait_mode(&self) -> WaitMode {
        WaitMode::from_busy_poll(self.busy_poll)
    }

    /// `process_main` for a process with these flags (its `--stats` file).
    pub fn main(
        &self,
        name: &str,
        run: impl FnOnce(&crate::Shutdown, &mut LoopStats) -> anyhow::Result<()>,
    ) -> std::process::ExitCode {
        crate::process_main(name, self.stats.as_deref(), run)
    }
}

/// A finite number > 0.
pub fn positive_f64(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a finite number > 0, got {s}"))
    }
}

/// A finite `f32` > 0.
pub fn positive_f32(s: &str) -> Result<f32, String> {
    let v = positive_f64(s)?;
    if v <= f32::MAX as f64 && (v as f32) > 0.0 {
        Ok(v as f32)
    } else {
        Err(format!(
            "must be a finite number > 0 that fits a 32-bit float, got {s}"
        ))
    }
}

/// A number in [0, 1].
pub fn unit_interval_f32(s: &str) -> Result<f32, String> {
    let v: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be in [0, 1], got {s}"))
    }
}

/// The shortest duration a flag accepts, seconds (a listener timeout under 1 us would
/// block for good).
pub const MIN_SECONDS: f64 = 1e-3;
/// The longest duration a flag accepts, seconds (365 days).
pub const MAX_SECONDS: f64 = 31_536_000.0;
/// The slowest speed factor a flag accepts (a thousandth of real time).
pub const MIN_SPEED: f64 = 1e-3;
/// The fastest speed factor a flag accepts (a thousand times real time).
pub const MAX_SPEED: f64 = 1e3;

/// A duration in seconds, from [`MIN_SECONDS`] to [`MAX_SECONDS`] (fractions allowed).
pub fn seconds(s: &str) -> Result<std::time::Duration, String> {
    Ok(std::time::Duration::from_secs_f64(seconds_f64(s)?))
}

/// [`seconds`] as a number of seconds, for flags kept as `f64`.
pub fn seconds_f64(s: &str) -> Result<f64, String> {
    number_in(s, MIN_SECONDS, MAX_SECONDS, "seconds")
}

/// A period in milliseconds, from 0.01 ms to a minute.
pub fn milliseconds(s: &str) -> Result<f64, String> {
    number_in(s, 0.01, 60_000.0, "milliseconds")
}

/// A speed factor (simulated or recorded seconds per wall second), from [`MIN_SPEED`] to
/// [`MAX_SPEED`].
pub fn speed_factor(s: &str) -> Result<f64, String> {
    number_in(s, MIN_SPEED, MAX_SPEED, "times real time")
}

/// A finite number in `[min, max]`; the error names the range and its `unit`.
pub fn number_in(s: &str, min: f64, max: f64, unit: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if v.is_finite() && (min..=max).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be from {min} to {max} {unit}, got {s}"))
    }
}

/// A whole number >= 1.
pub fn at_least_one(s: &str) -> Result<u64, String> {
    match s.trim().parse::<u64>() {
        Ok(v) if v >= 1 => Ok(v),
        _ => Err(format!("must be a whole number >= 1, got {s}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_checked_where_they_are_read() {
        assert_eq!(positive_f64("0.5"), Ok(0.5));
        for bad in ["0", "-1", "NaN", "inf", "x", ""] {
            assert!(positive_f64(bad).is_err(), "{bad}");
        }
        assert!(positive_f32("1e300").is_err());
        assert!(positive_f32("1e-300").is_err());
        assert_eq!(unit_interval_f32("0.65"), Ok(0.65));
        assert!(unit_interval_f32("1.5").is_err() && unit_interval_f32("NaN").is_err());
        assert_eq!(at_least_one("3"), Ok(3));
        assert!(at_least_one("0").is_err() && at_least_one("-2").is_err());
        assert_eq!(seconds("0.5"), Ok(std::time::Duration::from_millis(500)));
        for bad in ["1e300", "1e-300", "0", "-1", "NaN", "inf", "31536001"] {
            let e = seconds(bad).unwrap_err();
            assert!(e.contains("0.001 to 31536000 seconds"), "{bad}: {e}");
        }
        assert_eq!(speed_factor("1000"), Ok(1000.0));
        for bad in ["1e9", "1e-300", "0", "-1", "NaN"] {
            assert!(speed_factor(bad).is_err(), "{bad}");
        }
    }
}

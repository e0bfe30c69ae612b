//! [`ClockMode`]: how simulated time advances, as `--clock` spells it.
//!
//! ```
//! use floe_runtime::ClockMode;
//! assert_eq!(ClockMode::Realtime.to_string(), "realtime");
//! let err = "wall".parse::<ClockMode>().unwrap_err();
//! assert_eq!(err.to_string(), "unknown clock \"wall\": use realtime or lockstep");
//! ```

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// The wall clock (times a speed factor).
    Realtime,
    /// Tick k+1 only after the wheel command caused by tick k arrived.
    Lockstep,
}

/// A clock mode name that is neither `realtime` nor `lockstep`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownClockMode(pub String);

impl core::fmt::Display for UnknownClockMode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "unknown clock {:?}: use realtime or lockstep", self.0)
    }
}

impl std::error::Error for UnknownClockMode {}

impl core::str::FromStr for ClockMode {
    type Err = UnknownClockMode;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "realtime" => Ok(Self::Realtime),
            "lockstep" => Ok(Self::Lockstep),
            other => Err(UnknownClockMode(other.to_owned())),
        }
    }
}

impl core::fmt::Display for ClockMode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Realtime => "realtime",
            Self::Lockstep => "lockstep",
        })
    }
}

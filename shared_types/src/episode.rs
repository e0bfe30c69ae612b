//! [`EpisodeStatus`]: the simulator's running account of the current episode, including the
//! end-to-end latency figures it measured from the `origin_stamp_ns` of the wheel commands.
//!
//! ```
//! use shared_types::{EpisodeState, EpisodeStatus};
//!
//! let mut status = EpisodeStatus::default();
//! status.state = EpisodeState::Goal as u32;
//! assert_eq!(status.episode_state(), Ok(EpisodeState::Goal));
//! assert!(EpisodeState::Goal.is_terminal());
//!
//! status.state = 7; // a newer peer, or garbage
//! assert!(status.episode_state().is_err());
//! ```

#[cfg(feature = "wire")]
use crate::wire;
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

use crate::header::Header;

/// How an episode stands; carried as `u32` in [`EpisodeStatus::state`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EpisodeState {
    /// Still driving.
    Running = 0,
    /// Reached the goal.
    Goal = 1,
    /// The robot's footprint overlapped a wall, block or person.
    Collision = 2,
    /// Ran out of steps.
    Timeout = 3,
}

impl EpisodeState {
    /// Whether the episode is over.
    pub const fn is_terminal(self) -> bool {
        !matches!(self, EpisodeState::Running)
    }

    /// Lower-case name, as used in reports.
    pub const fn name(self) -> &'static str {
        match self {
            EpisodeState::Running => "running",
            EpisodeState::Goal => "goal",
            EpisodeState::Collision => "collision",
            EpisodeState::Timeout => "timeout",
        }
    }
}

impl core::fmt::Display for EpisodeState {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// A `u32` that is no [`EpisodeState`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown episode state {0} (expected 0 running, 1 goal, 2 collision or 3 timeout)")]
pub struct UnknownEpisodeState(pub u32);

impl TryFrom<u32> for EpisodeState {
    type Error = UnknownEpisodeState;

    fn try_from(value: u32) -> Result<Self, Self::Error> {
        match value {
            0 => Ok(EpisodeState::Running),
            1 => Ok(EpisodeState::Goal),
            2 => Ok(EpisodeState::Collision),
            3 => Ok(EpisodeState::Timeout),
            v => Err(UnknownEpisodeState(v)),
        }
    }
}

/// Episode progress published by `floe-sim` on [`Topic::Episode`](crate::Topic::Episode).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::EpisodeStatus::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct EpisodeStatus {
    /// Common header.
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// Episode number, from 0.
    pub episode: u32,
    /// An [`EpisodeState`] as `u32`; read it with [`EpisodeStatus::episode_state()`].
    #[cfg_attr(
        feature = "wire",
        serde(
            flatten,
            serialize_with = "crate::wire::episode_state::serialize",
            deserialize_with = "crate::wire::episode_state::deserialize"
        ),
        schemars(with = "crate::wire::episode_state::Fields")
    )]
    pub state: u32,
    /// Simulation ticks so far in this episode.
    pub ticks: u64,
    /// Simulated time so far, seconds.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub sim_time_s: f64,
    /// Distance driven so far, metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub path_length_m: f64,
    /// Straight-line distance to the goal, metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub distance_to_goal_m: f64,
    /// Smallest clearance between the robot's footprint and any obstacle so far, metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub min_clearance_m: f64,
    /// Median scan-to-wheel-command latency so far, microseconds.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub e2e_p50_us: f64,
    /// 99th percentile scan-to-wheel-command latency so far, microseconds.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub e2e_p99_us: f64,
    /// Largest scan-to-wheel-command latency so far, microseconds.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub e2e_max_us: f64,
}

const _: () = assert!(size_of::<EpisodeStatus>() == 96 && align_of::<EpisodeStatus>() == 8);

impl EpisodeStatus {
    /// The decoded [`EpisodeStatus::state`].
    pub fn episode_state(&self) -> Result<EpisodeState, UnknownEpisodeState> {
        EpisodeState::try_from(self.state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_round_trips() {
        for s in [
            EpisodeState::Running,
            EpisodeState::Goal,
            EpisodeState::Collision,
            EpisodeState::Timeout,
        ] {
            assert_eq!(EpisodeState::try_from(s as u32), Ok(s));
        }
        assert_eq!(EpisodeState::try_from(4), Err(UnknownEpisodeState(4)));
        assert!(UnknownEpisodeState(9).to_string().contains('9'));
    }
}

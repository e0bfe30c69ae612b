//! What the policy consumes and decides, one value per discrete action:
//! [`TrajectoryOccupancy`] (from `floe-slam`) and [`Action`] (from `floe-policy`).
//!
//! Index `a` in every per-action array is the same action: the `a`-th of the [`ACTIONS`]
//! angular velocities of the paper's Table 1, in Table 1's order.
//!
//! ```
//! use shared_types::{ACTIONS, Action};
//!
//! let mut action = Action::default();
//! action.q_values = [0.1, 0.9, 0.3, 0.2, 0.0];
//! action.shield_mask = 1 << 1; // the safety shield vetoed action 1
//! action.index = 2;
//! assert!(action.is_masked(1));
//! assert!(!action.is_masked(2));
//! assert!(!action.is_masked(ACTIONS)); // out of range is never masked
//! ```

#[cfg(feature = "wire")]
use crate::wire;
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

use crate::header::Header;

/// Number of discrete actions.
pub const ACTIONS: usize = 5;

/// The occupancy value of each candidate trajectory, split by the paper's voxel labels.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::TrajectoryOccupancy::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct TrajectoryOccupancy {
    /// Common header (origin: the scan the grid was updated with).
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// Occupancy of the "Priority" voxels (close to the trajectory) per action.
    #[cfg_attr(
        feature = "wire",
        serde(with = "wire::floats"),
        schemars(with = "[Option<f32>; ACTIONS]")
    )]
    pub priority: [f32; ACTIONS],
    /// Occupancy of the "Support" voxels (farther from the trajectory) per action.
    #[cfg_attr(
        feature = "wire",
        serde(with = "wire::floats"),
        schemars(with = "[Option<f32>; ACTIONS]")
    )]
    pub support: [f32; ACTIONS],
}

const _: () =
    assert!(size_of::<TrajectoryOccupancy>() == 64 && align_of::<TrajectoryOccupancy>() == 8);

/// The policy's decision.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::Action::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct Action {
    /// Common header (origin: the scan the decision was based on).
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// The chosen action, `< ACTIONS`, or [`Action::HOLD`] (stand still: at the goal, or no
    /// goal to drive to).
    pub index: u32,
    /// Bit `a` set: action `a` was masked by the safety shield.
    pub shield_mask: u32,
    /// Commanded forward velocity, m/s.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub v: f32,
    /// Commanded angular velocity, rad/s, counter-clockwise positive.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub omega: f32,
    /// The network's (or table's) Q-value per action.
    #[cfg_attr(
        feature = "wire",
        serde(with = "wire::floats"),
        schemars(with = "[Option<f32>; ACTIONS]")
    )]
    pub q_values: [f32; ACTIONS],
    /// Always 0 (keeps the layout free of implicit padding).
    #[cfg_attr(feature = "wire", serde(skip))]
    pub _pad: u32,
}

const _: () = assert!(size_of::<Action>() == 64 && align_of::<Action>() == 8);

impl Action {
    /// The index of "stand still" (v = omega = 0): the robot is at its goal, or the goal was
    /// cleared, and the policy waits for the next one.
    pub const HOLD: u32 = ACTIONS as u32;

    /// The "stand still" decision, with its header.
    pub fn hold(header: Header) -> Self {
        Self {
            header,
            index: Self::HOLD,
            ..Self::default()
        }
    }

    /// Whether the safety shield masked action `a`.
    pub fn is_masked(&self, a: usize) -> bool {
        a < ACTIONS && self.shield_mask & (1 << a) != 0
    }
}

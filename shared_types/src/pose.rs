//! Planar poses: [`Pose2D`] (ground truth, odometry and the SLAM pose estimate share it) and
//! the navigation [`Goal`].
//!
//! World frame (REP 103): metres, x and y in the plane, `theta` counter-clockwise from the
//! x axis in radians. `v` and `omega` are the body-frame forward and angular velocities.
//!
//! ```
//! use shared_types::{Goal, Header, Pose2D};
//!
//! let pose = Pose2D { x: 1.0, y: 1.0, theta: 0.0, ..Pose2D::default() };
//! let goal = Goal { header: Header::at(0), x: 11.0, y: 11.0 };
//! assert!((pose.distance_to(goal.x, goal.y) - 14.142).abs() < 1e-3);
//! ```

#[cfg(feature = "wire")]
use crate::wire;
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

use crate::header::Header;

/// A planar pose with its velocities. Published on three topics
/// ([`Topic::GroundTruth`](crate::Topic::GroundTruth), [`Topic::Odom`](crate::Topic::Odom),
/// [`Topic::PoseEstimate`](crate::Topic::PoseEstimate)), so ports for it are opened with an
/// explicit topic: [`FloeNode::publisher_on()`](crate::FloeNode::publisher_on).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::Pose2D::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct Pose2D {
    /// Common header.
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// Position x, metres (world frame).
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub x: f64,
    /// Position y, metres (world frame).
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub y: f64,
    /// Heading, radians, counter-clockwise from the world x axis.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub theta: f64,
    /// Forward velocity, m/s.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub v: f64,
    /// Angular velocity, rad/s, counter-clockwise positive.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub omega: f64,
}

const _: () = assert!(size_of::<Pose2D>() == 64 && align_of::<Pose2D>() == 8);

impl Pose2D {
    /// Euclidean distance from this pose's position to `(x, y)`, metres.
    pub fn distance_to(&self, x: f64, y: f64) -> f64 {
        (self.x - x).hypot(self.y - y)
    }
}

/// The navigation target, world frame, on [`Topic::Goal`](crate::Topic::Goal).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::Goal::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct Goal {
    /// Common header.
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// Target x, metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub x: f64,
    /// Target y, metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f64>"))]
    pub y: f64,
}

const _: () = assert!(size_of::<Goal>() == 40 && align_of::<Goal>() == 8);

impl Goal {
    /// A goal to drive to.
    pub const fn at(header: Header, x: f64, y: f64) -> Self {
        Self { header, x, y }
    }

    /// "No goal": the policy stops the robot and waits for the next goal (`floe goal
    /// --clear`). Written as both coordinates NaN, a value no real goal has.
    pub const fn cleared(header: Header) -> Self {
        Self {
            header,
            x: f64::NAN,
            y: f64::NAN,
        }
    }

    /// Whether this is the "no goal" sample of [`Goal::cleared`].
    pub fn is_clear(&self) -> bool {
        self.x.is_nan() && self.y.is_nan()
    }

    /// Whether this is a goal to drive to (both coordinates finite). A sample that is
    /// neither this nor [`Goal::is_clear`] (one coordinate NaN or infinite) is malformed.
    pub fn is_target(&self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

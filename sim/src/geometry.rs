//! Plain 2-D math types of the world: poses, rectangles and angle helpers.
//!
//! Units and frames follow REP 103: metres, radians, x forward, y left, angles
//! counter-clockwise positive. Geometry is `f32` because parry2d's queries are.
//!
//! ```
//! use sim::geometry::{Pose2, wrap_angle};
//! let p = Pose2::new(1.0, 2.0, std::f32::consts::FRAC_PI_2);
//! let world = p.transform_point(sim::geometry::Vec2::new(1.0, 0.0));
//! assert!((world.x - 1.0).abs() < 1e-6 && (world.y - 3.0).abs() < 1e-6);
//! assert!((wrap_angle(3.0 * std::f32::consts::PI) - std::f32::consts::PI).abs() < 1e-5);
//! ```

use std::f32::consts::{PI, TAU};

pub use parry2d::math::Vector as Vec2;

/// A planar pose: position and heading (yaw) in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    pub x: f32,
    pub y: f32,
    /// Heading, radians, counter-clockwise from +x, kept in (-pi, pi].
    pub theta: f32,
}

impl Pose2 {
    pub const fn new(x: f32, y: f32, theta: f32) -> Self {
        Self { x, y, theta }
    }

    pub fn position(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }

    /// The same pose as parry2d wants it for queries.
    pub fn to_parry(&self) -> parry2d::math::Pose {
        parry2d::math::Pose::new(self.position(), self.theta)
    }

    /// A point given in this pose's frame, expressed in the world frame.
    pub fn transform_point(&self, local: Vec2) -> Vec2 {
        let (s, c) = self.theta.sin_cos();
        Vec2::new(
            self.x + c * local.x - s * local.y,
            self.y + s * local.x + c * local.y,
        )
    }

    /// A world point expressed in this pose's frame.
    pub fn inverse_transform_point(&self, world: Vec2) -> Vec2 {
        let (s, c) = self.theta.sin_cos();
        let d = world - self.position();
        Vec2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
    }

    /// Distance from this pose's position to a point.
    pub fn distance_to(&self, p: Vec2) -> f32 {
        (p - self.position()).length()
    }

    /// Bearing of a world point seen from this pose, relative to its heading, in (-pi, pi].
    pub fn bearing_to(&self, p: Vec2) -> f32 {
        let d = p - self.position();
        wrap_angle(d.y.atan2(d.x) - self.theta)
    }
}

/// Wraps an angle into (-pi, pi].
pub fn wrap_angle(a: f32) -> f32 {
    let mut a = a % TAU;
    if a <= -PI {
        a += TAU;
    } else if a > PI {
        a -= TAU;
    }
    a
}

/// An oriented rectangle: centre, full size and rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub center: Vec2,
    /// Full extents (length along the rectangle's own x, width along its y), metres.
    pub size: Vec2,
    /// Rotation, radians.
    pub yaw: f32,
}

impl Rect {
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.center.x, self.center.y, self.yaw)
    }

    pub fn half_extents(&self) -> Vec2 {
        self.size * 0.5
    }

    /// The four corners, counter-clockwise, starting at the local (-x, -y) corner.
    pub fn corners(&self) -> [Vec2; 4] {
        let h = self.half_extents();
        let p = self.pose();
        [
            p.transform_point(Vec2::new(-h.x, -h.y)),
            p.transform_point(Vec2::new(h.x, -h.y)),
            p.transform_point(Vec2::new(h.x, h.y)),
            p.transform_point(Vec2::new(-h.x, h.y)),
        ]
    }

    /// Whether a world point lies inside (or on) the rectangle.
    pub fn contains(&self, p: Vec2) -> bool {
        let l = self.pose().inverse_transform_point(p);
        let h = self.half_extents();
        l.x.abs() <= h.x && l.y.abs() <= h.y
    }

    /// Distance from a world point to the rectangle (0 inside).
    pub fn distance_to_point(&self, p: Vec2) -> f32 {
        let l = self.pose().inverse_transform_point(p);
        let h = self.half_extents();
        let dx = (l.x.abs() - h.x).max(0.0);
        let dy = (l.y.abs() - h.y).max(0.0);
        (dx * dx + dy * dy).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_stays_in_half_open_interval() {
        for k in -20..20 {
            let a = k as f32 * 0.7;
            let w = wrap_angle(a);
            assert!(w > -PI - 1e-6 && w <= PI + 1e-6, "{a} -> {w}");
            assert!(((a - w) / TAU - ((a - w) / TAU).round()).abs() < 1e-4);
        }
    }

    #[test]
    fn transform_round_trips() {
        let p = Pose2::new(1.5, -2.0, 0.8);
        let q = Vec2::new(0.3, 4.0);
        let back = p.transform_point(p.inverse_transform_point(q));
        assert!((back - q).length() < 1e-5);
    }

    #[test]
    fn bearing_of_point_to_the_left_is_positive() {
        let p = Pose2::new(0.0, 0.0, 0.0);
        assert!((p.bearing_to(Vec2::new(0.0, 1.0)) - PI / 2.0).abs() < 1e-6);
        assert!((p.bearing_to(Vec2::new(0.0, -1.0)) + PI / 2.0).abs() < 1e-6);
    }

    #[test]
    fn rect_distance_and_containment() {
        let r = Rect {
            center: Vec2::new(2.0, 2.0),
            size: Vec2::new(2.0, 1.0),
            yaw: PI / 2.0,
        };
        // Rotated 90 degrees: it spans x in [1.5, 2.5], y in [1, 3].
        assert!(r.contains(Vec2::new(2.4, 2.9)));
        assert!(!r.contains(Vec2::new(2.6, 2.0)));
        assert!((r.distance_to_point(Vec2::new(3.5, 2.0)) - 1.0).abs() < 1e-5);
    }
}

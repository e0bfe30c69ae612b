//! Exact footprint tests with parry2d: rectangle-rectangle and rectangle-disc overlap
//! and distance. Touching counts as a collision (distance 0 is contact).
//!
//! ```
//! use sim::collision::{rects_overlap, rect_disc_distance};
//! use sim::geometry::{Rect, Vec2};
//! let a = Rect { center: Vec2::new(0.0, 0.0), size: Vec2::new(1.0, 1.0), yaw: 0.0 };
//! let b = Rect { center: Vec2::new(1.5, 0.0), size: Vec2::new(1.0, 1.0), yaw: 0.0 };
//! assert!(!rects_overlap(&a, &b));
//! assert!((rect_disc_distance(&a, Vec2::new(2.0, 0.0), 0.5) - 1.0).abs() < 1e-6);
//! ```

use parry2d::query;
use parry2d::shape::Cuboid;

use crate::geometry::{Rect, Vec2};

/// Whether two rectangles overlap or touch.
pub fn rects_overlap(a: &Rect, b: &Rect) -> bool {
    rect_rect_distance(a, b) <= 0.0
}

/// Separation between two rectangles (0 when they touch or overlap).
pub fn rect_rect_distance(a: &Rect, b: &Rect) -> f32 {
    let pa = a.pose().to_parry();
    let pb = b.pose().to_parry();
    let pos12 = pa.inv_mul(&pb);
    query::details::distance_cuboid_cuboid(
        &pos12,
        &Cuboid::new(a.half_extents()),
        &Cuboid::new(b.half_extents()),
    )
    .max(0.0)
}

/// Separation between a rectangle and a disc (0 when they touch or overlap).
pub fn rect_disc_distance(rect: &Rect, center: Vec2, radius: f32) -> f32 {
    (rect.distance_to_point(center) - radius).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(x: f32, y: f32, yaw: f32) -> Rect {
        Rect {
            center: Vec2::new(x, y),
            size: Vec2::new(1.0, 1.0),
            yaw,
        }
    }

    #[test]
    fn contact_is_exact() {
        let a = unit(0.0, 0.0, 0.0);
        // Exactly touching: edges at x = 0.5.
        assert!(rects_overlap(&a, &unit(1.0, 0.0, 0.0)));
        // A hair apart.
        assert!(!rects_overlap(&a, &unit(1.0 + 1e-4, 0.0, 0.0)));
        assert!((rect_rect_distance(&a, &unit(1.25, 0.0, 0.0)) - 0.25).abs() < 1e-6);
    }

    #[test]
    fn rotated_corner_contact() {
        let a = unit(0.0, 0.0, 0.0);
        // A square rotated 45 degrees has its corner sqrt(0.5) from its centre.
        let c = 0.5 + std::f32::consts::FRAC_1_SQRT_2;
        assert!(rects_overlap(
            &a,
            &unit(c - 1e-4, 0.0, std::f32::consts::FRAC_PI_4)
        ));
        assert!(!rects_overlap(
            &a,
            &unit(c + 1e-3, 0.0, std::f32::consts::FRAC_PI_4)
        ));
    }

    #[test]
    fn disc_contact_is_exact() {
        let a = unit(0.0, 0.0, 0.0);
        assert_eq!(rect_disc_distance(&a, Vec2::new(1.0, 0.0), 0.5), 0.0);
        assert!(rect_disc_distance(&a, Vec2::new(1.0 + 1e-4, 0.0), 0.5) > 0.0);
        // Near a corner the distance is to the corner point.
        let d = rect_disc_distance(&a, Vec2::new(1.5, 1.5), 0.1);
        assert!((d - (2.0f32.sqrt() - 0.1)).abs() < 1e-5);
    }
}

//! People walking patrol routes, who stop when the robot is right in front of them.
//!
//! A person's state is one number: the arc length `u` walked along their patrol cycle
//! (there and back along the waypoints, or round the loop when `closed`). They walk at
//! their speed and stop while the robot's footprint is within `STOP_DISTANCE` ahead of
//! them, or when their next step would touch it, so a collision is always the robot's
//! doing.
//!
//! ```
//! use sim::people::Walker;
//! use sim::scenario::PersonSpec;
//! use sim::geometry::Vec2;
//! let spec = PersonSpec { radius: 0.25, speed: 0.5, route: vec![Vec2::new(1.0, 1.0), Vec2::new(3.0, 1.0)],
//!                         closed: false, start_phase: Some(0.0) };
//! let mut w = Walker::new(&spec, 0.0);
//! assert_eq!(w.position(), Vec2::new(1.0, 1.0));
//! w.walk(1.0, None);
//! assert!((w.position().x - 1.5).abs() < 1e-6);
//! ```

use crate::collision::rect_disc_distance;
use crate::geometry::{Rect, Vec2};
use crate::scenario::PersonSpec;

/// A person stops while the robot is this close ahead of them, metres.
pub const STOP_DISTANCE: f32 = 0.5;

/// One walking person.
#[derive(Debug, Clone, PartialEq)]
pub struct Walker {
    pub radius: f32,
    pub speed: f32,
    /// Cumulative arc length of each waypoint along one cycle (first is 0).
    cycle: Vec<(Vec2, f32)>,
    /// Length of one cycle, metres.
    cycle_len: f32,
    /// Arc length walked, modulo the cycle.
    u: f32,
    /// Where `u` puts the person (kept with `u`: every beam of a scan asks).
    position: Vec2,
    /// Whether the person stood still during the last step.
    pub stopped: bool,
}

impl Walker {
    /// A walker at `phase` (fraction of one cycle) of its route.
    pub fn new(spec: &PersonSpec, phase: f32) -> Self {
        let mut pts: Vec<Vec2> = spec.route.clone();
        if spec.closed {
            if pts.len() > 1 {
                pts.push(pts[0]);
            }
        } else {
            // There and back: the waypoints, then the way home.
            let back: Vec<Vec2> = pts.iter().rev().skip(1).copied().collect();
            pts.extend(back);
        }
        let mut cycle = Vec::with_capacity(pts.len());
        let mut acc = 0.0f32;
        for (i, p) in pts.iter().enumerate() {
            if i > 0 {
                acc += (*p - pts[i - 1]).length();
            }
            cycle.push((*p, acc));
        }
        let mut w = Self {
            radius: spec.radius,
            speed: spec.speed,
            cycle,
            cycle_len: acc,
            u: 0.0,
            position: Vec2::new(0.0, 0.0),
            stopped: false,
        };
        w.u = (phase.clamp(0.0, 1.0) * acc) % acc.max(f32::MIN_POSITIVE);
        w.position = w.at(w.u).0;
        w
    }

    /// Position and unit walking direction at arc length `u`.
    fn at(&self, u: f32) -> (Vec2, Vec2) {
        if self.cycle_len <= 0.0 || self.cycle.len() < 2 {
            return (self.cycle[0].0, Vec2::new(1.0, 0.0));
        }
        let u = u.rem_euclid(self.cycle_len);
        // Few waypoints: a linear search is the fastest.
        for w in self.cycle.windows(2) {
            let ((a, ua), (b, ub)) = (w[0], w[1]);
            if u <= ub && ub > ua {
                let t = (u - ua) / (ub - ua);
                let dir = (b - a) / (ub - ua);
                return (a + (b - a) * t, dir);
            }
        }
        let (last, _) = self.cycle[self.cycle.len() - 1];
        (last, Vec2::new(1.0, 0.0))
    }

    pub fn position(&self) -> Vec2 {
        self.position
    }

    /// Unit walking direction.
    pub fn heading(&self) -> Vec2 {
        self.at(self.u).1
    }

    /// Walks for `dt` seconds, unless the robot (its footprint, if given) is right ahead.
    pub fn walk(&mut self, dt: f32, robot: Option<&Rect>) {
        if self.speed <= 0.0 || self.cycle_len <= 0.0 {
            self.stopped = true;
            return;
        }
        let next_u = self.u + self.speed * dt;
        if let Some(body) = robot {
            let (pos, dir) = self.at(self.u);
            let gap = rect_disc_distance(body, pos, self.radius);
            let ahead = (body.center - pos).dot(dir) > 0.0;
            let (next, _) = self.at(next_u);
            if (ahead && gap < STOP_DISTANCE) || rect_disc_distance(body, next, self.radius) <= 0.0
            {
                self.stopped = true;
                return;
            }
        }
        self.stopped = false;
        self.u = next_u.rem_euclid(self.cycle_len);
        self.position = self.at(self.u).0;
    }

    /// Distance of the ray `origin + t * dir` (unit `dir`) to this person's disc, if it hits.
    pub fn cast_ray(&self, origin: Vec2, dir: Vec2, max: f32) -> Option<f32> {
        let c = self.position();
        let oc = origin - c;
        let b = oc.dot(dir);
        let cc = oc.length_squared() - self.radius * self.radius;
        if cc <= 0.0 {
            return Some(0.0);
        }
        let disc = b * b - cc;
        if disc < 0.0 {
            return None;
        }
        let t = -b - disc.sqrt();
        (t >= 0.0 && t <= max).then_some(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(closed: bool) -> PersonSpec {
        PersonSpec {
            radius: 0.25,
            speed: 1.0,
            route: vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(2.0, 0.0),
                Vec2::new(2.0, 2.0),
            ],
            closed,
            start_phase: None,
        }
    }

    #[test]
    fn back_and_forth_returns_home() {
        let mut w = Walker::new(&spec(false), 0.0);
        for _ in 0..80 {
            w.walk(0.1, None);
        }
        // Cycle is 8 m at 1 m/s: after 8 s, home again.
        assert!(w.position().length() < 1e-4, "{:?}", w.position());
        let mut w = Walker::new(&spec(false), 0.0);
        for _ in 0..50 {
            w.walk(0.1, None);
        }
        // 5 m: past the far end (4 m), 1 m back down the second leg.
        assert!(
            (w.position() - Vec2::new(2.0, 1.0)).length() < 1e-4,
            "{:?}",
            w.position()
        );
    }

    #[test]
    fn loop_closes() {
        let w = Walker::new(&spec(true), 0.99);
        // Cycle is 2 + 2 + sqrt(8); 99 % of it is near the start, on the closing leg.
        assert!(w.position().length() < 0.1);
    }

    #[test]
    fn stops_for_a_robot_ahead_but_not_behind() {
        let mut w = Walker::new(&spec(false), 0.0);
        let ahead = Rect {
            center: Vec2::new(0.9, 0.0),
            size: Vec2::new(0.7, 0.5),
            yaw: 0.0,
        };
        w.walk(0.1, Some(&ahead));
        assert!(w.stopped && w.position() == Vec2::new(0.0, 0.0));
        let behind = Rect {
            center: Vec2::new(-0.9, 0.0),
            size: Vec2::new(0.7, 0.5),
            yaw: 0.0,
        };
        w.walk(0.1, Some(&behind));
        assert!(!w.stopped && w.position().x > 0.0);
    }

    #[test]
    fn ray_hits_the_disc_surface() {
        let w = Walker::new(&spec(false), 0.0);
        let t = w
            .cast_ray(Vec2::new(-3.0, 0.0), Vec2::new(1.0, 0.0), 10.0)
            .unwrap();
        assert!((t - 2.75).abs() < 1e-5);
        assert!(
            w.cast_ray(Vec2::new(-3.0, 1.0), Vec2::new(1.0, 0.0), 10.0)
                .is_none()
        );
        assert!(
            w.cast_ray(Vec2::new(-3.0, 0.0), Vec2::new(-1.0, 0.0), 10.0)
                .is_none()
        );
    }
}

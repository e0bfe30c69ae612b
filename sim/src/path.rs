//! The reference for path efficiency: the shortest collision-free path from start to goal
//! on the static map.
//!
//! Method: an exact visibility graph over the obstacles inflated by a clearance radius
//! (by default the robot's half-width, 0.25 m: the robot driving along the path sweeps
//! that much to each side). The inflated rectangle (a rounded rectangle) is replaced by
//! the convex polygon whose edges are tangent to its corner arcs every 22.5 degrees, so
//! straight stretches are exact and each corner arc is at most 2 % longer than the true
//! arc (1/cos(11.25 deg)); on the built-in scenarios the whole path is within 0.1 % of
//! the exact figure. Nodes are the polygons' vertices inside the world plus start and
//! goal; A* with the straight-line heuristic finds the shortest path, testing visibility
//! lazily. People are ignored (they move). Because the footprint is a 0.70 m x 0.50 m
//! rectangle that must turn at corners, this is a slight lower bound of what the robot
//! can drive, so path ratios are honest (never flattered). The length counts until the
//! robot's centre enters the goal's tolerance disc (an episode ends there): the path's
//! last leg is straight, so that is the length to the goal point minus the tolerance.
//!
//! ```
//! use sim::{scenario::Scenario, path::shortest_path};
//! let s = Scenario::load("hallway").unwrap();
//! let p = shortest_path(&s).expect("a route exists");
//! assert!(p.length_m >= s.straight_line_m() - s.goal_tolerance);
//! ```

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::geometry::{Rect, Vec2};
use crate::scenario::Scenario;

/// Arc segments per inflated corner.
const ARC_SEGMENTS: usize = 4;

/// A shortest path.
#[derive(Debug, Clone, PartialEq)]
pub struct PathPlan {
    /// Start, the corners it bends around, goal.
    pub points: Vec<Vec2>,
    /// Length until the robot's centre is within the goal tolerance, metres.
    pub length_m: f32,
    /// Length to the goal point itself, metres.
    pub to_goal_point_m: f32,
    /// The clearance the obstacles were inflated by.
    pub clearance_m: f32,
}

/// A convex polygon, counter-clockwise.
#[derive(Debug, Clone)]
struct Convex {
    pts: Vec<Vec2>,
    lo: Vec2,
    hi: Vec2,
}

impl Convex {
    fn new(pts: Vec<Vec2>) -> Self {
        let lo = pts.iter().fold(Vec2::splat(f32::MAX), |a, p| a.min(*p));
        let hi = pts.iter().fold(Vec2::splat(f32::MIN), |a, p| a.max(*p));
        Self { pts, lo, hi }
    }

    /// Whether the point is strictly inside.
    fn contains(&self, p: Vec2) -> bool {
        let n = self.pts.len();
        (0..n).all(|i| {
            let a = self.pts[i];
            let b = self.pts[(i + 1) % n];
            (b - a).perp_dot(p - a) > 0.0
        })
    }

    /// Whether the open segment a-b passes through the polygon's interior (Cyrus-Beck).
    fn blocks(&self, a: Vec2, b: Vec2) -> bool {
        if a.x.max(b.x) < self.lo.x
            || a.x.min(b.x) > self.hi.x
            || a.y.max(b.y) < self.lo.y
            || a.y.min(b.y) > self.hi.y
        {
            return false;
        }
        let d = b - a;
        let (mut t0, mut t1) = (0.0f32, 1.0f32);
        let n = self.pts.len();
        for i in 0..n {
            let p = self.pts[i];
            let q = self.pts[(i + 1) % n];
            let e = q - p;
            // Inside is where e.perp_dot(x - p) > 0.
            let num = e.perp_dot(a - p);
            let den = e.perp_dot(d);
            if den.abs() < 1e-12 {
                if num <= 0.0 {
                    return false;
                }
            } else {
                let t = -num / den;
                if den > 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
                if t0 >= t1 {
                    return false;
                }
            }
        }
        (t1 - t0) * d.length() > 1e-5
    }
}

/// The rectangle grown by `r`, its corner arcs replaced by tangent polygon edges.
fn inflate(rect: &Rect, r: f32) -> Vec<Vec2> {
    let c = rect.corners();
    let step = std::f32::consts::FRAC_PI_2 / ARC_SEGMENTS as f32;
    let reach = r / (0.5 * step).cos();
    let mut out = Vec::with_capacity(4 * ARC_SEGMENTS);
    for (k, corner) in c.iter().enumerate() {
        // Corner k joins edge k-1 (normal angle yaw - pi/2 + (k-1) pi/2) and edge k.
        let start = rect.yaw - std::f32::consts::PI + k as f32 * std::f32::consts::FRAC_PI_2;
        for j in 0..ARC_SEGMENTS {
            let a = start + (j as f32 + 0.5) * step;
            out.push(*corner + Vec2::new(a.cos(), a.sin()) * reach);
        }
    }
    out
}

#[derive(Copy, Clone, PartialEq)]
struct Open {
    f: f32,
    node: usize,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.total_cmp(&self.f).then(other.node.cmp(&self.node))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The shortest path with the default clearance (the robot's half-width).
pub fn shortest_path(s: &Scenario) -> Option<PathPlan> {
    shortest_path_with_clearance(s, s.robot.inscribed_radius())
}

/// The shortest path keeping `clearance` from every obstacle; `None` if there is none.
pub fn shortest_path_with_clearance(s: &Scenario, clearance: f32) -> Option<PathPlan> {
    let rects = s.solid_rects();
    let shapes: Vec<Convex> = rects
        .iter()
        .map(|r| Convex::new(inflate(r, clearance)))
        .collect();
    // Slightly smaller copies to test against, so paths along an edge or through a
    // vertex are not refused by rounding.
    let tests: Vec<Convex> = rects
        .iter()
        .map(|r| Convex::new(inflate(r, (clearance - 1e-3).max(0.0))))
        .collect();
    let in_world = |p: Vec2| p.x > 0.0 && p.y > 0.0 && p.x < s.width && p.y < s.height;

    let mut nodes = vec![s.start.position(), s.goal];
    for shape in &shapes {
        for &p in &shape.pts {
            if in_world(p) && !tests.iter().any(|t| t.contains(p)) {
                nodes.push(p);
            }
        }
    }
    // Obstacles the start or goal stands in (too close to inflate) are not held against
    // the segments that leave from them.
    let holds = |i: usize, poly: &Convex| !(i < 2 && poly.contains(nodes[i]));
    let visible = |i: usize, j: usize| {
        tests
            .iter()
            .all(|t| !(holds(i, t) && holds(j, t) && t.blocks(nodes[i], nodes[j])))
    };

    let goal = nodes[1];
    let n = nodes.len();
    let mut g = vec![f32::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut closed = vec![false; n];
    let mut open = BinaryHeap::new();
    g[0] = 0.0;
    open.push(Open {
        f: (goal - nodes[0]).length(),
        node: 0,
    });
    while let Some(Open { node: u, .. }) = open.pop() {
        if closed[u] {
            continue;
        }
        closed[u] = true;
        if u == 1 {
            break;
        }
        for v in 0..n {
            if closed[v] || v == u {
                continue;
            }
            let cand = g[u] + (nodes[v] - nodes[u]).length();
            if cand < g[v] && visible(u, v) {
                g[v] = cand;
                parent[v] = u;
                open.push(Open {
                    f: cand + (goal - nodes[v]).length(),
                    node: v,
                });
            }
        }
    }
    if !g[1].is_finite() {
        return None;
    }
    let mut points = vec![nodes[1]];
    let mut at = 1;
    while at != 0 {
        at = parent[at];
        points.push(nodes[at]);
    }
    points.reverse();
    let last_leg = (points[points.len() - 1] - points[points.len() - 2]).length();
    Some(PathPlan {
        points,
        length_m: g[1] - s.goal_tolerance.min(last_leg),
        to_goal_point_m: g[1],
        clearance_m: clearance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room(obstacles: &str) -> Scenario {
        Scenario::from_toml_str(
            "t.toml",
            &format!(
                "name = \"t\"\n[world]\nsize = [10.0, 6.0]\n[start]\nposition = [1.0, 3.0]\n[goal]\nposition = [9.0, 3.0]\n{obstacles}"
            ),
        )
        .unwrap()
    }

    #[test]
    fn empty_room_is_the_straight_line() {
        let p = shortest_path(&room("")).unwrap();
        assert!((p.to_goal_point_m - 8.0).abs() < 1e-4);
        assert!(
            (p.length_m - (8.0 - 0.35)).abs() < 1e-4,
            "the goal counts within its tolerance"
        );
        assert_eq!(p.points.len(), 2);
    }

    #[test]
    fn a_block_in_the_way_is_skirted_at_the_clearance() {
        // A 1 x 1 block centred on the line; inflated by 0.25 the path bends round
        // (5, 3 +/- 0.75) corners: two tangent segments plus a short arc.
        let s = room("[[obstacle]]\ncenter = [5.0, 3.0]\nsize = [1.0, 1.0]\n");
        let p = shortest_path(&s).unwrap();
        // Exact: tangent from (1, 3) to the arc of radius 0.25 round the corner (4.5, 3.5),
        // that arc, 1 m along the top, and the mirror image: 8.1597 m.
        let d = (3.5f32 * 3.5 + 0.25).sqrt();
        let tangent = (d * d - 0.0625).sqrt();
        let arc = 0.25 * ((0.5f32).atan2(3.5) + (0.25 / d).asin());
        let exact = 2.0 * (tangent + arc) + 1.0;
        assert!(
            (p.to_goal_point_m - exact).abs() / exact < 1e-3,
            "{} vs {exact}",
            p.to_goal_point_m
        );
        assert!(p.points.len() >= 3);
    }

    #[test]
    fn a_wall_with_no_gap_has_no_path() {
        let s = room("[[obstacle]]\nkind = \"wall\"\ncenter = [5.0, 3.0]\nsize = [0.2, 6.0]\n");
        assert!(shortest_path(&s).is_none());
    }

    #[test]
    fn a_gap_narrower_than_the_robot_is_closed() {
        // Two walls leaving a 0.4 m gap: too narrow for a 0.5 m wide robot.
        let s = room(
            "[[obstacle]]\ncenter = [5.0, 1.4]\nsize = [0.2, 2.8]\n[[obstacle]]\ncenter = [5.0, 4.6]\nsize = [0.2, 2.8]\n",
        );
        assert!(shortest_path(&s).is_none());
        // 0.6 m: open.
        let s = room(
            "[[obstacle]]\ncenter = [5.0, 1.35]\nsize = [0.2, 2.7]\n[[obstacle]]\ncenter = [5.0, 4.65]\nsize = [0.2, 2.7]\n",
        );
        let p = shortest_path(&s).unwrap();
        assert!(p.to_goal_point_m < 8.1, "{}", p.to_goal_point_m);
    }
}

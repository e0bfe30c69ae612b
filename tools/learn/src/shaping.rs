//! Training-only reward shaping: progress measured along the **geodesic** (shortest
//! feasible) distance to the goal instead of the straight line.
//!
//! The paper's step reward `beta_target * (d_prev - d_now)` (Eq. 15) uses the straight-line
//! distance, which leads a myopic learner (gamma 0.99 sees ~1.5 m ahead at 0.15 m/s) around
//! walls the wrong way: any heading that lowers the Euclidean distance pays. With
//! `--shaping geodesic` (the default) the trainer replaces that term by
//! `beta_target * (g_prev - g_now)`, where `g` is the length of the shortest path around
//! the static obstacles (inflated by 0.30 m) from the robot's true position. It is
//! potential-based shaping (Ng et al. 1999, `Phi = -beta * g`), so it changes which policy
//! is learnt fastest, not which policy is optimal; the goal and failure rewards are the
//! paper's. The policy still sees only the 28-value observation: `g` is privileged
//! training information, like the ground truth the simulator already has. Evaluation
//! never uses it.
//!
//! `g` comes from a distance field: Dijkstra from the goal over a 0.1 m grid with 16
//! neighbours (metric error under 3 %), read with bilinear interpolation.
//!
//! ```
//! use floe_learn::shaping::GeoField;
//! use sim::geometry::Vec2;
//! let s = sim::scenario::Scenario::load("paper-case2").unwrap();
//! let f = GeoField::new(&s);
//! // behind the first partition wall the geodesic distance exceeds the straight line
//! let p = Vec2::new(3.5, 7.0);
//! assert!(f.at(p) > (s.goal - p).length() + 1.0);
//! ```

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::Arc;

use sim::geometry::Vec2;
use sim::scenario::Scenario;

/// Grid cell edge, metres.
pub const CELL_M: f32 = 0.1;
/// Obstacles are inflated by this, metres (the robot's half-width and a margin).
pub const CLEARANCE_M: f32 = 0.30;

/// A geodesic distance-to-goal field.
#[derive(Debug, Clone)]
pub struct GeoField {
    nx: usize,
    ny: usize,
    dist: Vec<f32>,
    goal: Vec2,
}

#[derive(PartialEq)]
struct Node(f32, usize);
impl Eq for Node {}
impl Ord for Node {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

impl GeoField {
    pub fn new(s: &Scenario) -> Self {
        let nx = ((s.width / CELL_M).ceil() as usize).max(1);
        let ny = ((s.height / CELL_M).ceil() as usize).max(1);
        let rects = s.solid_rects();
        let center =
            |i: usize, j: usize| Vec2::new((i as f32 + 0.5) * CELL_M, (j as f32 + 0.5) * CELL_M);
        let free: Vec<bool> = (0..nx * ny)
            .map(|k| {
                let c = center(k % nx, k / nx);
                rects.iter().all(|r| r.distance_to_point(c) > CLEARANCE_M)
            })
            .collect();
        let mut dist = vec![f32::INFINITY; nx * ny];
        let mut heap = BinaryHeap::new();
        // Seed the free cells around the goal with their straight-line distance.
        let gi = (s.goal.x / CELL_M) as i64;
        let gj = (s.goal.y / CELL_M) as i64;
        for dj in -3..=3 {
            for di in -3..=3 {
                let (i, j) = (gi + di, gj + dj);
                if i < 0 || j < 0 || i >= nx as i64 || j >= ny as i64 {
                    continue;
                }
                let k = j as usize * nx + i as usize;
                if free[k] {
                    dist[k] = (center(i as usize, j as usize) - s.goal).length();
                    heap.push(Node(dist[k], k));
                }
            }
        }
        const STEPS: [(i64, i64); 16] = [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
            (1, 2),
            (2, 1),
            (-1, 2),
            (-2, 1),
            (1, -2),
            (2, -1),
            (-1, -2),
            (-2, -1),
        ];
        let ok = |i: i64, j: i64| {
            i >= 0 && j >= 0 && i < nx as i64 && j < ny as i64 && free[j as usize * nx + i as usize]
        };
        while let Some(Node(d, k)) = heap.pop() {
            if d > dist[k] {
                continue;
            }
            let (i, j) = ((k % nx) as i64, (k / nx) as i64);
            for (di, dj) in STEPS {
                let (a, b) = (i + di, j + dj);
                if !ok(a, b) {
                    continue;
                }
                // A knight move passes through the two cells beside it.
                if di.abs() + dj.abs() == 3 {
                    let (si, sj) = (di.signum(), dj.signum());
                    let mid = if di.abs() == 2 {
                        (i + si, j)
                    } else {
                        (i, j + sj)
                    };
                    if !ok(mid.0, mid.1) || !ok(i + si, j + sj) {
                        continue;
                    }
                }
                if di.abs() + dj.abs() == 2 && (!ok(i + di, j) || !ok(i, j + dj)) {
                    continue;
                }
                let nk = b as usize * nx + a as usize;
                let nd = d + CELL_M * ((di * di + dj * dj) as f32).sqrt();
                if nd < dist[nk] {
                    dist[nk] = nd;
                    heap.push(Node(nd, nk));
                }
            }
        }
        Self {
            nx,
            ny,
            dist,
            goal: s.goal,
        }
    }

    /// The geodesic distance from `p` to the goal, metres (the straight line if `p` is far
    /// from every reachable cell).
    pub fn at(&self, p: Vec2) -> f32 {
        let fx = p.x / CELL_M - 0.5;
        let fy = p.y / CELL_M - 0.5;
        let (i0, j0) = (fx.floor() as i64, fy.floor() as i64);
        let (tx, ty) = (fx - i0 as f32, fy - j0 as f32);
        let get = |i: i64, j: i64| {
            if i < 0 || j < 0 || i >= self.nx as i64 || j >= self.ny as i64 {
                f32::INFINITY
            } else {
                self.dist[j as usize * self.nx + i as usize]
            }
        };
        let c = [
            get(i0, j0),
            get(i0 + 1, j0),
            get(i0, j0 + 1),
            get(i0 + 1, j0 + 1),
        ];
        if c.iter().all(|v| v.is_finite()) {
            return (c[0] * (1.0 - tx) + c[1] * tx) * (1.0 - ty)
                + (c[2] * (1.0 - tx) + c[3] * tx) * ty;
        }
        // Near an obstacle: the nearest reachable cell of a 5 x 5 neighbourhood plus the way there.
        let mut best = f32::INFINITY;
        for dj in -2..=3 {
            for di in -2..=3 {
                let (i, j) = (i0 + di, j0 + dj);
                let v = get(i, j);
                if v.is_finite() {
                    let c = Vec2::new((i as f32 + 0.5) * CELL_M, (j as f32 + 0.5) * CELL_M);
                    best = best.min(v + (c - p).length());
                }
            }
        }
        if best.is_finite() {
            best
        } else {
            (self.goal - p).length()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_space_is_the_straight_line_and_walls_add_detours() {
        let s = Scenario::load("paper-case2").unwrap();
        let f = GeoField::new(&s);
        // near the goal, in the open: within 3 % of the straight line
        let p = Vec2::new(10.0, 10.5);
        let e = (s.goal - p).length();
        assert!((f.at(p) - e).abs() < 0.03 * e + 0.05, "{} vs {e}", f.at(p));
        // from the start: about the shortest path's length
        let sp = sim::path::shortest_path(&s).unwrap();
        let g = f.at(s.start.position());
        assert!(
            (g - sp.to_goal_point_m).abs() < 0.05 * sp.to_goal_point_m,
            "{g} vs {}",
            sp.to_goal_point_m
        );
        // smooth: a 1.5 cm step changes it by at most a little more than 1.5 cm
        let q = Vec2::new(2.0, 2.0);
        let d = f.at(q) - f.at(q + Vec2::new(0.015, 0.0));
        assert!(d.abs() < 0.02, "{d}");
    }
}

/// Which progress term the learner is rewarded with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shaping {
    /// The paper's: straight-line progress (the `Env`'s reward as is).
    Euclidean,
    /// Geodesic progress (see the module doc).
    Geodesic,
}

impl Shaping {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Euclidean => "euclidean",
            Self::Geodesic => "geodesic",
        }
    }
}

/// Turns the `Env`'s reward into the learner's for one episode.
#[derive(Debug, Clone)]
pub struct Shaper {
    field: Option<Arc<GeoField>>,
    beta: f32,
    d_prev: f32,
    g_prev: f32,
}

impl Shaper {
    /// For an episode whose scenario has the distance field `field`, which `env` has just
    /// been reset into.
    pub fn new(shaping: Shaping, field: Arc<GeoField>, env: &sim::env::Env) -> Self {
        let p = env.world().pose().position();
        let field = (shaping == Shaping::Geodesic).then_some(field);
        Self {
            g_prev: field.as_ref().map_or(0.0, |f| f.at(p)),
            field,
            beta: sim::reward::RewardParams::default().beta_target,
            d_prev: env.world().distance_to_goal(),
        }
    }

    /// The learner's reward for the step `env` just took, which returned `step`.
    pub fn reward(&mut self, env: &sim::env::Env, step: &sim::env::Step) -> f32 {
        let Some(f) = &self.field else {
            return step.reward;
        };
        let d = env.world().distance_to_goal();
        let g = f.at(env.world().pose().position());
        let r = if step.outcome == sim::episode::Outcome::Running {
            step.reward + self.beta * ((self.g_prev - g) - (self.d_prev - d))
        } else {
            step.reward
        };
        self.d_prev = d;
        self.g_prev = g;
        r
    }
}

//! A seeded random-world generator for training and generalisation tests.
//!
//! `generate(seed)` gives a walled room of 8-14 m a side with 6-14 rectangular blocks (at
//! least 0.6 m apart, as in the paper), 1-3 people patrolling across the route, and a
//! start and goal in opposite corners' regions. Every world it returns has a feasible
//! route (checked with `path::shortest_path`); a draw without one is redrawn. The draws
//! come from one [`Pcg64Mcg`] stream per seed (see [`crate::rng`]).
//!
//! ```
//! let a = sim::random_world::generate(9);
//! let b = sim::random_world::generate(9);
//! assert_eq!(a, b);
//! assert!(sim::path::shortest_path(&a).is_some());
//! ```

use rand::RngExt;

use crate::collision::rect_rect_distance;
use crate::geometry::{Pose2, Rect, Vec2};
use crate::lidar::LidarParams;
use crate::rng::{Pcg64Mcg, SeedableRng};
use crate::robot::RobotParams;
use crate::scenario::{Obstacle, ObstacleKind, PersonSpec, Scenario};

/// Minimum gap between blocks, metres (the paper's 0.6 m).
pub const MIN_BLOCK_GAP: f32 = 0.6;

/// A random world from `seed`, always with a feasible route.
pub fn generate(seed: u64) -> Scenario {
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x5EED_F10E);
    loop {
        let s = draw(&mut rng, seed);
        if crate::path::shortest_path(&s).is_some() {
            return s;
        }
    }
}

fn draw(rng: &mut Pcg64Mcg, seed: u64) -> Scenario {
    let width: f32 = rng.random_range(8.0..14.0);
    let height: f32 = rng.random_range(8.0..14.0);
    let margin = 1.0;
    let start = Vec2::new(
        rng.random_range(margin..width * 0.25),
        rng.random_range(margin..height * 0.25),
    );
    let goal = Vec2::new(
        rng.random_range(width * 0.75..width - margin),
        rng.random_range(height * 0.75..height - margin),
    );
    let (start, goal) = if rng.random::<bool>() {
        (start, goal)
    } else {
        // Swap the roles of the corners so the route runs either way.
        (Vec2::new(start.x, goal.y), Vec2::new(goal.x, start.y))
    };
    let heading = (goal - start).normalize_or_zero();
    let yaw = heading.y.atan2(heading.x) + rng.random_range(-0.6..0.6);

    let n_blocks = rng.random_range(6..=14);
    let mut obstacles: Vec<Obstacle> = Vec::with_capacity(n_blocks);
    let mut tries = 0;
    while obstacles.len() < n_blocks && tries < 500 {
        tries += 1;
        let size = Vec2::new(rng.random_range(0.3..1.6), rng.random_range(0.3..1.6));
        let rect = Rect {
            center: Vec2::new(
                rng.random_range(0.5..width - 0.5),
                rng.random_range(0.5..height - 0.5),
            ),
            size,
            yaw: if rng.random::<f32>() < 0.5 {
                0.0
            } else {
                rng.random_range(-1.5..1.5)
            },
        };
        let in_bounds = rect
            .corners()
            .iter()
            .all(|c| c.x > 0.0 && c.y > 0.0 && c.x < width && c.y < height);
        let spaced = obstacles
            .iter()
            .all(|o| rect_rect_distance(&o.rect, &rect) >= MIN_BLOCK_GAP);
        let clear_of_ends =
            rect.distance_to_point(start) > 1.2 && rect.distance_to_point(goal) > 1.0;
        if in_bounds && spaced && clear_of_ends {
            obstacles.push(Obstacle {
                kind: ObstacleKind::Block,
                rect,
            });
        }
    }

    // People cross the route: a patrol segment through a point on the start-goal line.
    let n_people = rng.random_range(1..=3);
    let normal = Vec2::new(-heading.y, heading.x);
    let mut people = Vec::with_capacity(n_people);
    for _ in 0..n_people {
        let along = rng.random_range(0.3..0.8f32);
        let mid = start + (goal - start) * along;
        let half = rng.random_range(1.5..3.5f32);
        let clamp = |p: Vec2| Vec2::new(p.x.clamp(0.4, width - 0.4), p.y.clamp(0.4, height - 0.4));
        people.push(PersonSpec {
            radius: 0.25,
            speed: rng.random_range(0.2..0.6),
            route: vec![clamp(mid - normal * half), clamp(mid + normal * half)],
            closed: false,
            start_phase: None,
        });
    }

    Scenario {
        name: format!("random:{seed}"),
        description: format!(
            "generated world {seed}: {} blocks, {} people",
            obstacles.len(),
            people.len()
        ),
        width,
        height,
        boundary_walls: true,
        obstacles,
        people,
        start: Pose2::new(start.x, start.y, crate::geometry::wrap_angle(yaw)),
        goal,
        goal_tolerance: 0.35,
        robot: RobotParams::default(),
        lidar: LidarParams::default(),
        dt: 0.1,
        max_sim_seconds: 300.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Computed before the generators moved to `rng`: a seed's world must never change
    /// (evaluations on `random:N` depend on it).
    #[test]
    fn world_9_is_pinned() {
        let w = generate(9);
        assert_eq!(
            (w.width.to_bits(), w.height.to_bits()),
            (0x4124_1e20, 0x4158_c8b8)
        );
        let start = (
            w.start.x.to_bits(),
            w.start.y.to_bits(),
            w.start.theta.to_bits(),
        );
        assert_eq!(start, (0x3ffc_9b30, 0x4129_d877, 0xbfbd_1cfa));
        assert_eq!(
            (w.goal.x.to_bits(), w.goal.y.to_bits()),
            (0x410a_2a43, 0x4018_f182)
        );
        assert_eq!(w.obstacles.len(), 7);
        let r = w.obstacles[0].rect;
        let o0 = [r.center.x, r.center.y, r.size.x, r.size.y, r.yaw].map(f32::to_bits);
        assert_eq!(
            o0,
            [
                0x405d_4a9e,
                0x408b_5b94,
                0x3f22_1508,
                0x3fbf_a250,
                0xbf89_f766
            ]
        );
        assert_eq!(w.people.len(), 1);
        assert_eq!(w.people[0].speed.to_bits(), 0x3ee6_b2ea);
        let p0 = w.people[0].route[0];
        assert_eq!((p0.x.to_bits(), p0.y.to_bits()), (0x40ad_bf74, 0x4041_c8d9));
    }

    #[test]
    fn worlds_are_valid_spaced_and_feasible() {
        for seed in 0..20 {
            let s = generate(seed);
            assert!(s.footprint_blocked(s.start).is_none(), "seed {seed}");
            for (i, a) in s.obstacles.iter().enumerate() {
                for b in &s.obstacles[i + 1..] {
                    assert!(rect_rect_distance(&a.rect, &b.rect) >= MIN_BLOCK_GAP - 1e-4);
                }
            }
            assert!(crate::path::shortest_path(&s).is_some());
            assert!(!s.people.is_empty());
        }
        assert_ne!(generate(1), generate(2));
    }
}

//! The simulated world: the static map (parry2d's `Bvh` over the obstacles), the walking
//! people, and the robot's base, stepped one control tick at a time.
//!
//! `World` is what `floe-sim` drives from wheel commands; `Env` wraps it for training.
//!
//! ```
//! use sim::{scenario::Scenario, world::World, robot::WheelSpeeds, lidar::SCAN_BEAMS};
//! let scenario = Scenario::load("paper-case1").unwrap();
//! let mut world = World::new(&scenario, 7);
//! let mut scan = [0.0f32; SCAN_BEAMS];
//! world.scan(&mut scan);
//! // The robot starts at (1, 1) facing the goal; beam 0 looks back at the corner (0, 0).
//! assert!((scan[0] - 2f32.sqrt()).abs() < 0.05);
//! world.advance(WheelSpeeds { left: 3.0, right: 3.0 });
//! assert_eq!(world.tick(), 1);
//! ```

use parry2d::bounding_volume::Aabb;
use parry2d::partitioning::{Bvh, BvhBuildStrategy};
use parry2d::query::{PointQuery, Ray, RayCast};
use parry2d::shape::Cuboid;

use crate::collision::{rect_disc_distance, rect_rect_distance};
use crate::geometry::{Pose2, Rect, Vec2};
use crate::kinematics::{DiffDrive, EncoderTicks};
use crate::lidar::{SCAN_BEAMS, beam_directions};
use crate::noise::{Noise, Stream};
use crate::people::Walker;
use crate::robot::{N_ACTIONS, WheelSpeeds};
use crate::scenario::Scenario;
use crate::trajectory::Trajectories;

/// The static obstacles with a bounding-volume hierarchy for ray casts and proximity.
#[derive(Clone)]
pub struct StaticMap {
    rects: Vec<Rect>,
    shapes: Vec<(parry2d::math::Pose, Cuboid)>,
    bvh: Bvh,
}

impl std::fmt::Debug for StaticMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StaticMap")
            .field("rects", &self.rects)
            .finish()
    }
}

impl StaticMap {
    pub fn new(rects: Vec<Rect>) -> Self {
        let shapes: Vec<_> = rects
            .iter()
            .map(|r| (r.pose().to_parry(), Cuboid::new(r.half_extents())))
            .collect();
        let aabbs: Vec<Aabb> = shapes.iter().map(|(p, c)| c.aabb(p)).collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
        Self { rects, shapes, bvh }
    }

    pub fn rects(&self) -> &[Rect] {
        &self.rects
    }

    /// Distance along the unit ray `origin + t dir` to the first obstacle within `max`.
    pub fn cast_ray(&self, origin: Vec2, dir: Vec2, max: f32) -> Option<f32> {
        if self.shapes.is_empty() {
            return None;
        }
        let ray = Ray::new(origin, dir);
        self.bvh
            .cast_ray(&ray, max, |leaf, best| {
                let (pose, cuboid) = &self.shapes[leaf as usize];
                cuboid.cast_ray(pose, &ray, best, true)
            })
            .map(|(_, t)| t)
    }

    /// [`StaticMap::cast_ray`] for a whole fan of rays from one origin at once:
    /// `best[i]` becomes the distance along `dirs[i]`, beam `i` of a full circle whose beam 0
    /// points at world angle `angle_0` (successive beams `TAU / SCAN_BEAMS` apart). The same
    /// numbers as `cast_ray` ray by ray, bit for bit (the same ray-box test, and the nearest
    /// hit does not depend on the order boxes are tried in), but without a tree walk per ray:
    /// each box is tried only on the beams within its angular extent seen from `origin`
    /// (widened by two beams either side), so a scan costs about one box test per beam and
    /// box edge in view.
    pub fn cast_fan(
        &self,
        origin: Vec2,
        angle_0: f32,
        dirs: &[Vec2; SCAN_BEAMS],
        max: f32,
        best: &mut [Option<f32>; SCAN_BEAMS],
    ) {
        use std::f32::consts::{PI, TAU};
        let increment = TAU / SCAN_BEAMS as f32;
        let wrap = |a: f32| {
            let w = (a + PI).rem_euclid(TAU) - PI;
            if w.is_finite() { w } else { 0.0 }
        };
        for ((pose, cuboid), rect) in self.shapes.iter().zip(&self.rects) {
            let to_center = rect.center - origin;
            // Beams [first, first + count) (mod SCAN_BEAMS) may meet this box.
            let (first, count) = if to_center.length() <= rect.half_extents().length() + 1e-3 {
                (0, SCAN_BEAMS) // the origin is in or next to the box: every direction
            } else {
                let reference = to_center.y.atan2(to_center.x);
                let (mut lo, mut hi) = (0.0f32, 0.0f32);
                for c in rect.corners() {
                    let v = c - origin;
                    let d = wrap(v.y.atan2(v.x) - reference);
                    lo = lo.min(d);
                    hi = hi.max(d);
                }
                let start = (reference + lo - angle_0).rem_euclid(TAU) / increment;
                let span = (hi - lo) / increment;
                if !(start.is_finite() && span.is_finite()) {
                    (0, SCAN_BEAMS)
                } else {
                    let first = (start.floor() as i64 - 2).rem_euclid(SCAN_BEAMS as i64) as usize;
                    let count = (span.ceil() as usize + 5).min(SCAN_BEAMS);
                    (first, count)
                }
            };
            for k in 0..count {
                let i = (first + k) % SCAN_BEAMS;
                let ray = Ray::new(origin, dirs[i]);
                let limit = best[i].unwrap_or(max);
                if let Some(t) = cuboid.cast_ray(pose, &ray, limit, true) {
                    best[i] = Some(best[i].map_or(t, |b| b.min(t)));
                }
            }
        }
    }

    /// Whether a footprint overlaps or touches any obstacle.
    pub fn collides(&self, body: &Rect) -> bool {
        self.clearance(body, 1.0) <= 0.0
    }

    /// Distance from a footprint to the nearest obstacle, or `max` if none is nearer.
    pub fn clearance(&self, body: &Rect, max: f32) -> f32 {
        // A point-to-box distance minus the body's enclosing radius never exceeds the true
        // separation, so it is a valid lower bound for the best-first search.
        let reach = body.half_extents().length();
        let best = self.bvh.find_best(
            max + reach + 1e-3,
            |node, _| (node.aabb().distance_to_local_point(body.center, true) - reach).max(0.0),
            |leaf, _| Some(rect_rect_distance(body, &self.rects[leaf as usize])),
        );
        best.map_or(max, |(_, d)| d.min(max))
    }
}

/// Proximity up to which clearance is measured exactly, metres.
pub const CLEARANCE_HORIZON: f32 = 12.0;

/// The whole simulated world at one tick.
#[derive(Debug, Clone)]
pub struct World {
    scenario: Scenario,
    map: StaticMap,
    people: Vec<Walker>,
    base: DiffDrive,
    noise: Noise,
    tick: u64,
    directions: [(f32, f32); SCAN_BEAMS],
}

impl World {
    /// The world of `scenario` at tick 0 of the episode with `seed`.
    pub fn new(scenario: &Scenario, seed: u64) -> Self {
        let mut w = Self {
            scenario: scenario.clone(),
            map: StaticMap::new(scenario.solid_rects()),
            people: Vec::new(),
            base: DiffDrive::new(scenario.start),
            noise: Noise::new(seed),
            tick: 0,
            directions: beam_directions(),
        };
        w.reset(seed);
        w
    }

    /// Back to tick 0 with a new seed (people's phases, noise and slip follow the seed).
    pub fn reset(&mut self, seed: u64) {
        self.noise = Noise::new(seed);
        self.tick = 0;
        self.base = DiffDrive::new(self.scenario.start);
        let noise = self.noise;
        self.people = self
            .scenario
            .people
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let phase = p
                    .start_phase
                    .unwrap_or_else(|| noise.uniform(Stream::People, 0, i as u64));
                Walker::new(p, phase)
            })
            .collect();
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    pub fn map(&self) -> &StaticMap {
        &self.map
    }

    pub fn people(&self) -> &[Walker] {
        &self.people
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    pub fn noise(&self) -> &Noise {
        &self.noise
    }

    /// Simulated time since the episode started, seconds.
    pub fn sim_time(&self) -> f64 {
        // The period as written (0.1, not 0.1f32 = 0.100000001490116): microsecond-rounded.
        let dt = (self.scenario.dt as f64 * 1e6).round() / 1e6;
        self.tick as f64 * dt
    }

    /// Ground-truth pose.
    pub fn pose(&self) -> Pose2 {
        self.base.pose
    }

    /// Ground-truth body twist (v, omega).
    pub fn twist(&self) -> (f32, f32) {
        self.base.twist
    }

    /// Cumulative encoder counts.
    pub fn encoder_ticks(&self) -> EncoderTicks {
        self.base.ticks(&self.scenario.robot)
    }

    /// The robot's footprint rectangle at its true pose.
    pub fn footprint(&self) -> Rect {
        self.footprint_at(self.base.pose)
    }

    /// The robot's footprint rectangle at `pose`.
    fn footprint_at(&self, pose: Pose2) -> Rect {
        Rect {
            center: pose.position(),
            size: Vec2::new(self.scenario.robot.length, self.scenario.robot.width),
            yaw: pose.theta,
        }
    }

    /// Advances one control tick: the base under `cmd`, then the people.
    pub fn advance(&mut self, cmd: WheelSpeeds) {
        let dt = self.scenario.dt;
        self.base
            .advance(&self.scenario.robot, cmd, dt, &self.noise, self.tick);
        let body = self.footprint();
        for p in &mut self.people {
            p.walk(dt, Some(&body));
        }
        self.tick += 1;
    }

    /// World direction of beam `i` given the sine and cosine of the robot's heading.
    #[inline]
    fn beam_direction(&self, i: usize, (s, c): (f32, f32)) -> Vec2 {
        let (lx, ly) = self.directions[i];
        Vec2::new(c * lx - s * ly, s * lx + c * ly)
    }

    /// The nearest person along a ray, if nearer than `best` (or `max`).
    fn people_along(
        &self,
        origin: Vec2,
        dir: Vec2,
        max: f32,
        mut best: Option<f32>,
    ) -> Option<f32> {
        for p in &self.people {
            if let Some(t) = p.cast_ray(origin, dir, best.unwrap_or(max)) {
                best = Some(best.map_or(t, |b| b.min(t)));
            }
        }
        best
    }

    /// The true distance along the beam from `origin` in direction `dir`, if anything is
    /// within range.
    fn beam_truth(&self, origin: Vec2, dir: Vec2) -> Option<f32> {
        let max = self.scenario.lidar.range_max;
        let walls = self.map.cast_ray(origin, dir, max);
        self.people_along(origin, dir, max, walls)
    }

    /// The reading of beam `i` at this tick, noise included (see `lidar` for conventions).
    pub fn beam(&self, i: usize) -> f32 {
        let mut out = [0.0];
        self.beams(&[i], &mut out);
        out[0]
    }

    /// The readings of the beams `indices` at this tick into `out` (one each, in order): the
    /// same numbers as [`World::beam`] beam by beam, with the heading's sine and cosine and
    /// the tick's noise computed once.
    pub fn beams(&self, indices: &[usize], out: &mut [f32]) {
        let pose = self.base.pose;
        let sin_cos = pose.theta.sin_cos();
        let origin = pose.position();
        let noise = self.noise.tick(Stream::Lidar, self.tick);
        for (r, &i) in out.iter_mut().zip(indices) {
            let truth = self.beam_truth(origin, self.beam_direction(i, sin_cos));
            *r = self.scenario.lidar.reading(truth, noise.gaussian(i as u64));
        }
    }

    /// The full 360-beam scan at this tick: the same readings as [`World::beam`] beam by
    /// beam, bit for bit, with the static map cast as one fan ([`StaticMap::cast_fan`]).
    pub fn scan(&self, out: &mut [f32; SCAN_BEAMS]) {
        let pose = self.base.pose;
        let sin_cos = pose.theta.sin_cos();
        let origin = pose.position();
        let max = self.scenario.lidar.range_max;
        let dirs: [Vec2; SCAN_BEAMS] = std::array::from_fn(|i| self.beam_direction(i, sin_cos));
        let mut walls = [None; SCAN_BEAMS];
        let angle_0 = pose.theta + crate::lidar::beam_angle(0);
        self.map.cast_fan(origin, angle_0, &dirs, max, &mut walls);
        let noise = self.noise.tick(Stream::Lidar, self.tick);
        for (i, r) in out.iter_mut().enumerate() {
            let truth = self.people_along(origin, dirs[i], max, walls[i]);
            let n = noise.gaussian(i as u64);
            *r = self.scenario.lidar.reading(truth, n);
        }
    }

    /// Whether the footprint overlaps a wall, block or person.
    pub fn in_collision(&self) -> bool {
        self.clearance() <= 0.0
    }

    /// Distance from the footprint to the nearest wall, block or person (capped at 12 m).
    pub fn clearance(&self) -> f32 {
        let body = self.footprint();
        let mut c = self.map.clearance(&body, CLEARANCE_HORIZON);
        for p in &self.people {
            c = c.min(rect_disc_distance(&body, p.position(), p.radius));
        }
        c
    }

    /// The actions whose trajectory, held from the true pose, brings the footprint into
    /// contact with a wall, a block or a person where they are now: bit `a` set for action
    /// `a`. Every `stride`-th sample pose of `trajectories` is tested, and the last one (with
    /// a stride above 1 a thin obstacle can fall between two tested poses of a hard turn).
    /// It is what the deployed shield estimates from SLAM-lite's map (its Priority cells: the
    /// footprint swept along the same trajectories), from the simulator's true positions;
    /// the trainer's shield uses it.
    pub fn blocked_actions(&self, trajectories: &Trajectories, stride: usize) -> u32 {
        // Every swept point lies within the horizon's path length plus the enclosing
        // radius of the centre, and the footprint holds the disc of its inner radius: with
        // more clearance than their difference nothing can be reached.
        let robot = &self.scenario.robot;
        let reach = trajectories.path_length_m() + robot.circumscribed_radius();
        if self.clearance() > reach - robot.inscribed_radius() {
            return 0;
        }
        self.swept_contacts(trajectories, stride)
    }

    /// [`Self::blocked_actions`] without its shortcut: every action's samples are tested.
    fn swept_contacts(&self, trajectories: &Trajectories, stride: usize) -> u32 {
        let pose = self.base.pose;
        let stride = stride.max(1);
        let mut blocked = 0;
        for a in 0..N_ACTIONS {
            let samples = trajectories.samples(a);
            let hit = samples
                .iter()
                .enumerate()
                .filter(|(k, _)| (k + 1) % stride == 0 || k + 1 == samples.len())
                .any(|(_, &s)| {
                    let body = self.footprint_at(Trajectories::to_world(pose, s));
                    self.map.collides(&body)
                        || self
                            .people
                            .iter()
                            .any(|w| rect_disc_distance(&body, w.position(), w.radius) <= 0.0)
                });
            if hit {
                blocked |= 1 << a;
            }
        }
        blocked
    }

    /// Distance from the robot's centre to the goal.
    pub fn distance_to_goal(&self) -> f32 {
        self.base.pose.distance_to(self.scenario.goal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scan_is_its_beams_bit_for_bit() {
        // built-in scenarios (people walking) and random worlds (many boxes, rotated ones),
        // driven along arcs so the robot sees boxes from every side, close up and far away
        let mut scenarios: Vec<Scenario> = ["paper-case1", "paper-case2", "club-room", "hallway"]
            .iter()
            .map(|n| Scenario::load(n).unwrap())
            .collect();
        scenarios.extend((0..6).map(crate::random_world::generate));
        let mut scan = [0.0; SCAN_BEAMS];
        for (k, s) in scenarios.iter().enumerate() {
            let mut world = World::new(s, k as u64);
            let (l, r) = s.robot.wheel_speeds(0.3, 0.4 - 0.1 * k as f32);
            for tick in 0..120 {
                world.scan(&mut scan);
                for (i, &b) in scan.iter().enumerate() {
                    assert_eq!(
                        b.to_bits(),
                        world.beam(i).to_bits(),
                        "{} tick {tick} beam {i}",
                        s.name
                    );
                }
                world.advance(WheelSpeeds { left: l, right: r });
            }
        }
    }

    fn open_room() -> Scenario {
        Scenario::from_toml_str(
            "room.toml",
            r#"
name = "room"
[world]
size = [10.0, 6.0]
[start]
position = [2.0, 3.0]
[goal]
position = [8.0, 3.0]
[[obstacle]]
center = [6.0, 3.0]
size = [1.0, 2.0]
[lidar]
noise_std = 0.0
"#,
        )
        .unwrap()
    }

    #[test]
    fn rays_hit_hand_computed_distances() {
        let world = World::new(&open_room(), 0);
        // Robot at (2, 3) facing +x. Beam 180 (ahead) hits the block's face at x = 5.5.
        assert!((world.beam(180) - 3.5).abs() < 1e-5, "{}", world.beam(180));
        // Beam 0 (behind) hits the west wall's inner face at x = 0.
        assert!((world.beam(0) - 2.0).abs() < 1e-5);
        // Beam 270 (left, +y) hits the north wall at y = 6; beam 90 the south wall at y = 0.
        assert!((world.beam(270) - 3.0).abs() < 1e-5);
        assert!((world.beam(90) - 3.0).abs() < 1e-5);
        // Beam 225 (45 degrees left): the block's corner region. From (2,3) along (1,1)/sqrt2
        // the ray meets y = 6 at x = 5 before reaching the block (which spans y 2..4 up to x 5.5).
        assert!(
            (world.beam(225) - 3.0 * 2f32.sqrt()).abs() < 1e-4,
            "{}",
            world.beam(225)
        );
    }

    #[test]
    fn out_of_range_is_infinity() {
        let mut s = open_room();
        s.lidar.range_max = 1.0;
        let world = World::new(&s, 0);
        assert_eq!(world.beam(180), f32::INFINITY);
    }

    #[test]
    fn clearance_and_collision_match_geometry() {
        let world = World::new(&open_room(), 0);
        // Footprint spans x 1.65..2.35, y 2.75..3.25: the west wall (x = 0) is nearest.
        assert!(
            (world.clearance() - 1.65).abs() < 1e-4,
            "{}",
            world.clearance()
        );
        let map = world.map();
        let touching = Rect {
            center: Vec2::new(5.5 - 0.35, 3.0),
            size: Vec2::new(0.7, 0.5),
            yaw: 0.0,
        };
        assert!(map.collides(&touching));
        let clear = Rect {
            center: Vec2::new(5.5 - 0.36, 3.0),
            size: Vec2::new(0.7, 0.5),
            yaw: 0.0,
        };
        assert!(!map.collides(&clear));
        assert!((map.clearance(&clear, 12.0) - 0.01).abs() < 1e-4);
    }

    #[test]
    fn blocked_actions_are_the_sweeps_that_meet_an_obstacle() {
        let t = Trajectories::new(crate::trajectory::HORIZON_S, 0.1);
        // 0.25 m in front of the block's face (x = 5.5): straight ahead meets it within the
        // horizon, a hard turn (0.1 m radius) stays clear; in the open nothing is blocked.
        let mut s = open_room();
        s.start = Pose2::new(4.9, 3.0, 0.0);
        let near = World::new(&s, 0);
        let blocked = near.blocked_actions(&t, 1);
        assert_ne!(blocked & (1 << 2), 0, "{blocked:05b}");
        assert_eq!(blocked & (1 << 0 | 1 << 4), 0, "{blocked:05b}");
        assert_eq!(World::new(&open_room(), 0).blocked_actions(&t, 1), 0);
        // The shortcut on clearance never hides a contact: poses all over a scenario with
        // walls, blocks and people, and random worlds.
        use crate::rng::{SeedableRng, SplitMix64, unit};
        let mut rng = SplitMix64::seed_from_u64(3);
        let mut scenarios = vec![Scenario::load("paper-case2").unwrap()];
        scenarios.extend((0..3).map(crate::random_world::generate));
        let (mut some, mut none, mut skipped) = (0, 0, 0);
        for base in &scenarios {
            for k in 0..150u64 {
                let mut s = base.clone();
                s.start = Pose2::new(
                    0.5 + unit(&mut rng) * (s.width - 1.0),
                    0.5 + unit(&mut rng) * (s.height - 1.0),
                    (unit(&mut rng) - 0.5) * std::f32::consts::TAU,
                );
                let w = World::new(&s, k);
                let r = &s.robot;
                let bound = t.path_length_m() + r.circumscribed_radius() - r.inscribed_radius();
                if w.clearance() > bound {
                    skipped += 1; // the shortcut answers
                }
                for stride in [1, 3] {
                    let b = w.blocked_actions(&t, stride);
                    assert_eq!(b, w.swept_contacts(&t, stride), "{:?}", s.start);
                    if b == 0 { none += 1 } else { some += 1 }
                }
            }
        }
        assert!(
            some > 50 && none > 50,
            "{some} poses with a blocked action, {none} without"
        );
        assert!(skipped > 50, "the shortcut answered {skipped} of 600 poses");
    }

    #[test]
    fn same_seed_same_scans() {
        let s = Scenario::load("paper-case1").unwrap();
        let run = |seed| {
            let mut w = World::new(&s, seed);
            let mut scan = [0.0; SCAN_BEAMS];
            let mut acc = Vec::new();
            for _ in 0..30 {
                w.advance(WheelSpeeds {
                    left: 3.0,
                    right: 2.5,
                });
                w.scan(&mut scan);
                acc.extend(scan.iter().map(|r| r.to_bits()));
                acc.push(w.pose().x.to_bits());
            }
            acc
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }
}

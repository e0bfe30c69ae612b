//! Scan-to-map matching: the odometry prediction corrected against the grid.
//!
//! Wheel odometry drifts wherever the wheels slip (a payload makes them slip more), and a
//! heading error of a few degrees puts the robot half a metre off its belief after ten
//! metres. Each tick, before the scan is mapped, [`ScanMatcher::refine`] moves the predicted
//! pose so that the scan's hits land on occupied cells of the map built so far: a few
//! Gauss-Newton steps on `sum (1 - M(S_i(pose)))^2`, with `M` the grid's occupancy
//! probability, interpolated bilinearly between cell centres, and `S_i` the world position
//! of hit `i` (Kohlbrecher et al., "A flexible and scalable SLAM system with full 3D motion
//! estimation", 2011, the matcher of Hector SLAM). A weak pull towards the prediction keeps
//! the directions the scan cannot see (along a featureless corridor) where odometry put
//! them, and a correction larger than [`MatchParams::max_shift_m`] /
//! [`MatchParams::max_turn_rad`], too few hits in the map, or a non-finite result keeps the
//! prediction. The match is as good as the map: hits are mapped at cell centres, so it
//! settles within about half a cell (2.5 cm) of the truth, and it cannot see motion along
//! a corridor without features.
//!
//! ```
//! use floe_slam::grid::{GridParams, ScrollingGrid};
//! use floe_slam::matcher::{MatchParams, ScanMatcher};
//! use sim::geometry::Pose2;
//! use sim::lidar::{LidarParams, SCAN_BEAMS, beam_angle};
//!
//! // a square room 4 m across (its walls through cell centres), seen from its centre
//! const HALF: f32 = 2.025;
//! let room = |pose: Pose2| -> [f32; SCAN_BEAMS] {
//!     std::array::from_fn(|i| {
//!         let a = pose.theta + beam_angle(i);
//!         let (dx, dy) = (a.cos(), a.sin());
//!         let tx = if dx > 0.0 { (HALF - pose.x) / dx } else { (-HALF - pose.x) / dx };
//!         let ty = if dy > 0.0 { (HALF - pose.y) / dy } else { (-HALF - pose.y) / dy };
//!         tx.min(ty)
//!     })
//! };
//! let lidar = LidarParams { noise_std: 0.0, ..LidarParams::default() };
//! let truth = Pose2::new(0.0, 0.0, 0.0);
//! let mut grid = ScrollingGrid::new(GridParams::default(), 0.0, 0.0);
//! for _ in 0..3 {
//!     grid.integrate_scan(&room(truth), truth, &lidar);
//! }
//! // odometry believes the robot 1.5 cm to the left and half a degree off
//! let guess = Pose2::new(0.0, 0.015, 0.0087);
//! let m = ScanMatcher::new(MatchParams::default()).refine(&grid, &room(truth), &lidar, guess);
//! assert!(m.accepted);
//! assert!(m.pose.x.abs() < 0.005 && m.pose.y.abs() < 0.005, "{m:?}");
//! assert!(m.pose.theta.abs() < 0.002, "{m:?}");
//! ```

use sim::geometry::Pose2;
use sim::lidar::{LidarParams, SCAN_BEAMS, beam_directions};

use shared_types::{GRID_CELLS, GRID_H, GRID_W};

use crate::grid::{ScrollingGrid, probability};

const W: usize = GRID_W;
const H: usize = GRID_H;

/// How [`ScanMatcher::refine`] searches and when it trusts the result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchParams {
    /// Gauss-Newton steps per scan at most (default 4; it stops early once a step moves the
    /// pose by less than a hundredth of a cell and 0.01 mrad).
    pub iterations: u32,
    /// Largest accepted correction of the position, metres (default 0.10: odometry drifts
    /// millimetres a tick, a larger jump is a wrong match).
    pub max_shift_m: f32,
    /// Largest accepted correction of the heading, radians (default 0.05, about 3 degrees).
    pub max_turn_rad: f32,
    /// Fewest hits inside the grid for a match (default 40).
    pub min_points: usize,
    /// Pull towards the prediction, per square cell of shift (default 20; a hit on a wall
    /// contributes about 0.6 across the wall, so the few hundred hits of a scan outweigh it
    /// wherever they constrain the pose, and it decides the directions they do not).
    pub prior_shift: f32,
    /// Pull towards the predicted heading, per square radian (default 20,000; a hit 3 m away
    /// contributes about 2,000).
    pub prior_turn: f32,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self {
            iterations: 4,
            max_shift_m: 0.10,
            max_turn_rad: 0.05,
            min_points: 40,
            prior_shift: 20.0,
            prior_turn: 20_000.0,
        }
    }
}

/// The result of one match.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    /// The refined pose, or the prediction if the match was not accepted.
    pub pose: Pose2,
    /// Hits that fell inside the grid in the last step.
    pub points: usize,
    /// Whether the refined pose was taken.
    pub accepted: bool,
}

/// The matcher: beam directions and the occupancy table, computed once. Matching allocates
/// nothing.
#[derive(Debug, Clone)]
pub struct ScanMatcher {
    params: MatchParams,
    directions: [(f32, f32); SCAN_BEAMS],
    /// Occupancy probability by cell value (0.5 unknown).
    occupancy: [f32; 256],
}

impl ScanMatcher {
    pub fn new(params: MatchParams) -> Self {
        Self {
            params,
            directions: beam_directions(),
            occupancy: std::array::from_fn(|k| probability(k as u8 as i8)),
        }
    }

    pub fn params(&self) -> &MatchParams {
        &self.params
    }

    /// Refines `guess` (world frame) so that `scan`'s hits fit `grid` (see the module doc).
    /// Never panics, whatever the ranges hold; returns the guess unchanged when it does not
    /// trust the match.
    pub fn refine(
        &self,
        grid: &ScrollingGrid,
        scan: &[f32; SCAN_BEAMS],
        lidar: &LidarParams,
        guess: Pose2,
    ) -> Match {
        let rejected = |points| Match {
            pose: guess,
            points,
            accepted: false,
        };
        if !(guess.x.is_finite() && guess.y.is_finite() && guess.theta.is_finite()) {
            return rejected(0);
        }
        let res = grid.resolution_m();
        // Hits in the robot frame, in cells.
        let mut hits = [(0.0f32, 0.0f32); SCAN_BEAMS];
        let mut n_hits = 0;
        for (&r, &(dx, dy)) in scan.iter().zip(&self.directions) {
            if r >= lidar.range_min && r < lidar.range_max {
                hits[n_hits] = (dx * r / res, dy * r / res);
                n_hits += 1;
            }
        }
        if n_hits < self.params.min_points {
            return rejected(0);
        }
        let hits = &hits[..n_hits];
        // Unknowns: the robot's position in grid-local cells, and its heading.
        let start = grid.local_coords(guess.x, guess.y);
        let start = [
            f64::from(start.0),
            f64::from(start.1),
            f64::from(guess.theta),
        ];
        let mut xi = start;
        let mut points = 0;
        for _ in 0..self.params.iterations {
            let (s, c) = (xi[2] as f32).sin_cos();
            let (tx, ty) = (xi[0] as f32, xi[1] as f32);
            let mut h = [[0.0f64; 3]; 3];
            let mut b = [0.0f64; 3];
            points = 0;
            for block in hits.chunks(LANES) {
                let lanes = Lanes::sample(&self.occupancy, grid.cells(), block, (s, c), (tx, ty));
                for l in 0..block.len() {
                    if !lanes.inside[l] {
                        continue;
                    }
                    let (gx, gy, rx, ry) = (lanes.gx[l], lanes.gy[l], lanes.rx[l], lanes.ry[l]);
                    points += 1;
                    // d S / d theta = (-ry, rx)
                    let j = [f64::from(gx), f64::from(gy), f64::from(gy * rx - gx * ry)];
                    let r = f64::from(1.0 - lanes.m[l]);
                    // the upper triangle only (h is symmetric; mirrored after the sum)
                    h[0][0] += j[0] * j[0];
                    h[0][1] += j[0] * j[1];
                    h[0][2] += j[0] * j[2];
                    h[1][1] += j[1] * j[1];
                    h[1][2] += j[1] * j[2];
                    h[2][2] += j[2] * j[2];
                    for (bk, &jk) in b.iter_mut().zip(&j) {
                        *bk += jk * r;
                    }
                }
            }
            if points < self.params.min_points {
                return rejected(points);
            }
            (h[1][0], h[2][0], h[2][1]) = (h[0][1], h[0][2], h[1][2]);
            let prior = [
                f64::from(self.params.prior_shift),
                f64::from(self.params.prior_shift),
                f64::from(self.params.prior_turn),
            ];
            for k in 0..3 {
                h[k][k] += prior[k];
                b[k] += prior[k] * (start[k] - xi[k]);
            }
            let Some(step) = solve3(&h, &b) else {
                return rejected(points);
            };
            for k in 0..3 {
                xi[k] += step[k];
            }
            // converged: a hundredth of a cell and a hundredth of a milliradian
            if step[0].hypot(step[1]) < 0.01 && step[2].abs() < 1e-5 {
                break;
            }
        }
        let shift_m = ((xi[0] - start[0]).hypot(xi[1] - start[1]) * f64::from(res)) as f32;
        let turn = (xi[2] - start[2]).abs() as f32;
        if !(shift_m <= self.params.max_shift_m && turn <= self.params.max_turn_rad) {
            return rejected(points); // also NaN
        }
        let pose = Pose2::new(
            guess.x + ((xi[0] - start[0]) * f64::from(res)) as f32,
            guess.y + ((xi[1] - start[1]) * f64::from(res)) as f32,
            guess.theta + (xi[2] - start[2]) as f32,
        );
        Match {
            pose,
            points,
            accepted: true,
        }
    }
}

/// Hits [`Lanes::sample`] takes at a time.
const LANES: usize = 8;

/// Up to [`LANES`] hits placed at a pose and sampled in the map: where each lands (robot
/// frame turned, in cells), whether it lands inside the grid, and the occupancy probability
/// there, bilinear between cell centres, with its gradient (per cell).
struct Lanes {
    rx: [f32; LANES],
    ry: [f32; LANES],
    inside: [bool; LANES],
    m: [f32; LANES],
    gx: [f32; LANES],
    gy: [f32; LANES],
}

impl Lanes {
    /// Samples `hits` (robot frame, cells; at most [`LANES`]) placed at heading sine and
    /// cosine `(s, c)` and grid-local position `(tx, ty)`. The arithmetic runs lane by lane
    /// in loops of their own (vector lanes), apart from the table reads between them; each
    /// lane computes what one hit at a time computed, operation for operation. Compiled for
    /// the baseline and for AVX2, chosen at run time (see the grid module: the same bits
    /// either way). The sums over the hits stay in the hits' order, in f64, outside.
    #[multiversion::multiversion(targets("x86_64+avx2"))]
    fn sample(
        occupancy: &[f32; 256],
        cells: &[i8; GRID_CELLS],
        hits: &[(f32, f32)],
        (s, c): (f32, f32),
        (tx, ty): (f32, f32),
    ) -> Lanes {
        let n = hits.len().min(LANES);
        let mut q = [(0.0f32, 0.0f32); LANES];
        q[..n].copy_from_slice(&hits[..n]);
        let mut out = Lanes {
            rx: [0.0; LANES],
            ry: [0.0; LANES],
            inside: [false; LANES],
            m: [0.0; LANES],
            gx: [0.0; LANES],
            gy: [0.0; LANES],
        };
        let mut fx = [0.0f32; LANES];
        let mut fy = [0.0f32; LANES];
        let mut k = [0usize; LANES];
        for l in 0..LANES {
            let (qx, qy) = q[l];
            let (rx, ry) = (c * qx - s * qy, s * qx + c * qy);
            let (u, v) = ((tx + rx) - 0.5, (ty + ry) - 0.5);
            // the cell below and left, and the one beyond it, both in the grid (false for
            // NaN and infinities); `u < W - 1` is `(u as usize) + 1 < W` for 0 <= u < 2^64
            // (one hit at a time, a point 2^64 cells away overflowed that sum)
            let inside = (u >= 0.0) & (v >= 0.0) & (u < (W - 1) as f32) & (v < (H - 1) as f32);
            let (u, v) = if inside { (u, v) } else { (0.0, 0.0) };
            let (i, j) = (u as i32, v as i32);
            (fx[l], fy[l]) = (u - i as f32, v - j as f32);
            k[l] = j as usize * W + i as usize;
            (out.rx[l], out.ry[l], out.inside[l]) = (rx, ry, inside);
        }
        let at = |k: usize| occupancy[cells[k] as u8 as usize];
        let mut corners = [[0.0f32; 4]; LANES];
        for (corner, &k) in corners.iter_mut().zip(&k) {
            *corner = [at(k), at(k + 1), at(k + W), at(k + W + 1)];
        }
        for l in 0..LANES {
            let [m00, m10, m01, m11] = corners[l];
            let (fx, fy) = (fx[l], fy[l]);
            out.m[l] =
                (1.0 - fy) * ((1.0 - fx) * m00 + fx * m10) + fy * ((1.0 - fx) * m01 + fx * m11);
            out.gx[l] = (1.0 - fy) * (m10 - m00) + fy * (m11 - m01);
            out.gy[l] = (1.0 - fx) * (m01 - m00) + fx * (m11 - m10);
        }
        // lanes past the hits: not inside
        for inside in &mut out.inside[n..] {
            *inside = false;
        }
        out
    }
}

/// Solves the symmetric 3 x 3 system `h x = b` (Cramer's rule); `None` if it is singular.
fn solve3(h: &[[f64; 3]; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(h);
    if d.is_nan() || d.abs() <= 1e-12 {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut m = *h;
        for row in 0..3 {
            m[row][k] = b[row];
        }
        *xk = det(&m) / d;
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridParams;
    use sim::rng::{Rng, SeedableRng, SplitMix64, unit};
    use sim::scenario::Scenario;
    use sim::world::World;

    /// One hit at a time, as the matcher sampled before its lanes: the reference
    /// [`Lanes::sample`] is tested against (`None` outside the grid; a point 2^64 cells
    /// away, whose index sum overflowed before, is outside too).
    fn sample_one(
        occupancy: &[f32; 256],
        cells: &[i8; GRID_CELLS],
        x: f32,
        y: f32,
    ) -> Option<(f32, f32, f32)> {
        let (u, v) = (x - 0.5, y - 0.5);
        if !(u >= 0.0 && v >= 0.0) {
            return None;
        }
        let (i, j) = (u as usize, v as usize);
        if i.checked_add(1)? >= W || j.checked_add(1)? >= H {
            return None;
        }
        let (fx, fy) = (u - i as f32, v - j as f32);
        let k = j * W + i;
        let at = |k: usize| occupancy[cells[k] as u8 as usize];
        let (m00, m10, m01, m11) = (at(k), at(k + 1), at(k + W), at(k + W + 1));
        let m = (1.0 - fy) * ((1.0 - fx) * m00 + fx * m10) + fy * ((1.0 - fx) * m01 + fx * m11);
        let gx = (1.0 - fy) * (m10 - m00) + fy * (m11 - m01);
        let gy = (1.0 - fx) * (m01 - m00) + fx * (m11 - m10);
        Some((m, gx, gy))
    }

    #[test]
    fn lanes_sample_what_one_hit_at_a_time_samples() {
        let matcher = ScanMatcher::new(MatchParams::default());
        let mut rng = SplitMix64::seed_from_u64(7);
        let mut cells = [0i8; GRID_CELLS];
        for c in cells.iter_mut() {
            *c = (rng.next_u64() >> 56) as u8 as i8;
        }
        let edge = (W - 1) as f32 + 0.5; // u = W - 1: the first point outside
        let specials = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            0.49999997,
            edge,
            edge - 1e-4,
            1e30,
            -1e30,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            127.3,
            254.999,
        ];
        let mut hits = Vec::new();
        for &a in &specials {
            for &b in &specials {
                hits.push((a, b));
            }
        }
        for _ in 0..2000 {
            hits.push((unit(&mut rng) * 300.0 - 20.0, unit(&mut rng) * 300.0 - 20.0));
        }
        let poses = [
            (0.0f32, 1.0f32, 0.0f32, 0.0f32),
            (0.6, 0.8, 3.25, -1.5),
            (0.0, 1.0, 1e30, 0.0),
        ];
        let mut compared = 0;
        for &(s, c, tx, ty) in &poses {
            // every block length from 1 to LANES
            let mut rest = &hits[..];
            let mut len = 1;
            while !rest.is_empty() {
                let (block, tail) = rest.split_at(len.min(rest.len()));
                let lanes = Lanes::sample(&matcher.occupancy, &cells, block, (s, c), (tx, ty));
                for (l, &(qx, qy)) in block.iter().enumerate() {
                    let (rx, ry) = (c * qx - s * qy, s * qx + c * qy);
                    let one = sample_one(&matcher.occupancy, &cells, tx + rx, ty + ry);
                    assert_eq!(lanes.inside[l], one.is_some(), "{qx} {qy} at {tx} {ty}");
                    if let Some((m, gx, gy)) = one {
                        let got = (
                            lanes.m[l],
                            lanes.gx[l],
                            lanes.gy[l],
                            lanes.rx[l],
                            lanes.ry[l],
                        );
                        assert_eq!(
                            (got.0.to_bits(), got.1.to_bits(), got.2.to_bits()),
                            (m.to_bits(), gx.to_bits(), gy.to_bits())
                        );
                        assert_eq!(
                            (got.3.to_bits(), got.4.to_bits()),
                            (rx.to_bits(), ry.to_bits())
                        );
                        compared += 1;
                    }
                }
                assert!(lanes.inside[block.len()..].iter().all(|&i| !i));
                rest = tail;
                len = len % LANES + 1;
            }
        }
        assert!(compared > 2000, "{compared} hits inside the grid");
    }

    #[test]
    fn solve3_solves_and_refuses_singular_systems() {
        let h = [[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]];
        let x = solve3(&h, &[1.0, 2.0, 3.0]).unwrap();
        for (row, want) in h.iter().zip([1.0, 2.0, 3.0]) {
            let got: f64 = row.iter().zip(&x).map(|(a, b)| a * b).sum();
            assert!((got - want).abs() < 1e-12);
        }
        assert!(
            solve3(
                &[[1.0, 2.0, 0.0], [2.0, 4.0, 0.0], [0.0, 0.0, 1.0]],
                &[1.0; 3]
            )
            .is_none()
        );
    }

    /// A map of paper-case1 built from the true poses of a short drive, and the scans.
    fn mapped(seed: u64) -> (ScrollingGrid, World, LidarParams) {
        let s = Scenario::load("paper-case1").unwrap();
        let mut world = World::new(&s, seed);
        let mut grid = ScrollingGrid::new(GridParams::default(), s.start.x, s.start.y);
        let (l, r) = s.robot.wheel_speeds(0.15, 0.05);
        let mut scan = [0.0; SCAN_BEAMS];
        for _ in 0..30 {
            world.scan(&mut scan);
            grid.integrate_scan(&scan, world.pose(), &s.lidar);
            world.advance(sim::robot::WheelSpeeds { left: l, right: r });
        }
        (grid, world, s.lidar)
    }

    #[test]
    fn a_perturbed_guess_is_pulled_towards_the_truth() {
        // Odometry errs by millimetres a tick; from errors of a centimetre or a third of a
        // degree the match gets within the map's resolution (the hits sit at cell centres,
        // so the optimum is within half a cell of the truth), and it corrects the heading.
        let matcher = ScanMatcher::new(MatchParams::default());
        for seed in 0..4 {
            let (grid, world, lidar) = mapped(seed);
            let mut scan = [0.0; SCAN_BEAMS];
            world.scan(&mut scan);
            let truth = world.pose();
            for (dx, dy, dth) in [(0.01, 0.0, 0.0), (0.0, 0.01, 0.005), (0.0, 0.0, 0.01)] {
                let guess = Pose2::new(truth.x + dx, truth.y + dy, truth.theta + dth);
                let m = matcher.refine(&grid, &scan, &lidar, guess);
                assert!(m.accepted && m.points > 200, "seed {seed}: {m:?}");
                let after = (m.pose.x - truth.x).hypot(m.pose.y - truth.y);
                assert!(after < 0.01, "seed {seed}: {after} m off");
                let turn = (m.pose.theta - truth.theta).abs();
                assert!(
                    turn < 0.004 && (dth == 0.0 || turn < dth / 2.0),
                    "seed {seed}: {m:?}"
                );
            }
            // the true pose stays (within the noise of the scan)
            let m = matcher.refine(&grid, &scan, &lidar, truth);
            assert!(
                (m.pose.x - truth.x).hypot(m.pose.y - truth.y) < 0.01,
                "{m:?}"
            );
        }
    }

    #[test]
    fn untrusted_matches_keep_the_prediction() {
        let matcher = ScanMatcher::new(MatchParams::default());
        let (grid, world, lidar) = mapped(1);
        let truth = world.pose();
        // nothing to match against: no returns, or garbage
        for junk in [f32::INFINITY, f32::NAN, -1.0, 0.0] {
            let m = matcher.refine(&grid, &[junk; SCAN_BEAMS], &lidar, truth);
            assert_eq!((m.pose, m.accepted), (truth, false), "{junk}");
        }
        // a guess far outside the map
        let far = Pose2::new(truth.x + 500.0, truth.y, truth.theta);
        let mut scan = [0.0; SCAN_BEAMS];
        world.scan(&mut scan);
        let m = matcher.refine(&grid, &scan, &lidar, far);
        assert_eq!((m.pose, m.accepted), (far, false));
        // a non-finite guess
        let nan = Pose2::new(f32::NAN, 0.0, 0.0);
        assert!(!matcher.refine(&grid, &scan, &lidar, nan).accepted);
        // an empty map
        let empty = ScrollingGrid::new(GridParams::default(), truth.x, truth.y);
        let m = matcher.refine(&empty, &scan, &lidar, truth);
        assert_eq!(m.pose, truth);
    }
}

//! The paper's voxel labels: "Priority" and "Support" cells around each candidate trajectory,
//! and the occupancy value of each trajectory read from the grid.
//!
//! **Offline** ([`TrajectoryLabels::new`], once at start-up): the five actions are held for
//! the horizon and sampled from the kinematic model ([`Trajectories::new`]`(HORIZON_S, 0.1)`:
//! 30 sample poses each, plus the start pose). Points of a robot-frame lattice are labelled
//! per action:
//! - **Priority**: inside the robot's footprint (0.70 m x 0.50 m, centred on the axle) at the
//!   start pose or any sample pose: the swept footprint, where an obstacle means a collision
//!   if the action is held.
//! - **Support**: not Priority, and within `circumscribed radius + support margin`
//!   (0.43 + 0.30 = 0.73 m) of the nearest sample point: the band where an obstacle leaves
//!   the action less than 0.30 m of clearance at some point (the circumscribed radius makes
//!   the band cover the footprint whatever the heading, the margin is the paper's "support").
//!
//! The lattice step is the grid resolution times [`DEFAULT_LATTICE_FACTOR`] (1/sqrt 2, so
//! 0.035 m for 0.05 m cells), not the resolution itself: a square lattice of step `s` rotated
//! by any angle puts a point in every square cell of side `s * sqrt 2`, so at any robot heading
//! every cell of a labelled region is sampled and a one-cell obstacle (a thin wall seen at a
//! grazing angle, a leg) cannot slip between the lattice points. The points are kept in one
//! flat array, grouped by action and label.
//!
//! **Online** ([`TrajectoryLabels::evaluate`], every tick): each point is placed at the pose
//! estimate and looked up in the grid; the occupancy value of an (action, label) pair is the
//! largest occupancy probability among its cells. Unknown cells (value 0) and cells outside
//! the grid count as [`DEFAULT_UNKNOWN_PRIOR`] = 0.3, see [`OccupancyLut`]. The five
//! trajectories overlap near the robot, so the online stage visits each distinct lattice point
//! once (about 2,500 of the 9,000 labelled ones); the points are grouped by the set of
//! (action, label) pairs they belong to (41 sets by default), the largest cell value of a
//! set's points is found first and folded into its pairs' maxima once. It takes the maximum
//! of the cell values, not of probabilities (the table is non-decreasing, so that is the
//! same), looking the table up ten times a tick.
//!
//! ```
//! use floe_slam::labels::{Label, TrajectoryLabels, LabelParams};
//! use sim::robot::RobotParams;
//! let labels = TrajectoryLabels::new(&RobotParams::default(), &LabelParams::default());
//! let straight = labels.points(2, Label::Priority);
//! // the straight trajectory sweeps x from -0.35 (the back now) to 0.80 (the front at 3 s)
//! assert!(straight.iter().all(|p| p[0] >= -0.36 && p[0] <= 0.81 && p[1].abs() <= 0.26));
//! assert!(labels.points(2, Label::Support).len() > straight.len());
//! ```

use std::f32::consts::FRAC_1_SQRT_2;

use sim::geometry::{Pose2, Vec2};
use sim::robot::{N_ACTIONS, RobotParams};
use sim::trajectory::{HORIZON_S, Trajectories};

use shared_types::GRID_CELLS;

use crate::grid::{DEFAULT_RESOLUTION_M, ScrollingGrid, floor_i32, local_index, probability};

/// Seconds between trajectory samples.
pub const DEFAULT_SAMPLE_STEP_S: f32 = 0.1;
/// Width of the Support band beyond the circumscribed radius, metres.
pub const DEFAULT_SUPPORT_MARGIN_M: f32 = 0.30;
/// Lattice step as a fraction of the grid resolution (see the module doc).
pub const DEFAULT_LATTICE_FACTOR: f32 = FRAC_1_SQRT_2;
/// Occupancy probability an unknown cell (or one outside the grid) counts as.
///
/// Not 0.5: the value of a trajectory is a maximum, and at start-up, behind obstacles and at
/// the edge of the sensor's view some labelled cells are always unseen, so 0.5 would pin every
/// trajectory at 0.5 or more and erase the difference between "nothing seen yet" and "seen
/// half blocked". 0.3 ranks unknown between seen-free (0.12 at the default clamp; a cell reads
/// better than unknown after three pass-throughs) and any evidence of an obstacle (0.90 after
/// one hit), so a single return always dominates, a fully seen free corridor still reads
/// better than an unexplored one, and the policy can tell all three apart. It is an input feature the policy is trained with, so it must be the same in
/// training and on the robot (both use this crate).
pub const DEFAULT_UNKNOWN_PRIOR: f32 = 0.3;

/// The two labels of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Label {
    /// Inside the swept footprint.
    Priority = 0,
    /// In the band around it.
    Support = 1,
}

/// How the labels are built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelParams {
    /// How long each action is held, seconds.
    pub horizon_s: f32,
    /// Seconds between samples.
    pub sample_step_s: f32,
    /// Support band beyond the circumscribed radius, metres.
    pub support_margin_m: f32,
    /// Lattice step, metres.
    pub lattice_step_m: f32,
}

impl Default for LabelParams {
    fn default() -> Self {
        Self {
            horizon_s: HORIZON_S,
            sample_step_s: DEFAULT_SAMPLE_STEP_S,
            support_margin_m: DEFAULT_SUPPORT_MARGIN_M,
            lattice_step_m: DEFAULT_RESOLUTION_M * DEFAULT_LATTICE_FACTOR,
        }
    }
}

/// Occupancy probability by cell value, with unknown (0) mapped to a prior: a lookup table,
/// so the online stage computes no `exp`.
///
/// The table is kept non-decreasing in the cell value: free cells read at most the prior
/// (a cell passed through once, -8, would otherwise read 0.40, worse than unknown), occupied
/// cells at least the prior.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyLut {
    table: [f32; 256],
}

impl OccupancyLut {
    /// `unknown_prior` is clamped into [0, 1] (NaN reads as 1: the safe side).
    pub fn new(unknown_prior: f32) -> Self {
        let prior = if unknown_prior.is_nan() {
            1.0
        } else {
            unknown_prior.clamp(0.0, 1.0)
        };
        let table = std::array::from_fn(|k| {
            let l = k as u8 as i8;
            match l {
                0 => prior,
                // weak free evidence never reads worse than knowing nothing
                ..0 => probability(l).min(prior),
                _ => probability(l).max(prior),
            }
        });
        Self { table }
    }

    /// The probability a cell value counts as.
    #[inline]
    pub fn get(&self, log_odds: i8) -> f32 {
        self.table[log_odds as u8 as usize]
    }

    /// What unknown cells and cells outside the grid count as.
    pub fn unknown(&self) -> f32 {
        self.table[0]
    }
}

/// The robot-frame lattice points of every (action, label), computed once.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryLabels {
    trajectories: Trajectories,
    /// Robot-frame (x, y), grouped by action then label, row-major within a group.
    points: Vec<[f32; 2]>,
    /// `[start, end)` into `points` per action and label.
    ranges: [[(usize, usize); 2]; N_ACTIONS],
    /// Every distinct point once (the online stage reads these), sorted by the set of
    /// groups it belongs to, then row-major...
    distinct: Vec<[f32; 2]>,
    /// ... and the runs of `distinct` with one set of groups: `[start, end)` and the set, `0xFF`
    /// in lane [`group`]`(action, label)` of each group, `0` elsewhere (16 lanes: one SIMD
    /// register).
    sets: Vec<(usize, usize, [u8; GROUP_LANES])>,
    lattice_step_m: f32,
    support_radius_m: f32,
}

impl TrajectoryLabels {
    /// Samples the trajectories and labels the lattice (the offline stage). The parameters
    /// should be valid (see [`crate::SlamConfig::validate`]); a non-positive lattice step is
    /// replaced by the default.
    pub fn new(robot: &RobotParams, params: &LabelParams) -> Self {
        let step = if params.lattice_step_m.is_finite() && params.lattice_step_m > 0.0 {
            params.lattice_step_m
        } else {
            LabelParams::default().lattice_step_m
        };
        let trajectories = Trajectories::new(params.horizon_s, params.sample_step_s);
        let half = robot.half_extents();
        let support_radius = robot.circumscribed_radius() + params.support_margin_m.max(0.0);
        let mut points = Vec::new();
        let mut ranges = [[(0, 0); 2]; N_ACTIONS];
        let mut support = Vec::new();
        for (a, range) in ranges.iter_mut().enumerate() {
            let poses: Vec<Pose2> = std::iter::once(Pose2::default())
                .chain(trajectories.samples(a).iter().copied())
                .collect();
            let (mut lo, mut hi) = (Vec2::new(0.0, 0.0), Vec2::new(0.0, 0.0));
            for p in &poses {
                lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
                hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
            }
            let reach = support_radius.max(half.length()) + step;
            let (i0, i1) = (
                ((lo.x - reach) / step).floor() as i64,
                ((hi.x + reach) / step).ceil() as i64,
            );
            let (j0, j1) = (
                ((lo.y - reach) / step).floor() as i64,
                ((hi.y + reach) / step).ceil() as i64,
            );
            let start = points.len();
            support.clear();
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let q = Vec2::new(i as f32 * step, j as f32 * step);
                    let in_footprint = poses.iter().any(|p| {
                        let l = p.inverse_transform_point(q);
                        l.x.abs() <= half.x && l.y.abs() <= half.y
                    });
                    if in_footprint {
                        points.push([q.x, q.y]);
                    } else if poses.iter().any(|p| p.distance_to(q) <= support_radius) {
                        support.push([q.x, q.y]);
                    }
                }
            }
            let mid = points.len();
            points.extend_from_slice(&support);
            *range = [(start, mid), (mid, points.len())];
        }
        points.shrink_to_fit();
        let (distinct, sets) = distinct_points(&points, &ranges, step);
        Self {
            trajectories,
            points,
            ranges,
            distinct,
            sets,
            lattice_step_m: step,
            support_radius_m: support_radius,
        }
    }

    /// The robot-frame points of `action` with `label` (empty for an action out of range).
    pub fn points(&self, action: usize, label: Label) -> &[[f32; 2]] {
        match self.ranges.get(action) {
            Some(r) => {
                let (b, e) = r[label as usize];
                &self.points[b..e]
            }
            None => &[],
        }
    }

    /// All labelled points of all actions.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The sampled trajectories the labels were built from (robot frame).
    pub fn trajectories(&self) -> &Trajectories {
        &self.trajectories
    }

    /// Lattice step, metres.
    pub fn lattice_step_m(&self) -> f32 {
        self.lattice_step_m
    }

    /// The largest distance of a labelled point from the robot, metres: the online stage reads
    /// no cell farther away than this plus a cell's diagonal.
    pub fn reach_m(&self) -> f32 {
        self.distinct
            .iter()
            .map(|p| p[0].hypot(p[1]))
            .fold(0.0, f32::max)
    }

    /// Outer radius of the Support band around each sample point, metres.
    pub fn support_radius_m(&self) -> f32 {
        self.support_radius_m
    }

    /// The online stage: `(priority, support)` per action, each the largest occupancy
    /// probability among the cells of its points placed at `pose`, in [0, 1]. Cells outside
    /// the grid count as `lut.unknown()`. A non-finite pose gives 1.0 everywhere (nothing is
    /// known to be clear). Allocates nothing.
    pub fn evaluate(
        &self,
        grid: &ScrollingGrid,
        lut: &OccupancyLut,
        pose: Pose2,
    ) -> ([f32; N_ACTIONS], [f32; N_ACTIONS]) {
        if !(pose.x.is_finite() && pose.y.is_finite() && pose.theta.is_finite()) {
            return ([1.0; N_ACTIONS], [1.0; N_ACTIONS]);
        }
        let (ox, oy) = grid.local_coords(pose.x, pose.y);
        let inv = 1.0 / grid.resolution_m();
        let (s, c) = pose.theta.sin_cos();
        let (s, c) = (s * inv, c * inv);
        let cells = grid.cells();
        // Cell values biased by 128 so that unsigned byte maxima order them as `i8` does and
        // 0 is below every value (a lane no point touched). A point outside the grid counts
        // as unknown, cell value 0. The largest value of each run of points with one set of
        // groups is folded into the lanes of that set once (41 sets for the 2,543 points of the
        // default labels):
        // the same maxima as folding point by point, with one byte maximum per point.
        let mut lanes = [0u8; GROUP_LANES];
        for &(b, e, set) in &self.sets {
            let mut top = 0u8;
            // the cell indices eight points at a time (vector lanes), then the reads
            let points = &self.distinct[b..e];
            let mut chunks = points.chunks_exact(8);
            for chunk in &mut chunks {
                let mut index = [0usize; 8];
                for (slot, p) in index.iter_mut().zip(chunk) {
                    *slot = cell_of(ox, oy, c, s, p);
                }
                for k in index {
                    top = top.max(read_biased(cells, k));
                }
            }
            for p in chunks.remainder() {
                top = top.max(read_biased(cells, cell_of(ox, oy, c, s, p)));
            }
            for (lane, &m) in lanes.iter_mut().zip(&set) {
                *lane = (*lane).max(top & m);
            }
        }
        let mut out = [[0.0f32; N_ACTIONS]; 2];
        for (a, range) in self.ranges.iter().enumerate() {
            for (label, &(b, e)) in range.iter().enumerate() {
                // the table is non-decreasing: the largest probability is the table's value at
                // the largest cell value
                let top = (lanes[group(a, label)] ^ 0x80) as i8;
                out[label][a] = if b == e {
                    0.0
                } else {
                    lut.get(top).clamp(0.0, 1.0)
                };
            }
        }
        (out[0], out[1])
    }
}

/// The index of the cell under robot-frame point `p` placed at the pose (grid-local origin
/// `(ox, oy)`, heading cosine and sine over the resolution `c`, `s`), [`OUTSIDE`] outside
/// the grid.
#[inline(always)]
fn cell_of(ox: f32, oy: f32, c: f32, s: f32, p: &[f32; 2]) -> usize {
    let lx = ox + c * p[0] - s * p[1];
    let ly = oy + s * p[0] + c * p[1];
    local_index(floor_i32(lx), floor_i32(ly)).unwrap_or(OUTSIDE)
}

/// [`cell_of`] outside the grid.
const OUTSIDE: usize = usize::MAX;

/// The cell value at `k` biased by 128 (`0x80` for unknown and for [`OUTSIDE`]).
#[inline(always)]
fn read_biased(cells: &[i8; GRID_CELLS], k: usize) -> u8 {
    (cells.get(k).copied().unwrap_or(0) as u8) ^ 0x80
}

/// Lanes of a membership mask: the ten (action, label) groups, padded to 16 bytes.
const GROUP_LANES: usize = 16;
const _: () = assert!(2 * N_ACTIONS <= GROUP_LANES);

/// Lane of (action, label) in a membership mask.
#[inline]
fn group(action: usize, label: usize) -> usize {
    label * N_ACTIONS + action
}

/// The distinct points of all groups (all lie on one lattice of step `step`, so equal points
/// are equal lattice indices), sorted by the set of groups each belongs to, and the runs of
/// one set.
#[expect(clippy::type_complexity, reason = "the two vectors TrajectoryLabels keeps")]
fn distinct_points(
    points: &[[f32; 2]],
    ranges: &[[(usize, usize); 2]; N_ACTIONS],
    step: f32,
) -> (Vec<[f32; 2]>, Vec<(usize, usize, [u8; GROUP_LANES])>) {
    let mut keyed: Vec<((i64, i64), usize)> = Vec::with_capacity(points.len());
    for (a, range) in ranges.iter().enumerate() {
        for (label, &(b, e)) in range.iter().enumerate() {
            for p in &points[b..e] {
                let key = ((p[0] / step).round() as i64, (p[1] / step).round() as i64);
                keyed.push((key, group(a, label)));
            }
        }
    }
    keyed.sort_unstable_by_key(|&((i, j), g)| (j, i, g));
    // each distinct point and its set of groups
    let mut members: Vec<([u8; GROUP_LANES], (i64, i64))> = Vec::new();
    let mut last = None;
    for (key, g) in keyed {
        if last != Some(key) {
            last = Some(key);
            members.push(([0; GROUP_LANES], key));
        }
        if let Some(m) = members.last_mut() {
            m.0[g] = 0xFF;
        }
    }
    // by set, then row-major within a set (neighbouring points together: cache-friendly)
    members.sort_unstable_by_key(|&(set, (i, j))| (set, j, i));
    let distinct = members
        .iter()
        .map(|&(_, (i, j))| [i as f32 * step, j as f32 * step])
        .collect();
    let mut sets: Vec<(usize, usize, [u8; GROUP_LANES])> = Vec::new();
    for (k, &(set, _)) in members.iter().enumerate() {
        match sets.last_mut() {
            Some(run) if run.2 == set => run.1 = k + 1,
            _ => sets.push((k, k + 1, set)),
        }
    }
    (distinct, sets)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{DEFAULT_L_MAX, DEFAULT_L_MIN, GridParams};

    fn labels() -> TrajectoryLabels {
        TrajectoryLabels::new(&RobotParams::default(), &LabelParams::default())
    }

    /// A grid seen entirely free, centred on `pose`, with occupied cells at robot-frame points.
    fn free_grid_with(pose: Pose2, blobs: &[(f32, f32)]) -> ScrollingGrid {
        let mut g = ScrollingGrid::new(GridParams::default(), pose.x, pose.y);
        for iy in 0..g.height() {
            for ix in 0..g.width() {
                *g.cell_mut(ix, iy).unwrap() = DEFAULT_L_MIN;
            }
        }
        for &(x, y) in blobs {
            let w = pose.transform_point(Vec2::new(x, y));
            let (ix, iy) = g.world_to_cell(f64::from(w.x), f64::from(w.y)).unwrap();
            *g.cell_mut(ix, iy).unwrap() = DEFAULT_L_MAX;
        }
        g
    }

    const FREE: f32 = 0.12;
    const OCC: f32 = 0.95;

    fn near(a: f32, b: f32) -> bool {
        (a - b).abs() < 0.01
    }

    /// The per-point definition, point by point and probability by probability.
    #[expect(
        clippy::needless_range_loop,
        reason = "the action indexes both the labels and the two outputs"
    )]
    fn evaluate_per_point(
        l: &TrajectoryLabels,
        g: &ScrollingGrid,
        lut: &OccupancyLut,
        pose: Pose2,
    ) -> ([f32; N_ACTIONS], [f32; N_ACTIONS]) {
        let mut out = [[0.0f32; N_ACTIONS]; 2];
        for a in 0..N_ACTIONS {
            for (k, label) in [Label::Priority, Label::Support].into_iter().enumerate() {
                let mut m = 0.0f32;
                for p in l.points(a, label) {
                    let (lx, ly) = g.local_coords(pose.x, pose.y);
                    let (sn, cs) = pose.theta.sin_cos();
                    let inv = 1.0 / g.resolution_m();
                    let x = lx + cs * inv * p[0] - sn * inv * p[1];
                    let y = ly + sn * inv * p[0] + cs * inv * p[1];
                    let v = match local_index(floor_i32(x), floor_i32(y)) {
                        Some(i) => lut.get(g.cells()[i]),
                        None => lut.unknown(),
                    };
                    m = m.max(v);
                }
                out[k][a] = m.clamp(0.0, 1.0);
            }
        }
        (out[0], out[1])
    }

    #[test]
    fn evaluate_equals_the_per_point_maximum() {
        let l = labels();
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for prior in [DEFAULT_UNKNOWN_PRIOR, 0.0, 0.7, f32::NAN] {
            let lut = OccupancyLut::new(prior);
            let mut g = ScrollingGrid::new(GridParams::default(), 0.0, 0.0);
            for iy in 0..g.height() {
                for ix in 0..g.width() {
                    // mostly seen free, some unknown, a few obstacles of any strength
                    let r = next() % 100;
                    *g.cell_mut(ix, iy).unwrap() = match r {
                        0..=79 => DEFAULT_L_MIN + (next() % 30) as i8,
                        80..=94 => 0,
                        _ => (next() % 100) as i8 - 40,
                    };
                }
            }
            for k in 0..40 {
                let f = |v: u64| (v % 10_000) as f32 / 10_000.0;
                // some poses near the edge, where points fall outside the grid
                let reach = if k % 4 == 0 { 6.3 } else { 4.0 };
                let pose = Pose2::new(
                    (f(next()) - 0.5) * 2.0 * reach,
                    (f(next()) - 0.5) * 2.0 * reach,
                    (f(next()) - 0.5) * 7.0,
                );
                assert_eq!(
                    l.evaluate(&g, &lut, pose),
                    evaluate_per_point(&l, &g, &lut, pose),
                    "prior {prior}, pose {pose:?}"
                );
            }
        }
    }

    #[test]
    fn labels_are_disjoint_bounded_and_mirrored() {
        let l = labels();
        let r = RobotParams::default();
        let band = r.circumscribed_radius() + DEFAULT_SUPPORT_MARGIN_M;
        assert!((l.support_radius_m() - band).abs() < 1e-6);
        for a in 0..N_ACTIONS {
            let (p, s) = (l.points(a, Label::Priority), l.points(a, Label::Support));
            assert!(!p.is_empty() && !s.is_empty());
            for q in p {
                assert!(!s.contains(q), "action {a}: {q:?} in both");
            }
            let samples = l.trajectories().samples(a);
            assert_eq!(samples.len(), 30);
            for q in s {
                let d = samples
                    .iter()
                    .map(|t| t.distance_to(Vec2::new(q[0], q[1])))
                    .fold(Vec2::new(q[0], q[1]).length(), f32::min);
                assert!(d <= band + 1e-5, "action {a}: {q:?} at {d}");
            }
        }
        // the turns mirror each other exactly (REP 103: action 0 right, 4 left)
        for (a, b) in [(0, 4), (1, 3)] {
            for label in [Label::Priority, Label::Support] {
                let (pa, pb) = (l.points(a, label), l.points(b, label));
                assert_eq!(pa.len(), pb.len());
                assert!(pa.iter().all(|q| pb.contains(&[q[0], -q[1]])));
            }
        }
        // straight sweeps a 1.15 m x 0.5 m box
        let straight = l.points(2, Label::Priority);
        let area = straight.len() as f32 * l.lattice_step_m().powi(2);
        assert!((area - 1.15 * 0.5).abs() < 0.05, "{area}");
        assert!(l.points(5, Label::Priority).is_empty());
    }

    #[test]
    fn blob_ahead_blocks_straight_not_hard_turns() {
        let l = labels();
        let lut = OccupancyLut::new(DEFAULT_UNKNOWN_PRIOR);
        // "0.3 m ahead": of the robot's front face (x = 0.35), so at x = 0.65 in the robot
        // frame; the straight trajectory's footprint reaches x = 0.80 within the horizon.
        let pose = Pose2::new(1.23, -0.4, 0.7);
        let g = free_grid_with(pose, &[(0.65, 0.0)]);
        let (priority, support) = l.evaluate(&g, &lut, pose);
        assert!(near(priority[2], OCC), "{priority:?}");
        assert!(
            near(priority[0], FREE) && near(priority[4], FREE),
            "{priority:?}"
        );
        assert!(priority[0] < priority[2] && priority[4] < priority[2]);
        // the hard turns spin almost in place: the blob is in their support band
        assert!(
            near(support[0], OCC) && near(support[4], OCC),
            "{support:?}"
        );
        // the straight action's support does not repeat its priority
        assert!(near(support[2], FREE), "{support:?}");
    }

    #[test]
    fn blob_inside_the_footprint_blocks_every_action() {
        let l = labels();
        let lut = OccupancyLut::new(DEFAULT_UNKNOWN_PRIOR);
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let g = free_grid_with(pose, &[(0.3, 0.0)]);
        let (priority, _) = l.evaluate(&g, &lut, pose);
        assert!(priority.iter().all(|&p| near(p, OCC)), "{priority:?}");
    }

    #[test]
    fn blob_to_the_side_raises_support_not_priority() {
        let l = labels();
        let lut = OccupancyLut::new(DEFAULT_UNKNOWN_PRIOR);
        let pose = Pose2::new(-2.0, 3.0, -2.5);
        let g = free_grid_with(pose, &[(0.3, 0.6)]);
        let (priority, support) = l.evaluate(&g, &lut, pose);
        assert!(near(priority[2], FREE), "{priority:?}");
        assert!(near(support[2], OCC), "{support:?}");
    }

    #[test]
    fn a_single_cell_is_seen_at_every_heading() {
        let l = labels();
        let lut = OccupancyLut::new(DEFAULT_UNKNOWN_PRIOR);
        for k in 0..72 {
            let theta = sim::geometry::wrap_angle(k as f32 * 0.0873 + 0.013);
            let pose = Pose2::new(0.011 * k as f32, -0.007 * k as f32, theta);
            // at least 0.06 m inside the swept box, so the whole cell is
            for blob in [(0.6, 0.0), (0.7, 0.15), (-0.25, -0.15)] {
                let g = free_grid_with(pose, &[blob]);
                let (priority, _) = l.evaluate(&g, &lut, pose);
                assert!(near(priority[2], OCC), "theta {theta}, blob {blob:?}");
            }
        }
    }

    #[test]
    fn unknown_and_outside_count_as_the_prior() {
        let l = labels();
        let lut = OccupancyLut::new(DEFAULT_UNKNOWN_PRIOR);
        let pose = Pose2::new(0.5, 0.5, 1.0);
        let g = ScrollingGrid::new(GridParams::default(), pose.x, pose.y);
        let (p, s) = l.evaluate(&g, &lut, pose);
        assert!(p.iter().chain(&s).all(|&v| v == DEFAULT_UNKNOWN_PRIOR));
        // robot at the grid's edge: half its points fall outside, still the prior
        let edge = Pose2::new(0.5 + 6.38, 0.5, 0.0);
        let (p, _) = l.evaluate(&g, &lut, edge);
        assert!(p.iter().all(|&v| v == DEFAULT_UNKNOWN_PRIOR));
        let (p, s) = l.evaluate(&g, &lut, Pose2::new(f32::NAN, 0.0, 0.0));
        assert_eq!((p, s), ([1.0; 5], [1.0; 5]));
        assert_eq!(OccupancyLut::new(f32::NAN).unknown(), 1.0);
        assert_eq!(OccupancyLut::new(-3.0).unknown(), 0.0);
        // monotone in the cell value, unknown in between free and occupied
        let lut = OccupancyLut::new(DEFAULT_UNKNOWN_PRIOR);
        for l in i8::MIN..i8::MAX {
            assert!(lut.get(l) <= lut.get(l + 1), "{l}");
        }
        assert_eq!(lut.get(-8), DEFAULT_UNKNOWN_PRIOR);
        assert!((lut.get(-40) - 0.12).abs() < 0.005 && (lut.get(44) - 0.90).abs() < 0.005);
    }
}

//! The scrolling log-odds occupancy grid SLAM-lite maps into.
//!
//! - **Extent**: [`GRID_W`] x [`GRID_H`] (256 x 256) cells, the capacity of the
//!   [`OccupancyGrid`] sample, at [`DEFAULT_RESOLUTION_M`] (0.05 m: a 12.8 m square) unless
//!   configured otherwise.
//! - **World-aligned, scrolling**: cell edges lie on multiples of the resolution in the world
//!   frame; the grid's lower-left corner is a whole world cell ([`ScrollingGrid::origin_cell`]).
//!   When the robot gets more than a quarter of the grid ([`RECENTER_CELLS`]) away from the
//!   grid's centre along x or y, the grid re-centres on the robot by shifting its content by
//!   whole cells, in place; the cells scrolled in are unknown. Content that stays inside keeps
//!   its world position exactly.
//! - **Cells** hold log-odds in `i8` units of `1 / LOG_ODDS_SCALE` nats: `0` unknown, `> 0`
//!   occupied, `< 0` free, clamped to `[LogOdds::min, LogOdds::max]`; see [`probability`].
//! - **Updates** ([`ScrollingGrid::integrate_scan`]): a finite hit in `[range_min,
//!   range_max)` marks its own cell occupied and the cells before it free. A no-return
//!   (`+inf`, or anything `>= range_max`) marks free only the first `no_return_free_m` metres
//!   (default 4 m: far, grazing rays are the least reliable) and nothing occupied. NaN,
//!   negative and below-`range_min` readings are skipped: nothing is learned from them. Each
//!   cell is updated at most once per scan and a hit wins over a pass-through (OctoMap's
//!   rule), so the many beams that cross the cells next to the robot count as one
//!   observation, and a grazing beam never erodes the wall another beam hit.
//! - **Near the robot, a polar sweep** (within [`GridParams::near_radius_m`], 1.27 m in
//!   SLAM-lite): each cell takes the beam nearest its bearing from the sensor, and is free
//!   when that beam reaches at least half a cell past the cell's centre. There the 360 beams
//!   are at most 2.2 cm apart, less than half a cell, so nearly every cell is crossed by
//!   several of them: one bearing per cell (about 2,200 cells) replaces the many traversals'
//!   steps. The map is the traversals' but for cells a beam only clips at an obstacle's edge:
//!   on a drive through paper-case1, of 536,197 known cells within 1.25 m of the robot after
//!   each of 300 scans, 25 differ in class (free, unknown, occupied) from a map traced beam
//!   by beam, and no occupied cell of it reads otherwise.
//! - **Beyond it, the beams are traced** cell by cell (Amanatides-Woo DDA, exact for the
//!   robot's sub-cell position) from where they leave the disk, eight at a time side by side
//!   (vector lanes); the cells are the same as one beam at a time, and so is the grid, bit
//!   for bit (the order of the free updates does not matter).
//! - **Two builds of the loops**: on x86-64 the sweep and the traversals are compiled for the
//!   baseline (SSE2: four lanes of 32 bits) and for AVX2 (eight), and each function's first
//!   call picks the AVX2 version where the CPU has it (the `multiversion` crate, no `unsafe`
//!   here). Their arithmetic is IEEE additions, multiplications, divisions, square roots,
//!   comparisons, selects and exact conversions, with no fused multiply-add (Rust never forms
//!   one unasked), so both give the same grid bit for bit. Elsewhere (the robot's aarch64)
//!   the baseline is the one build.
//!
//! ```
//! use floe_slam::grid::{GridParams, ScrollingGrid, probability};
//! use sim::geometry::Pose2;
//! use sim::lidar::{LidarParams, SCAN_BEAMS};
//!
//! let mut grid = ScrollingGrid::new(GridParams::default(), 0.0, 0.0);
//! // nothing within range, except beam 180 (straight ahead) which hits at 2 m
//! let mut scan = [f32::INFINITY; SCAN_BEAMS];
//! scan[180] = 2.0;
//! grid.integrate_scan(&scan, Pose2::new(0.0, 0.0, 0.0), &LidarParams::default());
//! assert!(grid.log_odds_at(2.01, 0.01).unwrap() > 0); // the hit
//! assert!(grid.log_odds_at(1.0, 0.01).unwrap() < 0); // in front of it
//! assert_eq!(grid.log_odds_at(3.0, 0.01), Some(0)); // behind it: unknown
//! assert!((probability(0) - 0.5).abs() < 1e-6);
//! ```

use std::f32::consts::{FRAC_PI_2, PI};

use shared_types::{GRID_CELLS, GRID_H, GRID_W, OccupancyGrid};
use sim::geometry::Pose2;
use sim::lidar::{ANGLE_INCREMENT, ANGLE_MIN, LidarParams, SCAN_BEAMS, beam_directions};

/// Default cell edge, metres (a 12.8 m x 12.8 m window: the paper's 12 m world fits).
pub const DEFAULT_RESOLUTION_M: f32 = 0.05;

/// Cell values per nat of log-odds: a cell value `l` stands for log-odds `l / 20`, so the `i8`
/// range covers probabilities up to 0.998 with steps of 0.05 nats.
pub const LOG_ODDS_SCALE: f32 = 20.0;

/// Default occupied update: +44, log-odds of 0.90 (Hector mapping's `update_factor_occupied`).
pub const DEFAULT_L_OCC: i8 = 44;
/// Default free update: -8, log-odds of 0.40 (Hector's `update_factor_free`, OctoMap's miss).
pub const DEFAULT_L_FREE: i8 = 8;
/// Default lower clamp: -40, probability 0.12 (OctoMap's `clamping_thres_min`).
pub const DEFAULT_L_MIN: i8 = -40;
/// Default upper clamp: +60, probability 0.95.
pub const DEFAULT_L_MAX: i8 = 60;

/// Default length of the free ray a no-return clears, metres.
pub const DEFAULT_NO_RETURN_FREE_M: f32 = 4.0;

/// Default radius of the polar sweep, metres: where the 360 beams are at most half a
/// 0.05 m cell apart (1.43 m), so that every cell the beams cross is a cell a beam's
/// bearing points into.
pub const DEFAULT_NEAR_RADIUS_M: f32 = 1.25;

/// The grid re-centres when the robot's cell is more than this many cells from the centre
/// cell along x or y (a quarter of the grid: 3.2 m at 0.05 m).
pub const RECENTER_CELLS: i64 = (GRID_W / 4) as i64;

const W: usize = GRID_W;
const H: usize = GRID_H;

/// Log-odds increments and clamps, in cell units (see [`LOG_ODDS_SCALE`]).
///
/// The defaults make hits dominate: a cell saturated free (-40) reads occupied after a single
/// hit (-40 + 44 = +4, then +48 = 0.92 after two), while a cell saturated occupied (+60) needs
/// eight pass-throughs (0.8 s at 10 Hz) to read free again. Missing an obstacle costs a
/// collision, a ghost of a person who walked on costs a short detour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogOdds {
    /// Added to a cell a beam ends in (a hit). `> 0`.
    pub hit: i8,
    /// Subtracted from a cell a beam passes through. `> 0`.
    pub miss: i8,
    /// Lower clamp, `< 0`.
    pub min: i8,
    /// Upper clamp, `> 0`.
    pub max: i8,
}

impl Default for LogOdds {
    fn default() -> Self {
        Self {
            hit: DEFAULT_L_OCC,
            miss: DEFAULT_L_FREE,
            min: DEFAULT_L_MIN,
            max: DEFAULT_L_MAX,
        }
    }
}

/// Geometry and update rule of a [`ScrollingGrid`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridParams {
    /// Cell edge, metres.
    pub resolution_m: f32,
    pub log_odds: LogOdds,
    /// How far a no-return clears, metres (also capped at the sensor's `range_max`).
    pub no_return_free_m: f32,
    /// Within this distance of the robot the free cells are found by the polar sweep, cell
    /// by cell, instead of by tracing the beams (see the module doc), metres. SLAM-lite sets
    /// it to the labels' reach plus two cells, so that [`ScrollingGrid::integrate_scan_near`]
    /// leaves every cell the labels read final.
    pub near_radius_m: f32,
}

impl Default for GridParams {
    fn default() -> Self {
        Self {
            resolution_m: DEFAULT_RESOLUTION_M,
            log_odds: LogOdds::default(),
            no_return_free_m: DEFAULT_NO_RETURN_FREE_M,
            near_radius_m: DEFAULT_NEAR_RADIUS_M,
        }
    }
}

/// Occupancy probability of a cell value: `1 / (1 + exp(-l / LOG_ODDS_SCALE))` (0.5 unknown).
pub fn probability(log_odds: i8) -> f32 {
    1.0 / (1.0 + (-f32::from(log_odds) / LOG_ODDS_SCALE).exp())
}

/// `floor` for finite values of moderate size without a libm call (saturates like `as`).
#[inline]
pub(crate) fn floor_i32(v: f32) -> i32 {
    let t = v as i32;
    if (t as f32) > v { t - 1 } else { t }
}

/// The scrolling log-odds grid. All storage is allocated in [`ScrollingGrid::new`]; nothing
/// afterwards allocates.
#[derive(Clone)]
pub struct ScrollingGrid {
    params: GridParams,
    /// Log-odds, row-major, stride `GRID_W`, row 0 at the origin's y.
    cells: Box<[i8; GRID_CELLS]>,
    /// Which cells the scan being integrated updated already (at most one update per scan).
    updated: Box<UpdateMarks>,
    /// World cell index (`floor(world / resolution)`) of local cell (0, 0).
    origin: (i64, i64),
    /// Beam unit vectors in the robot frame.
    directions: [(f32, f32); SCAN_BEAMS],
    /// What [`ScrollingGrid::finish_scan`] still has to trace of the scan being integrated.
    far: Box<FarPart>,
    /// A scan's far part is still to be traced.
    pending: bool,
}

/// The part of a scan beyond [`GridParams::near_radius_m`], kept by
/// [`ScrollingGrid::integrate_scan_near`] for [`ScrollingGrid::finish_scan`]: the beams are
/// traced from where they leave the disk, after the trajectory values are sent.
#[derive(Debug, Clone, Copy)]
struct FarPart {
    /// How long beam `i` is, in cells: negative for a no-return (whose end cell is freed too),
    /// NaN when nothing of it lies beyond the disk.
    length: [f32; SCAN_BEAMS],
    /// The sensor, grid-local cell units.
    sensor: (f32, f32),
    /// Sine and cosine of the heading.
    sin_cos: (f32, f32),
    radius_cells: f32,
    /// The free update of the scan.
    free: FreeUpdate,
}

impl std::fmt::Debug for ScrollingGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let occupied = self.cells.iter().filter(|c| **c > 0).count();
        let free = self.cells.iter().filter(|c| **c < 0).count();
        f.debug_struct("ScrollingGrid")
            .field("params", &self.params)
            .field("origin_cell", &self.origin)
            .field("occupied_cells", &occupied)
            .field("free_cells", &free)
            .finish_non_exhaustive()
    }
}

fn boxed_array<T: Copy, const N: usize>(value: T) -> Box<[T; N]> {
    match vec![value; N].into_boxed_slice().try_into() {
        Ok(b) => b,
        Err(_) => unreachable!("the vector has exactly N elements"),
    }
}

impl ScrollingGrid {
    /// An all-unknown grid centred on world point `(x, y)`.
    ///
    /// `params` should be valid (see [`crate::SlamConfig::validate`]); a non-finite centre
    /// centres the grid on the world origin.
    pub fn new(params: GridParams, x: f32, y: f32) -> Self {
        let mut g = Self {
            params,
            cells: boxed_array(0),
            updated: Box::new(UpdateMarks {
                scan: 1,
                marks: [0; GRID_CELLS],
            }),
            origin: (0, 0),
            directions: beam_directions(),
            far: Box::new(FarPart {
                length: [f32::NAN; SCAN_BEAMS],
                sensor: (0.0, 0.0),
                sin_cos: (0.0, 1.0),
                radius_cells: 0.0,
                free: FreeUpdate {
                    scan: 1,
                    miss: 0,
                    min: 0,
                    max: 0,
                },
            }),
            pending: false,
        };
        g.origin = g.centred_origin(x, y);
        g
    }

    pub fn params(&self) -> &GridParams {
        &self.params
    }

    /// Cell edge, metres.
    pub fn resolution_m(&self) -> f32 {
        self.params.resolution_m
    }

    /// Cells per row.
    pub const fn width(&self) -> usize {
        W
    }

    /// Rows.
    pub const fn height(&self) -> usize {
        H
    }

    /// World cell index `(floor(x / res), floor(y / res))` of local cell (0, 0).
    pub fn origin_cell(&self) -> (i64, i64) {
        self.origin
    }

    /// World coordinates of the lower-left corner of local cell (0, 0), metres.
    pub fn origin_m(&self) -> (f64, f64) {
        let r = f64::from(self.params.resolution_m);
        (self.origin.0 as f64 * r, self.origin.1 as f64 * r)
    }

    /// All cells, row-major, stride [`GRID_W`].
    pub fn cells(&self) -> &[i8; GRID_CELLS] {
        &self.cells
    }

    /// Log-odds of local cell `(ix, iy)`.
    pub fn cell(&self, ix: usize, iy: usize) -> Option<i8> {
        (ix < W && iy < H).then(|| self.cells[iy * W + ix])
    }

    /// Mutable log-odds of local cell `(ix, iy)` (for tests and tools; the caller keeps the
    /// value within the clamps).
    pub fn cell_mut(&mut self, ix: usize, iy: usize) -> Option<&mut i8> {
        (ix < W && iy < H).then(|| &mut self.cells[iy * W + ix])
    }

    /// The local cell containing world point `(x, y)`, `None` outside the grid. The same
    /// arithmetic as [`OccupancyGrid::world_to_cell`] on the exported grid.
    pub fn world_to_cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let res = f64::from(self.params.resolution_m);
        let (ox, oy) = self.origin_m();
        let fx = ((x - ox) / res).floor();
        let fy = ((y - oy) / res).floor();
        (fx >= 0.0 && fy >= 0.0 && fx < W as f64 && fy < H as f64)
            .then_some((fx as usize, fy as usize))
    }

    /// World coordinates of the centre of local cell `(ix, iy)` (not range-checked).
    pub fn cell_center(&self, ix: usize, iy: usize) -> (f64, f64) {
        let res = f64::from(self.params.resolution_m);
        let (ox, oy) = self.origin_m();
        (ox + (ix as f64 + 0.5) * res, oy + (iy as f64 + 0.5) * res)
    }

    /// Log-odds of the cell containing world point `(x, y)`, `None` outside the grid.
    pub fn log_odds_at(&self, x: f64, y: f64) -> Option<i8> {
        self.world_to_cell(x, y)
            .and_then(|(ix, iy)| self.cell(ix, iy))
    }

    /// Forgets everything and centres on `(x, y)`.
    pub fn reset(&mut self, x: f32, y: f32) {
        self.pending = false;
        self.cells.fill(0);
        self.origin = self.centred_origin(x, y);
    }

    /// A world point in grid-local cell units (local cell `(i, j)` spans `[i, i+1) x [j, j+1)`).
    pub(crate) fn local_coords(&self, x: f32, y: f32) -> (f32, f32) {
        let res = f64::from(self.params.resolution_m);
        let (ox, oy) = self.origin_m();
        (
            ((f64::from(x) - ox) / res) as f32,
            ((f64::from(y) - oy) / res) as f32,
        )
    }

    fn world_cell(&self, x: f32, y: f32) -> (i64, i64) {
        let res = f64::from(self.params.resolution_m);
        let (x, y) = if x.is_finite() && y.is_finite() {
            (x, y)
        } else {
            (0.0, 0.0)
        };
        (
            (f64::from(x) / res).floor() as i64,
            (f64::from(y) / res).floor() as i64,
        )
    }

    fn centred_origin(&self, x: f32, y: f32) -> (i64, i64) {
        let (cx, cy) = self.world_cell(x, y);
        (
            cx.saturating_sub((W / 2) as i64),
            cy.saturating_sub((H / 2) as i64),
        )
    }

    /// Re-centres on `(x, y)` if it is more than [`RECENTER_CELLS`] cells from the centre
    /// along x or y, shifting the content in place. Returns whether it scrolled.
    pub fn follow(&mut self, x: f32, y: f32) -> bool {
        let (cx, cy) = self.world_cell(x, y);
        let dx = cx.saturating_sub(self.origin.0.saturating_add((W / 2) as i64));
        let dy = cy.saturating_sub(self.origin.1.saturating_add((H / 2) as i64));
        if dx.abs() <= RECENTER_CELLS && dy.abs() <= RECENTER_CELLS {
            return false;
        }
        let new = self.centred_origin(x, y);
        let shift = (
            new.0.saturating_sub(self.origin.0),
            new.1.saturating_sub(self.origin.1),
        );
        self.shift(shift.0, shift.1);
        self.origin = new;
        true
    }

    /// Moves the content so that the origin can advance by `(dx, dy)` cells: local cell
    /// `(ix, iy)` receives what was at `(ix + dx, iy + dy)`; cells with no source are unknown.
    fn shift(&mut self, dx: i64, dy: i64) {
        if dx.unsigned_abs() >= W as u64 || dy.unsigned_abs() >= H as u64 {
            self.cells.fill(0);
            return;
        }
        let cells = &mut self.cells[..];
        let d = dy.unsigned_abs() as usize;
        if dy > 0 {
            cells.copy_within(d * W.., 0);
            cells[(H - d) * W..].fill(0);
        } else if dy < 0 {
            cells.copy_within(..(H - d) * W, d * W);
            cells[..d * W].fill(0);
        }
        let d = dx.unsigned_abs() as usize;
        if dx != 0 {
            for row in cells.chunks_exact_mut(W) {
                if dx > 0 {
                    row.copy_within(d.., 0);
                    row[W - d..].fill(0);
                } else {
                    row.copy_within(..W - d, d);
                    row[..d].fill(0);
                }
            }
        }
    }

    fn next_generation(&mut self) {
        self.updated.next_scan();
    }

    /// Integrates one 360-beam scan taken at `pose` (world frame): re-centres if needed
    /// ([`ScrollingGrid::follow`]), then sweeps the cells near the robot and traces every beam
    /// beyond them (see the module doc).
    ///
    /// A pose with a non-finite component is ignored (nothing is updated). Never panics and
    /// never allocates, whatever the ranges hold.
    pub fn integrate_scan(&mut self, scan: &[f32; SCAN_BEAMS], pose: Pose2, lidar: &LidarParams) {
        self.integrate_scan_near(scan, pose, lidar);
        self.finish_scan();
    }

    /// The first part of [`ScrollingGrid::integrate_scan`]: every hit, and the free cells
    /// within [`GridParams::near_radius_m`] of `pose` (the polar sweep, see the module doc);
    /// each beam's traversal beyond the disk is kept for [`ScrollingGrid::finish_scan`]. In
    /// between, every cell with a point within `near_radius_m - 2` cells of the robot holds
    /// its final value (a traversal starting on the disk's edge enters no cell whose centre
    /// is more than a cell's half-diagonal inside it), so the trajectory values can be read
    /// and sent before the far cells are done. Both parts together are `integrate_scan`: each
    /// cell is updated at most once per scan, every hit first, and the order of the free
    /// updates does not matter.
    ///
    /// A scan still pending is finished first. A non-finite pose is ignored.
    pub fn integrate_scan_near(
        &mut self,
        scan: &[f32; SCAN_BEAMS],
        pose: Pose2,
        lidar: &LidarParams,
    ) {
        self.finish_scan();
        if !(pose.x.is_finite() && pose.y.is_finite() && pose.theta.is_finite()) {
            return;
        }
        self.follow(pose.x, pose.y);
        self.next_generation();
        let (sx, sy) = self.local_coords(pose.x, pose.y);
        let (s, c) = pose.theta.sin_cos();
        let inv_res = 1.0 / self.params.resolution_m;
        // at most the grid's diagonal; a NaN radius sweeps nothing (`max` drops the NaN)
        let radius_cells = (self.params.near_radius_m * inv_res)
            .max(0.0)
            .min((W + H) as f32);
        let free_len = self.params.no_return_free_m.min(lidar.range_max).max(0.0);
        let LogOdds {
            hit,
            miss,
            min,
            max,
        } = self.params.log_odds;
        let classify = |r: f32| {
            if r.is_nan() || r < lidar.range_min {
                None // NaN, negative, -inf, below minimum: not a measurement
            } else if r >= lidar.range_max {
                Some((free_len, false)) // no return (+inf) or beyond range
            } else {
                Some((r, true))
            }
        };

        // Pass 1: hits, and what the other passes need of each beam. Pass 2: the free cells
        // near the robot, skipping every cell already updated in this scan (so a hit wins).
        // Pass 3, later: the rest of every beam.
        // `reach_sq[i]`: how far beam `i` frees cells, squared, in cells (-1: it frees none).
        let mut reach_sq = [-1.0f32; SCAN_BEAMS];
        let far = &mut *self.far;
        for (i, &r) in scan.iter().enumerate() {
            far.length[i] = f32::NAN; // unless it reaches beyond the disk
            let Some((length, is_hit)) = classify(r) else {
                continue; // not a measurement
            };
            let cells = length * inv_res;
            if cells > radius_cells {
                far.length[i] = if is_hit { cells } else { -cells };
            }
            let reach = if is_hit {
                let (dx, dy) = rotate(self.directions[i], (s, c));
                let (ex, ey) = (sx + dx * length * inv_res, sy + dy * length * inv_res);
                if let Some(k) = local_index(floor_i32(ex), floor_i32(ey))
                    && self.updated.first_time(k)
                {
                    self.cells[k] = self.cells[k].saturating_add(hit).clamp(min, max);
                }
                cells - 0.5
            } else {
                cells
            };
            if reach >= 0.0 {
                reach_sq[i] = reach * reach;
            }
        }
        let free = FreeUpdate {
            scan: self.updated.scan,
            miss,
            min,
            max,
        };
        sweep_near(
            &mut self.cells,
            &mut self.updated,
            free,
            (sx, sy, pose.theta),
            radius_cells,
            &reach_sq,
        );
        (far.sensor, far.sin_cos, far.radius_cells, far.free) =
            ((sx, sy), (s, c), radius_cells, free);
        self.pending = true;
    }

    /// The second part of [`ScrollingGrid::integrate_scan`]: the free cells beyond
    /// [`GridParams::near_radius_m`], beam by beam. Does nothing when nothing is pending.
    /// Never allocates.
    pub fn finish_scan(&mut self) {
        if !self.pending {
            return;
        }
        self.pending = false;
        trace_far(
            &self.far,
            &self.directions,
            &mut self.cells,
            &mut self.updated,
        );
    }

    /// Whether part of the last scan is still to be integrated ([`ScrollingGrid::finish_scan`]).
    pub fn scan_pending(&self) -> bool {
        self.pending
    }

    /// Exports geometry and cells into a (loaned, shared-memory) sample, in place. The header
    /// is the caller's to stamp.
    pub fn write_into(&self, out: &mut OccupancyGrid) {
        let (ox, oy) = self.origin_m();
        out.set_geometry(self.params.resolution_m, ox, oy);
        out._pad = 0;
        out.cells.copy_from_slice(&self.cells[..]);
    }
}

/// A beam's direction in the robot frame turned into the world frame by a heading's sine and
/// cosine.
#[inline]
fn rotate((x, y): (f32, f32), (s, c): (f32, f32)) -> (f32, f32) {
    (c * x - s * y, s * x + c * y)
}

/// Pass 3 of a scan ([`ScrollingGrid::finish_scan`]): every beam of `far` traced from the
/// disk's edge to its end, eight at a time ([`run_lanes`]), freeing the cells it crosses.
///
/// Compiled twice on x86-64, for the baseline (SSE2) and for AVX2 (picked at run time, once):
/// eight lanes of `i32`/`f32` are one AVX2 register and two SSE2 ones. Both versions compute
/// the same bits (see the module doc: IEEE arithmetic, comparisons and selects, no fused
/// multiply-add).
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn trace_far(
    far: &FarPart,
    directions: &[(f32, f32); SCAN_BEAMS],
    cells: &mut [i8; GRID_CELLS],
    marks: &mut UpdateMarks,
) {
    let FarPart {
        ref length,
        sensor: (sx, sy),
        sin_cos: (s, c),
        radius_cells,
        free,
    } = *far;
    let mut block = [Dda::EMPTY; LANES];
    let mut n = 0;
    for (i, &length) in length.iter().enumerate() {
        if length.is_nan() {
            continue;
        }
        let (dx, dy) = rotate(directions[i], (s, c));
        let (start, end) = (radius_cells, length.abs());
        block[n] = Dda::new(
            sx + dx * start,
            sy + dy * start,
            sx + dx * end,
            sy + dy * end,
            length < 0.0,
        );
        n += 1;
        if n == LANES {
            run_lanes(&block, |k| free.apply(cells, marks, k));
            n = 0;
        }
    }
    run_lanes(&block[..n], |k| free.apply(cells, marks, k));
}

/// Index of local cell `(ix, iy)` into the cell array, `None` outside.
#[inline]
pub(crate) fn local_index(ix: i32, iy: i32) -> Option<usize> {
    // one unsigned comparison per axis: a negative index wraps to a huge one
    ((ix as u32 as usize) < W && (iy as u32 as usize) < H).then(|| iy as usize * W + ix as usize)
}

/// One mark per cell: the number (mod 255, never 0) of the last scan that updated it. A byte
/// per cell rather than a bit: the cells a beam crosses are neighbours, and with a bit set
/// each cell's test read back the word the previous cell's update had just written (a
/// store-to-load chain per cell: about a third of the tracing time in a profile).
#[derive(Clone)]
struct UpdateMarks {
    scan: u8,
    marks: [u8; GRID_CELLS],
}

impl UpdateMarks {
    /// Starts a scan: no cell updated yet (a full clear only every 255 scans).
    fn next_scan(&mut self) {
        if self.scan == u8::MAX {
            self.marks.fill(0);
            self.scan = 1;
        } else {
            self.scan += 1;
        }
    }

    /// Marks cell `k`; whether it was unmarked in this scan.
    #[inline]
    fn first_time(&mut self, k: usize) -> bool {
        let first = self.marks[k] != self.scan;
        self.marks[k] = self.scan;
        first
    }
}

/// A pass-through update of one scan: subtract `miss` once per cell (the update bits say
/// whether this scan already updated the cell).
#[derive(Debug, Clone, Copy)]
struct FreeUpdate {
    /// The scan's mark (a copy of [`UpdateMarks::scan`], so that the loop keeps it in a
    /// register instead of reading it back after every store to the marks).
    scan: u8,
    miss: i8,
    min: i8,
    max: i8,
}

impl FreeUpdate {
    #[inline]
    fn apply(&self, cells: &mut [i8; GRID_CELLS], updated: &mut UpdateMarks, k: usize) {
        let (cell, mark) = self.pass(cells[k], updated.marks[k], true);
        updated.marks[k] = mark;
        cells[k] = cell;
    }

    /// A cell's value and mark after a pass-through that `frees` it or not, from `old` and
    /// `mark`: updated only the first time in the scan. Selects, not branches: near the
    /// swept disk many cells were updated already, farther out most were not, and the two
    /// mix along every beam (and the sweep's loop runs in vector lanes).
    #[inline(always)]
    fn pass(&self, old: i8, mark: u8, frees: bool) -> (i8, u8) {
        let first = mark != self.scan;
        let new = old.saturating_sub(self.miss).clamp(self.min, self.max);
        (
            if frees & first { new } else { old },
            if frees { self.scan } else { mark },
        )
    }
}

/// Pass 2 of a scan, the polar sweep: every cell whose centre lies within `radius_cells + 1`
/// of the sensor at `(sx, sy, theta)` (grid-local cell units, heading in radians) is freed
/// when the beam nearest its bearing reaches past its centre (`reach_sq`, squared, in
/// cells), once per scan (`free` and the marks: a cell a hit marked stays as it is). One
/// bearing per cell, in place of the many traversals that cross every cell near the robot:
/// within 1.43 m the beams are less than half a 0.05 m cell apart, so nearly every cell
/// there is crossed by several of them. The extra cell overlaps the traversals starting on
/// the radius, so that no cell falls between the two. Compiled for the baseline and for AVX2,
/// as [`trace_far`] (the same bits either way: no fused multiply-add).
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn sweep_near(
    cells: &mut [i8; GRID_CELLS],
    marks: &mut UpdateMarks,
    free: FreeUpdate,
    (sx, sy, theta): (f32, f32, f32),
    radius_cells: f32,
    reach_sq: &[f32; SCAN_BEAMS],
) {
    let r = radius_cells + 1.0;
    let r_sq = r * r;
    // beam = (bearing - theta - ANGLE_MIN) / ANGLE_INCREMENT, rounded, modulo the beams
    let per_rad = 1.0 / ANGLE_INCREMENT;
    let beams = SCAN_BEAMS as i32;
    // in [beams, 2 beams): with a bearing of [-pi, pi] the beam is in [beams / 2, 2.5 beams]
    let offset = ((-theta - ANGLE_MIN) * per_rad).rem_euclid(beams as f32) + beams as f32;
    let y_first = floor_i32(sy - r).max(0);
    let y_last = floor_i32(sy + r).min(H as i32 - 1);
    // per row: the beam of every cell, then the reach of its beam, then the updates; apart,
    // so that the first and the last loop (arithmetic and selects only) run in vector lanes
    let mut beam_of = [0i32; W];
    let mut reach_of = [0f32; W];
    for iy in y_first..=y_last {
        let dy = iy as f32 + 0.5 - sy;
        let half = (r_sq - dy * dy).max(0.0).sqrt();
        let x_first = floor_i32(sx - half).max(0);
        let x_last = floor_i32(sx + half).min(W as i32 - 1);
        if x_first > x_last {
            continue;
        }
        let n = (x_last - x_first + 1) as usize;
        let dx_first = x_first as f32 + 0.5 - sx;
        for (j, beam) in beam_of[..n].iter_mut().enumerate() {
            let dx = dx_first + j as f32;
            let b = atan2_fast(dy, dx) * per_rad + offset;
            let b = round_small(b);
            let b = if b >= 2 * beams { b - beams } else { b };
            let b = if b >= beams { b - beams } else { b };
            // outside the disk: a beam index no cell has, which reaches nowhere
            let inside = dx * dx + dy * dy <= r_sq;
            *beam = if inside { b } else { beams };
        }
        for (reach, &beam) in reach_of[..n].iter_mut().zip(&beam_of[..n]) {
            *reach = reach_sq.get(beam as usize).copied().unwrap_or(-1.0);
        }
        let row = iy as usize * W;
        let (lo, hi) = (row + x_first as usize, row + x_last as usize + 1);
        let cells = cells[lo..hi].iter_mut().zip(&mut marks.marks[lo..hi]);
        for (j, ((cell, mark), &reach)) in cells.zip(&reach_of[..n]).enumerate() {
            let dx = dx_first + j as f32;
            (*cell, *mark) = free.pass(*cell, *mark, dx * dx + dy * dy < reach);
        }
    }
}

/// `v` rounded to the nearest integer (ties to even), for `v` in `[0, 2^22)`: adding 2^23
/// leaves the integer in the mantissa's low bits. Arithmetic only, unlike `as` (which checks
/// for NaN and saturates), so that it runs in vector lanes.
#[inline(always)]
fn round_small(v: f32) -> i32 {
    const SHIFT: f32 = 8_388_608.0; // 2^23
    ((v + SHIFT).to_bits() & 0x007F_FFFF) as i32
}

/// `atan2(y, x)` within 2e-5 rad (Abramowitz and Stegun's polynomial 4.4.49 for the
/// arctangent on [0, 1], then the octant), with no libm call and no branch, so that a loop over cells vectorises; the
/// same arithmetic on every machine. `(0, 0)` gives 0.
#[inline(always)]
fn atan2_fast(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let a = ax.min(ay) / ax.max(ay).max(f32::MIN_POSITIVE);
    let s = a * a;
    let t =
        a * (0.999_866 + s * (-0.330_299_5 + s * (0.180_141 + s * (-0.085_133 + s * 0.020_835_1))));
    let t = if ay > ax { FRAC_PI_2 - t } else { t };
    let t = if x < 0.0 { PI - t } else { t };
    if y < 0.0 { -t } else { t }
}

/// An Amanatides-Woo traversal of the cells of the segment `(sx, sy) -> (ex, ey)`
/// (grid-local cell units), in order, from the start cell up to the end cell (included only
/// if `include_end`), stopping at the grid's edge (the grid is convex, so a ray that left it
/// never comes back).
#[derive(Debug, Clone, Copy)]
struct Dda {
    cx: i32,
    cy: i32,
    step_x: i32,
    step_y: i32,
    rem_x: u32,
    rem_y: u32,
    t_delta_x: f32,
    t_delta_y: f32,
    t_max_x: f32,
    t_max_y: f32,
    include_end: bool,
    /// Nothing to visit (a lane left empty).
    done: bool,
}

impl Dda {
    const EMPTY: Dda = Dda {
        cx: 0,
        cy: 0,
        step_x: 1,
        step_y: 1,
        rem_x: 0,
        rem_y: 0,
        t_delta_x: f32::INFINITY,
        t_delta_y: f32::INFINITY,
        t_max_x: f32::INFINITY,
        t_max_y: f32::INFINITY,
        include_end: false,
        done: true,
    };

    fn new(sx: f32, sy: f32, ex: f32, ey: f32, include_end: bool) -> Self {
        let (cx, cy) = (floor_i32(sx), floor_i32(sy));
        let (tx, ty) = (floor_i32(ex), floor_i32(ey));
        let (dx, dy) = (ex - sx, ey - sy);
        let (t_delta_x, t_max_x) = Self::axis(sx, cx, dx);
        let (t_delta_y, t_max_y) = Self::axis(sy, cy, dy);
        Self {
            cx,
            cy,
            step_x: if tx >= cx { 1 } else { -1 },
            step_y: if ty >= cy { 1 } else { -1 },
            rem_x: tx.abs_diff(cx),
            rem_y: ty.abs_diff(cy),
            t_delta_x,
            t_delta_y,
            t_max_x,
            t_max_y,
            include_end,
            done: false,
        }
    }

    /// Along one axis, for a segment starting at `s` in cell `c` and moving by `d` overall:
    /// the parameter per cell crossed, and the parameter of the first cell boundary.
    fn axis(s: f32, c: i32, d: f32) -> (f32, f32) {
        let t_delta = if d != 0.0 {
            1.0 / d.abs()
        } else {
            f32::INFINITY
        };
        let t_max = if d > 0.0 {
            (c as f32 + 1.0 - s) * t_delta
        } else if d < 0.0 {
            (s - c as f32) * t_delta
        } else {
            f32::INFINITY
        };
        (t_delta, t_max)
    }

    /// Visits every cell of the traversal, in order. One traversal at a time: the
    /// reference [`run_lanes`] is tested against.
    #[cfg(test)]
    fn run(mut self, mut visit: impl FnMut(usize)) {
        while !self.done {
            if self.rem_x + self.rem_y == 0 {
                if self.include_end
                    && let Some(k) = local_index(self.cx, self.cy)
                {
                    visit(k);
                }
                return;
            }
            let Some(k) = local_index(self.cx, self.cy) else {
                return;
            };
            visit(k);
            if self.rem_x > 0 && (self.rem_y == 0 || self.t_max_x < self.t_max_y) {
                self.cx += self.step_x;
                self.t_max_x += self.t_delta_x;
                self.rem_x -= 1;
            } else {
                self.cy += self.step_y;
                self.t_max_y += self.t_delta_y;
                self.rem_y -= 1;
            }
        }
    }
}

// `run_lanes`'s one-comparison grid test
const _: () = assert!(W == H && W.is_power_of_two());

/// Traversals [`run_lanes`] steps side by side.
const LANES: usize = 8;

/// A cell index no traversal visits (a lane with nothing to visit this round).
const NO_CELL: u32 = u32::MAX;

/// Runs the (at most [`LANES`]) traversals of `block` side by side, each to its end,
/// visiting the cells `Dda::run` visits, one traversal at a time. Along one beam the axis
/// of every step follows a pattern no branch predictor learns (about one misprediction every
/// three cells), and as a select it is one long dependency chain; eight independent beams
/// make the same selects side by side, in vector lanes. The cells of the beams are visited
/// interleaved, which changes nothing for a free update (each cell is updated at most once
/// per scan).
#[inline(always)]
fn run_lanes(block: &[Dda], mut visit: impl FnMut(usize)) {
    let mut cx = [0i32; LANES];
    let mut cy = [0i32; LANES];
    let mut step_x = [0i32; LANES];
    let mut step_y = [0i32; LANES];
    let mut rem_x = [0u32; LANES];
    let mut rem_y = [0u32; LANES];
    let mut t_max_x = [0f32; LANES];
    let mut t_max_y = [0f32; LANES];
    let mut t_delta_x = [0f32; LANES];
    let mut t_delta_y = [0f32; LANES];
    // masks: 0 or !0
    let mut include_end = [0u32; LANES];
    let mut active = [0u32; LANES];
    for (l, d) in block.iter().enumerate().take(LANES) {
        (cx[l], cy[l], step_x[l], step_y[l]) = (d.cx, d.cy, d.step_x, d.step_y);
        (rem_x[l], rem_y[l]) = (d.rem_x, d.rem_y);
        (t_max_x[l], t_max_y[l]) = (d.t_max_x, d.t_max_y);
        (t_delta_x[l], t_delta_y[l]) = (d.t_delta_x, d.t_delta_y);
        include_end[l] = mask(d.include_end);
        active[l] = mask(!d.done);
    }
    let mut cell = [NO_CELL; LANES];
    loop {
        for l in 0..LANES {
            // one comparison for both axes: the grid is square, its side a power of two, and a
            // negative index wraps to a huge one
            let in_grid = mask((cx[l] as u32 | cy[l] as u32) < W as u32);
            let at_end = mask((rem_x[l] | rem_y[l]) == 0);
            // the current cell (an active lane is at a cell it has not visited yet): visited,
            // the end cell only if included
            let visits = active[l] & in_grid & (!at_end | include_end[l]);
            let index = (cy[l] as u32)
                .wrapping_mul(W as u32)
                .wrapping_add(cx[l] as u32);
            cell[l] = (index & visits) | (NO_CELL & !visits);
            // over once it left the grid (convex: it never comes back) or reached its end
            let ends = active[l] & (!in_grid | at_end);
            let take_x = mask((rem_x[l] != 0) & ((rem_y[l] == 0) | (t_max_x[l] < t_max_y[l])));
            let go = active[l] & !ends;
            let (gx, gy) = (go & take_x, go & !take_x);
            cx[l] += step_x[l] & gx as i32;
            cy[l] += step_y[l] & gy as i32;
            // adding +0.0 leaves a (non-negative) parameter as it is, bit for bit
            t_max_x[l] += f32::from_bits(t_delta_x[l].to_bits() & gx);
            t_max_y[l] += f32::from_bits(t_delta_y[l].to_bits() & gy);
            rem_x[l] = rem_x[l].wrapping_add(gx); // adding !0 subtracts 1
            rem_y[l] = rem_y[l].wrapping_add(gy);
            active[l] = go;
        }
        for &k in &cell {
            if k != NO_CELL {
                visit(k as usize);
            }
        }
        if active.iter().all(|&a| a == 0) {
            break;
        }
    }
}

/// `!0` for `true`, `0` for `false`.
#[inline(always)]
fn mask(b: bool) -> u32 {
    0u32.wrapping_sub(u32::from(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::lidar::beam_angle;

    /// Ranges of a robot at `pose` facing an infinite wall `x = wall_x` (world frame).
    fn wall_scan(pose: Pose2, wall_x: f32, lidar: &LidarParams) -> [f32; SCAN_BEAMS] {
        std::array::from_fn(|i| {
            let a = pose.theta + beam_angle(i);
            let cos = a.cos();
            let r = if cos > 1e-6 {
                (wall_x - pose.x) / cos
            } else {
                f32::INFINITY
            };
            if r < lidar.range_max {
                r
            } else {
                f32::INFINITY
            }
        })
    }

    #[test]
    fn wall_is_occupied_space_before_it_free_behind_it_unknown() {
        let lidar = LidarParams {
            noise_std: 0.0,
            ..LidarParams::default()
        };
        let pose = Pose2::new(0.01, 0.02, 0.0);
        let mut g = ScrollingGrid::new(GridParams::default(), pose.x, pose.y);
        // the wall face in the middle of a cell column: x = 2.025 (cells [2.0, 2.05))
        let scan = wall_scan(pose, 2.025, &lidar);
        g.integrate_scan(&scan, pose, &lidar);
        for k in -20..=20 {
            let y = 0.025 + k as f64 * 0.05; // |y| < 1 m: beams 0.05 m apart or closer
            assert!(g.log_odds_at(2.025, y).unwrap() > 0, "wall at y={y}");
            for x in [0.5, 1.0, 1.5, 1.9] {
                assert!(g.log_odds_at(x, y).unwrap() < 0, "free at ({x}, {y})");
            }
            for x in [2.2, 2.5, 3.0, 5.0] {
                assert_eq!(g.log_odds_at(x, y), Some(0), "unknown at ({x}, {y})");
            }
        }
        // a single scan gives exactly one update per cell
        assert_eq!(g.log_odds_at(2.025, 0.025), Some(DEFAULT_L_OCC));
        assert_eq!(g.log_odds_at(1.0, 0.025), Some(-DEFAULT_L_FREE));
        // behind the robot: no returns clear 4 m, no further
        assert!(g.log_odds_at(-3.8, 0.025).unwrap() < 0);
        assert_eq!(g.log_odds_at(-4.3, 0.025), Some(0));
        // nothing but the wall column is occupied
        for iy in 0..H {
            for ix in 0..W {
                if g.cell(ix, iy).unwrap() > 0 {
                    let (x, _) = g.cell_center(ix, iy);
                    assert!((x - 2.025).abs() < 1e-3, "stray hit at x={x}");
                }
            }
        }
    }

    #[test]
    fn repeated_scans_saturate_at_the_clamps() {
        let lidar = LidarParams::default();
        let pose = Pose2::new(0.0, 0.0, 0.3);
        let mut g = ScrollingGrid::new(GridParams::default(), 0.0, 0.0);
        let scan = wall_scan(pose, 1.525, &lidar);
        for _ in 0..30 {
            g.integrate_scan(&scan, pose, &lidar);
        }
        assert_eq!(g.log_odds_at(1.525, 0.025), Some(DEFAULT_L_MAX));
        assert_eq!(g.log_odds_at(0.7, 0.025), Some(DEFAULT_L_MIN));
        assert!(
            g.cells()
                .iter()
                .all(|&c| (DEFAULT_L_MIN..=DEFAULT_L_MAX).contains(&c))
        );
        // a saturated free cell reads occupied after one hit
        assert_eq!(g.log_odds_at(0.725, 0.01), Some(DEFAULT_L_MIN));
        let ring = [0.725f32; SCAN_BEAMS];
        g.integrate_scan(&ring, Pose2::new(0.0, 0.0, -std::f32::consts::PI), &lidar);
        assert_eq!(
            g.log_odds_at(0.725, 0.01),
            Some(DEFAULT_L_MIN + DEFAULT_L_OCC)
        );
    }

    #[test]
    fn hostile_ranges_never_panic_and_never_mark_occupied() {
        let lidar = LidarParams::default();
        let mut g = ScrollingGrid::new(GridParams::default(), 0.0, 0.0);
        let bad = [
            f32::NAN,
            -f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -1.0,
            -0.0,
            0.0,
            0.1, // below range_min
            12.0,
            12.000_001,
            1e9,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
        ];
        for (k, pose) in [
            Pose2::new(0.0, 0.0, 0.0),
            Pose2::new(0.3, -0.2, 2.0),
            Pose2::new(1e-3, 1e-3, -3.1),
        ]
        .into_iter()
        .enumerate()
        {
            let scan: [f32; SCAN_BEAMS] = std::array::from_fn(|i| bad[(i + k) % bad.len()]);
            g.integrate_scan(&scan, pose, &lidar);
        }
        assert!(g.cells().iter().all(|&c| c <= 0), "nothing occupied");
        assert!(
            g.cells().iter().any(|&c| c < 0),
            "no-returns cleared something"
        );
        // no return clears no more than 4 m
        for iy in 0..H {
            for ix in 0..W {
                if g.cell(ix, iy).unwrap() < 0 {
                    let (x, y) = g.cell_center(ix, iy);
                    assert!((x * x + y * y).sqrt() < 4.0 + 0.5, "({x}, {y})");
                }
            }
        }
        // an all-NaN scan or a non-finite pose changes nothing
        let before = *g.cells();
        g.integrate_scan(&[f32::NAN; SCAN_BEAMS], Pose2::default(), &lidar);
        g.integrate_scan(&[1.0; SCAN_BEAMS], Pose2::new(f32::NAN, 0.0, 0.0), &lidar);
        g.integrate_scan(
            &[1.0; SCAN_BEAMS],
            Pose2::new(0.0, 0.0, f32::INFINITY),
            &lidar,
        );
        assert!(before == *g.cells());
    }

    /// Side by side, the traversals visit the cells one at a time would, in each beam's own
    /// order: segments of every length and direction, inside the grid and leaving it, with
    /// and without their end cell.
    #[test]
    fn lanes_visit_what_one_traversal_at_a_time_visits() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = |lo: f32, hi: f32| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            lo + (hi - lo) * ((seed >> 40) as f32 / (1u64 << 24) as f32)
        };
        let mut lines = Vec::new();
        for _ in 0..2000 {
            let (mut sx, mut sy) = (uniform(60.0, 196.0), uniform(60.0, 196.0));
            let (a, len) = (uniform(-3.2, 3.2), uniform(0.0, 300.0));
            let (mut ex, mut ey) = (sx + len * a.cos(), sy + len * a.sin());
            if lines.len() % 5 == 0 {
                // from a cell centre along a diagonal or an axis: the two axes tie at every
                // crossing, or one axis never moves
                (sx, sy) = (sx.floor() + 0.5, sy.floor() + 0.5);
                let (dx, dy) = match lines.len() % 4 {
                    0 => (len, len),
                    1 => (-len, len),
                    2 => (len, 0.0),
                    _ => (0.0, -len),
                };
                (ex, ey) = (sx + dx, sy + dy);
            }
            lines.push(Dda::new(sx, sy, ex, ey, lines.len() % 3 != 0));
        }
        // one at a time: (beam, cell) in order
        let mut expected: Vec<Vec<usize>> = vec![Vec::new(); lines.len()];
        for (b, line) in lines.iter().enumerate() {
            line.run(|k| expected[b].push(k));
        }
        // side by side, one lane at a time live in its block: its own visits, in its order
        let mut got: Vec<Vec<usize>> = vec![Vec::new(); lines.len()];
        for (g, block) in lines.chunks(LANES).enumerate() {
            for lane in 0..block.len() {
                let solo: Vec<Dda> = block
                    .iter()
                    .enumerate()
                    .map(|(l, d)| if l == lane { *d } else { Dda::EMPTY })
                    .collect();
                let b = g * LANES + lane;
                run_lanes(&solo, |k| got[b].push(k));
            }
        }
        assert_eq!(got, expected);
        // and all lanes live at once visit the union, each cell as often
        let mut all = Vec::new();
        for block in lines.chunks(LANES) {
            run_lanes(block, |k| all.push(k));
        }
        let mut want: Vec<usize> = expected.concat();
        want.sort_unstable();
        all.sort_unstable();
        assert_eq!(all, want);
        assert!(want.len() > 100_000, "{} visits", want.len());
    }

    /// The polar sweep maps what tracing every beam from the robot maps, but for a few cells
    /// at the edges of what the beams hit: a drive through paper-case1 with people walking,
    /// mapped both ways (a sweep of radius 0 leaves every beam to the traversals).
    #[test]
    fn the_sweep_maps_what_tracing_the_beams_maps() {
        let s = sim::scenario::Scenario::load("paper-case1").unwrap();
        let mut world = sim::world::World::new(&s, 3);
        let (l, r) = s.robot.wheel_speeds(0.15, 0.1);
        let params = |near_radius_m| GridParams {
            near_radius_m,
            ..GridParams::default()
        };
        let mut swept = ScrollingGrid::new(params(1.27), s.start.x, s.start.y);
        let mut traced = ScrollingGrid::new(params(0.0), s.start.x, s.start.y);
        let mut scan = [0.0; SCAN_BEAMS];
        let class = |v: i8| v.signum();
        let (mut known, mut other_class, mut occupied, mut occupied_lost) = (0, 0, 0, 0);
        for _ in 0..300 {
            world.scan(&mut scan);
            swept.integrate_scan(&scan, world.pose(), &s.lidar);
            traced.integrate_scan(&scan, world.pose(), &s.lidar);
            assert_eq!(swept.origin_cell(), traced.origin_cell());
            // the cells within the disk around the robot, after this scan
            let (sx, sy) = traced.local_coords(world.pose().x, world.pose().y);
            for (k, (&a, &b)) in swept.cells().iter().zip(traced.cells().iter()).enumerate() {
                let (dx, dy) = ((k % W) as f32 + 0.5 - sx, (k / W) as f32 + 0.5 - sy);
                if dx * dx + dy * dy > 25.0 * 25.0 || (a == 0 && b == 0) {
                    continue;
                }
                known += 1;
                other_class += usize::from(class(a) != class(b));
                occupied += usize::from(b > 0);
                occupied_lost += usize::from(b > 0 && a <= 0);
            }
            world.advance(sim::robot::WheelSpeeds { left: l, right: r });
        }
        // measured: 25 of 536,197 known cells of another class, none of 21,830 occupied lost
        let counts = format!(
            "{other_class} of {known} known cells of another class, {occupied_lost} of {occupied} occupied not"
        );
        assert!(known > 100_000 && occupied > 10_000, "{counts}");
        assert!(other_class * 1000 < known, "{counts}");
        assert!(occupied_lost * 1000 < occupied, "{counts}");
    }

    #[test]
    fn fast_arctangent_and_rounding_are_close_to_std() {
        let mut worst = 0.0f32;
        for i in -300..=300 {
            for j in -300..=300 {
                let (y, x) = (i as f32 * 0.173, j as f32 * 0.131);
                let e = (atan2_fast(y, x) - y.atan2(x)).abs();
                // +-pi for a point on the negative x axis
                worst = worst.max(e.min((e - std::f32::consts::TAU).abs()));
            }
        }
        assert!(worst < 2e-5, "{worst}"); // measured: 1.17e-5
        assert_eq!(atan2_fast(0.0, 0.0), 0.0);
        for v in [0.0f32, 0.49, 0.51, 1.5, 359.4, 359.6, 899.9] {
            assert_eq!(round_small(v), v.round_ties_even() as i32, "{v}");
        }
    }

    #[test]
    fn hits_outside_the_grid_only_clear_inside() {
        let lidar = LidarParams::default();
        let mut g = ScrollingGrid::new(GridParams::default(), 0.0, 0.0);
        // 11 m in every direction: the ends are outside the 12.8 m window
        g.integrate_scan(&[11.0; SCAN_BEAMS], Pose2::new(0.0, 0.025, 0.0), &lidar);
        assert!(g.cells().iter().all(|&c| c <= 0));
        assert_eq!(g.log_odds_at(6.3, 0.025), Some(-DEFAULT_L_FREE));
    }

    #[test]
    fn scrolling_keeps_world_content_in_place() {
        let lidar = LidarParams::default();
        let mut g = ScrollingGrid::new(GridParams::default(), 0.0, 0.0);
        let pose = Pose2::new(0.0, 0.0, 0.0);
        g.integrate_scan(&wall_scan(pose, 2.025, &lidar), pose, &lidar);
        // remember every known cell by world position
        let known: Vec<((f64, f64), i8)> = (0..H)
            .flat_map(|iy| (0..W).map(move |ix| (ix, iy)))
            .filter_map(|(ix, iy)| {
                let v = g.cell(ix, iy).unwrap();
                (v != 0).then(|| (g.cell_center(ix, iy), v))
            })
            .collect();
        assert!(known.len() > 1000);
        let origin = g.origin_cell();
        assert!(!g.follow(3.0, -3.0), "within a quarter: no scroll");
        assert!(g.follow(3.4, -1.2), "more than 3.2 m along x: scroll");
        let moved = g.origin_cell();
        assert_eq!(moved, (68 - 128, -25 - 128));
        assert_ne!(moved, origin);
        let mut kept = 0;
        for &((x, y), v) in &known {
            match g.log_odds_at(x, y) {
                Some(now) => {
                    assert_eq!(now, v, "({x}, {y})");
                    kept += 1;
                }
                None => assert!(x < g.origin_m().0 + 1e-9 || y > g.origin_m().1 + 12.8 - 1e-9),
            }
        }
        assert!(kept > 500, "{kept}");
        // cells scrolled in (east edge, south edge) are unknown
        for k in 0..W {
            assert_eq!(g.cell(W - 1, k), Some(0));
            assert_eq!(g.cell(k, 0), Some(0));
        }
        // a jump farther than the grid forgets everything
        assert!(g.follow(100.0, 100.0));
        assert!(g.cells().iter().all(|&c| c == 0));
        // and back: scrolling the other way keeps content too
        let mut h = ScrollingGrid::new(GridParams::default(), 0.0, 0.0);
        h.integrate_scan(&wall_scan(pose, 2.025, &lidar), pose, &lidar);
        assert!(h.follow(-3.3, 3.3));
        assert_eq!(h.log_odds_at(-0.3, 0.025), Some(-DEFAULT_L_FREE));
        assert_eq!(h.log_odds_at(2.025, 0.025), Some(DEFAULT_L_OCC));
    }

    #[test]
    fn export_matches_the_shared_sample_arithmetic() {
        let lidar = LidarParams::default();
        let pose = Pose2::new(-7.31, 2.2, 1.0);
        let mut g = ScrollingGrid::new(GridParams::default(), pose.x, pose.y);
        g.integrate_scan(&[1.5; SCAN_BEAMS], pose, &lidar);
        let mut out = OccupancyGrid::new_boxed();
        g.write_into(&mut out);
        assert_eq!((out.width, out.height), (W as u32, H as u32));
        assert_eq!(out.resolution_m, 0.05);
        for (x, y) in [(-7.31, 2.2), (-6.0, 2.3), (-7.31, 3.7), (-8.0, 1.0)] {
            let a = g.world_to_cell(x, y).unwrap();
            assert_eq!(out.world_to_cell(x, y), Some(a));
            assert_eq!(out.cell(a.0, a.1), g.cell(a.0, a.1));
        }
        assert!(out.cells == *g.cells());
    }

    #[test]
    fn probability_is_logistic_in_scaled_log_odds() {
        assert!((probability(0) - 0.5).abs() < 1e-6);
        assert!((probability(DEFAULT_L_OCC) - 0.90).abs() < 0.005);
        assert!((probability(-DEFAULT_L_FREE) - 0.40).abs() < 0.005);
        assert!((probability(DEFAULT_L_MIN) - 0.12).abs() < 0.005);
        assert!((probability(DEFAULT_L_MAX) - 0.95).abs() < 0.005);
        assert!(probability(i8::MIN) > 0.0 && probability(i8::MAX) < 1.0);
    }

    #[test]
    fn floor_matches_std() {
        for v in [-2.5f32, -2.0, -1e-7, 0.0, 1e-7, 0.999, 1.0, 255.99, -0.5] {
            assert_eq!(floor_i32(v), v.floor() as i32, "{v}");
        }
    }
}

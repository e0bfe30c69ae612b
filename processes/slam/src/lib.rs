//! # floe-slam: SLAM-lite
//!
//! The mapping half of the paper's navigation framework, as a pure, deterministic library
//! that the `floe-slam` process (and the trainer, in-process) call once per tick:
//!
//! 1. [`grid`]: a scrolling 256 x 256 log-odds occupancy grid (0.05 m cells), updated by
//!    ray-tracing each 360-beam scan from the pose estimate.
//! 2. [`labels`]: the paper's offline "Priority"/"Support" labelling of the cells around the
//!    five candidate trajectories, and online their occupancy value read from the grid.
//! 3. [`matcher`]: the pose estimate, odometry corrected against the map by scan matching
//!    each tick (wheel slip makes odometry drift; Hector SLAM's Gauss-Newton matcher).
//!
//! After [`Slam::new`], [`Slam::step`], [`Slam::write_grid`] and [`SlamOutput::write_into`]
//! allocate nothing.
//!
//! [`SlamNode`] (in `node.rs`) is the `floe-slam` process's logic one sample at a time
//! (pairing scans and odometry by origin stamp, the episode reset, the samples it sends).
//!
//! A process in a hurry splits the tick: [`Slam::step_near`] gives the trajectory values as
//! soon as the cells they read are final (the hits and the beams within the labels' reach,
//! about half the ray tracing), [`Slam::finish_scan`] does the rest of the beams afterwards,
//! while the policy, the drive and the sim go on on the other core. The values, and the grid
//! after `finish_scan`, are the same as `step`'s, bit for bit.
//!
//! ```
//! use floe_slam::{Slam, SlamConfig};
//! use shared_types::{OccupancyGrid, TrajectoryOccupancy};
//! use sim::{lidar::{SCAN_BEAMS, beam_angle}, scenario::Scenario, world::World};
//!
//! let scenario = Scenario::load("paper-case1").unwrap();
//! let world = World::new(&scenario, 1);
//! let mut slam =
//!     Slam::new(SlamConfig::default(), scenario.lidar, scenario.robot, scenario.start).unwrap();
//!
//! // one tick: a scan and the pose estimate in, the trajectory occupancy out
//! let mut scan = [0.0f32; SCAN_BEAMS];
//! world.scan(&mut scan);
//! let out = slam.step(&scan, world.pose());
//! assert!(out.mapped);
//! assert!(out.priority.iter().chain(&out.support).all(|v| (0.0..=1.0).contains(v)));
//!
//! // beam 0 looks back at the corner (0, 0): the cell it ended in is occupied
//! let pose = world.pose();
//! let a = pose.theta + beam_angle(0);
//! let (hx, hy) = (pose.x + scan[0] * a.cos(), pose.y + scan[0] * a.sin());
//! assert!(slam.grid().log_odds_at(hx.into(), hy.into()).unwrap() > 0);
//!
//! // the samples: written in place (in the process, into iceoryx2 loans)
//! let mut grid = OccupancyGrid::new_boxed();
//! slam.write_grid(&mut grid);
//! let (ix, iy) = grid.world_to_cell(hx.into(), hy.into()).unwrap();
//! assert!(grid.cell(ix, iy).unwrap() > 0);
//! let mut occupancy = TrajectoryOccupancy::default();
//! out.write_into(&mut occupancy);
//! assert_eq!(occupancy.priority, out.priority);
//! ```

use sim::geometry::{Pose2, wrap_angle};
use sim::lidar::{LidarParams, SCAN_BEAMS};
use sim::robot::{N_ACTIONS, RobotParams};
use sim::trajectory::HORIZON_S;

use shared_types::{OccupancyGrid, TrajectoryOccupancy};

pub mod grid;
pub mod labels;
pub mod matcher;
pub mod node;

pub use grid::{GridParams, LOG_ODDS_SCALE, LogOdds, ScrollingGrid, probability};
pub use labels::{Label, LabelParams, OccupancyLut, TrajectoryLabels};
pub use matcher::{Match, MatchParams, ScanMatcher};
pub use node::{SlamNode, SlamStep};

const _: () = assert!(N_ACTIONS == shared_types::ACTIONS);

/// Steps after a reset before scan matching starts (the first scans build the map it needs).
pub const MATCH_AFTER_STEPS: u64 = 2;

/// `base` moved by `delta` (expressed in `base`'s frame).
fn compose(base: Pose2, delta: Pose2) -> Pose2 {
    let (s, c) = base.theta.sin_cos();
    Pose2::new(
        base.x + c * delta.x - s * delta.y,
        base.y + s * delta.x + c * delta.y,
        wrap_angle(base.theta + delta.theta),
    )
}

/// The motion from `from` to `to`, in `from`'s frame.
fn relative(from: Pose2, to: Pose2) -> Pose2 {
    let (s, c) = from.theta.sin_cos();
    let (dx, dy) = (to.x - from.x, to.y - from.y);
    Pose2::new(
        c * dx + s * dy,
        -s * dx + c * dy,
        wrap_angle(to.theta - from.theta),
    )
}

/// Pose estimates farther than this from the world origin are rejected, metres (beyond it
/// `f32` positions are coarser than a centimetre).
pub const MAX_COORD_M: f32 = 1.0e5;

/// SLAM-lite settings. `Default` is the documented configuration; change fields as needed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlamConfig {
    /// Cell edge, metres, in [0.01, 1] (default 0.05: a 12.8 m window).
    pub resolution_m: f32,
    /// Log-odds updates and clamps (defaults: +44 / -8, clamp [-40, +60]; see [`LogOdds`]).
    pub log_odds: LogOdds,
    /// How far a no-return clears, metres (default 4).
    pub no_return_free_m: f32,
    /// Support band beyond the circumscribed radius, metres (default 0.30).
    pub support_margin_m: f32,
    /// Occupancy probability unknown cells count as in the trajectory values (default 0.3;
    /// see [`labels::DEFAULT_UNKNOWN_PRIOR`]).
    pub unknown_prior: f32,
    /// Label lattice step as a fraction of `resolution_m`, in [0.1, 1] (default 1/sqrt 2).
    pub lattice_factor: f32,
    /// How long each candidate action is held, seconds (default 3).
    pub horizon_s: f32,
    /// Seconds between trajectory samples (default 0.1).
    pub sample_step_s: f32,
    /// Correct the odometry against the map each tick (default on; see [`matcher`]). Off,
    /// the pose estimate is the odometry as it comes.
    pub scan_matching: bool,
    /// The matcher's search and trust limits.
    pub matching: MatchParams,
}

impl Default for SlamConfig {
    fn default() -> Self {
        Self {
            resolution_m: grid::DEFAULT_RESOLUTION_M,
            log_odds: LogOdds::default(),
            no_return_free_m: grid::DEFAULT_NO_RETURN_FREE_M,
            support_margin_m: labels::DEFAULT_SUPPORT_MARGIN_M,
            unknown_prior: labels::DEFAULT_UNKNOWN_PRIOR,
            lattice_factor: labels::DEFAULT_LATTICE_FACTOR,
            horizon_s: HORIZON_S,
            sample_step_s: labels::DEFAULT_SAMPLE_STEP_S,
            scan_matching: true,
            matching: MatchParams::default(),
        }
    }
}

/// A setting [`Slam::new`] refuses, naming the field.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The field at fault, e.g. `resolution_m` or `lidar.range_max`.
    pub field: &'static str,
    /// What it must be, and what it was.
    pub message: String,
}

impl ConfigError {
    fn from_limit(e: sim::limits::LimitError) -> Self {
        Self {
            field: e.field,
            message: e.requirement(),
        }
    }
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "invalid SLAM setting `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for ConfigError {}

fn check(field: &'static str, v: f32, lo: f32, hi: f32, unit: &str) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            message: format!("must be within [{lo}, {hi}]{unit}, got {v}"),
        })
    }
}

fn check_i8(field: &'static str, v: i8, lo: i8, hi: i8) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            message: format!("must be within [{lo}, {hi}], got {v}"),
        })
    }
}

impl SlamConfig {
    /// Checks every field (and reports the first one out of range).
    pub fn validate(&self) -> Result<(), ConfigError> {
        check("resolution_m", self.resolution_m, 0.01, 1.0, " m")?;
        check_i8("log_odds.hit", self.log_odds.hit, 1, i8::MAX)?;
        check_i8("log_odds.miss", self.log_odds.miss, 1, i8::MAX)?;
        check_i8("log_odds.min", self.log_odds.min, i8::MIN, -1)?;
        check_i8("log_odds.max", self.log_odds.max, 1, i8::MAX)?;
        check("no_return_free_m", self.no_return_free_m, 0.0, 1000.0, " m")?;
        check("support_margin_m", self.support_margin_m, 0.0, 5.0, " m")?;
        check("unknown_prior", self.unknown_prior, 0.0, 1.0, "")?;
        check("lattice_factor", self.lattice_factor, 0.1, 1.0, "")?;
        check("horizon_s", self.horizon_s, 0.01, 60.0, " s")?;
        let m = &self.matching;
        check("matching.iterations", m.iterations as f32, 0.0, 50.0, "")?;
        check("matching.max_shift_m", m.max_shift_m, 0.0, 10.0, " m")?;
        check("matching.max_turn_rad", m.max_turn_rad, 0.0, 3.2, " rad")?;
        check("matching.min_points", m.min_points as f32, 1.0, 360.0, "")?;
        check("matching.prior_shift", m.prior_shift, 1e-6, 1e9, "")?;
        check("matching.prior_turn", m.prior_turn, 1e-6, 1e12, "")?;
        check(
            "sample_step_s",
            self.sample_step_s,
            0.001,
            self.horizon_s,
            " s",
        )?;
        if self.horizon_s / self.sample_step_s > 1000.0 {
            return Err(ConfigError {
                field: "sample_step_s",
                message: format!(
                    "at most 1000 samples per trajectory, got {} s / {} s",
                    self.horizon_s, self.sample_step_s
                ),
            });
        }
        Ok(())
    }

    /// The grid's parameters, its polar sweep reaching `near_radius_m`.
    fn grid_params(&self, near_radius_m: f32) -> GridParams {
        GridParams {
            resolution_m: self.resolution_m,
            log_odds: self.log_odds,
            no_return_free_m: self.no_return_free_m,
            near_radius_m,
        }
    }

    fn label_params(&self) -> LabelParams {
        LabelParams {
            horizon_s: self.horizon_s,
            sample_step_s: self.sample_step_s,
            support_margin_m: self.support_margin_m,
            lattice_step_m: self.resolution_m * self.lattice_factor,
        }
    }
}

/// The sensor and robot checks of the scenario reader, so both accept the same values.
fn validate_lidar(l: &LidarParams) -> Result<(), ConfigError> {
    sim::limits::check_lidar(l).map_err(ConfigError::from_limit)
}

fn validate_robot(r: &RobotParams) -> Result<(), ConfigError> {
    sim::limits::check_robot(r).map_err(ConfigError::from_limit)
}

/// Whether a pose estimate can be mapped with.
pub fn pose_is_valid(p: Pose2) -> bool {
    p.x.is_finite()
        && p.y.is_finite()
        && p.theta.is_finite()
        && p.x.abs() <= MAX_COORD_M
        && p.y.abs() <= MAX_COORD_M
}

/// What one [`Slam::step`] produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlamOutput {
    /// Occupancy value of each action's Priority cells, in [0, 1] (index = action).
    pub priority: [f32; N_ACTIONS],
    /// Occupancy value of each action's Support cells, in [0, 1].
    pub support: [f32; N_ACTIONS],
    /// The pose estimate the values are for (theta wrapped into (-pi, pi]).
    pub pose: Pose2,
    /// Whether this step's scan was integrated; `false` when the pose estimate was rejected
    /// (non-finite or beyond [`MAX_COORD_M`]): then the grid is unchanged and `pose` and the
    /// values are those of the last accepted pose.
    pub mapped: bool,
}

impl SlamOutput {
    /// Copies the values into a `TrajectoryOccupancy` sample in place (the header is the
    /// caller's to stamp).
    pub fn write_into(&self, out: &mut TrajectoryOccupancy) {
        out.priority = self.priority;
        out.support = self.support;
    }
}

/// SLAM-lite: grid, labels and the current pose estimate.
#[derive(Debug, Clone)]
pub struct Slam {
    config: SlamConfig,
    lidar: LidarParams,
    robot: RobotParams,
    grid: ScrollingGrid,
    labels: TrajectoryLabels,
    lut: OccupancyLut,
    pose: Pose2,
    steps: u64,
    matcher: ScanMatcher,
    /// The odometry of the last mapped step (the next prediction adds the motion since).
    last_odometry: Option<Pose2>,
    /// Steps since the map was started whose match was accepted / tried.
    matches: (u64, u64),
}

impl Slam {
    /// Builds the grid (centred on `start`, all unknown) and the trajectory labels (the
    /// offline stage). All memory `step` needs is allocated here.
    pub fn new(
        config: SlamConfig,
        lidar: LidarParams,
        robot: RobotParams,
        start: Pose2,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        validate_lidar(&lidar)?;
        validate_robot(&robot)?;
        if !pose_is_valid(start) {
            return Err(ConfigError {
                field: "start",
                message: format!(
                    "must be finite and within {MAX_COORD_M} m of the origin, got {start:?}"
                ),
            });
        }
        let start = Pose2::new(start.x, start.y, wrap_angle(start.theta));
        let labels = TrajectoryLabels::new(&robot, &config.label_params());
        // the near part of a scan (`step_near`) covers every cell the labels read
        let grid = config.grid_params(labels.reach_m() + 2.0 * config.resolution_m);
        Ok(Self {
            grid: ScrollingGrid::new(grid, start.x, start.y),
            matcher: ScanMatcher::new(config.matching),
            last_odometry: None,
            matches: (0, 0),
            labels,
            lut: OccupancyLut::new(config.unknown_prior),
            config,
            lidar,
            robot,
            pose: start,
            steps: 0,
        })
    }

    /// One tick: predicts the pose from the motion `odometry` reports since the last step,
    /// corrects it against the map ([`matcher`], if [`SlamConfig::scan_matching`]),
    /// integrates `scan` there (scrolling the grid if the robot moved far enough) and
    /// evaluates the five trajectories at that pose. The first step after a reset takes the
    /// odometry as it is.
    ///
    /// Every range value is acceptable (see [`grid`] for what is skipped); a rejected
    /// odometry pose leaves the grid alone (see [`SlamOutput::mapped`]). Allocates nothing.
    pub fn step(&mut self, scan: &[f32; SCAN_BEAMS], odometry: Pose2) -> SlamOutput {
        let out = self.step_near(scan, odometry);
        self.finish_scan();
        out
    }

    /// [`Slam::step`] with the trajectory values first: integrates the hits and the part of
    /// every beam within the labels' reach (plus two cells), evaluates the trajectories (the
    /// same values `step` gives: they read only cells that are final by then) and leaves the
    /// rest of the scan for [`Slam::finish_scan`], so that a process can send the values on
    /// before the far cells are done. Call `finish_scan` before reading the grid; the next
    /// step finishes a pending scan itself. Allocates nothing.
    pub fn step_near(&mut self, scan: &[f32; SCAN_BEAMS], odometry: Pose2) -> SlamOutput {
        self.steps += 1;
        let mapped = pose_is_valid(odometry);
        if mapped {
            let odometry = Pose2::new(odometry.x, odometry.y, wrap_angle(odometry.theta));
            let predicted = match self.last_odometry {
                Some(last) if self.config.scan_matching => {
                    let mut p = compose(self.pose, relative(last, odometry));
                    // the map needs a scan or two before it can correct anything
                    if self.steps > MATCH_AFTER_STEPS {
                        self.grid.finish_scan(); // match against the whole of the last scan
                        self.matches.1 += 1;
                        let m = self.matcher.refine(&self.grid, scan, &self.lidar, p);
                        if m.accepted && pose_is_valid(m.pose) {
                            self.matches.0 += 1;
                            p = m.pose;
                        }
                    }
                    p
                }
                _ => odometry,
            };
            self.last_odometry = Some(odometry);
            self.pose = Pose2::new(predicted.x, predicted.y, wrap_angle(predicted.theta));
            self.grid.integrate_scan_near(scan, self.pose, &self.lidar);
        }
        SlamOutput {
            mapped,
            ..self.evaluate()
        }
    }

    /// Scan matches accepted and tried since the map was started (see [`matcher`]).
    pub fn matches(&self) -> (u64, u64) {
        self.matches
    }

    /// The rest of the scan [`Slam::step_near`] left: the free cells beyond the labels' reach.
    pub fn finish_scan(&mut self) {
        self.grid.finish_scan();
    }

    /// The trajectory values at the current pose, without a new scan.
    pub fn evaluate(&self) -> SlamOutput {
        let (priority, support) = self.labels.evaluate(&self.grid, &self.lut, self.pose);
        SlamOutput {
            priority,
            support,
            pose: self.pose,
            mapped: false,
        }
    }

    /// Exports the grid into a `OccupancyGrid` sample in place (geometry and cells; the header
    /// is the caller's to stamp). Allocates nothing.
    /// After [`Slam::step_near`], call [`Slam::finish_scan`] first.
    pub fn write_grid(&self, out: &mut OccupancyGrid) {
        self.grid.write_into(out);
    }

    /// Forgets the map and starts again at `start` (a new episode). An invalid `start` keeps
    /// the current pose. Allocates nothing.
    pub fn reset(&mut self, start: Pose2) {
        if pose_is_valid(start) {
            self.pose = Pose2::new(start.x, start.y, wrap_angle(start.theta));
        }
        self.grid.reset(self.pose.x, self.pose.y);
        self.steps = 0;
        self.last_odometry = None;
        self.matches = (0, 0);
    }

    ///
    /// Between [`Slam::step_near`] and [`Slam::finish_scan`] the cells beyond the labels'
    /// reach are not final.
    pub fn grid(&self) -> &ScrollingGrid {
        &self.grid
    }

    pub fn labels(&self) -> &TrajectoryLabels {
        &self.labels
    }

    /// The current pose estimate.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Steps since construction or the last reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn config(&self) -> &SlamConfig {
        &self.config
    }

    pub fn lidar(&self) -> &LidarParams {
        &self.lidar
    }

    pub fn robot(&self) -> &RobotParams {
        &self.robot
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::scenario::Scenario;
    use sim::world::World;

    fn corridor() -> Scenario {
        Scenario::from_toml_str(
            "corridor.toml",
            r#"
name = "corridor"
[world]
size = [8.0, 3.0]
[start]
position = [1.0, 1.5]
[goal]
position = [7.0, 1.5]
[[obstacle]]
center = [3.0, 1.5]
size = [0.4, 0.4]
[lidar]
noise_std = 0.0
"#,
        )
        .unwrap()
    }

    /// The corridor's world, a SLAM-lite for it, the first scan and SLAM's step on it.
    fn corridor_first_scan() -> (World, Slam, [f32; SCAN_BEAMS], SlamOutput) {
        let s = corridor();
        let world = World::new(&s, 3);
        let mut slam = slam_for(&s);
        let mut scan = [0.0; SCAN_BEAMS];
        world.scan(&mut scan);
        let first = slam.step(&scan, world.pose());
        (world, slam, scan, first)
    }

    fn slam_for(s: &Scenario) -> Slam {
        Slam::new(SlamConfig::default(), s.lidar, s.robot, s.start).unwrap()
    }

    /// Pose error at the end of a drive down the hallway with a 20 kg payload (wheel slip),
    /// SLAM-lite fed encoder odometry, with or without scan matching.
    fn hallway_payload_drift(scan_matching: bool) -> (f32, f32, (u64, u64)) {
        let s = Scenario::load("hallway-payload").unwrap();
        let mut world = World::new(&s, 4);
        let config = SlamConfig {
            scan_matching,
            ..SlamConfig::default()
        };
        let mut slam = Slam::new(config, s.lidar, s.robot, s.start).unwrap();
        let mut odometry = sim::kinematics::Odometry::new(s.start);
        let mut scan = [0.0; SCAN_BEAMS];
        // along the free lane above the box (y = 3.0), steered by the true pose
        for _ in 0..1200 {
            world.scan(&mut scan);
            let odo = odometry.update(&s.robot, world.encoder_ticks());
            slam.step(&scan, odo);
            let p = world.pose();
            let omega = (1.5 * (3.0 - p.y) - 2.0 * wrap_angle(p.theta)).clamp(-0.5, 0.5);
            let (left, right) = s.robot.wheel_speeds(0.15, omega);
            world.advance(sim::robot::WheelSpeeds { left, right });
        }
        let (truth, est) = (world.pose(), slam.pose());
        assert!(
            truth.x > 15.0 && !world.in_collision(),
            "the drive went wrong: {truth:?}"
        );
        let heading = wrap_angle(est.theta - truth.theta).abs();
        (
            (est.x - truth.x).hypot(est.y - truth.y),
            heading,
            slam.matches(),
        )
    }

    #[test]
    fn scan_matching_holds_the_pose_where_odometry_drifts() {
        let (odo_err, odo_turn, _) = hallway_payload_drift(false);
        let (err, turn, (accepted, tried)) = hallway_payload_drift(true);
        eprintln!(
            "odometry alone {odo_err} m {odo_turn} rad; matched {err} m {turn} rad, {accepted}/{tried}"
        );
        assert!(
            tried > 1000 && accepted * 10 >= tried * 9,
            "{accepted}/{tried} matches"
        );
        // The heading, which steers the robot into walls when it drifts, is held: the walls
        // fix it every tick. Along a corridor the scan sees little of the motion (pillars
        // and the box only), so the position still drifts, less than odometry alone.
        assert!(
            turn < 0.005 && odo_turn > 4.0 * turn,
            "heading {turn} vs {odo_turn} rad"
        );
        assert!(err < 0.8 * odo_err, "position {err} vs {odo_err} m");
    }

    #[test]
    fn values_first_then_the_far_cells_equals_one_whole_step() {
        // a drive through paper-case1 with people: scrolling, near obstacles, no-returns
        let s = Scenario::load("paper-case1").unwrap();
        let mut world = World::new(&s, 7);
        let (l, r) = s.robot.wheel_speeds(0.15, 0.2);
        let (mut whole, mut split) = (slam_for(&s), slam_for(&s));
        let near = split.grid().params().near_radius_m;
        assert!(near > 1.0 && near < 1.5, "{near}");
        let mut scan = [0.0; SCAN_BEAMS];
        for tick in 0..300 {
            world.scan(&mut scan);
            if tick % 7 == 0 {
                scan[tick % SCAN_BEAMS] = f32::NAN; // a skipped beam
            }
            whole.step(&scan, world.pose());
            assert!(!whole.grid().scan_pending());
            // the values read once the whole scan is in
            let after = whole.evaluate();
            let before = split.step_near(&scan, world.pose());
            assert_eq!(
                (before.priority, before.support, before.pose),
                (after.priority, after.support, after.pose),
                "tick {tick}: values before the far cells"
            );
            if tick % 3 == 0 {
                split.finish_scan(); // otherwise the next step finishes it
                assert!(!split.grid().scan_pending());
                assert_eq!(whole.grid().cells(), split.grid().cells(), "tick {tick}");
            }
            world.advance(sim::robot::WheelSpeeds { left: l, right: r });
        }
        split.finish_scan();
        assert_eq!(whole.grid().cells(), split.grid().cells());
        assert_eq!(whole.grid().origin_cell(), split.grid().origin_cell());
    }

    #[test]
    fn sim_world_scan_maps_walls_and_blocks() {
        let (world, mut slam, scan, first) = corridor_first_scan();
        // one scan: free cells are at -8 (0.40), which reads as no better than unknown (0.3)
        assert!(first.priority.iter().all(|&p| p == 0.3), "{first:?}");
        let mut out = first;
        for _ in 0..4 {
            out = slam.step(&scan, world.pose());
        }
        let g = slam.grid();
        // the block's near face x = 2.8, the walls' inner faces y = 0 and y = 3, x = 0: the
        // faces lie on cell edges, so a hit lands on either side of them
        let face = |x: f64, y: f64, dx: f64, dy: f64| {
            let v = |k: f64| g.log_odds_at(x + k * dx, y + k * dy).unwrap();
            v(-1.0).max(v(1.0))
        };
        assert!(face(2.8, 1.52, 0.01, 0.0) > 0);
        assert!(face(1.02, 3.0, 0.0, 0.01) > 0);
        assert!(face(1.02, 0.0, 0.0, 0.01) > 0);
        assert!(face(0.0, 1.52, 0.01, 0.0) > 0);
        // between: free; behind the block and outside the walls: unknown
        for x in [1.5, 2.0, 2.5, 2.7] {
            assert!(g.log_odds_at(x, 1.52).unwrap() < 0, "{x}");
        }
        assert_eq!(g.log_odds_at(3.1, 1.52), Some(0));
        assert_eq!(g.log_odds_at(1.0, 3.2), Some(0));
        assert_eq!(g.log_odds_at(1.0, -0.2), Some(0));
        // the block is 1.8 m ahead and the walls 1.5 m to the sides: every Priority and
        // Support region (at most 0.73 m beyond the trajectories) is seen free, 0.12 after
        // five scans
        assert!(out.priority.iter().all(|&p| p < 0.2), "{out:?}");
        assert!(out.support.iter().all(|&p| p < 0.2), "{out:?}");
    }

    #[test]
    fn approaching_a_block_raises_straight_priority_first() {
        let s = corridor();
        let mut slam = slam_for(&s);
        let mut world = World::new(&s, 3);
        let mut scan = [0.0; SCAN_BEAMS];
        let mut seen_blocked_at = None;
        let (l, r) = s.robot.wheel_speeds(0.15, 0.0);
        for tick in 0..80 {
            world.scan(&mut scan);
            let out = slam.step(&scan, world.pose());
            if out.priority[2] > 0.5 && seen_blocked_at.is_none() {
                seen_blocked_at = Some(world.pose().x);
                // the hard turns are still clear
                assert!(out.priority[0] < 0.5 && out.priority[4] < 0.5, "{out:?}");
            }
            world.advance(sim::robot::WheelSpeeds { left: l, right: r });
            if world.in_collision() {
                panic!("collided at tick {tick}");
            }
        }
        // the straight trajectory's front reaches x + 0.80; the block's face is at 2.8
        let x = seen_blocked_at.expect("straight action never blocked");
        assert!((x + 0.80 - 2.8).abs() < 0.1, "blocked at x = {x}");
    }

    #[test]
    fn rejected_poses_leave_the_map_alone() {
        let (_, mut slam, scan, first) = corridor_first_scan();
        let cells = *slam.grid().cells();
        for bad in [
            Pose2::new(f32::NAN, 1.0, 0.0),
            Pose2::new(1.0, f32::INFINITY, 0.0),
            Pose2::new(1.0, 1.0, f32::NEG_INFINITY),
            Pose2::new(1e6, 1.0, 0.0),
        ] {
            let out = slam.step(&[5.0; SCAN_BEAMS], bad);
            assert!(!out.mapped);
            assert_eq!(out.pose, first.pose);
            assert_eq!((out.priority, out.support), (first.priority, first.support));
        }
        assert!(cells == *slam.grid().cells());
        // theta is wrapped (and the scan matcher may turn it a little)
        let out = slam.step(&scan, Pose2::new(1.0, 1.5, 7.0));
        let turn = MatchParams::default().max_turn_rad + 1e-5;
        assert!(out.mapped && out.pose.theta.abs() <= std::f32::consts::PI);
        assert!((out.pose.theta - wrap_angle(7.0)).abs() <= turn, "{out:?}");
        slam.reset(Pose2::new(40.0, -3.0, 0.0));
        assert!(slam.grid().cells().iter().all(|&c| c == 0));
        assert_eq!(slam.grid().world_to_cell(40.0, -3.0), Some((128, 128)));
    }

    #[test]
    fn steps_are_deterministic() {
        let s = Scenario::load("paper-case1").unwrap();
        let run = || {
            let mut slam = slam_for(&s);
            let mut world = World::new(&s, 11);
            let mut scan = [0.0; SCAN_BEAMS];
            let mut outs = Vec::new();
            for k in 0..60 {
                world.scan(&mut scan);
                outs.push(slam.step(&scan, world.pose()));
                let turn = [0.0, 0.75, -0.75][k / 20];
                let (l, r) = s.robot.wheel_speeds(0.15, turn);
                world.advance(sim::robot::WheelSpeeds { left: l, right: r });
            }
            (outs, *slam.grid().cells())
        };
        let (a, ga) = run();
        let (b, gb) = run();
        assert_eq!(a, b);
        assert!(ga == gb);
    }

    #[test]
    fn invalid_settings_name_the_field() {
        let s = corridor();
        let bad = |c: SlamConfig| Slam::new(c, s.lidar, s.robot, s.start).unwrap_err().field;
        let d = SlamConfig::default();
        assert_eq!(
            bad(SlamConfig {
                resolution_m: 0.0,
                ..d
            }),
            "resolution_m"
        );
        assert_eq!(
            bad(SlamConfig {
                unknown_prior: f32::NAN,
                ..d
            }),
            "unknown_prior"
        );
        assert_eq!(
            bad(SlamConfig {
                log_odds: LogOdds {
                    min: 3,
                    ..d.log_odds
                },
                ..d
            }),
            "log_odds.min"
        );
        assert_eq!(
            bad(SlamConfig {
                sample_step_s: 1e-3,
                horizon_s: 30.0,
                ..d
            }),
            "sample_step_s"
        );
        let lidar = LidarParams {
            range_max: 0.1,
            ..s.lidar
        };
        let e = Slam::new(d, lidar, s.robot, s.start).unwrap_err();
        assert_eq!(e.field, "lidar.range_max");
        assert!(e.to_string().contains("lidar.range_max"), "{e}");
        let e = Slam::new(d, s.lidar, s.robot, Pose2::new(f32::NAN, 0.0, 0.0)).unwrap_err();
        assert_eq!(e.field, "start");
        // a coarse grid works too
        let coarse = Slam::new(
            SlamConfig {
                resolution_m: 0.1,
                lattice_factor: 1.0,
                ..d
            },
            s.lidar,
            s.robot,
            s.start,
        )
        .unwrap();
        assert!((coarse.labels().lattice_step_m() - 0.1).abs() < 1e-6);
    }
}

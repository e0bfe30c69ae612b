//! [`SlamNode`]: the `floe-slam` process's logic, one input sample at a time.
//!
//! - `scan`: kept (the last few, by origin stamp) until an odometry sample pairs with it.
//! - `episode`: a change of the episode id starts a fresh map at the next step.
//! - `odom`: one step. It pairs with the scan of the same origin stamp (lockstep: the scan
//!   of the same tick), or, when the LIDAR and the encoders run on clocks of their own, with
//!   the newest scan at or before the odometry's origin; with no such scan it waits for the
//!   next odometry. The step gives the `pose_estimate` and `trajectory_occupancy` samples as
//!   soon as the cells they read are final ([`Slam::step_near`]); then
//!   [`SlamNode::finish`] maps the far half of the scan and [`SlamNode::write_grid`] gives
//!   the `grid`, so the values go out before the grid.
//!
//! With sensors on clocks of their own (a LIDAR and a motor controller on a robot,
//! [`SlamNode::asynchronous`]) a step is caused by a scan instead: the node keeps the last
//! odometry samples by their stamps, and steps once per scan with the pose at the scan's
//! stamp, interpolated between the odometry just before and just after it. A scan waits for
//! the first odometry at or after its stamp (one encoder period at most, 33 ms at 30 Hz);
//! a newer scan replaces a waiting one (counted in [`SlamNode::skipped_scans`]). The step's
//! samples carry the scan's stamp as their origin.
//!
//! Nothing allocates per call.
//!
//! ```
//! use floe_slam::{Slam, SlamConfig, SlamNode};
//! use shared_types::{Header, LaserScan, OccupancyGrid, Pose2D};
//! use sim::{scenario::Scenario, world::World};
//!
//! let s = Scenario::load("paper-case1").unwrap();
//! let mut node = SlamNode::new(Slam::new(SlamConfig::default(), s.lidar, s.robot, s.start).unwrap());
//! let world = World::new(&s, 1);
//! let mut scan = LaserScan { header: Header::at(100), ..LaserScan::default() };
//! world.scan(&mut scan.ranges);
//! let odom = Pose2D { header: Header::caused_by(110, &scan.header), x: s.start.x.into(), y: s.start.y.into(), ..Pose2D::default() };
//!
//! assert!(node.on_odometry(&odom).is_none()); // no scan yet
//! node.on_scan(&scan);
//! let step = node.on_odometry(&odom).unwrap();
//! assert_eq!(step.occupancy.header.origin_stamp_ns, 100);
//! node.finish();
//! let mut grid = OccupancyGrid::new_boxed();
//! node.write_grid(&mut grid);
//! assert_eq!(grid.header.origin_stamp_ns, 100);
//! ```

use shared_types::pairing::OriginRing;
use shared_types::{
    EpisodeStatus, Header, LaserScan, OccupancyGrid, Pose2D, TrajectoryOccupancy, monotonic_ns,
};
use sim::geometry::Pose2;
use sim::lidar::SCAN_BEAMS;

use crate::Slam;

/// Scans kept for pairing: enough for an odometry sample a few scans late.
pub const SCANS_KEPT: usize = 4;

/// Odometry samples kept for interpolation (asynchronous sensors): half a second of a
/// 30 Hz motor controller.
pub const ODOMETRY_KEPT: usize = 16;

/// One odometry sample, as kept for interpolation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct OdomSample {
    pose: Pose2,
    v: f64,
    omega: f64,
}

/// What one step publishes first (the grid follows after [`SlamNode::finish`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlamStep {
    /// The `pose_estimate` sample (the odometry's twist, the corrected pose).
    pub pose_estimate: Pose2D,
    /// The `trajectory_occupancy` sample.
    pub occupancy: TrajectoryOccupancy,
    /// Whether the scan was mapped (see [`crate::SlamOutput::mapped`]).
    pub mapped: bool,
}

/// The SLAM process's state between samples.
#[derive(Debug, Clone)]
pub struct SlamNode {
    slam: Slam,
    scans: Box<OriginRing<[f32; SCAN_BEAMS], SCANS_KEPT>>,
    /// The newest episode id the `episode` samples carried.
    episode: Option<u32>,
    /// The episode the map is of.
    mapped_episode: Option<u32>,
    /// The header the last step's samples carry (the grid's too).
    last_header: Header,
    /// Asynchronous sensors: odometry by stamp, the scan waiting for its pose, skips.
    asynchronous: bool,
    odometry: OriginRing<OdomSample, ODOMETRY_KEPT>,
    waiting_scan: Option<u64>,
    skipped_scans: u64,
}

impl SlamNode {
    /// A node around a built [`Slam`] (building one is the costly part: clone this instead).
    pub fn new(slam: Slam) -> Self {
        Self {
            slam,
            scans: Box::new(OriginRing::new([f32::INFINITY; SCAN_BEAMS])),
            episode: None,
            mapped_episode: None,
            last_header: Header::default(),
            asynchronous: false,
            odometry: OriginRing::new(OdomSample::default()),
            waiting_scan: None,
            skipped_scans: 0,
        }
    }

    /// Sensors on clocks of their own: one step per scan, with the odometry pose
    /// interpolated at the scan's stamp (see the module doc).
    pub fn asynchronous(mut self) -> Self {
        self.asynchronous = true;
        self
    }

    /// Scans replaced by a newer one before odometry reached their stamp (asynchronous).
    pub fn skipped_scans(&self) -> u64 {
        self.skipped_scans
    }

    /// A `scan` sample: kept for the odometry that pairs with it. With asynchronous
    /// sensors it is the step's cause: the step comes as soon as odometry covers its stamp,
    /// here or at a later [`SlamNode::on_odometry`].
    pub fn on_scan(&mut self, scan: &LaserScan) -> Option<SlamStep> {
        let origin = scan.header.origin_stamp_ns;
        self.scans
            .push_with(origin, |r| r.copy_from_slice(&scan.ranges));
        if !self.asynchronous {
            return None;
        }
        if self.waiting_scan.replace(origin).is_some() {
            self.skipped_scans += 1;
        }
        self.step_waiting_scan()
    }

    /// An `episode` sample: a new episode id means a fresh map from the next step on.
    pub fn on_episode(&mut self, status: &EpisodeStatus) {
        self.episode = Some(status.episode);
    }

    /// An `odom` sample: one step with the scan it pairs with, or `None` if no scan at or
    /// before its origin is there (nothing changes then). A new episode restarts the map at
    /// this odometry pose first.
    ///
    /// With asynchronous sensors the sample is kept by its stamp, and the answer is the
    /// step of the scan that waited for it, if it covers that scan's stamp.
    pub fn on_odometry(&mut self, odom: &Pose2D) -> Option<SlamStep> {
        let pose = Pose2::new(odom.x as f32, odom.y as f32, odom.theta as f32);
        if self.asynchronous {
            let sample = OdomSample {
                pose,
                v: odom.v,
                omega: odom.omega,
            };
            self.odometry.push(odom.header.stamp_ns, sample);
            return self.step_waiting_scan();
        }
        let origin = odom.header.origin_stamp_ns;
        self.step(origin, pose, (odom.v, odom.omega), &odom.header)
    }

    /// The waiting scan's step, once odometry at or after its stamp is there.
    fn step_waiting_scan(&mut self) -> Option<SlamStep> {
        let stamp = self.waiting_scan?;
        let (t1, after) = self.odometry.entry_at_or_after(stamp)?;
        let after = *after;
        let odom = match self.odometry.entry_at_or_before(stamp) {
            Some((t0, before)) if t0 < t1 => {
                interpolate(before, &after, (stamp - t0) as f64 / (t1 - t0) as f64)
            }
            // the same stamp, or the scan older than every odometry kept
            _ => after,
        };
        self.waiting_scan = None;
        let cause = Header::at(stamp);
        self.step(stamp, odom.pose, (odom.v, odom.omega), &cause)
    }

    /// One step with the scan kept under `scan_origin` at `pose`; its samples are caused by
    /// `cause`.
    fn step(
        &mut self,
        scan_origin: u64,
        pose: Pose2,
        (v, omega): (f64, f64),
        cause: &Header,
    ) -> Option<SlamStep> {
        let scan = self.scans.at_or_before(scan_origin)?;
        if self.mapped_episode != self.episode {
            self.mapped_episode = self.episode;
            self.slam.reset(pose);
        }
        let out = self.slam.step_near(scan, pose);
        let header = Header::caused_by(monotonic_ns(), cause);
        self.last_header = header;
        let mut occupancy = TrajectoryOccupancy {
            header,
            ..TrajectoryOccupancy::default()
        };
        out.write_into(&mut occupancy);
        Some(SlamStep {
            pose_estimate: Pose2D {
                header,
                x: out.pose.x as f64,
                y: out.pose.y as f64,
                theta: out.pose.theta as f64,
                v,
                omega,
            },
            occupancy,
            mapped: out.mapped,
        })
    }

    /// The rest of the last step's scan (the far cells); call it before [`SlamNode::write_grid`].
    pub fn finish(&mut self) {
        self.slam.finish_scan();
    }

    /// The `grid` sample, written in place, with the last step's header.
    pub fn write_grid(&self, grid: &mut OccupancyGrid) {
        self.slam.write_grid(grid);
        grid.header = self.last_header;
    }

    /// SLAM-lite underneath.
    pub fn slam(&self) -> &Slam {
        &self.slam
    }
}

/// The odometry a fraction `f` in [0, 1] of the way from `a` to `b` (the heading along the
/// shorter way round).
fn interpolate(a: &OdomSample, b: &OdomSample, f: f64) -> OdomSample {
    let f32_ = f as f32;
    let dtheta = sim::geometry::wrap_angle(b.pose.theta - a.pose.theta);
    OdomSample {
        pose: Pose2::new(
            a.pose.x + (b.pose.x - a.pose.x) * f32_,
            a.pose.y + (b.pose.y - a.pose.y) * f32_,
            sim::geometry::wrap_angle(a.pose.theta + dtheta * f32_),
        ),
        v: a.v + (b.v - a.v) * f,
        omega: a.omega + (b.omega - a.omega) * f,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SlamConfig;
    use sim::scenario::Scenario;
    use sim::world::World;

    fn setup() -> (Scenario, World, SlamNode) {
        let s = Scenario::load("paper-case1").unwrap();
        let world = World::new(&s, 3);
        let node =
            SlamNode::new(Slam::new(SlamConfig::default(), s.lidar, s.robot, s.start).unwrap());
        (s, world, node)
    }

    fn scan_at(world: &World, origin: u64, shift: f32) -> LaserScan {
        let mut scan = LaserScan {
            header: Header::at(origin),
            ..LaserScan::default()
        };
        world.scan(&mut scan.ranges);
        for r in &mut scan.ranges {
            *r += shift;
        }
        scan
    }

    fn odom_at(origin: u64, p: Pose2) -> Pose2D {
        Pose2D {
            header: Header::at(origin),
            x: p.x as f64,
            y: p.y as f64,
            theta: p.theta as f64,
            v: 0.1,
            omega: 0.2,
        }
    }

    /// The same steps on a bare `Slam`, for comparison.
    fn reference(s: &Scenario, steps: &[(&LaserScan, Pose2)]) -> Vec<crate::SlamOutput> {
        let mut slam = Slam::new(SlamConfig::default(), s.lidar, s.robot, s.start).unwrap();
        steps
            .iter()
            .map(|(scan, p)| slam.step(&scan.ranges, *p))
            .collect()
    }

    #[test]
    fn odometry_pairs_with_the_scan_of_its_origin_out_of_order() {
        let (s, world, mut node) = setup();
        let p = s.start;
        let scans: Vec<LaserScan> = (0..3)
            .map(|k| scan_at(&world, 100 + k, k as f32 * 0.01))
            .collect();
        // all three scans first, then the odometry of the middle one, then the first
        for scan in &scans {
            node.on_scan(scan);
        }
        let a = node.on_odometry(&odom_at(101, p)).unwrap();
        node.finish();
        let b = node.on_odometry(&odom_at(100, p)).unwrap();
        let want = reference(&s, &[(&scans[1], p), (&scans[0], p)]);
        assert_eq!(a.occupancy.priority, want[0].priority);
        assert_eq!(b.occupancy.support, want[1].support);
        assert_eq!(b.pose_estimate.x, want[1].pose.x as f64);
        assert_eq!((b.pose_estimate.v, b.pose_estimate.omega), (0.1, 0.2));
        assert_eq!(b.occupancy.header.origin_stamp_ns, 100);
    }

    #[test]
    fn odometry_faster_than_the_scans_uses_the_newest_scan_before_it() {
        let (s, world, mut node) = setup();
        let p = s.start;
        let scan = scan_at(&world, 100, 0.0);
        // odometry older than every scan: nothing to pair with yet
        node.on_scan(&scan);
        assert!(node.on_odometry(&odom_at(90, p)).is_none());
        assert_eq!(node.slam().steps(), 0);
        // three odometry samples between two scans all use the first
        let steps: Vec<SlamStep> = (0..3)
            .map(|k| node.on_odometry(&odom_at(105 + k, p)).unwrap())
            .collect();
        let want = reference(&s, &[(&scan, p), (&scan, p), (&scan, p)]);
        for (got, want) in steps.iter().zip(&want) {
            assert_eq!(got.occupancy.priority, want.priority);
        }
        let later = scan_at(&world, 200, 0.02);
        node.on_scan(&later);
        let next = node.on_odometry(&odom_at(210, p)).unwrap();
        let want = reference(&s, &[(&scan, p), (&scan, p), (&scan, p), (&later, p)]);
        assert_eq!(next.occupancy.support, want[3].support);
    }

    #[test]
    fn a_new_episode_id_restarts_the_map_at_the_next_odometry() {
        let (s, world, mut node) = setup();
        let status = |episode| EpisodeStatus {
            episode,
            ..EpisodeStatus::default()
        };
        node.on_episode(&status(0));
        for k in 0..4 {
            node.on_scan(&scan_at(&world, 100 + k, 0.0));
            node.on_odometry(&odom_at(100 + k, s.start)).unwrap();
        }
        assert_eq!(node.slam().steps(), 4);
        node.on_episode(&status(0)); // the same episode: nothing happens
        node.on_scan(&scan_at(&world, 104, 0.0));
        node.on_odometry(&odom_at(104, s.start)).unwrap();
        assert_eq!(node.slam().steps(), 5);
        node.on_episode(&status(1));
        assert_eq!(node.slam().steps(), 5); // only at the next step
        let elsewhere = Pose2::new(s.start.x + 1.0, s.start.y, 0.0);
        node.on_scan(&scan_at(&world, 105, 0.0));
        let step = node.on_odometry(&odom_at(105, elsewhere)).unwrap();
        assert_eq!(node.slam().steps(), 1);
        assert_eq!(step.pose_estimate.x, elsewhere.x as f64);
    }

    #[test]
    fn asynchronous_sensors_step_once_per_scan_at_the_interpolated_pose() {
        let (s, world, node) = setup();
        let mut node = node.asynchronous();
        let at = |stamp: u64, x: f32, theta: f32| Pose2D {
            header: Header::at(stamp),
            x: x as f64,
            y: s.start.y as f64,
            theta: theta as f64,
            v: 0.1,
            omega: 0.0,
        };
        let x0 = s.start.x;
        // odometry at 1000 and 1300 ns, a scan stamped 1100 between them
        assert!(
            node.on_odometry(&at(1000, x0, 0.0)).is_none(),
            "no scan yet"
        );
        let scan = scan_at(&world, 1100, 0.0);
        let early = scan_at(&world, 1050, 0.0);
        assert!(node.on_scan(&early).is_none(), "no odometry after it yet");
        assert!(node.on_scan(&scan).is_none());
        assert_eq!(
            node.skipped_scans(),
            1,
            "the newer scan replaced the waiting one"
        );
        let step = node.on_odometry(&at(1300, x0 + 0.3, 0.3)).unwrap();
        let want_pose = Pose2::new(x0 + 0.1, s.start.y, 0.1);
        let want = reference(&s, &[(&scan, want_pose)]);
        assert_eq!(step.occupancy.priority, want[0].priority);
        assert_eq!(step.occupancy.header.origin_stamp_ns, 1100);
        assert_eq!(node.slam().steps(), 1);
        // more odometry without a new scan: no step
        assert!(node.on_odometry(&at(1400, x0 + 0.4, 0.3)).is_none());
        // a scan whose stamp odometry already covers steps at once
        let covered = scan_at(&world, 1350, 0.01);
        let step = node.on_scan(&covered).unwrap();
        let want_pose = Pose2::new(x0 + 0.35, s.start.y, 0.3);
        let want = reference(
            &s,
            &[
                (&scan, Pose2::new(x0 + 0.1, s.start.y, 0.1)),
                (&covered, want_pose),
            ],
        );
        assert_eq!(step.occupancy.support, want[1].support);
        assert_eq!(node.slam().steps(), 2);
    }
}

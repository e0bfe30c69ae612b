//! [`Feed`]: taps on the grid, the robot's pose, the trajectory occupancy, the goal and the
//! action, merged into a [`Snapshot`] as their newest samples arrive.
//!
//! A pose (or occupancy, goal, action) that arrives before the first grid is kept in
//! [`Pending`] and goes into the snapshot once the grid is there.
//!
//! ```
//! use floe_map::Snapshot;
//! use floe_map::feed::Pending;
//! use shared_types::{OccupancyGrid, Pose2D};
//! let pending = Pending { pose: Some(Pose2D { x: 1.0, ..Pose2D::default() }), ..Pending::default() };
//! let mut snap = Snapshot::new(OccupancyGrid::new_boxed());
//! pending.fill(&mut snap);
//! assert_eq!(snap.pose.map(|p| p.x), Some(1.0));
//! ```

use std::time::{Duration, Instant};

use floe_runtime::Shutdown;
use shared_types::{
    Action, FloeNode, Goal, Namespace, OccupancyGrid, Pose2D, ServicePath, Subscriber, Topic,
    TopicSample, TrajectoryOccupancy,
};

use crate::Snapshot;
use crate::error::MapError;

/// The newest samples of everything but the grid.
#[derive(Debug, Default, Clone, Copy)]
pub struct Pending {
    /// The robot's pose.
    pub pose: Option<Pose2D>,
    /// The trajectory occupancy.
    pub occupancy: Option<TrajectoryOccupancy>,
    /// The goal.
    pub goal: Option<Goal>,
    /// The last action.
    pub action: Option<Action>,
}

impl Pending {
    /// Puts what arrived into `s`, keeping what `s` has where nothing did.
    pub fn fill(&self, s: &mut Snapshot) {
        s.pose = self.pose.or(s.pose);
        s.occupancy = self.occupancy.or(s.occupancy);
        s.goal = self.goal.or(s.goal);
        s.action = self.action.or(s.action);
    }
}

/// The taps of `floe map`.
pub struct Feed {
    grid: Subscriber<OccupancyGrid>,
    pose: Subscriber<Pose2D>,
    occupancy: Subscriber<TrajectoryOccupancy>,
    goal: Subscriber<Goal>,
    action: Subscriber<Action>,
    pending: Pending,
}

fn open<T: TopicSample>(
    node: &FloeNode,
    ns: Namespace,
    topic: Topic,
) -> Result<Subscriber<T>, MapError> {
    Ok(node.subscriber_at::<T>(ServicePath { ns, topic })?)
}

/// Whether the wait for the first snapshot is over: everything arrived, or at least the
/// pose and `elapsed` is past two seconds.
pub fn wait_is_over(snap: Option<&Snapshot>, elapsed: Duration) -> bool {
    let complete = snap.is_some_and(|s| {
        s.pose.is_some() && s.occupancy.is_some() && s.goal.is_some() && s.action.is_some()
    });
    let usable = snap.is_some_and(|s| s.pose.is_some());
    complete || (usable && elapsed > Duration::from_secs(2))
}

impl Feed {
    /// Taps the topics of `ns`, the pose on `pose_topic`.
    pub fn open(node: &FloeNode, ns: Namespace, pose_topic: Topic) -> Result<Self, MapError> {
        Ok(Self {
            grid: open(node, ns, Topic::Grid)?,
            pose: open(node, ns, pose_topic)?,
            occupancy: open(node, ns, Topic::TrajectoryOccupancy)?,
            goal: open(node, ns, Topic::Goal)?,
            action: open(node, ns, Topic::Action)?,
            pending: Pending::default(),
        })
    }

    fn take_rest(&mut self) -> Result<(), MapError> {
        if let Some(p) = self.pose.latest()? {
            self.pending.pose = Some(*p);
        }
        if let Some(o) = self.occupancy.latest()? {
            self.pending.occupancy = Some(*o);
        }
        if let Some(g) = self.goal.latest()? {
            self.pending.goal = Some(*g);
        }
        if let Some(a) = self.action.latest()? {
            self.pending.action = Some(*a);
        }
        Ok(())
    }

    /// Takes the newest sample of every topic into `snap`, which the first grid creates.
    pub fn update(&mut self, snap: &mut Option<Snapshot>) -> Result<(), MapError> {
        if let Some(g) = self.grid.latest()? {
            match snap {
                Some(s) => *s.grid = *g,
                None => {
                    let mut b = OccupancyGrid::new_boxed();
                    *b = *g;
                    *snap = Some(Snapshot::new(b));
                }
            }
        }
        self.take_rest()?;
        if let Some(s) = snap {
            self.pending.fill(s);
        }
        Ok(())
    }

    /// Takes the newest sample of every topic into `snap`.
    pub fn refresh(&mut self, snap: &mut Snapshot) -> Result<(), MapError> {
        if let Some(g) = self.grid.latest()? {
            *snap.grid = *g;
        }
        self.take_rest()?;
        self.pending.fill(snap);
        Ok(())
    }

    /// Waits up to `timeout` for a grid and a pose (and, briefly, the rest); `None` on
    /// Ctrl-C. Past the timeout a grid alone will do.
    pub fn wait(
        &mut self,
        ns: Namespace,
        timeout_s: f64,
        shutdown: &Shutdown,
    ) -> Result<Option<Snapshot>, MapError> {
        let mut snap: Option<Snapshot> = None;
        let start = Instant::now();
        let deadline = start + Duration::from_secs_f64(timeout_s);
        loop {
            self.update(&mut snap)?;
            if wait_is_over(snap.as_ref(), start.elapsed()) {
                return Ok(snap);
            }
            if shutdown.requested() {
                return Ok(None);
            }
            if Instant::now() >= deadline {
                return match snap {
                    Some(s) => Ok(Some(s)),
                    None => Err(MapError::NoGrid { ns, timeout_s }),
                };
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pending_fills_only_what_arrived() {
        let mut snap = Snapshot::new(OccupancyGrid::new_boxed());
        snap.goal = Some(Goal {
            x: 2.0,
            ..Goal::default()
        });
        let pending = Pending {
            action: Some(Action {
                index: 3,
                ..Action::default()
            }),
            ..Pending::default()
        };
        pending.fill(&mut snap);
        assert_eq!(snap.goal.map(|g| g.x), Some(2.0));
        assert_eq!(snap.action.map(|a| a.index), Some(3));
        assert!(snap.pose.is_none());
    }

    #[test]
    fn the_wait_needs_a_pose() {
        let long = Duration::from_secs(3);
        assert!(!wait_is_over(None, long));
        let mut snap = Snapshot::new(OccupancyGrid::new_boxed());
        assert!(!wait_is_over(Some(&snap), long));
        snap.pose = Some(Pose2D::default());
        assert!(!wait_is_over(Some(&snap), Duration::from_secs(1)));
        assert!(wait_is_over(Some(&snap), long));
        snap.occupancy = Some(TrajectoryOccupancy::default());
        snap.goal = Some(Goal::default());
        snap.action = Some(Action::default());
        assert!(wait_is_over(Some(&snap), Duration::ZERO));
    }
}

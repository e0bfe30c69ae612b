//! [`SimPublishers`]: the publishers of a tick's samples, as the [`TickSink`] a
//! [`SimNode`](crate::SimNode) writes into (each sample filled in place in its loan).
//!
//! ```no_run
//! use shared_types::{FloeNode, Namespace};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let node = FloeNode::builder("floe-sim").namespace(Namespace::new("demo")?).create()?;
//! let publishers = floe_sim::SimPublishers::open(&node)?;
//! assert_eq!(publishers.sent(), 0);
//! # Ok(())
//! # }
//! ```

use shared_types::{
    EpisodeStatus, FloeNode, Goal, LaserScan, OpenError, Pose2D, Publisher, SendError, Topic,
    WheelTicks,
};

use crate::TickSink;

/// `scan`, `episode`, `goal`, `ground_truth` and `wheel_ticks`.
#[derive(Debug)]
pub struct SimPublishers {
    scan: Publisher<LaserScan>,
    episode: Publisher<EpisodeStatus>,
    goal: Publisher<Goal>,
    truth: Publisher<Pose2D>,
    ticks: Publisher<WheelTicks>,
}

impl SimPublishers {
    /// Opens the five publishers on `node`.
    pub fn open(node: &FloeNode) -> Result<Self, OpenError> {
        Ok(Self {
            scan: node.publisher::<LaserScan>()?,
            episode: node.publisher::<EpisodeStatus>()?,
            goal: node.publisher::<Goal>()?,
            truth: node.publisher_on::<Pose2D>(Topic::GroundTruth)?,
            ticks: node.publisher::<WheelTicks>()?,
        })
    }

    /// Samples published so far, all five topics.
    pub fn sent(&self) -> u64 {
        self.scan.sent()
            + self.ticks.sent()
            + self.truth.sent()
            + self.episode.sent()
            + self.goal.sent()
    }
}

impl TickSink for SimPublishers {
    type Error = SendError;
    fn scan(&mut self, w: impl FnOnce(&mut LaserScan)) -> Result<(), SendError> {
        self.scan.publish_with(w).map(drop)
    }
    fn episode(&mut self, w: impl FnOnce(&mut EpisodeStatus)) -> Result<(), SendError> {
        self.episode.publish_with(w).map(drop)
    }
    fn goal(&mut self, w: impl FnOnce(&mut Goal)) -> Result<(), SendError> {
        self.goal.publish_with(w).map(drop)
    }
    fn ground_truth(&mut self, w: impl FnOnce(&mut Pose2D)) -> Result<(), SendError> {
        self.truth.publish_with(w).map(drop)
    }
    fn wheel_ticks(&mut self, w: impl FnOnce(&mut WheelTicks)) -> Result<(), SendError> {
        self.ticks.publish_with(w).map(drop)
    }
}

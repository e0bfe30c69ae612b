//! [`SimPublishers`]: the publishers of a tick's samples, as the [`TickSink`] a
//! [`SimNode`] writes into (each sample filled in place in its loan), and
//! [`SimInputs`]: the wheel commands it waits for.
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

use std::time::Instant;

use shared_types::{
    EpisodeStatus, FloeNode, Goal, LaserScan, OpenError, People, Pose2D, Publisher, ReceiveError,
    SendError, Subscriber, Topic, WaitError, WaitMode, Waiter, WheelCommand, WheelTicks,
    monotonic_ns,
};
use sim::robot::WheelSpeeds;

use crate::{ClockStep, SimNode, TickSink};

/// Why [`SimInputs::next_wheels`] gave up.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error(transparent)]
    Receive(#[from] ReceiveError),
    #[error(transparent)]
    Wait(#[from] WaitError),
    #[error(
        "lockstep stalled: no wheel command for tick {tick} within {seconds} s (is floe-drive running, and floe-policy?)"
    )]
    Stalled { tick: u64, seconds: f64 },
}

/// `wheel_cmd`: the subscriber and the event the simulator sleeps on.
#[derive(Debug)]
pub struct SimInputs {
    cmds: Subscriber<WheelCommand>,
    waiter: Waiter,
}

impl SimInputs {
    /// Opens the subscriber and its listener on `node`.
    pub fn open(node: &FloeNode, mode: WaitMode) -> Result<Self, OpenError> {
        Ok(Self {
            cmds: node.subscriber::<WheelCommand>()?,
            waiter: Waiter::new(node.listener::<WheelCommand>()?, mode),
        })
    }

    /// Hands every wheel command that arrived to `sim` until its clock says to apply one;
    /// `None` once `stop()` says to shut down.
    pub fn next_wheels(
        &self,
        sim: &mut SimNode,
        stop: impl Fn() -> bool,
    ) -> Result<Option<WheelSpeeds>, InputError> {
        loop {
            while let Some(c) = self.cmds.receive()? {
                sim.on_wheel_command(&c, monotonic_ns());
            }
            if stop() {
                return Ok(None);
            }
            match sim.poll(Instant::now()) {
                ClockStep::Apply(wheels) => return Ok(Some(wheels)),
                ClockStep::Wait(d) => self.waiter.wait(d)?,
                ClockStep::Stalled { tick, seconds } => {
                    return Err(InputError::Stalled { tick, seconds });
                }
            }
        }
    }

    /// Wheel commands lost to a full queue.
    pub fn missed(&self) -> u64 {
        self.cmds.missed()
    }
}

/// `scan`, `episode`, `goal`, `ground_truth`, `wheel_ticks` and `people`.
#[derive(Debug)]
pub struct SimPublishers {
    scan: Publisher<LaserScan>,
    episode: Publisher<EpisodeStatus>,
    goal: Publisher<Goal>,
    truth: Publisher<Pose2D>,
    ticks: Publisher<WheelTicks>,
    people: Publisher<People>,
}

impl SimPublishers {
    /// Opens the six publishers on `node`.
    pub fn open(node: &FloeNode) -> Result<Self, OpenError> {
        Ok(Self {
            scan: node.publisher::<LaserScan>()?,
            episode: node.publisher::<EpisodeStatus>()?,
            goal: node.publisher::<Goal>()?,
            truth: node.publisher_on::<Pose2D>(Topic::GroundTruth)?,
            ticks: node.publisher::<WheelTicks>()?,
            people: node.publisher::<People>()?,
        })
    }

    /// Samples published so far, all six topics.
    pub fn sent(&self) -> u64 {
        self.scan.sent()
            + self.ticks.sent()
            + self.truth.sent()
            + self.episode.sent()
            + self.goal.sent()
            + self.people.sent()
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
    fn people(&mut self, w: impl FnOnce(&mut People)) -> Result<(), SendError> {
        self.people.publish_with(w).map(drop)
    }
}

//! Waiting for the peers before tick 0: the simulator starts once floe-drive, floe-slam and
//! floe-policy have opened their publishers, so the first tick's samples are not lost.
//!
//! ```no_run
//! use std::time::Duration;
//! use shared_types::{FloeNode, Namespace};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let node = FloeNode::builder("floe-sim").namespace(Namespace::new("demo")?).create()?;
//! match floe_sim::ready::wait_for_peers(&node, Duration::from_secs(30), || false)? {
//!     true => println!("all peers are there"),
//!     false => println!("asked to stop while waiting"),
//! }
//! # Ok(())
//! # }
//! ```

use std::time::{Duration, Instant};

use shared_types::{FloeNode, Topic};

/// Which peer publishes each topic the sim waits for before its first tick.
pub const PEERS: [(Topic, &str); 4] = [
    (Topic::WheelCommand, "floe-drive (wheel_cmd)"),
    (Topic::Odom, "floe-drive (odom)"),
    (
        Topic::TrajectoryOccupancy,
        "floe-slam (trajectory_occupancy)",
    ),
    (Topic::Action, "floe-policy (action)"),
];

/// No publisher appeared on some of the [`PEERS`]' topics in time.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "gave up waiting for {} (no publisher appeared); start them, or pass --no-wait-ready",
    .missing.join(", ")
)]
pub struct NotReady {
    pub missing: Vec<&'static str>,
}

/// Waits until every peer topic has a publisher (`Ok(true)`), `stop()` says to give up
/// (`Ok(false)`), or `timeout` passes (`Err`). Says once on stderr what it waits for, after
/// half a second.
pub fn wait_for_peers(
    node: &FloeNode,
    timeout: Duration,
    stop: impl Fn() -> bool,
) -> Result<bool, NotReady> {
    let start = Instant::now();
    let mut announced = false;
    loop {
        let missing: Vec<&'static str> = PEERS
            .iter()
            .filter(|(t, _)| node.port_counts(*t).is_none_or(|c| c.publishers == 0))
            .map(|(_, who)| *who)
            .collect();
        if missing.is_empty() {
            return Ok(true);
        }
        if stop() {
            return Ok(false);
        }
        if start.elapsed() > timeout {
            return Err(NotReady { missing });
        }
        if !announced && start.elapsed() > Duration::from_millis(500) {
            eprintln!("floe-sim: waiting for {}", missing.join(", "));
            announced = true;
        }
        // Discovery has no event to wait on: poll it, slowly (this is before tick 0).
        std::thread::sleep(Duration::from_millis(20));
    }
}

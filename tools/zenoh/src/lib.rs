//! # floe-zenoh: floe across machines
//!
//! floe's topics live in one machine's shared memory. `floe bridge` (this crate's binary,
//! `floe-zenoh bridge`) carries a namespace's topics to [Zenoh](https://zenoh.io) and the
//! commands back, so that a laptop sees and steers robots over the network; the tools take
//! `--zenoh ENDPOINT` to read a robot through its bridge (`floe topic list / echo / hz`,
//! `floe record`) and to command it (`floe goal`, `floe estop`).
//!
//! - [`key`]: keys `floe/<ns>/<topic>`, payloads in floe's fixed layout, the type name in
//!   the encoding;
//! - [`check`]: what a bridge takes in, checked (type, version, size, values, rate);
//! - [`rate`]: per-topic export rates for slow links;
//! - [`session`]: Zenoh's configuration from the command line;
//! - [`bridge`]: the bridge (export, import, mirror);
//! - [`remote`]: the tools' side (remote taps, listings, commands).
//!
//! Zenoh and its tokio are linked into this crate only: the on-robot processes and the
//! local tools never carry them (a tool given `--zenoh` hands its command line over to
//! `floe-zenoh`).
//!
//! ```no_run
//! use floe_zenoh::session::{BridgeZenoh, open};
//! use floe_zenoh::remote::list_bridges;
//! use std::time::Duration;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // what `floe topic list --zenoh tcp/robot:7447` does
//! let tools = floe_zenoh::session::ToolZenoh { zenoh: vec!["tcp/robot:7447".into()], ..Default::default() };
//! let session = open(tools.config()?)?;
//! for bridge in list_bridges(&session, Duration::from_secs(2)).map_err(|e| e.to_string())? {
//!     println!("{} on {}: {} topics", bridge.namespace, bridge.host, bridge.topics.len());
//! }
//! # let _ = BridgeZenoh::default();
//! # Ok(())
//! # }
//! ```

#[cfg(target_endian = "big")]
compile_error!("floe's wire layout is little-endian: the bridge runs on little-endian hosts only");

pub mod bridge;
pub mod check;
pub mod key;
pub mod layout;
pub mod rate;
pub mod remote;
pub mod session;

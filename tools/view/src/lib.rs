//! # floe-view: the running robot in Foxglove
//!
//! `floe view` serves every topic of a namespace live to Foxglove (the desktop app or the web
//! app) through the Foxglove SDK's WebSocket server: in Foxglove, *Open connection* ->
//! *Foxglove WebSocket* -> `ws://localhost:8765`. The messages are the ones `floe record`
//! writes ([`floe_bag::convert`]): the scan as `foxglove.LaserScan`, the grid as
//! `foxglove.Grid`, poses and the goal as `foxglove.PoseInFrame`, the frames `map` -> `odom`
//! -> `base_link` -> `laser` on `/tf`, the robot, the goal region and the five candidate
//! trajectories on `/scene` (`foxglove.SceneUpdate`), and every other topic as plain JSON
//! with its JSON Schema. Times are wall-clock.
//!
//! With `--allow-publish`, a client may publish a goal (the 3D panel's "Publish pose", the
//! Publish panel): it is checked ([`goal`]) and becomes the stack's `goal` topic, as
//! `floe goal X Y` would send it.
//!
//! ```
//! use floe_view::goal::{GOAL_TOPICS, parse_goal};
//! use floe_view::view::ws_url;
//!
//! assert!(GOAL_TOPICS.contains(&"/move_base_simple/goal"));
//! assert!(parse_goal("/goal", "json", br#"{"x": 1.5, "y": -2}"#).is_ok());
//! assert_eq!(ws_url("127.0.0.1", 8765), "ws://127.0.0.1:8765");
//! ```

pub mod goal;
pub mod view;

pub use view::{ViewError, ViewOptions, ViewReport, run};

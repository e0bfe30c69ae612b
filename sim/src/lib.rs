//! # sim: the floe world as a library
//!
//! Pure and deterministic: a seed fixes everything random in an episode (people's
//! phases, LIDAR noise, wheel slip). No IPC here; `floe-sim` (the process) and the
//! trainer both use this crate, so the physics lives in one place.
//!
//! - [`scenario`]: TOML scenario files and the built-ins ([`builtin`]); [`random_world`];
//!   [`catalog`]: `Scenario::load` by name, `random:SEED` or path.
//! - [`rng`]: the one family of random numbers (SplitMix64, PCG) and its pinned streams.
//! - [`geometry`], [`collision`]: plain math types and exact footprint tests (parry2d).
//! - [`robot`], [`kinematics`]: the paper's robot, wheel limits, differential drive, odometry.
//! - [`lidar`], [`world`], [`people`]: ray-cast 360-beam scans, walking people, the world.
//! - [`observation`], [`reward`], [`episode`], [`env`](mod@env): what a policy sees and is paid, and the `Env`.
//! - [`path`]: the shortest feasible path, the reference for path efficiency.
//!
//! ```
//! use sim::{env::Env, scenario::Scenario};
//! let mut env = Env::new(Scenario::load("paper-case1").unwrap());
//! let obs = env.reset(1);
//! let step = env.step(2);
//! assert_eq!(obs.len(), step.obs.len());
//! ```

pub mod builtin;
pub mod catalog;
pub mod collision;
pub mod env;
pub mod episode;
pub mod geometry;
pub mod kinematics;
pub mod lidar;
pub mod limits;
pub mod noise;
pub mod observation;
pub mod path;
pub mod people;
pub mod random_world;
pub mod reward;
pub mod rng;
pub mod robot;
pub mod scenario;
pub mod trajectory;
pub mod world;

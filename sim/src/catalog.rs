//! Where a scenario comes from: [`Scenario::load`] resolves a built-in name
//! ([`crate::builtin`]), `random` / `random:SEED` ([`crate::random_world`]) or a file path
//! ([`Scenario::from_file`]).
//!
//! It sits above the scenario format and the generator (the generator builds
//! [`Scenario`]s, so the format cannot depend on it).
//!
//! ```
//! use sim::scenario::Scenario;
//! assert_eq!(Scenario::load("paper-case1").unwrap().name, "paper-case1");
//! assert_eq!(Scenario::load("random:9").unwrap(), sim::random_world::generate(9));
//! assert!(Scenario::load("random:x").is_err());
//! ```

use crate::scenario::{Scenario, ScenarioError};

impl Scenario {
    /// A built-in scenario by name, `random:SEED` for a generated world, or else a file path.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        if let Some(text) = crate::builtin::toml(name_or_path) {
            return Self::from_toml_str(name_or_path, text);
        }
        if name_or_path == "random" {
            // A representative generated world: processes that only need the robot's and
            // sensor's parameters take them from it (they are the same in every random world).
            return Ok(crate::random_world::generate(0));
        }
        if let Some(seed) = name_or_path.strip_prefix("random:") {
            let seed: u64 = seed.parse().map_err(|_| {
                ScenarioError::plain(
                    name_or_path,
                    "expected random:SEED with a whole-number seed",
                )
            })?;
            return Ok(crate::random_world::generate(seed));
        }
        let path = std::path::Path::new(name_or_path);
        if path.exists() || name_or_path.ends_with(".toml") || name_or_path.contains('/') {
            return Self::from_file(path);
        }
        Err(ScenarioError::plain(
            name_or_path,
            format!(
                "no such scenario: not a built-in ({}), not random:SEED, and no such file",
                crate::builtin::names().join(", ")
            ),
        ))
    }
}

//! The episode summary: the JSON line `floe-sim` prints on stdout when an episode ends, and
//! the one way to read it back.
//!
//! Reading is strict: a missing field, an unknown field or an unknown outcome is an error
//! that names it, never a NaN or a zero standing in for a value.
//!
//! ```
//! use floe_sim::{EpisodeSummary, LatencySummary};
//! use sim::episode::Outcome;
//! let s = EpisodeSummary {
//!     scenario: "paper-case1".into(),
//!     episode: 0,
//!     seed: 7,
//!     outcome: Outcome::Goal,
//!     path_length_m: 15.25,
//!     sim_time_s: 110.3,
//!     ticks: 1103,
//!     min_clearance_m: 0.31,
//!     final_distance_to_goal_m: 0.2,
//!     e2e_latency_us: LatencySummary { p50: 80.0, p99: 150.0, max: 900.0 },
//!     e2e_samples: 1102,
//! };
//! let line = s.to_json_line();
//! assert!(line.contains(r#""outcome":"goal""#));
//! assert_eq!(EpisodeSummary::from_json_line(&line).unwrap(), s);
//! assert!(EpisodeSummary::from_json_line(r#"{"outcome":"goal"}"#).is_err());
//! ```

use serde::{Deserialize, Serialize};
use sim::episode::Outcome;

use crate::LatencySummary;

/// The JSON line `floe-sim` prints when an episode ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeSummary {
    pub scenario: String,
    pub episode: u32,
    pub seed: u64,
    /// `"goal"`, `"collision"`, `"timeout"` or `"running"` (a run cut short).
    #[serde(with = "outcome_name")]
    pub outcome: Outcome,
    pub path_length_m: f64,
    pub sim_time_s: f64,
    pub ticks: u64,
    pub min_clearance_m: f64,
    pub final_distance_to_goal_m: f64,
    pub e2e_latency_us: LatencySummary,
    /// Wheel commands whose latency was measured.
    pub e2e_samples: u64,
}

/// A line that is not an episode summary.
#[derive(Debug, thiserror::Error)]
#[error("not a floe-sim episode summary ({cause}): {line}")]
pub struct SummaryError {
    /// The offending line, shortened to 200 characters.
    pub line: String,
    #[source]
    pub cause: serde_json::Error,
}

impl EpisodeSummary {
    /// The summary as one line of JSON (floats in their shortest round-trip form).
    pub fn to_json_line(&self) -> String {
        // Serialising plain numbers, strings and a fieldless enum cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Writes the summary as one line and flushes, so a reader sees each episode as it ends.
    pub fn write_line(&self, mut out: impl std::io::Write) -> std::io::Result<()> {
        writeln!(out, "{}", self.to_json_line())?;
        out.flush()
    }

    /// Parses one line `floe-sim` printed.
    pub fn from_json_line(line: &str) -> Result<Self, SummaryError> {
        serde_json::from_str(line.trim()).map_err(|cause| SummaryError {
            line: line.chars().take(200).collect(),
            cause,
        })
    }

    /// Parses every non-empty line of `floe-sim`'s stdout.
    pub fn parse_lines(text: &str) -> Result<Vec<Self>, SummaryError> {
        text.lines()
            .filter(|l| !l.trim().is_empty())
            .map(Self::from_json_line)
            .collect()
    }
}

/// The outcome's name (`Outcome::as_str`) as a serde string, and back: use with
/// `#[serde(with = "floe_sim::summary::outcome_name")]` on an [`Outcome`] field.
pub mod outcome_name {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    use sim::episode::Outcome;

    /// Every outcome, for parsing and error messages.
    pub const ALL: [Outcome; 4] = [
        Outcome::Goal,
        Outcome::Collision,
        Outcome::Timeout,
        Outcome::Running,
    ];

    /// The outcome named `name`, if any.
    pub fn parse(name: &str) -> Option<Outcome> {
        ALL.into_iter().find(|o| o.as_str() == name)
    }

    pub fn serialize<S: Serializer>(o: &Outcome, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(o.as_str())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Outcome, D::Error> {
        let name = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        parse(&name).ok_or_else(|| {
            D::Error::unknown_variant(&name, &["goal", "collision", "timeout", "running"])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line() -> String {
        r#"{"scenario":"club-room","episode":2,"seed":9,"outcome":"collision","path_length_m":3.5,"sim_time_s":12.1,"ticks":121,"min_clearance_m":0.0,"final_distance_to_goal_m":4.25,"e2e_latency_us":{"p50":80.5,"p99":150.0,"max":900.0},"e2e_samples":120}"#.to_string()
    }

    #[test]
    fn todays_line_parses_and_round_trips_exactly() {
        let s = EpisodeSummary::from_json_line(&line()).unwrap();
        assert_eq!(s.outcome, Outcome::Collision);
        assert_eq!((s.episode, s.seed, s.ticks), (2, 9, 121));
        assert_eq!(s.to_json_line(), line());
        let odd = EpisodeSummary {
            path_length_m: 0.1 + 0.2,
            ..s
        };
        let back = EpisodeSummary::from_json_line(&odd.to_json_line()).unwrap();
        assert_eq!(back.path_length_m.to_bits(), (0.1f64 + 0.2).to_bits());
    }

    #[test]
    fn missing_unknown_and_wrong_fields_are_errors_that_name_them() {
        let missing = line().replace(r#""ticks":121,"#, "");
        let e = EpisodeSummary::from_json_line(&missing).unwrap_err();
        assert!(e.to_string().contains("missing field `ticks`"), "{e}");
        let unknown = line().replace(r#""seed":9,"#, r#""seed":9,"colour":1,"#);
        let e = EpisodeSummary::from_json_line(&unknown).unwrap_err();
        assert!(e.to_string().contains("colour"), "{e}");
        let outcome = line().replace("collision", "crashed");
        let e = EpisodeSummary::from_json_line(&outcome).unwrap_err();
        assert!(e.to_string().contains("crashed"), "{e}");
        let nan = line().replace("3.5", "null");
        assert!(EpisodeSummary::from_json_line(&nan).is_err());
        assert!(EpisodeSummary::from_json_line("floe-sim: error").is_err());
    }

    #[test]
    fn every_outcome_has_its_name() {
        for o in outcome_name::ALL {
            assert_eq!(outcome_name::parse(o.as_str()), Some(o));
        }
        assert_eq!(outcome_name::parse("Goal"), None);
    }
}

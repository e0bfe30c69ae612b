//! Goals from Foxglove: what a client publishes, checked before it becomes the stack's
//! `goal` topic.
//!
//! A client channel carries a goal when its topic is one of [`GOAL_TOPICS`] (the 3D panel's
//! "Publish pose" and "Publish point" defaults, and `/goal`) and its encoding is JSON. The
//! message may be any of the shapes those panels and the Publish panel send: a stamped
//! pose (`pose.position`), a pose (`position`), a stamped point (`point`) or a point
//! (`x`, `y`), in the `map` frame (a message stamped with another frame is refused).
//! [`GoalGate`] then checks it: finite, inside the map's bounds, at most
//! `max_rate_hz` goals per second. Every refusal has a [`Refusal`] kind, which says why.
//!
//! ```
//! use floe_view::goal::{GoalGate, MapBounds, Refusal, parse_goal};
//!
//! let mut gate = GoalGate::new(2.0);
//! let bounds = MapBounds { min_x: -6.4, min_y: -6.4, max_x: 6.4, max_y: 6.4 };
//! let p = parse_goal("/move_base_simple/goal", "json",
//!     br#"{"pose": {"position": {"x": 2.0, "y": 1.0, "z": 0}}}"#).unwrap();
//! assert_eq!(gate.admit(p, Some(bounds), 0.0), Ok((2.0, 1.0)));
//! assert_eq!(gate.admit(p, Some(bounds), 0.1), Err(Refusal::TooFast));
//! let far = parse_goal("/goal", "json", br#"{"x": 20, "y": 0}"#).unwrap();
//! assert!(matches!(gate.admit(far, Some(bounds), 1.0), Err(Refusal::OutsideMap { .. })));
//! assert_eq!(parse_goal("/cmd_vel", "json", b"{}"), Err(Refusal::NotAGoalTopic("/cmd_vel".into())));
//! ```

use serde_json::Value;

/// The frame goals are taken in (the frame of the grid and the pose estimate).
pub const MAP_FRAME: &str = "map";

/// The client topics a goal may come on.
pub const GOAL_TOPICS: &[&str] = &[
    "/goal",
    "goal",
    "/move_base_simple/goal",
    "/goal_pose",
    "/clicked_point",
];

/// Why a published goal was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// `floe view` runs without `--allow-publish`.
    PublishingDisabled,
    /// The client channel's topic is not one of [`GOAL_TOPICS`].
    NotAGoalTopic(String),
    /// The client channel's encoding is not `json`.
    NotJson(String),
    /// The message is not a JSON object with a position in a known shape.
    NoPosition(String),
    /// The goal is stamped in another frame than `map` (a 3D panel showing `odom` or
    /// `base_link`).
    WrongFrame(String),
    /// A coordinate is NaN or infinite.
    NotFinite,
    /// No map has arrived yet, so the goal's place cannot be checked.
    NoMapYet,
    /// The goal lies outside the map.
    OutsideMap {
        /// The goal.
        x: f64,
        /// The goal.
        y: f64,
        /// The map.
        bounds: MapBounds,
    },
    /// Goals came faster than the rate limit.
    TooFast,
}

impl Refusal {
    /// A short name of the kind of refusal (one log line per kind).
    pub const fn kind(&self) -> &'static str {
        match self {
            Self::PublishingDisabled => "publishing-disabled",
            Self::NotAGoalTopic(_) => "not-a-goal-topic",
            Self::NotJson(_) => "not-json",
            Self::NoPosition(_) => "no-position",
            Self::WrongFrame(_) => "wrong-frame",
            Self::NotFinite => "not-finite",
            Self::NoMapYet => "no-map-yet",
            Self::OutsideMap { .. } => "outside-map",
            Self::TooFast => "too-fast",
        }
    }
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::PublishingDisabled => {
                write!(
                    f,
                    "publishing is off (start floe view with --allow-publish)"
                )
            }
            Self::NotAGoalTopic(t) => write!(
                f,
                "topic {t:?} is not a goal topic (publish on one of {})",
                GOAL_TOPICS.join(", ")
            ),
            Self::NotJson(e) => write!(f, "encoding {e:?} is not json"),
            Self::NoPosition(why) => write!(f, "no goal position in the message: {why}"),
            Self::WrongFrame(frame) => write!(
                f,
                "the goal is in frame {frame:?}; goals are taken in the map frame (set the 3D panel's display frame to map)"
            ),
            Self::NotFinite => write!(f, "the goal is not finite (NaN or infinity)"),
            Self::NoMapYet => write!(f, "no map has arrived yet to check the goal against"),
            Self::OutsideMap { x, y, bounds } => write!(
                f,
                "({x:.3}, {y:.3}) is outside the map (x {:.2}..{:.2}, y {:.2}..{:.2})",
                bounds.min_x, bounds.max_x, bounds.min_y, bounds.max_y
            ),
            Self::TooFast => write!(f, "goals come faster than the rate limit"),
        }
    }
}

/// The extent of the map, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapBounds {
    /// Lowest x.
    pub min_x: f64,
    /// Lowest y.
    pub min_y: f64,
    /// Highest x.
    pub max_x: f64,
    /// Highest y.
    pub max_y: f64,
}

impl MapBounds {
    /// The extent of `grid`'s cells in use; `None` for a grid without geometry.
    pub fn of(grid: &shared_types::OccupancyGrid) -> Option<Self> {
        let res = f64::from(grid.resolution_m);
        let b = Self {
            min_x: grid.origin_x,
            min_y: grid.origin_y,
            max_x: grid.origin_x + res * f64::from(grid.width),
            max_y: grid.origin_y + res * f64::from(grid.height),
        };
        let ok = res > 0.0 && grid.width > 0 && grid.height > 0;
        (ok && [b.min_x, b.min_y, b.max_x, b.max_y]
            .iter()
            .all(|v| v.is_finite()))
        .then_some(b)
    }

    /// Whether `(x, y)` lies inside.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (self.min_x..=self.max_x).contains(&x) && (self.min_y..=self.max_y).contains(&y)
    }
}

/// A goal position as a client sent it, not yet checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalCandidate {
    /// x, metres (may be anything).
    pub x: f64,
    /// y, metres (may be anything).
    pub y: f64,
}

/// Reads a goal from one client message on a channel of `topic` with `encoding`.
pub fn parse_goal(topic: &str, encoding: &str, payload: &[u8]) -> Result<GoalCandidate, Refusal> {
    if !GOAL_TOPICS.contains(&topic) {
        return Err(Refusal::NotAGoalTopic(topic.to_owned()));
    }
    if encoding != "json" {
        return Err(Refusal::NotJson(encoding.to_owned()));
    }
    let v: Value = match serde_json::from_slice(payload) {
        Ok(v) => v,
        Err(e) => {
            // JSON has no NaN or infinity; a client that writes them meant a non-finite goal
            let text = String::from_utf8_lossy(payload);
            if ["NaN", "Infinity"].iter().any(|t| text.contains(t)) {
                return Err(Refusal::NotFinite);
            }
            return Err(Refusal::NoPosition(format!("not JSON: {e}")));
        }
    };
    // Foxglove stamps what it publishes with the 3D panel's display frame
    let frame = v
        .pointer("/header/frame_id")
        .or_else(|| v.get("frame_id"))
        .and_then(Value::as_str);
    if let Some(f) = frame.filter(|f| !f.is_empty() && *f != MAP_FRAME) {
        return Err(Refusal::WrongFrame(f.to_owned()));
    }
    let point = [
        v.pointer("/pose/position"),
        v.get("position"),
        v.get("point"),
        Some(&v),
    ]
    .into_iter()
    .flatten()
    .find(|p| p.get("x").is_some() && p.get("y").is_some())
    .ok_or_else(|| {
        Refusal::NoPosition(
            "expected pose.position.{x,y}, position.{x,y}, point.{x,y} or {x,y}".into(),
        )
    })?;
    let coord = |k: &str| match &point[k] {
        Value::Number(n) => n.as_f64().ok_or(Refusal::NotFinite),
        // a client that writes NaN as a string ("NaN", "inf") or null
        Value::String(_) | Value::Null => Err(Refusal::NotFinite),
        other => Err(Refusal::NoPosition(format!("{k} is {other}, not a number"))),
    };
    Ok(GoalCandidate {
        x: coord("x")?,
        y: coord("y")?,
    })
}

/// The checks every goal from a client passes: finite, inside the map, rate-limited.
#[derive(Debug, Clone)]
pub struct GoalGate {
    min_interval_s: f64,
    last_admitted_s: Option<f64>,
}

impl GoalGate {
    /// A gate that admits at most `max_rate_hz` goals per second.
    pub fn new(max_rate_hz: f64) -> Self {
        Self {
            min_interval_s: 1.0 / max_rate_hz.max(1e-3),
            last_admitted_s: None,
        }
    }

    /// Checks `goal` against the map's `bounds` at time `now_s` (seconds on any monotonic
    /// clock); the goal to publish, or why not.
    pub fn admit(
        &mut self,
        goal: GoalCandidate,
        bounds: Option<MapBounds>,
        now_s: f64,
    ) -> Result<(f64, f64), Refusal> {
        let GoalCandidate { x, y } = goal;
        if !(x.is_finite() && y.is_finite()) {
            return Err(Refusal::NotFinite);
        }
        let bounds = bounds.ok_or(Refusal::NoMapYet)?;
        if !bounds.contains(x, y) {
            return Err(Refusal::OutsideMap { x, y, bounds });
        }
        if self
            .last_admitted_s
            .is_some_and(|t| now_s - t < self.min_interval_s)
        {
            return Err(Refusal::TooFast);
        }
        self.last_admitted_s = Some(now_s);
        Ok((x, y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const B: MapBounds = MapBounds {
        min_x: 0.0,
        min_y: 0.0,
        max_x: 10.0,
        max_y: 5.0,
    };

    #[test]
    fn every_shape_foxglove_sends_is_read() {
        let shapes: [&[u8]; 5] = [
            br#"{"header":{"stamp":{"sec":1,"nsec":0},"frame_id":"map"},"pose":{"position":{"x":1,"y":2,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}"#,
            br#"{"position":{"x":1,"y":2,"z":0}}"#,
            br#"{"point":{"x":1,"y":2,"z":0}}"#,
            br#"{"x":1,"y":2}"#,
            br#"{"timestamp":{"sec":0,"nsec":0},"frame_id":"map","pose":{"position":{"x":1,"y":2,"z":0}}}"#,
        ];
        for s in shapes {
            assert_eq!(
                parse_goal("/goal", "json", s),
                Ok(GoalCandidate { x: 1.0, y: 2.0 }),
                "{}",
                String::from_utf8_lossy(s)
            );
        }
    }

    #[test]
    fn bad_goals_are_refused_with_their_reason() {
        let p = |s: &str| parse_goal("/goal", "json", s.as_bytes());
        assert_eq!(p(r#"{"x": NaN, "y": 0}"#), Err(Refusal::NotFinite));
        assert_eq!(p(r#"{"x": "NaN", "y": 0}"#), Err(Refusal::NotFinite));
        assert_eq!(p(r#"{"x": null, "y": 0}"#), Err(Refusal::NotFinite));
        // a 3D panel showing the robot's frame publishes robot-relative poses
        let in_base =
            r#"{"header": {"frame_id": "base_link"}, "pose": {"position": {"x": 1, "y": 0}}}"#;
        assert_eq!(p(in_base), Err(Refusal::WrongFrame("base_link".into())));
        assert!(
            p(in_base)
                .unwrap_err()
                .to_string()
                .contains("display frame to map")
        );
        assert!(p(r#"{"header": {"frame_id": ""}, "point": {"x": 1, "y": 0}}"#).is_ok());
        assert!(matches!(
            p(r#"{"x": [1], "y": 0}"#),
            Err(Refusal::NoPosition(_))
        ));
        assert!(matches!(p("not json"), Err(Refusal::NoPosition(_))));
        assert!(matches!(
            p(r#"{"orientation": {}}"#),
            Err(Refusal::NoPosition(_))
        ));
        assert_eq!(
            parse_goal("/goal", "cdr", b""),
            Err(Refusal::NotJson("cdr".into()))
        );
        let mut g = GoalGate::new(2.0);
        let c = |x, y| GoalCandidate { x, y };
        assert_eq!(
            g.admit(c(f64::NAN, 1.0), Some(B), 0.0),
            Err(Refusal::NotFinite)
        );
        assert_eq!(g.admit(c(1.0, 1.0), None, 0.0), Err(Refusal::NoMapYet));
        assert!(matches!(
            g.admit(c(1.0, 6.0), Some(B), 0.0),
            Err(Refusal::OutsideMap { .. })
        ));
        assert_eq!(g.admit(c(1.0, 1.0), Some(B), 0.0), Ok((1.0, 1.0)));
        assert_eq!(g.admit(c(2.0, 1.0), Some(B), 0.4), Err(Refusal::TooFast));
        assert_eq!(g.admit(c(2.0, 1.0), Some(B), 0.5), Ok((2.0, 1.0)));
        let text = Refusal::OutsideMap {
            x: 1.0,
            y: 6.0,
            bounds: B,
        }
        .to_string();
        assert!(
            text.contains("outside the map") && text.contains("0.00..5.00"),
            "{text}"
        );
    }

    #[test]
    fn bounds_of_a_grid() {
        let mut g = shared_types::OccupancyGrid::new_boxed();
        g.set_geometry(0.05, -6.4, -3.2);
        let b = MapBounds::of(&g).unwrap();
        assert_eq!((b.min_x, b.min_y), (-6.4, -3.2));
        assert!((b.max_x - (-6.4 + f64::from(0.05_f32) * f64::from(g.width))).abs() < 1e-9);
        assert!(b.contains(0.0, 0.0) && !b.contains(0.0, -3.3));
        g.set_geometry(0.0, 0.0, 0.0);
        assert_eq!(
            MapBounds::of(&g),
            None,
            "a grid without cells has no extent"
        );
    }
}

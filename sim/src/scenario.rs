//! Scenario files: the world, its obstacles and people, the robot and its sensor, in TOML.
//!
//! A scenario is read from a file or picked by name among the built-ins (the paper's
//! set-ups, embedded from `sim/scenarios/*.toml`), or generated (`random:SEED`); the
//! name resolution, `Scenario::load`, is in [`crate::catalog`]. Unknown
//! fields are refused; every error names the file, the line and the field at fault.
//!
//! ```
//! use sim::scenario::Scenario;
//! let s = Scenario::from_toml_str("inline.toml", r#"
//!     name = "corridor"
//!     [world]
//!     size = [6.0, 3.0]
//!     [start]
//!     position = [0.8, 1.5]
//!     [goal]
//!     position = [5.2, 1.5]
//!     [[obstacle]]
//!     center = [3.0, 0.6]
//!     size = [0.4, 0.4]
//! "#).unwrap();
//! assert_eq!(s.obstacles.len(), 1);
//! let err = Scenario::from_toml_str("bad.toml", "name = \"x\"\ncolour = 3\n").unwrap_err();
//! assert!(err.to_string().starts_with("bad.toml:2:"), "{err}");
//! ```

use serde::Deserialize;
use toml::Spanned;

use crate::geometry::{Pose2, Rect, Vec2};
use crate::lidar::LidarParams;
use crate::limits::{Limit, LimitError, MAX_EPISODE_TICKS, check_lidar, check_robot};
use crate::robot::RobotParams;

/// What an obstacle stands for (drawing only; all are solid rectangles).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ObstacleKind {
    Wall,
    #[default]
    Block,
    Table,
    Pillar,
    Box,
}

/// A static rectangular obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    pub kind: ObstacleKind,
    pub rect: Rect,
}

/// A person walking a patrol route (back and forth along the waypoints, or round a loop).
#[derive(Debug, Clone, PartialEq)]
pub struct PersonSpec {
    /// Footprint radius, metres.
    pub radius: f32,
    /// Walking speed, m/s.
    pub speed: f32,
    /// Waypoints; one point means the person stands still.
    pub route: Vec<Vec2>,
    /// Walk from the last waypoint back to the first (a loop) instead of turning back.
    pub closed: bool,
    /// Where on the route the person starts, as a fraction of one round trip; `None`
    /// means drawn from the episode seed.
    pub start_phase: Option<f32>,
}

/// A validated scenario: plain data, ready to build a world from.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// World extents, metres; the world spans [0, width] x [0, height].
    pub width: f32,
    pub height: f32,
    /// Whether the world's edges are walls (they are unless the file says otherwise).
    pub boundary_walls: bool,
    pub obstacles: Vec<Obstacle>,
    pub people: Vec<PersonSpec>,
    pub start: Pose2,
    pub goal: Vec2,
    /// The goal counts as reached within this distance of the robot's centre, metres.
    pub goal_tolerance: f32,
    pub robot: RobotParams,
    pub lidar: LidarParams,
    /// Control period (one tick: one scan, one decision), seconds.
    pub dt: f32,
    /// The episode times out after this much simulated time.
    pub max_sim_seconds: f32,
}

/// Thickness of the walls floe adds along the world's edges, metres.
pub const BOUNDARY_WALL_THICKNESS: f32 = 0.2;

/// What went wrong with a scenario, and where (file, line, column, field).
pub type ScenarioError = floe_runtime::FileError;

// ---- the file format -------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileScenario {
    name: String,
    #[serde(default)]
    description: String,
    world: Spanned<FileWorld>,
    start: Spanned<FileStart>,
    goal: Spanned<FileGoal>,
    #[serde(default)]
    obstacle: Vec<Spanned<FileObstacle>>,
    #[serde(default)]
    person: Vec<Spanned<FilePerson>>,
    #[serde(default)]
    robot: Option<Spanned<FileRobot>>,
    #[serde(default)]
    lidar: Option<Spanned<FileLidar>>,
    #[serde(default)]
    episode: Option<Spanned<FileEpisode>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileWorld {
    size: [f32; 2],
    #[serde(default = "yes")]
    boundary_walls: bool,
}

fn yes() -> bool {
    true
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileStart {
    position: [f32; 2],
    #[serde(default)]
    yaw_deg: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileGoal {
    position: [f32; 2],
    #[serde(default = "default_goal_tolerance")]
    tolerance: f32,
}

fn default_goal_tolerance() -> f32 {
    0.35
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileObstacle {
    #[serde(default)]
    kind: ObstacleKind,
    center: [f32; 2],
    size: [f32; 2],
    #[serde(default)]
    yaw_deg: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePerson {
    #[serde(default = "default_person_radius")]
    radius: f32,
    speed: f32,
    route: Vec<[f32; 2]>,
    #[serde(default)]
    closed: bool,
    #[serde(default)]
    start_phase: Option<f32>,
}

fn default_person_radius() -> f32 {
    0.25
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRobot {
    payload_kg: Option<f32>,
    slip_std: Option<f32>,
    max_wheel_speed: Option<f32>,
    max_wheel_accel: Option<f32>,
    wheel_time_constant: Option<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileLidar {
    range_min: Option<f32>,
    range_max: Option<f32>,
    noise_std: Option<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileEpisode {
    dt: Option<f32>,
    max_sim_seconds: Option<f32>,
}

// ---- parsing and validation ------------------------------------------------------------

struct Checker<'a> {
    file: &'a str,
    text: &'a str,
}

impl Checker<'_> {
    fn at(&self, span: std::ops::Range<usize>, field: String, message: String) -> ScenarioError {
        ScenarioError::at_span(self.file, self.text, span, Some(field), message)
    }

    fn finite(
        &self,
        span: &std::ops::Range<usize>,
        field: impl Fn() -> String,
        values: &[f32],
    ) -> Result<(), ScenarioError> {
        if values.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(self.at(
                span.clone(),
                field(),
                format!("must be a finite number, got {values:?}"),
            ))
        }
    }

    fn positive(
        &self,
        span: &std::ops::Range<usize>,
        field: impl Fn() -> String,
        values: &[f32],
    ) -> Result<(), ScenarioError> {
        self.finite(span, &field, values)?;
        if values.iter().all(|v| *v > 0.0) {
            Ok(())
        } else {
            Err(self.at(
                span.clone(),
                field(),
                format!("must be positive, got {values:?}"),
            ))
        }
    }

    /// The value within `limit`, reported under `field` (e.g. `person[2].speed`).
    fn within(
        &self,
        span: &std::ops::Range<usize>,
        limit: Limit,
        field: impl Fn() -> String,
        value: f32,
    ) -> Result<(), ScenarioError> {
        limit
            .check(value)
            .map_err(|e| self.limit(span, field(), &e))
    }

    fn limit(&self, span: &std::ops::Range<usize>, field: String, e: &LimitError) -> ScenarioError {
        self.at(span.clone(), field, e.requirement())
    }
}

fn inside(p: Vec2, width: f32, height: f32) -> bool {
    p.x > 0.0 && p.y > 0.0 && p.x < width && p.y < height
}

/// The largest scenario file read (the shipped ones are under 4 KiB).
pub const MAX_SCENARIO_FILE_BYTES: u64 = 1 << 20;

impl Scenario {
    /// Parses and validates scenario TOML. `file` names the source in error messages.
    pub fn from_toml_str(file: &str, text: &str) -> Result<Self, ScenarioError> {
        let raw: FileScenario =
            toml::from_str(text).map_err(|e| ScenarioError::from_toml(file, text, &e))?;
        let c = Checker { file, text };

        let world_span = raw.world.span();
        let world = raw.world.into_inner();
        c.positive(&world_span, || "world.size".into(), &world.size)?;
        let [width, height] = world.size;
        if width > 500.0 || height > 500.0 {
            return Err(c.at(
                world_span,
                "world.size".into(),
                format!("must be at most 500 m a side, got {:?}", world.size),
            ));
        }

        let mut robot = RobotParams::default();
        if let Some(r) = raw.robot {
            let span = r.span();
            let r = r.into_inner();
            let set = |v: Option<f32>, to: &mut f32| *to = v.unwrap_or(*to);
            set(r.payload_kg, &mut robot.payload_kg);
            set(r.slip_std, &mut robot.slip_std);
            set(r.max_wheel_speed, &mut robot.max_wheel_speed);
            set(r.max_wheel_accel, &mut robot.max_wheel_accel);
            set(r.wheel_time_constant, &mut robot.wheel_time_constant);
            check_robot(&robot).map_err(|e| c.limit(&span, e.field.into(), &e))?;
        }

        let mut lidar = LidarParams::default();
        if let Some(l) = raw.lidar {
            let span = l.span();
            let l = l.into_inner();
            lidar.range_min = l.range_min.unwrap_or(lidar.range_min);
            lidar.range_max = l.range_max.unwrap_or(lidar.range_max);
            lidar.noise_std = l.noise_std.unwrap_or(lidar.noise_std);
            check_lidar(&lidar).map_err(|e| c.limit(&span, e.field.into(), &e))?;
        }

        let (mut dt, mut max_sim_seconds) = (0.1f32, 300.0f32);
        if let Some(e) = raw.episode {
            let span = e.span();
            let e = e.into_inner();
            dt = e.dt.unwrap_or(dt);
            max_sim_seconds = e.max_sim_seconds.unwrap_or(max_sim_seconds);
            c.within(&span, Limit::EPISODE_DT, || "episode.dt".into(), dt)?;
            let l = Limit::EPISODE_MAX_SIM_SECONDS;
            c.within(
                &span,
                l,
                || "episode.max_sim_seconds".into(),
                max_sim_seconds,
            )?;
            let ticks = (max_sim_seconds / dt).ceil() as u64;
            if ticks > MAX_EPISODE_TICKS {
                return Err(c.at(
                    span,
                    "episode.max_sim_seconds".into(),
                    format!(
                        "{max_sim_seconds} s at dt {dt} s is {ticks} ticks; at most {MAX_EPISODE_TICKS} ticks an episode"
                    ),
                ));
            }
        }

        let mut obstacles = Vec::with_capacity(raw.obstacle.len());
        for (i, o) in raw.obstacle.into_iter().enumerate() {
            let span = o.span();
            let o = o.into_inner();
            c.finite(&span, || format!("obstacle[{i}].center"), &o.center)?;
            c.positive(&span, || format!("obstacle[{i}].size"), &o.size)?;
            c.finite(&span, || format!("obstacle[{i}].yaw_deg"), &[o.yaw_deg])?;
            if !(0.0..=width).contains(&o.center[0]) || !(0.0..=height).contains(&o.center[1]) {
                return Err(c.at(
                    span,
                    format!("obstacle[{i}].center"),
                    format!(
                        "{:?} is outside the world (0..{width}, 0..{height})",
                        o.center
                    ),
                ));
            }
            if o.size[0] > 2.0 * width.max(height) || o.size[1] > 2.0 * width.max(height) {
                return Err(c.at(
                    span,
                    format!("obstacle[{i}].size"),
                    format!(
                        "{:?} is larger than twice the world ({width} x {height})",
                        o.size
                    ),
                ));
            }
            obstacles.push(Obstacle {
                kind: o.kind,
                rect: Rect {
                    center: Vec2::from(o.center),
                    size: Vec2::from(o.size),
                    yaw: o.yaw_deg.to_radians(),
                },
            });
        }

        let mut people = Vec::with_capacity(raw.person.len());
        for (i, p) in raw.person.into_iter().enumerate() {
            let span = p.span();
            let p = p.into_inner();
            c.within(
                &span,
                Limit::PERSON_RADIUS,
                || format!("person[{i}].radius"),
                p.radius,
            )?;
            c.within(
                &span,
                Limit::PERSON_SPEED,
                || format!("person[{i}].speed"),
                p.speed,
            )?;
            if p.route.is_empty() {
                return Err(c.at(
                    span,
                    format!("person[{i}].route"),
                    "needs at least one waypoint".into(),
                ));
            }
            for (k, w) in p.route.iter().enumerate() {
                c.finite(&span, || format!("person[{i}].route[{k}]"), w)?;
                if !inside(Vec2::from(*w), width, height) {
                    return Err(c.at(
                        span,
                        format!("person[{i}].route[{k}]"),
                        format!("waypoint {w:?} is outside the world (0..{width}, 0..{height})"),
                    ));
                }
            }
            if let Some(ph) = p.start_phase {
                c.finite(&span, || format!("person[{i}].start_phase"), &[ph])?;
                if !(0.0..=1.0).contains(&ph) {
                    return Err(c.at(
                        span,
                        format!("person[{i}].start_phase"),
                        format!("must be in [0, 1], got {ph}"),
                    ));
                }
            }
            people.push(PersonSpec {
                radius: p.radius,
                speed: p.speed,
                route: p.route.into_iter().map(Vec2::from).collect(),
                closed: p.closed,
                start_phase: p.start_phase,
            });
        }

        let start_span = raw.start.span();
        let start = raw.start.into_inner();
        c.finite(&start_span, || "start.position".into(), &start.position)?;
        c.finite(&start_span, || "start.yaw_deg".into(), &[start.yaw_deg])?;
        let start_pose = Pose2::new(
            start.position[0],
            start.position[1],
            crate::geometry::wrap_angle(start.yaw_deg.to_radians()),
        );
        let goal_span = raw.goal.span();
        let goal = raw.goal.into_inner();
        c.finite(&goal_span, || "goal.position".into(), &goal.position)?;
        let l = Limit::GOAL_TOLERANCE;
        c.within(&goal_span, l, || "goal.tolerance".into(), goal.tolerance)?;
        let goal_p = Vec2::from(goal.position);

        let scenario = Scenario {
            name: raw.name,
            description: raw.description,
            width,
            height,
            boundary_walls: world.boundary_walls,
            obstacles,
            people,
            start: start_pose,
            goal: goal_p,
            goal_tolerance: goal.tolerance,
            robot,
            lidar,
            dt,
            max_sim_seconds,
        };

        if !inside(start_pose.position(), width, height) {
            return Err(c.at(
                start_span,
                "start.position".into(),
                format!(
                    "{:?} is outside the world (0..{width}, 0..{height})",
                    start.position
                ),
            ));
        }
        if let Some(why) = scenario.footprint_blocked(start_pose) {
            return Err(c.at(
                start_span,
                "start.position".into(),
                format!("the robot would start {why}"),
            ));
        }
        if !inside(goal_p, width, height) {
            return Err(c.at(
                goal_span,
                "goal.position".into(),
                format!(
                    "{:?} is outside the world (0..{width}, 0..{height})",
                    goal.position
                ),
            ));
        }
        if let Some(i) = scenario
            .obstacles
            .iter()
            .position(|o| o.rect.contains(goal_p))
        {
            return Err(c.at(
                goal_span,
                "goal.position".into(),
                format!("{:?} is inside obstacle[{i}]", goal.position),
            ));
        }
        if start_pose.distance_to(goal_p) <= goal.tolerance {
            return Err(c.at(
                goal_span,
                "goal.position".into(),
                format!(
                    "{:?} is within the goal tolerance ({} m) of the start: the episode would end before it begins",
                    goal.position, goal.tolerance
                ),
            ));
        }
        if let Some(i) = scenario.person_on_start() {
            return Err(c.at(
                start_span,
                "start.position".into(),
                format!(
                    "person[{i}] starts on the robot (their first position overlaps its footprint)"
                ),
            ));
        }
        Ok(scenario)
    }

    /// Reads and validates a scenario file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ScenarioError> {
        let name = path.display().to_string();
        let bytes = floe_runtime::read_capped(path, MAX_SCENARIO_FILE_BYTES).map_err(|e| {
            ScenarioError::plain(&name, format!("cannot read the scenario file: {e}"))
        })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            let at = e.utf8_error().valid_up_to();
            ScenarioError::plain(&name, format!("not UTF-8 text (byte {at})"))
        })?;
        Self::from_toml_str(&name, &text)
    }

    /// Every static obstacle, the boundary walls included (outside the world's edges).
    pub fn solid_rects(&self) -> Vec<Rect> {
        let mut rects: Vec<Rect> = self.obstacles.iter().map(|o| o.rect).collect();
        if self.boundary_walls {
            let t = BOUNDARY_WALL_THICKNESS;
            let (w, h) = (self.width, self.height);
            rects.push(Rect {
                center: Vec2::new(w * 0.5, -t * 0.5),
                size: Vec2::new(w + 2.0 * t, t),
                yaw: 0.0,
            });
            rects.push(Rect {
                center: Vec2::new(w * 0.5, h + t * 0.5),
                size: Vec2::new(w + 2.0 * t, t),
                yaw: 0.0,
            });
            rects.push(Rect {
                center: Vec2::new(-t * 0.5, h * 0.5),
                size: Vec2::new(t, h),
                yaw: 0.0,
            });
            rects.push(Rect {
                center: Vec2::new(w + t * 0.5, h * 0.5),
                size: Vec2::new(t, h),
                yaw: 0.0,
            });
        }
        rects
    }

    /// Why the robot's footprint cannot stand at `pose` (an obstacle or the world's edge), if it cannot.
    pub fn footprint_blocked(&self, pose: Pose2) -> Option<String> {
        let body = Rect {
            center: pose.position(),
            size: Vec2::new(self.robot.length, self.robot.width),
            yaw: pose.theta,
        };
        for (i, o) in self.obstacles.iter().enumerate() {
            if crate::collision::rects_overlap(&body, &o.rect) {
                return Some(format!("inside obstacle[{i}]"));
            }
        }
        if self.boundary_walls
            && body
                .corners()
                .iter()
                .any(|c| !inside(*c, self.width, self.height))
        {
            return Some("across the world's edge".into());
        }
        None
    }

    /// The first person with a fixed start (`start_phase`) whose starting position overlaps
    /// the robot's footprint at the start. (A person without one starts at a random point of
    /// the route each episode.)
    pub fn person_on_start(&self) -> Option<usize> {
        let body = Rect {
            center: self.start.position(),
            size: Vec2::new(self.robot.length, self.robot.width),
            yaw: self.start.theta,
        };
        self.people.iter().position(|p| {
            p.start_phase.is_some_and(|phase| {
                let at = crate::people::Walker::new(p, phase).position();
                crate::collision::rect_disc_distance(&body, at, p.radius) == 0.0
            })
        })
    }

    /// The straight-line distance from start to goal.
    pub fn straight_line_m(&self) -> f32 {
        self.start.distance_to(self.goal)
    }

    /// Number of control ticks before the episode times out.
    pub fn max_ticks(&self) -> u64 {
        (self.max_sim_seconds / self.dt).ceil() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"
name = "t"
[world]
size = [6.0, 4.0]
[start]
position = [1.0, 1.0]
[goal]
position = [5.0, 3.0]
[[obstacle]]
center = [3.0, 2.0]
size = [0.5, 0.5]
[[person]]
speed = 0.4
route = [[2.0, 3.5], [4.0, 3.5]]
"#;

    fn err(text: &str) -> String {
        Scenario::from_toml_str("s.toml", text)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_good_file_parses() {
        let s = Scenario::from_toml_str("s.toml", OK).unwrap();
        assert_eq!((s.width, s.height), (6.0, 4.0));
        assert_eq!(s.obstacles.len(), 1);
        assert_eq!(s.people[0].route.len(), 2);
        assert_eq!(s.solid_rects().len(), 5);
    }

    #[test]
    fn unknown_field_is_named_with_its_line() {
        let e = err(&OK.replace("size = [0.5, 0.5]", "size = [0.5, 0.5]\ncolour = 1"));
        assert!(e.starts_with("s.toml:12:"), "{e}");
        assert!(e.contains("colour"), "{e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }

    #[test]
    fn wrong_type_names_the_field() {
        let e = err(&OK.replace("speed = 0.4", "speed = \"fast\""));
        assert!(e.starts_with("s.toml:13:"), "{e}");
        assert!(e.contains("speed"), "{e}");
    }

    #[test]
    fn negative_size_is_refused() {
        let e = err(&OK.replace("size = [0.5, 0.5]", "size = [-0.5, 0.5]"));
        assert!(
            e.contains("obstacle[0].size") && e.contains("positive"),
            "{e}"
        );
        assert!(
            e.starts_with("s.toml:9:") || e.starts_with("s.toml:10:"),
            "{e}"
        );
    }

    #[test]
    fn non_finite_numbers_are_refused() {
        let e = err(&OK.replace("center = [3.0, 2.0]", "center = [nan, 2.0]"));
        assert!(
            e.contains("obstacle[0].center") && e.contains("finite"),
            "{e}"
        );
        let e = err(&OK.replace("size = [6.0, 4.0]", "size = [inf, 4.0]"));
        assert!(e.contains("world.size"), "{e}");
    }

    #[test]
    fn start_inside_an_obstacle_is_refused() {
        let e = err(&OK.replace("position = [1.0, 1.0]", "position = [3.1, 2.0]"));
        assert!(
            e.contains("start.position") && e.contains("obstacle[0]"),
            "{e}"
        );
        let e = err(&OK.replace("position = [1.0, 1.0]", "position = [0.2, 1.0]"));
        assert!(e.contains("edge"), "{e}");
    }

    #[test]
    fn goal_outside_the_world_is_refused() {
        let e = err(&OK.replace("position = [5.0, 3.0]", "position = [7.0, 3.0]"));
        assert!(e.contains("goal.position") && e.contains("outside"), "{e}");
    }

    #[test]
    fn missing_section_and_bad_syntax_are_one_line() {
        let e = err("name = \"x\"\n[world]\nsize = [1.0, 1.0]\n");
        assert!(e.contains("start"), "{e}");
        let e = err("name = \"x\n");
        assert!(e.starts_with("s.toml:1:") && !e.contains('\n'), "{e}");
    }

    #[test]
    fn person_waypoints_must_be_inside() {
        let e = err(&OK.replace("[4.0, 3.5]]", "[40.0, 3.5]]"));
        assert!(e.contains("person[0].route[1]"), "{e}");
    }

    #[test]
    fn load_reports_unknown_names() {
        let e = Scenario::load("no-such-place").unwrap_err().to_string();
        assert!(e.contains("paper-case1"), "{e}");
        assert!(Scenario::load("random:x").is_err());
    }
}

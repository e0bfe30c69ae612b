//! `floe scenario`: list, check, draw and print simulator scenarios.
//!
//! Every behaviour is a function here; `main.rs` only parses arguments.
//!
//! ```
//! let report = floe_scenario::check("paper-case1").unwrap();
//! assert_eq!(report.name, "paper-case1");
//! assert!(report.shortest_path_to_goal_point_m.unwrap() >= report.straight_line_m);
//! ```

use serde::Serialize;
use sim::path::shortest_path;
use sim::scenario::{Scenario, ScenarioError};

/// One row of `floe scenario list`.
#[derive(Debug, Clone, Serialize)]
pub struct ListEntry {
    pub name: &'static str,
    pub summary: &'static str,
}

/// The built-in scenarios.
pub fn list() -> Vec<ListEntry> {
    sim::builtin::BUILTINS
        .iter()
        .map(|(name, summary, _)| ListEntry { name, summary })
        .collect()
}

/// What `floe scenario check` reports.
#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    pub name: String,
    pub description: String,
    pub width_m: f32,
    pub height_m: f32,
    /// The scenario's own obstacles (boundary walls not counted).
    pub obstacles: usize,
    pub boundary_walls: bool,
    pub people: usize,
    pub start: [f32; 3],
    pub goal: [f32; 2],
    pub straight_line_m: f32,
    /// Until the robot is within the goal tolerance; `None` when no collision-free route exists.
    pub shortest_path_m: Option<f32>,
    /// To the goal point itself.
    pub shortest_path_to_goal_point_m: Option<f32>,
    pub goal_tolerance_m: f32,
    pub path_clearance_m: f32,
    pub payload_kg: f32,
    pub dt_s: f32,
    pub max_sim_seconds: f32,
}

/// Why `check` fails.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{name}: no collision-free route from start to goal for the robot's footprint")]
    NoRoute {
        name: String,
        report: Box<CheckReport>,
    },
    #[error(transparent)]
    Picture(#[from] viz::VizError),
}

/// Validates a scenario (name, `random:SEED` or file) and measures its shortest path.
pub fn check(name_or_path: &str) -> Result<CheckReport, CheckError> {
    let s = Scenario::load(name_or_path)?;
    let report = report(&s);
    if report.shortest_path_m.is_none() {
        return Err(CheckError::NoRoute {
            name: name_or_path.to_string(),
            report: Box::new(report),
        });
    }
    Ok(report)
}

/// The report of a loaded scenario.
pub fn report(s: &Scenario) -> CheckReport {
    let plan = shortest_path(s);
    CheckReport {
        name: s.name.clone(),
        description: s.description.clone(),
        width_m: s.width,
        height_m: s.height,
        obstacles: s.obstacles.len(),
        boundary_walls: s.boundary_walls,
        people: s.people.len(),
        start: [s.start.x, s.start.y, s.start.theta.to_degrees()],
        goal: [s.goal.x, s.goal.y],
        straight_line_m: s.straight_line_m(),
        shortest_path_m: plan.as_ref().map(|p| p.length_m),
        shortest_path_to_goal_point_m: plan.as_ref().map(|p| p.to_goal_point_m),
        goal_tolerance_m: s.goal_tolerance,
        path_clearance_m: s.robot.inscribed_radius(),
        payload_kg: s.robot.payload_kg,
        dt_s: s.dt,
        max_sim_seconds: s.max_sim_seconds,
    }
}

/// The human-readable lines of a report.
pub fn render_report(r: &CheckReport) -> String {
    let mut out = format!(
        "{}: {:.1} m x {:.1} m, {} obstacles{}, {} people{}\n",
        r.name,
        r.width_m,
        r.height_m,
        r.obstacles,
        if r.boundary_walls {
            " (+4 boundary walls)"
        } else {
            ""
        },
        r.people,
        if r.payload_kg > 0.0 {
            format!(", payload {} kg", r.payload_kg)
        } else {
            String::new()
        },
    );
    out.push_str(&format!(
        "start ({:.2}, {:.2}) yaw {:.1} deg -> goal ({:.2}, {:.2}): straight line {:.3} m\n",
        r.start[0], r.start[1], r.start[2], r.goal[0], r.goal[1], r.straight_line_m
    ));
    match r.shortest_path_m {
        Some(l) => out.push_str(&format!(
            "shortest feasible path {:.3} m to within {:.2} m of the goal ({:.3} m to the goal point, {:.3}x the straight line; visibility graph, {:.2} m clearance)\n",
            l,
            r.goal_tolerance_m,
            r.shortest_path_to_goal_point_m.unwrap_or(l),
            r.shortest_path_to_goal_point_m.unwrap_or(l) / r.straight_line_m,
            r.path_clearance_m
        )),
        None => out.push_str("no feasible path\n"),
    }
    out.push_str(&format!(
        "tick {:.3} s, timeout after {:.0} s of simulated time",
        r.dt_s, r.max_sim_seconds
    ));
    out
}

/// Draws a scenario (and its shortest path unless `with_path` is false) to a PNG.
pub fn show(
    name_or_path: &str,
    out: &std::path::Path,
    with_path: bool,
) -> Result<CheckReport, CheckError> {
    let s = Scenario::load(name_or_path)?;
    picture(&s, with_path)?.save(out)?;
    Ok(report(&s))
}

/// The scenario's picture: titled with its name and size, the shortest path dashed green
/// (unless `with_path` is false), metre axes and a legend.
pub fn picture(s: &Scenario, with_path: bool) -> Result<viz::Rendered, viz::VizError> {
    let mut pic = viz::Picture::of_scenario(s, 80.0);
    let mut legend = Vec::new();
    let path = shortest_path(s);
    if with_path && let Some(p) = &path {
        pic.dashed_path(&p.points, viz::Rgba::GREEN, 2.5);
        legend.push(viz::LegendEntry::dashed(
            format!("shortest feasible path ({:.2} m)", p.length_m),
            viz::Rgba::GREEN,
            2.5,
        ));
    }
    legend.extend(viz::scenario_legend(s));
    let route = match &path {
        Some(p) => format!("shortest feasible path {:.2} m", p.length_m),
        None => "no feasible path from start to goal".into(),
    };
    viz::WorldFigure::new(
        &pic,
        format!("scenario {}: {:.1} m x {:.1} m", s.name, s.width, s.height),
    )
    .subtitle(format!(
        "start ({:.2}, {:.2}) -> goal ({:.2}, {:.2}), straight line {:.2} m, {route}; {} walking {}",
        s.start.x,
        s.start.y,
        s.goal.x,
        s.goal.y,
        s.straight_line_m(),
        s.people.len(),
        if s.people.len() == 1 { "person" } else { "people" }
    ))
    .legend(legend)
    .render()
}

/// The TOML text of a built-in scenario, to copy and edit.
pub fn print(name: &str) -> Result<&'static str, ScenarioError> {
    sim::builtin::toml(name).ok_or_else(|| ScenarioError {
        file: name.to_string(),
        line: None,
        column: None,
        field: None,
        message: format!(
            "no built-in scenario of that name (built-ins: {})",
            sim::builtin::names().join(", ")
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_picture_is_titled_and_names_what_it_draws() {
        let s = Scenario::load("hallway-payload").unwrap();
        let r = picture(&s, true).unwrap();
        assert_eq!(viz::png_size(&r.png), Some((r.width, r.height)));
        assert!(
            r.legend[0].starts_with("shortest feasible path ("),
            "{:?}",
            r.legend
        );
        assert!(
            r.legend.contains(&"box (cargo)".to_string()),
            "{:?}",
            r.legend
        );
        let bare = picture(&s, false).unwrap();
        assert!(
            !bare.legend.iter().any(|l| l.starts_with("shortest")),
            "{:?}",
            bare.legend
        );
    }

    #[test]
    fn every_builtin_checks() {
        for e in list() {
            let r = check(e.name).unwrap();
            assert!(r.shortest_path_to_goal_point_m.unwrap() >= r.straight_line_m - 1e-3);
            assert!(render_report(&r).contains("shortest feasible path"));
        }
    }

    #[test]
    fn json_has_the_promised_fields() {
        let v = serde_json::to_value(check("paper-case2").unwrap()).unwrap();
        for k in ["name", "shortest_path_m", "obstacles", "people"] {
            assert!(v.get(k).is_some(), "{k}");
        }
    }

    #[test]
    fn blocked_worlds_and_bad_names_fail() {
        let dir = std::env::temp_dir().join(format!("floe-scn-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("walled.toml");
        std::fs::write(
            &f,
            "name = \"w\"\n[world]\nsize = [6.0, 4.0]\n[start]\nposition = [1.0, 2.0]\n[goal]\nposition = [5.0, 2.0]\n[[obstacle]]\ncenter = [3.0, 2.0]\nsize = [0.2, 4.0]\n",
        )
        .unwrap();
        assert!(matches!(
            check(f.to_str().unwrap()),
            Err(CheckError::NoRoute { .. })
        ));
        assert!(check("nowhere").is_err());
        assert!(print("nowhere").is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn show_writes_a_png() {
        let f = std::env::temp_dir().join(format!("floe-show-{}.png", std::process::id()));
        show("club-room", &f, true).unwrap();
        let bytes = std::fs::read(&f).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        std::fs::remove_file(&f).unwrap();
    }
}

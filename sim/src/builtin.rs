//! The built-in scenarios, embedded from `sim/scenarios/*.toml` so a binary needs no files.
//!
//! ```
//! assert!(sim::builtin::names().contains(&"paper-case1"));
//! assert!(sim::builtin::toml("paper-case2").unwrap().contains("[world]"));
//! ```

/// (name, one-line summary, TOML text).
pub const BUILTINS: &[(&str, &str, &str)] = &[
    (
        "paper-case1",
        "the paper's simulated case 1: 12 m x 12 m, blocks and walking people, start (1, 1), goal (11, 11)",
        include_str!("../scenarios/paper-case1.toml"),
    ),
    (
        "paper-case2",
        "the paper's simulated case 2: 12 m x 12 m, another layout with two partition walls",
        include_str!("../scenarios/paper-case2.toml"),
    ),
    (
        "club-room",
        "the paper's experiment case 1: a 4.5 m x 6.8 m club room, goal 5.5 m from the door",
        include_str!("../scenarios/club-room.toml"),
    ),
    (
        "hallway",
        "the paper's experiment case 2: a hallway, 20 m to the goal, pillars and a cargo box mid-way",
        include_str!("../scenarios/hallway.toml"),
    ),
    (
        "hallway-payload",
        "the paper's experiment case 3: the hallway carrying 20 kg (slower wheels, more slip)",
        include_str!("../scenarios/hallway-payload.toml"),
    ),
];

/// Names of the built-ins.
pub fn names() -> Vec<&'static str> {
    BUILTINS.iter().map(|(n, _, _)| *n).collect()
}

/// The TOML text of a built-in.
pub fn toml(name: &str) -> Option<&'static str> {
    BUILTINS
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, _, t)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn every_builtin_parses_and_has_a_feasible_route() {
        for (name, _, _) in BUILTINS {
            let s = Scenario::load(name).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(&s.name, name);
            let p = crate::path::shortest_path(&s).unwrap_or_else(|| panic!("{name}: no route"));
            assert!(p.to_goal_point_m >= s.straight_line_m() - 1e-3);
            assert!(p.length_m >= s.straight_line_m() - s.goal_tolerance - 1e-3);
        }
    }

    #[test]
    fn paper_cases_match_the_paper_set_up() {
        for name in ["paper-case1", "paper-case2"] {
            let s = Scenario::load(name).unwrap();
            assert_eq!((s.width, s.height), (12.0, 12.0));
            assert_eq!(s.start.position(), crate::geometry::Vec2::new(1.0, 1.0));
            assert_eq!(s.goal, crate::geometry::Vec2::new(11.0, 11.0));
            assert!(!s.people.is_empty());
            let blocks: Vec<_> = s
                .obstacles
                .iter()
                .filter(|o| o.kind != crate::scenario::ObstacleKind::Wall)
                .collect();
            for (i, a) in blocks.iter().enumerate() {
                for b in &blocks[i + 1..] {
                    let d = crate::collision::rect_rect_distance(&a.rect, &b.rect);
                    assert!(
                        d >= 0.6 - 1e-4,
                        "{name}: blocks {:?} and {:?} are {d} m apart",
                        a.rect,
                        b.rect
                    );
                }
            }
        }
        let club = Scenario::load("club-room").unwrap();
        assert!((club.straight_line_m() - 5.5).abs() < 0.05);
        let hall = Scenario::load("hallway").unwrap();
        assert!((hall.straight_line_m() - 20.0).abs() < 1e-3);
        let loaded = Scenario::load("hallway-payload").unwrap();
        assert_eq!(loaded.robot.payload_kg, 20.0);
        assert_eq!(loaded.obstacles, hall.obstacles);
    }
}

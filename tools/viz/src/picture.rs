//! A world-coordinate canvas: metres onto pixels (y up, as on a map), the scenario's
//! floor, walls, blocks and people, the start and goal, paths and footprints, drawn
//! anti-aliased with tiny-skia. A [`crate::WorldFigure`] frames it with a title, metre
//! axes and a legend; [`scenario_legend`] names what [`Picture::of_scenario`] draws.

use sim::geometry::{Rect, Vec2};
use sim::scenario::{ObstacleKind, Scenario};
use tiny_skia::{Color, Pixmap};

use crate::VizError;
use crate::legend::{LegendEntry, Mark};
use crate::paint::{self, LineStyle, Rgba};

/// A world-coordinate canvas.
pub struct Picture {
    pub(crate) pixmap: Pixmap,
    pub(crate) px_per_m: f32,
    pub(crate) margin_px: f32,
    pub(crate) height_m: f32,
}

/// The floor's colour.
pub const FLOOR: Rgba = Rgba(248, 247, 242, 255);
/// The boundary walls' colour (past the scenario's own obstacles).
const BOUNDARY: Rgba = Rgba(60, 60, 60, 255);
const OUTLINE: Rgba = Rgba(40, 40, 40, 255);
/// People's routes: dashed lilac.
pub const ROUTE: LineStyle = LineStyle::dashed(Rgba(148, 103, 189, 160), 1.5);
const PERSON_FILL: Rgba = Rgba(148, 103, 189, 200);
const PERSON_OUTLINE: Rgba = Rgba(80, 40, 120, 255);
const GOAL_FILL: Rgba = Rgba(214, 39, 40, 70);

/// The colour an obstacle of `kind` is drawn in.
pub fn obstacle_color(kind: ObstacleKind) -> Rgba {
    match kind {
        ObstacleKind::Wall => Rgba(90, 90, 90, 255),
        ObstacleKind::Table => Rgba(166, 124, 82, 255),
        ObstacleKind::Pillar => Rgba(120, 120, 140, 255),
        ObstacleKind::Box => Rgba(196, 150, 90, 255),
        ObstacleKind::Block => Rgba(140, 140, 140, 255),
    }
}

fn kind_name(kind: ObstacleKind) -> &'static str {
    match kind {
        ObstacleKind::Wall => "wall",
        ObstacleKind::Table => "table",
        ObstacleKind::Pillar => "pillar",
        ObstacleKind::Box => "box (cargo)",
        ObstacleKind::Block => "block",
    }
}

/// The legend of what [`Picture::of_scenario`] draws for `s`: the outer walls, each kind of
/// obstacle the scenario has, people and their routes if it has any, the start and the goal
/// region.
pub fn scenario_legend(s: &Scenario) -> Vec<LegendEntry> {
    let patch = |label: &str, fill| {
        LegendEntry::new(
            label,
            Mark::Patch {
                fill,
                outline: Some(OUTLINE),
            },
        )
    };
    let mut v = Vec::new();
    if s.boundary_walls {
        v.push(patch("outer wall", BOUNDARY));
    }
    for kind in [
        ObstacleKind::Wall,
        ObstacleKind::Table,
        ObstacleKind::Pillar,
        ObstacleKind::Box,
        ObstacleKind::Block,
    ] {
        if s.obstacles.iter().any(|o| o.kind == kind) {
            v.push(patch(kind_name(kind), obstacle_color(kind)));
        }
    }
    if !s.people.is_empty() {
        v.push(LegendEntry::new(
            "person (at the start)",
            Mark::Disc {
                fill: PERSON_FILL,
                outline: Some(PERSON_OUTLINE),
            },
        ));
        v.push(LegendEntry::new("person's route", Mark::Line(ROUTE)));
    }
    v.push(LegendEntry::new(
        "start (robot footprint)",
        Mark::Patch {
            fill: Rgba::BLUE.with_alpha(90),
            outline: Some(Rgba::BLUE),
        },
    ));
    v.push(LegendEntry::new(
        format!("goal region ({:.2} m)", s.goal_tolerance),
        Mark::Disc {
            fill: GOAL_FILL,
            outline: Some(Rgba::RED),
        },
    ));
    v
}

impl Picture {
    /// A blank canvas for a `width_m` x `height_m` world at `px_per_m` pixels a metre.
    pub fn new(width_m: f32, height_m: f32, px_per_m: f32) -> Result<Self, VizError> {
        let margin_px = 16.0;
        let w = (width_m * px_per_m + 2.0 * margin_px).ceil();
        let h = (height_m * px_per_m + 2.0 * margin_px).ceil();
        let (wi, hi) = (w as u32, h as u32);
        if !(w.is_finite() && h.is_finite()) || wi > 8192 || hi > 8192 {
            return Err(VizError::Size {
                width: wi,
                height: hi,
            });
        }
        let mut pixmap = Pixmap::new(wi, hi).ok_or(VizError::Size {
            width: wi,
            height: hi,
        })?;
        pixmap.fill(Color::from_rgba8(255, 255, 255, 255));
        Ok(Self {
            pixmap,
            px_per_m,
            margin_px,
            height_m,
        })
    }

    /// A picture of a scenario: its floor, walls, obstacles, people's routes and positions
    /// at their start phase, start pose and goal. Sized to at most 1200 px a side.
    pub fn of_scenario(s: &Scenario, max_px_per_m: f32) -> Self {
        let px = max_px_per_m.min(1200.0 / s.width.max(s.height)).max(1.0);
        let mut pic = Self::new(s.width, s.height, px).unwrap_or_else(|_| {
            // Unreachable for validated scenarios (at most 500 m a side).
            Self::new(1.0, 1.0, 1.0).expect("1 x 1 m picture")
        });
        pic.floor(s);
        pic.obstacles(s);
        pic.routes(s);
        pic.start_and_goal(s);
        pic
    }

    /// Pixel coordinates of a world point.
    pub fn to_px(&self, p: Vec2) -> (f32, f32) {
        (
            self.margin_px + p.x * self.px_per_m,
            self.margin_px + (self.height_m - p.y) * self.px_per_m,
        )
    }

    /// The world point at pixel coordinates (the inverse of [`Picture::to_px`]).
    pub fn to_world(&self, (x, y): (f32, f32)) -> Vec2 {
        Vec2::new(
            (x - self.margin_px) / self.px_per_m,
            self.height_m - (y - self.margin_px) / self.px_per_m,
        )
    }

    pub fn width_px(&self) -> u32 {
        self.pixmap.width()
    }

    pub fn height_px(&self) -> u32 {
        self.pixmap.height()
    }

    fn px(&self, pts: &[Vec2]) -> Vec<(f32, f32)> {
        pts.iter().map(|p| self.to_px(*p)).collect()
    }

    /// A filled rectangle (an obstacle or a footprint).
    pub fn rect(&mut self, r: &Rect, fill: Rgba, outline: Option<Rgba>) {
        let pts = self.px(&r.corners());
        paint::polygon(
            &mut self.pixmap,
            &pts,
            Some(fill),
            outline.map(|c| (c, 1.0)),
        );
    }

    /// A disc of radius `r_m` metres.
    pub fn disc(&mut self, c: Vec2, r_m: f32, fill: Rgba, outline: Option<Rgba>) {
        let at = self.to_px(c);
        paint::disc(&mut self.pixmap, at, r_m * self.px_per_m, fill, outline);
    }

    /// A path in `style`.
    pub fn line(&mut self, pts: &[Vec2], style: &LineStyle) {
        let pts = self.px(pts);
        paint::polyline(&mut self.pixmap, &pts, style);
    }

    /// A solid path (a trajectory).
    pub fn path(&mut self, pts: &[Vec2], color: Rgba, width_px: f32) {
        self.line(pts, &LineStyle::solid(color, width_px));
    }

    /// A dashed path (a plan or a route).
    pub fn dashed_path(&mut self, pts: &[Vec2], color: Rgba, width_px: f32) {
        self.line(pts, &LineStyle::dashed(color, width_px));
    }

    fn floor(&mut self, s: &Scenario) {
        let floor = [
            Vec2::new(0.0, 0.0),
            Vec2::new(s.width, 0.0),
            Vec2::new(s.width, s.height),
            Vec2::new(0.0, s.height),
        ];
        let pts = self.px(&floor);
        paint::polygon(&mut self.pixmap, &pts, Some(FLOOR), None);
        // A 1 m grid, faint, for scale (the figure's axis ticks fall on it).
        let grey = Rgba(225, 225, 225, 255);
        for x in 1..s.width.ceil() as i32 {
            let x = x as f32;
            self.path(&[Vec2::new(x, 0.0), Vec2::new(x, s.height)], grey, 1.0);
        }
        for y in 1..s.height.ceil() as i32 {
            let y = y as f32;
            self.path(&[Vec2::new(0.0, y), Vec2::new(s.width, y)], grey, 1.0);
        }
    }

    fn obstacles(&mut self, s: &Scenario) {
        for (i, r) in s.solid_rects().iter().enumerate() {
            // Past the scenario's own obstacles come the boundary walls.
            let color = s
                .obstacles
                .get(i)
                .map_or(BOUNDARY, |o| obstacle_color(o.kind));
            self.rect(r, color, Some(OUTLINE));
        }
    }

    fn routes(&mut self, s: &Scenario) {
        let world = sim::world::World::new(s, 0);
        for (spec, walker) in s.people.iter().zip(world.people()) {
            let mut route = spec.route.clone();
            if spec.closed && route.len() > 1 {
                route.push(route[0]);
            }
            self.line(&route, &ROUTE);
            self.person(walker.position(), walker.radius);
        }
    }

    /// A person (a disc in purple).
    pub fn person(&mut self, at: Vec2, radius: f32) {
        self.disc(at, radius, PERSON_FILL, Some(PERSON_OUTLINE));
    }

    fn start_and_goal(&mut self, s: &Scenario) {
        let body = Rect {
            center: s.start.position(),
            size: Vec2::new(s.robot.length, s.robot.width),
            yaw: s.start.theta,
        };
        self.footprint(&body, Rgba::BLUE);
        self.goal(s.goal, s.goal_tolerance);
    }

    /// A goal region of radius `r_m` with its centre marked.
    pub fn goal(&mut self, at: Vec2, r_m: f32) {
        self.disc(at, r_m, GOAL_FILL, Some(Rgba::RED));
        self.disc(at, 0.06, Rgba::RED, None);
    }

    /// A cross of `size_m` metres across (where an episode ended in a collision).
    pub fn cross(&mut self, at: Vec2, size_m: f32, color: Rgba, width_px: f32) {
        let h = size_m * 0.5;
        for (a, b) in [((-h, -h), (h, h)), ((-h, h), (h, -h))] {
            self.path(
                &[
                    Vec2::new(at.x + a.0, at.y + a.1),
                    Vec2::new(at.x + b.0, at.y + b.1),
                ],
                color,
                width_px,
            );
        }
    }

    /// The robot's footprint with a heading tick.
    pub fn footprint(&mut self, body: &Rect, color: Rgba) {
        self.rect(body, color.with_alpha(90), Some(color));
        let nose = body
            .pose()
            .transform_point(Vec2::new(body.size.x * 0.5, 0.0));
        self.path(&[body.center, nose], color, 2.0);
    }

    /// The colour of one pixel (for tests).
    pub fn pixel(&self, x: u32, y: u32) -> Option<Rgba> {
        self.pixmap.pixel(x, y).map(|c| {
            let c = c.demultiply();
            Rgba(c.red(), c.green(), c.blue(), c.alpha())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obstacles_land_where_they_are() {
        let s = Scenario::load("hallway").unwrap();
        let pic = Picture::of_scenario(&s, 40.0);
        // The cargo box centre (11, 1.6) is box-coloured; a free point (6.5, 1.55) is floor.
        let (x, y) = pic.to_px(Vec2::new(11.0, 1.6));
        assert_eq!(
            pic.pixel(x as u32, y as u32),
            Some(obstacle_color(ObstacleKind::Box))
        );
        let (x, y) = pic.to_px(Vec2::new(6.5, 1.55));
        assert_eq!(pic.pixel(x as u32, y as u32), Some(FLOOR));
        let back = pic.to_world(pic.to_px(Vec2::new(6.5, 1.55)));
        assert!((back.x - 6.5).abs() < 1e-4 && (back.y - 1.55).abs() < 1e-4);
    }

    #[test]
    fn the_scenario_legend_names_what_is_there() {
        let hallway = Scenario::load("hallway").unwrap();
        let labels: Vec<String> = scenario_legend(&hallway)
            .into_iter()
            .map(|e| e.label)
            .collect();
        assert!(labels.iter().any(|l| l == "box (cargo)"), "{labels:?}");
        assert!(labels.iter().any(|l| l == "person's route"), "{labels:?}");
        assert!(!labels.iter().any(|l| l == "table"), "{labels:?}");
        assert!(labels.last().unwrap().starts_with("goal region"));
    }

    #[test]
    fn absurd_sizes_are_refused() {
        assert!(Picture::new(1e6, 1.0, 100.0).is_err());
        assert!(Picture::new(f32::NAN, 1.0, 100.0).is_err());
    }
}

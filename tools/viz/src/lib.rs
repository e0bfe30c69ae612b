//! # viz: pictures of floe worlds
//!
//! A [`Picture`] maps world metres onto a PNG (y up, as on a map) and draws the
//! scenario's walls, blocks and people, the start and goal, paths and footprints, with
//! tiny-skia. `floe scenario show`, `floe up` and `floe eval` draw through it.
//!
//! ```
//! use sim::scenario::Scenario;
//! let s = Scenario::load("club-room").unwrap();
//! let mut pic = viz::Picture::of_scenario(&s, 60.0);
//! pic.path(&[s.start.position(), s.goal], viz::Rgba::BLUE, 2.0);
//! let png = pic.encode_png().unwrap();
//! assert_eq!(&png[1..4], b"PNG");
//! ```

use sim::geometry::{Rect, Vec2};
use sim::scenario::{ObstacleKind, Scenario};
use tiny_skia::{
    Color, FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Stroke, StrokeDash, Transform,
};

/// A colour, 8 bits a channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgba(pub u8, pub u8, pub u8, pub u8);

impl Rgba {
    pub const BLACK: Self = Self(20, 20, 20, 255);
    pub const BLUE: Self = Self(31, 119, 180, 255);
    pub const ORANGE: Self = Self(255, 127, 14, 255);
    pub const GREEN: Self = Self(44, 160, 44, 255);
    pub const RED: Self = Self(214, 39, 40, 255);
    pub const PURPLE: Self = Self(148, 103, 189, 255);
    pub const GREY: Self = Self(127, 127, 127, 255);

    /// A palette for overlaid series (policies, trajectories).
    pub const SERIES: [Self; 5] = [
        Self::BLUE,
        Self::ORANGE,
        Self::GREEN,
        Self::PURPLE,
        Self::RED,
    ];

    pub fn with_alpha(self, a: u8) -> Self {
        Self(self.0, self.1, self.2, a)
    }

    fn paint(self) -> Paint<'static> {
        let mut p = Paint::default();
        p.set_color_rgba8(self.0, self.1, self.2, self.3);
        p.anti_alias = true;
        p
    }
}

/// Why a picture could not be written.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("picture of {width} x {height} pixels is not possible")]
    Size { width: u32, height: u32 },
    #[error("cannot encode the PNG: {0}")]
    Encode(String),
    #[error("cannot write {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
}

/// A world-coordinate canvas.
pub struct Picture {
    pixmap: Pixmap,
    px_per_m: f32,
    margin_px: f32,
    height_m: f32,
}

fn stroke(width: f32) -> Stroke {
    Stroke {
        width,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Stroke::default()
    }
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

    pub fn width_px(&self) -> u32 {
        self.pixmap.width()
    }

    pub fn height_px(&self) -> u32 {
        self.pixmap.height()
    }

    /// The pixel-space path through `pts`, closed or open.
    fn path_through(&self, pts: &[Vec2], closed: bool) -> Option<tiny_skia::Path> {
        let mut pb = PathBuilder::new();
        for (i, p) in pts.iter().enumerate() {
            let (x, y) = self.to_px(*p);
            if i == 0 {
                pb.move_to(x, y);
            } else {
                pb.line_to(x, y);
            }
        }
        if closed {
            pb.close();
        }
        pb.finish()
    }

    fn polygon(&mut self, pts: &[Vec2], fill: Option<Rgba>, outline: Option<(Rgba, f32)>) {
        let Some(path) = self.path_through(pts, true) else {
            return;
        };
        if let Some(c) = fill {
            self.pixmap.fill_path(
                &path,
                &c.paint(),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
        if let Some((c, w)) = outline {
            self.pixmap
                .stroke_path(&path, &c.paint(), &stroke(w), Transform::identity(), None);
        }
    }

    /// A filled rectangle (an obstacle or a footprint).
    pub fn rect(&mut self, r: &Rect, fill: Rgba, outline: Option<Rgba>) {
        self.polygon(&r.corners(), Some(fill), outline.map(|c| (c, 1.0)));
    }

    /// A disc of radius `r_m` metres.
    pub fn disc(&mut self, c: Vec2, r_m: f32, fill: Rgba, outline: Option<Rgba>) {
        let (x, y) = self.to_px(c);
        let Some(path) = PathBuilder::from_circle(x, y, (r_m * self.px_per_m).max(1.0)) else {
            return;
        };
        self.pixmap.fill_path(
            &path,
            &fill.paint(),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
        if let Some(o) = outline {
            self.pixmap
                .stroke_path(&path, &o.paint(), &stroke(1.5), Transform::identity(), None);
        }
    }

    fn polyline(&mut self, pts: &[Vec2], color: Rgba, width_px: f32, dashed: bool) {
        if pts.len() < 2 {
            return;
        }
        let Some(path) = self.path_through(pts, false) else {
            return;
        };
        let mut s = stroke(width_px);
        if dashed {
            s.dash = StrokeDash::new(vec![6.0, 5.0], 0.0);
        }
        self.pixmap
            .stroke_path(&path, &color.paint(), &s, Transform::identity(), None);
    }

    /// A solid path (a trajectory).
    pub fn path(&mut self, pts: &[Vec2], color: Rgba, width_px: f32) {
        self.polyline(pts, color, width_px, false);
    }

    /// A dashed path (a plan or a route).
    pub fn dashed_path(&mut self, pts: &[Vec2], color: Rgba, width_px: f32) {
        self.polyline(pts, color, width_px, true);
    }

    fn floor(&mut self, s: &Scenario) {
        let floor = [
            Vec2::new(0.0, 0.0),
            Vec2::new(s.width, 0.0),
            Vec2::new(s.width, s.height),
            Vec2::new(0.0, s.height),
        ];
        self.polygon(&floor, Some(Rgba(248, 247, 242, 255)), None);
        // A 1 m grid, faint, for scale.
        let grey = Rgba(225, 225, 225, 255);
        for x in 1..s.width.ceil() as i32 {
            let x = x as f32;
            self.polyline(
                &[Vec2::new(x, 0.0), Vec2::new(x, s.height)],
                grey,
                1.0,
                false,
            );
        }
        for y in 1..s.height.ceil() as i32 {
            let y = y as f32;
            self.polyline(
                &[Vec2::new(0.0, y), Vec2::new(s.width, y)],
                grey,
                1.0,
                false,
            );
        }
    }

    fn obstacles(&mut self, s: &Scenario) {
        for (i, r) in s.solid_rects().iter().enumerate() {
            // Past the scenario's own obstacles come the boundary walls.
            let color = match s.obstacles.get(i).map(|o| o.kind) {
                None => Rgba(60, 60, 60, 255),
                Some(ObstacleKind::Wall) => Rgba(90, 90, 90, 255),
                Some(ObstacleKind::Table) => Rgba(166, 124, 82, 255),
                Some(ObstacleKind::Pillar) => Rgba(120, 120, 140, 255),
                Some(ObstacleKind::Box) => Rgba(196, 150, 90, 255),
                Some(ObstacleKind::Block) => Rgba(140, 140, 140, 255),
            };
            self.rect(r, color, Some(Rgba(40, 40, 40, 255)));
        }
    }

    fn routes(&mut self, s: &Scenario) {
        let world = sim::world::World::new(s, 0);
        for (spec, walker) in s.people.iter().zip(world.people()) {
            let mut route = spec.route.clone();
            if spec.closed && route.len() > 1 {
                route.push(route[0]);
            }
            self.dashed_path(&route, Rgba::PURPLE.with_alpha(160), 1.5);
            self.person(walker.position(), walker.radius);
        }
    }

    /// A person (a disc in purple).
    pub fn person(&mut self, at: Vec2, radius: f32) {
        self.disc(
            at,
            radius,
            Rgba::PURPLE.with_alpha(200),
            Some(Rgba(80, 40, 120, 255)),
        );
    }

    fn start_and_goal(&mut self, s: &Scenario) {
        let body = Rect {
            center: s.start.position(),
            size: Vec2::new(s.robot.length, s.robot.width),
            yaw: s.start.theta,
        };
        self.footprint(&body, Rgba::BLUE);
        self.disc(
            s.goal,
            s.goal_tolerance,
            Rgba::RED.with_alpha(70),
            Some(Rgba::RED),
        );
        self.disc(s.goal, 0.06, Rgba::RED, None);
    }

    /// The robot's footprint with a heading tick.
    pub fn footprint(&mut self, body: &Rect, color: Rgba) {
        self.rect(body, color.with_alpha(90), Some(color));
        let nose = body
            .pose()
            .transform_point(Vec2::new(body.size.x * 0.5, 0.0));
        self.polyline(&[body.center, nose], color, 2.0, false);
    }

    /// The PNG bytes.
    pub fn encode_png(&self) -> Result<Vec<u8>, VizError> {
        self.pixmap
            .encode_png()
            .map_err(|e| VizError::Encode(e.to_string()))
    }

    /// Writes the PNG to `path`.
    pub fn save_png(&self, path: &std::path::Path) -> Result<(), VizError> {
        let bytes = self.encode_png()?;
        std::fs::write(path, bytes).map_err(|source| VizError::Write {
            path: path.display().to_string(),
            source,
        })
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
        assert_eq!(pic.pixel(x as u32, y as u32), Some(Rgba(196, 150, 90, 255)));
        let (x, y) = pic.to_px(Vec2::new(6.5, 1.55));
        assert_eq!(
            pic.pixel(x as u32, y as u32),
            Some(Rgba(248, 247, 242, 255))
        );
    }

    #[test]
    fn absurd_sizes_are_refused() {
        assert!(Picture::new(1e6, 1.0, 100.0).is_err());
        assert!(Picture::new(f32::NAN, 1.0, 100.0).is_err());
    }
}

//! # floe-map: what SLAM-lite sees
//!
//! A [`Snapshot`] of the stack (the grid, the pose estimate, the trajectory occupancy, the
//! goal and the last action) drawn as a PNG ([`picture`]) or as text for a terminal
//! ([`text`]):
//!
//! - the grid: unknown cells grey, free light, occupied dark (by occupancy probability);
//! - the robot's footprint at the pose estimate, with a heading tick;
//! - its five candidate trajectories (each action held for the horizon), coloured by their
//!   Priority occupancy from green (0, clear) through yellow to red (1, blocked), over a wide
//!   translucent band coloured by their Support occupancy; the chosen action drawn thicker,
//!   actions the safety shield masked dashed;
//! - the goal, a red disc.
//!
//! The tool itself is [`run::run`]: its command line is [`cli`], its taps [`feed`], its
//! errors [`error`].
//!
//! ```
//! use floe_map::{Snapshot, picture, text};
//! use shared_types::{OccupancyGrid, Pose2D};
//!
//! let mut grid = OccupancyGrid::new_boxed();
//! grid.set_geometry(0.05, -6.4, -6.4);
//! let (ix, iy) = grid.world_to_cell(1.0, 0.0).unwrap();
//! *grid.cell_mut(ix, iy).unwrap() = 60;
//! let snap = Snapshot { pose: Some(Pose2D::default()), ..Snapshot::new(grid) };
//! let pic = picture(&snap).unwrap();
//! assert!(pic.width_px() > 1000);
//! let t = text(&snap, 64, false);
//! assert!(t.contains('#') && t.contains('>'));
//! ```

pub mod cli;
pub mod error;
pub mod feed;
pub mod run;

use shared_types::{ACTIONS, Action, Goal, OccupancyGrid, Pose2D, TrajectoryOccupancy};
use sim::geometry::{Pose2, Rect, Vec2};
use sim::robot::{RobotParams, action_twist};
use sim::trajectory::{HORIZON_S, Trajectories};
use viz::{Picture, Rgba, VizError};

/// What the map shows.
pub struct Snapshot {
    /// The occupancy grid.
    pub grid: Box<OccupancyGrid>,
    /// The robot's pose (the SLAM estimate, unless chosen otherwise).
    pub pose: Option<Pose2D>,
    /// Priority/Support occupancy of the five candidate trajectories.
    pub occupancy: Option<TrajectoryOccupancy>,
    /// The navigation goal.
    pub goal: Option<Goal>,
    /// The policy's last decision.
    pub action: Option<Action>,
    /// The robot's dimensions.
    pub robot: RobotParams,
}

impl Snapshot {
    /// A snapshot of `grid` alone.
    pub fn new(grid: Box<OccupancyGrid>) -> Self {
        Self {
            grid,
            pose: None,
            occupancy: None,
            goal: None,
            action: None,
            robot: RobotParams::default(),
        }
    }

    /// The grid's extent in use, cells, and its resolution, if the geometry is sane.
    pub fn geometry(&self) -> Option<(usize, usize, f32)> {
        let g = &self.grid;
        let (w, h, r) = (g.width as usize, g.height as usize, g.resolution_m);
        (w > 0
            && h > 0
            && w * h <= shared_types::GRID_CELLS
            && r.is_finite()
            && r > 0.0
            && g.origin_x.is_finite()
            && g.origin_y.is_finite())
        .then_some((w, h, r))
    }

    /// The five candidate trajectories placed at the pose: world points per action, starting
    /// at the robot.
    pub fn trajectories(&self) -> Vec<Vec<(f64, f64)>> {
        let Some(p) = self.pose.filter(|p| p.x.is_finite() && p.y.is_finite()) else {
            return vec![];
        };
        let t = Trajectories::new(HORIZON_S, 0.1);
        let at = Pose2::new(p.x as f32, p.y as f32, p.theta as f32);
        (0..ACTIONS)
            .map(|a| {
                std::iter::once((p.x, p.y))
                    .chain(t.samples(a).iter().map(|s| {
                        let w = Trajectories::to_world(at, *s);
                        (f64::from(w.x), f64::from(w.y))
                    }))
                    .collect()
            })
            .collect()
    }
}

/// Green (0) - yellow (0.5) - red (1), for occupancy values; grey for a non-finite value.
pub fn ramp(v: f32) -> Rgba {
    if !v.is_finite() {
        return Rgba::GREY;
    }
    let v = v.clamp(0.0, 1.0);
    let lerp = |a: u8, b: u8, t: f32| (f32::from(a) + (f32::from(b) - f32::from(a)) * t) as u8;
    let (g, y, r) = ((44, 160, 44), (230, 190, 30), (214, 39, 40));
    let (a, b, t) = if v < 0.5 {
        (g, y, v * 2.0)
    } else {
        (y, r, v * 2.0 - 1.0)
    };
    Rgba(lerp(a.0, b.0, t), lerp(a.1, b.1, t), lerp(a.2, b.2, t), 255)
}

/// Grey level of a cell: unknown mid-grey, then white (surely free) to black (surely
/// occupied) in 16 steps, so runs of similar cells become one rectangle.
fn shade(log_odds: i8) -> u8 {
    if log_odds == 0 {
        return UNKNOWN_GREY;
    }
    let p = floe_slam::probability(log_odds);
    let level = (((0.8 - p) / 0.6).clamp(0.0, 1.0) * 15.0).round() as u8;
    level * 17
}

/// The grey of unknown cells.
pub const UNKNOWN_GREY: u8 = 190;

/// The map as a picture, 4 pixels a cell (fewer for a grid larger than 1024 cells).
pub fn picture(s: &Snapshot) -> Result<Picture, VizError> {
    let Some((w, h, res)) = s.geometry() else {
        return Err(VizError::Size {
            width: s.grid.width,
            height: s.grid.height,
        });
    };
    let cell_px = (4096 / w.max(h)).clamp(1, 4) as f32;
    let mut pic = Picture::new(w as f32 * res, h as f32 * res, cell_px / res)?;
    let (ox, oy) = (s.grid.origin_x, s.grid.origin_y);
    let local = |x: f64, y: f64| Vec2::new((x - ox) as f32, (y - oy) as f32);
    for iy in 0..h {
        let row = &s.grid.cells[iy * w..(iy + 1) * w];
        let mut ix = 0;
        while ix < w {
            let v = shade(row[ix]);
            let mut end = ix + 1;
            while end < w && shade(row[end]) == v {
                end += 1;
            }
            if v != 255 {
                let grey = Rgba(v, v, v, 255);
                let r = Rect {
                    center: Vec2::new((ix + end) as f32 * 0.5 * res, (iy as f32 + 0.5) * res),
                    size: Vec2::new((end - ix) as f32 * res, res),
                    yaw: 0.0,
                };
                pic.rect(&r, grey, None);
            }
            ix = end;
        }
    }
    if let Some(p) = s.pose.filter(|p| p.x.is_finite() && p.y.is_finite()) {
        let body = Rect {
            center: local(p.x, p.y),
            size: Vec2::new(s.robot.length, s.robot.width),
            yaw: p.theta as f32,
        };
        pic.footprint(&body, Rgba::BLUE);
    }
    let trajectories = s.trajectories();
    let occ = s.occupancy;
    let chosen = s.action.map(|a| a.index as usize);
    // support bands first, then the priority paths on top
    for (a, pts) in trajectories.iter().enumerate() {
        let pts: Vec<Vec2> = pts.iter().map(|p| local(p.0, p.1)).collect();
        let support = occ.map_or(f32::NAN, |o| o.support[a]);
        pic.path(&pts, ramp(support).with_alpha(70), 14.0);
    }
    for (a, pts) in trajectories.iter().enumerate() {
        let pts: Vec<Vec2> = pts.iter().map(|p| local(p.0, p.1)).collect();
        let color = ramp(occ.map_or(f32::NAN, |o| o.priority[a]));
        let width = if chosen == Some(a) { 5.0 } else { 3.0 };
        if s.action.is_some_and(|x| x.is_masked(a)) {
            pic.dashed_path(&pts, color, width);
        } else {
            pic.path(&pts, color, width);
        }
    }
    if let Some(g) = s.goal.filter(|g| g.x.is_finite() && g.y.is_finite()) {
        let c = local(g.x, g.y);
        pic.disc(c, 0.25, Rgba::RED.with_alpha(70), Some(Rgba::RED));
        pic.disc(c, 0.06, Rgba::RED, None);
    }
    Ok(pic)
}

/// The map as a figure: [`picture`] titled `title`, with map-frame metre axes and a legend
/// of what it shows (the grid's shades always; the robot, its trajectories and the goal
/// when the snapshot has them).
pub fn figure(s: &Snapshot, title: &str) -> Result<viz::Rendered, VizError> {
    use viz::{LegendEntry, Mark};
    let pic = picture(s)?;
    let grey = |v: u8| Rgba(v, v, v, 255);
    let mut legend = vec![
        LegendEntry::patch("unknown cell", grey(UNKNOWN_GREY)),
        LegendEntry::new(
            "free cell (p(occupied) < 0.2)",
            Mark::Patch {
                fill: Rgba(255, 255, 255, 255),
                outline: Some(grey(UNKNOWN_GREY)),
            },
        ),
        LegendEntry::patch("occupied cell (p > 0.8; greys between)", grey(0)),
    ];
    let pose = s.pose.filter(|p| p.x.is_finite() && p.y.is_finite());
    if pose.is_some() {
        legend.push(LegendEntry::new(
            "robot at the pose estimate",
            Mark::Patch {
                fill: Rgba::BLUE.with_alpha(90),
                outline: Some(Rgba::BLUE),
            },
        ));
        if s.occupancy.is_some() {
            legend.push(LegendEntry::line(
                "trajectory, Priority 0 (clear)",
                ramp(0.0),
                3.0,
            ));
            legend.push(LegendEntry::line(
                "trajectory, Priority 0.5",
                ramp(0.5),
                3.0,
            ));
            legend.push(LegendEntry::line(
                "trajectory, Priority 1 (blocked)",
                ramp(1.0),
                3.0,
            ));
            legend.push(LegendEntry::line(
                "wide band: Support, same colours",
                ramp(0.0).with_alpha(70),
                14.0,
            ));
        } else {
            legend.push(LegendEntry::line(
                "trajectory (no occupancy yet)",
                ramp(f32::NAN),
                3.0,
            ));
            legend.push(LegendEntry::line(
                "wide band: Support (none yet)",
                ramp(f32::NAN).with_alpha(70),
                14.0,
            ));
        }
        if let Some(a) = s.action {
            legend.push(LegendEntry::line(
                format!("chosen: action {} (thicker line)", a.index),
                Rgba::GREY,
                5.0,
            ));
            if (0..ACTIONS).any(|i| a.is_masked(i)) {
                legend.push(LegendEntry::dashed(
                    "masked by the safety shield (dashed)",
                    Rgba::GREY,
                    3.0,
                ));
            }
        }
    }
    if s.goal.is_some_and(|g| g.x.is_finite() && g.y.is_finite()) {
        legend.push(LegendEntry::new(
            "goal",
            Mark::Disc {
                fill: Rgba::RED.with_alpha(70),
                outline: Some(Rgba::RED),
            },
        ));
    }
    let g = &s.grid;
    let mut sub = format!(
        "{} x {} cells of {:.2} m",
        g.width, g.height, g.resolution_m
    );
    if let Some(p) = pose {
        sub.push_str(&format!(
            "; pose ({:.2}, {:.2}) m, heading {:.0} deg",
            p.x,
            p.y,
            p.theta.to_degrees()
        ));
    }
    viz::WorldFigure::new(&pic, title)
        .subtitle(sub)
        .axes_origin(g.origin_x, g.origin_y)
        .legend(legend)
        .render()
}

fn heading_char(theta: f64) -> char {
    let a = theta.rem_euclid(std::f64::consts::TAU);
    match ((a / std::f64::consts::FRAC_PI_4).round() as i64).rem_euclid(8) {
        0 => '>',
        1..=3 => '^',
        4 => '<',
        _ => 'v',
    }
}

fn ansi_color(c: Rgba) -> String {
    format!("\x1b[38;2;{};{};{}m", c.0, c.1, c.2)
}

/// The map as text, `cols` characters wide (a character is twice as tall as wide, so the
/// map is `cols / 2` lines): `#` occupied, `.` free, blank unknown, the robot as an arrow
/// (`> ^ < v` by heading), the trajectories as their action digits, `G` the goal; then one
/// line per action with its occupancy. With `color`, ANSI colours for the trajectories.
pub fn text(s: &Snapshot, cols: usize, color: bool) -> String {
    let Some((w, h, res)) = s.geometry() else {
        return "the grid has no valid geometry (width, height or resolution is 0 or not finite)\n"
            .to_owned();
    };
    let cols = cols.clamp(8, 1000);
    let rows = (cols / 2).max(4);
    let (cw, ch) = (w as f64 / cols as f64, h as f64 / rows as f64);
    let mut canvas: Vec<Vec<(char, Option<Rgba>)>> = (0..rows)
        .map(|r| {
            // row 0 of the text is the top of the map (largest y)
            let y0 = ((rows - 1 - r) as f64 * ch) as usize;
            let y1 = (((rows - r) as f64 * ch) as usize).clamp(y0 + 1, h);
            (0..cols)
                .map(|c| {
                    let x0 = (c as f64 * cw) as usize;
                    let x1 = (((c + 1) as f64 * cw) as usize).clamp(x0 + 1, w);
                    let (mut occ, mut free) = (false, false);
                    for iy in y0..y1 {
                        for v in &s.grid.cells[iy * w + x0..iy * w + x1] {
                            occ |= *v > 20;
                            free |= *v < 0;
                        }
                    }
                    (
                        if occ {
                            '#'
                        } else if free {
                            '.'
                        } else {
                            ' '
                        },
                        None,
                    )
                })
                .collect()
        })
        .collect();
    let (ox, oy) = (s.grid.origin_x, s.grid.origin_y);
    let to_cell = |x: f64, y: f64| -> Option<(usize, usize)> {
        let cx = ((x - ox) / f64::from(res) / cw).floor();
        let cy = ((y - oy) / f64::from(res) / ch).floor();
        (cx >= 0.0 && cy >= 0.0 && (cx as usize) < cols && (cy as usize) < rows)
            .then(|| (cx as usize, rows - 1 - cy as usize))
    };
    let occ = s.occupancy;
    for (a, pts) in s.trajectories().iter().enumerate() {
        let digit = char::from(b'0' + a as u8);
        let col = occ.map(|o| ramp(o.priority[a]));
        for p in pts.iter().skip(3) {
            if let Some((c, r)) = to_cell(p.0, p.1) {
                canvas[r][c] = (digit, col);
            }
        }
    }
    if let Some(g) = s.goal
        && let Some((c, r)) = to_cell(g.x, g.y)
    {
        canvas[r][c] = ('G', Some(Rgba::RED));
    }
    if let Some(p) = s.pose
        && let Some((c, r)) = to_cell(p.x, p.y)
    {
        canvas[r][c] = (heading_char(p.theta), Some(Rgba::BLUE));
    }
    let mut out = String::new();
    let border = format!("+{}+\n", "-".repeat(cols));
    out.push_str(&border);
    for row in &canvas {
        out.push('|');
        for (ch, col) in row {
            match (col, color) {
                (Some(c), true) => {
                    out.push_str(&ansi_color(*c));
                    out.push(*ch);
                    out.push_str("\x1b[0m");
                }
                _ => out.push(*ch),
            }
        }
        out.push_str("|\n");
    }
    out.push_str(&border);
    out.push_str(&legend(s));
    out
}

/// Text lines under the map: geometry, pose, goal, and per action its angular velocity,
/// Priority and Support occupancy, whether it was chosen or masked.
pub fn legend(s: &Snapshot) -> String {
    let g = &s.grid;
    let mut out = format!(
        "grid {} x {} cells of {} m, lower-left corner ({:.2}, {:.2})\n",
        g.width, g.height, g.resolution_m, g.origin_x, g.origin_y
    );
    match s.pose {
        Some(p) => out.push_str(&format!(
            "robot at ({:.2}, {:.2}) heading {:.1} deg\n",
            p.x,
            p.y,
            p.theta.to_degrees()
        )),
        None => out.push_str("robot: no pose yet\n"),
    }
    if let Some(goal) = s.goal {
        let d = s
            .pose
            .map(|p| format!(", {:.2} m away", p.distance_to(goal.x, goal.y)))
            .unwrap_or_default();
        out.push_str(&format!("goal at ({:.2}, {:.2}){d}\n", goal.x, goal.y));
    }
    for a in 0..ACTIONS {
        let (_, omega) = action_twist(a);
        let values = s
            .occupancy
            .map_or("priority -     support -".to_owned(), |o| {
                format!("priority {:.2}  support {:.2}", o.priority[a], o.support[a])
            });
        let mut tags = String::new();
        if let Some(x) = s.action {
            if x.index as usize == a {
                tags.push_str("  <- chosen");
            }
            if x.is_masked(a) {
                tags.push_str("  (masked by the shield)");
            }
        }
        out.push_str(&format!("action {a} ({omega:+.2} rad/s): {values}{tags}\n"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_ends() {
        assert_eq!(ramp(0.0), Rgba(44, 160, 44, 255));
        assert_eq!(ramp(1.0), Rgba(214, 39, 40, 255));
        assert_eq!(ramp(f32::NAN), Rgba::GREY);
        assert_eq!(heading_char(0.0), '>');
        assert_eq!(heading_char(std::f64::consts::PI), '<');
        assert_eq!(heading_char(-std::f64::consts::FRAC_PI_2), 'v');
    }

    #[test]
    fn bad_geometry_is_no_panic() {
        let mut g = OccupancyGrid::new_boxed();
        g.width = 5000;
        g.height = 5000;
        g.resolution_m = f32::NAN;
        let s = Snapshot::new(g);
        assert!(picture(&s).is_err());
        assert!(text(&s, 80, false).contains("no valid geometry"));
    }
}

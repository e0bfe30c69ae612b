//! Pixel-space drawing on a tiny-skia pixmap: the strokes, fills and discs that world
//! pictures and legend marks share, so a legend's sample looks exactly like what it names.

use tiny_skia::{
    FillRule, LineCap, LineJoin, Paint, Path, PathBuilder, Pixmap, Stroke, StrokeDash, Transform,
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

    pub(crate) fn paint(self) -> Paint<'static> {
        let mut p = Paint::default();
        p.set_color_rgba8(self.0, self.1, self.2, self.3);
        p.anti_alias = true;
        p
    }

    /// The same colour for plotters (alpha kept as opacity).
    pub(crate) fn plotters(self) -> plotters::style::RGBAColor {
        plotters::style::RGBAColor(self.0, self.1, self.2, f64::from(self.3) / 255.0)
    }
}

/// How a line is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineStyle {
    pub color: Rgba,
    pub width_px: f32,
    pub dashed: bool,
}

impl LineStyle {
    /// A solid line.
    pub const fn solid(color: Rgba, width_px: f32) -> Self {
        Self {
            color,
            width_px,
            dashed: false,
        }
    }

    /// A dashed line.
    pub const fn dashed(color: Rgba, width_px: f32) -> Self {
        Self {
            color,
            width_px,
            dashed: true,
        }
    }
}

fn stroke(style: &LineStyle) -> Stroke {
    let mut s = Stroke {
        width: style.width_px,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Stroke::default()
    };
    if style.dashed {
        s.dash = StrokeDash::new(vec![6.0, 5.0], 0.0);
    }
    s
}

fn path(pts: &[(f32, f32)], closed: bool) -> Option<Path> {
    let mut pb = PathBuilder::new();
    for (i, &(x, y)) in pts.iter().enumerate() {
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

/// A polyline through pixel points (nothing for fewer than two).
pub(crate) fn polyline(pixmap: &mut Pixmap, pts: &[(f32, f32)], style: &LineStyle) {
    if pts.len() < 2 {
        return;
    }
    if let Some(p) = path(pts, false) {
        pixmap.stroke_path(
            &p,
            &style.color.paint(),
            &stroke(style),
            Transform::identity(),
            None,
        );
    }
}

/// A closed polygon, filled and/or outlined.
pub(crate) fn polygon(
    pixmap: &mut Pixmap,
    pts: &[(f32, f32)],
    fill: Option<Rgba>,
    outline: Option<(Rgba, f32)>,
) {
    let Some(p) = path(pts, true) else {
        return;
    };
    if let Some(c) = fill {
        pixmap.fill_path(
            &p,
            &c.paint(),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
    if let Some((c, w)) = outline {
        let s = LineStyle::solid(c, w);
        pixmap.stroke_path(&p, &c.paint(), &stroke(&s), Transform::identity(), None);
    }
}

/// A disc of `radius_px` (at least one pixel).
pub(crate) fn disc(
    pixmap: &mut Pixmap,
    (x, y): (f32, f32),
    radius_px: f32,
    fill: Rgba,
    outline: Option<Rgba>,
) {
    let Some(p) = PathBuilder::from_circle(x, y, radius_px.max(1.0)) else {
        return;
    };
    pixmap.fill_path(
        &p,
        &fill.paint(),
        FillRule::Winding,
        Transform::identity(),
        None,
    );
    if let Some(o) = outline {
        let s = LineStyle::solid(o, 1.5);
        pixmap.stroke_path(&p, &o.paint(), &stroke(&s), Transform::identity(), None);
    }
}

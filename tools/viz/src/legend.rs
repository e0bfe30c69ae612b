//! Legends: what each colour and line style of a picture stands for. The function that lays
//! a legend out returns its entries' labels, so tests check that a picture names exactly the
//! series it draws.

use tiny_skia::Pixmap;

use crate::paint::{self, LineStyle, Rgba};

/// How an entry's sample is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mark {
    /// A line segment (a trajectory, a route, a plan).
    Line(LineStyle),
    /// A disc (a person, a goal region, a marker).
    Disc { fill: Rgba, outline: Option<Rgba> },
    /// A filled square (an obstacle, a footprint, a grid shade, a bar).
    Patch { fill: Rgba, outline: Option<Rgba> },
    /// A cross (where an episode collided).
    Cross { color: Rgba },
}

/// One line of a legend.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    pub label: String,
    pub mark: Mark,
}

impl LegendEntry {
    pub fn new(label: impl Into<String>, mark: Mark) -> Self {
        Self {
            label: label.into(),
            mark,
        }
    }

    /// A solid line.
    pub fn line(label: impl Into<String>, color: Rgba, width_px: f32) -> Self {
        Self::new(label, Mark::Line(LineStyle::solid(color, width_px)))
    }

    /// A dashed line.
    pub fn dashed(label: impl Into<String>, color: Rgba, width_px: f32) -> Self {
        Self::new(label, Mark::Line(LineStyle::dashed(color, width_px)))
    }

    /// A filled square.
    pub fn patch(label: impl Into<String>, fill: Rgba) -> Self {
        Self::new(
            label,
            Mark::Patch {
                fill,
                outline: None,
            },
        )
    }
}

/// Sizes of a legend's rows, pixels.
pub(crate) const ROW_PX: u32 = 22;
pub(crate) const SAMPLE_PX: u32 = 30;
pub(crate) const GAP_PX: u32 = 8;
pub(crate) const PAD_PX: u32 = 10;

/// Where each entry of a legend goes: its row's top-left corner, from `(x, y)` down.
pub(crate) fn rows(entries: &[LegendEntry], (x, y): (u32, u32)) -> Vec<(u32, u32)> {
    (0..entries.len() as u32)
        .map(|i| (x + PAD_PX, y + PAD_PX + i * ROW_PX))
        .collect()
}

/// The pixel size of a legend whose widest label is `label_w` wide.
pub(crate) fn size(entries: &[LegendEntry], label_w: u32) -> (u32, u32) {
    if entries.is_empty() {
        return (0, 0);
    }
    (
        2 * PAD_PX + SAMPLE_PX + GAP_PX + label_w,
        2 * PAD_PX + entries.len() as u32 * ROW_PX,
    )
}

/// Draws an entry's sample in the row at `(x, y)`.
pub(crate) fn draw_mark(pixmap: &mut Pixmap, mark: &Mark, (x, y): (u32, u32)) {
    let (x, y) = (x as f32, y as f32);
    let mid = y + ROW_PX as f32 * 0.5;
    let w = SAMPLE_PX as f32;
    match mark {
        Mark::Line(style) => paint::polyline(pixmap, &[(x + 2.0, mid), (x + w - 2.0, mid)], style),
        Mark::Disc { fill, outline } => {
            paint::disc(pixmap, (x + w * 0.5, mid), 7.0, *fill, *outline)
        }
        Mark::Cross { color } => {
            let style = LineStyle::solid(*color, 2.5);
            let (cx, r) = (x + w * 0.5, 6.0);
            paint::polyline(pixmap, &[(cx - r, mid - r), (cx + r, mid + r)], &style);
            paint::polyline(pixmap, &[(cx - r, mid + r), (cx + r, mid - r)], &style);
        }
        Mark::Patch { fill, outline } => {
            let (l, r, t, b) = (x + 7.0, x + w - 7.0, mid - 7.0, mid + 7.0);
            paint::polygon(
                pixmap,
                &[(l, t), (r, t), (r, b), (l, b)],
                Some(*fill),
                outline.map(|c| (c, 1.0)),
            );
        }
    }
}

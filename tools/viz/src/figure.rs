//! Figures: a picture or a chart with its title block on top and its legend on the right,
//! as one PNG. [`WorldFigure`] frames a world [`Picture`] with metre axes; the charts of
//! [`crate::chart`] use the same frame.

use plotters::backend::BitMapBackend;
use plotters::coord::Shift;
use plotters::prelude::*;
use tiny_skia::{Pixmap, PixmapPaint, Transform};

use crate::VizError;
use crate::font;
use crate::legend::{self, LegendEntry};
use crate::picture::Picture;

/// A drawn figure: its PNG, its size, and the labels of its legend in order.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub png: Vec<u8>,
    pub width: u32,
    pub height: u32,
    pub legend: Vec<String>,
    /// Where a world figure's picture begins (its top-left pixel in the figure).
    pub picture_at: Option<(u32, u32)>,
}

impl Rendered {
    /// Writes the PNG to `path` (creating its directory).
    pub fn save(&self, path: &std::path::Path) -> Result<(), VizError> {
        crate::error::write(path, &self.png)
    }
}

/// The plotters drawing area figures draw on.
pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

pub(crate) fn draw_err(e: impl std::fmt::Display) -> VizError {
    VizError::Draw(e.to_string())
}

const PAD: u32 = 12;

/// Where the parts of a figure go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Layout {
    pub width: u32,
    pub height: u32,
    pub title_h: u32,
    /// The body's top-left corner.
    pub body: (u32, u32),
    pub legend: (u32, u32),
}

/// The title block's height and width for a title and optional subtitle.
fn title_block(title: &str, subtitle: Option<&str>) -> (u32, u32) {
    let (tw, th) = font::text_size(title, &font::bold(font::TITLE));
    let (sw, sh) = subtitle.map_or((0, 0), |s| {
        font::text_size(s, &font::regular(font::SUBTITLE))
    });
    let gap = if subtitle.is_some() { 6 } else { 0 };
    (PAD + th + gap + sh + PAD, tw.max(sw))
}

/// Lays out a title block, a body of `body` pixels and a legend to its right.
pub(crate) fn layout(
    title: &str,
    subtitle: Option<&str>,
    body: (u32, u32),
    entries: &[LegendEntry],
) -> Layout {
    // Text is measured with the embedded typeface (compose reports if it cannot load).
    let _ = font::ensure();
    let (title_h, title_w) = title_block(title, subtitle);
    let label_w = entries
        .iter()
        .map(|e| font::text_size(&e.label, &font::regular(font::LABEL)).0)
        .max()
        .unwrap_or(0);
    let (lw, lh) = legend::size(entries, label_w);
    let width = (PAD + body.0 + if lw > 0 { PAD + lw } else { 0 } + PAD).max(2 * PAD + title_w);
    let height = title_h + body.1.max(lh) + PAD;
    Layout {
        width,
        height,
        title_h,
        body: (PAD, title_h),
        legend: (PAD + body.0 + PAD, title_h),
    }
}

/// Draws a figure: white ground, title block, the body through `body` (plotters, on the
/// body's area), the legend, then `overlay` on the finished pixels (tiny-skia).
pub(crate) fn compose(
    title: &str,
    subtitle: Option<&str>,
    body_size: (u32, u32),
    entries: &[LegendEntry],
    body: impl FnOnce(&Area<'_>) -> Result<(), VizError>,
    overlay: impl FnOnce(&mut Pixmap, &Layout),
) -> Result<Rendered, VizError> {
    font::ensure()?;
    let l = layout(title, subtitle, body_size, entries);
    if l.width > 8192 || l.height > 8192 {
        return Err(VizError::Size {
            width: l.width,
            height: l.height,
        });
    }
    let mut rgb = vec![255u8; l.width as usize * l.height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (l.width, l.height)).into_drawing_area();
        let title_font = font::bold(font::TITLE);
        let (_, th) = font::text_size(title, &title_font);
        root.draw(&Text::new(
            title.to_string(),
            (PAD as i32, PAD as i32),
            title_font,
        ))
        .map_err(draw_err)?;
        if let Some(s) = subtitle {
            root.draw(&Text::new(
                s.to_string(),
                (PAD as i32, (PAD + th + 6) as i32),
                font::regular(font::SUBTITLE).color(&RGBColor(70, 70, 70)),
            ))
            .map_err(draw_err)?;
        }
        body(&root.clone().shrink(l.body, body_size))?;
        let label_font = font::regular(font::LABEL);
        for (e, (x, y)) in entries.iter().zip(legend::rows(entries, l.legend)) {
            let (_, h) = font::text_size(&e.label, &label_font);
            let ty = y + (legend::ROW_PX.saturating_sub(h)) / 2;
            root.draw(&Text::new(
                e.label.clone(),
                ((x + legend::SAMPLE_PX + legend::GAP_PX) as i32, ty as i32),
                label_font.clone(),
            ))
            .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    let mut pixmap = Pixmap::new(l.width, l.height).ok_or(VizError::Size {
        width: l.width,
        height: l.height,
    })?;
    for (dst, src) in pixmap
        .data_mut()
        .chunks_exact_mut(4)
        .zip(rgb.chunks_exact(3))
    {
        dst.copy_from_slice(&[src[0], src[1], src[2], 255]);
    }
    for (e, at) in entries.iter().zip(legend::rows(entries, l.legend)) {
        legend::draw_mark(&mut pixmap, &e.mark, at);
    }
    overlay(&mut pixmap, &l);
    let png = crate::encode::png(&pixmap)?;
    Ok(Rendered {
        png,
        width: l.width,
        height: l.height,
        legend: entries.iter().map(|e| e.label.clone()).collect(),
        picture_at: None,
    })
}

/// Axis areas around a world picture, pixels.
const AXIS_LEFT: u32 = 58;
const AXIS_BOTTOM: u32 = 46;

/// A world picture with a title (what, scenario, seeds, outcome), metre ticks on both axes
/// and a legend of every colour and line style drawn.
///
/// ```
/// use sim::scenario::Scenario;
/// let s = Scenario::load("club-room").unwrap();
/// let mut pic = viz::Picture::of_scenario(&s, 60.0);
/// pic.path(&[s.start.position(), s.goal], viz::Rgba::BLUE, 2.0);
/// let mut legend = viz::scenario_legend(&s);
/// legend.push(viz::LegendEntry::line("straight line", viz::Rgba::BLUE, 2.0));
/// let fig = viz::WorldFigure::new(&pic, "club-room").legend(legend).render().unwrap();
/// assert_eq!(&fig.png[1..4], b"PNG");
/// assert_eq!(fig.legend.last().map(String::as_str), Some("straight line"));
/// ```
pub struct WorldFigure<'a> {
    picture: &'a Picture,
    title: String,
    subtitle: Option<String>,
    legend: Vec<LegendEntry>,
    origin: (f64, f64),
}

impl<'a> WorldFigure<'a> {
    pub fn new(picture: &'a Picture, title: impl Into<String>) -> Self {
        Self {
            picture,
            title: title.into(),
            subtitle: None,
            legend: Vec::new(),
            origin: (0.0, 0.0),
        }
    }

    /// Where the picture's (0, 0) lies in the frame the axes show (a grid drawn from its
    /// corner, labelled in map coordinates).
    pub fn axes_origin(mut self, x: f64, y: f64) -> Self {
        self.origin = (x, y);
        self
    }

    /// A second, smaller line under the title.
    pub fn subtitle(mut self, s: impl Into<String>) -> Self {
        self.subtitle = Some(s.into());
        self
    }

    pub fn legend(mut self, entries: Vec<LegendEntry>) -> Self {
        self.legend = entries;
        self
    }

    /// The figure's size in pixels, before drawing it.
    pub fn size(&self) -> (u32, u32) {
        let l = layout(
            &self.title,
            self.subtitle.as_deref(),
            self.body_size(),
            &self.legend,
        );
        (l.width, l.height)
    }

    fn body_size(&self) -> (u32, u32) {
        (
            AXIS_LEFT + self.picture.width_px(),
            self.picture.height_px() + AXIS_BOTTOM,
        )
    }

    pub fn render(&self) -> Result<Rendered, VizError> {
        let pic = self.picture;
        // The axes span the whole canvas, margins included, so ticks fall on world metres.
        let lo = pic.to_world((0.0, pic.height_px() as f32));
        let hi = pic.to_world((pic.width_px() as f32, 0.0));
        let (ox, oy) = self.origin;
        let (x_range, y_range) = (
            (lo.x as f64 + ox)..(hi.x as f64 + ox),
            (lo.y as f64 + oy)..(hi.y as f64 + oy),
        );
        let ticks = |span: f64| ((span / nice_step(span)).round() as usize + 1).max(2);
        let l = layout(
            &self.title,
            self.subtitle.as_deref(),
            self.body_size(),
            &self.legend,
        );
        let mut drawn = compose(
            &self.title,
            self.subtitle.as_deref(),
            self.body_size(),
            &self.legend,
            |area| {
                let mut chart = ChartBuilder::on(area)
                    .x_label_area_size(AXIS_BOTTOM)
                    .y_label_area_size(AXIS_LEFT)
                    .build_cartesian_2d(x_range.clone(), y_range.clone())
                    .map_err(draw_err)?;
                chart
                    .configure_mesh()
                    .disable_mesh()
                    .x_labels(ticks(x_range.end - x_range.start))
                    .y_labels(ticks(y_range.end - y_range.start))
                    .x_label_formatter(&|v| metres(*v))
                    .y_label_formatter(&|v| metres(*v))
                    .x_desc("x (m)")
                    .y_desc("y (m)")
                    .label_style(font::regular(font::TICK))
                    .axis_desc_style(font::regular(font::LABEL))
                    .draw()
                    .map_err(draw_err)?;
                Ok(())
            },
            |pixmap, l| {
                pixmap.draw_pixmap(
                    (l.body.0 + AXIS_LEFT) as i32,
                    l.body.1 as i32,
                    pic.pixmap.as_ref(),
                    &PixmapPaint::default(),
                    Transform::identity(),
                    None,
                );
            },
        )?;
        drawn.picture_at = Some((l.body.0 + AXIS_LEFT, l.body.1));
        Ok(drawn)
    }

    /// Renders and writes the PNG; returns what was drawn.
    pub fn save(&self, path: &std::path::Path) -> Result<Rendered, VizError> {
        let r = self.render()?;
        r.save(path)?;
        Ok(r)
    }
}

/// A tick step of 1, 2 or 5 times a power of ten giving at most about 12 ticks over `span`.
pub(crate) fn nice_step(span: f64) -> f64 {
    let raw = (span / 12.0).max(1e-9);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

fn metres(v: f64) -> String {
    if (v - v.round()).abs() < 1e-6 {
        format!("{:.0}", v.round())
    } else {
        format!("{v:.1}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_steps_are_round() {
        assert_eq!(nice_step(12.4), 2.0);
        assert_eq!(nice_step(3.4), 0.5);
        assert_eq!(nice_step(100.0), 10.0);
    }

    #[test]
    fn a_figure_is_the_size_it_says_and_lists_its_legend() {
        let s = sim::scenario::Scenario::load("paper-case1").unwrap();
        let pic = Picture::of_scenario(&s, 40.0);
        let fig = WorldFigure::new(&pic, "paper-case1")
            .subtitle("seed 0")
            .legend(crate::scenario_legend(&s));
        let (w, h) = fig.size();
        let r = fig.render().unwrap();
        assert_eq!((r.width, r.height), (w, h));
        assert_eq!(crate::png_size(&r.png), Some((w, h)));
        assert!(w > pic.width_px() + AXIS_LEFT, "{w}");
        assert!(r.legend.iter().any(|l| l == "person's route"));
        // The picture sits right of the y axis, below the title: its floor is there.
        let fig_pixmap = Pixmap::decode_png(&r.png).unwrap();
        let (x0, y0) = r.picture_at.unwrap();
        let (px, py) = pic.to_px(sim::geometry::Vec2::new(6.5, 0.5));
        let at = fig_pixmap.pixel(x0 + px as u32, y0 + py as u32).unwrap();
        assert_eq!((at.red(), at.green(), at.blue()), (248, 247, 242));
        if let Some(dir) = std::env::var_os("VIZ_LOOK") {
            r.save(&std::path::Path::new(&dir).join("world.png"))
                .unwrap();
        }
    }
}

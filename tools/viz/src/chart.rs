//! Charts with numbered, titled axes and a legend: line panels sharing an x axis (learning
//! curves), grouped bars (outcome rates, ticks/s), box-and-strip plots (path ratios), and
//! percentile panels on a log scale (latencies). Axes, ticks and text are drawn with
//! plotters; lines and markers with the same anti-aliased strokes as the legend's samples.
//!
//! ```
//! use viz::chart::{LineChart, Panel, Series};
//! let chart = LineChart {
//!     title: "a straight line".into(),
//!     subtitle: None,
//!     x_desc: "x".into(),
//!     x_range: 0.0..10.0,
//!     panels: vec![Panel {
//!         y_desc: "y".into(),
//!         y_range: 0.0..10.0,
//!         series: vec![Series::line("y = x", viz::Rgba::BLUE, 2.0, vec![(0.0, 0.0), (10.0, 10.0)])],
//!     }],
//!     panel_size: (480, 240),
//! };
//! let r = chart.render().unwrap();
//! assert_eq!(r.legend, ["y = x"]);
//! ```

use std::cell::RefCell;
use std::ops::Range;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use tiny_skia::Pixmap;

use crate::VizError;
use crate::figure::{Area, Rendered, compose, draw_err};
use crate::font;
use crate::legend::{LegendEntry, Mark};
use crate::paint::{self, LineStyle, Rgba};

const AXIS_LEFT: u32 = 74;
const AXIS_BOTTOM: u32 = 48;
const CAPTION_H: u32 = 24;
const LIGHT: RGBAColor = RGBAColor(0, 0, 0, 0.0);
const BOLD: RGBColor = RGBColor(214, 214, 214);

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SeriesStyle {
    Line(LineStyle),
    /// Discs at the points (validation results, single measurements).
    Markers {
        color: Rgba,
        radius_px: f32,
    },
}

/// A named series of (x, y) points.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub label: String,
    pub style: SeriesStyle,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn line(
        label: impl Into<String>,
        color: Rgba,
        width_px: f32,
        points: Vec<(f64, f64)>,
    ) -> Self {
        Self {
            label: label.into(),
            style: SeriesStyle::Line(LineStyle::solid(color, width_px)),
            points,
        }
    }

    pub fn dashed(
        label: impl Into<String>,
        color: Rgba,
        width_px: f32,
        points: Vec<(f64, f64)>,
    ) -> Self {
        Self {
            label: label.into(),
            style: SeriesStyle::Line(LineStyle::dashed(color, width_px)),
            points,
        }
    }

    pub fn markers(label: impl Into<String>, color: Rgba, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            style: SeriesStyle::Markers {
                color,
                radius_px: 4.5,
            },
            points,
        }
    }

    fn entry(&self) -> LegendEntry {
        match self.style {
            SeriesStyle::Line(style) => LegendEntry::new(&self.label, Mark::Line(style)),
            SeriesStyle::Markers { color, .. } => LegendEntry::new(
                &self.label,
                Mark::Disc {
                    fill: color,
                    outline: Some(Rgba::BLACK),
                },
            ),
        }
    }
}

/// A stroke or a marker in pixel coordinates, drawn after plotters has finished.
enum Ink {
    Line(LineStyle, Vec<(f32, f32)>),
    Disc((f32, f32), f32, Rgba, Option<Rgba>),
}

fn ink(pixmap: &mut Pixmap, inks: &[Ink]) {
    for i in inks {
        match i {
            Ink::Line(style, pts) => paint::polyline(pixmap, pts, style),
            Ink::Disc(at, r, fill, outline) => paint::disc(pixmap, *at, *r, *fill, *outline),
        }
    }
}

fn px((x, y): (i32, i32)) -> (f32, f32) {
    (x as f32, y as f32)
}

/// `r` if both ends are finite and ordered, widened if empty; an error for a range plotters
/// cannot lay out (a non-finite end never reaches it: its tick search would not end).
pub(crate) fn checked(r: &Range<f64>, what: &str) -> Result<Range<f64>, VizError> {
    if !(r.start.is_finite() && r.end.is_finite()) || r.start > r.end {
        return Err(VizError::Draw(format!(
            "the {what} range {}..{} cannot be drawn",
            r.start, r.end
        )));
    }
    if r.end - r.start < 1e-9 * r.start.abs().max(1.0) {
        let pad = 0.5 * r.start.abs().max(1.0);
        return Ok((r.start - pad)..(r.end + pad));
    }
    Ok(r.clone())
}

/// `p` moved into the ranges (a value outside a panel is drawn at its edge, never over the
/// title or the legend).
fn clamp_to(p: (f64, f64), x: &Range<f64>, y: &Range<f64>) -> (f64, f64) {
    (p.0.clamp(x.start, x.end), p.1.clamp(y.start, y.end))
}

/// One panel of a [`LineChart`]: its own y axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub y_desc: String,
    pub y_range: Range<f64>,
    pub series: Vec<Series>,
}

/// Panels stacked top to bottom over one x axis.
#[derive(Debug, Clone, PartialEq)]
pub struct LineChart {
    pub title: String,
    pub subtitle: Option<String>,
    pub x_desc: String,
    pub x_range: Range<f64>,
    pub panels: Vec<Panel>,
    /// Each panel's size in pixels, axes included.
    pub panel_size: (u32, u32),
}

impl LineChart {
    /// The legend: every series that has points, in order.
    pub fn legend(&self) -> Vec<LegendEntry> {
        self.panels
            .iter()
            .flat_map(|p| &p.series)
            .filter(|s| !s.points.is_empty())
            .map(Series::entry)
            .collect()
    }

    pub fn render(&self) -> Result<Rendered, VizError> {
        let (pw, ph) = self.panel_size;
        let n = self.panels.len().max(1) as u32;
        let inks = RefCell::new(Vec::new());
        let x_range = checked(&self.x_range, "x")?;
        let y_ranges = self
            .panels
            .iter()
            .map(|p| checked(&p.y_range, &p.y_desc))
            .collect::<Result<Vec<_>, _>>()?;
        compose(
            &self.title,
            self.subtitle.as_deref(),
            (pw, ph * n),
            &self.legend(),
            |area| {
                let parts = area.split_evenly((n as usize, 1));
                for ((panel, part), y_range) in self.panels.iter().zip(&parts).zip(&y_ranges) {
                    let mut chart = ChartBuilder::on(part)
                        .margin_right(8)
                        .margin_top(8)
                        .x_label_area_size(AXIS_BOTTOM)
                        .y_label_area_size(AXIS_LEFT)
                        .build_cartesian_2d(x_range.clone(), y_range.clone())
                        .map_err(draw_err)?;
                    mesh(&mut chart, &self.x_desc, &panel.y_desc)?;
                    for s in &panel.series {
                        let pts: Vec<(f32, f32)> = s
                            .points
                            .iter()
                            .filter(|p| p.0.is_finite() && p.1.is_finite())
                            .map(|p| px(chart.backend_coord(&clamp_to(*p, &x_range, y_range))))
                            .collect();
                        let mut inks = inks.borrow_mut();
                        match s.style {
                            SeriesStyle::Line(style) => inks.push(Ink::Line(style, pts)),
                            SeriesStyle::Markers { color, radius_px } => inks.extend(
                                pts.into_iter()
                                    .map(|p| Ink::Disc(p, radius_px, color, Some(Rgba::BLACK))),
                            ),
                        }
                    }
                }
                Ok(())
            },
            |pixmap, _| ink(pixmap, &inks.borrow()),
        )
    }
}

type Linear = Cartesian2d<RangedCoordf64, RangedCoordf64>;

fn mesh(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Linear>,
    x_desc: &str,
    y_desc: &str,
) -> Result<(), VizError> {
    chart
        .configure_mesh()
        .light_line_style(LIGHT)
        .bold_line_style(BOLD)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(font::regular(font::TICK))
        .axis_desc_style(font::regular(font::LABEL))
        .x_label_formatter(&|v| number(*v))
        .y_label_formatter(&|v| number(*v))
        .draw()
        .map_err(draw_err)
}

/// A tick label: thousands grouped, as few decimals as the value needs.
pub fn number(v: f64) -> String {
    let a = v.abs();
    if a >= 1000.0 && (v - v.round()).abs() < 1e-9 {
        let s = format!("{:.0}", a);
        let mut out = String::new();
        for (i, c) in s.chars().enumerate() {
            if i > 0 && (s.len() - i).is_multiple_of(3) {
                out.push(',');
            }
            out.push(c);
        }
        if v < 0.0 { format!("-{out}") } else { out }
    } else if (v - v.round()).abs() < 1e-9 {
        format!("{:.0}", v)
    } else if (v * 10.0 - (v * 10.0).round()).abs() < 1e-9 {
        format!("{v:.1}")
    } else if (v * 100.0 - (v * 100.0).round()).abs() < 1e-9 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// A horizontal reference line across a chart (a bound, a target).
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pub label: String,
    pub value: f64,
    pub style: LineStyle,
}

/// Bars grouped by category: one bar per group in each category.
#[derive(Debug, Clone)]
pub struct BarChart {
    pub title: String,
    pub subtitle: Option<String>,
    pub categories: Vec<String>,
    /// The groups' names and colours.
    pub groups: Vec<(String, Rgba)>,
    /// `values[group][category]`; `None` draws no bar.
    pub values: Vec<Vec<Option<f64>>>,
    pub y_desc: String,
    pub y_range: Range<f64>,
    pub references: Vec<Reference>,
    /// How each bar's value is printed above it.
    pub value_label: fn(f64) -> String,
    pub size: (u32, u32),
}

impl BarChart {
    pub fn legend(&self) -> Vec<LegendEntry> {
        let mut v: Vec<LegendEntry> = self
            .groups
            .iter()
            .map(|(name, c)| LegendEntry::patch(name, *c))
            .collect();
        v.extend(
            self.references
                .iter()
                .map(|r| LegendEntry::new(&r.label, Mark::Line(r.style))),
        );
        v
    }

    pub fn render(&self) -> Result<Rendered, VizError> {
        let inks = RefCell::new(Vec::new());
        let n = self.categories.len().max(1);
        let y_range = checked(&self.y_range, &self.y_desc)?;
        compose(
            &self.title,
            self.subtitle.as_deref(),
            self.size,
            &self.legend(),
            |area| {
                let mut chart = categorical(area, n, &y_range, &self.y_desc)?;
                let g = self.groups.len().max(1) as f64;
                let width = 0.8 / g;
                let y0 = y_range.start;
                for (gi, ((_, color), values)) in self.groups.iter().zip(&self.values).enumerate() {
                    for (ci, v) in values.iter().enumerate() {
                        let Some(v) = v.filter(|v| v.is_finite()) else {
                            continue;
                        };
                        let x0 = ci as f64 - 0.4 + gi as f64 * width;
                        let top = v.clamp(y0, y_range.end);
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(x0 + 0.01, y0), (x0 + width - 0.01, top)],
                                color.plotters().filled(),
                            )))
                            .map_err(draw_err)?;
                        chart
                            .draw_series(std::iter::once(Text::new(
                                (self.value_label)(v),
                                (x0 + width * 0.5, top),
                                font::regular(font::TICK)
                                    .into_text_style(area)
                                    .pos(Pos::new(HPos::Center, VPos::Bottom)),
                            )))
                            .map_err(draw_err)?;
                    }
                }
                category_labels(area, &chart, &self.categories, y0)?;
                reference_lines(&chart, n, &self.references, &mut inks.borrow_mut());
                Ok(())
            },
            |pixmap, _| ink(pixmap, &inks.borrow()),
        )
    }
}

type Categorical = Cartesian2d<RangedCoordf64, RangedCoordf64>;

/// A chart of `n` categories at x = 0, 1, ... over `y_range`, its y axis numbered and titled
/// `y_desc`, no x ticks (the categories are named by [`category_labels`]).
fn categorical<'a, 'b>(
    area: &'a Area<'b>,
    n: usize,
    y_range: &Range<f64>,
    y_desc: &str,
) -> Result<ChartContext<'a, BitMapBackend<'b>, Categorical>, VizError> {
    let mut chart = ChartBuilder::on(area)
        .margin_right(8)
        .margin_top(8)
        .x_label_area_size(AXIS_BOTTOM)
        .y_label_area_size(AXIS_LEFT)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), y_range.clone())
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .light_line_style(LIGHT)
        .bold_line_style(BOLD)
        .y_desc(y_desc)
        .label_style(font::regular(font::TICK))
        .axis_desc_style(font::regular(font::LABEL))
        .y_label_formatter(&|v| number(*v))
        .draw()
        .map_err(draw_err)?;
    Ok(chart)
}

/// The references as lines across a categorical chart of `n` categories.
fn reference_lines(
    chart: &ChartContext<'_, BitMapBackend<'_>, Categorical>,
    n: usize,
    references: &[Reference],
    inks: &mut Vec<Ink>,
) {
    for r in references {
        let a = px(chart.backend_coord(&(-0.5, r.value)));
        let b = px(chart.backend_coord(&(n as f64 - 0.5, r.value)));
        inks.push(Ink::Line(r.style, vec![a, b]));
    }
}

/// Category names under the x axis, one under each integer x.
fn category_labels<Y: Ranged<ValueType = f64>>(
    area: &Area<'_>,
    chart: &ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, Y>>,
    names: &[String],
    y0: f64,
) -> Result<(), VizError> {
    let (bx, by) = area.get_base_pixel();
    for (i, name) in names.iter().enumerate() {
        let (x, y) = chart.backend_coord(&(i as f64, y0));
        area.draw(&Text::new(
            name.clone(),
            (x - bx, y - by + 8),
            font::regular(font::LABEL)
                .into_text_style(area)
                .pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

/// Median, quartiles and the whiskers' ends (the furthest samples within 1.5 IQR).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxStats {
    pub low: f64,
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub high: f64,
}

impl BoxStats {
    /// `None` for no finite samples.
    pub fn of(samples: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = samples.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let at = p * (v.len() - 1) as f64;
            let (i, f) = (at.floor() as usize, at.fract());
            v[i] + (v[(i + 1).min(v.len() - 1)] - v[i]) * f
        };
        let (q1, median, q3) = (q(0.25), q(0.5), q(0.75));
        let iqr = q3 - q1;
        let low = *v.iter().find(|x| **x >= q1 - 1.5 * iqr).unwrap_or(&v[0]);
        let high = *v
            .iter()
            .rev()
            .find(|x| **x <= q3 + 1.5 * iqr)
            .unwrap_or(&v[v.len() - 1]);
        // With few samples the fences can fall inside the box: the whiskers then end at it.
        let (low, high) = (low.min(q1), high.max(q3));
        Some(Self {
            low,
            q1,
            median,
            q3,
            high,
        })
    }
}

/// A box plot per category with every sample drawn as a dot beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxChart {
    pub title: String,
    pub subtitle: Option<String>,
    /// The categories' names and colours.
    pub categories: Vec<(String, Rgba)>,
    pub samples: Vec<Vec<f64>>,
    /// What a sample is, for the legend: "dqn (95 successful episodes)".
    pub samples_are: String,
    pub y_desc: String,
    pub references: Vec<Reference>,
    pub size: (u32, u32),
}

impl BoxChart {
    /// The categories that have samples, the box's reading, and the references.
    pub fn legend(&self) -> Vec<LegendEntry> {
        let mut v: Vec<LegendEntry> = self
            .categories
            .iter()
            .zip(&self.samples)
            .filter(|(_, s)| BoxStats::of(s).is_some())
            .map(|((name, c), s)| {
                let n = s.iter().filter(|x| x.is_finite()).count();
                LegendEntry::new(
                    format!("{name} ({n} {})", self.samples_are),
                    Mark::Disc {
                        fill: c.with_alpha(150),
                        outline: None,
                    },
                )
            })
            .collect();
        // The box's reading, when there is a box to read.
        if !v.is_empty() {
            v.push(LegendEntry::new(
                "box: quartiles, line: median",
                Mark::Patch {
                    fill: Rgba(255, 255, 255, 255),
                    outline: Some(Rgba::BLACK),
                },
            ));
            v.push(LegendEntry::line(
                "whiskers: within 1.5 IQR",
                Rgba::BLACK,
                1.0,
            ));
        }
        v.extend(
            self.references
                .iter()
                .map(|r| LegendEntry::new(&r.label, Mark::Line(r.style))),
        );
        v
    }

    /// The y range: all samples and references, padded.
    fn y_range(&self) -> Range<f64> {
        let all = self
            .samples
            .iter()
            .flatten()
            .copied()
            .chain(self.references.iter().map(|r| r.value))
            .filter(|x| x.is_finite());
        let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        if !lo.is_finite() {
            return 0.0..1.0;
        }
        let pad = ((hi - lo) * 0.08).max(0.02);
        (lo - pad)..(hi + pad)
    }

    pub fn render(&self) -> Result<Rendered, VizError> {
        let inks = RefCell::new(Vec::new());
        let n = self.categories.len().max(1);
        let y_range = self.y_range();
        compose(
            &self.title,
            self.subtitle.as_deref(),
            self.size,
            &self.legend(),
            |area| {
                let mut chart = categorical(area, n, &y_range, &self.y_desc)?;
                let names: Vec<String> = self.categories.iter().map(|c| c.0.clone()).collect();
                category_labels(area, &chart, &names, y_range.start)?;
                let black = Rgba::BLACK.plotters();
                for (i, ((_, color), samples)) in
                    self.categories.iter().zip(&self.samples).enumerate()
                {
                    let x = i as f64;
                    let Some(b) = BoxStats::of(samples) else {
                        let mid = (y_range.start + y_range.end) * 0.5;
                        chart
                            .draw_series(std::iter::once(Text::new(
                                "no successful episode",
                                (x, mid),
                                font::regular(font::TICK)
                                    .into_text_style(area)
                                    .pos(Pos::new(HPos::Center, VPos::Center)),
                            )))
                            .map_err(draw_err)?;
                        continue;
                    };
                    // The box left of the category's centre, the dots right of it.
                    let (l, r) = (x - 0.3, x - 0.02);
                    let mid = (l + r) * 0.5;
                    let segs = [
                        vec![(mid, b.low), (mid, b.q1)],
                        vec![(mid, b.q3), (mid, b.high)],
                        vec![(l + 0.07, b.low), (r - 0.07, b.low)],
                        vec![(l + 0.07, b.high), (r - 0.07, b.high)],
                    ];
                    chart
                        .draw_series(
                            segs.into_iter()
                                .map(|s| PathElement::new(s, black.stroke_width(1))),
                        )
                        .map_err(draw_err)?;
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(l, b.q1), (r, b.q3)],
                            color.with_alpha(60).plotters().filled(),
                        )))
                        .map_err(draw_err)?;
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(l, b.q1), (r, b.q3)],
                            black.stroke_width(1),
                        )))
                        .map_err(draw_err)?;
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(l, b.median), (r, b.median)],
                            black.stroke_width(2),
                        )))
                        .map_err(draw_err)?;
                    let mut inks = inks.borrow_mut();
                    for (k, v) in samples.iter().enumerate().filter(|(_, v)| v.is_finite()) {
                        // A fixed low-discrepancy jitter: the same picture every run.
                        let jitter = (k as f64 * 0.618_033_988_75).fract();
                        let at = px(chart.backend_coord(&(x + 0.05 + 0.3 * jitter, *v)));
                        inks.push(Ink::Disc(at, 2.5, color.with_alpha(150), None));
                    }
                }
                reference_lines(&chart, n, &self.references, &mut inks.borrow_mut());
                Ok(())
            },
            |pixmap, _| ink(pixmap, &inks.borrow()),
        )
    }
}

/// p50 / p99 / p99.9 of one measurement.
pub type Percentiles = [f64; 3];

/// Panels side by side, each a set of categories with one percentile mark per series, on
/// one shared log-scale y axis.
#[derive(Debug, Clone, PartialEq)]
pub struct PercentileChart {
    pub title: String,
    pub subtitle: Option<String>,
    pub panels: Vec<String>,
    pub categories: Vec<String>,
    /// The series' names and colours.
    pub series: Vec<(String, Rgba)>,
    /// `values[panel][series][category]`.
    pub values: Vec<Vec<Vec<Option<Percentiles>>>>,
    pub y_desc: String,
    pub panel_size: (u32, u32),
}

const RING: Rgba = Rgba(255, 255, 255, 255);

impl PercentileChart {
    pub fn legend(&self) -> Vec<LegendEntry> {
        let mut v: Vec<LegendEntry> = self
            .series
            .iter()
            .map(|(name, c)| LegendEntry::patch(name, *c))
            .collect();
        // The marks' shapes, in grey: each is drawn in its series' colour.
        v.push(LegendEntry::new(
            "p50 (dot)",
            Mark::Disc {
                fill: Rgba::GREY,
                outline: None,
            },
        ));
        v.push(LegendEntry::line("p99 (tick)", Rgba::GREY, 3.0));
        v.push(LegendEntry::new(
            "p99.9 (ring; a line joins p50 to p99.9)",
            Mark::Disc {
                fill: RING,
                outline: Some(Rgba::GREY),
            },
        ));
        v
    }

    fn y_range(&self) -> Range<f64> {
        let all = self
            .values
            .iter()
            .flatten()
            .flatten()
            .flatten()
            .flat_map(|p| p.iter().copied());
        let (lo, hi) = all
            .filter(|x| x.is_finite() && *x > 0.0)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
        if !lo.is_finite() {
            return 0.1..10.0;
        }
        let lo = 10f64.powf(lo.log10().floor());
        let hi = 10f64.powf(hi.log10().ceil());
        lo..hi.max(lo * 10.0)
    }

    pub fn render(&self) -> Result<Rendered, VizError> {
        let inks = RefCell::new(Vec::new());
        let (pw, ph) = self.panel_size;
        let n_panels = self.panels.len().max(1) as u32;
        let n = self.categories.len().max(1);
        let y_range = self.y_range();
        compose(
            &self.title,
            self.subtitle.as_deref(),
            (pw * n_panels, ph + CAPTION_H),
            &self.legend(),
            |area| {
                let parts = area.split_evenly((1, n_panels as usize));
                for (pi, (name, part)) in self.panels.iter().zip(&parts).enumerate() {
                    let mut chart = ChartBuilder::on(part)
                        .margin_right(8)
                        .caption(name, font::regular(font::LABEL))
                        .x_label_area_size(AXIS_BOTTOM)
                        .y_label_area_size(AXIS_LEFT)
                        .build_cartesian_2d(-0.5..(n as f64 - 0.5), y_range.clone().log_scale())
                        .map_err(draw_err)?;
                    chart
                        .configure_mesh()
                        .disable_x_mesh()
                        .x_labels(0)
                        .light_line_style(LIGHT)
                        .bold_line_style(BOLD)
                        .y_desc(self.y_desc.as_str())
                        .label_style(font::regular(font::TICK))
                        .axis_desc_style(font::regular(font::LABEL))
                        .y_label_formatter(&|v| number(*v))
                        .draw()
                        .map_err(draw_err)?;
                    let (bx, by) = part.get_base_pixel();
                    for (ci, cat) in self.categories.iter().enumerate() {
                        let (x, y) = chart.backend_coord(&(ci as f64, y_range.start));
                        part.draw(&Text::new(
                            cat.clone(),
                            (x - bx, y - by + 8),
                            font::regular(font::TICK)
                                .into_text_style(part)
                                .pos(Pos::new(HPos::Center, VPos::Top)),
                        ))
                        .map_err(draw_err)?;
                    }
                    let s_n = self.series.len().max(1) as f64;
                    let mut inks = inks.borrow_mut();
                    for (si, (_, color)) in self.series.iter().enumerate() {
                        let Some(values) = self.values.get(pi).and_then(|v| v.get(si)) else {
                            continue;
                        };
                        for (ci, v) in values.iter().enumerate() {
                            let Some([p50, p99, p999]) =
                                v.filter(|p| p.iter().all(|x| x.is_finite() && *x > 0.0))
                            else {
                                continue;
                            };
                            let x = ci as f64 - 0.3 + 0.6 * (si as f64 + 0.5) / s_n;
                            let at = |y: f64| px(chart.backend_coord(&(x, y)));
                            let line = LineStyle::solid(*color, 1.5);
                            inks.push(Ink::Line(line, vec![at(p50), at(p999)]));
                            let (tx, ty) = at(p99);
                            let tick = LineStyle::solid(*color, 3.0);
                            inks.push(Ink::Line(tick, vec![(tx - 6.0, ty), (tx + 6.0, ty)]));
                            inks.push(Ink::Disc(at(p999), 4.0, RING, Some(*color)));
                            inks.push(Ink::Disc(at(p50), 4.5, *color, None));
                        }
                    }
                }
                Ok(())
            },
            |pixmap, _| ink(pixmap, &inks.borrow()),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_well() {
        assert_eq!(number(5477.0), "5,477");
        assert_eq!(number(0.5), "0.5");
        assert_eq!(number(-250.0), "-250");
        assert_eq!(number(12000.0), "12,000");
        assert_eq!(number(0.25), "0.25");
    }

    #[test]
    fn box_stats_are_the_quartiles() {
        let b = BoxStats::of(&[1.0, 2.0, 3.0, 4.0, 5.0, 100.0]).unwrap();
        assert_eq!(b.median, 3.5);
        assert_eq!(b.q1, 2.25);
        assert_eq!(b.low, 1.0);
        assert_eq!(b.high, 5.0, "100 is beyond 1.5 IQR");
        assert!(BoxStats::of(&[f64::NAN]).is_none());
        let few = BoxStats::of(&[1.03, 1.05, 1.07, 1.42]).unwrap();
        assert!(few.high >= few.q3 && few.low <= few.q1, "{few:?}");
    }

    #[test]
    fn each_chart_draws_a_png_of_its_size_and_its_legend() {
        let bars = BarChart {
            title: "outcomes".into(),
            subtitle: Some("100 episodes".into()),
            categories: vec!["dqn".into(), "ql".into()],
            groups: vec![
                ("success".into(), Rgba::GREEN),
                ("collision".into(), Rgba::RED),
            ],
            values: vec![vec![Some(99.0), Some(95.0)], vec![Some(1.0), None]],
            y_desc: "episodes (%)".into(),
            y_range: 0.0..110.0,
            references: vec![],
            value_label: |v| format!("{v:.0} %"),
            size: (500, 320),
        };
        let r = bars.render().unwrap();
        assert_eq!(crate::png_size(&r.png), Some((r.width, r.height)));
        assert_eq!(r.legend, ["success", "collision"]);
        let boxes = BoxChart {
            title: "path ratio".into(),
            subtitle: None,
            categories: vec![("dqn".into(), Rgba::BLUE), ("dwa".into(), Rgba::GREEN)],
            samples: vec![vec![1.1, 1.2, 1.05], vec![]],
            samples_are: "episodes".into(),
            y_desc: "path ratio".into(),
            references: vec![],
            size: (400, 300),
        };
        let r = boxes.render().unwrap();
        assert_eq!(crate::png_size(&r.png), Some((r.width, r.height)));
        assert_eq!(r.legend[0], "dqn (3 episodes)");
        assert!(
            !r.legend.iter().any(|l| l.starts_with("dwa")),
            "{:?}",
            r.legend
        );
        let lat = PercentileChart {
            title: "latency".into(),
            subtitle: None,
            panels: vec!["232 B".into()],
            categories: vec!["floe".into(), "tcp".into()],
            series: vec![("poll".into(), Rgba::BLUE)],
            values: vec![vec![vec![Some([0.8, 1.4, 13.0]), Some([3.2, 5.3, 45.0])]]],
            y_desc: "one-way latency (us)".into(),
            panel_size: (360, 300),
        };
        let r = lat.render().unwrap();
        assert_eq!(crate::png_size(&r.png), Some((r.width, r.height)));
        assert_eq!(
            r.legend,
            [
                "poll",
                "p50 (dot)",
                "p99 (tick)",
                "p99.9 (ring; a line joins p50 to p99.9)"
            ]
        );
        if let Some(dir) = std::env::var_os("VIZ_LOOK") {
            let dir = std::path::Path::new(&dir);
            bars.render().unwrap().save(&dir.join("bars.png")).unwrap();
            boxes
                .render()
                .unwrap()
                .save(&dir.join("boxes.png"))
                .unwrap();
            r.save(&dir.join("latency.png")).unwrap();
        }
    }
}

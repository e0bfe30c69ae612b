//! # viz: floe's pictures
//!
//! Every picture floe writes is a figure: a title block (what, scenario, seeds, outcome),
//! a body, and a legend naming every colour and line style the body uses.
//!
//! - [`Picture`] maps world metres onto pixels and draws scenarios, paths and footprints
//!   (tiny-skia, anti-aliased); [`WorldFigure`] frames it with metre axes and its legend
//!   ([`scenario_legend`] names what the scenario itself contributes).
//! - [`chart`] draws plots with numbered, titled axes (plotters): learning curves, outcome
//!   bars, path-ratio box plots, latency percentiles.
//!
//! Text is DejaVu Sans, embedded, so pictures look the same everywhere.
//!
//! ```
//! use sim::scenario::Scenario;
//! let s = Scenario::load("club-room").unwrap();
//! let mut pic = viz::Picture::of_scenario(&s, 60.0);
//! pic.path(&[s.start.position(), s.goal], viz::Rgba::BLUE, 2.0);
//! let fig = viz::WorldFigure::new(&pic, "club-room: a straight line")
//!     .legend(viz::scenario_legend(&s))
//!     .render()
//!     .unwrap();
//! assert_eq!(viz::png_size(&fig.png), Some((fig.width, fig.height)));
//! ```

pub mod chart;
mod encode;
mod error;
mod figure;
mod font;
mod legend;
mod paint;
mod picture;

pub use error::VizError;
pub use figure::{Rendered, WorldFigure};
pub use legend::{LegendEntry, Mark};
pub use paint::{LineStyle, Rgba};
pub use picture::{FLOOR, Picture, ROUTE, obstacle_color, scenario_legend};

/// The width and height a PNG's header declares, if `bytes` is a PNG.
pub fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    if bytes.len() < 24 || &bytes[..8] != b"\x89PNG\r\n\x1a\n" || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    Some((be(16), be(20)))
}

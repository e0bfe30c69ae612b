//! The one typeface of every picture's text: DejaVu Sans, embedded in the binary, so a
//! picture looks the same on every machine and needs no system fonts.

use std::sync::OnceLock;

use plotters::style::{FontDesc, FontFamily, FontStyle, IntoFont};

use crate::VizError;

const FAMILY: &str = "floe-sans";

/// Registers the typeface with plotters (once per process).
pub(crate) fn ensure() -> Result<(), VizError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && plotters::style::register_font(FAMILY, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(VizError::Draw("the embedded typeface does not load".into()))
    }
}

/// Regular text of `size` pixels.
pub(crate) fn regular(size: f64) -> FontDesc<'static> {
    (FontFamily::Name(FAMILY), size).into_font()
}

/// Bold text of `size` pixels (titles).
pub(crate) fn bold(size: f64) -> FontDesc<'static> {
    (FontFamily::Name(FAMILY), size, FontStyle::Bold).into_font()
}

/// The width and height in pixels `text` takes in `font` (0 x 0 if it cannot be measured).
pub(crate) fn text_size(text: &str, font: &FontDesc<'_>) -> (u32, u32) {
    font.box_size(text).unwrap_or((0, 0))
}

/// Text sizes: titles, subtitles, axis titles, tick labels and legend entries.
pub(crate) const TITLE: f64 = 18.0;
pub(crate) const SUBTITLE: f64 = 14.0;
pub(crate) const LABEL: f64 = 14.0;
pub(crate) const TICK: f64 = 12.0;

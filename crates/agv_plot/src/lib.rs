//! Plotting basics shared by agvtool's reports (`calibrate --report`,
//! `validate --report`): plotters' bitmap backend with an embedded font
//! (DejaVu Sans, `assets/`, so no system font is needed), its error type,
//! and the palette.
//!
//! Invariant: the font is registered once per process and every chart
//! uses [`SANS`]; drawing is deterministic (same data, same PNG bytes).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

use std::sync::OnceLock;

pub use plotters;
use plotters::prelude::*;
use plotters::style::FontStyle;

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The font family every chart uses.
pub const SANS: &str = "sans-serif";

/// What plotters' bitmap backend fails with.
pub type PlotError =
    plotters::drawing::DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// The embedded font did not load.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FontError;

impl std::fmt::Display for FontError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the embedded font did not load")
    }
}

impl std::error::Error for FontError {}

/// Register the embedded font as [`SANS`] (once; later calls are free).
pub fn register_font() -> Result<(), FontError> {
    static LOADED: OnceLock<bool> = OnceLock::new();
    let ok = *LOADED
        .get_or_init(|| plotters::style::register_font(SANS, FontStyle::Normal, FONT).is_ok());
    if ok { Ok(()) } else { Err(FontError) }
}

/// The colour of series `k` (variants, angles).
pub fn colour(k: usize) -> RGBAColor {
    Palette99::pick(k).to_rgba()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_font_loads_and_a_chart_draws_the_same_bytes_twice() {
        register_font().unwrap();
        let draw = || {
            let mut buf = vec![0u8; 200 * 100 * 3];
            {
                let root = BitMapBackend::with_buffer(&mut buf, (200, 100)).into_drawing_area();
                root.fill(&WHITE).unwrap();
                root.draw_text("coverage 97.5 %", &(SANS, 14).into_text_style(&root), (5, 5))
                    .unwrap();
                root.present().unwrap();
            }
            buf
        };
        let a = draw();
        assert!(a.iter().any(|&b| b != 255), "nothing drawn");
        assert_eq!(a, draw());
    }
}

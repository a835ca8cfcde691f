//! The font of every figure (the report's and the audit's histogram): DejaVu Sans, shipped in `assets/fonts/` with its licence
//! (`LICENSE.DejaVu`, Bitstream Vera licence; DejaVu changes are public domain).
//!
//! plotters is built with its `ab_glyph` feature and without `ttf` (which links fontconfig and
//! freetype), so every text it lays out — in SVG and in PNG — goes through fonts registered
//! with [`plotters::style::register_font`]. [`register_fonts`] registers the shipped font under
//! the generic family names, once per process; call it before drawing any plotters text.

use std::sync::OnceLock;

/// The shipped DejaVu Sans (regular) TrueType file.
pub static DEJAVU_SANS_TTF: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The family name the figures use. SVG text carries it as `font-family`, so a browser
/// picks its own sans-serif (the HTML's CSS asks for DejaVu Sans first, whose metrics the
/// layout was computed with).
pub const FAMILY: &str = "sans-serif";

/// Family names registered with the shipped font.
const FAMILIES: [&str; 4] = ["sans-serif", "serif", "monospace", "DejaVu Sans"];

/// Registers the shipped font with plotters under `sans-serif`, `serif`, `monospace` and
/// `DejaVu Sans` (idempotent, thread-safe). Errors only if the embedded file is not a font,
/// which the tests rule out.
pub fn register_fonts() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        for family in FAMILIES {
            plotters::style::register_font(family, plotters::style::FontStyle::Normal, DEJAVU_SANS_TTF)
                .map_err(|_| format!("the shipped font assets/fonts/DejaVuSans.ttf is not a valid font ({family})"))?;
        }
        Ok(())
    })
    .clone()
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::style::{FontDesc, FontFamily, FontStyle};

    #[test]
    fn shipped_font_registers_and_measures_text() {
        register_fonts().unwrap();
        register_fonts().unwrap();
        let f = FontDesc::new(FontFamily::SansSerif, 20.0, FontStyle::Normal);
        let (w1, _) = f.box_size("H0").unwrap();
        let (w2, _) = f.box_size("H0H0").unwrap();
        // Advance widths add up: twice the text is twice as wide (±1 px rounding).
        assert!(w1 > 0 && (w2 as i64 - 2 * w1 as i64).abs() <= 1, "{w1} {w2}");
        // Text with the figures' symbols lays out wider than a plain prefix of it.
        let (ws, _) = f.box_size("σmin(S) ≤ H₀ ⁻¹").unwrap();
        assert!(ws > w1);
    }
}

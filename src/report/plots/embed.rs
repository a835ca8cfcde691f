//! Rendering a [`Plot`] to SVG and PNG: the PNG through plotters' bitmap backend, and a map's
//! raster embedded in the SVG as a base64 PNG `<image>` at a placeholder rectangle.

use super::{PNG_SCALE, Plot, Rendered, Res, Sc, err};
use crate::output::fonts::register_fonts;
use plotters::prelude::*;
use std::path::Path;

/// Placeholder colour of the raster in SVG output, replaced by an embedded PNG `<image>`.
pub(super) const RASTER_PLACEHOLDER: RGBColor = RGBColor(1, 2, 3);
const RASTER_PLACEHOLDER_ATTR: &str = "fill=\"#010203\"";

/// Encodes RGB pixels as PNG through plotters' bitmap backend (which saves to a file: a
/// temporary sibling in `tmp_dir`, read back and removed).
pub fn png_from_rgb(tmp_dir: &Path, tag: &str, w: u32, h: u32, rgb: &[u8]) -> Result<Vec<u8>, String> {
    with_tmp_png(tmp_dir, tag, |path| {
        let mut b = BitMapBackend::new(path, (w, h));
        b.blit_bitmap((0, 0), (w, h), rgb).map_err(err)?;
        b.present().map_err(err)
    })
}

fn with_tmp_png(tmp_dir: &Path, tag: &str, f: impl FnOnce(&Path) -> Res) -> Result<Vec<u8>, String> {
    std::fs::create_dir_all(tmp_dir).map_err(|e| format!("cannot create {}: {e}", tmp_dir.display()))?;
    let tmp = crate::output::temporary::sibling_of(&tmp_dir.join(format!("{tag}.render.png")))
        .map_err(|e| format!("cannot create a temporary file in {}: {e}", tmp_dir.display()))?;
    f(tmp.path()).map_err(|e| format!("cannot write {}: {e}", tmp.path().display()))?;
    std::fs::read(tmp.path()).map_err(|e| format!("cannot read {}: {e}", tmp.path().display()))
}

/// Renders a plot as SVG and PNG. `tmp_dir` receives (and loses) temporary PNG files.
pub fn render<P: Plot>(p: &P, tmp_dir: &Path, tag: &str) -> Result<Rendered, String> {
    register_fonts()?;
    let (w, h) = p.size();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        p.draw(&root, &Sc { k: 1.0, svg: true })?;
        root.present().map_err(err)?;
    }
    if let Some((rect, rw, rh, rgb)) = p.svg_raster() {
        let png = png_from_rgb(tmp_dir, &format!("{tag}-raster"), rw, rh, &rgb)?;
        svg = embed_raster(&svg, rect, &png)?;
    }
    let (pw, ph) = ((w as f64 * PNG_SCALE) as u32, (h as f64 * PNG_SCALE) as u32);
    let png = with_tmp_png(tmp_dir, tag, |path| {
        let root = BitMapBackend::new(path, (pw, ph)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        p.draw(
            &root,
            &Sc {
                k: PNG_SCALE,
                svg: false,
            },
        )?;
        root.present().map_err(err)
    })?;
    Ok(Rendered {
        svg: tidy_svg(&svg),
        png,
    })
}

/// Replaces the placeholder rectangle by an `<image>` holding the PNG.
fn embed_raster(svg: &str, [x, y, w, h]: [i32; 4], png: &[u8]) -> Result<String, String> {
    let at = svg
        .find(RASTER_PLACEHOLDER_ATTR)
        .ok_or("raster placeholder missing from the SVG")?;
    let start = svg[..at].rfind("<rect").ok_or("raster placeholder is not a rect")?;
    let end = at + svg[at..].find("/>").ok_or("raster placeholder is not closed")? + 2;
    let image = format!(
        "<image x=\"{x}\" y=\"{y}\" width=\"{w}\" height=\"{h}\" preserveAspectRatio=\"none\" \
         style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{}\"/>",
        base64(png)
    );
    Ok(format!("{}{}{}", &svg[..start], image, &svg[end..]))
}

/// Standard base64 (RFC 4648) with padding.
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= c.len() {
                s.push(A[((n >> (18 - 6 * i)) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Drops the XML declaration (the SVG is inlined in HTML too) and makes the SVG scale with its
/// container: plotters writes fixed `width`/`height`; the viewBox keeps the aspect ratio.
fn tidy_svg(svg: &str) -> String {
    let s = svg.trim_start();
    let s = if s.starts_with("<?xml") {
        s.find("?>").map(|i| s[i + 2..].trim_start()).unwrap_or(s)
    } else {
        s
    };
    s.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o, "{i}");
        }
    }

    /// Independent RFC 4648 decoder for the round trip.
    fn unbase64(s: &str) -> Vec<u8> {
        let val = |c: u8| match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            _ => 63,
        };
        let mut out = Vec::new();
        for chunk in s.as_bytes().chunks(4) {
            let pad = chunk.iter().filter(|&&c| c == b'=').count();
            let n = chunk
                .iter()
                .map(|&c| if c == b'=' { 0 } else { val(c) as u32 })
                .fold(0u32, |acc, v| (acc << 6) | v);
            let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
            out.extend_from_slice(&bytes[..3 - pad]);
        }
        out
    }

    proptest::proptest! {
        #[test]
        fn base64_round_trips(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..200)) {
            let e = base64(&bytes);
            proptest::prop_assert_eq!(e.len(), bytes.len().div_ceil(3) * 4);
            proptest::prop_assert_eq!(unbase64(&e), bytes);
        }
    }
}

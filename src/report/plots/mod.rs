//! The report's figures, drawn with plotters: once as SVG (inlined in `index.html` and written
//! beside `report.md`) and once as PNG at twice the resolution (bitmap backend, glyphs by
//! `ab_glyph` from the shipped font, see [`super::fonts`]).
//!
//! Every figure is a [`Plot`]: its data, and a `draw` generic over the backend with sizes in
//! logical pixels multiplied by [`Sc::k`] (1 for SVG, 2 for PNG). Legends are drawn in a strip
//! below the axes, never over the data.

use super::fonts::{FAMILY, register_fonts};
use super::workspace::{MapKind, WorkspaceMap};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontDesc;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::cell::Cell;
use std::path::Path;

/// Logical width of every figure (px).
pub const WIDTH: u32 = 960;
/// PNG resolution relative to the SVG's logical pixels (1440 px wide: sharp on a laptop and
/// in print, and the committed example reports stay small).
pub const PNG_SCALE: f64 = 1.5;

/// Placeholder colour of the raster in SVG output, replaced by an embedded PNG `<image>`.
const RASTER_PLACEHOLDER: RGBColor = RGBColor(1, 2, 3);
const RASTER_PLACEHOLDER_ATTR: &str = "fill=\"#010203\"";

/// Output mode and scale of a drawing.
#[derive(Debug, Clone, Copy)]
pub struct Sc {
    /// Pixels per logical pixel.
    pub k: f64,
    /// Whether the backend is the SVG one (rasters are then embedded afterwards).
    pub svg: bool,
}

impl Sc {
    fn px(&self, v: f64) -> i32 {
        (v * self.k).round() as i32
    }
    fn u(&self, v: f64) -> u32 {
        (v * self.k).round().max(1.0) as u32
    }
    fn font(&self, size: f64) -> FontDesc<'static> {
        FontDesc::new(FontFamily::Name(FAMILY), size * self.k, FontStyle::Normal)
    }
    fn text(&self, size: f64, c: RGBColor) -> TextStyle<'static> {
        self.font(size).color(&c)
    }
    fn stroke(&self, c: RGBColor, w: f64) -> ShapeStyle {
        c.stroke_width(self.u(w))
    }
}

/// Font sizes (plotters units: the SVG font-size is this / 1.24).
const TICK: f64 = 17.0;
const DESC: f64 = 19.0;
const LEGEND: f64 = 17.0;
const TITLE: f64 = 19.0;

/// Colours.
pub mod colour {
    use plotters::style::RGBColor;
    /// Commanded path and sample values.
    pub const COMMANDED: RGBColor = RGBColor(20, 20, 20);
    /// Values along the simulated (actual) path.
    pub const ACTUAL: RGBColor = RGBColor(0, 150, 170);
    /// Certified / stable.
    pub const GOOD: RGBColor = RGBColor(46, 140, 60);
    /// Unstable / not certifiable.
    pub const BAD: RGBColor = RGBColor(200, 40, 40);
    /// Bracket between stable and unstable.
    pub const AMBER: RGBColor = RGBColor(235, 170, 40);
    /// Not certified (says nothing about stability).
    pub const NEUTRAL: RGBColor = RGBColor(190, 190, 190);
    /// Grid lines.
    pub const GRID: RGBColor = RGBColor(228, 228, 228);
    /// Text.
    pub const TEXT: RGBColor = RGBColor(30, 30, 30);
    /// The wall surface.
    pub const WALL: RGBColor = RGBColor(105, 105, 105);
    /// Per-H0 colours, by the H0's position in the study's list (proposed first).
    pub const H0: [RGBColor; 7] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
    ];
    /// The colour of the i-th requested H0.
    pub fn h0(i: usize) -> RGBColor {
        H0[i % H0.len()]
    }
    /// CSS hex of a colour.
    pub fn hex(c: RGBColor) -> String {
        format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
    }
}

type Res = Result<(), String>;

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// A figure: its size and how to draw it.
pub trait Plot {
    /// Logical size (px).
    fn size(&self) -> (u32, u32);
    /// Draws on `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res;
    /// For SVG: the raster to embed at the placeholder, as (x, y, w, h) in logical px and the
    /// RGB pixels with their width and height. Valid after `draw`.
    fn svg_raster(&self) -> Option<([i32; 4], u32, u32, Vec<u8>)> {
        None
    }
}

/// A rendered figure.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// The SVG document.
    pub svg: String,
    /// The PNG file's bytes.
    pub png: Vec<u8>,
}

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
    let tmp = tmp_dir.join(format!(".{tag}.{}.render.png", std::process::id()));
    let r = f(&tmp).and_then(|_| std::fs::read(&tmp).map_err(|e| format!("cannot read {}: {e}", tmp.display())));
    let _ = std::fs::remove_file(&tmp);
    r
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

// ---------------------------------------------------------------------------------------------
// Shared pieces.

/// Decimal places for tick labels over a range, so that ~8 ticks are distinct.
fn decimals(lo: f64, hi: f64) -> usize {
    let step = ((hi - lo).abs() / 8.0).max(1e-300);
    (-step.log10().floor()).clamp(0.0, 12.0) as usize
}

/// Tick labels of an axis: fixed decimals, or scientific notation when fixed would need more
/// than 4 decimals (keeps labels short enough not to collide with the axis title).
#[derive(Debug, Clone, Copy)]
struct Ticks {
    sci: bool,
    d: usize,
}

impl Ticks {
    fn new(lo: f64, hi: f64) -> Self {
        let d = decimals(lo, hi);
        if d <= 4 {
            return Self { sci: false, d };
        }
        let step = ((hi - lo).abs() / 8.0).max(1e-300);
        let e_max = lo.abs().max(hi.abs()).max(1e-300).log10().floor();
        let e_step = step.log10().floor();
        let digits = (e_max - e_step).max(0.0);
        if digits > 5.0 {
            // A narrow range far from zero: scientific notation would be no shorter.
            return Self { sci: false, d };
        }
        Self {
            sci: true,
            d: digits as usize,
        }
    }

    fn fmt(&self, v: f64) -> String {
        if !self.sci {
            return tick(v, self.d);
        }
        if v == 0.0 {
            return "0".into();
        }
        let s = format!("{v:.d$e}", d = self.d);
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.')),
            _ => s,
        }
    }
}

/// Tick label with `d` decimals, trailing zeros removed.
fn tick(v: f64, d: usize) -> String {
    let v = if v.abs() < 0.5 * 10f64.powi(-(d as i32)) {
        0.0
    } else {
        v
    };
    let s = format!("{v:.d$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A legend entry.
#[derive(Debug, Clone)]
pub struct LegendItem {
    /// Text.
    pub label: String,
    /// Swatch.
    pub swatch: Swatch,
}

/// A legend swatch.
#[derive(Debug, Clone, Copy)]
pub enum Swatch {
    /// A line of a colour and width (logical px).
    Line(RGBColor, f64),
    /// A dashed line.
    Dashed(RGBColor, f64),
    /// A filled box with an opacity (drawn with a thin grey border).
    Fill(RGBColor, f64),
    /// A light line with a dark outline (drawn on dark backgrounds).
    Outlined(RGBColor, f64),
    /// A circle marker.
    Dot(RGBColor),
    /// A cross marker.
    Cross(RGBColor),
}

fn item(label: impl Into<String>, swatch: Swatch) -> LegendItem {
    LegendItem {
        label: label.into(),
        swatch,
    }
}

const SWATCH_W: f64 = 30.0;
const LEGEND_ROW: f64 = 26.0;

/// Rows of legend items that fit `width` logical px.
fn legend_rows(items: &[LegendItem], width: f64) -> Vec<Vec<(usize, f64)>> {
    let f = Sc { k: 1.0, svg: true }.font(LEGEND);
    let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new()];
    let mut x = 0.0;
    for (i, it) in items.iter().enumerate() {
        let tw = f
            .box_size(&it.label)
            .map(|(w, _)| w as f64)
            .unwrap_or(8.0 * it.label.len() as f64);
        let w = SWATCH_W + 8.0 + tw + 26.0;
        if x > 0.0 && x + w > width {
            rows.push(Vec::new());
            x = 0.0;
        }
        if let Some(r) = rows.last_mut() {
            r.push((i, x));
        }
        x += w;
    }
    rows
}

/// Height (logical px) of the legend strip for `items` across `width`.
fn legend_height(items: &[LegendItem], width: f64) -> f64 {
    if items.is_empty() {
        0.0
    } else {
        legend_rows(items, width).len() as f64 * LEGEND_ROW + 10.0
    }
}

/// Draws the legend strip at the top of `area`, starting `x0` logical px from its left.
fn draw_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, items: &[LegendItem], x0: f64, sc: &Sc) -> Res {
    let (w, _) = area.dim_in_pixel();
    let width = w as f64 / sc.k - x0 - 10.0;
    for (r, row) in legend_rows(items, width).iter().enumerate() {
        let yc = 5.0 + (r as f64 + 0.5) * LEGEND_ROW;
        for &(i, x) in row {
            let it = &items[i];
            let (xs, ys) = (sc.px(x0 + x), sc.px(yc));
            let xe = sc.px(x0 + x + SWATCH_W);
            match it.swatch {
                Swatch::Line(c, lw) => area
                    .draw(&PathElement::new(vec![(xs, ys), (xe, ys)], sc.stroke(c, lw)))
                    .map_err(err)?,
                Swatch::Dashed(c, lw) => {
                    let seg = sc.px(7.0);
                    let mut a = xs;
                    while a < xe {
                        let b = (a + seg).min(xe);
                        area.draw(&PathElement::new(vec![(a, ys), (b, ys)], sc.stroke(c, lw)))
                            .map_err(err)?;
                        a += 2 * seg - seg / 2;
                    }
                }
                Swatch::Fill(c, alpha) => {
                    let r = [(xs, ys - sc.px(8.0)), (xe, ys + sc.px(8.0))];
                    area.draw(&Rectangle::new(r, c.mix(alpha).filled())).map_err(err)?;
                    area.draw(&Rectangle::new(r, sc.stroke(RGBColor(150, 150, 150), 1.0)))
                        .map_err(err)?;
                }
                Swatch::Outlined(c, lw) => {
                    area.draw(&PathElement::new(
                        vec![(xs, ys), (xe, ys)],
                        sc.stroke(colour::COMMANDED, lw + 3.0),
                    ))
                    .map_err(err)?;
                    area.draw(&PathElement::new(vec![(xs, ys), (xe, ys)], sc.stroke(c, lw)))
                        .map_err(err)?;
                }
                Swatch::Dot(c) => area
                    .draw(&Circle::new(((xs + xe) / 2, ys), sc.u(6.0), c.filled()))
                    .map_err(err)?,
                Swatch::Cross(c) => area
                    .draw(&Cross::new(((xs + xe) / 2, ys), sc.u(7.0), sc.stroke(c, 3.0)))
                    .map_err(err)?,
            }
            area.draw(&Text::new(
                it.label.clone(),
                (sc.px(x0 + x + SWATCH_W + 8.0), ys),
                sc.text(LEGEND, colour::TEXT).pos(Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(err)?;
        }
    }
    Ok(())
}

/// A dashed straight line in data coordinates, as short solid pieces (SVG-size friendly).
fn dashed_segments(a: (f64, f64), b: (f64, f64), pieces: usize) -> Vec<Vec<(f64, f64)>> {
    let n = pieces.max(1);
    (0..n)
        .map(|i| {
            let t0 = i as f64 / n as f64;
            let t1 = (i as f64 + 0.55) / n as f64;
            vec![
                (a.0 + (b.0 - a.0) * t0, a.1 + (b.1 - a.1) * t0),
                (a.0 + (b.0 - a.0) * t1, a.1 + (b.1 - a.1) * t1),
            ]
        })
        .collect()
}

/// Pads a range by a fraction of its span on both sides (a degenerate range gets ±pad·|v| or ±1).
fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 && span.is_finite() {
        (lo - frac * span, hi + frac * span)
    } else {
        let d = if lo != 0.0 { frac * lo.abs() } else { 1.0 };
        (lo - d, hi + d)
    }
}

fn min_max(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)))
}

/// A usable axis range from data extremes: a degenerate one is widened, a missing one (no
/// finite data) becomes [0, 1].
fn span((lo, hi): (f64, f64)) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        padded(lo, hi, 0.05)
    }
}

/// Drops points that land within a pixel of the last kept one (the end points are kept): the
/// figures stay pixel-identical while dense certificate samples do not bloat the SVG.
fn thin(pts: &[(f64, f64)], px: impl Fn(&(f64, f64)) -> (i32, i32)) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(pts.len().min(4096));
    let mut last: Option<(i32, i32)> = None;
    for (i, p) in pts.iter().enumerate() {
        let c = px(p);
        if i + 1 == pts.len() || last.is_none_or(|l| (l.0 - c.0).abs() + (l.1 - c.1).abs() >= 1) {
            out.push(*p);
            last = Some(c);
        }
    }
    out
}

/// Splits a polyline into the runs of points whose y lies in [lo, hi] (plotters would clamp
/// the others onto the border).
fn runs_within(pts: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for &p in pts {
        if p.1 >= lo && p.1 <= hi {
            cur.push(p);
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Text on a translucent white box, so that lines beneath do not strike through it. `pos` is
/// relative to `area`.
fn boxed_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    pos: (i32, i32),
    h: HPos,
    v: VPos,
    style: TextStyle,
    sc: &Sc,
) -> Res {
    let (w, ht) = area.estimate_text_size(text, &style).map_err(err)?;
    let (w, ht) = (w as i32, ht as i32);
    let x0 = match h {
        HPos::Left => pos.0,
        HPos::Center => pos.0 - w / 2,
        HPos::Right => pos.0 - w,
    };
    let y0 = match v {
        VPos::Top => pos.1,
        VPos::Center => pos.1 - ht / 2,
        VPos::Bottom => pos.1 - ht,
    };
    let pad = sc.px(4.0);
    area.draw(&Rectangle::new(
        [(x0 - pad, y0 - pad), (x0 + w + pad, y0 + ht + pad)],
        WHITE.mix(0.88).filled(),
    ))
    .map_err(err)?;
    area.draw(&Text::new(text.to_string(), pos, style.pos(Pos::new(h, v))))
        .map_err(err)
}

/// Clips the half-plane {a·p < c} to the rectangle; returns the polygon (possibly empty).
fn half_plane_in_rect(a: (f64, f64), c: f64, x: (f64, f64), y: (f64, f64)) -> Vec<(f64, f64)> {
    let corners = [(x.0, y.0), (x.1, y.0), (x.1, y.1), (x.0, y.1)];
    let f = |p: (f64, f64)| a.0 * p.0 + a.1 * p.1 - c;
    let mut out = Vec::new();
    for i in 0..4 {
        let (p, q) = (corners[i], corners[(i + 1) % 4]);
        let (fp, fq) = (f(p), f(q));
        if fp < 0.0 {
            out.push(p);
        }
        if (fp < 0.0) != (fq < 0.0) {
            let t = fp / (fp - fq);
            out.push((p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1)));
        }
    }
    out
}

/// A labelled, coloured polyline (data coordinates).
#[derive(Debug, Clone)]
pub struct Trace {
    /// Legend text.
    pub label: String,
    /// Colour.
    pub colour: RGBColor,
    /// Points.
    pub points: Vec<(f64, f64)>,
}

/// A point in data coordinates.
type Pt = (f64, f64);

/// Samples (t, σmin, σmax) along a path (s, m/N, m/N).
pub type SigmaSamples = Vec<(f64, f64, f64)>;

/// A wall in plot coordinates: points with a.0·h + a.1·v < c are inside the wall.
#[derive(Debug, Clone)]
pub struct WallLine {
    /// Coefficients on the (horizontal, vertical) plot coordinates.
    pub a: (f64, f64),
    /// Right-hand side.
    pub c: f64,
    /// Legend text.
    pub label: String,
}

impl WallLine {
    /// The wall line's end points within a rectangle (None if it misses it).
    fn segment(&self, x: (f64, f64), y: (f64, f64)) -> Option<((f64, f64), (f64, f64))> {
        let mut pts = Vec::new();
        let (a, b, c) = (self.a.0, self.a.1, self.c);
        if b.abs() > 1e-12 {
            for xx in [x.0, x.1] {
                let yy = (c - a * xx) / b;
                if yy >= y.0 && yy <= y.1 {
                    pts.push((xx, yy));
                }
            }
        }
        if a.abs() > 1e-12 {
            for yy in [y.0, y.1] {
                let xx = (c - b * yy) / a;
                if xx >= x.0 && xx <= x.1 {
                    pts.push((xx, yy));
                }
            }
        }
        (pts.len() >= 2).then(|| (pts[0], pts[pts.len() - 1]))
    }
}

fn style<'m, 'a, 'b, DB: DrawingBackend, X, Y>(
    m: &'m mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>,
    sc: &Sc,
) -> &'m mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    m.light_line_style(TRANSPARENT)
        .bold_line_style(colour::GRID.stroke_width(sc.u(1.0)))
        .axis_style(colour::TEXT.stroke_width(sc.u(1.0)))
        .label_style(sc.text(TICK, colour::TEXT))
        .axis_desc_style(sc.text(DESC, colour::TEXT))
        .set_all_tick_mark_size(sc.px(5.0))
}

// ---------------------------------------------------------------------------------------------
// Figure 1: the end-point path and the wall.

/// Figure 1 data.
#[derive(Debug, Clone)]
pub struct PathPlot {
    /// Horizontal axis label.
    pub h_label: String,
    /// Vertical axis label.
    pub v_label: String,
    /// Commanded tip path (h, v) (m).
    pub commanded: Vec<(f64, f64)>,
    /// Actual paths.
    pub actual: Vec<Trace>,
    /// The wall, if known.
    pub wall: Option<WallLine>,
    /// Text drawn in the plot when there is no simulation.
    pub note: Option<String>,
}

impl PathPlot {
    fn legend(&self) -> Vec<LegendItem> {
        let mut v = vec![item("commanded tip path", Swatch::Line(colour::COMMANDED, 2.5))];
        for a in &self.actual {
            v.push(item(a.label.clone(), Swatch::Line(a.colour, 2.0)));
        }
        if let Some(w) = &self.wall {
            v.push(item(w.label.clone(), Swatch::Line(colour::WALL, 4.0)));
            v.push(item("inside the wall", Swatch::Fill(colour::NEUTRAL, 0.45)));
        }
        v.push(item("start", Swatch::Dot(colour::COMMANDED)));
        v
    }
}

impl Plot for PathPlot {
    fn size(&self) -> (u32, u32) {
        (WIDTH, 560 + legend_height(&self.legend(), WIDTH as f64 - 110.0) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let lh = legend_height(&legend, WIDTH as f64 - 110.0);
        let (_, h) = root.dim_in_pixel();
        let (top, bottom) = root.split_vertically(h as i32 - sc.px(lh));
        let all = self
            .commanded
            .iter()
            .chain(self.actual.iter().flat_map(|a| a.points.iter()));
        let (h0, h1) = span(min_max(all.clone().map(|p| p.0)));
        let (v0, v1) = span(min_max(all.map(|p| p.1)));
        // An axis along which the path hardly moves (a straight line, spline rounding) gets at
        // least a tenth of the other's span, so that rounding noise is not magnified.
        let widen = |lo: f64, hi: f64, other: f64| {
            let min = 0.1 * other;
            if hi - lo < min {
                let mid = 0.5 * (lo + hi);
                (mid - 0.5 * min, mid + 0.5 * min)
            } else {
                (lo, hi)
            }
        };
        let (sh, sv) = (h1 - h0, v1 - v0);
        let (h0, h1) = widen(h0, h1, sv);
        let (v0, v1) = widen(v0, v1, sh);
        let (h0, h1) = padded(h0, h1, 0.05);
        let (v0, v1) = padded(v0, v1, 0.12);
        let mut chart = ChartBuilder::on(&top)
            .margin(sc.px(12.0))
            .margin_right(sc.px(24.0))
            .x_label_area_size(sc.px(56.0))
            .y_label_area_size(sc.px(86.0))
            .build_cartesian_2d(h0..h1, v0..v1)
            .map_err(err)?;
        let (dh, dv) = (Ticks::new(h0, h1), Ticks::new(v0, v1));
        let fh = |x: &f64| dh.fmt(*x);
        let fv = |x: &f64| dv.fmt(*x);
        style(&mut chart.configure_mesh(), sc)
            .x_desc(self.h_label.as_str())
            .y_desc(self.v_label.as_str())
            .x_label_formatter(&fh)
            .y_label_formatter(&fv)
            .draw()
            .map_err(err)?;
        if let Some(w) = &self.wall {
            let poly = half_plane_in_rect(w.a, w.c, (h0, h1), (v0, v1));
            if poly.len() >= 3 {
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, colour::NEUTRAL.mix(0.45).filled())))
                    .map_err(err)?;
            }
            if let Some((a, b)) = w.segment((h0, h1), (v0, v1)) {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![a, b],
                        sc.stroke(colour::WALL, 4.0),
                    )))
                    .map_err(err)?;
            }
        }
        let cmd = thin(&self.commanded, |p| chart.backend_coord(p));
        chart
            .draw_series(LineSeries::new(cmd, sc.stroke(colour::COMMANDED, 2.5)))
            .map_err(err)?;
        for a in &self.actual {
            let pts = thin(&a.points, |p| chart.backend_coord(p));
            chart
                .draw_series(LineSeries::new(pts, sc.stroke(a.colour, 2.0)))
                .map_err(err)?;
        }
        if let Some(&p) = self.commanded.first() {
            chart
                .draw_series(std::iter::once(Circle::new(p, sc.u(6.0), colour::COMMANDED.filled())))
                .map_err(err)?;
        }
        if let Some(n) = &self.note {
            let (xr, yr) = chart.plotting_area().get_pixel_range();
            let (bx, by) = top.get_base_pixel();
            boxed_text(
                &top,
                n,
                (xr.start - bx + sc.px(12.0), yr.start - by + sc.px(12.0)),
                HPos::Left,
                VPos::Top,
                sc.text(LEGEND, colour::BAD),
                sc,
            )?;
        }
        draw_legend(&bottom, &legend, 98.0, sc)
    }
}

// ---------------------------------------------------------------------------------------------
// Figure 2: σ(S) along the path.

/// An H0 level drawn as a horizontal line.
#[derive(Debug, Clone)]
pub struct Level {
    /// Value (m/N).
    pub value: f64,
    /// Label.
    pub label: String,
    /// Colour.
    pub colour: RGBColor,
    /// Emphasised (the proposed H0).
    pub strong: bool,
}

/// Figure 2 data.
#[derive(Debug, Clone)]
pub struct SigmaPlot {
    /// At the certificate's samples.
    pub commanded: SigmaSamples,
    /// Along the actual path of a run: label and samples.
    pub actual: Option<(String, SigmaSamples)>,
    /// Certified lower bound of inf σmin(S) (m/N).
    pub lower_bound: f64,
    /// Certified upper bound of sup σmax(S) (m/N).
    pub upper_bound: f64,
    /// The argmin (t, σmin).
    pub argmin: (f64, f64),
    /// H0 levels.
    pub levels: Vec<Level>,
}

impl SigmaPlot {
    fn legend(&self) -> Vec<LegendItem> {
        let mut v = vec![
            item("σmin(S), commanded", Swatch::Line(colour::COMMANDED, 2.5)),
            item("σmax(S), commanded", Swatch::Line(colour::COMMANDED, 1.2)),
        ];
        if let Some((l, _)) = &self.actual {
            v.push(item(
                format!("σmin(S), actual ({l})"),
                Swatch::Line(colour::ACTUAL, 2.5),
            ));
            v.push(item(
                format!("σmax(S), actual ({l})"),
                Swatch::Line(colour::ACTUAL, 1.2),
            ));
        }
        v.push(item(
            "certified bounds (inf σmin, sup σmax)",
            Swatch::Dashed(colour::GOOD, 2.0),
        ));
        for l in &self.levels {
            v.push(item(
                l.label.clone(),
                Swatch::Dashed(l.colour, if l.strong { 3.0 } else { 1.8 }),
            ));
        }
        v.push(item("argmin of σmin(S)", Swatch::Dot(colour::BAD)));
        v
    }
}

const SIGMA_MAIN_H: f64 = 470.0;
const SIGMA_ZOOM_H: f64 = 280.0;

impl Plot for SigmaPlot {
    fn size(&self) -> (u32, u32) {
        let lh = legend_height(&self.legend(), WIDTH as f64 - 110.0);
        (WIDTH, (SIGMA_MAIN_H + SIGMA_ZOOM_H + lh) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let lh = legend_height(&legend, WIDTH as f64 - 110.0);
        let (_, h) = root.dim_in_pixel();
        let (top, bottom) = root.split_vertically(h as i32 - sc.px(lh));
        let (main, zoom) = top.split_vertically(sc.px(SIGMA_MAIN_H));
        let act = self.actual.iter().flat_map(|a| a.1.iter());
        let (t0, t1) = span(min_max(self.commanded.iter().chain(act.clone()).map(|p| p.0)));
        let y_hi = min_max(
            self.commanded
                .iter()
                .chain(act.clone())
                .map(|p| p.2)
                .chain(self.levels.iter().map(|l| l.value))
                .chain(std::iter::once(self.upper_bound)),
        )
        .1;
        let y_hi = if y_hi.is_finite() && y_hi > 0.0 { y_hi } else { 1.0 };
        let tt = Ticks::new(t0, t1);
        let ft = |x: &f64| tt.fmt(*x);
        let pick = |pts: &[(f64, f64, f64)], k: usize| -> Vec<(f64, f64)> {
            pts.iter().map(|p| (p.0, if k == 1 { p.1 } else { p.2 })).collect()
        };
        let cmd_min = pick(&self.commanded, 1);
        let cmd_max = pick(&self.commanded, 2);
        let act_min = self.actual.as_ref().map(|a| pick(&a.1, 1));
        let act_max = self.actual.as_ref().map(|a| pick(&a.1, 2));
        // The detail panel: the band around inf σmin(S), its certified bound and the proposed H0.
        let proposed = self.levels.iter().find(|l| l.strong).map(|l| l.value);
        let mut near = vec![self.lower_bound, self.argmin.1];
        near.extend(proposed);
        if let Some(a) = &act_min {
            near.extend(a.iter().map(|p| p.1).reduce(f64::min));
        }
        let (z_lo, mut z_hi) = min_max(near.into_iter());
        // Show the whole σmin(S) curves when they stay near the band.
        for curve in std::iter::once(&cmd_min).chain(act_min.as_ref()) {
            if let Some(c_hi) = curve.iter().map(|p| p.1).reduce(f64::max)
                && c_hi > z_hi
                && c_hi - z_lo < 0.5 * z_lo.abs()
            {
                z_hi = c_hi;
            }
        }
        let span = (z_hi - z_lo).max(0.02 * z_hi.abs()).max(1e-12);
        let (z0, z1) = (z_lo - 0.7 * span, z_hi + 0.7 * span);
        for (area, (y0, y1), zoomed) in [(&main, (0.0, y_hi * 1.06), false), (&zoom, (z0, z1), true)] {
            let mut chart = ChartBuilder::on(area)
                .margin(sc.px(12.0))
                .margin_right(sc.px(24.0))
                .margin_top(sc.px(if zoomed { 30.0 } else { 12.0 }))
                .x_label_area_size(sc.px(if zoomed { 56.0 } else { 30.0 }))
                .y_label_area_size(sc.px(96.0))
                .build_cartesian_2d(t0..t1, y0..y1)
                .map_err(err)?;
            let ty = Ticks::new(y0, y1);
            let fy = |x: &f64| ty.fmt(*x);
            let mut m = chart.configure_mesh();
            style(&mut m, sc)
                .y_desc(if zoomed {
                    "detail (m/N)"
                } else {
                    "singular values of S = J Kp⁻¹ Jᵀ (m/N)"
                })
                .x_label_formatter(&ft)
                .y_label_formatter(&fy)
                .y_labels(if zoomed { 5 } else { 10 });
            if zoomed {
                m.x_desc("time t (s)");
            }
            m.draw().map_err(err)?;
            let inside = |v: f64| v >= y0 && v <= y1;
            for l in self.levels.iter().filter(|l| inside(l.value)) {
                for seg in dashed_segments((t0, l.value), (t1, l.value), 48) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            seg,
                            sc.stroke(l.colour, if l.strong { 3.0 } else { 1.8 }),
                        )))
                        .map_err(err)?;
                }
            }
            for v in [self.lower_bound, self.upper_bound].into_iter().filter(|v| inside(*v)) {
                for seg in dashed_segments((t0, v), (t1, v), 80) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(seg, sc.stroke(colour::GOOD, 2.0))))
                        .map_err(err)?;
                }
            }
            // (points, colour, width), the commanded curves drawn last (on top).
            let mut lines: Vec<(&[Pt], RGBColor, f64)> = Vec::new();
            if let (Some(a), Some(b)) = (&act_max, &act_min) {
                lines.push((a, colour::ACTUAL, 1.2));
                lines.push((b, colour::ACTUAL, 2.5));
            }
            lines.push((&cmd_max, colour::COMMANDED, 1.2));
            lines.push((&cmd_min, colour::COMMANDED, 2.5));
            for (pts, c, w) in lines {
                for run in runs_within(pts, y0, y1) {
                    let run = thin(&run, |p| chart.backend_coord(p));
                    chart.draw_series(LineSeries::new(run, sc.stroke(c, w))).map_err(err)?;
                }
            }
            if inside(self.argmin.1) {
                chart
                    .draw_series(std::iter::once(Circle::new(
                        self.argmin,
                        sc.u(6.0),
                        colour::BAD.filled(),
                    )))
                    .map_err(err)?;
            }
            if zoomed {
                let (xr, yr) = chart.plotting_area().get_pixel_range();
                let (bx, by) = area.get_base_pixel();
                let text = format!(
                    "detail near inf σmin(S): ● inf σmin(S) = {:.4e} m/N at t = {:.3} s",
                    self.argmin.1, self.argmin.0
                );
                area.draw(&Text::new(
                    text,
                    (xr.start - bx, yr.start - by - sc.px(8.0)),
                    sc.text(LEGEND, colour::BAD).pos(Pos::new(HPos::Left, VPos::Bottom)),
                ))
                .map_err(err)?;
            }
        }
        draw_legend(&bottom, &legend, 108.0, sc)
    }
}

// ---------------------------------------------------------------------------------------------
// Figure 3: normal force vs time, one panel per H0.

/// One run's panel.
#[derive(Debug, Clone)]
pub struct ForcePanel {
    /// Panel title (H0 and verdict).
    pub title: String,
    /// Title colour (verdict).
    pub title_colour: RGBColor,
    /// Line colour (the H0's).
    pub colour: RGBColor,
    /// (t, f_n) (s, N).
    pub points: Vec<(f64, f64)>,
    /// Steady sliding window the verdict judged (s).
    pub steady_s: Option<[f64; 2]>,
    /// Mean force over the steady window (N).
    pub mean_n: Option<f64>,
}

/// Figure 3 data.
#[derive(Debug, Clone)]
pub struct ForcePlot {
    /// Panels, top to bottom.
    pub panels: Vec<ForcePanel>,
}

const PANEL_H: f64 = 200.0;

impl ForcePlot {
    fn legend(&self) -> Vec<LegendItem> {
        vec![
            item(
                "normal contact force f_n (each H0 in its colour, as in figures 1, 2 and 4)",
                Swatch::Line(colour::h0(0), 2.0),
            ),
            item(
                "steady sliding window judged by the verdict",
                Swatch::Fill(colour::GOOD, 0.15),
            ),
            item("mean force over that window", Swatch::Dashed(colour::TEXT, 1.5)),
        ]
    }
}

impl Plot for ForcePlot {
    fn size(&self) -> (u32, u32) {
        let n = self.panels.len().max(1) as f64;
        (
            WIDTH,
            (n * PANEL_H + 50.0 + legend_height(&self.legend(), WIDTH as f64 - 110.0)) as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let lh = legend_height(&legend, WIDTH as f64 - 110.0);
        let (_, h) = root.dim_in_pixel();
        let (top, bottom) = root.split_vertically(h as i32 - sc.px(lh));
        let (t0, t1) = span(min_max(self.panels.iter().flat_map(|p| p.points.iter().map(|q| q.0))));
        let n = self.panels.len();
        let breaks: Vec<i32> = (1..n).map(|i| sc.px(i as f64 * PANEL_H)).collect();
        let areas = top.split_by_breakpoints(&[] as &[i32], &breaks);
        let dt = Ticks::new(t0, t1);
        let ft = |x: &f64| dt.fmt(*x);
        for (i, (p, area)) in self.panels.iter().zip(areas.iter()).enumerate() {
            let last = i + 1 == n;
            let (_, f_all) = min_max(p.points.iter().map(|q| q.1));
            // An impact peak far above everything after the transient (a start inside the wall)
            // would flatten the steady force to a line at the bottom: the axis then ends above
            // the force after the transient and the peak is stated, off scale.
            let f_late = p
                .steady_s
                .map(|w| min_max(p.points.iter().filter(|q| q.0 >= w[0]).map(|q| q.1)).1)
                .filter(|f| f.is_finite() && *f > 0.0);
            let clip = f_late.filter(|fl| f_all > 2.5 * fl).map(|fl| fl * 1.6);
            let f1 = match clip {
                Some(c) => c,
                None if f_all.is_finite() && f_all > 0.0 => f_all * 1.25,
                None => 1.0,
            };
            let mut chart = ChartBuilder::on(area)
                .margin_left(sc.px(12.0))
                .margin_right(sc.px(24.0))
                .margin_top(sc.px(34.0))
                .margin_bottom(sc.px(4.0))
                .x_label_area_size(sc.px(if last { 56.0 } else { 22.0 }))
                .y_label_area_size(sc.px(86.0))
                .build_cartesian_2d(t0..t1, 0.0..f1)
                .map_err(err)?;
            let df = Ticks::new(0.0, f1 * 2.0);
            let ff = |x: &f64| df.fmt(*x);
            let mut m = chart.configure_mesh();
            style(&mut m, sc);
            m.y_desc("f_n (N)")
                .x_label_formatter(&ft)
                .y_label_formatter(&ff)
                .y_labels(5);
            if last {
                m.x_desc("time t (s)");
            }
            m.draw().map_err(err)?;
            if let Some([w0, w1]) = p.steady_s {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(w0, 0.0), (w1, f1)],
                        colour::GOOD.mix(0.15).filled(),
                    )))
                    .map_err(err)?;
            }
            let shown: Vec<(f64, f64)> = p.points.iter().map(|&(t, f)| (t, f.min(f1))).collect();
            let pts = thin(&shown, |q| chart.backend_coord(q));
            chart
                .draw_series(LineSeries::new(pts, sc.stroke(p.colour, 2.0)))
                .map_err(err)?;
            // The mean on top of the force (a steady force coincides with it).
            if let (Some([w0, w1]), Some(mean)) = (p.steady_s, p.mean_n) {
                for seg in dashed_segments((w0, mean), (w1, mean), 30) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(seg, sc.stroke(colour::TEXT, 1.5))))
                        .map_err(err)?;
                }
            }
            let (xr, yr) = chart.plotting_area().get_pixel_range();
            let (ax, ay) = area.get_base_pixel();
            if clip.is_some()
                && let Some(&(tp, fp)) = p.points.iter().max_by(|a, b| a.1.total_cmp(&b.1))
            {
                boxed_text(
                    area,
                    &format!("impact peak {fp:.1} N at t = {tp:.3} s (off scale)"),
                    (xr.end - ax - sc.px(8.0), yr.start - ay + sc.px(8.0)),
                    HPos::Right,
                    VPos::Top,
                    sc.text(LEGEND - 2.0, colour::TEXT),
                    sc,
                )?;
            }
            area.draw(&Text::new(
                p.title.clone(),
                (xr.start - ax, yr.start - ay - sc.px(8.0)),
                sc.text(TITLE, p.title_colour).pos(Pos::new(HPos::Left, VPos::Bottom)),
            ))
            .map_err(err)?;
        }
        draw_legend(&bottom, &legend, 98.0, sc)
    }
}

// ---------------------------------------------------------------------------------------------
// Figure 4: the stability picture in H0.

/// What an interval of a row means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Band {
    /// Certified or found stable.
    Good,
    /// Between the last stable and the first unstable value found.
    Bracket,
    /// Found unstable.
    Bad,
    /// Not certified (no conclusion).
    Unknown,
}

impl Band {
    fn colour(self) -> RGBColor {
        match self {
            Band::Good => colour::GOOD,
            Band::Bracket => colour::AMBER,
            Band::Bad => colour::BAD,
            Band::Unknown => colour::NEUTRAL,
        }
    }
}

/// One row of the picture.
#[derive(Debug, Clone)]
pub struct BandRow {
    /// Row label (left of the axis).
    pub label: String,
    /// Intervals [h0_a, h0_b] (m/N) and what they mean.
    pub bands: Vec<(f64, f64, Band)>,
    /// Point results (H0, stable?) drawn on the row: dot = stable, cross = unstable.
    pub points: Vec<(f64, Option<bool>)>,
    /// A value to label on the row (the bound or boundary estimate, m/N) and its text.
    pub mark: Option<(f64, String)>,
}

/// Figure 4 data.
#[derive(Debug, Clone)]
pub struct StabilityPlot {
    /// Rows, top to bottom.
    pub rows: Vec<BandRow>,
    /// Requested H0 values: value, label, colour.
    pub requested: Vec<(f64, String, RGBColor)>,
    /// Spectral radius of the monodromy matrix vs H0 (m/N, 1).
    pub rho: Vec<(f64, f64)>,
    /// Right end of the H0 axis (m/N).
    pub x_max: f64,
}

const ROW_H: f64 = 70.0;
/// Half the bar thickness, in rows.
const BAR_HALF: f64 = 0.22;
const LEFT_W: f64 = 250.0;
const RHO_H: f64 = 300.0;

impl StabilityPlot {
    fn legend(&self) -> Vec<LegendItem> {
        let mut v = vec![
            item("certified / stable", Swatch::Fill(Band::Good.colour(), 0.85)),
            item(
                "not certified (no conclusion)",
                Swatch::Fill(Band::Unknown.colour(), 0.85),
            ),
            item("boundary bracket", Swatch::Fill(Band::Bracket.colour(), 0.85)),
            item("unstable", Swatch::Fill(Band::Bad.colour(), 0.85)),
            item("simulated run: stable", Swatch::Dot(colour::TEXT)),
            item("simulated run: unstable", Swatch::Cross(colour::TEXT)),
        ];
        if !self.rho.is_empty() {
            v.push(item("ρ(monodromy matrix)", Swatch::Line(colour::COMMANDED, 2.5)));
        }
        for (_, l, c) in &self.requested {
            v.push(item(l.clone(), Swatch::Dashed(*c, 2.0)));
        }
        v
    }
    fn top_h(&self) -> f64 {
        self.rows.len() as f64 * ROW_H + 70.0
    }
}

impl Plot for StabilityPlot {
    fn size(&self) -> (u32, u32) {
        let rho = if self.rho.is_empty() { 0.0 } else { RHO_H };
        (
            WIDTH,
            (self.top_h() + rho + legend_height(&self.legend(), WIDTH as f64 - 40.0)) as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let lh = legend_height(&legend, WIDTH as f64 - 40.0);
        let (_, h) = root.dim_in_pixel();
        let (upper, bottom) = root.split_vertically(h as i32 - sc.px(lh));
        let (bars, rho_area) = upper.split_vertically(sc.px(self.top_h()));
        let x_max = self.x_max;
        let n = self.rows.len() as f64;
        let dx = Ticks::new(0.0, x_max);
        let fx = |x: &f64| dx.fmt(*x);
        let mut chart = ChartBuilder::on(&bars)
            .margin(sc.px(12.0))
            .margin_right(sc.px(24.0))
            .x_label_area_size(sc.px(52.0))
            .y_label_area_size(sc.px(LEFT_W))
            .build_cartesian_2d(0.0..x_max, 0.0..n)
            .map_err(err)?;
        style(&mut chart.configure_mesh(), sc)
            .disable_y_mesh()
            .disable_y_axis()
            .x_desc("compensator gain H0 (m/N)")
            .x_label_formatter(&fx)
            .draw()
            .map_err(err)?;
        for (i, r) in self.rows.iter().enumerate() {
            let yc = n - i as f64 - 0.5;
            for &(a, b, band) in &r.bands {
                let (a, b) = (a.clamp(0.0, x_max), b.clamp(0.0, x_max));
                if b > a {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(a, yc - BAR_HALF), (b, yc + BAR_HALF)],
                            band.colour().mix(0.85).filled(),
                        )))
                        .map_err(err)?;
                }
            }
            for &(x, stable) in &r.points {
                let p = (x, yc);
                match stable {
                    Some(true) => chart
                        .draw_series(std::iter::once(Circle::new(p, sc.u(7.0), colour::TEXT.filled())))
                        .map_err(err)?,
                    Some(false) => chart
                        .draw_series(std::iter::once(Cross::new(p, sc.u(8.0), sc.stroke(colour::TEXT, 3.0))))
                        .map_err(err)?,
                    None => chart
                        .draw_series(std::iter::once(Circle::new(p, sc.u(7.0), sc.stroke(colour::TEXT, 2.0))))
                        .map_err(err)?,
                };
            }
            let (bx, by) = bars.get_base_pixel();
            let (px, py) = chart.backend_coord(&(0.0, yc));
            bars.draw(&Text::new(
                r.label.clone(),
                (px - bx - sc.px(12.0), py - by),
                sc.text(LEGEND, colour::TEXT).pos(Pos::new(HPos::Right, VPos::Center)),
            ))
            .map_err(err)?;
        }
        for (v, _, c) in &self.requested {
            for seg in dashed_segments((*v, 0.0), (*v, n), 12) {
                chart
                    .draw_series(std::iter::once(PathElement::new(seg, sc.stroke(*c, 2.0))))
                    .map_err(err)?;
            }
        }
        // Value labels last: above the lines.
        let (bx, by) = bars.get_base_pixel();
        for (i, r) in self.rows.iter().enumerate() {
            let yc = n - i as f64 - 0.5;
            if let Some((x, text)) = &r.mark
                && *x >= 0.0
                && *x <= x_max
            {
                // A tick across the bar at the value, and its label above the bar (in the gap
                // between rows, so that it never covers the bar's markers).
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(*x, yc - BAR_HALF - 0.06), (*x, yc + BAR_HALF + 0.06)],
                        sc.stroke(colour::TEXT, 2.0),
                    )))
                    .map_err(err)?;
                let (mx, my) = chart.backend_coord(&(*x, yc + BAR_HALF));
                boxed_text(
                    &bars,
                    text,
                    (mx - bx + sc.px(4.0), my - by - sc.px(6.0)),
                    HPos::Left,
                    VPos::Bottom,
                    sc.text(LEGEND - 2.0, colour::TEXT),
                    sc,
                )?;
            }
        }
        if !self.rho.is_empty() {
            let (_, r1) = min_max(self.rho.iter().map(|p| p.1));
            let y1 = (r1.max(1.0) * 1.08).min(1e6);
            let (r0, _) = min_max(self.rho.iter().map(|p| p.1));
            let y0 = (r0.min(1.0) - 0.08 * (y1 - r0.min(1.0))).max(0.0);
            let mut c2 = ChartBuilder::on(&rho_area)
                .margin(sc.px(12.0))
                .margin_right(sc.px(24.0))
                .x_label_area_size(sc.px(52.0))
                .y_label_area_size(sc.px(LEFT_W))
                .build_cartesian_2d(0.0..x_max, y0..y1)
                .map_err(err)?;
            let dy = Ticks::new(y0, y1);
            let fy = |x: &f64| dy.fmt(*x);
            style(&mut c2.configure_mesh(), sc)
                .x_desc("compensator gain H0 (m/N)")
                .x_label_formatter(&fx)
                .y_label_formatter(&fy)
                .draw()
                .map_err(err)?;
            // The axis name beside the tick labels, like the row labels above (the wide label
            // area keeps both H0 axes aligned, which would push a rotated name far left).
            {
                let (xr, yr) = c2.plotting_area().get_pixel_range();
                let (bx, by) = rho_area.get_base_pixel();
                rho_area
                    .draw(&Text::new(
                        "spectral radius ρ".to_string(),
                        (xr.start - bx - sc.px(64.0), (yr.start + yr.end) / 2 - by),
                        sc.text(LEGEND, colour::TEXT).pos(Pos::new(HPos::Right, VPos::Center)),
                    ))
                    .map_err(err)?;
            }
            c2.draw_series(std::iter::once(Rectangle::new(
                [(0.0, 1.0), (x_max, y1)],
                colour::BAD.mix(0.08).filled(),
            )))
            .map_err(err)?;
            c2.draw_series(std::iter::once(PathElement::new(
                vec![(0.0, 1.0), (x_max, 1.0)],
                sc.stroke(colour::BAD, 1.5),
            )))
            .map_err(err)?;
            for (v, _, c) in &self.requested {
                for seg in dashed_segments((*v, y0), (*v, y1), 12) {
                    c2.draw_series(std::iter::once(PathElement::new(seg, sc.stroke(*c, 2.0))))
                        .map_err(err)?;
                }
            }
            c2.draw_series(LineSeries::new(
                self.rho.iter().copied(),
                sc.stroke(colour::COMMANDED, 2.5),
            ))
            .map_err(err)?;
            c2.draw_series(
                self.rho
                    .iter()
                    .map(|&p| Circle::new(p, sc.u(4.0), colour::COMMANDED.filled())),
            )
            .map_err(err)?;
            let (xr, yr) = c2.plotting_area().get_pixel_range();
            let (bx, by) = rho_area.get_base_pixel();
            boxed_text(
                &rho_area,
                "ρ > 1 (shaded): the linearised sampled loop is unstable",
                (xr.start - bx + sc.px(10.0), yr.start - by + sc.px(10.0)),
                HPos::Left,
                VPos::Top,
                sc.text(LEGEND, colour::BAD),
                sc,
            )?;
        }
        draw_legend(&bottom, &legend, 20.0, sc)
    }
}

// ---------------------------------------------------------------------------------------------
// Figure 5: the workspace map.

/// Viridis-like colour map (t in [0, 1]): perceptually ordered, readable in grey.
pub fn viridis(t: f64) -> RGBColor {
    const S: [(f64, [f64; 3]); 9] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.125, [71.0, 44.0, 122.0]),
        (0.25, [59.0, 81.0, 139.0]),
        (0.375, [44.0, 113.0, 142.0]),
        (0.5, [33.0, 144.0, 141.0]),
        (0.625, [39.0, 173.0, 129.0]),
        (0.75, [92.0, 200.0, 99.0]),
        (0.875, [170.0, 220.0, 50.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let i = ((t * 8.0).floor() as usize).min(7);
    let (a, ca) = S[i];
    let (b, cb) = S[i + 1];
    let u = (t - a) / (b - a);
    let c = |k: usize| (ca[k] + u * (cb[k] - ca[k])).round() as u8;
    RGBColor(c(0), c(1), c(2))
}

/// Figure 5 data.
#[derive(Debug)]
pub struct MapPlot<'a> {
    /// The map.
    pub map: &'a WorkspaceMap,
    /// The proposed H0 (m/N): cells with σmin(S) ≤ H0 are shaded.
    pub h0: f64,
    /// The wall in map coordinates (planar maps only).
    pub wall: Option<WallLine>,
    /// Colour-scale maximum (m/N).
    pub scale_max: f64,
    placeholder: Cell<Option<[i32; 4]>>,
}

impl<'a> MapPlot<'a> {
    /// A map figure.
    pub fn new(map: &'a WorkspaceMap, h0: f64, wall: Option<WallLine>) -> Self {
        let m = map.max_finite();
        Self {
            map,
            h0,
            wall,
            scale_max: if m > 0.0 { m } else { 1.0 },
            placeholder: Cell::new(None),
        }
    }

    fn cell_rgb(&self, v: f64) -> [u8; 3] {
        if !v.is_finite() {
            return [255, 255, 255];
        }
        let c = viridis(v / self.scale_max);
        if v <= self.h0 {
            // The shaded region: the colour washed out towards a light red, its structure
            // still visible.
            let mix = |a: u8, b: u8| ((a as f64) * 0.3 + (b as f64) * 0.7).round() as u8;
            [mix(c.0, 250), mix(c.1, 200), mix(c.2, 200)]
        } else {
            [c.0, c.1, c.2]
        }
    }

    /// The map's pixels at grid resolution, top row first (the highest y).
    fn raster(&self) -> Vec<u8> {
        let (nx, ny) = (self.map.nx, self.map.ny);
        let mut rgb = Vec::with_capacity(nx * ny * 3);
        for j in (0..ny).rev() {
            for i in 0..nx {
                rgb.extend_from_slice(&self.cell_rgb(self.map.at(i, j)));
            }
        }
        rgb
    }

    /// Line segments of the contour σmin(S) = H0 (marching squares on the cell centres).
    fn contour(&self) -> Vec<[(f64, f64); 2]> {
        let m = self.map;
        let h = self.h0;
        let mut segs = Vec::new();
        if h.is_nan() || h <= 0.0 {
            return segs;
        }
        for j in 0..m.ny.saturating_sub(1) {
            for i in 0..m.nx.saturating_sub(1) {
                let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                let v: Vec<f64> = corners.iter().map(|&(a, b)| m.at(a, b)).collect();
                if v.iter().any(|x| !x.is_finite()) {
                    continue;
                }
                let p: Vec<[f64; 2]> = corners.iter().map(|&(a, b)| m.cell_centre(a, b)).collect();
                let mut cross = Vec::new();
                for e in 0..4 {
                    let (a, b) = (e, (e + 1) % 4);
                    if (v[a] <= h) != (v[b] <= h) {
                        let t = (h - v[a]) / (v[b] - v[a]);
                        cross.push((p[a][0] + t * (p[b][0] - p[a][0]), p[a][1] + t * (p[b][1] - p[a][1])));
                    }
                }
                if cross.len() == 2 {
                    segs.push([cross[0], cross[1]]);
                } else if cross.len() == 4 {
                    segs.push([cross[0], cross[1]]);
                    segs.push([cross[2], cross[3]]);
                }
            }
        }
        segs
    }

    fn legend(&self) -> Vec<LegendItem> {
        let mut v = vec![
            item("commanded trajectory", Swatch::Outlined(RGBColor(255, 255, 255), 4.0)),
            item(
                format!("washed out: σmin(S) ≤ H0 = {} m/N, H0 not certifiable there", self.h0),
                Swatch::Fill(RGBColor(238, 175, 175), 1.0),
            ),
            item("contour σmin(S) = H0", Swatch::Line(colour::BAD, 2.0)),
        ];
        if let Some(w) = &self.wall {
            v.push(item(w.label.clone(), Swatch::Line(colour::WALL, 3.0)));
        }
        if matches!(self.map.kind, MapKind::PlanarDisc { .. }) {
            v.push(item("unreachable", Swatch::Fill(RGBColor(255, 255, 255), 1.0)));
        }
        v
    }
}

/// Joins segments sharing end points into polylines (greedy, deterministic). End points are
/// matched after rounding to 1e-9 of the coordinates' scale: marching squares computes a shared
/// edge crossing twice, from its two cells.
pub fn chain_segments(segs: &[[(f64, f64); 2]]) -> Vec<Vec<(f64, f64)>> {
    use std::collections::HashMap;
    let scale = segs
        .iter()
        .flat_map(|s| s.iter())
        .fold(1e-300f64, |m, p| m.max(p.0.abs()).max(p.1.abs()));
    let key = |p: (f64, f64)| ((p.0 / scale * 1e9).round() as i64, (p.1 / scale * 1e9).round() as i64);
    let mut ends: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (i, s) in segs.iter().enumerate() {
        ends.entry(key(s[0])).or_default().push(i);
        ends.entry(key(s[1])).or_default().push(i);
    }
    let mut used = vec![false; segs.len()];
    let mut out = Vec::new();
    for start in 0..segs.len() {
        if used[start] {
            continue;
        }
        used[start] = true;
        let mut line = std::collections::VecDeque::from(vec![segs[start][0], segs[start][1]]);
        // Extend forwards from the back, then backwards from the front.
        for forward in [true, false] {
            loop {
                let tip = if forward {
                    *line.back().unwrap_or(&segs[start][1])
                } else {
                    *line.front().unwrap_or(&segs[start][0])
                };
                let next = ends.get(&key(tip)).and_then(|c| c.iter().copied().find(|&j| !used[j]));
                let Some(j) = next else { break };
                used[j] = true;
                let other = if key(segs[j][0]) == key(tip) {
                    segs[j][1]
                } else {
                    segs[j][0]
                };
                if forward {
                    line.push_back(other);
                } else {
                    line.push_front(other);
                }
            }
        }
        out.push(line.into_iter().collect());
    }
    out
}

const MAP_SIDE: f64 = 600.0;

impl Plot for MapPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (
            WIDTH,
            (MAP_SIDE + 90.0 + legend_height(&self.legend(), WIDTH as f64 - 40.0)) as u32,
        )
    }

    fn svg_raster(&self) -> Option<([i32; 4], u32, u32, Vec<u8>)> {
        self.placeholder
            .get()
            .map(|r| (r, self.map.nx as u32, self.map.ny as u32, self.raster()))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let lh = legend_height(&legend, WIDTH as f64 - 40.0);
        let (_, h) = root.dim_in_pixel();
        let (top, bottom) = root.split_vertically(h as i32 - sc.px(lh));
        let (left, right) = top.split_horizontally(sc.px(MAP_SIDE + 160.0));
        let m = self.map;
        let (x0, x1) = (m.x_range[0], m.x_range[1]);
        let (y0, y1) = (m.y_range[0], m.y_range[1]);
        let mut chart = ChartBuilder::on(&left)
            .margin(sc.px(12.0))
            .x_label_area_size(sc.px(56.0))
            .y_label_area_size(sc.px(86.0))
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        let (dx, dy) = (Ticks::new(x0, x1), Ticks::new(y0, y1));
        let fx = |x: &f64| dx.fmt(*x);
        let fy = |x: &f64| dy.fmt(*x);
        style(&mut chart.configure_mesh(), sc)
            .disable_mesh()
            .x_desc(m.x_label.as_str())
            .y_desc(m.y_label.as_str())
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .draw()
            .map_err(err)?;
        let (xr, yr) = chart.plotting_area().get_pixel_range();
        let (pw, ph) = ((xr.end - xr.start) as u32, (yr.end - yr.start) as u32);
        if sc.svg {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, y0), (x1, y1)],
                    RASTER_PLACEHOLDER.filled(),
                )))
                .map_err(err)?;
            self.placeholder.set(Some([xr.start, yr.start, pw as i32, ph as i32]));
        } else {
            // Nearest-cell resampling to the plot area's pixels.
            let mut buf = vec![255u8; (pw * ph * 3) as usize];
            for py in 0..ph {
                let j = m.ny - 1 - ((py as usize * m.ny) / ph as usize).min(m.ny - 1);
                for px in 0..pw {
                    let i = ((px as usize * m.nx) / pw as usize).min(m.nx - 1);
                    let c = self.cell_rgb(m.at(i, j));
                    let k = ((py * pw + px) * 3) as usize;
                    buf[k..k + 3].copy_from_slice(&c);
                }
            }
            let el = BitMapElement::with_owned_buffer((xr.start, yr.start), (pw, ph), buf)
                .ok_or("raster buffer size mismatch")?;
            left.draw(&el).map_err(err)?;
        }
        for line in chain_segments(&self.contour()) {
            let line = thin(&line, |p| chart.backend_coord(p));
            chart
                .draw_series(std::iter::once(PathElement::new(line, sc.stroke(colour::BAD, 2.0))))
                .map_err(err)?;
        }
        if let Some(w) = &self.wall
            && let Some((a, b)) = w.segment((x0, x1), (y0, y1))
        {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![a, b],
                    sc.stroke(colour::WALL, 3.0),
                )))
                .map_err(err)?;
        }
        let path: Vec<(f64, f64)> = m.path.iter().map(|p| (p[0], p[1])).collect();
        let path = thin(&path, |p| chart.backend_coord(p));
        chart
            .draw_series(LineSeries::new(path.iter().copied(), sc.stroke(colour::COMMANDED, 7.0)))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                path.iter().copied(),
                sc.stroke(RGBColor(255, 255, 255), 4.0),
            ))
            .map_err(err)?;
        if let Some(&p) = path.first() {
            chart
                .draw_series(std::iter::once(Circle::new(p, sc.u(6.0), colour::COMMANDED.filled())))
                .map_err(err)?;
        }
        // Colour bar.
        let mut bar = ChartBuilder::on(&right)
            .margin_top(sc.px(12.0))
            .margin_bottom(sc.px(12.0 + 56.0))
            .margin_right(sc.px(12.0))
            .y_label_area_size(sc.px(0.0))
            .right_y_label_area_size(sc.px(96.0))
            .build_cartesian_2d(0.0..1.0, 0.0..self.scale_max)
            .map_err(err)?;
        let db = Ticks::new(0.0, self.scale_max);
        let fb = |x: &f64| db.fmt(*x);
        style(&mut bar.configure_mesh(), sc)
            .disable_mesh()
            .disable_x_axis()
            .y_desc("σmin(S) (m/N)")
            .y_label_formatter(&fb)
            .draw()
            .map_err(err)?;
        let steps = 120;
        bar.draw_series((0..steps).map(|k| {
            let a = self.scale_max * k as f64 / steps as f64;
            let b = self.scale_max * (k + 1) as f64 / steps as f64;
            let c = self.cell_rgb(0.5 * (a + b));
            Rectangle::new([(0.0, a), (1.0, b)], RGBColor(c[0], c[1], c[2]).filled())
        }))
        .map_err(err)?;
        if self.h0 > 0.0 && self.h0 < self.scale_max {
            bar.draw_series(std::iter::once(PathElement::new(
                vec![(0.0, self.h0), (1.0, self.h0)],
                sc.stroke(colour::BAD, 3.0),
            )))
            .map_err(err)?;
        }
        draw_legend(&bottom, &legend, 20.0, sc)
    }
}

// ---------------------------------------------------------------------------------------------
// Figure 6: the certificate margin and the joint-space radius along the trajectory.

/// Figure 6 data.
#[derive(Debug, Clone)]
pub struct MarginPlot {
    /// The H0 the margin is taken against (m/N).
    pub h0: f64,
    /// (t, σmin(S) − H0) at the samples (s, m/N).
    pub margin: Vec<(f64, f64)>,
    /// Certified segment lower bounds minus H0: (t_a, t_b, bound) (m/N).
    pub segments: Vec<(f64, f64, f64)>,
    /// (t, local joint-space radius) (s, rad): max(0, σmin − H0)/Σ c_k.
    pub radius: Vec<(f64, f64)>,
    /// Guaranteed radius around the whole trajectory (rad).
    pub certified_radius: f64,
}

impl MarginPlot {
    fn legend(&self) -> Vec<LegendItem> {
        vec![
            item("sampled margin σmin(S(t)) − H0", Swatch::Line(colour::COMMANDED, 2.5)),
            item(
                "certified lower bound on each segment − H0",
                Swatch::Line(colour::GOOD, 2.0),
            ),
            item("zero margin", Swatch::Line(colour::BAD, 1.5)),
            item("local joint-space radius (ℓ∞)", Swatch::Line(colour::h0(0), 2.5)),
            item(
                "guaranteed radius around the whole trajectory",
                Swatch::Dashed(colour::GOOD, 2.5),
            ),
        ]
    }
}

impl Plot for MarginPlot {
    fn size(&self) -> (u32, u32) {
        (
            WIDTH,
            (2.0 * 300.0 + legend_height(&self.legend(), WIDTH as f64 - 110.0)) as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let lh = legend_height(&legend, WIDTH as f64 - 110.0);
        let (_, h) = root.dim_in_pixel();
        let (top, bottom) = root.split_vertically(h as i32 - sc.px(lh));
        let (a1, a2) = top.split_vertically(sc.px(300.0));
        let (t0, t1) = span(min_max(self.margin.iter().map(|p| p.0)));
        let (m0, m1) = min_max(
            self.margin
                .iter()
                .map(|p| p.1)
                .chain(self.segments.iter().map(|s| s.2))
                .chain([0.0]),
        );
        let (m0, m1) = padded(m0, m1, 0.1);
        let dt = Ticks::new(t0, t1);
        let ft = |x: &f64| dt.fmt(*x);
        let dm = Ticks::new(m0, m1);
        let fm = |x: &f64| dm.fmt(*x);
        let mut c1 = ChartBuilder::on(&a1)
            .margin(sc.px(12.0))
            .margin_right(sc.px(24.0))
            .x_label_area_size(sc.px(30.0))
            .y_label_area_size(sc.px(86.0))
            .build_cartesian_2d(t0..t1, m0..m1)
            .map_err(err)?;
        style(&mut c1.configure_mesh(), sc)
            .y_desc("margin (m/N)")
            .x_label_formatter(&ft)
            .y_label_formatter(&fm)
            .draw()
            .map_err(err)?;
        c1.draw_series(std::iter::once(PathElement::new(
            vec![(t0, 0.0), (t1, 0.0)],
            sc.stroke(colour::BAD, 1.5),
        )))
        .map_err(err)?;
        // Segment bounds as one stepped line (drawn thin where segments are dense).
        let mut steps = Vec::with_capacity(2 * self.segments.len());
        for &(a, b, v) in &self.segments {
            steps.push((a, v));
            steps.push((b, v));
        }
        let steps = thin(&steps, |p| c1.backend_coord(p));
        c1.draw_series(LineSeries::new(steps, sc.stroke(colour::GOOD, 2.0)))
            .map_err(err)?;
        let margin = thin(&self.margin, |p| c1.backend_coord(p));
        c1.draw_series(LineSeries::new(margin, sc.stroke(colour::COMMANDED, 2.5)))
            .map_err(err)?;
        let (_, r1) = min_max(self.radius.iter().map(|p| p.1).chain([self.certified_radius]));
        let r1 = if r1 > 0.0 { r1 * 1.08 } else { 1.0 };
        let dr = Ticks::new(0.0, r1);
        let fr = |x: &f64| dr.fmt(*x);
        let mut c2 = ChartBuilder::on(&a2)
            .margin(sc.px(12.0))
            .margin_right(sc.px(24.0))
            .x_label_area_size(sc.px(56.0))
            .y_label_area_size(sc.px(86.0))
            .build_cartesian_2d(t0..t1, 0.0..r1)
            .map_err(err)?;
        style(&mut c2.configure_mesh(), sc)
            .x_desc("time t (s)")
            .y_desc("joint-space radius (rad)")
            .x_label_formatter(&ft)
            .y_label_formatter(&fr)
            .draw()
            .map_err(err)?;
        for seg in dashed_segments((t0, self.certified_radius), (t1, self.certified_radius), 60) {
            c2.draw_series(std::iter::once(PathElement::new(seg, sc.stroke(colour::GOOD, 2.5))))
                .map_err(err)?;
        }
        let radius = thin(&self.radius, |p| c2.backend_coord(p));
        c2.draw_series(LineSeries::new(radius, sc.stroke(colour::h0(0), 2.5)))
            .map_err(err)?;
        draw_legend(&bottom, &legend, 98.0, sc)
    }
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

    #[test]
    fn ticks_and_half_planes() {
        assert_eq!(tick(0.00050000001, decimals(0.0, 0.002)), "0.0005");
        assert_eq!(tick(-1e-19, 4), "0");
        assert_eq!(tick(12.0, 0), "12");
        // The half-plane x < 0.5 in the unit square is the left half: area 0.5.
        let p = half_plane_in_rect((1.0, 0.0), 0.5, (0.0, 1.0), (0.0, 1.0));
        let area = 0.5
            * (0..p.len())
                .map(|i| {
                    let (a, b) = (p[i], p[(i + 1) % p.len()]);
                    a.0 * b.1 - b.0 * a.1
                })
                .sum::<f64>()
                .abs();
        assert!((area - 0.5).abs() < 1e-12, "{p:?}");
        assert!(half_plane_in_rect((1.0, 0.0), -1.0, (0.0, 1.0), (0.0, 1.0)).is_empty());
        let w = WallLine {
            a: (0.0, 1.0),
            c: 0.25,
            label: String::new(),
        };
        let (a, b) = w.segment((0.0, 1.0), (0.0, 1.0)).unwrap();
        assert_eq!((a.1, b.1), (0.25, 0.25));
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

        /// A polyline cut into segments, shuffled and some reversed, is chained back into one
        /// polyline through the same points (in one direction or the other).
        #[test]
        fn chained_segments_rebuild_the_polyline(
            ys in proptest::collection::vec(-1.0f64..1.0, 2..40),
            order in proptest::collection::vec(proptest::num::u64::ANY, 40),
        ) {
            let pts: Vec<(f64, f64)> = ys.iter().enumerate().map(|(i, y)| (i as f64 * 0.1, *y)).collect();
            let mut segs: Vec<([(f64, f64); 2], u64)> = pts
                .windows(2)
                .enumerate()
                .map(|(i, w)| (if order[i] % 2 == 0 { [w[0], w[1]] } else { [w[1], w[0]] }, order[i]))
                .collect();
            segs.sort_by_key(|s| s.1);
            let segs: Vec<[(f64, f64); 2]> = segs.into_iter().map(|s| s.0).collect();
            let lines = chain_segments(&segs);
            proptest::prop_assert_eq!(lines.len(), 1);
            let mut line = lines[0].clone();
            if line[0] != pts[0] {
                line.reverse();
            }
            proptest::prop_assert_eq!(line, pts);
        }
    }

    #[test]
    fn viridis_ends_and_monotone_luminance() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        let lum = |c: RGBColor| 0.2126 * c.0 as f64 + 0.7152 * c.1 as f64 + 0.0722 * c.2 as f64;
        let mut last = -1.0;
        for k in 0..=100 {
            let l = lum(viridis(k as f64 / 100.0));
            assert!(l > last, "luminance must increase: {k}");
            last = l;
        }
    }
}

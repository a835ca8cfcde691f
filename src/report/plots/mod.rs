//! The report's figures, drawn with plotters: once as SVG (inlined in `index.html` and written
//! beside `report.md`) and once as PNG at twice the resolution (bitmap backend, glyphs by
//! `ab_glyph` from the shipped font, see [`crate::output::fonts`]).
//!
//! Every figure is a [`Plot`]: its data, and a `draw` generic over the backend with sizes in
//! logical pixels multiplied by [`Sc::k`] (1 for SVG, 2 for PNG). Legends are drawn in a strip
//! below the axes, never over the data. One file per figure; [`axes`] holds the tick labels,
//! ranges and drawing helpers they share, [`legend`] the legend strip, and [`embed`] the
//! rendering to SVG and PNG (with the raster embedded in the SVG as base64).

mod axes;
pub mod chart;
mod embed;
mod force;
mod legend;
mod margin;
mod path;
mod sigma;
mod stability;
mod workspace;

pub use axes::WallLine;
pub use embed::{base64, png_from_rgb, render};
pub use force::{ForcePanel, ForcePlot};
pub use legend::{LegendItem, Swatch};
pub use margin::MarginPlot;
pub use path::PathPlot;
pub use sigma::{Level, SigmaPlot, SigmaSamples};
pub use stability::{Band, BandRow, StabilityPlot};
pub use workspace::{MapPlot, chain_segments, viridis};

use crate::output::fonts::FAMILY;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontDesc;

/// Logical width of every figure (px).
pub const WIDTH: u32 = 960;
/// PNG resolution relative to the SVG's logical pixels (1440 px wide: sharp on a laptop and
/// in print, and the committed example reports stay small).
pub const PNG_SCALE: f64 = 1.5;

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

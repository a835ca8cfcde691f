//! What the figures share about axes: tick labels, data ranges, the grid style, point thinning,
//! clipping, dashed lines and boxed text.

use super::{DESC, Pt, Res, Sc, TICK, colour, err};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A chart with f64 axes.
pub(super) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

// Shared pieces.

/// Decimal places for tick labels over a range, so that ~8 ticks are distinct.
pub(super) fn decimals(lo: f64, hi: f64) -> usize {
    let step = ((hi - lo).abs() / 8.0).max(1e-300);
    (-step.log10().floor()).clamp(0.0, 12.0) as usize
}

/// Tick labels of an axis: fixed decimals, or scientific notation when fixed would need more
/// than 4 decimals (keeps labels short enough not to collide with the axis title).
#[derive(Debug, Clone, Copy)]
pub(super) struct Ticks {
    sci: bool,
    d: usize,
}

impl Ticks {
    pub(super) fn new(lo: f64, hi: f64) -> Self {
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

    pub(super) fn fmt(&self, v: f64) -> String {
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
pub(super) fn tick(v: f64, d: usize) -> String {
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
/// A dashed straight line in data coordinates, as short solid pieces (SVG-size friendly).
pub(super) fn dashed_segments(a: (f64, f64), b: (f64, f64), pieces: usize) -> Vec<Vec<(f64, f64)>> {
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
pub(super) fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 && span.is_finite() {
        (lo - frac * span, hi + frac * span)
    } else {
        let d = if lo != 0.0 { frac * lo.abs() } else { 1.0 };
        (lo - d, hi + d)
    }
}

pub(super) fn min_max(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)))
}

/// A usable axis range from data extremes: a degenerate one is widened, a missing one (no
/// finite data) becomes [0, 1].
pub(super) fn span((lo, hi): (f64, f64)) -> (f64, f64) {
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
pub(super) fn thin(pts: &[(f64, f64)], px: impl Fn(&(f64, f64)) -> (i32, i32)) -> Vec<(f64, f64)> {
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
pub(super) fn runs_within(pts: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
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
pub(super) fn boxed_text<DB: DrawingBackend>(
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
pub(super) fn half_plane_in_rect(a: (f64, f64), c: f64, x: (f64, f64), y: (f64, f64)) -> Vec<(f64, f64)> {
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
    pub(super) fn segment(&self, x: (f64, f64), y: (f64, f64)) -> Option<((f64, f64), (f64, f64))> {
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

pub(super) fn style<'m, 'a, 'b, DB: DrawingBackend, X, Y>(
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

/// Draws a dashed straight line in data coordinates, each of its `pieces` a path of its own.
pub(super) fn draw_dashed<DB: DrawingBackend>(
    chart: &mut Chart<DB>,
    a: Pt,
    b: Pt,
    pieces: usize,
    s: ShapeStyle,
) -> Res {
    for seg in dashed_segments(a, b, pieces) {
        chart
            .draw_series(std::iter::once(PathElement::new(seg, s)))
            .map_err(err)?;
    }
    Ok(())
}

/// The plotting area's pixel ranges (x, y), relative to `area`.
pub(super) fn plot_ranges<DB: DrawingBackend>(
    chart: &Chart<DB>,
    area: &DrawingArea<DB, Shift>,
) -> (std::ops::Range<i32>, std::ops::Range<i32>) {
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let (bx, by) = area.get_base_pixel();
    (xr.start - bx..xr.end - bx, yr.start - by..yr.end - by)
}

#[cfg(test)]
mod tests {
    use super::*;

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
}

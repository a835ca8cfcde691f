//! The legend strip below a figure's axes.

use super::{LEGEND, Res, Sc, colour, err};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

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

pub(super) fn item(label: impl Into<String>, swatch: Swatch) -> LegendItem {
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
pub(super) fn legend_height(items: &[LegendItem], width: f64) -> f64 {
    if items.is_empty() {
        0.0
    } else {
        legend_rows(items, width).len() as f64 * LEGEND_ROW + 10.0
    }
}

/// Splits `root` into the figure and, below it, the strip for the legend `items` laid out across
/// `width` logical px.
pub(super) fn split_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    items: &[LegendItem],
    width: f64,
    sc: &Sc,
) -> (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>) {
    let lh = legend_height(items, width);
    let (_, h) = root.dim_in_pixel();
    root.split_vertically(h as i32 - sc.px(lh))
}

/// Draws the legend strip at the top of `area`, starting `x0` logical px from its left.
pub(super) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    items: &[LegendItem],
    x0: f64,
    sc: &Sc,
) -> Res {
    let (w, _) = area.dim_in_pixel();
    let width = w as f64 / sc.k - x0 - 10.0;
    for (r, row) in legend_rows(items, width).iter().enumerate() {
        let yc = 5.0 + (r as f64 + 0.5) * LEGEND_ROW;
        for &(i, x) in row {
            let it = &items[i];
            let ys = sc.px(yc);
            draw_swatch(area, it.swatch, (sc.px(x0 + x), sc.px(x0 + x + SWATCH_W)), ys, sc)?;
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

/// Draws a swatch from x = `xs` to `xe` (pixels) centred on y = `ys`.
fn draw_swatch<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    swatch: Swatch,
    (xs, xe): (i32, i32),
    ys: i32,
    sc: &Sc,
) -> Res {
    match swatch {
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
    Ok(())
}

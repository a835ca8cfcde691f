//! Figure 4: the stability picture in H0, one row per source of knowledge, and the spectral
//! radius of the sampled loop below.

use super::axes::{Chart, Ticks, boxed_text, draw_dashed, min_max, plot_ranges, style};
use super::legend::{LegendItem, Swatch, draw_legend, item, legend_height, split_legend};
use super::{LEGEND, Plot, Res, Sc, WIDTH, colour, err};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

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
    /// The sampled-data certificate's ρ along the commanded contact, one curve per requested H0
    /// (colour, (freeze instant s, max ρ over the stiffness nodes)); empty without it.
    pub along_path: Vec<(RGBColor, Vec<(f64, f64)>)>,
    /// ρ_max along the path against the wall stiffness, one curve per requested H0 (colour,
    /// (k_e N/m, ρ_max)); empty without it.
    pub against_stiffness: Vec<(RGBColor, Vec<(f64, f64)>)>,
    /// The k_e range (N/m) the sampled-data certificate covers, shaded on that panel.
    pub stiffness_range_n_per_m: [f64; 2],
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
        if !self.along_path.is_empty() {
            v.push(item(
                "ρ along the commanded contact (panel against time, each requested H0 in its colour)",
                Swatch::Line(colour::h0(0), 2.0),
            ));
        }
        if !self.against_stiffness.is_empty() {
            v.push(item(
                "max ρ along the path against k_e (last panel; the certificate's k_e range in green)",
                Swatch::Fill(colour::GOOD, 0.25),
            ));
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

/// Width (logical px) the legend is laid out across.
const LEGEND_W: f64 = WIDTH as f64 - 40.0;

impl StabilityPlot {
    /// Each row's bands, its point results and its label.
    fn draw_rows<DB: DrawingBackend>(&self, chart: &mut Chart<DB>, bars: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let n = self.rows.len() as f64;
        for (i, r) in self.rows.iter().enumerate() {
            let yc = n - i as f64 - 0.5;
            for &(a, b, band) in &r.bands {
                let (a, b) = (a.clamp(0.0, self.x_max), b.clamp(0.0, self.x_max));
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
        Ok(())
    }

    /// The requested H0 values as dashed vertical lines from y0 to y1.
    fn draw_requested<DB: DrawingBackend>(&self, chart: &mut Chart<DB>, (y0, y1): (f64, f64), sc: &Sc) -> Res {
        for (v, _, c) in &self.requested {
            draw_dashed(chart, (*v, y0), (*v, y1), 12, sc.stroke(*c, 2.0))?;
        }
        Ok(())
    }

    /// The rows' value marks: a tick across the bar at the value, and its label above the bar
    /// (in the gap between rows, so that it never covers the bar's markers).
    fn draw_marks<DB: DrawingBackend>(&self, chart: &mut Chart<DB>, bars: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let n = self.rows.len() as f64;
        let (bx, by) = bars.get_base_pixel();
        for (i, r) in self.rows.iter().enumerate() {
            let yc = n - i as f64 - 0.5;
            if let Some((x, text)) = &r.mark
                && *x >= 0.0
                && *x <= self.x_max
            {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(*x, yc - BAR_HALF - 0.06), (*x, yc + BAR_HALF + 0.06)],
                        sc.stroke(colour::TEXT, 2.0),
                    )))
                    .map_err(err)?;
                let (mx, my) = chart.backend_coord(&(*x, yc + BAR_HALF));
                boxed_text(
                    bars,
                    text,
                    (mx - bx + sc.px(4.0), my - by - sc.px(6.0)),
                    HPos::Left,
                    VPos::Bottom,
                    sc.text(LEGEND - 2.0, colour::TEXT),
                    sc,
                )?;
            }
        }
        Ok(())
    }

    /// The upper panel: the rows over the H0 axis.
    fn draw_bars<DB: DrawingBackend>(&self, bars: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let n = self.rows.len() as f64;
        let dx = Ticks::new(0.0, self.x_max);
        let fx = |x: &f64| dx.fmt(*x);
        let mut chart = ChartBuilder::on(bars)
            .margin(sc.px(12.0))
            .margin_right(sc.px(24.0))
            .x_label_area_size(sc.px(52.0))
            .y_label_area_size(sc.px(LEFT_W))
            .build_cartesian_2d(0.0..self.x_max, 0.0..n)
            .map_err(err)?;
        style(&mut chart.configure_mesh(), sc)
            .disable_y_mesh()
            .disable_y_axis()
            .x_desc("compensator gain H0 (m/N)")
            .x_label_formatter(&fx)
            .draw()
            .map_err(err)?;
        self.draw_rows(&mut chart, bars, sc)?;
        self.draw_requested(&mut chart, (0.0, n), sc)?;
        // Value labels last: above the lines.
        self.draw_marks(&mut chart, bars, sc)
    }

    /// The lower panel: ρ(monodromy) against H0, the region ρ > 1 shaded.
    fn draw_rho<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let x_max = self.x_max;
        let (r0, r1) = min_max(self.rho.iter().map(|p| p.1));
        let y1 = (r1.max(1.0) * 1.08).min(1e6);
        let y0 = (r0.min(1.0) - 0.08 * (y1 - r0.min(1.0))).max(0.0);
        let mut c2 = rho_chart(
            area,
            (0.0, x_max),
            (y0, y1),
            ("compensator gain H0 (m/N)", "spectral radius ρ"),
            sc,
        )?;
        let (xr, yr) = plot_ranges(&c2, area);
        self.draw_rho_data(&mut c2, (y0, y1), sc)?;
        boxed_text(
            area,
            "ρ > 1 (shaded): the linearised sampled loop is unstable",
            (xr.start + sc.px(10.0), yr.start + sc.px(10.0)),
            HPos::Left,
            VPos::Top,
            sc.text(LEGEND, colour::BAD),
            sc,
        )
    }

    /// The shaded region ρ > 1, the line ρ = 1, the requested H0 and the ρ curve.
    fn draw_rho_data<DB: DrawingBackend>(&self, c2: &mut Chart<DB>, (y0, y1): (f64, f64), sc: &Sc) -> Res {
        shade_unstable(c2, (0.0, self.x_max), y1, sc)?;
        self.draw_requested(c2, (y0, y1), sc)?;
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
        Ok(())
    }
}

impl StabilityPlot {
    /// The bottom panel: ρ of the one-period maps along the commanded contact against time.
    fn draw_along_path<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let pts = || self.along_path.iter().flat_map(|(_, p)| p.iter());
        let (t0, t1) = min_max(pts().map(|p| p.0));
        let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
        let (r0, r1) = min_max(pts().map(|p| p.1));
        // The axis always shows ρ = 1.
        let y1 = (r1.max(1.0) * 1.05).min(1e6);
        let y0 = (r0 - 0.08 * (y1 - r0)).max(0.0);
        let mut c = rho_chart(
            area,
            (t0, t1),
            (y0, y1),
            ("freeze instant along the commanded contact (s)", "ρ along the path"),
            sc,
        )?;
        shade_unstable(&mut c, (t0, t1), y1, sc)?;
        for (col, p) in &self.along_path {
            c.draw_series(LineSeries::new(p.iter().copied(), sc.stroke(*col, 2.0)))
                .map_err(err)?;
            c.draw_series(p.iter().map(|&q| Circle::new(q, sc.u(3.5), col.filled())))
                .map_err(err)?;
        }
        Ok(())
    }
}

impl StabilityPlot {
    /// The last panel: the largest ρ along the path against the wall stiffness.
    fn draw_against_stiffness<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let pts = || self.against_stiffness.iter().flat_map(|(_, p)| p.iter());
        let (k0, k1) = min_max(pts().map(|p| p.0));
        let k1 = if k1 > k0 { k1 } else { k0 * 2.0 + 1.0 };
        let (r0, r1) = min_max(pts().map(|p| p.1));
        let y1 = (r1.max(1.0) * 1.05).min(1e6);
        let y0 = (r0 - 0.08 * (y1 - r0)).max(0.0);
        let mut c = rho_chart(
            area,
            (k0, k1),
            (y0, y1),
            ("wall stiffness k_e (N/m)", "max ρ along path"),
            sc,
        )?;
        shade_unstable(&mut c, (k0, k1), y1, sc)?;
        let [lo, hi] = self.stiffness_range_n_per_m;
        let (lo, hi) = (lo.clamp(k0, k1), hi.clamp(k0, k1));
        if hi > lo {
            c.draw_series(std::iter::once(Rectangle::new(
                [(lo, y0), (hi, y1)],
                colour::GOOD.mix(0.15).filled(),
            )))
            .map_err(err)?;
        }
        for k in [lo, hi] {
            draw_dashed(&mut c, (k, y0), (k, y1), 12, sc.stroke(colour::GOOD, 2.0))?;
        }
        for (col, p) in &self.against_stiffness {
            c.draw_series(LineSeries::new(p.iter().copied(), sc.stroke(*col, 2.0)))
                .map_err(err)?;
            c.draw_series(p.iter().map(|&q| Circle::new(q, sc.u(3.5), col.filled())))
                .map_err(err)?;
        }
        Ok(())
    }
}

/// A panel of ρ against `x_desc` over `x` × `y`, its axis name `y_name` beside the tick labels
/// like the row labels above (the wide label area keeps the panels' axes aligned, which would
/// push a rotated name far left).
fn rho_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    (x_desc, y_name): (&str, &str),
    sc: &Sc,
) -> Result<Chart<'a, DB>, String> {
    let mut c = ChartBuilder::on(area)
        .margin(sc.px(12.0))
        .margin_right(sc.px(24.0))
        .x_label_area_size(sc.px(52.0))
        .y_label_area_size(sc.px(LEFT_W))
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let (dx, dy) = (Ticks::new(x0, x1), Ticks::new(y0, y1));
    let (fx, fy) = (|x: &f64| dx.fmt(*x), |y: &f64| dy.fmt(*y));
    style(&mut c.configure_mesh(), sc)
        .x_desc(x_desc)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .draw()
        .map_err(err)?;
    let (xr, yr) = plot_ranges(&c, area);
    area.draw(&Text::new(
        y_name.to_string(),
        (xr.start - sc.px(64.0), (yr.start + yr.end) / 2),
        sc.text(LEGEND, colour::TEXT).pos(Pos::new(HPos::Right, VPos::Center)),
    ))
    .map_err(err)?;
    Ok(c)
}

/// The region ρ > 1 shaded up to `y1`, and the line ρ = 1.
fn shade_unstable<DB: DrawingBackend>(c: &mut Chart<DB>, (x0, x1): (f64, f64), y1: f64, sc: &Sc) -> Res {
    c.draw_series(std::iter::once(Rectangle::new(
        [(x0, 1.0), (x1, y1)],
        colour::BAD.mix(0.08).filled(),
    )))
    .map_err(err)?;
    c.draw_series(std::iter::once(PathElement::new(
        vec![(x0, 1.0), (x1, 1.0)],
        sc.stroke(colour::BAD, 1.5),
    )))
    .map_err(err)?;
    Ok(())
}

impl Plot for StabilityPlot {
    fn size(&self) -> (u32, u32) {
        let panels = [
            self.rho.is_empty(),
            self.along_path.is_empty(),
            self.against_stiffness.is_empty(),
        ]
        .iter()
        .filter(|empty| !**empty)
        .count() as f64;
        (
            WIDTH,
            (self.top_h() + panels * RHO_H + legend_height(&self.legend(), LEGEND_W)) as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let (upper, bottom) = split_legend(root, &legend, LEGEND_W, sc);
        let (bars, mut lower) = upper.split_vertically(sc.px(self.top_h()));
        self.draw_bars(&bars, sc)?;
        // Each panel present takes the next RHO_H of the area below the rows.
        let mut next = |present: bool| {
            present.then(|| {
                let (panel, rest) = lower.split_vertically(sc.px(RHO_H));
                lower = rest;
                panel
            })
        };
        if let Some(a) = next(!self.rho.is_empty()) {
            self.draw_rho(&a, sc)?;
        }
        if let Some(a) = next(!self.along_path.is_empty()) {
            self.draw_along_path(&a, sc)?;
        }
        if let Some(a) = next(!self.against_stiffness.is_empty()) {
            self.draw_against_stiffness(&a, sc)?;
        }
        draw_legend(&bottom, &legend, 20.0, sc)
    }
}

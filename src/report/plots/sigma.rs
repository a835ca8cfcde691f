//! Figure 2: σ(S) along the path, with a detail panel around inf σmin(S).

use super::axes::{Chart, Ticks, draw_dashed, min_max, plot_ranges, runs_within, span, style, thin};
use super::legend::{LegendItem, Swatch, draw_legend, item, legend_height, split_legend};
use super::{LEGEND, Plot, Pt, Res, Sc, WIDTH, colour, err};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Samples (t, σmin, σmax) along a path (s, m/N, m/N).
pub type SigmaSamples = Vec<(f64, f64, f64)>;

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
/// Width (logical px) the legend is laid out across.
const LEGEND_W: f64 = WIDTH as f64 - 110.0;

/// The curves (t, σ) of figure 2.
struct Curves {
    cmd_min: Vec<Pt>,
    cmd_max: Vec<Pt>,
    /// Along the actual path: (σmin, σmax).
    act: Option<(Vec<Pt>, Vec<Pt>)>,
}

impl Curves {
    fn new(p: &SigmaPlot) -> Self {
        let pick = |pts: &[(f64, f64, f64)], k: usize| -> Vec<(f64, f64)> {
            pts.iter().map(|p| (p.0, if k == 1 { p.1 } else { p.2 })).collect()
        };
        Self {
            cmd_min: pick(&p.commanded, 1),
            cmd_max: pick(&p.commanded, 2),
            act: p.actual.as_ref().map(|a| (pick(&a.1, 1), pick(&a.1, 2))),
        }
    }
}

impl SigmaPlot {
    /// The time range and the top of the main panel.
    fn main_range(&self) -> ((f64, f64), f64) {
        let act = self.actual.iter().flat_map(|a| a.1.iter());
        let t = span(min_max(self.commanded.iter().chain(act.clone()).map(|p| p.0)));
        let y_hi = min_max(
            self.commanded
                .iter()
                .chain(act)
                .map(|p| p.2)
                .chain(self.levels.iter().map(|l| l.value))
                .chain(std::iter::once(self.upper_bound)),
        )
        .1;
        (t, if y_hi.is_finite() && y_hi > 0.0 { y_hi } else { 1.0 })
    }

    /// The detail panel's range: the band around inf σmin(S), its certified bound and the
    /// proposed H0.
    fn zoom_range(&self, curves: &Curves) -> (f64, f64) {
        let act_min = curves.act.as_ref().map(|a| &a.0);
        let proposed = self.levels.iter().find(|l| l.strong).map(|l| l.value);
        let mut near = vec![self.lower_bound, self.argmin.1];
        near.extend(proposed);
        if let Some(a) = act_min {
            near.extend(a.iter().map(|p| p.1).reduce(f64::min));
        }
        let (z_lo, mut z_hi) = min_max(near.into_iter());
        // Show the whole σmin(S) curves when they stay near the band.
        for curve in std::iter::once(&curves.cmd_min).chain(act_min) {
            if let Some(c_hi) = curve.iter().map(|p| p.1).reduce(f64::max)
                && c_hi > z_hi
                && c_hi - z_lo < 0.5 * z_lo.abs()
            {
                z_hi = c_hi;
            }
        }
        let span = (z_hi - z_lo).max(0.02 * z_hi.abs()).max(1e-12);
        (z_lo - 0.7 * span, z_hi + 0.7 * span)
    }

    /// The H0 levels and the certified bounds within [y0, y1], dashed.
    fn draw_levels<DB: DrawingBackend>(&self, chart: &mut Chart<DB>, (t0, t1): Pt, (y0, y1): Pt, sc: &Sc) -> Res {
        let inside = |v: f64| v >= y0 && v <= y1;
        for l in self.levels.iter().filter(|l| inside(l.value)) {
            let s = sc.stroke(l.colour, if l.strong { 3.0 } else { 1.8 });
            draw_dashed(chart, (t0, l.value), (t1, l.value), 48, s)?;
        }
        for v in [self.lower_bound, self.upper_bound].into_iter().filter(|v| inside(*v)) {
            draw_dashed(chart, (t0, v), (t1, v), 80, sc.stroke(colour::GOOD, 2.0))?;
        }
        Ok(())
    }

    /// The σ curves within [y0, y1] (the commanded ones last, on top) and the argmin.
    fn draw_curves<DB: DrawingBackend>(&self, chart: &mut Chart<DB>, curves: &Curves, (y0, y1): Pt, sc: &Sc) -> Res {
        // (points, colour, width)
        let mut lines: Vec<(&[Pt], RGBColor, f64)> = Vec::new();
        if let Some((min, max)) = &curves.act {
            lines.push((max, colour::ACTUAL, 1.2));
            lines.push((min, colour::ACTUAL, 2.5));
        }
        lines.push((&curves.cmd_max, colour::COMMANDED, 1.2));
        lines.push((&curves.cmd_min, colour::COMMANDED, 2.5));
        for (pts, c, w) in lines {
            for run in runs_within(pts, y0, y1) {
                let run = thin(&run, |p| chart.backend_coord(p));
                chart.draw_series(LineSeries::new(run, sc.stroke(c, w))).map_err(err)?;
            }
        }
        if self.argmin.1 >= y0 && self.argmin.1 <= y1 {
            chart
                .draw_series(std::iter::once(Circle::new(
                    self.argmin,
                    sc.u(6.0),
                    colour::BAD.filled(),
                )))
                .map_err(err)?;
        }
        Ok(())
    }

    /// One panel over [y0, y1]: the main one, or the detail (`zoomed`) with the time axis.
    fn draw_panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        curves: &Curves,
        (t0, t1): Pt,
        (y0, y1): Pt,
        zoomed: bool,
        sc: &Sc,
    ) -> Res {
        let mut chart = ChartBuilder::on(area)
            .margin(sc.px(12.0))
            .margin_right(sc.px(24.0))
            .margin_top(sc.px(if zoomed { 30.0 } else { 12.0 }))
            .x_label_area_size(sc.px(if zoomed { 56.0 } else { 30.0 }))
            .y_label_area_size(sc.px(96.0))
            .build_cartesian_2d(t0..t1, y0..y1)
            .map_err(err)?;
        let tt = Ticks::new(t0, t1);
        let ft = |x: &f64| tt.fmt(*x);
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
        self.draw_levels(&mut chart, (t0, t1), (y0, y1), sc)?;
        self.draw_curves(&mut chart, curves, (y0, y1), sc)?;
        if zoomed {
            let (xr, yr) = plot_ranges(&chart, area);
            let text = format!(
                "detail near inf σmin(S): ● inf σmin(S) = {:.4e} m/N at t = {:.3} s",
                self.argmin.1, self.argmin.0
            );
            area.draw(&Text::new(
                text,
                (xr.start, yr.start - sc.px(8.0)),
                sc.text(LEGEND, colour::BAD).pos(Pos::new(HPos::Left, VPos::Bottom)),
            ))
            .map_err(err)?;
        }
        Ok(())
    }
}

impl Plot for SigmaPlot {
    fn size(&self) -> (u32, u32) {
        let lh = legend_height(&self.legend(), LEGEND_W);
        (WIDTH, (SIGMA_MAIN_H + SIGMA_ZOOM_H + lh) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let (top, bottom) = split_legend(root, &legend, LEGEND_W, sc);
        let (main, zoom) = top.split_vertically(sc.px(SIGMA_MAIN_H));
        let (t, y_hi) = self.main_range();
        let curves = Curves::new(self);
        let z = self.zoom_range(&curves);
        self.draw_panel(&main, &curves, t, (0.0, y_hi * 1.06), false, sc)?;
        self.draw_panel(&zoom, &curves, t, z, true, sc)?;
        draw_legend(&bottom, &legend, 108.0, sc)
    }
}

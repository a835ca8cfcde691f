//! Figure 6: the certificate margin and the joint-space radius along the trajectory.

use super::axes::{Ticks, draw_dashed, min_max, padded, span, style, thin};
use super::legend::{LegendItem, Swatch, draw_legend, item, legend_height, split_legend};
use super::{Plot, Pt, Res, Sc, WIDTH, colour, err};
use plotters::coord::Shift;
use plotters::prelude::*;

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

/// Width (logical px) the legend is laid out across.
const LEGEND_W: f64 = WIDTH as f64 - 110.0;
/// Height of each panel (logical px).
const PANEL_H: f64 = 300.0;

impl MarginPlot {
    /// The upper panel: the sampled margin and the certified segment bounds over [t0, t1].
    fn draw_margin<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, (t0, t1): Pt, sc: &Sc) -> Res {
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
        let mut c1 = ChartBuilder::on(area)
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
        Ok(())
    }

    /// The lower panel: the local radius and the guaranteed one over [t0, t1].
    fn draw_radius<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, (t0, t1): Pt, sc: &Sc) -> Res {
        let (_, r1) = min_max(self.radius.iter().map(|p| p.1).chain([self.certified_radius]));
        let r1 = if r1 > 0.0 { r1 * 1.08 } else { 1.0 };
        let dt = Ticks::new(t0, t1);
        let ft = |x: &f64| dt.fmt(*x);
        let dr = Ticks::new(0.0, r1);
        let fr = |x: &f64| dr.fmt(*x);
        let mut c2 = ChartBuilder::on(area)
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
        let r = self.certified_radius;
        draw_dashed(&mut c2, (t0, r), (t1, r), 60, sc.stroke(colour::GOOD, 2.5))?;
        let radius = thin(&self.radius, |p| c2.backend_coord(p));
        c2.draw_series(LineSeries::new(radius, sc.stroke(colour::h0(0), 2.5)))
            .map_err(err)?;
        Ok(())
    }
}

impl Plot for MarginPlot {
    fn size(&self) -> (u32, u32) {
        (WIDTH, (2.0 * PANEL_H + legend_height(&self.legend(), LEGEND_W)) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let (top, bottom) = split_legend(root, &legend, LEGEND_W, sc);
        let (a1, a2) = top.split_vertically(sc.px(PANEL_H));
        let t = span(min_max(self.margin.iter().map(|p| p.0)));
        self.draw_margin(&a1, t, sc)?;
        self.draw_radius(&a2, t, sc)?;
        draw_legend(&bottom, &legend, 98.0, sc)
    }
}

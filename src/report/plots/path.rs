//! Figure 1: the end-point path and the wall.

use super::axes::{
    Chart, Ticks, WallLine, boxed_text, half_plane_in_rect, min_max, padded, plot_ranges, span, style, thin,
};
use super::legend::{LegendItem, Swatch, draw_legend, item, legend_height, split_legend};
use super::{LEGEND, Plot, Res, Sc, Trace, WIDTH, colour, err};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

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

/// Width (logical px) the legend is laid out across.
const LEGEND_W: f64 = WIDTH as f64 - 110.0;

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

    /// The axis ranges (horizontal, vertical) around every path.
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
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
        (padded(h0, h1, 0.05), padded(v0, v1, 0.12))
    }

    /// The inside of the wall (shaded) and its surface.
    fn draw_wall<DB: DrawingBackend>(&self, chart: &mut Chart<DB>, h: (f64, f64), v: (f64, f64), sc: &Sc) -> Res {
        let Some(w) = &self.wall else { return Ok(()) };
        let poly = half_plane_in_rect(w.a, w.c, h, v);
        if poly.len() >= 3 {
            chart
                .draw_series(std::iter::once(Polygon::new(poly, colour::NEUTRAL.mix(0.45).filled())))
                .map_err(err)?;
        }
        if let Some((a, b)) = w.segment(h, v) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![a, b],
                    sc.stroke(colour::WALL, 4.0),
                )))
                .map_err(err)?;
        }
        Ok(())
    }

    /// The commanded path, the actual ones over it, and the start.
    fn draw_paths<DB: DrawingBackend>(&self, chart: &mut Chart<DB>, sc: &Sc) -> Res {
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
        Ok(())
    }
}

impl Plot for PathPlot {
    fn size(&self) -> (u32, u32) {
        (WIDTH, 560 + legend_height(&self.legend(), LEGEND_W) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let (top, bottom) = split_legend(root, &legend, LEGEND_W, sc);
        let ((h0, h1), (v0, v1)) = self.ranges();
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
        self.draw_wall(&mut chart, (h0, h1), (v0, v1), sc)?;
        self.draw_paths(&mut chart, sc)?;
        if let Some(n) = &self.note {
            let (xr, yr) = plot_ranges(&chart, &top);
            boxed_text(
                &top,
                n,
                (xr.start + sc.px(12.0), yr.start + sc.px(12.0)),
                HPos::Left,
                VPos::Top,
                sc.text(LEGEND, colour::BAD),
                sc,
            )?;
        }
        draw_legend(&bottom, &legend, 98.0, sc)
    }
}

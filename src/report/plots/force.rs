//! Figure 3: normal force vs time, one panel per H0.

use super::axes::{Chart, Ticks, boxed_text, draw_dashed, min_max, plot_ranges, span, style, thin};
use super::legend::{LegendItem, Swatch, draw_legend, item, legend_height, split_legend};
use super::{LEGEND, Plot, Pt, Res, Sc, TITLE, WIDTH, colour, err};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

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

/// Width (logical px) the legend is laid out across.
const LEGEND_W: f64 = WIDTH as f64 - 110.0;

impl ForcePanel {
    /// The top of the force axis, and whether an impact peak is off scale. An impact peak far
    /// above everything after the transient (a start inside the wall) would flatten the steady
    /// force to a line at the bottom: the axis then ends above the force after the transient
    /// and the peak is stated, off scale.
    fn force_max(&self) -> (f64, bool) {
        let (_, f_all) = min_max(self.points.iter().map(|q| q.1));
        let f_late = self
            .steady_s
            .map(|w| min_max(self.points.iter().filter(|q| q.0 >= w[0]).map(|q| q.1)).1)
            .filter(|f| f.is_finite() && *f > 0.0);
        let clip = f_late.filter(|fl| f_all > 2.5 * fl).map(|fl| fl * 1.6);
        match clip {
            Some(c) => (c, true),
            None if f_all.is_finite() && f_all > 0.0 => (f_all * 1.25, false),
            None => (1.0, false),
        }
    }

    /// The steady window, the force (clipped at `f1`) and the mean on top of it (a steady
    /// force coincides with it).
    fn draw_data<DB: DrawingBackend>(&self, chart: &mut Chart<DB>, f1: f64, sc: &Sc) -> Res {
        if let Some([w0, w1]) = self.steady_s {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(w0, 0.0), (w1, f1)],
                    colour::GOOD.mix(0.15).filled(),
                )))
                .map_err(err)?;
        }
        let shown: Vec<(f64, f64)> = self.points.iter().map(|&(t, f)| (t, f.min(f1))).collect();
        let pts = thin(&shown, |q| chart.backend_coord(q));
        chart
            .draw_series(LineSeries::new(pts, sc.stroke(self.colour, 2.0)))
            .map_err(err)?;
        if let (Some([w0, w1]), Some(mean)) = (self.steady_s, self.mean_n) {
            draw_dashed(chart, (w0, mean), (w1, mean), 30, sc.stroke(colour::TEXT, 1.5))?;
        }
        Ok(())
    }

    /// The panel on `area` over [t0, t1]; the `last` one has the time axis.
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, (t0, t1): Pt, last: bool, sc: &Sc) -> Res {
        let (f1, clipped) = self.force_max();
        let mut chart = ChartBuilder::on(area)
            .margin_left(sc.px(12.0))
            .margin_right(sc.px(24.0))
            .margin_top(sc.px(34.0))
            .margin_bottom(sc.px(4.0))
            .x_label_area_size(sc.px(if last { 56.0 } else { 22.0 }))
            .y_label_area_size(sc.px(86.0))
            .build_cartesian_2d(t0..t1, 0.0..f1)
            .map_err(err)?;
        let dt = Ticks::new(t0, t1);
        let ft = |x: &f64| dt.fmt(*x);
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
        self.draw_data(&mut chart, f1, sc)?;
        let (xr, yr) = plot_ranges(&chart, area);
        if clipped && let Some(&(tp, fp)) = self.points.iter().max_by(|a, b| a.1.total_cmp(&b.1)) {
            boxed_text(
                area,
                &format!("impact peak {fp:.1} N at t = {tp:.3} s (off scale)"),
                (xr.end - sc.px(8.0), yr.start + sc.px(8.0)),
                HPos::Right,
                VPos::Top,
                sc.text(LEGEND - 2.0, colour::TEXT),
                sc,
            )?;
        }
        area.draw(&Text::new(
            self.title.clone(),
            (xr.start, yr.start - sc.px(8.0)),
            sc.text(TITLE, self.title_colour)
                .pos(Pos::new(HPos::Left, VPos::Bottom)),
        ))
        .map_err(err)
    }
}

impl Plot for ForcePlot {
    fn size(&self) -> (u32, u32) {
        let n = self.panels.len().max(1) as f64;
        (
            WIDTH,
            (n * PANEL_H + 50.0 + legend_height(&self.legend(), LEGEND_W)) as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let (top, bottom) = split_legend(root, &legend, LEGEND_W, sc);
        let t = span(min_max(self.panels.iter().flat_map(|p| p.points.iter().map(|q| q.0))));
        let n = self.panels.len();
        let breaks: Vec<i32> = (1..n).map(|i| sc.px(i as f64 * PANEL_H)).collect();
        let areas = top.split_by_breakpoints(&[] as &[i32], &breaks);
        for (i, (p, area)) in self.panels.iter().zip(areas.iter()).enumerate() {
            p.draw(area, t, i + 1 == n, sc)?;
        }
        draw_legend(&bottom, &legend, 98.0, sc)
    }
}

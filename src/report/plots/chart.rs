//! The stability chart of `gaincert sweep`: on a two-parameter grid, the simulated verdict of
//! every cell as a coloured tile, the ρ = 1 contour, the eq. (19) and sampled-data boundaries
//! and the study's own point; on one parameter, ρ against it with the verdicts as markers.
//! A `--log` axis is drawn in log10 of the value, with the values as tick labels.

use super::axes::{Chart, Ticks, draw_dashed, min_max, span, style};
use super::legend::{LegendItem, Swatch, draw_legend, item, legend_height, split_legend};
use super::{Plot, Res, Sc, WIDTH, colour, err, render};
use crate::sim::RunVerdict;
use crate::sweep::contour::{crossings, segments};
use crate::sweep::{Axis, Param, SweepResult};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

const PLOT_H: f64 = 640.0;
const LEGEND_W: f64 = WIDTH as f64 - 40.0;
const RHO_LINE: RGBColor = RGBColor(20, 20, 20);
const EQ19: RGBColor = RGBColor(31, 119, 180);
const SAMPLED: RGBColor = RGBColor(148, 103, 189);

/// The chart of a sweep.
#[derive(Debug, Clone, Copy)]
pub struct SweepChart<'a> {
    /// The sweep drawn.
    pub result: &'a SweepResult,
}

/// An axis's drawing coordinate of a value: the value, or log10 of it.
fn t(axis: &Axis, v: f64) -> f64 {
    if axis.log { v.log10() } else { v }
}

/// The tile edges of `axis` in drawing coordinates: half-way to each neighbour, the ends
/// mirrored; a single value gets ±5 % (or ±1 at 0).
fn edges(axis: &Axis) -> Vec<f64> {
    let c: Vec<f64> = axis.values.iter().map(|&v| t(axis, v)).collect();
    if c.len() == 1 {
        let d = if c[0] != 0.0 { 0.05 * c[0].abs() } else { 1.0 };
        return vec![c[0] - d, c[0] + d];
    }
    let mut e = vec![c[0] - 0.5 * (c[1] - c[0])];
    e.extend(c.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    e.push(c[c.len() - 1] + 0.5 * (c[c.len() - 1] - c[c.len() - 2]));
    e
}

/// A tick label: the value itself on a log axis (10^c), else the shared tick format.
fn tick_label(axis: &Axis, ticks: &Ticks, c: f64) -> String {
    if axis.log {
        let v = 10f64.powf(c);
        let s = format!("{v:.2e}");
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.')),
            None => s,
        }
    } else {
        ticks.fmt(c)
    }
}

fn axis_desc(axis: &Axis) -> String {
    if axis.log {
        format!("{} (log scale)", axis.parameter.label())
    } else {
        axis.parameter.label().to_owned()
    }
}

fn verdict_colour(v: RunVerdict) -> RGBColor {
    match v {
        RunVerdict::Stable => colour::GOOD,
        RunVerdict::Unstable => colour::BAD,
        RunVerdict::Inconclusive => colour::AMBER,
    }
}

/// Builds the chart's axes over drawing coordinates `xr` × `yr`.
fn axes<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    (x, xr): (Option<&Axis>, (f64, f64)),
    (y, yr): (Option<&Axis>, (f64, f64)),
    (x_desc, y_desc): (&str, &str),
    sc: &Sc,
) -> Result<Chart<'a, DB>, String> {
    let mut c = ChartBuilder::on(area)
        .margin(sc.px(14.0))
        .margin_right(sc.px(28.0))
        .x_label_area_size(sc.px(56.0))
        .y_label_area_size(sc.px(96.0))
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(err)?;
    let (tx, ty) = (Ticks::new(xr.0, xr.1), Ticks::new(yr.0, yr.1));
    let fx = |v: &f64| x.map_or_else(|| tx.fmt(*v), |a| tick_label(a, &tx, *v));
    let fy = |v: &f64| y.map_or_else(|| ty.fmt(*v), |a| tick_label(a, &ty, *v));
    style(&mut c.configure_mesh(), sc)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .draw()
        .map_err(err)?;
    Ok(c)
}

impl SweepChart<'_> {
    fn legend(&self) -> Vec<LegendItem> {
        let two = self.result.grid.y().is_some();
        let mut v = vec![
            item("simulated stable", verdict_swatch(two, RunVerdict::Stable)),
            item("simulated unstable", verdict_swatch(two, RunVerdict::Unstable)),
            item("inconclusive", verdict_swatch(two, RunVerdict::Inconclusive)),
            item(
                if two {
                    "ρ = 1 (linearised sampled loop)"
                } else {
                    "ρ of the one-period map"
                },
                Swatch::Line(RHO_LINE, 2.5),
            ),
            item("eq. (19) boundary", Swatch::Dashed(EQ19, 2.5)),
            item(self.sampled_label(), Swatch::Line(SAMPLED, 2.5)),
            item("the study's own point", Swatch::Dot(colour::COMMANDED)),
        ];
        if !two {
            v.push(item("ρ ≥ 1 (shaded)", Swatch::Fill(colour::BAD, 0.12)));
        }
        v
    }

    fn sampled_label(&self) -> String {
        match self.result.sampled.len() {
            0 => "sampled-data certificate: not computed".to_owned(),
            1 => "sampled-data boundary (at the study's point only)".to_owned(),
            n => format!("sampled-data boundary ({n} values)"),
        }
    }

    /// The eq. (19) bound for the gain scale `s` (m/N).
    fn eq19_at(&self, s: f64) -> Option<f64> {
        (self.result.eq19.iter())
            .find(|b| b.gain_scale == s)
            .map(|b| b.max_certified_h0_m_per_n)
    }
}

fn verdict_swatch(two: bool, v: RunVerdict) -> Swatch {
    match (two, v) {
        (true, v) => Swatch::Fill(verdict_colour(v), 0.45),
        (false, RunVerdict::Unstable) => Swatch::Cross(colour::BAD),
        (false, v) => Swatch::Dot(verdict_colour(v)),
    }
}

impl SweepChart<'_> {
    /// The two-parameter chart: tiles, ρ = 1, eq. (19), sampled boundary, own point.
    fn draw_map<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, x: &Axis, y: &Axis, sc: &Sc) -> Res {
        let r = self.result;
        let (ex, ey) = (edges(x), edges(y));
        let xr = (ex[0], ex[ex.len() - 1]);
        let yr = (ey[0], ey[ey.len() - 1]);
        let mut c = axes(area, (Some(x), xr), (Some(y), yr), (&axis_desc(x), &axis_desc(y)), sc)?;
        let nx = x.values.len();
        c.draw_series(r.cells.iter().enumerate().map(|(k, cell)| {
            let (i, j) = (k % nx, k / nx);
            Rectangle::new(
                [(ex[i], ey[j]), (ex[i + 1], ey[j + 1])],
                verdict_colour(cell.verdict).mix(0.45).filled(),
            )
        }))
        .map_err(err)?;
        let tp = |(a, b): (f64, f64)| (t(x, a), t(y, b));
        let rho: Vec<Option<f64>> = r.cells.iter().map(|c| c.spectral_radius.map(|v| v - 1.0)).collect();
        for s in segments(x, y, &rho) {
            c.draw_series(std::iter::once(PathElement::new(
                vec![tp(s[0]), tp(s[1])],
                sc.stroke(RHO_LINE, 2.5),
            )))
            .map_err(err)?;
        }
        self.draw_eq19_map(&mut c, x, y, sc)?;
        self.draw_sampled_map(&mut c, x, y, sc)?;
        self.draw_own(
            &mut c,
            tp((r.study_point.get(x.parameter), r.study_point.get(y.parameter))),
            sc,
        )
    }

    /// Eq. (19): with an H0 axis, H0 = bound(gain scale) along y; otherwise the contour of the
    /// cells it certifies.
    fn draw_eq19_map<DB: DrawingBackend>(&self, c: &mut Chart<DB>, x: &Axis, y: &Axis, sc: &Sc) -> Res {
        let r = self.result;
        let stroke = sc.stroke(EQ19, 2.5);
        if x.parameter == Param::H0 {
            let pts: Vec<(f64, f64)> = (y.values.iter())
                .filter_map(|&v| {
                    let s = if y.parameter == Param::GainScale {
                        v
                    } else {
                        r.study_point.gain_scale
                    };
                    Some((self.eq19_at(s)?, v))
                })
                .collect();
            for w in pts.windows(2) {
                draw_dashed(c, (t(x, w[0].0), t(y, w[0].1)), (t(x, w[1].0), t(y, w[1].1)), 4, stroke)?;
            }
            return Ok(());
        }
        let field: Vec<Option<f64>> = (r.cells.iter())
            .map(|c| Some(if c.eq19_certified { 1.0 } else { -1.0 }))
            .collect();
        for s in segments(x, y, &field) {
            draw_dashed(c, (t(x, s[0].0), t(y, s[0].1)), (t(x, s[1].0), t(y, s[1].1)), 2, stroke)?;
        }
        Ok(())
    }

    /// The sampled-data certificate's largest H0 at each computed point (H0 axis only).
    fn draw_sampled_map<DB: DrawingBackend>(&self, c: &mut Chart<DB>, x: &Axis, y: &Axis, sc: &Sc) -> Res {
        if x.parameter != Param::H0 {
            return Ok(());
        }
        let pts: Vec<(f64, f64)> = (self.result.sampled.iter())
            .filter_map(|b| Some((t(x, b.certified_h0_m_per_n?), t(y, b.point.get(y.parameter)))))
            .collect();
        c.draw_series(std::iter::once(PathElement::new(pts.clone(), sc.stroke(SAMPLED, 2.5))))
            .map_err(err)?;
        c.draw_series(pts.iter().map(|&p| TriangleMarker::new(p, sc.u(7.0), SAMPLED.filled())))
            .map_err(err)?;
        Ok(())
    }

    /// The study's own point: a black ring with a white centre.
    fn draw_own<DB: DrawingBackend>(&self, c: &mut Chart<DB>, p: (f64, f64), sc: &Sc) -> Res {
        c.draw_series(std::iter::once(Circle::new(p, sc.u(8.0), WHITE.filled())))
            .map_err(err)?;
        c.draw_series(std::iter::once(Circle::new(
            p,
            sc.u(8.0),
            sc.stroke(colour::COMMANDED, 3.0),
        )))
        .map_err(err)?;
        c.draw_series(std::iter::once(Circle::new(p, sc.u(3.0), colour::COMMANDED.filled())))
            .map_err(err)?;
        Ok(())
    }
}

impl SweepChart<'_> {
    /// The one-parameter chart: ρ against the parameter, the verdicts as markers, ρ ≥ 1 shaded,
    /// the boundaries and the study's value as vertical lines.
    fn draw_line<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, x: &Axis, sc: &Sc) -> Res {
        let r = self.result;
        let ex = edges(x);
        let xr = (ex[0], ex[ex.len() - 1]);
        let (lo, hi) = span(min_max(r.cells.iter().filter_map(|c| c.spectral_radius)));
        let (lo, hi) = (lo.min(0.9), hi.max(1.1));
        let yr = (lo - 0.06 * (hi - lo), hi + 0.06 * (hi - lo));
        let mut c = axes(
            area,
            (Some(x), xr),
            (None, yr),
            (&axis_desc(x), "spectral radius ρ"),
            sc,
        )?;
        c.draw_series(std::iter::once(Rectangle::new(
            [(xr.0, 1.0), (xr.1, yr.1)],
            colour::BAD.mix(0.12).filled(),
        )))
        .map_err(err)?;
        let pts: Vec<(f64, f64, RunVerdict)> = (x.values.iter().zip(&r.cells))
            .map(|(&v, cell)| (t(x, v), cell.spectral_radius.unwrap_or(yr.0), cell.verdict))
            .collect();
        let known: Vec<(f64, f64)> = (x.values.iter().zip(&r.cells))
            .filter_map(|(&v, cell)| Some((t(x, v), cell.spectral_radius?)))
            .collect();
        c.draw_series(LineSeries::new(known, sc.stroke(RHO_LINE, 2.5)))
            .map_err(err)?;
        for &(a, b, v) in &pts {
            match v {
                RunVerdict::Unstable => c
                    .draw_series(std::iter::once(Cross::new(
                        (a, b),
                        sc.u(7.0),
                        sc.stroke(colour::BAD, 3.0),
                    )))
                    .map_err(err)?,
                v => c
                    .draw_series(std::iter::once(Circle::new(
                        (a, b),
                        sc.u(6.0),
                        verdict_colour(v).filled(),
                    )))
                    .map_err(err)?,
            };
        }
        let vline = |c: &mut Chart<DB>, v: f64, col: RGBColor| {
            draw_dashed(c, (t(x, v), yr.0), (t(x, v), yr.1), 14, sc.stroke(col, 2.5))
        };
        for v in self.line_eq19(x) {
            vline(&mut c, v, EQ19)?;
        }
        if x.parameter == Param::H0 {
            for b in &r.sampled {
                if let Some(h) = b.certified_h0_m_per_n {
                    vline(&mut c, h, SAMPLED)?;
                }
            }
        }
        let own = r.study_point.get(x.parameter);
        vline(&mut c, own, colour::COMMANDED)?;
        self.draw_own(&mut c, (t(x, own), yr.1 - 0.03 * (yr.1 - yr.0)), sc)
    }

    /// Where eq. (19) stops certifying along a one-parameter sweep: the bound itself on an H0
    /// axis, the crossing of H0 = bound(s) on a gain-scale axis, none otherwise (eq. (19) does
    /// not depend on the wall or the period).
    fn line_eq19(&self, x: &Axis) -> Vec<f64> {
        let r = self.result;
        match x.parameter {
            Param::H0 => self.eq19_at(r.study_point.gain_scale).into_iter().collect(),
            Param::GainScale => {
                let field: Vec<Option<f64>> = (x.values.iter())
                    .map(|&s| self.eq19_at(s).map(|b| b - r.study_point.h0_m_per_n))
                    .collect();
                crossings(x, &field)
            }
            _ => Vec::new(),
        }
    }
}

impl Plot for SweepChart<'_> {
    fn size(&self) -> (u32, u32) {
        (WIDTH, (PLOT_H + legend_height(&self.legend(), LEGEND_W)) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let (upper, bottom) = split_legend(root, &legend, LEGEND_W, sc);
        let grid = &self.result.grid;
        match grid.y() {
            Some(y) => self.draw_map(&upper, grid.x(), y, sc)?,
            None => self.draw_line(&upper, grid.x(), sc)?,
        }
        draw_legend(&bottom, &legend, 20.0, sc)
    }
}

/// Draws the chart of `result` and writes `chart.svg` and `chart.png` into `dir` atomically;
/// returns their paths.
pub fn write_chart(result: &SweepResult, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let rendered = render(&SweepChart { result }, dir, "chart")?;
    let (svg, png) = (dir.join("chart.svg"), dir.join("chart.png"));
    crate::output::write_file(&svg, rendered.svg.as_bytes()).map_err(|e| e.to_string())?;
    crate::output::write_file(&png, &rendered.png).map_err(|e| e.to_string())?;
    Ok(vec![svg, png])
}

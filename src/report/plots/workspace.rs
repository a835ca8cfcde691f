//! Figure 5: the workspace map of σmin(S), with the contour σmin(S) = H0 and a colour bar.

use super::axes::{Chart, Ticks, WallLine, style, thin};
use super::embed::RASTER_PLACEHOLDER;
use super::legend::{LegendItem, Swatch, draw_legend, item, legend_height, split_legend};
use super::{Plot, Res, Sc, WIDTH, colour, err};
use crate::report::workspace::{MapKind, WorkspaceMap};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::cell::Cell;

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

/// Width (logical px) the legend is laid out across.
const LEGEND_W: f64 = WIDTH as f64 - 40.0;

impl MapPlot<'_> {
    /// The map's cells over the plotting area: a placeholder rectangle for SVG (the raster is
    /// embedded afterwards), else the cells resampled to the area's pixels (nearest cell).
    fn draw_raster<DB: DrawingBackend>(&self, chart: &mut Chart<DB>, area: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let m = self.map;
        let (xr, yr) = chart.plotting_area().get_pixel_range();
        let (pw, ph) = ((xr.end - xr.start) as u32, (yr.end - yr.start) as u32);
        if sc.svg {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(m.x_range[0], m.y_range[0]), (m.x_range[1], m.y_range[1])],
                    RASTER_PLACEHOLDER.filled(),
                )))
                .map_err(err)?;
            self.placeholder.set(Some([xr.start, yr.start, pw as i32, ph as i32]));
            return Ok(());
        }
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
        area.draw(&el).map_err(err)
    }

    /// The contour, the wall and the commanded trajectory (white, outlined) with its start.
    fn draw_overlay<DB: DrawingBackend>(&self, chart: &mut Chart<DB>, sc: &Sc) -> Res {
        let m = self.map;
        for line in chain_segments(&self.contour()) {
            let line = thin(&line, |p| chart.backend_coord(p));
            chart
                .draw_series(std::iter::once(PathElement::new(line, sc.stroke(colour::BAD, 2.0))))
                .map_err(err)?;
        }
        if let Some(w) = &self.wall
            && let Some((a, b)) = w.segment((m.x_range[0], m.x_range[1]), (m.y_range[0], m.y_range[1]))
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
        Ok(())
    }

    /// The map with its axes.
    fn draw_map<DB: DrawingBackend>(&self, left: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let m = self.map;
        let (x0, x1) = (m.x_range[0], m.x_range[1]);
        let (y0, y1) = (m.y_range[0], m.y_range[1]);
        let mut chart = ChartBuilder::on(left)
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
        self.draw_raster(&mut chart, left, sc)?;
        self.draw_overlay(&mut chart, sc)
    }

    /// The colour bar, with the H0 level.
    fn draw_colour_bar<DB: DrawingBackend>(&self, right: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let mut bar = ChartBuilder::on(right)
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
        Ok(())
    }
}

impl Plot for MapPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (
            WIDTH,
            (MAP_SIDE + 90.0 + legend_height(&self.legend(), LEGEND_W)) as u32,
        )
    }

    fn svg_raster(&self) -> Option<([i32; 4], u32, u32, Vec<u8>)> {
        self.placeholder
            .get()
            .map(|r| (r, self.map.nx as u32, self.map.ny as u32, self.raster()))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, sc: &Sc) -> Res {
        let legend = self.legend();
        let (top, bottom) = split_legend(root, &legend, LEGEND_W, sc);
        let (left, right) = top.split_horizontally(sc.px(MAP_SIDE + 160.0));
        self.draw_map(&left, sc)?;
        self.draw_colour_bar(&right, sc)?;
        draw_legend(&bottom, &legend, 20.0, sc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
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

//! Level-0 contours of a field sampled at the grid's nodes: marching squares on a two-parameter
//! grid, sign changes along a one-parameter one. Positions are interpolated linearly between
//! neighbouring nodes in the axis's own coordinate (log10 of the value on a `--log` axis).

use super::grid::Axis;

/// The coordinate a contour is interpolated in: the value, or its log10 on a log axis.
fn coord(axis: &Axis, v: f64) -> f64 {
    if axis.log { v.log10() } else { v }
}

fn uncoord(axis: &Axis, c: f64) -> f64 {
    if axis.log { 10f64.powf(c) } else { c }
}

/// The value at fractional node index `i + f` of `axis` (0 ≤ f ≤ 1).
fn at(axis: &Axis, i: usize, f: f64) -> f64 {
    let a = coord(axis, axis.values[i]);
    match axis.values.get(i + 1) {
        Some(&b) if f > 0.0 => uncoord(axis, a + f * (coord(axis, b) - a)),
        _ => axis.values[i],
    }
}

/// Where the level 0 crosses between the values `a` and `b` (fraction of the way from a).
fn cross(a: f64, b: f64) -> f64 {
    (a / (a - b)).clamp(0.0, 1.0)
}

/// The values of `axis` where `field` (one entry per node, `None` where unknown) changes sign
/// between neighbouring known nodes: the level 0 by linear interpolation.
pub fn crossings(axis: &Axis, field: &[Option<f64>]) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 0..field.len().saturating_sub(1) {
        if let (Some(a), Some(b)) = (field[i], field[i + 1])
            && (a < 0.0) != (b < 0.0)
        {
            out.push(at(axis, i, cross(a, b)));
        }
    }
    out
}

/// A segment of a contour, ((x, y), (x, y)) in parameter values.
pub type Segment = [(f64, f64); 2];

/// The level-0 contour of `field` on the nodes of `x` × `y` (index `iy·nx + ix`, `None` where
/// unknown): one or two segments per grid square whose four corners are known and not all on
/// one side. A saddle square joins its corners by the rule of its centre's mean value.
pub fn segments(x: &Axis, y: &Axis, field: &[Option<f64>]) -> Vec<Segment> {
    let (nx, ny) = (x.values.len(), y.values.len());
    let mut out = Vec::new();
    for j in 0..ny.saturating_sub(1) {
        for i in 0..nx.saturating_sub(1) {
            let get = |di: usize, dj: usize| field.get((j + dj) * nx + i + di).copied().flatten();
            if let (Some(a), Some(b), Some(c), Some(d)) = (get(0, 0), get(1, 0), get(1, 1), get(0, 1)) {
                square(x, y, (i, j), [a, b, c, d], &mut out);
            }
        }
    }
    out
}

/// The contour through square (i, j) with corner values [(i,j), (i+1,j), (i+1,j+1), (i,j+1)].
fn square(x: &Axis, y: &Axis, (i, j): (usize, usize), v: [f64; 4], out: &mut Vec<Segment>) {
    // Edges in order bottom, right, top, left, each between corners (k, k+1 mod 4).
    let point = |e: usize| -> (f64, f64) {
        let (a, b) = (v[e], v[(e + 1) % 4]);
        let f = cross(a, b);
        match e {
            0 => (at(x, i, f), y.values[j]),
            1 => (x.values[i + 1], at(y, j, f)),
            2 => (at(x, i, 1.0 - f), y.values[j + 1]),
            _ => (x.values[i], at(y, j, 1.0 - f)),
        }
    };
    let neg = v.map(|a| a < 0.0);
    let cut: Vec<usize> = (0..4).filter(|&e| neg[e] != neg[(e + 1) % 4]).collect();
    match cut[..] {
        [a, b] => out.push([point(a), point(b)]),
        [e0, e1, e2, e3] => {
            // A saddle: join so that the centre's side (mean of the corners) stays connected.
            let centre_neg = v.iter().sum::<f64>() < 0.0;
            if centre_neg == neg[0] {
                out.push([point(e0), point(e1)]);
                out.push([point(e2), point(e3)]);
            } else {
                out.push([point(e3), point(e0)]);
                out.push([point(e1), point(e2)]);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::super::grid::{Param, parse_range};
    use super::*;

    #[test]
    fn a_linear_field_gives_its_exact_zero_line() {
        // f = x − 0.31 + 0.1 y on [0, 1]²: the zero line x = 0.31 − 0.1 y (through no node).
        let x = parse_range(Param::H0, "0:1:6", false).unwrap();
        let y = parse_range(Param::Friction, "0:1:5", false).unwrap();
        let field: Vec<Option<f64>> = (y.values.iter())
            .flat_map(|&b| x.values.iter().map(move |&a| Some(a - 0.31 + 0.1 * b)))
            .collect();
        let segs = segments(&x, &y, &field);
        assert_eq!(segs.len(), 4, "{segs:?}");
        for s in segs {
            for (a, b) in s {
                assert!((a - (0.31 - 0.1 * b)).abs() < 1e-12, "{a} {b}");
            }
        }
        let row: Vec<Option<f64>> = field[..6].to_vec();
        let c = crossings(&x, &row);
        assert_eq!(c.len(), 1);
        assert!((c[0] - 0.31).abs() < 1e-12);
    }

    #[test]
    fn log_axes_interpolate_in_log10() {
        let x = parse_range(Param::Stiffness, "1:100:2", true).unwrap();
        // log10 crossing halfway: the value 10.
        let c = crossings(&x, &[Some(-1.0), Some(1.0)]);
        assert!((c[0] - 10.0).abs() < 1e-12, "{c:?}");
        assert!(crossings(&x, &[Some(-1.0), None]).is_empty());
    }
}

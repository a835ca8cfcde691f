//! The sweep's grid: the parameters a sweep can vary, the `A:B:N` ranges of the command line and
//! the one or two axes they form.

use super::dto::SweepDto;
use crate::input::InputError;
use crate::settings::{SWEEP_MAX_AXIS_VALUES, SWEEP_MAX_CELLS};
use serde::Serialize;
use std::path::Path;

/// A parameter of the study that a sweep varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Param {
    /// Compensator gain H0 (m/N).
    H0,
    /// Wall stiffness k_e (N/m).
    Stiffness,
    /// Friction coefficient μ.
    Friction,
    /// Controller period T (s).
    Period,
    /// Factor on Kp and Kv of every joint.
    GainScale,
}

impl Param {
    /// Every parameter, in axis order: the first one given is the x axis, the second the y axis.
    pub const ALL: [Param; 5] = [
        Param::H0,
        Param::Stiffness,
        Param::Friction,
        Param::Period,
        Param::GainScale,
    ];

    /// The command-line flag.
    pub fn flag(self) -> &'static str {
        match self {
            Param::H0 => "--h0",
            Param::Stiffness => "--stiffness",
            Param::Friction => "--friction",
            Param::Period => "--period",
            Param::GainScale => "--gain-scale",
        }
    }

    /// The column name in sweep.csv and sweep.json (unit in the name).
    pub fn column(self) -> &'static str {
        match self {
            Param::H0 => "h0_m_per_n",
            Param::Stiffness => "stiffness_n_per_m",
            Param::Friction => "friction_coefficient",
            Param::Period => "controller_period_s",
            Param::GainScale => "gain_scale",
        }
    }

    /// Axis label with the unit.
    pub fn label(self) -> &'static str {
        match self {
            Param::H0 => "compensator gain H0 (m/N)",
            Param::Stiffness => "wall stiffness k_e (N/m)",
            Param::Friction => "friction coefficient μ (1)",
            Param::Period => "controller period T (s)",
            Param::GainScale => "gain scale s on Kp and Kv (1)",
        }
    }

    /// Whether `v` is in the parameter's physical range, and what that range is.
    fn check(self, v: f64) -> Result<(), &'static str> {
        let ok = match self {
            Param::H0 | Param::Friction => v >= 0.0,
            Param::Stiffness | Param::Period | Param::GainScale => v > 0.0,
        };
        let expected = match self {
            Param::H0 => "H0 ≥ 0 m/N",
            Param::Friction => "μ ≥ 0",
            Param::Stiffness => "k_e > 0 N/m",
            Param::Period => "T > 0 s",
            Param::GainScale => "a scale > 0",
        };
        if ok { Ok(()) } else { Err(expected) }
    }
}

/// One axis of the grid: a parameter and its values (increasing).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    /// The parameter.
    pub parameter: Param,
    /// Its values, from A to B inclusive.
    pub values: Vec<f64>,
    /// Whether the values are spaced logarithmically.
    pub log: bool,
}

/// Parses `A:B:N` given to `flag` into N values from A to B inclusive, evenly spaced (or
/// geometrically with `log`). The endpoints are exactly A and B. N = 1 only when A = B.
pub fn parse_range(param: Param, text: &str, log: bool) -> Result<Axis, InputError> {
    let bad = |msg: String| InputError::new(param.flag(), None, msg);
    let parts: Vec<&str> = text.split(':').collect();
    let [a, b, n] = parts[..] else {
        return Err(bad(format!(
            "expected a range A:B:N (from A to B in N values), got `{text}`"
        )));
    };
    let num = |s: &str, what: &str| -> Result<f64, InputError> {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| bad(format!("expected a number for {what} of A:B:N, got `{s}` in `{text}`")))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(bad(format!("expected a finite number for {what} of A:B:N, got `{s}`")))
        }
    };
    let (a, b) = (num(a, "A")?, num(b, "B")?);
    let n: usize = n.trim().parse().map_err(|_| {
        bad(format!(
            "expected a whole number N ≥ 1 of values in A:B:N, got `{n}` in `{text}`"
        ))
    })?;
    check_bounds(param, a, b, n, log).map_err(bad)?;
    Ok(Axis {
        parameter: param,
        values: spaced(a, b, n, log),
        log,
    })
}

/// The checks of a range's ends and count, as the message of the flag's error.
fn check_bounds(param: Param, a: f64, b: f64, n: usize, log: bool) -> Result<(), String> {
    if a > b {
        return Err(format!("the range is reversed: A = {a} > B = {b} (expected A ≤ B)"));
    }
    for v in [a, b] {
        param
            .check(v)
            .map_err(|expected| format!("{v} is out of range: expected {expected}"))?;
    }
    if log && a <= 0.0 {
        return Err(format!("--log needs A > 0 and B > 0, got A = {a}"));
    }
    match n {
        0 => Err("N = 0: expected at least one value".into()),
        1 if a != b => Err(format!("N = 1 needs A = B (one value), got {a}:{b}; expected N ≥ 2")),
        _ if a == b && n > 1 => Err(format!("the range {a}:{b} is empty: expected A < B for N = {n} ≥ 2")),
        _ if n > SWEEP_MAX_AXIS_VALUES => Err(format!(
            "N = {n} exceeds the limit of {SWEEP_MAX_AXIS_VALUES} values per axis"
        )),
        _ => Ok(()),
    }
}

/// `n` values from `a` to `b`, both exact: a + (b − a)·i/(n − 1), or a·(b/a)^(i/(n − 1)).
fn spaced(a: f64, b: f64, n: usize, log: bool) -> Vec<f64> {
    if n == 1 {
        return vec![a];
    }
    (0..n)
        .map(|i| {
            let f = i as f64 / (n - 1) as f64;
            match i {
                0 => a,
                _ if i == n - 1 => b,
                _ if log => a * (b / a).powf(f),
                _ => a + (b - a) * f,
            }
        })
        .collect()
}

/// The grid of a sweep: one or two axes (x first).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid {
    /// The axes: x, then y when there are two.
    pub axes: Vec<Axis>,
}

impl Grid {
    /// A grid of `axes` (in [`Param::ALL`] order): one or two, at most
    /// [`SWEEP_MAX_CELLS`] cells.
    pub fn new(mut axes: Vec<Axis>) -> Result<Self, InputError> {
        axes.sort_by_key(|a| a.parameter);
        let flags = || Param::ALL.map(Param::flag).join(", ");
        match axes.len() {
            0 => {
                return Err(InputError::new(
                    "sweep",
                    None,
                    format!("no parameter to sweep: give one or two of {}", flags()),
                ));
            }
            1 | 2 => {}
            k => {
                let given: Vec<&str> = axes.iter().map(|a| a.parameter.flag()).collect();
                return Err(InputError::new(
                    given.join(" "),
                    None,
                    format!("{k} parameters given: a sweep varies one or two of {}", flags()),
                ));
            }
        }
        let cells: usize = axes.iter().map(|a| a.values.len()).product();
        if cells > SWEEP_MAX_CELLS {
            let given: Vec<&str> = axes.iter().map(|a| a.parameter.flag()).collect();
            return Err(InputError::new(
                given.join(" "),
                None,
                format!("{cells} cells exceed the limit of {SWEEP_MAX_CELLS} per sweep"),
            ));
        }
        Ok(Self { axes })
    }

    /// The x axis.
    pub fn x(&self) -> &Axis {
        &self.axes[0]
    }

    /// The y axis of a two-parameter grid.
    pub fn y(&self) -> Option<&Axis> {
        self.axes.get(1)
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Whether the grid has no cell (never, for a grid built by [`Grid::new`]).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The axis of `p`, if it is swept.
    pub fn axis_of(&self, p: Param) -> Option<&Axis> {
        self.axes.iter().find(|a| a.parameter == p)
    }

    /// (x index, y index) of cell `c`: y outer, x inner (the rows of sweep.csv).
    pub fn indices(&self, c: usize) -> (usize, usize) {
        let nx = self.x().values.len();
        (c % nx, c / nx)
    }
}

/// The grid of a study's `sweep` section: each range parsed as on the command line, the errors
/// naming the study's field.
pub(super) fn from_dto(path: &Path, d: &SweepDto) -> Result<Grid, InputError> {
    let given = [
        (Param::H0, &d.h0_m_per_n),
        (Param::Stiffness, &d.stiffness_n_per_m),
        (Param::Friction, &d.friction_coefficient),
        (Param::Period, &d.controller_period_s),
        (Param::GainScale, &d.gain_scale),
    ];
    let axes = (given.iter())
        .filter_map(|(p, t)| {
            let field = format!("sweep.{}", p.column());
            t.as_ref()
                .map(|t| parse_range(*p, t, d.log).map_err(|e| InputError::new(path, Some(&field), e.message)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Grid::new(axes).map_err(|e| InputError::new(path, Some("sweep"), e.message))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_ranges_keep_their_endpoints_and_even_steps() {
        let a = parse_range(Param::H0, "0:0.002:41", false).unwrap();
        assert_eq!(a.values.len(), 41);
        assert_eq!(a.values[0], 0.0);
        assert_eq!(a.values[40], 0.002);
        for w in a.values.windows(2) {
            assert!(((w[1] - w[0]) - 0.00005).abs() < 1e-15, "{w:?}");
        }
        let a = parse_range(Param::Stiffness, "0.1:0.3:3", false).unwrap();
        assert_eq!(a.values, [0.1, 0.1 + (0.3 - 0.1) * 0.5, 0.3]);
    }

    #[test]
    fn log_ranges_have_a_constant_ratio() {
        let a = parse_range(Param::Stiffness, "2e4:2e5:7", true).unwrap();
        assert_eq!((a.values[0], a.values[6]), (2e4, 2e5));
        let r = 10f64.powf(1.0 / 6.0);
        for w in a.values.windows(2) {
            assert!((w[1] / w[0] - r).abs() < 1e-12, "{w:?}");
        }
    }

    #[test]
    fn one_value_needs_equal_ends() {
        assert_eq!(parse_range(Param::Friction, "0.4:0.4:1", false).unwrap().values, [0.4]);
        let e = parse_range(Param::Friction, "0.3:0.4:1", false).unwrap_err();
        assert_eq!(e.file.to_str(), Some("--friction"));
        assert!(parse_range(Param::Friction, "0.4:0.4:2", false).is_err());
    }

    #[test]
    fn bad_ranges_name_the_flag() {
        for (p, t, log, needle) in [
            (Param::H0, "1:0:3", false, "reversed"),
            (Param::H0, "0:1:0", false, "N = 0"),
            (Param::H0, "0:1:201", false, "limit"),
            (Param::H0, "0:1", false, "A:B:N"),
            (Param::H0, "a:1:3", false, "number"),
            (Param::H0, "0:inf:3", false, "finite"),
            (Param::H0, "NaN:1:3", false, "finite"),
            (Param::H0, "-1:1:3", false, "H0 ≥ 0"),
            (Param::H0, "0:1:3", true, "--log"),
            (Param::Stiffness, "0:1:3", false, "k_e > 0"),
            (Param::Period, "0:1:3", false, "T > 0"),
            (Param::Friction, "-0.1:1:3", false, "μ ≥ 0"),
            (Param::GainScale, "0:2:3", false, "scale > 0"),
            (Param::GainScale, "1:2:-3", false, "whole number"),
        ] {
            let e = parse_range(p, t, log).unwrap_err();
            assert_eq!(e.file.to_str(), Some(p.flag()), "{t}");
            assert!(e.message.contains(needle), "{t}: {}", e.message);
        }
    }

    #[test]
    fn grids_take_one_or_two_axes_in_parameter_order() {
        let ax = |p, t| parse_range(p, t, false).unwrap();
        assert!(Grid::new(vec![]).is_err());
        let g = Grid::new(vec![ax(Param::Stiffness, "1:2:3"), ax(Param::H0, "0:1:2")]).unwrap();
        assert_eq!(g.x().parameter, Param::H0);
        assert_eq!(g.len(), 6);
        assert_eq!(g.indices(4), (0, 2));
        let three = vec![
            ax(Param::H0, "0:1:2"),
            ax(Param::Stiffness, "1:2:2"),
            ax(Param::Period, "1:2:2"),
        ];
        assert!(Grid::new(three).unwrap_err().message.contains("3 parameters"));
        let big = vec![ax(Param::H0, "0:1:200"), ax(Param::Stiffness, "1:2:51")];
        assert!(Grid::new(big).unwrap_err().message.contains("10000"));
    }
}

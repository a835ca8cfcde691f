//! Evaluating the cells of a sweep: the set-ups of every parameter combination, the closed-loop
//! runs, the spectral radius of the one-period map and eq. (19) per gain scale. Every parallel
//! loop collects in input order and no floating-point value is reduced across threads, so the
//! results are the same bits for any thread count.

use super::grid::{Grid, Param};
use super::{Point, Progress};
use crate::input::InputError;
use crate::model::Gains;
use crate::sim::monodromy::{MonodromyOptions, default_freeze_time_s};
use crate::sim::path_map::{PathAnalysis, PathCell, PathGrid};
use crate::sim::{Environment, RunVerdict, SimOptions, SimSetup, Start, VerdictReason, simulate_with};
use crate::study::{Scenario, Study};
use crate::validation::certificate::certify_scenario;
use rayon::prelude::*;

/// The values each parameter takes in a sweep: the axis's, or the study's own value alone.
#[derive(Debug, Clone)]
pub(super) struct Values {
    /// Per parameter, in [`Param::ALL`] order.
    pub by_param: [Vec<f64>; 5],
}

impl Values {
    pub(super) fn new(grid: &Grid, own: &Point) -> Self {
        Self {
            by_param: Param::ALL.map(|p| grid.axis_of(p).map_or_else(|| vec![own.get(p)], |a| a.values.clone())),
        }
    }

    pub(super) fn of(&self, p: Param) -> &[f64] {
        &self.by_param[p as usize]
    }
}

/// Index of each parameter's value in [`Values`] for cell `c`.
pub(super) fn value_indices(grid: &Grid, c: usize) -> [usize; 5] {
    let (ix, iy) = grid.indices(c);
    Param::ALL.map(|p| {
        if grid.x().parameter == p {
            ix
        } else if grid.y().is_some_and(|a| a.parameter == p) {
            iy
        } else {
            0
        }
    })
}

/// The study's simulation parts, checked once.
pub(super) struct Base<'a, 's> {
    /// The scenario swept around: its gains (scale 1) and proposed H0 are the study's point.
    pub scenario: &'a Scenario<'s>,
    pub env: Environment,
    pub opts: SimOptions,
}

impl<'s> Base<'_, 's> {
    /// The study swept.
    pub(super) fn study(&self) -> &'s Study {
        self.scenario.study()
    }

    /// The gains with Kp and Kv of every joint multiplied by `scale`.
    pub(super) fn gains(&self, scale: f64) -> Gains {
        let g = self.scenario.gains();
        Gains {
            kp_nm_per_rad: g.kp_nm_per_rad.iter().map(|k| k * scale).collect(),
            kv_nm_s_per_rad: g.kv_nm_s_per_rad.iter().map(|k| k * scale).collect(),
        }
    }

    /// The options with controller period `period_s`.
    pub(super) fn options(&self, period_s: f64) -> SimOptions {
        SimOptions {
            controller_period_s: period_s,
            ..self.opts
        }
    }

    /// The set-up for gains `gains`, controller period `period_s`, stiffness `k` and friction
    /// `mu`; a set-up the simulator refuses is an error of `flag` (the parameter that made it).
    pub(super) fn setup<'g>(
        &'g self,
        gains: &'g Gains,
        period_s: f64,
        (k, mu): (f64, f64),
        flag: &str,
    ) -> Result<SimSetup<'g>, InputError> {
        let env = Environment {
            stiffness_n_per_m: k,
            friction_coefficient: mu,
            ..self.env
        };
        let s = self.study();
        SimSetup::new(
            &s.chain,
            gains,
            s.task,
            &s.trajectory.trajectory,
            env,
            s.compensator.clone(),
            self.options(period_s),
        )
        .map_err(|e| InputError::new(flag, None, format!("the study cannot be simulated at this value: {e}")))
    }
}

/// Checks that every period is an integer multiple of the study's integration step (relative
/// 1e-9, the simulator's own rule) and at least one step.
pub(super) fn check_periods(periods_s: &[f64], step_s: f64) -> Result<(), InputError> {
    for &t in periods_s {
        let r = t / step_s;
        if !(r.round() >= 1.0 && (r - r.round()).abs() <= 1e-9 * r.max(1.0)) {
            return Err(InputError::new(
                "--period",
                None,
                format!(
                    "T = {t} s is not an integer multiple of the study's integration step {step_s} s \
                     (ratio {r}): expected T = k·{step_s} s, k ≥ 1"
                ),
            ));
        }
    }
    Ok(())
}

/// The flag a set-up's failure is blamed on: the swept parameter, else the study.
fn blame(grid: &Grid, base: &Base) -> String {
    grid.axes.iter().rev().find(|a| a.parameter != Param::H0).map_or_else(
        || base.study().path.display().to_string(),
        |a| a.parameter.flag().to_owned(),
    )
}

/// The gains of every gain-scale value.
pub(super) fn scaled_gains(base: &Base, v: &Values) -> Vec<Gains> {
    v.of(Param::GainScale).iter().map(|&s| base.gains(s)).collect()
}

/// The set-ups of every (period, scale, friction) combination, index
/// `(period·n_scale + scale)·n_friction + friction`, on the study's stiffness (the runs and the
/// path analysis set the stiffness themselves).
pub(super) fn setups<'g>(
    grid: &Grid,
    base: &'g Base,
    v: &Values,
    gains: &'g [Gains],
) -> Result<Vec<SimSetup<'g>>, InputError> {
    let flag = blame(grid, base);
    let mut out = Vec::new();
    for &t in v.of(Param::Period) {
        for g in gains {
            for &mu in v.of(Param::Friction) {
                out.push(base.setup(g, t, (base.env.stiffness_n_per_m, mu), &flag)?);
            }
        }
    }
    Ok(out)
}

/// The index of cell indices `i` in [`setups`]'s list.
pub(super) fn setup_index(v: &Values, i: &[usize; 5]) -> usize {
    let (ns, nm) = (v.of(Param::GainScale).len(), v.of(Param::Friction).len());
    (i[Param::Period as usize] * ns + i[Param::GainScale as usize]) * nm + i[Param::Friction as usize]
}

/// The verdict of one closed-loop run.
#[derive(Debug, Clone)]
pub(super) struct RunOutcome {
    pub verdict: RunVerdict,
    pub reason: VerdictReason,
    pub explanation: String,
}

/// The closed-loop run of every cell, from the commanded start, in cell order.
pub(super) fn runs(grid: &Grid, v: &Values, setups: &[SimSetup], progress: &Progress) -> Vec<RunOutcome> {
    (0..grid.len())
        .into_par_iter()
        .map(|c| {
            let i = value_indices(grid, c);
            let setup = &setups[setup_index(v, &i)];
            let k = v.of(Param::Stiffness)[i[Param::Stiffness as usize]];
            let h0 = v.of(Param::H0)[i[Param::H0 as usize]];
            let run = simulate_with(setup, k, h0, Start::Impact);
            progress.inc();
            RunOutcome {
                verdict: run.report.verdict,
                reason: run.report.reason,
                explanation: run.report.explanation,
            }
        })
        .collect()
}

/// The freeze instant of `setup`: `requested` rounded to its controller sample (as the
/// monodromy analysis rounds it), or the middle of the first commanded contact.
pub(super) fn freeze_time_s(setup: &SimSetup, requested: Option<f64>) -> Option<f64> {
    let t0 = setup.commanded().t_start_s();
    let period = setup.options().controller_period_s;
    match requested {
        Some(t) => Some(t0 + ((t - t0) / period).round() * period),
        None => default_freeze_time_s(setup),
    }
}

/// ρ of the one-period map (or why it is missing) of every cell.
pub(super) type Radii = Vec<Result<f64, String>>;

/// ρ at every cell: per (period, scale), one path analysis over every wall (stiffness ×
/// friction) at the freeze instant, then ρ for every H0 at once.
pub(super) fn radii(
    grid: &Grid,
    v: &Values,
    setups: &[SimSetup],
    freeze: Option<f64>,
    progress: &Progress,
) -> (Radii, Vec<(f64, Option<f64>)>) {
    let nm = v.of(Param::Friction).len();
    let variants: Vec<usize> = (0..v.of(Param::Period).len() * v.of(Param::GainScale).len()).collect();
    let per_variant: Vec<(Option<f64>, Vec<Vec<PathCell>>)> = variants
        .par_iter()
        .map(|&iv| variant_radii(&setups[iv * nm], v, freeze, progress))
        .collect();
    let times = (v.of(Param::Period).iter())
        .zip(per_variant.iter().step_by(v.of(Param::GainScale).len()))
        .map(|(&t, (f, _))| (t, *f))
        .collect();
    let cells = (0..grid.len())
        .map(|c| {
            let i = value_indices(grid, c);
            let iv = setup_index(v, &i) / nm;
            let (t, by_h0) = &per_variant[iv];
            let Some(_) = t else {
                return Err("no freeze instant: the commanded path never penetrates the wall".to_owned());
            };
            let wall = i[Param::Stiffness as usize] * nm + i[Param::Friction as usize];
            let cell = by_h0.get(i[Param::H0 as usize]).and_then(|cells| cells.get(wall));
            let cell = cell.ok_or_else(|| "the path analysis returned no cell".to_owned())?;
            cell.spectral_radius
                .ok_or_else(|| cell.failure.clone().unwrap_or_else(|| "no spectral radius".into()))
        })
        .collect();
    (cells, times)
}

/// ρ at every wall for every H0 of one (period, scale) set-up: (freeze instant, per H0 the
/// cells in the path grid's order, stiffness outer and friction inner).
fn variant_radii(
    setup: &SimSetup,
    v: &Values,
    freeze: Option<f64>,
    progress: &Progress,
) -> (Option<f64>, Vec<Vec<PathCell>>) {
    let Some(t) = freeze_time_s(setup, freeze) else {
        progress.inc_by(v.of(Param::H0).len());
        return (None, Vec::new());
    };
    let grid = PathGrid {
        freeze_times_s: vec![t],
        stiffnesses_n_per_m: v.of(Param::Stiffness).to_vec(),
        friction_coefficients: v.of(Param::Friction).to_vec(),
    };
    let analysis = PathAnalysis::new(setup, grid, &MonodromyOptions::default());
    let by_h0 = (v.of(Param::H0).par_iter())
        .map(|&h0| {
            let cells = analysis.radii(h0).map(|r| r.cells).unwrap_or_default();
            progress.inc();
            cells
        })
        .collect();
    (Some(t), by_h0)
}

/// The largest H0 eq. (19) certifies (the certified lower bound of inf σmin(S) over the
/// commanded trajectory, m/N) for each gain-scale value's gains. It depends on Kp only.
pub(super) fn eq19_bounds(study: &Study, gains: &[Gains], progress: &Progress) -> Vec<f64> {
    gains
        .par_iter()
        .map(|g| {
            let scenario = study.scenario().with_gains(g.clone());
            let bound = certify_scenario(&scenario).1.h0.max_certified;
            progress.inc();
            bound
        })
        .collect()
}

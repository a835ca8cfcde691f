//! `gaincert sweep`: a stability chart of a study over a grid of one or two of its parameters
//! (H0, wall stiffness, friction, controller period, a scale on the gains).
//!
//! Per cell: the closed-loop run's verdict from the commanded start ([`crate::sim::simulate_with`]),
//! the spectral radius ρ of the sampled loop's one-period map at a frozen sliding state
//! ([`crate::sim::path_map::PathAnalysis`], one analysis per controller period and gain scale
//! over every wall of the grid) and whether eq. (19) certifies the cell's H0 with the cell's
//! gains (one trajectory certificate per gain scale). The sampled-data certificate's H0
//! boundary costs seconds per evaluation, so it is computed where [`SampledPolicy`] says.
//!
//! [`grid`] parses the ranges, [`eval`](self) evaluates, [`contour`] finds the ρ = 1 and
//! eq. (19) contours, [`output`] writes sweep.csv and sweep.json. Results are collected in grid
//! order with no floating-point reduction across threads: the same bits for any thread count.

pub mod contour;
mod eval;
pub mod output;
mod sampled;

pub use crate::study::sweep_grid as grid;
pub use grid::{Axis, Grid, Param, parse_range};
pub use sampled::{SampledBoundary, SampledPolicy};

use crate::input::InputError;
use crate::sim::{RunVerdict, VerdictReason};
use crate::study::{Scenario, Study};
use crate::validation::closed_loop::sim_setup;
use eval::{Base, Values};
use serde::Serialize;

/// The values of the five sweepable parameters at one point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Point {
    /// Compensator gain H0 (m/N).
    pub h0_m_per_n: f64,
    /// Wall stiffness k_e (N/m).
    pub stiffness_n_per_m: f64,
    /// Friction coefficient μ.
    pub friction_coefficient: f64,
    /// Controller period T (s).
    pub controller_period_s: f64,
    /// Factor on Kp and Kv of every joint (1: the study's gains).
    pub gain_scale: f64,
}

impl Point {
    /// The value of `p`.
    pub fn get(&self, p: Param) -> f64 {
        match p {
            Param::H0 => self.h0_m_per_n,
            Param::Stiffness => self.stiffness_n_per_m,
            Param::Friction => self.friction_coefficient,
            Param::Period => self.controller_period_s,
            Param::GainScale => self.gain_scale,
        }
    }

    /// The same point with `p` set to `v`.
    pub fn with(&self, p: Param, v: f64) -> Self {
        let mut q = self.clone();
        *match p {
            Param::H0 => &mut q.h0_m_per_n,
            Param::Stiffness => &mut q.stiffness_n_per_m,
            Param::Friction => &mut q.friction_coefficient,
            Param::Period => &mut q.controller_period_s,
            Param::GainScale => &mut q.gain_scale,
        } = v;
        q
    }
}

/// One cell of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// Its parameter values.
    pub point: Point,
    /// The closed-loop run's verdict.
    pub verdict: RunVerdict,
    /// The rule that decided it.
    pub reason: VerdictReason,
    /// The classifier's sentence.
    pub explanation: String,
    /// ρ of the one-period map at the frozen sliding state; `None` when it failed.
    pub spectral_radius: Option<f64>,
    /// Why ρ is missing.
    pub spectral_radius_failure: Option<String>,
    /// Whether eq. (19) certifies this H0 with this cell's gains (H0 < certified inf σmin(S)).
    pub eq19_certified: bool,
    /// Whether the sampled-data certificate does; `None` where it was not computed.
    pub sampled_certified: Option<bool>,
}

/// Eq. (19) for one gain scale.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Eq19Bound {
    /// The gain scale.
    pub gain_scale: f64,
    /// The largest H0 eq. (19) certifies: the certified lower bound of inf σmin(S) over the
    /// commanded trajectory (m/N); every smaller H0 is certified.
    pub max_certified_h0_m_per_n: f64,
}

/// The freeze instant of the spectral radius for one controller period.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FreezeInstant {
    /// The controller period (s).
    pub controller_period_s: f64,
    /// The instant the command is frozen at (s, a controller sample); `None` without commanded
    /// contact.
    pub freeze_time_s: Option<f64>,
}

/// What to sweep and how.
#[derive(Debug, Clone)]
pub struct SweepRequest {
    /// The grid.
    pub grid: Grid,
    /// Where to compute the sampled-data certificate.
    pub sampled: SampledPolicy,
    /// Freeze instant of ρ (s); `None`: the middle of the first commanded contact.
    pub freeze_time_s: Option<f64>,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

/// Counts over the cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Cells simulated stable.
    pub stable: usize,
    /// Cells simulated unstable.
    pub unstable: usize,
    /// Cells simulated inconclusive.
    pub inconclusive: usize,
    /// Cells with ρ < 1.
    pub spectral_radius_below_one: usize,
    /// Cells eq. (19) certifies.
    pub eq19_certified: usize,
}

/// A completed sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepResult {
    /// The study's name.
    pub study: String,
    /// gaincert's version.
    pub tool_version: &'static str,
    /// SHA-256 over the study's input files (as in certificate.json).
    pub inputs_sha256: String,
    /// The grid.
    pub grid: Grid,
    /// The study's own values of the parameters.
    pub study_point: Point,
    /// The freeze instant of ρ per controller period.
    pub freeze_instants: Vec<FreezeInstant>,
    /// Eq. (19)'s bound per gain scale.
    pub eq19: Vec<Eq19Bound>,
    /// Where the sampled-data certificate was computed.
    pub sampled_policy: SampledPolicy,
    /// The sampled-data certificate at those points.
    pub sampled: Vec<SampledBoundary>,
    /// Counts over the cells.
    pub counts: Counts,
    /// Every cell, y outer and x inner.
    pub cells: Vec<Cell>,
}

/// A progress bar on stderr, or nothing. Counting is atomic, so every thread may tick it.
pub(crate) struct Progress(indicatif::ProgressBar);

impl Progress {
    fn new(show: bool, steps: usize) -> Self {
        if !show {
            return Self(indicatif::ProgressBar::hidden());
        }
        let b = indicatif::ProgressBar::new(steps as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} evaluations  ETA {eta}",
        ) {
            b.set_style(style);
        }
        Self(b)
    }
    fn inc(&self) {
        self.0.inc(1);
    }
    fn inc_by(&self, n: usize) {
        self.0.inc(n as u64);
    }
}

/// The study's own point: its proposed H0, wall, controller period and gains (scale 1).
fn own_point(base: &Base) -> Point {
    Point {
        h0_m_per_n: base.scenario.h0().proposed_m_per_n,
        stiffness_n_per_m: base.env.stiffness_n_per_m,
        friction_coefficient: base.env.friction_coefficient,
        controller_period_s: base.opts.controller_period_s,
        gain_scale: 1.0,
    }
}

/// The scenario's simulation parts; bad input naming the missing section when the study has
/// none.
fn base<'a, 's>(scenario: &'a Scenario<'s>) -> Result<Base<'a, 's>, InputError> {
    let setup = sim_setup(scenario)?;
    Ok(Base {
        scenario,
        env: *setup.environment(),
        opts: *setup.options(),
    })
}

/// Checks a requested freeze instant against the commanded trajectory.
fn check_freeze(study: &Study, t: Option<f64>) -> Result<(), InputError> {
    let traj = &study.trajectory.trajectory;
    let (t0, t1) = (
        crate::trajectory::CommandedPath::t_start_s(traj),
        crate::trajectory::CommandedPath::t_end_s(traj),
    );
    match t {
        Some(t) if !(t.is_finite() && t >= t0 && t <= t1) => Err(InputError::new(
            "--freeze-time-s",
            None,
            format!("expected an instant inside the commanded trajectory [{t0}, {t1}] s, got {t}"),
        )),
        _ => Ok(()),
    }
}

/// Runs the sweep of `request` around `scenario` (its gains and proposed H0 are the study's
/// point; the study needs `environment` and `simulation`).
pub fn run(scenario: &Scenario, request: &SweepRequest) -> Result<SweepResult, InputError> {
    let base = base(scenario)?;
    let study = base.study();
    check_freeze(study, request.freeze_time_s)?;
    let grid = &request.grid;
    let own = own_point(&base);
    let v = Values::new(grid, &own);
    eval::check_periods(v.of(Param::Period), base.opts.integration_step_s)?;
    let gains = eval::scaled_gains(&base, &v);
    let setups = eval::setups(grid, &base, &v, &gains)?;
    let sampled_points = sampled::points(grid, &own, request.sampled);
    let variants = v.of(Param::Period).len() * v.of(Param::GainScale).len();
    let steps = grid.len() + variants * v.of(Param::H0).len() + gains.len() + sampled_points.len();
    let progress = Progress::new(request.progress, steps);
    let eq19 = eval::eq19_bounds(study, &gains, &progress);
    let runs = eval::runs(grid, &v, &setups, &progress);
    let (radii, times) = eval::radii(grid, &v, &setups, request.freeze_time_s, &progress);
    let sampled = sampled::boundaries(&base, &own, &sampled_points, &progress);
    progress.0.finish_and_clear();
    let cells = assemble(grid, &v, &own, runs, radii, &eq19, &sampled);
    Ok(SweepResult {
        study: study.name.clone(),
        tool_version: env!("CARGO_PKG_VERSION"),
        inputs_sha256: scenario.inputs().combined_sha256(),
        grid: grid.clone(),
        freeze_instants: (times.into_iter())
            .map(|(t, f)| FreezeInstant {
                controller_period_s: t,
                freeze_time_s: f,
            })
            .collect(),
        eq19: (v.of(Param::GainScale).iter().zip(&eq19))
            .map(|(&s, &b)| Eq19Bound {
                gain_scale: s,
                max_certified_h0_m_per_n: b,
            })
            .collect(),
        study_point: own,
        sampled_policy: request.sampled,
        sampled,
        counts: counts(&cells),
        cells,
    })
}

/// The cells from the per-cell runs and radii and the per-scale eq. (19) bounds.
fn assemble(
    grid: &Grid,
    v: &Values,
    own: &Point,
    runs: Vec<eval::RunOutcome>,
    radii: eval::Radii,
    eq19: &[f64],
    sampled: &[SampledBoundary],
) -> Vec<Cell> {
    (runs.into_iter().zip(radii).enumerate())
        .map(|(c, (run, rho))| {
            let i = eval::value_indices(grid, c);
            let point = Param::ALL
                .iter()
                .fold(own.clone(), |p, &q| p.with(q, v.of(q)[i[q as usize]]));
            Cell {
                eq19_certified: point.h0_m_per_n < eq19[i[Param::GainScale as usize]],
                sampled_certified: sampled::covers(sampled, &point),
                point,
                verdict: run.verdict,
                reason: run.reason,
                explanation: run.explanation,
                spectral_radius: rho.as_ref().ok().copied(),
                spectral_radius_failure: rho.err(),
            }
        })
        .collect()
}

fn counts(cells: &[Cell]) -> Counts {
    let n = |f: &dyn Fn(&Cell) -> bool| cells.iter().filter(|c| f(c)).count();
    Counts {
        stable: n(&|c| c.verdict == RunVerdict::Stable),
        unstable: n(&|c| c.verdict == RunVerdict::Unstable),
        inconclusive: n(&|c| c.verdict == RunVerdict::Inconclusive),
        spectral_radius_below_one: n(&|c| c.spectral_radius.is_some_and(|r| r < 1.0)),
        eq19_certified: n(&|c| c.eq19_certified),
    }
}

//! Runs clarabel on a [`ConicProblem`] (through [`crate::linalg::conic`]) with the optimiser's
//! settings and retry.

use super::OptimizeError;
use super::formulation::ConicProblem;
use crate::linalg::conic::{self, ClarabelSettings};

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SolverOptions {
    /// Interior-point iteration limit (default 200, clarabel's).
    pub max_iter: u32,
    /// Time limit (s; default unlimited).
    pub time_limit_s: f64,
    /// Write 2 × 2 LMIs (planar tasks) as second-order cones rather than PSD cones (default
    /// true: the same constraint, cheaper).
    pub lmi2_as_soc: bool,
    /// Print clarabel's iteration log.
    pub verbose: bool,
    /// Duality-gap (absolute and relative) and feasibility tolerance of the scaled problem
    /// (default 1e-10; clarabel's own default, 1e-8, leaves the certificate constraint violated
    /// by up to ~2e-7 relative and the gains accurate to ~1e-5 only, because optima in flat
    /// directions are located to about the square root of the objective's accuracy).
    pub tolerance: f64,
    /// Solve over a working set of samples, adding every sample the independent check finds
    /// violated until none is (default true; see the [module docs](super)). False: one program with
    /// every sample.
    pub working_set: bool,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            max_iter: 200,
            time_limit_s: f64::INFINITY,
            lmi2_as_soc: true,
            verbose: false,
            tolerance: 1e-10,
            working_set: true,
        }
    }
}

impl SolverOptions {
    /// clarabel's settings for these options, with the interior-point step kept to
    /// `max_step_fraction` of the distance to the cone boundary (see [`run`]).
    pub fn clarabel(&self, max_step_fraction: f64) -> ClarabelSettings {
        ClarabelSettings {
            max_iter: self.max_iter,
            time_limit_s: self.time_limit_s,
            tolerance: self.tolerance,
            max_step_fraction,
            verbose: self.verbose,
        }
    }
}

pub use crate::linalg::conic::{RawSolve, SolveStatus};

/// One line for messages, in the optimiser's terms.
pub fn describe(status: SolveStatus) -> &'static str {
    use SolveStatus as S;
    match status {
        S::Unsolved => "the solver did not run",
        S::Solved => "solved",
        S::AlmostSolved => "solved to reduced accuracy",
        S::PrimalInfeasible => "no admissible gains satisfy the constraints",
        S::AlmostPrimalInfeasible => "no admissible gains satisfy the constraints (reduced accuracy)",
        S::DualInfeasible | S::AlmostDualInfeasible => {
            "the objective is unbounded (cannot happen with finite gain bounds: a formulation bug)"
        }
        S::MaxIterations => "iteration limit reached; raise max_iter",
        S::MaxTime => "time limit reached",
        S::NumericalError => "numerical error in the interior-point solver",
        S::InsufficientProgress => "the interior-point solver stopped making progress",
        S::CallbackTerminated => "stopped by a callback",
    }
}

/// Solves `prob` with clarabel.
///
/// When clarabel stops at reduced accuracy (`AlmostSolved`: on densely sampled paths its step
/// length collapses near the optimum at a relative gap of ~1e-7), the program is solved again
/// with the interior-point step kept to 95 % of the distance to the cone boundary (clarabel's
/// default: 99 %), which keeps the iterates better centred; the better of the two is returned,
/// with iterations and times summed.
pub fn run(prob: &ConicProblem, opts: &SolverOptions) -> Result<RawSolve, OptimizeError> {
    let first = run_once(prob, opts, 0.99)?;
    if first.status != SolveStatus::AlmostSolved {
        return Ok(first);
    }
    let second = run_once(prob, opts, 0.95)?;
    let better = second.status == SolveStatus::Solved
        || (second.status == SolveStatus::AlmostSolved && second.relative_gap() < first.relative_gap());
    let (iterations, solve_time_s) = (
        first.iterations + second.iterations,
        first.solve_time_s + second.solve_time_s,
    );
    let best = if better { second } else { first };
    Ok(RawSolve {
        iterations,
        solve_time_s,
        ..best
    })
}

fn run_once(prob: &ConicProblem, opts: &SolverOptions, max_step_fraction: f64) -> Result<RawSolve, OptimizeError> {
    if prob.q.is_empty() {
        return Err(OptimizeError::Solver {
            status: SolveStatus::Unsolved,
            message: "nothing to optimise: every joint is fixed (zero task column or Kp_min = Kp_max)".into(),
        });
    }
    conic::solve(&prob.program(), &opts.clarabel(max_step_fraction)).map_err(|message| OptimizeError::Solver {
        status: SolveStatus::Unsolved,
        message,
    })
}

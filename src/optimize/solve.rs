//! Runs clarabel on a [`ConicProblem`] and maps its status to a typed outcome.

use super::OptimizeError;
use super::formulation::ConicProblem;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus};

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

/// Every status clarabel reports, as a typed outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SolveStatus {
    /// Not run.
    Unsolved,
    /// Optimal to the requested accuracy.
    Solved,
    /// Optimal to reduced accuracy.
    AlmostSolved,
    /// Certificate of primal infeasibility: no admissible gains certify the request.
    PrimalInfeasible,
    /// Primal infeasibility to reduced accuracy.
    AlmostPrimalInfeasible,
    /// Certificate of dual infeasibility: the objective is unbounded below.
    DualInfeasible,
    /// Dual infeasibility to reduced accuracy.
    AlmostDualInfeasible,
    /// Iteration limit reached.
    MaxIterations,
    /// Time limit reached.
    MaxTime,
    /// Numerical error.
    NumericalError,
    /// No progress.
    InsufficientProgress,
    /// Stopped by a callback.
    CallbackTerminated,
}

impl SolveStatus {
    /// Maps clarabel's status (exhaustively: a new clarabel status fails to compile here).
    pub fn from_clarabel(s: SolverStatus) -> Self {
        match s {
            SolverStatus::Unsolved => Self::Unsolved,
            SolverStatus::Solved => Self::Solved,
            SolverStatus::PrimalInfeasible => Self::PrimalInfeasible,
            SolverStatus::DualInfeasible => Self::DualInfeasible,
            SolverStatus::AlmostSolved => Self::AlmostSolved,
            SolverStatus::AlmostPrimalInfeasible => Self::AlmostPrimalInfeasible,
            SolverStatus::AlmostDualInfeasible => Self::AlmostDualInfeasible,
            SolverStatus::MaxIterations => Self::MaxIterations,
            SolverStatus::MaxTime => Self::MaxTime,
            SolverStatus::NumericalError => Self::NumericalError,
            SolverStatus::InsufficientProgress => Self::InsufficientProgress,
            SolverStatus::CallbackTerminated => Self::CallbackTerminated,
        }
    }

    /// One line for messages.
    pub fn describe(&self) -> &'static str {
        match self {
            Self::Unsolved => "the solver did not run",
            Self::Solved => "solved",
            Self::AlmostSolved => "solved to reduced accuracy",
            Self::PrimalInfeasible => "no admissible gains satisfy the constraints",
            Self::AlmostPrimalInfeasible => "no admissible gains satisfy the constraints (reduced accuracy)",
            Self::DualInfeasible | Self::AlmostDualInfeasible => {
                "the objective is unbounded (cannot happen with finite gain bounds: a formulation bug)"
            }
            Self::MaxIterations => "iteration limit reached; raise max_iter",
            Self::MaxTime => "time limit reached",
            Self::NumericalError => "numerical error in the interior-point solver",
            Self::InsufficientProgress => "the interior-point solver stopped making progress",
            Self::CallbackTerminated => "stopped by a callback",
        }
    }
}

/// What the solver returned.
#[derive(Debug, Clone, PartialEq)]
pub struct RawSolve {
    /// Primal variables.
    pub x: Vec<f64>,
    /// Status.
    pub status: SolveStatus,
    /// Primal objective (solver units).
    pub obj_primal: f64,
    /// Dual objective (solver units).
    pub obj_dual: f64,
    /// Iterations.
    pub iterations: u32,
    /// Solve time (s).
    pub solve_time_s: f64,
    /// Primal residual.
    pub r_prim: f64,
    /// Dual residual.
    pub r_dual: f64,
}

impl RawSolve {
    /// |primal − dual| / max(|primal|, |dual|).
    pub fn relative_gap(&self) -> f64 {
        let d = self.obj_primal.abs().max(self.obj_dual.abs());
        if d > 0.0 {
            (self.obj_primal - self.obj_dual).abs() / d
        } else {
            0.0
        }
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
    let settings = DefaultSettings::<f64> {
        verbose: opts.verbose,
        max_iter: opts.max_iter,
        time_limit: opts.time_limit_s,
        tol_gap_abs: opts.tolerance,
        tol_gap_rel: opts.tolerance,
        tol_feas: opts.tolerance,
        max_step_fraction,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&prob.p, &prob.q, &prob.a, &prob.b, &prob.cones, settings).map_err(|e| {
        OptimizeError::Solver {
            status: SolveStatus::Unsolved,
            message: format!("clarabel rejected the problem: {e}"),
        }
    })?;
    solver.solve();
    let s = &solver.solution;
    Ok(RawSolve {
        x: s.x.clone(),
        status: SolveStatus::from_clarabel(s.status),
        obj_primal: s.obj_val,
        obj_dual: s.obj_val_dual,
        iterations: s.iterations,
        solve_time_s: s.solve_time,
        r_prim: s.r_prim,
        r_dual: s.r_dual,
    })
}

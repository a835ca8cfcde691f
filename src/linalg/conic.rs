//! Conic programs for clarabel, built as affine rows: the triplet builder and svec layout shared by
//! the gain optimiser and the sampled-data Lyapunov certificate, and one clarabel call mapped to a
//! typed status.
//!
//! clarabel's form: minimise ½xᵀPx + qᵀx s.t. A·x + s = b, s ∈ K. Every constraint is written as
//! an affine map s(x) = Σ coef·x + constant that must lie in a cone, i.e. A = −coef,
//! b = constant. A symmetric m × m matrix M enters a `PSDTriangleConeT(m)` as its svec: the
//! upper triangle column by column, (0,0), (0,1), (1,1), (0,2), …, entry (i, j), i ≤ j, at
//! j(j+1)/2 + i, off-diagonals multiplied by √2 (so that svec(X)·svec(Y) = ⟨X, Y⟩). A 2 × 2
//! LMI [[a, b], [b, c]] ⪰ 0 may instead be the second-order cone ‖(2b, a − c)‖ ≤ a + c.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use std::f64::consts::SQRT_2;

/// The (row, column) of each svec position, in order.
pub fn svec_positions(m: usize) -> Vec<(usize, usize)> {
    let mut p = Vec::with_capacity(m * (m + 1) / 2);
    for j in 0..m {
        for i in 0..=j {
            p.push((i, j));
        }
    }
    p
}

/// The svec weight of position (r, s): 1 on the diagonal, √2 off it.
pub fn svec_weight(r: usize, s: usize) -> f64 {
    if r == s { 1.0 } else { SQRT_2 }
}

/// An affine scalar s(x) = Σ coef·x_v + constant.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Row {
    /// (variable index, coefficient); repeated variables are summed.
    pub terms: Vec<(usize, f64)>,
    /// The constant.
    pub constant: f64,
}

impl Row {
    /// a · self.
    pub fn scaled(&self, a: f64) -> Row {
        Row {
            terms: self.terms.iter().map(|&(v, c)| (v, a * c)).collect(),
            constant: a * self.constant,
        }
    }

    /// self + other.
    pub fn plus(&self, other: &Row) -> Row {
        let mut terms = self.terms.clone();
        terms.extend_from_slice(&other.terms); // repeated variables are summed by the triplet build
        Row {
            terms,
            constant: self.constant + other.constant,
        }
    }
}

/// Accumulates cone blocks as triplets.
#[derive(Default)]
pub struct ConicBuilder {
    ii: Vec<usize>,
    jj: Vec<usize>,
    vv: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl ConicBuilder {
    /// Appends one row (the caller adds the cone that covers it).
    pub fn push(&mut self, r: &Row) {
        let row = self.b.len();
        for &(v, c) in &r.terms {
            if c != 0.0 {
                self.ii.push(row);
                self.jj.push(v);
                self.vv.push(-c); // s = b − A x = constant + Σ coef x
            }
        }
        self.b.push(r.constant);
    }

    /// Closes the rows pushed since the last cone with `cone`.
    pub fn cone(&mut self, cone: SupportedConeT<f64>) {
        self.cones.push(cone);
    }

    /// Rows so far.
    pub fn rows(&self) -> usize {
        self.b.len()
    }

    /// `r` ≥ 0 for every row.
    pub fn nonnegative(&mut self, rows: &[Row]) {
        rows.iter().for_each(|r| self.push(r));
        self.cones.push(SupportedConeT::NonnegativeConeT(rows.len()));
    }

    /// M(x) ⪰ 0 for a symmetric `dim` × `dim` M given by its svec rows (√2 included); a 2 × 2
    /// one as a second-order cone when `soc2`.
    pub fn lmi(&mut self, dim: usize, rows: &[Row], soc2: bool) {
        debug_assert_eq!(rows.len(), dim * (dim + 1) / 2);
        match dim {
            1 => self.nonnegative(&rows[..1]),
            2 if soc2 => {
                // svec = (a, √2 b, c): (a + c, 2b, a − c) ∈ SOC ⇔ b² ≤ a c, a + c ≥ 0.
                let (a, rb, c) = (&rows[0], &rows[1], &rows[2]);
                self.push(&a.plus(c));
                self.push(&rb.scaled(SQRT_2));
                self.push(&a.plus(&c.scaled(-1.0)));
                self.cones.push(SupportedConeT::SecondOrderConeT(3));
            }
            _ => {
                rows.iter().for_each(|r| self.push(r));
                self.cones.push(SupportedConeT::PSDTriangleConeT(dim));
            }
        }
    }

    /// The constraint matrix A (rows × `n_vars`), b and the cones.
    pub fn finish(self, n_vars: usize) -> (CscMatrix<f64>, Vec<f64>, Vec<SupportedConeT<f64>>) {
        let a = CscMatrix::new_from_triplets(self.b.len(), n_vars, self.ii, self.jj, self.vv);
        (a, self.b, self.cones)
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
    /// Certificate of primal infeasibility.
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

    /// Solved, to full or reduced accuracy.
    pub fn is_solved(&self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }
}

/// A conic program in clarabel's form.
#[derive(Debug, Clone)]
pub struct ConicProgram<'p> {
    /// Quadratic cost.
    pub p: &'p CscMatrix<f64>,
    /// Linear cost.
    pub q: &'p [f64],
    /// Constraint matrix.
    pub a: &'p CscMatrix<f64>,
    /// Constraint right-hand side.
    pub b: &'p [f64],
    /// Cones, in row order.
    pub cones: &'p [SupportedConeT<f64>],
}

/// clarabel's settings that gaincert sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClarabelSettings {
    /// Interior-point iteration limit.
    pub max_iter: u32,
    /// Time limit (s).
    pub time_limit_s: f64,
    /// Duality-gap (absolute and relative) and feasibility tolerance.
    pub tolerance: f64,
    /// Fraction of the distance to the cone boundary an interior-point step may go (clarabel:
    /// 0.99).
    pub max_step_fraction: f64,
    /// Print clarabel's iteration log.
    pub verbose: bool,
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

/// clarabel's solver for `prog` with gaincert's settings, before solving; `Err` carries
/// clarabel's reason for rejecting the data. Public so that the same program can be saved
/// (`SolverJSONReadWrite`) and solved again against another LAPACK provider.
pub fn solver(prog: &ConicProgram, s: &ClarabelSettings) -> Result<DefaultSolver<f64>, String> {
    let settings = DefaultSettings::<f64> {
        verbose: s.verbose,
        max_iter: s.max_iter,
        time_limit: s.time_limit_s,
        tol_gap_abs: s.tolerance,
        tol_gap_rel: s.tolerance,
        tol_feas: s.tolerance,
        max_step_fraction: s.max_step_fraction,
        ..DefaultSettings::default()
    };
    DefaultSolver::new(prog.p, prog.q, prog.a, prog.b, prog.cones, settings)
        .map_err(|e| format!("clarabel rejected the problem: {e}"))
}

/// Runs clarabel once; `Err` carries clarabel's reason for rejecting the data.
pub fn solve(prog: &ConicProgram, s: &ClarabelSettings) -> Result<RawSolve, String> {
    let mut solver = solver(prog, s)?;
    solver.solve();
    let r = &solver.solution;
    Ok(RawSolve {
        x: r.x.clone(),
        status: SolveStatus::from_clarabel(r.status),
        obj_primal: r.obj_val,
        obj_dual: r.obj_val_dual,
        iterations: r.iterations,
        solve_time_s: r.solve_time,
        r_prim: r.r_prim,
        r_dual: r.r_dual,
    })
}

//! Convex synthesis of joint stiffness gains for a requested compensator gain (issue 4).
//!
//! With joint compliances w_i = 1/Kp_i the Cartesian sensitivity at trajectory sample k,
//! S_k(w) = J_k diag(w) J_kᵀ = Σ_i w_i j_{k,i} j_{k,i}ᵀ (eq. 14), is linear in w, and so is
//! S_k(W) = J_k W J_kᵀ for a full symmetric compliance W = Kp⁻¹. The small-gain certificate of
//! eq. 19, H0 < inf_k σmin(S_k), with a margin, S_k ⪰ c·I with c = (1 + margin)·H0_req, is
//! therefore a linear matrix inequality, and these are semidefinite programs:
//!
//! - [`Objective::Stiffest`]: minimise t s.t. c·I ⪯ S_k ⪯ t·I at every sample and the gain
//!   bounds — the stiffest gains (smallest worst-case Cartesian compliance) that certify H0_req;
//! - [`Objective::Nominal`]: minimise Σ_i w_i/w_i⁰ (W_ii/w_i⁰ for a full W) — the smallest
//!   relative softening of the current gains;
//! - [`Objective::Target`]: minimise Σ_k ‖S_k − C*‖_F for a requested Cartesian compliance C*
//!   (task frame), under the same certificate constraint.
//!
//! Gain bounds Kp_min,i ≤ Kp_i ≤ Kp_max,i are w_i ∈ [1/Kp_max,i, 1/Kp_min,i]; for a full W they
//! are the Loewner bounds diag(1/Kp_max) ⪯ W ⪯ diag(1/Kp_min), which imply
//! diag(Kp_min) ⪯ Kp ⪯ diag(Kp_max) because inversion reverses the Loewner order.
//!
//! The formulation ([`formulation::build`]) is a pure function of the sample Jacobian columns
//! and the request; [`solve`] runs clarabel (PSD cones through the faer-backed BLAS/LAPACK of
//! `crates/lapack-faer`, or the system LAPACK with the `system-lapack` feature) and maps every
//! solver status to a [`SolveStatus`]. Every optimum is re-checked by an independent eigensolver
//! ([`check`]: cyclic Jacobi on each S_k, nalgebra's symmetric QR on W), because a convention
//! error (the √2 of the PSD-cone vectorisation) still reports `Solved` with a wrong answer.
//!
//! A densely sampled trajectory gives thousands of nearly identical, nearly active LMIs, which
//! make the program degenerate (clarabel then stalls at reduced accuracy) and slow. By default
//! the program is solved over a working set of samples (32 evenly spaced ones and the extreme
//! samples of two guesses); the independent check then evaluates every sample and adds those
//! whose constraint is violated, until none is. Each program is a relaxation of the full one, so
//! the final solution, feasible at every sample, is optimal for the full program
//! ([`SolverOptions::working_set`] = false solves the full program in one go instead).
//!
//! Because S_k(w) is nondecreasing in w in the Loewner order, the largest certifiable H0 within
//! the bounds is attained at the most compliant gains, w = 1/Kp_min: sup σmin = min_k
//! λmin(S_k(1/Kp_min)) (also for a full W, since W ⪯ diag(1/Kp_min) ⇒ S_k(W) ⪯ S_k(1/Kp_min)).
//! [`max_certifiable_h0`] solves it as the SDP max c s.t. S_k(w) ⪰ c·I and checks the SDP
//! against that closed form. An infeasible request reports it.

pub mod check;
pub mod formulation;
pub mod pipeline;
pub mod solve;

#[cfg(test)]
mod tests;

// The Fortran BLAS/LAPACK symbols clarabel's PSD cones call: referencing the crate keeps it
// linked (with `system-lapack` it links liblapack/libblas instead).
use lapack_faer as _;

use crate::kinematics::TaskSpace;
use crate::model::Chain;
use formulation::{GainProblem, Goal, SampleColumns};
use nalgebra::DMatrix;
use std::time::Instant;
use thiserror::Error;

pub use check::EigenCheck;
pub use solve::{SolveStatus, SolverOptions};

/// Which BLAS/LAPACK provider the solver's PSD cones use in this build.
pub const LAPACK_PROVIDER: &str = lapack_faer::PROVIDER;

/// What the optimiser minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// Smallest worst-case Cartesian compliance: minimise t with S_k ⪯ t·I (default).
    Stiffest,
    /// Closest to the current gains: minimise Σ_i w_i / w_i⁰.
    Nominal,
    /// Closest to a requested Cartesian compliance: minimise Σ_k ‖S_k − C*‖_F.
    Target,
}

impl Objective {
    /// Name as used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Objective::Stiffest => "stiffest",
            Objective::Nominal => "nominal",
            Objective::Target => "target",
        }
    }

    /// Unit of the objective value.
    pub fn unit(&self) -> &'static str {
        match self {
            Objective::Stiffest | Objective::Target => "m/N",
            Objective::Nominal => "1",
        }
    }
}

/// Structure of the joint compliance Kp⁻¹.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Structure {
    /// Independent joint gains: Kp⁻¹ = diag(w).
    Diagonal,
    /// A full symmetric positive definite Kp⁻¹ = W (coupled joint stiffness).
    Full,
}

/// A requested Cartesian compliance C* in the task frame (m/N).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetCompliance {
    /// diag(C*), one value per task coordinate.
    Diagonal(Vec<f64>),
    /// The full symmetric C*, row by row.
    Full(Vec<Vec<f64>>),
}

/// What to synthesise.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    /// The compensator gain to certify, H0_req (m/N), > 0.
    pub h0_req_m_per_n: f64,
    /// Relative margin ≥ 0: the certificate requires σmin(S_k) ≥ (1 + margin)·H0_req.
    pub margin: f64,
    /// What to minimise.
    pub objective: Objective,
    /// Diagonal or full compliance.
    pub structure: Structure,
    /// Lower gain bounds per joint, chain order (N·m/rad or N/m), > 0.
    pub kp_min_nm_per_rad: Vec<f64>,
    /// Upper gain bounds per joint (N·m/rad or N/m), finite, ≥ the lower bounds.
    pub kp_max_nm_per_rad: Vec<f64>,
    /// The current compliances w⁰ = 1/Kp⁰ (rad/(N·m)), chain order, > 0: the reference of
    /// [`Objective::Nominal`] and the value kept for joints that cannot influence S.
    pub w0_rad_per_nm: Vec<f64>,
    /// C* for [`Objective::Target`] (required there, rejected otherwise).
    pub target: Option<TargetCompliance>,
    /// Solver settings.
    pub options: SolverOptions,
}

impl Request {
    /// A request with the [`Objective::Stiffest`] objective, diagonal structure and the same
    /// bounds for every joint.
    pub fn stiffest(h0_req_m_per_n: f64, margin: f64, kp_min: f64, kp_max: f64, w0_rad_per_nm: Vec<f64>) -> Self {
        let n = w0_rad_per_nm.len();
        Self {
            h0_req_m_per_n,
            margin,
            objective: Objective::Stiffest,
            structure: Structure::Diagonal,
            kp_min_nm_per_rad: vec![kp_min; n],
            kp_max_nm_per_rad: vec![kp_max; n],
            w0_rad_per_nm,
            target: None,
            options: SolverOptions::default(),
        }
    }

    /// The required lower bound on σmin(S_k): c = (1 + margin)·H0_req (m/N).
    pub fn sigma_required_m_per_n(&self) -> f64 {
        (1.0 + self.margin) * self.h0_req_m_per_n
    }
}

/// The largest H0 certifiable within the gain bounds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MaxCertifiable {
    /// sup over admissible gains of min_k σmin(S_k) (m/N), from the SDP: H0 below it is
    /// certifiable by eq. 19 with zero margin.
    pub sigma_min_m_per_n: f64,
    /// The largest H0 certifiable with the request's margin: σmin / (1 + margin) (m/N).
    pub h0_max_m_per_n: f64,
    /// The closed form min_k λmin(S_k(1/Kp_min)) the SDP is checked against (m/N).
    pub closed_form_sigma_min_m_per_n: f64,
    /// Sample where the closed form is attained.
    pub worst_sample: usize,
    /// Gains achieving it: Kp_min (the most compliant admissible gains).
    pub kp_nm_per_rad: Vec<f64>,
    /// Solver status of the SDP.
    pub status: SolveStatus,
    /// Interior-point iterations (summed over working-set rounds).
    pub iterations: u32,
    /// Programs solved (working-set rounds).
    pub rounds: u32,
    /// Solver time (s, summed over rounds).
    pub solve_time_s: f64,
}

/// The synthesised gains.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Solution {
    /// The objective minimised.
    pub objective: Objective,
    /// Compliance structure.
    pub structure: Structure,
    /// The objective value in [`Objective::unit`]s: t = sup_k σmax(S_k) (stiffest),
    /// Σ w_i/w_i⁰ (nominal), Σ_k ‖S_k − C*‖_F (target).
    pub objective_value: f64,
    /// Joint gains Kp_i (N·m/rad or N/m): 1/w_i, or for a full W the diagonal of Kp = W⁻¹.
    pub kp_nm_per_rad: Vec<f64>,
    /// Joint compliances w_i (rad/(N·m)): the diagonal of W.
    pub compliance_rad_per_nm: Vec<f64>,
    /// Full structure: W = Kp⁻¹ row by row (rad/(N·m)).
    pub w_full_rad_per_nm: Option<Vec<Vec<f64>>>,
    /// Full structure: Kp = W⁻¹ row by row (N·m/rad).
    pub kp_full_nm_per_rad: Option<Vec<Vec<f64>>>,
    /// The required σmin bound c = (1 + margin)·H0_req (m/N).
    pub sigma_required_m_per_n: f64,
    /// Joints whose gain does not influence S along the samples (zero task column), or whose
    /// bounds coincide: their compliance is fixed (w⁰ clamped into the bounds, or the bound).
    pub fixed_joints: Vec<usize>,
    /// Solver status (`Solved` or `AlmostSolved`).
    pub status: SolveStatus,
    /// Interior-point iterations (summed over working-set rounds).
    pub iterations: u32,
    /// Programs solved (working-set rounds, see [`SolverOptions::working_set`]).
    pub rounds: u32,
    /// Samples in the last program (all of them without a working set).
    pub working_samples: usize,
    /// Solver time as clarabel reports it (s, summed over rounds).
    pub solve_time_s: f64,
    /// Formulation + solve + re-check wall time (s).
    pub total_time_s: f64,
    /// |primal − dual objective| in objective units.
    pub duality_gap: f64,
    /// |primal − dual| / max(|primal|, |dual|) of the solver's (scaled) objectives.
    pub duality_gap_relative: f64,
    /// Solver's primal and dual residuals (scaled problem).
    pub residuals: [f64; 2],
    /// The independent re-check at every sample.
    pub min_eig_check: EigenCheck,
    /// The BLAS/LAPACK provider used.
    pub lapack_provider: &'static str,
}

/// Why no gains were synthesised.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum OptimizeError {
    /// No trajectory samples.
    #[error("no trajectory samples to optimise over")]
    NoSamples,
    /// A value is NaN, infinite or out of its range.
    #[error("{field}: expected {expected}, got {value}")]
    InvalidValue {
        /// What the value is (`h0_req_m_per_n`, `kp_min_nm_per_rad[joint1]`, …).
        field: String,
        /// The value given.
        value: f64,
        /// What is expected.
        expected: &'static str,
    },
    /// A list has the wrong length.
    #[error("{field}: expected {expected} values, got {got}")]
    WrongLength {
        /// What the list is.
        field: String,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// Kp_min > Kp_max for a joint.
    #[error("joint `{joint}`: gain bounds crossed, Kp_min = {kp_min} > Kp_max = {kp_max} N·m/rad")]
    BoundsCrossed {
        /// Joint name (or index).
        joint: String,
        /// Lower bound.
        kp_min: f64,
        /// Upper bound.
        kp_max: f64,
    },
    /// The target objective needs C*, or C* was given for another objective, or C* is malformed.
    #[error("target compliance: {0}")]
    Target(String),
    /// No admissible gains certify the request.
    #[error(
        "infeasible: no gains within the bounds certify H0 = {h0_req_m_per_n} m/N with the margin \
         (σmin ≥ {sigma_required_m_per_n} m/N needed); the largest certifiable H0 is {} m/N \
         (σmin ≤ {} m/N, reached at Kp = Kp_min)",
        max.h0_max_m_per_n,
        max.sigma_min_m_per_n
    )]
    Infeasible {
        /// The requested H0 (m/N).
        h0_req_m_per_n: f64,
        /// The σmin bound it needs (m/N).
        sigma_required_m_per_n: f64,
        /// What is achievable.
        max: Box<MaxCertifiable>,
    },
    /// The solver stopped without a solution or infeasibility certificate.
    #[error("solver stopped: {status:?} ({message})")]
    Solver {
        /// Status reported.
        status: SolveStatus,
        /// Context.
        message: String,
    },
    /// The solver reported an optimum that the independent eigen re-check rejects.
    #[error("solver optimum rejected by the independent eigenvalue check: {0}")]
    CheckFailed(String),
}

impl OptimizeError {
    /// Whether the request itself is ill-posed (bad input: exit code 2), as opposed to a valid
    /// request that cannot be met or a solver failure (exit code 1).
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            OptimizeError::NoSamples
                | OptimizeError::InvalidValue { .. }
                | OptimizeError::WrongLength { .. }
                | OptimizeError::BoundsCrossed { .. }
                | OptimizeError::Target(_)
        )
    }
}

/// Joint name for messages.
fn joint_name(names: Option<&[String]>, i: usize) -> String {
    names.and_then(|n| n.get(i)).cloned().unwrap_or_else(|| format!("#{i}"))
}

/// Validated bounds as compliances: (lo, hi) = (1/Kp_max, 1/Kp_min).
fn compliance_bounds(n: usize, r: &Request, names: Option<&[String]>) -> Result<(Vec<f64>, Vec<f64>), OptimizeError> {
    for (field, v) in [
        ("kp_min_nm_per_rad", &r.kp_min_nm_per_rad),
        ("kp_max_nm_per_rad", &r.kp_max_nm_per_rad),
    ] {
        if v.len() != n {
            return Err(OptimizeError::WrongLength {
                field: field.into(),
                expected: n,
                got: v.len(),
            });
        }
    }
    let mut lo = Vec::with_capacity(n);
    let mut hi = Vec::with_capacity(n);
    for i in 0..n {
        let (kmin, kmax) = (r.kp_min_nm_per_rad[i], r.kp_max_nm_per_rad[i]);
        if !(kmin.is_finite() && kmin > 0.0) {
            return Err(OptimizeError::InvalidValue {
                field: format!("kp_min_nm_per_rad[{}]", joint_name(names, i)),
                value: kmin,
                expected: "a finite gain > 0 (Kp_min = 0 leaves the compliance, and the certifiable H0, unbounded)",
            });
        }
        if !(kmax.is_finite() && kmax > 0.0) {
            return Err(OptimizeError::InvalidValue {
                field: format!("kp_max_nm_per_rad[{}]", joint_name(names, i)),
                value: kmax,
                expected: "a finite gain > 0",
            });
        }
        if kmin > kmax {
            return Err(OptimizeError::BoundsCrossed {
                joint: joint_name(names, i),
                kp_min: kmin,
                kp_max: kmax,
            });
        }
        lo.push(1.0 / kmax);
        hi.push(1.0 / kmin);
    }
    Ok((lo, hi))
}

/// Validates everything but the samples; returns the compliance bounds.
fn validate(n: usize, r: &Request, names: Option<&[String]>) -> Result<(Vec<f64>, Vec<f64>), OptimizeError> {
    if !(r.h0_req_m_per_n.is_finite() && r.h0_req_m_per_n > 0.0) {
        return Err(OptimizeError::InvalidValue {
            field: "h0_req_m_per_n".into(),
            value: r.h0_req_m_per_n,
            expected: "a compensator gain H0 > 0 in m/N (H0 = 0 needs no synthesis: every gain certifies it)",
        });
    }
    if !(r.margin.is_finite() && r.margin >= 0.0) {
        return Err(OptimizeError::InvalidValue {
            field: "margin".into(),
            value: r.margin,
            expected: "a finite relative margin ≥ 0",
        });
    }
    if r.w0_rad_per_nm.len() != n {
        return Err(OptimizeError::WrongLength {
            field: "w0_rad_per_nm".into(),
            expected: n,
            got: r.w0_rad_per_nm.len(),
        });
    }
    for (i, &w) in r.w0_rad_per_nm.iter().enumerate() {
        if !(w.is_finite() && w > 0.0) {
            return Err(OptimizeError::InvalidValue {
                field: format!("w0_rad_per_nm[{}]", joint_name(names, i)),
                value: w,
                expected: "a finite compliance 1/Kp > 0",
            });
        }
    }
    match (r.objective, &r.target) {
        (Objective::Target, None) => {
            return Err(OptimizeError::Target(
                "the target objective needs a target compliance C*".into(),
            ));
        }
        (Objective::Stiffest | Objective::Nominal, Some(_)) => {
            return Err(OptimizeError::Target(format!(
                "a target compliance was given but the objective is `{}`",
                r.objective.name()
            )));
        }
        _ => {}
    }
    compliance_bounds(n, r, names)
}

/// C* as an m × m matrix: finite, symmetric, positive semi-definite.
fn target_matrix(t: &TargetCompliance, m: usize) -> Result<DMatrix<f64>, OptimizeError> {
    let c = match t {
        TargetCompliance::Diagonal(d) => {
            if d.len() != m {
                return Err(OptimizeError::Target(format!(
                    "expected {m} diagonal values (the task dimension), got {}",
                    d.len()
                )));
            }
            DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(d))
        }
        TargetCompliance::Full(rows) => {
            if rows.len() != m || rows.iter().any(|r| r.len() != m) {
                return Err(OptimizeError::Target(format!(
                    "expected a {m} × {m} matrix (the task dimension)"
                )));
            }
            DMatrix::from_fn(m, m, |i, j| rows[i][j])
        }
    };
    if c.iter().any(|x| !x.is_finite()) {
        return Err(OptimizeError::Target("expected finite values (m/N)".into()));
    }
    let scale = c.amax();
    if (&c - c.transpose()).amax() > 1e-12 * scale {
        return Err(OptimizeError::Target("expected a symmetric matrix".into()));
    }
    let c = (&c + c.transpose()) * 0.5;
    // A compliance maps forces to displacements along them: no direction may give way backwards.
    let min_eigenvalue = c.symmetric_eigenvalues().min();
    if min_eigenvalue < -1e-12 * scale {
        return Err(OptimizeError::Target(format!(
            "expected a positive semi-definite compliance (every eigenvalue ≥ 0 m/N), got an eigenvalue of {min_eigenvalue:e} m/N"
        )));
    }
    Ok(c)
}

/// Synthesises gains over the trajectory samples `samples_q` (joint positions, chain order),
/// re-checked at every sample by an independent eigensolver (see the module docs).
pub fn optimize(
    chain: &Chain,
    task: &TaskSpace,
    samples_q: &[Vec<f64>],
    request: &Request,
) -> Result<Solution, OptimizeError> {
    let names: Vec<String> = chain.joint_names().iter().map(|s| s.to_string()).collect();
    let cols = SampleColumns::from_configurations(chain, task, samples_q)?;
    optimize_impl(&cols, request, Some(&names))
}

/// Validates a request for `chain` without solving: H0, margin, w⁰, gain bounds (named by
/// joint) and whether the objective and target match. The samples and the target's dimension
/// are checked by [`optimize`].
pub fn validate_request(chain: &Chain, request: &Request) -> Result<(), OptimizeError> {
    let names: Vec<String> = chain.joint_names().iter().map(|s| s.to_string()).collect();
    validate(chain.dof(), request, Some(&names)).map(|_| ())
}

/// [`optimize`] on precomputed task Jacobian columns.
pub fn optimize_columns(cols: &SampleColumns, request: &Request) -> Result<Solution, OptimizeError> {
    optimize_impl(cols, request, None)
}

fn optimize_impl(cols: &SampleColumns, request: &Request, names: Option<&[String]>) -> Result<Solution, OptimizeError> {
    let start = Instant::now();
    let (lo, hi) = validate(cols.dof(), request, names)?;
    let c = request.sigma_required_m_per_n();
    let target = match &request.target {
        Some(t) => Some(target_matrix(t, cols.task_dim())?),
        None => None,
    };
    let goal = match request.objective {
        Objective::Stiffest => Goal::Stiffest,
        Objective::Nominal => Goal::Nominal,
        Objective::Target => Goal::Target(target.unwrap_or_else(|| DMatrix::zeros(0, 0))),
    };
    let spec = GainProblem {
        goal,
        structure: request.structure,
        sigma_req_m_per_n: c,
        w_lo: &lo,
        w_hi: &hi,
        w0: &request.w0_rad_per_nm,
        lmi2_as_soc: request.options.lmi2_as_soc,
    };
    // S_k is Loewner-nondecreasing in w: if the most compliant gains do not certify c, none do.
    // Detect that exactly rather than relying on the solver's infeasibility certificate.
    let (c_max, _, _) = check::min_lambda_min(cols, &diag(&hi));
    let infeasible = |max: MaxCertifiable| OptimizeError::Infeasible {
        h0_req_m_per_n: request.h0_req_m_per_n,
        sigma_required_m_per_n: c,
        max: Box::new(max),
    };
    if c > c_max {
        return Err(infeasible(max_certifiable_impl(cols, request, &lo, &hi)?));
    }
    let prog = solve_program(cols, &spec, &request.options)?;
    let raw = &prog.raw;
    match raw.status {
        SolveStatus::Solved | SolveStatus::AlmostSolved => {}
        SolveStatus::PrimalInfeasible | SolveStatus::AlmostPrimalInfeasible => {
            return Err(infeasible(max_certifiable_impl(cols, request, &lo, &hi)?));
        }
        s => {
            return Err(OptimizeError::Solver {
                status: s,
                message: format!("after {} iterations ({})", prog.iterations, solve::describe(s)),
            });
        }
    }
    let w = &prog.w;
    let chk = check::check(cols, w, &lo, &hi, c, prog.layout.upper_bound(&raw.x));
    if !chk.passed {
        return Err(OptimizeError::CheckFailed(format!(
            "{} (solver: {:?} after {} iterations in {} rounds, residuals {:.1e}/{:.1e}, gap {:.1e})",
            chk.describe(),
            raw.status,
            prog.iterations,
            prog.rounds,
            raw.r_prim,
            raw.r_dual,
            (raw.obj_primal - raw.obj_dual).abs()
        )));
    }
    let n = cols.dof();
    let (kp, w_full, kp_full) = match request.structure {
        Structure::Diagonal => ((0..n).map(|i| 1.0 / w[(i, i)]).collect(), None, None),
        Structure::Full => {
            let inv = w
                .clone()
                .cholesky()
                .ok_or_else(|| OptimizeError::CheckFailed("W is not positive definite".into()))?
                .inverse();
            let rows = |m: &DMatrix<f64>| {
                (0..n)
                    .map(|i| (0..n).map(|j| m[(i, j)]).collect())
                    .collect::<Vec<Vec<f64>>>()
            };
            ((0..n).map(|i| inv[(i, i)]).collect(), Some(rows(w)), Some(rows(&inv)))
        }
    };
    let objective_value = prog.layout.objective(raw.obj_primal);
    let gap_scaled = (raw.obj_primal - raw.obj_dual).abs();
    Ok(Solution {
        objective: request.objective,
        structure: request.structure,
        objective_value,
        kp_nm_per_rad: kp,
        compliance_rad_per_nm: (0..n).map(|i| w[(i, i)]).collect(),
        w_full_rad_per_nm: w_full,
        kp_full_nm_per_rad: kp_full,
        sigma_required_m_per_n: c,
        fixed_joints: prog.layout.fixed_joints(),
        status: raw.status,
        iterations: prog.iterations,
        rounds: prog.rounds,
        working_samples: prog.working,
        solve_time_s: prog.solve_time_s,
        total_time_s: start.elapsed().as_secs_f64(),
        duality_gap: gap_scaled * prog.layout.objective_scale.abs(),
        duality_gap_relative: raw.relative_gap(),
        residuals: [raw.r_prim, raw.r_dual],
        min_eig_check: chk,
        lapack_provider: LAPACK_PROVIDER,
    })
}

/// diag(v) as a matrix.
fn diag(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(v))
}

/// The program over every sample, as solved (possibly through a working set).
struct Program {
    /// Layout of the last program solved.
    layout: formulation::Layout,
    /// Its solution.
    raw: solve::RawSolve,
    /// The compliance found (zero when the last status is not a solution).
    w: DMatrix<f64>,
    /// Interior-point iterations summed over rounds.
    iterations: u32,
    /// Solver time summed over rounds (s).
    solve_time_s: f64,
    /// Programs solved.
    rounds: u32,
    /// Samples in the last program.
    working: usize,
}

/// Samples in the first working set (evenly spaced), plus the extreme samples of two guesses.
const INITIAL_WORKING_SET: usize = 32;
/// A sample outside the working set joins it when its constraint is violated by more than this
/// (relative): below the re-check's tolerance, so the final re-check cannot fail on a sample
/// the loop ignored.
const ADD_TOLERANCE: f64 = 1e-8;
/// Samples added per round (the most violated first).
const ADD_PER_ROUND: usize = 16;
/// Rounds before giving up.
const MAX_ROUNDS: u32 = 60;

/// First working set: evenly spaced samples and the samples with the smallest λmin and largest
/// λmax at the most compliant and the mid-range gains.
fn initial_working_set(cols: &SampleColumns, spec: &GainProblem) -> Vec<usize> {
    let k = cols.samples();
    let mut set: Vec<usize> = (0..INITIAL_WORKING_SET)
        .map(|i| i * (k - 1) / (INITIAL_WORKING_SET - 1))
        .collect();
    let mid: Vec<f64> = spec.w_lo.iter().zip(spec.w_hi).map(|(a, b)| (a * b).sqrt()).collect();
    for w in [diag(spec.w_hi), diag(&mid)] {
        let ext = check::extremes_all(cols, &w);
        let argmin = (0..k).min_by(|&a, &b| ext[a].0.total_cmp(&ext[b].0)).unwrap_or(0);
        let argmax = (0..k).max_by(|&a, &b| ext[a].1.total_cmp(&ext[b].1)).unwrap_or(0);
        set.extend([argmin, argmax]);
    }
    set.sort_unstable();
    set.dedup();
    set
}

/// Solves the program of `spec` over every sample of `cols`.
///
/// With [`SolverOptions::working_set`] (and not for the target objective, whose cost sums over
/// every sample) the program is solved over a working set of samples; the independent check
/// then evaluates every sample at the solution and adds those whose constraint is violated,
/// until none is. Each program is a relaxation of the full one, so the final solution, feasible
/// for every sample, is optimal for the full program. Densely sampled trajectories have many
/// nearly identical, nearly active constraints that make the full program degenerate (clarabel
/// then stalls at reduced accuracy); the working set keeps the few that matter.
///
/// When the solution violates the certificate constraint at a sample of the program itself by
/// more than the check tolerance (the solver's absolute accuracy relative to a small λmin), the
/// program is solved again with c raised by twice the shortfall (at most three times).
fn solve_program(cols: &SampleColumns, spec: &GainProblem, opts: &SolverOptions) -> Result<Program, OptimizeError> {
    let fixed = formulation::fixed_compliances(cols, spec);
    let k = cols.samples();
    let every = !opts.working_set || matches!(spec.goal, Goal::Target(_)) || k <= 2 * INITIAL_WORKING_SET;
    let mut working: Vec<usize> = if every {
        (0..k).collect()
    } else {
        initial_working_set(cols, spec)
    };
    let c = spec.sigma_req_m_per_n;
    let mut c_solve = c;
    let (mut iterations, mut solve_time_s, mut raised) = (0, 0.0, 0);
    for round in 1..=MAX_ROUNDS {
        let sub = if working.len() == k {
            cols.clone()
        } else {
            cols.subset(&working)
        };
        let spec_r = GainProblem {
            sigma_req_m_per_n: c_solve,
            goal: spec.goal.clone(),
            ..*spec
        };
        let prob = formulation::build_with_fixed(&sub, &spec_r, fixed.clone());
        let raw = solve::run(&prob, opts)?;
        iterations += raw.iterations;
        solve_time_s += raw.solve_time_s;
        let done = |layout, raw, w| Program {
            layout,
            raw,
            w,
            iterations,
            solve_time_s,
            rounds: round,
            working: working.len(),
        };
        if !matches!(raw.status, SolveStatus::Solved | SolveStatus::AlmostSolved) {
            if raised > 0
                && matches!(
                    raw.status,
                    SolveStatus::PrimalInfeasible | SolveStatus::AlmostPrimalInfeasible
                )
            {
                return Err(OptimizeError::CheckFailed(format!(
                    "the request is within the solver's accuracy of the largest certifiable value (c raised to {c_solve} m/N)"
                )));
            }
            let zero = DMatrix::zeros(cols.dof(), cols.dof());
            return Ok(done(prob.layout, raw, zero));
        }
        let w = prob.layout.compliance(&raw.x);
        let t = prob.layout.upper_bound(&raw.x);
        let lower = if matches!(spec.goal, Goal::MaxCertifiable) {
            prob.layout.objective(raw.obj_primal)
        } else {
            c
        };
        let ext = check::extremes_all(cols, &w);
        let mut member = vec![false; k];
        working.iter().for_each(|&i| member[i] = true);
        let mut add: Vec<(f64, usize)> = (0..k)
            .filter(|&i| !member[i])
            .filter_map(|i| {
                let (lo, hi) = ext[i];
                let v = (1.0 - lo / lower).max(t.map_or(f64::NEG_INFINITY, |t| hi / t - 1.0));
                (v > ADD_TOLERANCE).then_some((v, i))
            })
            .collect();
        if !add.is_empty() {
            add.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            working.extend(add.iter().take(ADD_PER_ROUND).map(|&(_, i)| i));
            working.sort_unstable();
            continue;
        }
        if !matches!(spec.goal, Goal::MaxCertifiable) {
            let r = ext.iter().map(|e| e.0).fold(f64::INFINITY, f64::min) / c;
            if r < 1.0 - check::CHECK_TOLERANCE && raised < 3 {
                c_solve += 2.0 * (1.0 - r) * c;
                raised += 1;
                continue;
            }
        }
        return Ok(done(prob.layout, raw, w));
    }
    Err(OptimizeError::Solver {
        status: SolveStatus::MaxIterations,
        message: format!("the working set of samples did not settle in {MAX_ROUNDS} rounds"),
    })
}

/// The largest H0 certifiable by eq. 19 within the request's gain bounds (its H0, objective and
/// target are not used; its margin converts σmin into H0).
pub fn max_certifiable_h0(
    chain: &Chain,
    task: &TaskSpace,
    samples_q: &[Vec<f64>],
    request: &Request,
) -> Result<MaxCertifiable, OptimizeError> {
    let names: Vec<String> = chain.joint_names().iter().map(|s| s.to_string()).collect();
    let cols = SampleColumns::from_configurations(chain, task, samples_q)?;
    max_certifiable_columns_impl(&cols, request, Some(&names))
}

/// [`max_certifiable_h0`] on precomputed task Jacobian columns.
pub fn max_certifiable_columns(cols: &SampleColumns, request: &Request) -> Result<MaxCertifiable, OptimizeError> {
    max_certifiable_columns_impl(cols, request, None)
}

fn max_certifiable_columns_impl(
    cols: &SampleColumns,
    request: &Request,
    names: Option<&[String]>,
) -> Result<MaxCertifiable, OptimizeError> {
    // Only the bounds, margin and w⁰ matter here: validate those.
    let probe = Request {
        h0_req_m_per_n: 1.0,
        objective: Objective::Stiffest,
        target: None,
        ..request.clone()
    };
    let (lo, hi) = validate(cols.dof(), &probe, names)?;
    max_certifiable_impl(cols, request, &lo, &hi)
}

fn max_certifiable_impl(
    cols: &SampleColumns,
    request: &Request,
    lo: &[f64],
    hi: &[f64],
) -> Result<MaxCertifiable, OptimizeError> {
    let spec = GainProblem {
        goal: Goal::MaxCertifiable,
        structure: request.structure,
        sigma_req_m_per_n: 0.0,
        w_lo: lo,
        w_hi: hi,
        w0: &request.w0_rad_per_nm,
        lmi2_as_soc: request.options.lmi2_as_soc,
    };
    let prog = solve_program(cols, &spec, &request.options)?;
    let raw = &prog.raw;
    if !matches!(raw.status, SolveStatus::Solved | SolveStatus::AlmostSolved) {
        return Err(OptimizeError::Solver {
            status: raw.status,
            message: format!("largest certifiable H0 ({})", solve::describe(raw.status)),
        });
    }
    let sigma = prog.layout.objective(raw.obj_primal);
    let (closed, worst, lambda_max) = check::min_lambda_min(cols, &diag(hi));
    // The SDP and the closed form are two computations of the same number: the solver's
    // tolerances bound their difference, relative to σmin or, when σmin ≈ 0 (a singular
    // sample), to the scale of S.
    if (sigma - closed).abs() > 1e-6 * closed.abs() + 1e-8 * lambda_max {
        return Err(OptimizeError::CheckFailed(format!(
            "largest certifiable σmin: SDP {sigma} m/N vs closed form min_k λmin(S_k(1/Kp_min)) = {closed} m/N"
        )));
    }
    Ok(MaxCertifiable {
        sigma_min_m_per_n: sigma,
        h0_max_m_per_n: sigma / (1.0 + request.margin),
        closed_form_sigma_min_m_per_n: closed,
        worst_sample: worst,
        kp_nm_per_rad: hi.iter().map(|w| 1.0 / w).collect(),
        status: raw.status,
        iterations: prog.iterations,
        rounds: prog.rounds,
        solve_time_s: prog.solve_time_s,
    })
}

/// Kv rescaled to keep each joint's damping ratio: Kv_i = Kv_i⁰·√(Kp_i / Kp_i⁰).
///
/// With a decoupled joint of inertia I_i, ζ_i = Kv_i / (2√(Kp_i I_i)), so ζ is kept when Kv
/// scales with √Kp. All three slices are in chain order and of equal length (they come from
/// the same chain).
pub fn rescale_kv(kv0: &[f64], kp0: &[f64], kp: &[f64]) -> Vec<f64> {
    assert!(
        kv0.len() == kp0.len() && kp0.len() == kp.len(),
        "gain vectors of one chain have equal lengths"
    );
    kv0.iter()
        .zip(kp0)
        .zip(kp)
        .map(|((kv, k0), k)| kv * (k / k0).sqrt())
        .collect()
}

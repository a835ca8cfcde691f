//! Point metrics of the Cartesian sensitivity at one configuration (eqs. 14, 17–19 of Part II).
//!
//! S(θ) = J Kp⁻¹ Jᵀ (eq. 14) with J the task Jacobian (m×n). S is symmetric positive
//! semidefinite; its singular values are its eigenvalues. V = S⁻¹ = J⁻ᵀ Kp J⁻¹ (for square J)
//! is the Cartesian stiffness; σmax(V) = 1/σmin(S) (eq. 18). The paper prints V = Jᵀ Kp J⁻¹ in
//! eqs. (16)–(17): that matrix is not the inverse of S (S·Jᵀ Kp J⁻¹ = J Kp⁻¹ Jᵀ Jᵀ Kp J⁻¹ ≠ I in
//! general) and is dimensionally inconsistent (it maps m to N·m/m² rather than N/m when J mixes
//! units), so gaincert implements the true inverse.

use crate::kinematics::{Jacobian, TaskSpace, jacobian};
use crate::linalg::{sym_det, sym_extremes};
use crate::model::{Chain, MAX_JOINTS};
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

/// Metrics at one configuration.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct PointMetrics {
    /// σmin(S) (m/N).
    pub sigma_min_s: f64,
    /// σmax(S) (m/N).
    pub sigma_max_s: f64,
    /// σmin of the task Jacobian (m/rad).
    pub sigma_min_j: f64,
    /// Manipulability √det(J Jᵀ) of the task Jacobian.
    pub manipulability: f64,
    /// ‖S⁻¹ N‖₂ for the compensator directions N (N/m): the structured loop gain per unit H0.
    /// Infinite where S is singular.
    pub structured_gain_n_per_m: f64,
    /// World tip position (m).
    pub world_tip_m: [f64; 3],
}

/// What the point evaluation needs besides q: the task, the joint compliances and the
/// compensator-direction projector, fixed for a whole analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct SensitivityProblem {
    /// Task rows.
    pub task: TaskSpace,
    /// Joint compliances w_i = 1/Kp_i (rad/(N·m)), chain order: Kp⁻¹ = diag(w).
    pub compliance: Vec<f64>,
    /// Orthonormal compensator directions in task coordinates (each of length task.dim()).
    pub directions: Vec<Vec<f64>>,
}

impl SensitivityProblem {
    /// The projector N Nᵀ onto the compensator directions, as an M×M matrix.
    pub fn projector<const M: usize>(&self) -> SMatrix<f64, M, M> {
        let mut p = SMatrix::<f64, M, M>::zeros();
        for d in &self.directions {
            let v = SVector::<f64, M>::from_iterator(d.iter().copied());
            p += v * v.transpose();
        }
        p
    }
}

/// S = J diag(w) Jᵀ (eq. 14) from a computed Jacobian.
#[inline]
pub fn sensitivity<const M: usize>(task: &TaskSpace, w: &[f64], jac: &Jacobian) -> SMatrix<f64, M, M> {
    let mut s = SMatrix::<f64, M, M>::zeros();
    for i in 0..jac.n {
        let c = task.column::<M>(&jac.lin[i], &jac.ang[i]);
        s += (c * c.transpose()) * w[i];
    }
    s
}

/// J Jᵀ of the task Jacobian.
#[inline]
pub fn jjt<const M: usize>(task: &TaskSpace, jac: &Jacobian) -> SMatrix<f64, M, M> {
    let mut s = SMatrix::<f64, M, M>::zeros();
    for i in 0..jac.n {
        let c = task.column::<M>(&jac.lin[i], &jac.ang[i]);
        s += c * c.transpose();
    }
    s
}

/// All point metrics at `q`; `jac` is scratch space. Allocation-free.
#[inline]
pub fn evaluate<const M: usize>(
    chain: &Chain,
    prob: &SensitivityProblem,
    projector: &SMatrix<f64, M, M>,
    q: &[f64],
    jac: &mut Jacobian,
) -> PointMetrics {
    jacobian(chain, q, jac);
    metrics_from_jacobian::<M>(prob, projector, jac)
}

/// Point metrics from an already computed Jacobian.
#[inline]
pub fn metrics_from_jacobian<const M: usize>(
    prob: &SensitivityProblem,
    projector: &SMatrix<f64, M, M>,
    jac: &Jacobian,
) -> PointMetrics {
    // S = J W Jᵀ and J Jᵀ from the same task columns, in one pass.
    let mut s = SMatrix::<f64, M, M>::zeros();
    let mut g = SMatrix::<f64, M, M>::zeros();
    for i in 0..jac.n {
        let c = prob.task.column::<M>(&jac.lin[i], &jac.ang[i]);
        let cc = c * c.transpose();
        s += cc * prob.compliance[i];
        g += cc;
    }
    let (lo, hi) = sym_extremes(&s);
    let (glo, _) = sym_extremes(&g);
    let structured = if prob.directions.is_empty() {
        0.0
    } else {
        structured_gain(&s, projector)
    };
    PointMetrics {
        sigma_min_s: lo.max(0.0),
        sigma_max_s: hi,
        sigma_min_j: glo.max(0.0).sqrt(),
        manipulability: sym_det(&g).sqrt(),
        structured_gain_n_per_m: structured,
        world_tip_m: [jac.world_tip_m.x, jac.world_tip_m.y, jac.world_tip_m.z],
    }
}

/// The point metrics at `count` configurations, in parallel and in order (the same result for
/// any thread count); `config(k, q)` writes configuration `k` into `q` (length `chain.dof()`).
pub fn metrics_at(
    chain: &Chain,
    prob: &SensitivityProblem,
    count: usize,
    config: impl Fn(usize, &mut [f64]) + Sync,
) -> Vec<PointMetrics> {
    evaluate_each(chain, prob, count, config, |_, m| m)
}

/// As [`metrics_at`], keeping `keep(jacobian, metrics)` of each configuration.
pub fn evaluate_each<T: Send>(
    chain: &Chain,
    prob: &SensitivityProblem,
    count: usize,
    config: impl Fn(usize, &mut [f64]) + Sync,
    keep: impl Fn(&Jacobian, PointMetrics) -> T + Sync,
) -> Vec<T> {
    let n = chain.dof();
    crate::with_task_dim!(prob.task, M => {
        let proj = prob.projector::<M>();
        (0..count)
            .into_par_iter()
            .map_init(
                || (Jacobian::default(), [0.0; MAX_JOINTS]),
                |(jac, q), k| {
                    config(k, &mut q[..n]);
                    let m = evaluate::<M>(chain, prob, &proj, &q[..n], jac);
                    keep(jac, m)
                },
            )
            .collect()
    })
}

/// ‖S⁻¹ N‖₂ = √λmax(P S⁻² P) with P = N Nᵀ (N orthonormal, so ‖S⁻¹N‖ = ‖S⁻¹P‖).
#[inline]
pub fn structured_gain<const M: usize>(s: &SMatrix<f64, M, M>, projector: &SMatrix<f64, M, M>) -> f64 {
    match crate::linalg::spd_solve(s, projector) {
        None => f64::INFINITY,
        Some(x) => {
            // x = S⁻¹ P
            let (_, hi) = sym_extremes(&(x.transpose() * x));
            hi.max(0.0).sqrt()
        }
    }
}

/// V = S⁻¹ (= J⁻ᵀ Kp J⁻¹ for a square task Jacobian), the Cartesian stiffness of eq. (18).
pub fn stiffness_v<const M: usize>(s: &SMatrix<f64, M, M>) -> Option<SMatrix<f64, M, M>> {
    crate::linalg::spd_solve(s, &SMatrix::identity())
}

/// Calls `$body` with a const `M` equal to the task dimension.
#[macro_export]
#[doc(hidden)]
macro_rules! with_task_dim {
    ($task:expr, $m:ident => $body:expr) => {
        match $task.dim() {
            2 => {
                const $m: usize = 2;
                $body
            }
            3 => {
                const $m: usize = 3;
                $body
            }
            _ => {
                const $m: usize = 6;
                $body
            }
        }
    };
}

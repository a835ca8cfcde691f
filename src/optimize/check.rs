//! Independent re-check of an optimum: eigenvalues of every S_k(W) by cyclic Jacobi rotations
//! ([`crate::linalg::jacobi_eigenvalues`]) — neither clarabel's closed forms nor the
//! faer/LAPACK routines it calls — and the Loewner bounds of a full W by nalgebra's symmetric QR.

use super::formulation::SampleColumns;
use crate::linalg::jacobi_eigenvalues;
use nalgebra::{DMatrix, SMatrix};

/// Relative tolerance of the re-check: λmin(S_k) ≥ c·(1 − 1e-7), λmax(S_k) ≤ t·(1 + 1e-7), and
/// the compliance bounds within 1e-7 relative. The solver's feasibility tolerance is 1e-8 on
/// the scaled problem, so a correct optimum passes with a factor ~10 to spare.
pub const CHECK_TOLERANCE: f64 = 1e-7;

/// Result of the re-check.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EigenCheck {
    /// min_k λmin(S_k) (m/N).
    pub min_lambda_min_m_per_n: f64,
    /// The sample attaining it.
    pub worst_sample: usize,
    /// max_k λmax(S_k) (m/N).
    pub max_lambda_max_m_per_n: f64,
    /// min_k λmin(S_k) / c: ≥ 1 − [`CHECK_TOLERANCE`] to pass.
    pub min_ratio: f64,
    /// Stiffest objective: max_k λmax(S_k) / t, ≤ 1 + [`CHECK_TOLERANCE`] to pass.
    pub upper_ratio: Option<f64>,
    /// Largest violation of the compliance bounds relative to the upper bound (≤ 0 inside).
    pub bounds_violation: f64,
    /// Whether every condition holds.
    pub passed: bool,
}

impl EigenCheck {
    /// One line for messages.
    pub fn describe(&self) -> String {
        format!(
            "min_k λmin(S_k)/c = {:.9} at sample {}, max_k λmax(S_k)/t = {}, bound violation {:.3e} (tolerance {:e})",
            self.min_ratio,
            self.worst_sample,
            self.upper_ratio.map_or("-".to_string(), |r| format!("{r:.9}")),
            self.bounds_violation,
            CHECK_TOLERANCE
        )
    }
}

/// (λmin, λmax) of S_k(W) for a const task dimension M (allocation-free).
fn extremes<const M: usize>(cols: &SampleColumns, k: usize, w: &DMatrix<f64>) -> (f64, f64) {
    let n = cols.dof();
    let mut s = SMatrix::<f64, M, M>::zeros();
    for i in 0..n {
        for j in 0..n {
            let wij = w[(i, j)];
            if wij == 0.0 {
                continue;
            }
            let (a, b) = (cols.column(k, i), cols.column(k, j));
            for r in 0..M {
                for c in 0..M {
                    s[(r, c)] += a[r] * wij * b[c];
                }
            }
        }
    }
    let e = jacobi_eigenvalues(&s);
    (e.min(), e.max())
}

/// (λmin, λmax) of S_k(W) at every sample.
pub fn extremes_all(cols: &SampleColumns, w: &DMatrix<f64>) -> Vec<(f64, f64)> {
    fn run<const M: usize>(cols: &SampleColumns, w: &DMatrix<f64>) -> Vec<(f64, f64)> {
        (0..cols.samples()).map(|k| extremes::<M>(cols, k, w)).collect()
    }
    match cols.task_dim() {
        1 => run::<1>(cols, w),
        2 => run::<2>(cols, w),
        3 => run::<3>(cols, w),
        4 => run::<4>(cols, w),
        5 => run::<5>(cols, w),
        _ => run::<6>(cols, w), // SampleColumns guarantees m ≤ 6
    }
}

/// (min_k λmin(S_k(W)), its sample, max_k λmax(S_k(W))).
pub fn min_lambda_min(cols: &SampleColumns, w: &DMatrix<f64>) -> (f64, usize, f64) {
    fn run<const M: usize>(cols: &SampleColumns, w: &DMatrix<f64>) -> (f64, usize, f64) {
        let mut best = (f64::INFINITY, 0, f64::NEG_INFINITY);
        for k in 0..cols.samples() {
            let (lo, hi) = extremes::<M>(cols, k, w);
            if lo < best.0 {
                best.0 = lo;
                best.1 = k;
            }
            best.2 = best.2.max(hi);
        }
        best
    }
    match cols.task_dim() {
        1 => run::<1>(cols, w),
        2 => run::<2>(cols, w),
        3 => run::<3>(cols, w),
        4 => run::<4>(cols, w),
        5 => run::<5>(cols, w),
        _ => run::<6>(cols, w), // SampleColumns guarantees m ≤ 6
    }
}

/// Re-checks W against c, the optional t and the compliance bounds.
pub fn check(cols: &SampleColumns, w: &DMatrix<f64>, w_lo: &[f64], w_hi: &[f64], c: f64, t: Option<f64>) -> EigenCheck {
    let (lmin, worst, lmax) = min_lambda_min(cols, w);
    let n = cols.dof();
    let scale = w_hi.iter().copied().fold(0.0, f64::max);
    let diag_lo = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(w_lo));
    let diag_hi = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(w_hi));
    let offdiag = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .any(|(i, j)| i != j && w[(i, j)] != 0.0);
    let violation = if offdiag {
        let low = (w - &diag_lo).symmetric_eigenvalues().min();
        let high = (&diag_hi - w).symmetric_eigenvalues().min();
        -(low.min(high)) / scale
    } else {
        (0..n)
            .map(|i| (w_lo[i] - w[(i, i)]).max(w[(i, i)] - w_hi[i]))
            .fold(f64::NEG_INFINITY, f64::max)
            / scale
    };
    let min_ratio = lmin / c;
    let upper_ratio = t.map(|t| lmax / t);
    let passed = min_ratio >= 1.0 - CHECK_TOLERANCE
        && upper_ratio.is_none_or(|r| r <= 1.0 + CHECK_TOLERANCE)
        && violation <= CHECK_TOLERANCE
        && min_ratio.is_finite();
    EigenCheck {
        min_lambda_min_m_per_n: lmin,
        worst_sample: worst,
        max_lambda_max_m_per_n: lmax,
        min_ratio,
        upper_ratio,
        bounds_violation: violation,
        passed,
    }
}

//! Small dense linear algebra on fixed-size matrices, without allocation: the kernels the
//! simulator and the sensitivity analysis run per sample or per RK4 stage.
//!
//! One decomposition per file:
//! - [`cholesky`]: L Lᵀ of the joint-space inertia and the task-space sensitivity
//!   ([`SquareBuf`], reciprocal pivots for the solves) and of an `SMatrix` ([`spd_solve`]);
//! - [`ldl`]: the square-root-free L D Lᵀ of M(θ) at every RK4 stage;
//! - [`symmetric_eigen`]: extreme eigenvalues of symmetric matrices (closed forms for 2×2 and
//!   3×3, cyclic Jacobi otherwise) and the determinant of a positive semidefinite one.
//!
//! They are hand-written rather than nalgebra's or faer's because every caller's results are
//! fixed to the bit (the byte-identical outputs of the CLI): nalgebra's Cholesky solves and
//! symmetric eigensolver evaluate in a different order, and the hot kernels (the LDLᵀ with fused
//! multiply-adds, the closed forms) are written for their compile-time sizes.

pub mod cholesky;
pub mod ldl;
pub mod square;
pub mod symmetric_eigen;

pub use cholesky::{cholesky_forward, cholesky_in_place, cholesky_solve, spd_solve};
pub use ldl::{SmallSym, ldl_n, ldl_solve_n};
pub use square::SquareBuf;
pub use symmetric_eigen::{jacobi_eigenvalues, sym_det, sym_extremes, sym2, sym3};

/// The matrix was not (numerically) symmetric positive definite: a pivot was ≤ 0 or not finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NotPositiveDefinite;

//! Small dense linear algebra on fixed-size matrices, without allocation: the kernels the
//! simulator and the sensitivity analysis run per sample or per RK4 stage.
//!
//! One decomposition per file (and [`conic`], the conic programs handed to clarabel):
//! - [`cholesky`]: L Lᵀ of the joint-space inertia and the task-space sensitivity
//!   ([`SquareBuf`], reciprocal pivots for the solves) and of an `SMatrix` ([`spd_solve`]);
//! - [`ldl`]: the square-root-free L D Lᵀ of M(θ) at every RK4 stage;
//! - [`symmetric_eigen`]: extreme eigenvalues of symmetric matrices (closed forms for 2×2 and
//!   3×3, cyclic Jacobi otherwise) and the determinant of a positive semidefinite one.
//!
//! The factorisations of M(θ) stay hand-written where `benches/linalg.rs` shows they pay or cost
//! little: L D Lᵀ with fused multiply-adds at its compile-time size is 3.5× faster than nalgebra's
//! Cholesky solve on the 2-joint arm and 14 % slower on 7 joints (one factorisation per RK4 stage,
//! a small part of it); the Cholesky on runtime-sized storage ([`SquareBuf`], once per controller
//! sample) is 10 % faster on 7 joints and 2× slower on 2. Replacing them would move the last bits
//! of every simulation for no measurable gain. The 2×2 and 3×3 eigenvalue closed forms are 10× and
//! 5× faster than nalgebra's solver. Above 3×3 (the full 6-row task) the cyclic Jacobi method is
//! 2.4× slower than nalgebra's tridiagonal QR but is kept: on a positive definite matrix it can
//! find the small eigenvalues to high relative accuracy where QR cannot (Demmel & Veselić, 1992),
//! and σmin(S) near a singularity is the number the certificates rest on; the two differ there by
//! up to 4e-9 relative (20 000 random Panda configurations, full task). It is also the optimiser's
//! re-check, apart from clarabel and the LAPACK routines it calls.

pub mod cholesky;
pub mod conic;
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

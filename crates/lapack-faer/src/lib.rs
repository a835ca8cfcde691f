//! The Fortran-ABI BLAS/LAPACK routines that clarabel 0.11's PSD cones call, backed by faer.
//!
//! clarabel reaches dense linear algebra only through the `blas`/`lapack` crates, which declare
//! the Fortran symbols and leave the provider to the final link. For `f64` it references exactly
//! `dgemm_ dsyrk_ dsyr2k_ dpotrf_ dpotrs_ dsyevr_ dgesdd_ dgesvd_` (`dgemv_`, `dsymv_` and
//! `dgesv_` are declared by its traits but never called on `f64`). This crate defines those
//! eight symbols with `#[unsafe(no_mangle)] extern "C"` on top of faer (matmul, Cholesky,
//! self-adjoint eigendecomposition, SVD), so that the project builds with cargo alone.
//!
//! Only the argument patterns clarabel 0.11 uses are implemented (read from
//! `src/algebra/dense/blas/*.rs` and their call sites in the PSD cone and the chordal PSD
//! completion); every other pattern is rejected loudly:
//!
//! | routine  | implemented flags                          | clarabel call site                       |
//! |----------|--------------------------------------------|------------------------------------------|
//! | `dgemm_` | TRANSA, TRANSB ∈ {N, T}                    | `mul` (scaling, W·x products, SVD solve) |
//! | `dsyrk_` | UPLO = U, TRANS = N                        | R·Rᵀ in `update_scaling`                 |
//! | `dsyr2k_`| UPLO = U, TRANS = N                        | Jordan product `circ_op`                 |
//! | `dpotrf_`| UPLO = L                                   | Cholesky of the cone's S and Z (n ≥ 4)   |
//! | `dpotrs_`| UPLO = L                                   | chordal PSD completion                   |
//! | `dsyevr_`| JOBZ ∈ {N, V}, RANGE = A, UPLO = U         | margins and step lengths (n ≥ 4)         |
//! | `dgesdd_`| JOBZ = S                                   | SVD of L₂ᵀL₁ in `update_scaling` (n ≥ 4) |
//! | `dgesvd_`| JOBU = S, JOBVT = S                        | QR-SVD alternative (not selected by default) |
//!
//! Dimensions and leading dimensions are general (any valid values), workspace queries
//! (`LWORK = -1`) return LAPACK's documented minimum sizes, and the semantics follow reference
//! BLAS/LAPACK: `beta = 0` never reads C, triangular routines never touch the other triangle,
//! `dpotrf_` reports the order of the first non-positive leading minor in INFO, eigenvalues are
//! ascending and singular values descending. The LAPACK routines answer an illegal or
//! unimplemented argument with INFO = −(argument number) and a message on stderr; the BLAS
//! routines have no INFO, so, like reference XERBLA, they print the message and abort.
//!
//! Products with every dimension ≤ 16 (the PSD cones of gain synthesis are 2 × 2 to 7 × 7)
//! use a direct dot-product loop instead of faer's matmul, whose dispatch overhead dominates at
//! that size (a 1 000-sample Panda problem ran 2.4× slower through faer than through reference
//! BLAS). Every computation is sequential (`Par::Seq`): results do not depend on the thread
//! count.
//!
//! With the `system` feature the crate defines nothing and links the system's `liblapack` and
//! `libblas` instead (Debian: `liblapack-dev libblas-dev`); the tests of this crate run
//! unchanged against either provider.
#![warn(missing_docs)]

/// Which BLAS/LAPACK provider this build links.
pub const PROVIDER: &str = if cfg!(feature = "system") {
    "system liblapack/libblas"
} else {
    "lapack-faer (faer 0.24)"
};

#[cfg(feature = "system")]
#[link(name = "lapack")]
#[link(name = "blas")]
unsafe extern "C" {}

#[cfg(not(feature = "system"))]
mod provider;
#[cfg(not(feature = "system"))]
pub use provider::{dgemm_, dgesdd_, dgesvd_, dpotrf_, dpotrs_, dsyevr_, dsyr2k_, dsyrk_};

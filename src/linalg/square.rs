//! A small square matrix in a fixed buffer: M(θ) and the task-space matrices of the simulator.

use crate::model::MAX_JOINTS;

/// A square matrix of dimension `n ≤ MAX_JOINTS` in a fixed buffer (row-major, entries beyond
/// `n` unused).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SquareBuf {
    /// Dimension in use.
    pub n: usize,
    /// Entries `a[i][j]`, `i, j < n`.
    pub a: [[f64; MAX_JOINTS]; MAX_JOINTS],
    /// After [`super::cholesky_in_place`]: 1 / L_jj (the solves multiply instead of dividing).
    pub inv_diag: [f64; MAX_JOINTS],
}

impl SquareBuf {
    /// An `n×n` zero matrix.
    pub fn zeros(n: usize) -> Self {
        debug_assert!(n <= MAX_JOINTS);
        Self {
            n,
            a: [[0.0; MAX_JOINTS]; MAX_JOINTS],
            inv_diag: [0.0; MAX_JOINTS],
        }
    }

    /// y = A x (first `n` entries).
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        for i in 0..self.n {
            let mut s = 0.0;
            for j in 0..self.n {
                s += self.a[i][j] * x[j];
            }
            y[i] = s;
        }
    }

    /// Quadratic form xᵀ A x.
    pub fn quad(&self, x: &[f64]) -> f64 {
        let mut s = 0.0;
        for i in 0..self.n {
            for j in 0..self.n {
                s += x[i] * self.a[i][j] * x[j];
            }
        }
        s
    }
}

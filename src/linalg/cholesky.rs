//! Cholesky factorisation A = L Lᵀ of small symmetric positive definite matrices, in place.
//!
//! Two forms, each with the rounding its callers' results are fixed to:
//! - on a [`SquareBuf`] ([`cholesky_in_place`], [`cholesky_solve`], [`cholesky_forward`]): the
//!   joint-space inertia M(θ) and the task-space sensitivity of the simulator; the factor keeps
//!   the reciprocal pivots so that every solve multiplies instead of dividing;
//! - on an `SMatrix` ([`spd_solve`]): the sensitivity S of the certificate's metrics, dividing by
//!   the pivots and rejecting pivots that are negligible against the diagonal (a singular S).
//!
//! nalgebra's Cholesky solves divide by the pivots and form each back-substitution row as a dot
//! product before subtracting it, which rounds differently from both.

use super::{NotPositiveDefinite, SquareBuf};
use nalgebra::SMatrix;

/// Cholesky factorisation A = L Lᵀ in place: on success the lower triangle of `a` holds L
/// (the strict upper triangle is left untouched and must be ignored) and `a.inv_diag` holds
/// 1 / L_jj.
pub fn cholesky_in_place(a: &mut SquareBuf) -> Result<(), NotPositiveDefinite> {
    let n = a.n;
    for j in 0..n {
        let mut d = a.a[j][j];
        for k in 0..j {
            d -= a.a[j][k] * a.a[j][k];
        }
        // Also rejects NaN and ±∞ (both comparisons are false for NaN).
        if !(d > 0.0 && d < f64::INFINITY) {
            return Err(NotPositiveDefinite);
        }
        let l = d.sqrt();
        a.a[j][j] = l;
        let inv = 1.0 / l;
        a.inv_diag[j] = inv;
        for i in (j + 1)..n {
            let mut s = a.a[i][j];
            for k in 0..j {
                s -= a.a[i][k] * a.a[j][k];
            }
            a.a[i][j] = s * inv;
        }
    }
    Ok(())
}

/// Solves L Lᵀ x = b in place (`b` becomes x, first `l.n` entries), with L from
/// [`cholesky_in_place`].
pub fn cholesky_solve(l: &SquareBuf, b: &mut [f64]) {
    cholesky_forward(l, b);
    for i in (0..l.n).rev() {
        let mut s = b[i];
        for k in (i + 1)..l.n {
            s -= l.a[k][i] * b[k];
        }
        b[i] = s * l.inv_diag[i];
    }
}

/// Solves L y = b in place (forward substitution only): ‖y‖² = bᵀ A⁻¹ b.
pub fn cholesky_forward(l: &SquareBuf, b: &mut [f64]) {
    for i in 0..l.n {
        let mut s = b[i];
        for k in 0..i {
            s -= l.a[i][k] * b[k];
        }
        b[i] = s * l.inv_diag[i];
    }
}

/// Solves S X = B for symmetric positive definite S by Cholesky; `None` when S is not
/// numerically positive definite (a pivot ≤ 1e-14 of the largest diagonal entry: a singular
/// sensitivity).
pub fn spd_solve<const M: usize>(s: &SMatrix<f64, M, M>, b: &SMatrix<f64, M, M>) -> Option<SMatrix<f64, M, M>> {
    let mut l = SMatrix::<f64, M, M>::zeros();
    let scale = (0..M).map(|i| s[(i, i)].abs()).fold(0.0, f64::max);
    for j in 0..M {
        let mut d = s[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d <= 1e-14 * scale || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        for i in j + 1..M {
            let mut v = s[(i, j)];
            for k in 0..j {
                v -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = v / d;
        }
    }
    let mut x = *b;
    for c in 0..M {
        for i in 0..M {
            let mut v = x[(i, c)];
            for k in 0..i {
                v -= l[(i, k)] * x[(k, c)];
            }
            x[(i, c)] = v / l[(i, i)];
        }
        for i in (0..M).rev() {
            let mut v = x[(i, c)];
            for k in i + 1..M {
                v -= l[(k, i)] * x[(k, c)];
            }
            x[(i, c)] = v / l[(i, i)];
        }
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::MAX_JOINTS;
    use proptest::prelude::*;

    #[test]
    fn cholesky_solves_a_known_spd_system() {
        // A = B Bᵀ + I for a fixed B: SPD; check A x = b by multiplying back.
        let n = 5;
        let mut a = SquareBuf::zeros(n);
        for i in 0..n {
            for j in 0..n {
                let mut s = if i == j { 1.0 } else { 0.0 };
                for k in 0..n {
                    let bik = ((i * 7 + k * 3) % 5) as f64 - 2.0;
                    let bjk = ((j * 7 + k * 3) % 5) as f64 - 2.0;
                    s += bik * bjk;
                }
                a.a[i][j] = s;
            }
        }
        let b = [1.0, -2.0, 0.5, 3.0, -1.0];
        let mut x = b;
        let mut l = a;
        cholesky_in_place(&mut l).unwrap();
        cholesky_solve(&l, &mut x);
        let mut ax = [0.0; 5];
        a.mul_vec(&x, &mut ax);
        for i in 0..n {
            assert!((ax[i] - b[i]).abs() < 1e-12, "{ax:?}");
        }
        let mut y = b;
        cholesky_forward(&l, &mut y);
        let q: f64 = y.iter().map(|v| v * v).sum();
        assert!((q - b.iter().zip(&x).map(|(u, v)| u * v).sum::<f64>()).abs() < 1e-12);
    }

    #[test]
    fn cholesky_rejects_indefinite_and_nan() {
        let mut a = SquareBuf::zeros(2);
        a.a = [[0.0; MAX_JOINTS]; MAX_JOINTS];
        a.a[0][0] = 1.0;
        a.a[0][1] = 2.0;
        a.a[1][0] = 2.0;
        a.a[1][1] = 1.0;
        assert_eq!(cholesky_in_place(&mut a.clone()), Err(NotPositiveDefinite));
        a.a[1][1] = f64::NAN;
        assert_eq!(cholesky_in_place(&mut a), Err(NotPositiveDefinite));
    }

    fn random_spd<const M: usize>(vals: &[f64]) -> SMatrix<f64, M, M> {
        let a = SMatrix::<f64, M, M>::from_iterator(vals.iter().copied().cycle().take(M * M));
        a * a.transpose()
    }

    proptest! {
        #[test]
        fn spd_solve_inverts(v in proptest::collection::vec(-3.0f64..3.0, 9)) {
            let s = random_spd::<3>(&v) + SMatrix::<f64, 3, 3>::identity() * 0.1;
            let b = SMatrix::<f64, 3, 3>::from_iterator(v.iter().copied());
            let x = spd_solve(&s, &b).unwrap();
            prop_assert!((s * x - b).norm() <= 1e-10 * b.norm().max(1.0) * s.norm());
        }
    }
}

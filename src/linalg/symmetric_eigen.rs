//! Eigenvalues of small symmetric matrices: closed forms for 2×2 and 3×3 (the hot path of
//! planar and translational tasks), the cyclic Jacobi method for larger fixed sizes.
//!
//! S = J Kp⁻¹ Jᵀ is symmetric positive semidefinite, so its singular values are its
//! eigenvalues; the extremes are returned as (λmin, λmax). nalgebra's symmetric eigensolver
//! (tridiagonalisation and implicit QR) serves only as the independent reference of the tests:
//! the certificate's numbers are fixed to the rounding of these forms.

use nalgebra::{SMatrix, SVector};

/// (λmin, λmax) of a symmetric 2×2 matrix [[a, b], [b, c]] in closed form.
///
/// λmax = m + √(((a−c)/2)² + b²) with m = (a+c)/2; λmin = det/λmax, which avoids the
/// cancellation of m − √(…) when the matrix is nearly singular.
#[inline]
pub fn sym2(a: f64, b: f64, c: f64) -> (f64, f64) {
    let m = 0.5 * (a + c);
    let d = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let hi = m + d;
    let lo = if hi > 0.0 { (a * c - b * b) / hi } else { m - d };
    (lo.min(hi), hi)
}

/// (λmin, λmax) of a symmetric 3×3 matrix in closed form (trigonometric solution of the
/// characteristic cubic, Smith 1961).
#[inline]
pub fn sym3(s: &SMatrix<f64, 3, 3>) -> (f64, f64) {
    let p1 = s[(0, 1)] * s[(0, 1)] + s[(0, 2)] * s[(0, 2)] + s[(1, 2)] * s[(1, 2)];
    let q = (s[(0, 0)] + s[(1, 1)] + s[(2, 2)]) / 3.0;
    let (d0, d1, d2) = (s[(0, 0)] - q, s[(1, 1)] - q, s[(2, 2)] - q);
    let p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1;
    if p2 <= f64::MIN_POSITIVE {
        return (q, q); // a multiple of the identity
    }
    let p = (p2 / 6.0).sqrt();
    // det((S − qI)/p) / 2
    let (b00, b11, b22) = (d0 / p, d1 / p, d2 / p);
    let (b01, b02, b12) = (s[(0, 1)] / p, s[(0, 2)] / p, s[(1, 2)] / p);
    let det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02);
    let r = (0.5 * det).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let hi = q + 2.0 * p * phi.cos();
    let lo = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    (lo, hi)
}

/// (λmin, λmax) of a symmetric M×M matrix: closed forms for M = 1, 2, 3, cyclic Jacobi
/// otherwise.
#[inline]
pub fn sym_extremes<const M: usize>(s: &SMatrix<f64, M, M>) -> (f64, f64) {
    match M {
        1 => (s[(0, 0)], s[(0, 0)]),
        2 => sym2(s[(0, 0)], s[(0, 1)], s[(1, 1)]),
        3 => {
            let s3 = s.fixed_view::<3, 3>(0, 0).into_owned();
            sym3(&s3)
        }
        _ => jacobi_extremes::<M>(s),
    }
}

/// (λmin, λmax) by cyclic Jacobi rotations (any size).
fn jacobi_extremes<const M: usize>(s: &SMatrix<f64, M, M>) -> (f64, f64) {
    let e = jacobi_eigenvalues(s);
    (e.min(), e.max())
}

/// All eigenvalues of a symmetric matrix by the cyclic Jacobi method (quadratically convergent;
/// stops when the off-diagonal mass is below 1e-30 of the total, or after 50 sweeps).
pub fn jacobi_eigenvalues<const M: usize>(s: &SMatrix<f64, M, M>) -> SVector<f64, M> {
    let mut a = *s;
    let total: f64 = a.iter().map(|x| x * x).sum();
    for _ in 0..50 {
        let mut off = 0.0;
        for p in 0..M {
            for q in p + 1..M {
                off += a[(p, q)] * a[(p, q)];
            }
        }
        if off <= 1e-30 * total || off == 0.0 {
            break;
        }
        for p in 0..M {
            for q in p + 1..M {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                // Rotation that zeroes a[p][q] (Golub & Van Loan, Alg. 8.4.1).
                let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let sn = t * c;
                for k in 0..M {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - sn * akq;
                    a[(k, q)] = sn * akp + c * akq;
                }
                for k in 0..M {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - sn * aqk;
                    a[(q, k)] = sn * apk + c * aqk;
                }
            }
        }
    }
    SVector::<f64, M>::from_fn(|i, _| a[(i, i)])
}

/// Determinant of a symmetric positive semidefinite M×M matrix, clamped at 0.
#[inline]
pub fn sym_det<const M: usize>(s: &SMatrix<f64, M, M>) -> f64 {
    let d = match M {
        1 => s[(0, 0)],
        2 => s[(0, 0)] * s[(1, 1)] - s[(0, 1)] * s[(0, 1)],
        3 => s.fixed_view::<3, 3>(0, 0).into_owned().determinant(),
        _ => jacobi_eigenvalues(s).iter().map(|e| e.max(0.0)).product(),
    };
    d.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Extremes by nalgebra's symmetric QR on a dynamic matrix: an independent solver.
    fn nalgebra_extremes<const M: usize>(s: &SMatrix<f64, M, M>) -> (f64, f64) {
        let d = nalgebra::DMatrix::from_iterator(M, M, s.iter().copied());
        let e = d.symmetric_eigenvalues();
        (e.min(), e.max())
    }

    fn random_spd<const M: usize>(vals: &[f64]) -> SMatrix<f64, M, M> {
        let a = SMatrix::<f64, M, M>::from_iterator(vals.iter().copied().cycle().take(M * M));
        a * a.transpose()
    }

    proptest! {
        #[test]
        fn sym2_matches_nalgebra(v in proptest::collection::vec(-3.0f64..3.0, 4)) {
            let s = random_spd::<2>(&v);
            let (lo, hi) = sym_extremes(&s);
            let (glo, ghi) = nalgebra_extremes(&s);
            let scale = ghi.abs().max(1e-300);
            prop_assert!((lo - glo).abs() <= 1e-12 * scale, "{lo} vs {glo}");
            prop_assert!((hi - ghi).abs() <= 1e-12 * scale);
        }

        #[test]
        fn sym3_matches_nalgebra(v in proptest::collection::vec(-3.0f64..3.0, 9)) {
            let s = random_spd::<3>(&v);
            let (lo, hi) = sym_extremes(&s);
            let (glo, ghi) = nalgebra_extremes(&s);
            let scale = ghi.abs().max(1e-300);
            // The trigonometric form loses accuracy only in absolute terms ~ ε·‖S‖.
            prop_assert!((lo - glo).abs() <= 1e-11 * scale, "{lo} vs {glo}");
            prop_assert!((hi - ghi).abs() <= 1e-11 * scale);
        }

        #[test]
        fn jacobi_matches_nalgebra_6x6(v in proptest::collection::vec(-3.0f64..3.0, 36)) {
            let s = random_spd::<6>(&v);
            let (lo, hi) = jacobi_extremes(&s);
            let (glo, ghi) = nalgebra_extremes(&s);
            prop_assert!((lo - glo).abs() <= 1e-12 * ghi, "{lo} vs {glo}");
            prop_assert!((hi - ghi).abs() <= 1e-12 * ghi);
        }

        #[test]
        fn det_is_product_of_eigenvalues(v in proptest::collection::vec(-3.0f64..3.0, 9)) {
            let s = random_spd::<3>(&v);
            let e = nalgebra::SymmetricEigen::new(s).eigenvalues;
            prop_assert!((sym_det(&random_spd::<6>(&v.iter().copied().cycle().take(36).collect::<Vec<_>>())) >= 0.0));
            let p = e[0] * e[1] * e[2];
            prop_assert!((sym_det(&s) - p.max(0.0)).abs() <= 1e-10 * e.amax().powi(3).max(1e-300));
        }
    }

    #[test]
    fn repeated_and_diagonal_cases() {
        let s = SMatrix::<f64, 3, 3>::identity() * 2.5;
        assert_eq!(sym3(&s), (2.5, 2.5));
        let s = SMatrix::<f64, 3, 3>::from_diagonal(&nalgebra::Vector3::new(1.0, 5.0, 3.0));
        let (lo, hi) = sym3(&s);
        assert!((lo - 1.0).abs() < 1e-14 && (hi - 5.0).abs() < 1e-14);
        assert_eq!(sym2(4.0, 0.0, 1.0), (1.0, 4.0));
        // Exactly singular rank-one 2×2: λmin = 0.
        let (lo, hi) = sym2(1.0, 2.0, 4.0);
        assert!(lo.abs() < 1e-15 && (hi - 5.0).abs() < 1e-15);
    }
}

//! Square-root-free Cholesky A = L D Lᵀ of compile-time size, for the joint-space inertia M(θ)
//! at every RK4 stage of the simulator.

use super::NotPositiveDefinite;

/// A symmetric N×N matrix of compile-time size and, after [`ldl_n`], its L D Lᵀ factors: the
/// RK4 stages keep it as a local value (in registers, never stored).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmallSym<const N: usize> {
    /// Entries `a[i][j]`; after [`ldl_n`], L in the strict lower triangle.
    pub a: [[f64; N]; N],
    /// After [`ldl_n`]: 1 / D_jj.
    pub inv_diag: [f64; N],
}

impl<const N: usize> SmallSym<N> {
    /// The zero matrix.
    #[inline(always)]
    pub fn zeros() -> Self {
        Self {
            a: [[0.0; N]; N],
            inv_diag: [0.0; N],
        }
    }
}

/// Square-root-free factorisation A = L D Lᵀ in place (L unit lower triangular in the strict
/// lower triangle of `a`, 1/D_jj in `inv_diag`), for the RK4 stages: the same positive-
/// definiteness test as Cholesky (every pivot D_jj > 0 and finite) without its n square roots,
/// which sit on the critical path of every dynamics evaluation.
#[inline(always)]
pub fn ldl_n<const N: usize>(a: &mut SmallSym<N>) -> Result<(), NotPositiveDefinite> {
    // u[j][k] = L_jk D_kk, the entries before the division (a scratch lower triangle):
    // D_jj = A_jj − Σ_k L_jk u_jk and L_ij D_jj = A_ij − Σ_k L_ik u_jk need
    // one multiply-add per term, and no product sits between one pivot's reciprocal and the
    // next pivot.
    let mut u = [[0.0; N]; N];
    for j in 0..N {
        let mut d = a.a[j][j];
        for k in 0..j {
            d = (-a.a[j][k]).mul_add(u[j][k], d);
        }
        // d > 0 and finite, tested as d > 0 and 1/d > 0 (1/∞ = 0; both are false for NaN):
        // two comparisons, where LLVM turns an explicit finiteness test into a dozen integer
        // instructions.
        let inv = 1.0 / d;
        if !(d > 0.0 && inv > 0.0) {
            return Err(NotPositiveDefinite);
        }
        a.inv_diag[j] = inv;
        for i in (j + 1)..N {
            let mut s = a.a[i][j];
            for k in 0..j {
                s = (-a.a[i][k]).mul_add(u[j][k], s);
            }
            u[i][j] = s;
            a.a[i][j] = s * inv;
        }
    }
    Ok(())
}

/// Solves L D Lᵀ x = b in place with the factors of [`ldl_n`].
#[inline(always)]
pub fn ldl_solve_n<const N: usize>(l: &SmallSym<N>, b: &mut [f64; N]) {
    for i in 0..N {
        let mut s = b[i];
        for k in 0..i {
            s = (-l.a[i][k]).mul_add(b[k], s);
        }
        b[i] = s;
    }
    for i in 0..N {
        b[i] *= l.inv_diag[i];
    }
    for i in (0..N).rev() {
        let mut s = b[i];
        for k in (i + 1)..N {
            s = (-l.a[k][i]).mul_add(b[k], s);
        }
        b[i] = s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::SquareBuf;

    /// LDLᵀ solves what Cholesky solves (residual of A x = b at rounding level) on random SPD
    /// matrices of every size, and rejects the same indefinite and NaN matrices.
    #[test]
    fn ldl_solves_spd_systems_and_rejects_indefinite() {
        fn check<const N: usize>(seed: u64) {
            let mut r = seed;
            let mut next = || {
                r = r.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((r >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
            };
            let mut g = [[0.0; N]; N];
            for row in g.iter_mut() {
                for v in row.iter_mut() {
                    *v = next();
                }
            }
            let mut a = SquareBuf::zeros(N);
            let mut l = SmallSym::<N>::zeros();
            for i in 0..N {
                for j in 0..N {
                    a.a[i][j] = (0..N).map(|k| g[i][k] * g[j][k]).sum::<f64>() + if i == j { 0.1 } else { 0.0 };
                    l.a[i][j] = a.a[i][j];
                }
            }
            let b: [f64; N] = std::array::from_fn(|_| next());
            ldl_n::<N>(&mut l).unwrap();
            let mut x = b;
            ldl_solve_n::<N>(&l, &mut x);
            let mut ax = vec![0.0; N];
            a.mul_vec(&x, &mut ax);
            let scale = 1.0 + x.iter().fold(0.0f64, |m, v| m.max(v.abs())) * N as f64;
            for i in 0..N {
                assert!((ax[i] - b[i]).abs() < 1e-12 * scale, "N={N}: {ax:?} vs {b:?}");
            }
        }
        for seed in 0..20 {
            check::<1>(seed);
            check::<2>(seed);
            check::<3>(seed);
            check::<7>(seed);
            check::<16>(seed);
        }
        let mut a = SmallSym::<2>::zeros();
        a.a[0][0] = 1.0;
        a.a[0][1] = 2.0;
        a.a[1][0] = 2.0;
        a.a[1][1] = 1.0;
        assert_eq!(ldl_n::<2>(&mut a.clone()), Err(NotPositiveDefinite));
        a.a[1][1] = f64::NAN;
        assert_eq!(ldl_n::<2>(&mut a.clone()), Err(NotPositiveDefinite));
        // An infinite pivot (here the first) is rejected too, and so is a negative one.
        a.a[0][0] = f64::INFINITY;
        a.a[1][1] = 1.0;
        assert_eq!(ldl_n::<2>(&mut a.clone()), Err(NotPositiveDefinite));
        a.a[0][0] = -1.0;
        assert_eq!(ldl_n::<2>(&mut a.clone()), Err(NotPositiveDefinite));
        // A tiny positive pivot (1/d overflows to ∞) is still a positive definite factor.
        let mut b = SmallSym::<1>::zeros();
        b.a[0][0] = 1e-310;
        assert_eq!(ldl_n::<1>(&mut b), Ok(()));
    }
}

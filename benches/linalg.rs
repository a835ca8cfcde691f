//! The hand-written small dense kernels of `gaincert::linalg` against nalgebra's general ones on
//! the sizes the tool runs them at: the extreme eigenvalues of S (2×2 planar, 3×3 translation,
//! 6×6 full task), L D Lᵀ of the joint-space inertia M(θ) (2 and 7 joints, every RK4 stage), and
//! the Cholesky of M(θ) (7 joints, every controller sample). Each kernel stays hand-written only
//! where it pays (see the README's Architecture section for the numbers).

use criterion::{Criterion, criterion_group, criterion_main};
use gaincert::linalg::{SmallSym, SquareBuf, cholesky_in_place, cholesky_solve, ldl_n, ldl_solve_n, sym_extremes};
use nalgebra::{SMatrix, SVector};
use std::hint::black_box;

/// A well-conditioned SPD matrix A = B Bᵀ + n I from a fixed pseudo-random B.
fn spd<const M: usize>() -> SMatrix<f64, M, M> {
    let b = SMatrix::<f64, M, M>::from_fn(|i, j| (((i * 7 + j * 13) % 11) as f64 - 5.0) / 5.0);
    b * b.transpose() + SMatrix::<f64, M, M>::identity() * M as f64
}

/// Hands every entry of `a` to `set(i, j, a_ij)`: the kernels' own storage is filled inside the
/// timed loop, as the simulator fills it from M(θ).
fn copy_into<const M: usize>(a: &SMatrix<f64, M, M>, mut set: impl FnMut(usize, usize, f64)) {
    for i in 0..M {
        for j in 0..M {
            set(i, j, a[(i, j)]);
        }
    }
}

/// `nalgebra`: the library's (λmin, λmax), given at the call site where the size is concrete.
fn extremes<const M: usize>(c: &mut Criterion, name: &str, nalgebra: impl Fn(&SMatrix<f64, M, M>) -> (f64, f64)) {
    let s = spd::<M>();
    let mut g = c.benchmark_group(format!("sym_extremes_{name}"));
    g.bench_function("gaincert", |b| b.iter(|| sym_extremes(black_box(&s))));
    g.bench_function("nalgebra_symmetric_eigenvalues", |b| b.iter(|| nalgebra(black_box(&s))));
    g.finish();
}

fn ldl<const N: usize>(c: &mut Criterion, name: &str) {
    let a = spd::<N>();
    let rhs = SVector::<f64, N>::from_fn(|i, _| i as f64 + 1.0);
    let mut g = c.benchmark_group(format!("factor_solve_{name}"));
    g.bench_function("gaincert_ldl", |b| {
        b.iter(|| {
            let mut m = SmallSym::<N>::zeros();
            copy_into(&a, |i, j, v| m.a[i][j] = v);
            let mut x: [f64; N] = std::array::from_fn(|i| rhs[i]);
            ldl_n(black_box(&mut m)).expect("SPD");
            ldl_solve_n(&m, &mut x);
            x
        })
    });
    g.bench_function("gaincert_cholesky", |b| {
        b.iter(|| {
            let mut m = SquareBuf::zeros(N);
            copy_into(&a, |i, j, v| m.a[i][j] = v);
            let mut x: [f64; N] = std::array::from_fn(|i| rhs[i]);
            cholesky_in_place(black_box(&mut m)).expect("SPD");
            cholesky_solve(&m, &mut x);
            x
        })
    });
    g.bench_function("nalgebra_cholesky_solve", |b| {
        b.iter(|| black_box(a).cholesky().expect("SPD").solve(&rhs))
    });
    g.finish();
}

fn bench(c: &mut Criterion) {
    extremes::<2>(c, "2x2", |s| {
        let e = s.symmetric_eigenvalues();
        (e.min(), e.max())
    });
    extremes::<3>(c, "3x3", |s| {
        let e = s.symmetric_eigenvalues();
        (e.min(), e.max())
    });
    extremes::<6>(c, "6x6", |s| {
        let e = s.symmetric_eigenvalues();
        (e.min(), e.max())
    });
    ldl::<2>(c, "2x2");
    ldl::<7>(c, "7x7");
}

criterion_group!(benches, bench);
criterion_main!(benches);

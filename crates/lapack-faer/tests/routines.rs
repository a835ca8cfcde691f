//! Each routine against a naive reference implementation (or nalgebra for the decompositions)
//! on random inputs, through the Fortran symbols, so the same tests run against whichever
//! provider is linked (lapack-faer, or the system LAPACK with `--features system`).
//!
//! Inputs include leading dimensions larger than the row count (padding filled with NaN that
//! must stay untouched), NaN in C when β = 0 (must not be read), and the triangle a routine must
//! not touch (NaN sentinels).
#![allow(clippy::too_many_arguments)]

use core::ffi::{c_char, c_int};
use proptest::prelude::*;

use lapack_faer as _; // links the provider

unsafe extern "C" {
    fn dgemm_(
        transa: *const c_char,
        transb: *const c_char,
        m: *const c_int,
        n: *const c_int,
        k: *const c_int,
        alpha: *const f64,
        a: *const f64,
        lda: *const c_int,
        b: *const f64,
        ldb: *const c_int,
        beta: *const f64,
        c: *mut f64,
        ldc: *const c_int,
    );
    fn dsyrk_(
        uplo: *const c_char,
        trans: *const c_char,
        n: *const c_int,
        k: *const c_int,
        alpha: *const f64,
        a: *const f64,
        lda: *const c_int,
        beta: *const f64,
        c: *mut f64,
        ldc: *const c_int,
    );
    fn dsyr2k_(
        uplo: *const c_char,
        trans: *const c_char,
        n: *const c_int,
        k: *const c_int,
        alpha: *const f64,
        a: *const f64,
        lda: *const c_int,
        b: *const f64,
        ldb: *const c_int,
        beta: *const f64,
        c: *mut f64,
        ldc: *const c_int,
    );
    fn dpotrf_(uplo: *const c_char, n: *const c_int, a: *mut f64, lda: *const c_int, info: *mut c_int);
    fn dpotrs_(
        uplo: *const c_char,
        n: *const c_int,
        nrhs: *const c_int,
        a: *const f64,
        lda: *const c_int,
        b: *mut f64,
        ldb: *const c_int,
        info: *mut c_int,
    );
    fn dsyevr_(
        jobz: *const c_char,
        range: *const c_char,
        uplo: *const c_char,
        n: *const c_int,
        a: *mut f64,
        lda: *const c_int,
        vl: *const f64,
        vu: *const f64,
        il: *const c_int,
        iu: *const c_int,
        abstol: *const f64,
        m: *mut c_int,
        w: *mut f64,
        z: *mut f64,
        ldz: *const c_int,
        isuppz: *mut c_int,
        work: *mut f64,
        lwork: *const c_int,
        iwork: *mut c_int,
        liwork: *const c_int,
        info: *mut c_int,
    );
    fn dgesdd_(
        jobz: *const c_char,
        m: *const c_int,
        n: *const c_int,
        a: *mut f64,
        lda: *const c_int,
        s: *mut f64,
        u: *mut f64,
        ldu: *const c_int,
        vt: *mut f64,
        ldvt: *const c_int,
        work: *mut f64,
        lwork: *const c_int,
        iwork: *mut c_int,
        info: *mut c_int,
    );
    fn dgesvd_(
        jobu: *const c_char,
        jobvt: *const c_char,
        m: *const c_int,
        n: *const c_int,
        a: *mut f64,
        lda: *const c_int,
        s: *mut f64,
        u: *mut f64,
        ldu: *const c_int,
        vt: *mut f64,
        ldvt: *const c_int,
        work: *mut f64,
        lwork: *const c_int,
        info: *mut c_int,
    );
}

fn ch(c: u8) -> c_char {
    c as c_char
}

/// A column-major `rows × cols` array with leading dimension `ld`: entries from `vals`
/// (cycled), padding rows NaN.
fn padded(rows: usize, cols: usize, ld: usize, vals: &[f64]) -> Vec<f64> {
    let mut a = vec![f64::NAN; ld * cols.max(1)];
    let mut it = vals.iter().copied().cycle();
    for j in 0..cols {
        for i in 0..rows {
            a[i + j * ld] = it.next().unwrap_or(0.0);
        }
    }
    a
}

/// Padding rows (i ≥ rows) are still NaN.
fn padding_untouched(a: &[f64], rows: usize, cols: usize, ld: usize) -> bool {
    (0..cols).all(|j| (rows..ld).all(|i| a[i + j * ld].is_nan()))
}

fn at(a: &[f64], ld: usize, i: usize, j: usize) -> f64 {
    a[i + j * ld]
}

/// Tolerance of a sum of `k` products of magnitude ≤ `scale`.
fn tol(k: usize, scale: f64) -> f64 {
    64.0 * f64::EPSILON * (k.max(1) as f64) * scale.max(1.0)
}

fn vals() -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(-2.0f64..2.0, 1..80)
}

fn scalar() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), Just(1.0), Just(-1.0), -3.0f64..3.0]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]

    #[test]
    fn dgemm_matches_triple_loop(
        ta in prop_oneof![Just(b'N'), Just(b'T'), Just(b't')], tb in prop_oneof![Just(b'N'), Just(b'T'), Just(b'n')],
        m in 0usize..7, n in 0usize..7, k in 0usize..7, pad in 0usize..3,
        alpha in scalar(), beta in scalar(), v in vals(),
    ) {
        let (ra, ca) = if ta == b'N' { (m, k) } else { (k, m) };
        let (rb, cb) = if tb.eq_ignore_ascii_case(&b'N') { (k, n) } else { (n, k) };
        let (lda, ldb, ldc) = (ra.max(1) + pad, rb.max(1) + pad, m.max(1) + pad);
        let a = padded(ra, ca, lda, &v);
        let b = padded(rb, cb, ldb, &v[v.len() / 2..]);
        let mut c = padded(m, n, ldc, &v[v.len() / 3..]);
        if beta == 0.0 {
            for j in 0..n { for i in 0..m { c[i + j * ldc] = f64::NAN; } } // must not be read
        }
        let c0 = c.clone();
        let opa = |i: usize, l: usize| if ta == b'N' { at(&a, lda, i, l) } else { at(&a, lda, l, i) };
        let opb = |l: usize, j: usize| if tb.eq_ignore_ascii_case(&b'N') { at(&b, ldb, l, j) } else { at(&b, ldb, j, l) };
        let (mi, ni, ki) = (m as c_int, n as c_int, k as c_int);
        let (ldai, ldbi, ldci) = (lda as c_int, ldb as c_int, ldc as c_int);
        unsafe {
            dgemm_(&ch(ta), &ch(tb), &mi, &ni, &ki, &alpha, a.as_ptr(), &ldai, b.as_ptr(), &ldbi, &beta, c.as_mut_ptr(), &ldci);
        }
        for j in 0..n {
            for i in 0..m {
                let prod: f64 = if alpha == 0.0 { 0.0 } else { (0..k).map(|l| opa(i, l) * opb(l, j)).sum::<f64>() * alpha };
                let want = if beta == 0.0 { prod } else { prod + beta * at(&c0, ldc, i, j) };
                let got = at(&c, ldc, i, j);
                prop_assert!((got - want).abs() <= tol(k + 1, 12.0), "({i},{j}): {got} vs {want}");
            }
        }
        prop_assert!(padding_untouched(&c, m, n, ldc));
    }

    /// Sizes above the direct-loop threshold (16) go through faer's matmul.
    #[test]
    fn dgemm_large_matches_triple_loop(
        ta in prop_oneof![Just(b'N'), Just(b'T')], tb in prop_oneof![Just(b'N'), Just(b'T')],
        m in 14usize..40, n in 14usize..40, k in 14usize..40, pad in 0usize..3,
        alpha in scalar(), beta in scalar(), v in vals(),
    ) {
        let (ra, ca) = if ta == b'N' { (m, k) } else { (k, m) };
        let (rb, cb) = if tb == b'N' { (k, n) } else { (n, k) };
        let (lda, ldb, ldc) = (ra + pad, rb + pad, m + pad);
        let a = padded(ra, ca, lda, &v);
        let b = padded(rb, cb, ldb, &v[v.len() / 2..]);
        let mut c = padded(m, n, ldc, &v[v.len() / 3..]);
        if beta == 0.0 {
            for j in 0..n { for i in 0..m { c[i + j * ldc] = f64::NAN; } }
        }
        let c0 = c.clone();
        let (mi, ni, ki) = (m as c_int, n as c_int, k as c_int);
        let (ldai, ldbi, ldci) = (lda as c_int, ldb as c_int, ldc as c_int);
        unsafe {
            dgemm_(&ch(ta), &ch(tb), &mi, &ni, &ki, &alpha, a.as_ptr(), &ldai, b.as_ptr(), &ldbi, &beta, c.as_mut_ptr(), &ldci);
        }
        for j in 0..n {
            for i in 0..m {
                let opa = |l: usize| if ta == b'N' { at(&a, lda, i, l) } else { at(&a, lda, l, i) };
                let opb = |l: usize| if tb == b'N' { at(&b, ldb, l, j) } else { at(&b, ldb, j, l) };
                let prod: f64 = if alpha == 0.0 { 0.0 } else { (0..k).map(|l| opa(l) * opb(l)).sum::<f64>() * alpha };
                let want = if beta == 0.0 { prod } else { prod + beta * at(&c0, ldc, i, j) };
                prop_assert!((at(&c, ldc, i, j) - want).abs() <= tol(k + 1, 12.0), "({i},{j})");
            }
        }
        prop_assert!(padding_untouched(&c, m, n, ldc));
    }

    #[test]
    fn dsyrk_and_dsyr2k_match_triple_loop(
        n in prop_oneof![0usize..8, 15usize..30], k in prop_oneof![0usize..7, 15usize..30], pad in 0usize..3, alpha in scalar(), beta in scalar(), v in vals(),
    ) {
        let (lda, ldc) = (n.max(1) + pad, n.max(1) + pad);
        let a = padded(n, k, lda, &v);
        let b = padded(n, k, lda, &v[v.len() / 2..]);
        let mut c = padded(n, n, ldc, &v[v.len() / 3..]);
        for j in 0..n {
            for i in 0..n {
                if i > j || beta == 0.0 { c[i + j * ldc] = f64::NAN; } // lower: untouched; β = 0: unread
            }
        }
        let c0 = c.clone();
        let (ni, ki, ldai, ldci) = (n as c_int, k as c_int, lda as c_int, ldc as c_int);
        let mut c2 = c.clone();
        unsafe {
            dsyrk_(&ch(b'U'), &ch(b'N'), &ni, &ki, &alpha, a.as_ptr(), &ldai, &beta, c.as_mut_ptr(), &ldci);
            dsyr2k_(&ch(b'U'), &ch(b'N'), &ni, &ki, &alpha, a.as_ptr(), &ldai, b.as_ptr(), &ldai, &beta, c2.as_mut_ptr(), &ldci);
        }
        for j in 0..n {
            for i in 0..n {
                if i > j {
                    prop_assert!(c[i + j * ldc].is_nan() && c2[i + j * ldc].is_nan(), "lower triangle touched");
                    continue;
                }
                let old = if beta == 0.0 { 0.0 } else { beta * at(&c0, ldc, i, j) };
                let aat: f64 = (0..k).map(|l| at(&a, lda, i, l) * at(&a, lda, j, l)).sum();
                let abt: f64 = (0..k).map(|l| at(&a, lda, i, l) * at(&b, lda, j, l) + at(&b, lda, i, l) * at(&a, lda, j, l)).sum();
                let (w1, w2) = (alpha * aat + old, alpha * abt + old);
                prop_assert!((c[i + j * ldc] - w1).abs() <= tol(k + 1, 12.0), "syrk ({i},{j})");
                prop_assert!((c2[i + j * ldc] - w2).abs() <= tol(2 * k + 1, 12.0), "syr2k ({i},{j})");
            }
        }
        prop_assert!(padding_untouched(&c, n, n, ldc) && padding_untouched(&c2, n, n, ldc));
    }

    #[test]
    fn dpotrf_dpotrs_match_naive_cholesky(n in 1usize..9, nrhs in 0usize..4, pad in 0usize..3, v in vals()) {
        let (lda, ldb) = (n + pad, n + pad);
        // A = G Gᵀ + n I: symmetric positive definite.
        let g = padded(n, n, n, &v);
        let mut a = vec![f64::NAN; lda * n];
        for j in 0..n {
            for i in j..n {
                a[i + j * lda] = (0..n).map(|l| g[i + l * n] * g[j + l * n]).sum::<f64>() + if i == j { n as f64 } else { 0.0 };
            }
        } // strict upper triangle NaN: must be neither read nor written
        let a0 = a.clone();
        // Naive Cholesky–Banachiewicz.
        let mut l = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let s: f64 = (0..j).map(|p| l[i + p * n] * l[j + p * n]).sum();
                l[i + j * n] = if i == j { (a0[i + i * lda] - s).sqrt() } else { (a0[i + j * lda] - s) / l[j + j * n] };
            }
        }
        let (ni, ldai, ldbi, nr) = (n as c_int, lda as c_int, ldb as c_int, nrhs as c_int);
        let mut info = -99;
        unsafe { dpotrf_(&ch(b'L'), &ni, a.as_mut_ptr(), &ldai, &mut info) };
        prop_assert_eq!(info, 0);
        let scale = (0..n).map(|i| a0[i + i * lda]).fold(0.0, f64::max);
        for j in 0..n {
            for i in 0..n {
                if i < j {
                    prop_assert!(a[i + j * lda].is_nan(), "upper triangle touched");
                } else {
                    prop_assert!((a[i + j * lda] - l[i + j * n]).abs() <= tol(n, scale), "L({i},{j})");
                }
            }
        }
        prop_assert!(padding_untouched(&a, n, n, lda));
        // dpotrs against naive forward/back substitution with the naive L.
        let mut b = padded(n, nrhs, ldb, &v[v.len() / 2..]);
        let b0 = b.clone();
        unsafe { dpotrs_(&ch(b'L'), &ni, &nr, a.as_ptr(), &ldai, b.as_mut_ptr(), &ldbi, &mut info) };
        prop_assert_eq!(info, 0);
        for r in 0..nrhs {
            let mut y = vec![0.0; n];
            for i in 0..n {
                y[i] = (b0[i + r * ldb] - (0..i).map(|p| l[i + p * n] * y[p]).sum::<f64>()) / l[i + i * n];
            }
            let mut x = vec![0.0; n];
            for i in (0..n).rev() {
                x[i] = (y[i] - (i + 1..n).map(|p| l[p + i * n] * x[p]).sum::<f64>()) / l[i + i * n];
            }
            for i in 0..n {
                // κ(A) ≤ (‖G‖² + n)/n is modest: relative 1e-10 of the solution scale.
                let xs = x.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                prop_assert!((b[i + r * ldb] - x[i]).abs() <= 1e-10 * xs, "X({i},{r})");
            }
        }
        prop_assert!(padding_untouched(&b, n, nrhs, ldb));
    }

    #[test]
    fn dsyevr_matches_nalgebra(n in 1usize..9, pad in 0usize..3, wantz in any::<bool>(), v in vals()) {
        let lda = n + pad;
        let mut a = vec![f64::NAN; lda * n];
        let mut full = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut it = v.iter().copied().cycle();
        for j in 0..n {
            for i in 0..=j {
                let x = it.next().unwrap_or(0.0);
                a[i + j * lda] = x; // upper triangle only; lower NaN must not be read
                full[(i, j)] = x;
                full[(j, i)] = x;
            }
        }
        let want = full.clone().symmetric_eigenvalues();
        let mut want: Vec<f64> = want.iter().copied().collect();
        want.sort_by(f64::total_cmp);
        let (ni, ldai) = (n as c_int, lda as c_int);
        let jobz = if wantz { b'V' } else { b'N' };
        let (vl, vu, il, iu, abstol) = (0.0, 0.0, 0, 0, -1.0);
        let mut m = 0;
        let mut w = vec![0.0; n];
        let mut z = vec![0.0; n * n];
        let mut isuppz = vec![0; 2 * n];
        let (mut work, mut iwork) = (vec![0.0; 1], vec![0; 1]);
        let mut info = -99;
        let ldz = n as c_int;
        for pass in 0..2 {
            let (lwork, liwork) = if pass == 0 { (-1, -1) } else { (work.len() as c_int, iwork.len() as c_int) };
            unsafe {
                dsyevr_(&ch(jobz), &ch(b'A'), &ch(b'U'), &ni, a.as_mut_ptr(), &ldai, &vl, &vu, &il, &iu, &abstol,
                    &mut m, w.as_mut_ptr(), z.as_mut_ptr(), &ldz, isuppz.as_mut_ptr(), work.as_mut_ptr(), &lwork,
                    iwork.as_mut_ptr(), &liwork, &mut info);
            }
            prop_assert_eq!(info, 0);
            if pass == 0 {
                prop_assert!(work[0] >= (26 * n) as f64 && iwork[0] >= (10 * n) as c_int, "workspace query");
                work.resize(work[0] as usize, 0.0);
                iwork.resize(iwork[0] as usize, 0);
            }
        }
        prop_assert_eq!(m as usize, n);
        let scale = want.iter().fold(1.0f64, |s, x| s.max(x.abs()));
        for i in 0..n {
            prop_assert!((w[i] - want[i]).abs() <= 1e-12 * scale * n as f64, "λ{i}: {} vs {}", w[i], want[i]);
            if i > 0 { prop_assert!(w[i] >= w[i - 1], "ascending"); }
        }
        if wantz {
            let zm = nalgebra::DMatrix::from_column_slice(n, n, &z);
            let resid = &full * &zm - &zm * nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&w));
            prop_assert!(resid.amax() <= 1e-12 * scale * n as f64, "A Z = Z Λ: {}", resid.amax());
            let orth = zm.transpose() * &zm - nalgebra::DMatrix::identity(n, n);
            prop_assert!(orth.amax() <= 1e-12 * n as f64, "Zᵀ Z = I");
        }
    }

    #[test]
    fn dgesdd_and_dgesvd_match_nalgebra(m in 1usize..8, n in 1usize..8, pad in 0usize..3, qr in any::<bool>(), v in vals()) {
        let lda = m + pad;
        let a = padded(m, n, lda, &v);
        let mut full = nalgebra::DMatrix::<f64>::zeros(m, n);
        for j in 0..n { for i in 0..m { full[(i, j)] = a[i + j * lda]; } }
        let mut want: Vec<f64> = full.clone().singular_values().iter().copied().collect();
        want.sort_by(|x, y| y.total_cmp(x));
        let k = m.min(n);
        let (mi, ni, ldai, ldu, ldvt) = (m as c_int, n as c_int, lda as c_int, m as c_int, k as c_int);
        let mut s = vec![0.0; k];
        let mut u = vec![0.0; m * k];
        let mut vt = vec![0.0; k * n];
        let mut work = vec![0.0; 1];
        let mut iwork = vec![0; 8 * k];
        let mut info = -99;
        for pass in 0..2 {
            let mut acopy = a.clone(); // A is destroyed by LAPACK
            let lwork = if pass == 0 { -1 } else { work.len() as c_int };
            unsafe {
                if qr {
                    dgesvd_(&ch(b'S'), &ch(b'S'), &mi, &ni, acopy.as_mut_ptr(), &ldai, s.as_mut_ptr(), u.as_mut_ptr(), &ldu,
                        vt.as_mut_ptr(), &ldvt, work.as_mut_ptr(), &lwork, &mut info);
                } else {
                    dgesdd_(&ch(b'S'), &mi, &ni, acopy.as_mut_ptr(), &ldai, s.as_mut_ptr(), u.as_mut_ptr(), &ldu,
                        vt.as_mut_ptr(), &ldvt, work.as_mut_ptr(), &lwork, iwork.as_mut_ptr(), &mut info);
                }
            }
            prop_assert_eq!(info, 0);
            if pass == 0 {
                work.resize((work[0] as usize).max(1), 0.0);
            }
        }
        let scale = want.first().copied().unwrap_or(0.0).max(1.0);
        for i in 0..k {
            prop_assert!((s[i] - want[i]).abs() <= 1e-12 * scale * (m + n) as f64, "σ{i}: {} vs {}", s[i], want[i]);
            if i > 0 { prop_assert!(s[i] <= s[i - 1], "descending"); }
        }
        let um = nalgebra::DMatrix::from_column_slice(m, k, &u);
        let vtm = nalgebra::DMatrix::from_column_slice(k, n, &vt);
        let rec = &um * nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&s)) * &vtm;
        prop_assert!((rec - &full).amax() <= 1e-12 * scale * (m + n) as f64, "U S Vᵀ = A");
        prop_assert!((um.transpose() * &um - nalgebra::DMatrix::identity(k, k)).amax() <= 1e-12 * (m + n) as f64);
        prop_assert!((&vtm * vtm.transpose() - nalgebra::DMatrix::identity(k, k)).amax() <= 1e-12 * (m + n) as f64);
    }
}

#[test]
fn dpotrf_reports_the_first_non_positive_leading_minor() {
    // Leading 2×2 minor positive definite, 3×3 minor not: INFO = 3 (LAPACK's 1-based order).
    let n = 4;
    #[rustfmt::skip]
    let mut a = vec![
        4.0, 2.0, 2.0, 0.0,
        0.0, 3.0, 1.0, 0.0,
        0.0, 0.0, 0.5, 0.0,
        0.0, 0.0, 0.0, 5.0,
    ]; // lower triangle, column-major: the third pivot of [[4,2,2],[2,3,1],[2,1,0.5]] is 0.5 − 1 − 0 < 0
    let (ni, mut info) = (n as c_int, 0);
    unsafe { dpotrf_(&ch(b'L'), &ni, a.as_mut_ptr(), &ni, &mut info) };
    assert_eq!(info, 3);
    // A NaN on the diagonal is not positive either.
    let mut b = vec![1.0, 0.0, 0.0, f64::NAN];
    let two = 2;
    unsafe { dpotrf_(&ch(b'L'), &two, b.as_mut_ptr(), &two, &mut info) };
    assert_eq!(info, 2);
}

/// Not run against the system LAPACK: reference XERBLA prints and STOPs the program.
#[cfg(not(feature = "system"))]
#[test]
fn lapack_routines_reject_illegal_arguments_with_negative_info() {
    let mut a = vec![1.0; 16];
    let (n, bad_lda, mut info) = (4, 2, 0);
    unsafe { dpotrf_(&ch(b'L'), &n, a.as_mut_ptr(), &bad_lda, &mut info) };
    assert_eq!(info, -4);
    let neg = -1;
    unsafe { dpotrf_(&ch(b'L'), &neg, a.as_mut_ptr(), &n, &mut info) };
    assert_eq!(info, -2);
    let mut b = vec![1.0; 16];
    unsafe { dpotrs_(&ch(b'L'), &n, &neg, a.as_ptr(), &n, b.as_mut_ptr(), &n, &mut info) };
    assert_eq!(info, -3);
    let (mut m, mut w, mut z, mut isuppz) = (0, vec![0.0; 4], vec![0.0; 16], vec![0; 8]);
    let (mut work, mut iwork) = (vec![0.0; 200], vec![0; 100]);
    let small = 3; // LWORK below 26 N
    let big = 100;
    unsafe {
        dsyevr_(
            &ch(b'N'),
            &ch(b'A'),
            &ch(b'U'),
            &n,
            a.as_mut_ptr(),
            &n,
            &0.0,
            &0.0,
            &0,
            &0,
            &-1.0,
            &mut m,
            w.as_mut_ptr(),
            z.as_mut_ptr(),
            &n,
            isuppz.as_mut_ptr(),
            work.as_mut_ptr(),
            &small,
            iwork.as_mut_ptr(),
            &big,
            &mut info,
        );
    }
    assert_eq!(info, -18);
    unsafe {
        dsyevr_(
            &ch(b'X'),
            &ch(b'A'),
            &ch(b'U'),
            &n,
            a.as_mut_ptr(),
            &n,
            &0.0,
            &0.0,
            &0,
            &0,
            &-1.0,
            &mut m,
            w.as_mut_ptr(),
            z.as_mut_ptr(),
            &n,
            isuppz.as_mut_ptr(),
            work.as_mut_ptr(),
            &big,
            iwork.as_mut_ptr(),
            &big,
            &mut info,
        );
    }
    assert_eq!(info, -1);
    let (mut s, mut u, mut vt) = (vec![0.0; 4], vec![0.0; 16], vec![0.0; 16]);
    unsafe {
        dgesdd_(
            &ch(b'S'),
            &n,
            &n,
            a.as_mut_ptr(),
            &n,
            s.as_mut_ptr(),
            u.as_mut_ptr(),
            &bad_lda,
            vt.as_mut_ptr(),
            &n,
            work.as_mut_ptr(),
            &big,
            iwork.as_mut_ptr(),
            &mut info,
        );
    }
    assert_eq!(info, -8);
}

/// Patterns clarabel never uses are refused by lapack-faer (a full LAPACK accepts them).
#[cfg(not(feature = "system"))]
#[test]
fn unimplemented_patterns_are_refused() {
    let mut a = vec![4.0, 0.0, 0.0, 4.0];
    let (n, mut info) = (2, 0);
    unsafe { dpotrf_(&ch(b'U'), &n, a.as_mut_ptr(), &n, &mut info) };
    assert_eq!(info, -1);
    let (mut m, mut w, mut z, mut isuppz) = (0, vec![0.0; 2], vec![0.0; 4], vec![0; 4]);
    let (mut work, mut iwork) = (vec![0.0; 100], vec![0; 100]);
    let big = 100;
    unsafe {
        dsyevr_(
            &ch(b'N'),
            &ch(b'I'),
            &ch(b'U'),
            &n,
            a.as_mut_ptr(),
            &n,
            &0.0,
            &0.0,
            &1,
            &1,
            &-1.0,
            &mut m,
            w.as_mut_ptr(),
            z.as_mut_ptr(),
            &n,
            isuppz.as_mut_ptr(),
            work.as_mut_ptr(),
            &big,
            iwork.as_mut_ptr(),
            &big,
            &mut info,
        );
    }
    assert_eq!(info, -2);
    unsafe {
        dsyevr_(
            &ch(b'N'),
            &ch(b'A'),
            &ch(b'L'),
            &n,
            a.as_mut_ptr(),
            &n,
            &0.0,
            &0.0,
            &1,
            &1,
            &-1.0,
            &mut m,
            w.as_mut_ptr(),
            z.as_mut_ptr(),
            &n,
            isuppz.as_mut_ptr(),
            work.as_mut_ptr(),
            &big,
            iwork.as_mut_ptr(),
            &big,
            &mut info,
        );
    }
    assert_eq!(info, -3);
    let (mut s, mut u, mut vt) = (vec![0.0; 2], vec![0.0; 4], vec![0.0; 4]);
    unsafe {
        dgesdd_(
            &ch(b'A'),
            &n,
            &n,
            a.as_mut_ptr(),
            &n,
            s.as_mut_ptr(),
            u.as_mut_ptr(),
            &n,
            vt.as_mut_ptr(),
            &n,
            work.as_mut_ptr(),
            &big,
            iwork.as_mut_ptr(),
            &mut info,
        );
    }
    assert_eq!(info, -1);
    unsafe {
        dgesvd_(
            &ch(b'A'),
            &ch(b'S'),
            &n,
            &n,
            a.as_mut_ptr(),
            &n,
            s.as_mut_ptr(),
            u.as_mut_ptr(),
            &n,
            vt.as_mut_ptr(),
            &n,
            work.as_mut_ptr(),
            &big,
            &mut info,
        );
    }
    assert_eq!(info, -1);
}

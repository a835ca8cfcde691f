//! The routines. Argument numbers in messages and INFO values are those of reference
//! BLAS/LAPACK.
//!
//! Every function is `unsafe extern "C"` with the Fortran calling convention of gfortran and
//! reference LAPACK on x86-64 Linux: every argument by pointer, 32-bit integers (clarabel's
//! `blas_int` is `i32`), no hidden string-length arguments (clarabel's `lapack-sys` does not
//! pass them).

use core::ffi::{c_char, c_int};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::prelude::ReborrowMut;
use faer::{Accum, Mat, MatMut, MatRef, Par};

/// Sequential everywhere: bit-identical results regardless of the thread count, and the
/// matrices clarabel passes (PSD cone sizes) are far too small to gain from threads.
const SEQ: Par = Par::Seq;

/// Upper-cased Fortran CHARACTER*1 argument.
unsafe fn flag(p: *const c_char) -> u8 {
    // SAFETY: the caller passes a pointer to one character, as the Fortran ABI requires.
    (unsafe { *p } as u8).to_ascii_uppercase()
}

/// An illegal argument of a LAPACK routine: message on stderr, INFO = −param.
fn illegal(routine: &str, param: i32, what: &str) -> c_int {
    eprintln!("lapack-faer: on entry to {routine} parameter number {param} had an illegal value ({what})");
    -param
}

/// A legal argument pattern this provider does not implement: message on stderr, INFO = −param.
fn unimplemented(routine: &str, param: i32, what: &str) -> c_int {
    eprintln!(
        "lapack-faer: {routine}: {what} is not implemented (only the argument patterns clarabel 0.11 \
         uses are); build with the `system-lapack` feature for a full LAPACK"
    );
    -param
}

/// BLAS routines have no INFO: like reference XERBLA, report and stop the program, since
/// returning would hand the caller a silently wrong result.
fn blas_abort(msg: c_int) -> ! {
    eprintln!("lapack-faer: aborting in a BLAS routine (argument {})", -msg);
    std::process::abort()
}

/// Column-major view of `rows × cols` at `p` with leading dimension `ld` (rows, cols > 0).
unsafe fn view<'a>(p: *const f64, rows: usize, cols: usize, ld: usize) -> MatRef<'a, f64> {
    // SAFETY: the caller guarantees `p` points to an ld × cols column-major array, ld ≥ rows.
    unsafe { MatRef::from_raw_parts(p, rows, cols, 1, ld as isize) }
}

/// Mutable column-major view (rows, cols > 0).
unsafe fn view_mut<'a>(p: *mut f64, rows: usize, cols: usize, ld: usize) -> MatMut<'a, f64> {
    // SAFETY: as for `view`, and the array is not aliased during the call.
    unsafe { MatMut::from_raw_parts_mut(p, rows, cols, 1, ld as isize) }
}

/// Products this small go through a direct dot-product loop: faer's dispatch costs more than
/// the arithmetic for the 2 × 2 … 16 × 16 blocks of clarabel's PSD cones (a 3 × 3 product is
/// 27 multiply-adds), and clarabel issues tens of thousands of them per iteration on a problem
/// with a thousand cones. Larger products use faer's matmul.
fn small(m: usize, n: usize, k: usize) -> bool {
    m.max(n).max(k) <= 16
}

/// Which part of C a BLAS update touches.
#[derive(Clone, Copy, PartialEq)]
enum Part {
    Full,
    Upper,
}

/// C ← βC on `part`; β = 0 sets zero without reading C (reference BLAS semantics).
fn scale(mut c: MatMut<'_, f64>, beta: f64, part: Part) {
    if beta == 1.0 {
        return;
    }
    let (m, n) = (c.nrows(), c.ncols());
    for j in 0..n {
        let rows = if part == Part::Upper { (j + 1).min(m) } else { m };
        for i in 0..rows {
            c[(i, j)] = if beta == 0.0 { 0.0 } else { beta * c[(i, j)] };
        }
    }
}

/// C ← α·op(A)·op(B) + β·C.
///
/// # Safety
/// Fortran ABI: every pointer valid for the sizes the arguments describe.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn dgemm_(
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
) {
    const R: &str = "DGEMM";
    // SAFETY: scalar arguments are valid pointers (Fortran ABI).
    let (ta, tb, m, n, k, alpha, lda, ldb, beta, ldc) =
        unsafe { (flag(transa), flag(transb), *m, *n, *k, *alpha, *lda, *ldb, *beta, *ldc) };
    let ok = |t: u8| t == b'N' || t == b'T';
    if !ok(ta) {
        blas_abort(unimplemented(R, 1, &format!("TRANSA = '{}' (N and T are)", ta as char)));
    }
    if !ok(tb) {
        blas_abort(unimplemented(R, 2, &format!("TRANSB = '{}' (N and T are)", tb as char)));
    }
    let (nrowa, ncola) = if ta == b'N' { (m, k) } else { (k, m) };
    let (nrowb, ncolb) = if tb == b'N' { (k, n) } else { (n, k) };
    let bad = if m < 0 {
        Some((3, "M < 0"))
    } else if n < 0 {
        Some((4, "N < 0"))
    } else if k < 0 {
        Some((5, "K < 0"))
    } else if lda < nrowa.max(1) {
        Some((8, "LDA too small"))
    } else if ldb < nrowb.max(1) {
        Some((10, "LDB too small"))
    } else if ldc < m.max(1) {
        Some((13, "LDC < max(1, M)"))
    } else {
        None
    };
    if let Some((p, what)) = bad {
        blas_abort(illegal(R, p, what));
    }
    if m == 0 || n == 0 || ((alpha == 0.0 || k == 0) && beta == 1.0) {
        return;
    }
    let (m, n) = (m as usize, n as usize);
    // SAFETY: sizes validated above; the caller owns C exclusively during the call.
    let mut cm = unsafe { view_mut(c, m, n, ldc as usize) };
    if alpha == 0.0 || k == 0 {
        scale(cm, beta, Part::Full);
        return;
    }
    // SAFETY: as above.
    let av = unsafe { view(a, nrowa as usize, ncola as usize, lda as usize) };
    let bv = unsafe { view(b, nrowb as usize, ncolb as usize, ldb as usize) };
    if small(m, n, k as usize) {
        let (opa, opb) = (
            |i, l| if ta == b'N' { av[(i, l)] } else { av[(l, i)] },
            |l, j| if tb == b'N' { bv[(l, j)] } else { bv[(j, l)] },
        );
        for j in 0..n {
            for i in 0..m {
                let dot: f64 = (0..k as usize).map(|l| opa(i, l) * opb(l, j)).sum();
                cm[(i, j)] = if beta == 0.0 {
                    alpha * dot
                } else {
                    alpha * dot + beta * cm[(i, j)]
                };
            }
        }
        return;
    }
    let opa = if ta == b'N' { av } else { av.transpose() };
    let opb = if tb == b'N' { bv } else { bv.transpose() };
    let accum = if beta == 0.0 {
        Accum::Replace
    } else {
        scale(cm.rb_mut(), beta, Part::Full);
        Accum::Add
    };
    matmul(cm, accum, opa, opb, alpha, SEQ);
}

/// Upper triangle of C ← α·A·Aᵀ + β·C (UPLO = U, TRANS = N).
///
/// # Safety
/// Fortran ABI: every pointer valid for the sizes the arguments describe.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn dsyrk_(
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
) {
    const R: &str = "DSYRK";
    // SAFETY: scalar arguments are valid pointers.
    let (up, tr, n, k, alpha, lda, beta, ldc) = unsafe { (flag(uplo), flag(trans), *n, *k, *alpha, *lda, *beta, *ldc) };
    if up != b'U' {
        blas_abort(unimplemented(R, 1, &format!("UPLO = '{}' (U is)", up as char)));
    }
    if tr != b'N' {
        blas_abort(unimplemented(R, 2, &format!("TRANS = '{}' (N is)", tr as char)));
    }
    syr_checks(R, n, k, lda, None, ldc);
    if n == 0 || ((alpha == 0.0 || k == 0) && beta == 1.0) {
        return;
    }
    let n = n as usize;
    // SAFETY: sizes validated.
    let mut cm = unsafe { view_mut(c, n, n, ldc as usize) };
    if alpha == 0.0 || k == 0 {
        scale(cm, beta, Part::Upper);
        return;
    }
    let av = unsafe { view(a, n, k as usize, lda as usize) };
    if small(n, n, k as usize) {
        for j in 0..n {
            for i in 0..=j {
                let dot: f64 = (0..k as usize).map(|l| av[(i, l)] * av[(j, l)]).sum();
                cm[(i, j)] = if beta == 0.0 {
                    alpha * dot
                } else {
                    alpha * dot + beta * cm[(i, j)]
                };
            }
        }
        return;
    }
    let accum = upper_accum(cm.rb_mut(), beta);
    let (rect, upper) = (BlockStructure::Rectangular, BlockStructure::TriangularUpper);
    triangular::matmul(cm, upper, accum, av, rect, av.transpose(), rect, alpha, SEQ);
}

/// Upper triangle of C ← α·(A·Bᵀ + B·Aᵀ) + β·C (UPLO = U, TRANS = N).
///
/// # Safety
/// Fortran ABI: every pointer valid for the sizes the arguments describe.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn dsyr2k_(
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
) {
    const R: &str = "DSYR2K";
    // SAFETY: scalar arguments are valid pointers.
    let (up, tr, n, k, alpha, lda, ldb, beta, ldc) =
        unsafe { (flag(uplo), flag(trans), *n, *k, *alpha, *lda, *ldb, *beta, *ldc) };
    if up != b'U' {
        blas_abort(unimplemented(R, 1, &format!("UPLO = '{}' (U is)", up as char)));
    }
    if tr != b'N' {
        blas_abort(unimplemented(R, 2, &format!("TRANS = '{}' (N is)", tr as char)));
    }
    syr_checks(R, n, k, lda, Some(ldb), ldc);
    if n == 0 || ((alpha == 0.0 || k == 0) && beta == 1.0) {
        return;
    }
    let n = n as usize;
    // SAFETY: sizes validated.
    let mut cm = unsafe { view_mut(c, n, n, ldc as usize) };
    if alpha == 0.0 || k == 0 {
        scale(cm, beta, Part::Upper);
        return;
    }
    let av = unsafe { view(a, n, k as usize, lda as usize) };
    let bv = unsafe { view(b, n, k as usize, ldb as usize) };
    if small(n, n, k as usize) {
        for j in 0..n {
            for i in 0..=j {
                let dot: f64 = (0..k as usize)
                    .map(|l| av[(i, l)] * bv[(j, l)] + bv[(i, l)] * av[(j, l)])
                    .sum();
                cm[(i, j)] = if beta == 0.0 {
                    alpha * dot
                } else {
                    alpha * dot + beta * cm[(i, j)]
                };
            }
        }
        return;
    }
    let accum = upper_accum(cm.rb_mut(), beta);
    let (rect, upper) = (BlockStructure::Rectangular, BlockStructure::TriangularUpper);
    triangular::matmul(cm.rb_mut(), upper, accum, av, rect, bv.transpose(), rect, alpha, SEQ);
    triangular::matmul(cm, upper, Accum::Add, bv, rect, av.transpose(), rect, alpha, SEQ);
}

/// Dimension checks shared by `dsyrk_` (no B) and `dsyr2k_` (TRANS = N: A, B are n × k).
fn syr_checks(r: &str, n: c_int, k: c_int, lda: c_int, ldb: Option<c_int>, ldc: c_int) {
    let (p_lda, p_ldc) = if ldb.is_some() { (7, 12) } else { (7, 10) };
    let bad = if n < 0 {
        Some((3, "N < 0"))
    } else if k < 0 {
        Some((4, "K < 0"))
    } else if lda < n.max(1) {
        Some((p_lda, "LDA < max(1, N)"))
    } else if ldb.is_some_and(|l| l < n.max(1)) {
        Some((9, "LDB < max(1, N)"))
    } else if ldc < n.max(1) {
        Some((p_ldc, "LDC < max(1, N)"))
    } else {
        None
    };
    if let Some((p, what)) = bad {
        blas_abort(illegal(r, p, what));
    }
}

/// Applies β to the upper triangle and says how the product then enters it.
fn upper_accum(c: MatMut<'_, f64>, beta: f64) -> Accum {
    if beta == 0.0 {
        Accum::Replace
    } else {
        scale(c, beta, Part::Upper);
        Accum::Add
    }
}

/// Cholesky factorisation A = L·Lᵀ of the lower triangle (UPLO = L); the strict upper
/// triangle of A is neither read nor written. INFO = i > 0: the leading minor of order i is
/// not positive definite (A is then left unchanged).
///
/// # Safety
/// Fortran ABI: every pointer valid for the sizes the arguments describe.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dpotrf_(
    uplo: *const c_char,
    n: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    info: *mut c_int,
) {
    const R: &str = "DPOTRF";
    // SAFETY: scalar arguments are valid pointers.
    let (up, n, lda) = unsafe { (flag(uplo), *n, *lda) };
    let code = if up != b'L' && up != b'U' {
        illegal(R, 1, "UPLO")
    } else if up == b'U' {
        unimplemented(R, 1, "UPLO = 'U' (L is)")
    } else if n < 0 {
        illegal(R, 2, "N < 0")
    } else if lda < n.max(1) {
        illegal(R, 4, "LDA < max(1, N)")
    } else {
        0
    };
    if code != 0 || n == 0 {
        // SAFETY: INFO is a valid pointer.
        unsafe { *info = code };
        return;
    }
    let n = n as usize;
    // SAFETY: sizes validated; A is exclusively ours during the call.
    let mut av = unsafe { view_mut(a, n, n, lda as usize) };
    // Factor a copy of the lower triangle: faer's kernel may use the other triangle as scratch.
    let mut l = Mat::<f64>::zeros(n, n);
    for j in 0..n {
        for i in j..n {
            l[(i, j)] = av[(i, j)];
        }
    }
    use faer::linalg::cholesky::llt::factor;
    let mut mem = MemBuffer::new(factor::cholesky_in_place_scratch::<f64>(n, SEQ, Default::default()));
    let res = factor::cholesky_in_place(
        l.as_mut(),
        Default::default(),
        SEQ,
        MemStack::new(&mut mem),
        Default::default(),
    );
    let code = match res {
        Ok(_) => {
            for j in 0..n {
                for i in j..n {
                    av[(i, j)] = l[(i, j)];
                }
            }
            0
        }
        Err(factor::LltError::NonPositivePivot { index }) => index as c_int + 1,
    };
    // SAFETY: INFO is a valid pointer.
    unsafe { *info = code };
}

/// Solves A·X = B with A = L·Lᵀ from `dpotrf_` (UPLO = L; only the lower triangle of A is read).
///
/// # Safety
/// Fortran ABI: every pointer valid for the sizes the arguments describe.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn dpotrs_(
    uplo: *const c_char,
    n: *const c_int,
    nrhs: *const c_int,
    a: *const f64,
    lda: *const c_int,
    b: *mut f64,
    ldb: *const c_int,
    info: *mut c_int,
) {
    const R: &str = "DPOTRS";
    // SAFETY: scalar arguments are valid pointers.
    let (up, n, nrhs, lda, ldb) = unsafe { (flag(uplo), *n, *nrhs, *lda, *ldb) };
    let code = if up != b'L' && up != b'U' {
        illegal(R, 1, "UPLO")
    } else if up == b'U' {
        unimplemented(R, 1, "UPLO = 'U' (L is)")
    } else if n < 0 {
        illegal(R, 2, "N < 0")
    } else if nrhs < 0 {
        illegal(R, 3, "NRHS < 0")
    } else if lda < n.max(1) {
        illegal(R, 5, "LDA < max(1, N)")
    } else if ldb < n.max(1) {
        illegal(R, 7, "LDB < max(1, N)")
    } else {
        0
    };
    // SAFETY: INFO is a valid pointer.
    unsafe { *info = code };
    if code != 0 || n == 0 || nrhs == 0 {
        return;
    }
    let (n, nrhs) = (n as usize, nrhs as usize);
    // SAFETY: sizes validated.
    let lv = unsafe { view(a, n, n, lda as usize) };
    let mut bv = unsafe { view_mut(b, n, nrhs, ldb as usize) };
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(lv, bv.rb_mut(), SEQ);
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(lv.transpose(), bv, SEQ);
}

/// All eigenvalues (ascending) and optionally eigenvectors of a symmetric matrix given by its
/// upper triangle (JOBZ ∈ {N, V}, RANGE = A, UPLO = U). VL, VU, IL, IU are not referenced
/// (RANGE = A), ABSTOL is not used (faer's QR iteration converges to full accuracy). A is not
/// modified (LAPACK leaves it unspecified). ISUPPZ reports full support 1..N.
///
/// # Safety
/// Fortran ABI: every pointer valid for the sizes the arguments describe.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn dsyevr_(
    jobz: *const c_char,
    range: *const c_char,
    uplo: *const c_char,
    n: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    _vl: *const f64,
    _vu: *const f64,
    _il: *const c_int,
    _iu: *const c_int,
    _abstol: *const f64,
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
) {
    const R: &str = "DSYEVR";
    // SAFETY: scalar arguments are valid pointers.
    let (jz, rg, up, n, lda, ldz, lwork, liwork) =
        unsafe { (flag(jobz), flag(range), flag(uplo), *n, *lda, *ldz, *lwork, *liwork) };
    let wantz = jz == b'V';
    let query = lwork == -1 || liwork == -1;
    let (min_work, min_iwork) = ((26 * n).max(1), (10 * n).max(1));
    let code = if jz != b'N' && jz != b'V' {
        illegal(R, 1, "JOBZ")
    } else if !matches!(rg, b'A' | b'V' | b'I') {
        illegal(R, 2, "RANGE")
    } else if rg != b'A' {
        unimplemented(R, 2, &format!("RANGE = '{}' (A is)", rg as char))
    } else if up != b'L' && up != b'U' {
        illegal(R, 3, "UPLO")
    } else if up == b'L' {
        unimplemented(R, 3, "UPLO = 'L' (U is)")
    } else if n < 0 {
        illegal(R, 4, "N < 0")
    } else if lda < n.max(1) {
        illegal(R, 6, "LDA < max(1, N)")
    } else if ldz < 1 || (wantz && ldz < n) {
        illegal(R, 15, "LDZ")
    } else if !query && lwork < min_work {
        illegal(R, 18, "LWORK < max(1, 26 N)")
    } else if !query && liwork < min_iwork {
        illegal(R, 20, "LIWORK < max(1, 10 N)")
    } else {
        0
    };
    // SAFETY: INFO is a valid pointer.
    unsafe { *info = code };
    if code != 0 {
        return;
    }
    if query {
        // SAFETY: WORK and IWORK hold at least one element.
        unsafe {
            *work = min_work as f64;
            *iwork = min_iwork;
        }
        return;
    }
    // SAFETY: M is a valid pointer.
    unsafe { *m = n };
    if n == 0 {
        return;
    }
    let n = n as usize;
    // SAFETY: sizes validated. faer reads the lower triangle: that of Aᵀ is A's upper one.
    let at = unsafe { view(a, n, n, lda as usize) }.transpose();
    let mut s = faer::diag::Diag::<f64>::zeros(n);
    let mut u = if wantz { Some(Mat::<f64>::zeros(n, n)) } else { None };
    use faer::linalg::evd;
    let need = if wantz {
        evd::ComputeEigenvectors::Yes
    } else {
        evd::ComputeEigenvectors::No
    };
    let mut mem = MemBuffer::new(evd::self_adjoint_evd_scratch::<f64>(n, need, SEQ, Default::default()));
    let res = evd::self_adjoint_evd(
        at,
        s.as_mut(),
        u.as_mut().map(|u| u.as_mut()),
        SEQ,
        MemStack::new(&mut mem),
        Default::default(),
    );
    if res.is_err() {
        // SAFETY: INFO is a valid pointer.
        unsafe { *info = 1 }; // LAPACK: "internal error"
        return;
    }
    // Ascending order, as LAPACK guarantees (faer documents it too; sorting makes it certain).
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| s[i].total_cmp(&s[j]));
    for (dst, &src) in order.iter().enumerate() {
        // SAFETY: W holds n elements.
        unsafe { *w.add(dst) = s[src] };
    }
    if let Some(u) = u {
        // SAFETY: Z is ldz × n with ldz ≥ n; ISUPPZ holds 2n elements.
        let mut zv = unsafe { view_mut(z, n, n, ldz as usize) };
        for (dst, &src) in order.iter().enumerate() {
            for i in 0..n {
                zv[(i, dst)] = u[(i, src)];
            }
            unsafe {
                *isuppz.add(2 * dst) = 1;
                *isuppz.add(2 * dst + 1) = n as c_int;
            }
        }
    }
}

/// Thin SVD A = U·diag(S)·VT shared by `dgesdd_` and `dgesvd_` (both with the 'S' jobs):
/// S descending (k = min(m, n) values), U m × k at `u` (ldu), VT k × n at `vt` (ldvt).
/// Returns INFO (0, or 1 when faer does not converge).
#[allow(clippy::too_many_arguments)]
unsafe fn thin_svd(
    m: usize,
    n: usize,
    a: *const f64,
    lda: usize,
    s: *mut f64,
    u: *mut f64,
    ldu: usize,
    vt: *mut f64,
    ldvt: usize,
) -> c_int {
    let k = m.min(n);
    // SAFETY: the callers validated the sizes.
    let av = unsafe { view(a, m, n, lda) };
    let mut sd = faer::diag::Diag::<f64>::zeros(k);
    let mut um = Mat::<f64>::zeros(m, k);
    let mut vm = Mat::<f64>::zeros(n, k);
    use faer::linalg::svd;
    let thin = svd::ComputeSvdVectors::Thin;
    let mut mem = MemBuffer::new(svd::svd_scratch::<f64>(m, n, thin, thin, SEQ, Default::default()));
    let res = svd::svd(
        av,
        sd.as_mut(),
        Some(um.as_mut()),
        Some(vm.as_mut()),
        SEQ,
        MemStack::new(&mut mem),
        Default::default(),
    );
    if res.is_err() {
        return 1;
    }
    // Descending order, as LAPACK guarantees.
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&i, &j| sd[j].total_cmp(&sd[i]));
    // SAFETY: U is ldu × k, VT is ldvt × n, S holds k elements.
    let mut uv = unsafe { view_mut(u, m, k, ldu) };
    let mut vtv = unsafe { view_mut(vt, k, n, ldvt) };
    for (dst, &src) in order.iter().enumerate() {
        unsafe { *s.add(dst) = sd[src] };
        for i in 0..m {
            uv[(i, dst)] = um[(i, src)];
        }
        for j in 0..n {
            vtv[(dst, j)] = vm[(j, src)];
        }
    }
    0
}

/// Thin SVD by divide and conquer in LAPACK, here by faer (JOBZ = S). A is not modified
/// (LAPACK leaves it unspecified).
///
/// # Safety
/// Fortran ABI: every pointer valid for the sizes the arguments describe.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn dgesdd_(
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
    _iwork: *mut c_int,
    info: *mut c_int,
) {
    const R: &str = "DGESDD";
    // SAFETY: scalar arguments are valid pointers.
    let (jz, m, n, lda, ldu, ldvt, lwork) = unsafe { (flag(jobz), *m, *n, *lda, *ldu, *ldvt, *lwork) };
    let mn = m.min(n).max(0);
    // LAPACK 3.12's documented minimum for JOBZ = 'S': 4·mn² + 7·mn.
    let min_work = (4 * mn * mn + 7 * mn).max(1);
    let code = if !matches!(jz, b'N' | b'O' | b'S' | b'A') {
        illegal(R, 1, "JOBZ")
    } else if jz != b'S' {
        unimplemented(R, 1, &format!("JOBZ = '{}' (S is)", jz as char))
    } else {
        svd_checks(R, m, n, lda, ldu, ldvt, lwork, min_work, [2, 3, 5, 8, 10, 12])
    };
    unsafe { svd_finish(code, lwork, min_work, m, n, a, lda, s, u, ldu, vt, ldvt, work, info) };
}

/// Thin SVD by QR iteration in LAPACK, here by faer (JOBU = JOBVT = S). A is not modified
/// (LAPACK leaves it unspecified).
///
/// # Safety
/// Fortran ABI: every pointer valid for the sizes the arguments describe.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn dgesvd_(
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
) {
    const R: &str = "DGESVD";
    // SAFETY: scalar arguments are valid pointers.
    let (ju, jv, m, n, lda, ldu, ldvt, lwork) = unsafe { (flag(jobu), flag(jobvt), *m, *n, *lda, *ldu, *ldvt, *lwork) };
    let (mn, mx) = (m.min(n).max(0), m.max(n).max(0));
    // LAPACK's documented minimum: max(1, 3·mn + mx, 5·mn).
    let min_work = (3 * mn + mx).max(5 * mn).max(1);
    let code = if !matches!(ju, b'A' | b'S' | b'O' | b'N') {
        illegal(R, 1, "JOBU")
    } else if !matches!(jv, b'A' | b'S' | b'O' | b'N') {
        illegal(R, 2, "JOBVT")
    } else if ju != b'S' || jv != b'S' {
        unimplemented(
            R,
            1,
            &format!("JOBU = '{}', JOBVT = '{}' (S, S is)", ju as char, jv as char),
        )
    } else {
        svd_checks(R, m, n, lda, ldu, ldvt, lwork, min_work, [3, 4, 6, 9, 11, 13])
    };
    unsafe { svd_finish(code, lwork, min_work, m, n, a, lda, s, u, ldu, vt, ldvt, work, info) };
}

/// Dimension checks of the thin SVDs; `p` holds the argument numbers of M, N, LDA, LDU, LDVT,
/// LWORK.
#[allow(clippy::too_many_arguments)]
fn svd_checks(
    r: &str,
    m: c_int,
    n: c_int,
    lda: c_int,
    ldu: c_int,
    ldvt: c_int,
    lwork: c_int,
    min_work: c_int,
    p: [i32; 6],
) -> c_int {
    if m < 0 {
        illegal(r, p[0], "M < 0")
    } else if n < 0 {
        illegal(r, p[1], "N < 0")
    } else if lda < m.max(1) {
        illegal(r, p[2], "LDA < max(1, M)")
    } else if ldu < m.max(1) {
        illegal(r, p[3], "LDU < max(1, M)")
    } else if ldvt < m.min(n).max(1) {
        illegal(r, p[4], "LDVT < max(1, min(M, N))")
    } else if lwork != -1 && lwork < min_work {
        illegal(r, p[5], "LWORK below the documented minimum")
    } else {
        0
    }
}

/// Writes INFO, answers a workspace query, or computes the thin SVD.
#[allow(clippy::too_many_arguments)]
unsafe fn svd_finish(
    code: c_int,
    lwork: c_int,
    min_work: c_int,
    m: c_int,
    n: c_int,
    a: *const f64,
    lda: c_int,
    s: *mut f64,
    u: *mut f64,
    ldu: c_int,
    vt: *mut f64,
    ldvt: c_int,
    work: *mut f64,
    info: *mut c_int,
) {
    // SAFETY (whole function): pointers as validated by the caller's checks.
    unsafe { *info = code };
    if code != 0 {
        return;
    }
    if lwork == -1 {
        unsafe { *work = min_work as f64 };
        return;
    }
    if m == 0 || n == 0 {
        return;
    }
    let r = unsafe {
        thin_svd(
            m as usize,
            n as usize,
            a,
            lda as usize,
            s,
            u,
            ldu as usize,
            vt,
            ldvt as usize,
        )
    };
    unsafe { *info = r };
}

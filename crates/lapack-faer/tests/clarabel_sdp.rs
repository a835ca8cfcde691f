//! clarabel's own SDP test problems (ported from clarabel 0.11.1 `tests/basic_sdp.rs` and
//! `tests/sdp_chordal.rs`) and SDPs with known optima on PSD cones of size 4–8, the sizes at
//! which clarabel calls `dpotrf_`, `dsyevr_` and `dgesdd_` (below 4 it uses closed forms and
//! only the BLAS-3 products).
//!
//! The known optima come from an independent eigen-solver (nalgebra's symmetric QR):
//! min ⟨C, X⟩ s.t. tr X = 1, X ⪰ 0 is λmin(C); min t s.t. t I − C ⪰ 0 is λmax(C); the nearest
//! PSD matrix to C in the Frobenius norm clips C's negative eigenvalues. A wrong √2 in the svec
//! convention, a wrong eigenvalue or a wrong Cholesky factor changes these optima.
#![allow(non_snake_case)]

use clarabel::algebra::*;
use clarabel::solver::*;
use lapack_faer as _; // the provider of the Fortran symbols

fn settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    }
}

fn solve(
    P: &CscMatrix<f64>,
    q: &[f64],
    A: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> DefaultSolver<f64> {
    let mut s = DefaultSolver::new(P, q, A, b, cones, settings()).expect("well-formed test problem");
    s.solve();
    s
}

// ---- ported from clarabel 0.11.1 tests/basic_sdp.rs ----

/// (P, q, A, b, cones).
type Problem = (
    CscMatrix<f64>,
    Vec<f64>,
    CscMatrix<f64>,
    Vec<f64>,
    Vec<SupportedConeT<f64>>,
);

fn basic_sdp_data() -> Problem {
    let P = CscMatrix::identity(6);
    let A = CscMatrix::identity(6);
    let c = vec![0.0; 6];
    let b = vec![-3., 1., 4., 1., 2., 5.];
    (P, c, A, b, vec![PSDTriangleConeT(3)])
}

const BASIC_REFSOL: [f64; 6] = [
    -3.0729833267361095,
    0.3696004167288786,
    -0.022226685581313674,
    0.31441213129613066,
    -0.026739700851545107,
    -0.016084530571308823,
];
const BASIC_REFOBJ: f64 = 4.840076866013861;

#[test]
fn clarabel_basic_sdp_feasible() {
    let (P, c, A, b, cones) = basic_sdp_data();
    let s = solve(&P, &c, &A, &b, &cones);
    assert_eq!(s.solution.status, SolverStatus::Solved);
    assert!(s.solution.x.dist(&BASIC_REFSOL) <= 1e-6);
    assert!((s.info.cost_primal - BASIC_REFOBJ).abs() <= 1e-6);
}

#[test]
fn clarabel_basic_sdp_empty_cone() {
    let (P, c, A, b, mut cones) = basic_sdp_data();
    cones.push(PSDTriangleConeT(0));
    let s = solve(&P, &c, &A, &b, &cones);
    assert_eq!(s.solution.status, SolverStatus::Solved);
    assert!(s.solution.x.dist(&BASIC_REFSOL) <= 1e-6);
    assert!((s.info.cost_primal - BASIC_REFOBJ).abs() <= 1e-6);
}

#[test]
fn clarabel_basic_sdp_primal_infeasible() {
    let (P, c, A, mut b, mut cones) = basic_sdp_data();
    let mut A2 = A.clone();
    A2.negate();
    let A = CscMatrix::vcat(&A, &A2).unwrap();
    b.extend(vec![0.0; b.len()]);
    cones.push(cones[0].clone());
    let s = solve(&P, &c, &A, &b, &cones);
    assert_eq!(s.solution.status, SolverStatus::PrimalInfeasible);
}

// ---- ported from clarabel 0.11.1 tests/sdp_chordal.rs (a 6×6 PSD cone: LAPACK paths) ----

#[test]
fn clarabel_sdp_chordal() {
    let r2 = std::f64::consts::SQRT_2;
    let P = CscMatrix::new(8, 8, vec![0; 9], vec![], vec![]);
    let q = vec![-1.0, -0.0, -0.0, -0.0, -0.0, -0.0, -0.0, -0.0];
    let A = CscMatrix::new(
        28,
        8,
        vec![0, 1, 4, 5, 8, 9, 10, 13, 16],
        vec![24, 7, 10, 22, 8, 12, 15, 25, 9, 13, 18, 21, 26, 0, 23, 27],
        vec![
            -1.0, -r2, -1.0, -1.0, -r2, -r2, -1.0, -1.0, -r2, -r2, -r2, -1.0, -1.0, -1.0, -1.0, -1.0,
        ],
    );
    let mut b = vec![0.0; 28];
    b[1..7].copy_from_slice(&[3.0, 2. * r2, 2.0, r2, r2, 3.0]);
    let cones = vec![
        NonnegativeConeT(1),
        PSDTriangleConeT(6),
        PowerConeT(1.0 / 3.0),
        PowerConeT(0.5),
    ];
    let mut objectives = Vec::new();
    for compact in [false, true] {
        for complete_dual in [false, true] {
            for merge in ["clique_graph", "parent_child", "none"] {
                let st = DefaultSettings {
                    verbose: false,
                    chordal_decomposition_enable: true,
                    chordal_decomposition_compact: compact,
                    chordal_decomposition_complete_dual: complete_dual,
                    chordal_decomposition_merge_method: merge.to_string(),
                    max_iter: 50,
                    ..DefaultSettings::default()
                };
                let mut s = DefaultSolver::new(&P, &q, &A, &b, &cones, st).unwrap();
                s.solve();
                assert_eq!(
                    s.solution.status,
                    SolverStatus::Solved,
                    "{compact} {complete_dual} {merge}"
                );
                objectives.push(s.solution.obj_val);
            }
        }
    }
    // Every decomposition variant solves the same problem: the optima agree.
    let o0 = objectives[0];
    assert!(
        objectives.iter().all(|o| (o - o0).abs() <= 1e-6 * o0.abs().max(1.0)),
        "{objectives:?}"
    );
}

// ---- SDPs with known optima ----

/// Deterministic pseudo-random numbers in [-1, 1) (SplitMix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn random_sym(n: usize, rng: &mut Rng) -> nalgebra::DMatrix<f64> {
    let mut c = nalgebra::DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        for i in 0..=j {
            let x = rng.next();
            c[(i, j)] = x;
            c[(j, i)] = x;
        }
    }
    c
}

/// svec index of (i, j), i ≤ j: upper triangle column by column.
fn svec_index(i: usize, j: usize) -> usize {
    j * (j + 1) / 2 + i
}

/// svec of a symmetric matrix: off-diagonals times √2, so that svec(X)·svec(Y) = ⟨X, Y⟩.
fn svec(c: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    let n = c.nrows();
    let mut v = vec![0.0; n * (n + 1) / 2];
    for j in 0..n {
        for i in 0..=j {
            v[svec_index(i, j)] = if i == j {
                c[(i, j)]
            } else {
                std::f64::consts::SQRT_2 * c[(i, j)]
            };
        }
    }
    v
}

fn eigenvalues(c: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    let mut e: Vec<f64> = c.clone().symmetric_eigenvalues().iter().copied().collect();
    e.sort_by(f64::total_cmp);
    e
}

#[test]
fn min_trace_inner_product_is_lambda_min() {
    let mut rng = Rng(1);
    for n in 4..=8 {
        for _ in 0..3 {
            let c = random_sym(n, &mut rng);
            let nv = n * (n + 1) / 2;
            // x = svec(X); q·x = ⟨C, X⟩; rows: tr X = 1 (zero cone), svec(X) ∈ PSD (s = 0 − (−I) x).
            let q = svec(&c);
            let (mut I, mut J, mut V) = (Vec::new(), Vec::new(), Vec::new());
            for k in 0..n {
                I.push(0);
                J.push(svec_index(k, k));
                V.push(1.0);
            }
            for k in 0..nv {
                I.push(1 + k);
                J.push(k);
                V.push(-1.0);
            }
            let A = CscMatrix::new_from_triplets(1 + nv, nv, I, J, V);
            let mut b = vec![0.0; 1 + nv];
            b[0] = 1.0;
            let s = solve(
                &CscMatrix::zeros((nv, nv)),
                &q,
                &A,
                &b,
                &[ZeroConeT(1), PSDTriangleConeT(n)],
            );
            assert_eq!(s.solution.status, SolverStatus::Solved);
            let want = eigenvalues(&c)[0];
            assert!(
                (s.solution.obj_val - want).abs() <= 1e-7,
                "n = {n}: {} vs λmin {want}",
                s.solution.obj_val
            );
        }
    }
}

#[test]
fn min_t_with_t_identity_above_c_is_lambda_max() {
    let mut rng = Rng(2);
    for n in 4..=8 {
        let c = random_sym(n, &mut rng);
        let nv = n * (n + 1) / 2;
        // s = svec(t I − C) = b − A t with A = −svec(I), b = −svec(C).
        let eye = svec(&nalgebra::DMatrix::identity(n, n));
        let A = CscMatrix::new_from_triplets(nv, 1, (0..nv).collect(), vec![0; nv], eye.iter().map(|x| -x).collect());
        let b: Vec<f64> = svec(&c).iter().map(|x| -x).collect();
        let s = solve(&CscMatrix::zeros((1, 1)), &[1.0], &A, &b, &[PSDTriangleConeT(n)]);
        assert_eq!(s.solution.status, SolverStatus::Solved);
        let want = *eigenvalues(&c).last().unwrap();
        assert!(
            (s.solution.x[0] - want).abs() <= 1e-7,
            "n = {n}: {} vs λmax {want}",
            s.solution.x[0]
        );
    }
}

#[test]
fn nearest_psd_matrix_clips_negative_eigenvalues() {
    let mut rng = Rng(3);
    for n in 4..=7 {
        let c = random_sym(n, &mut rng);
        let nv = n * (n + 1) / 2;
        // x = (τ, svec X): min τ s.t. (τ, svec X − svec C) ∈ SOC (‖X − C‖_F ≤ τ), svec X ∈ PSD.
        let (mut I, mut J, mut V) = (vec![0], vec![0], vec![-1.0]);
        for k in 0..nv {
            I.push(1 + k);
            J.push(1 + k);
            V.push(-1.0);
            I.push(1 + nv + k);
            J.push(1 + k);
            V.push(-1.0);
        }
        let A = CscMatrix::new_from_triplets(1 + 2 * nv, 1 + nv, I, J, V);
        let mut b = vec![0.0; 1 + 2 * nv];
        for (k, x) in svec(&c).into_iter().enumerate() {
            b[1 + k] = -x;
        }
        let mut q = vec![0.0; 1 + nv];
        q[0] = 1.0;
        let s = solve(
            &CscMatrix::zeros((1 + nv, 1 + nv)),
            &q,
            &A,
            &b,
            &[SecondOrderConeT(1 + nv), PSDTriangleConeT(n)],
        );
        assert_eq!(s.solution.status, SolverStatus::Solved);
        let e = c.clone().symmetric_eigen();
        let want = e.eigenvalues.iter().map(|l| l.min(0.0).powi(2)).sum::<f64>().sqrt();
        assert!(
            (s.solution.x[0] - want).abs() <= 1e-7,
            "n = {n}: {} vs {want}",
            s.solution.x[0]
        );
        // The projection itself: V max(Λ, 0) Vᵀ.
        let lam = nalgebra::DMatrix::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0)));
        let proj = &e.eigenvectors * lam * e.eigenvectors.transpose();
        let got: Vec<f64> = s.solution.x[1..].to_vec();
        let want_x = svec(&proj);
        // For the projection X* onto a convex set and any X in it, ‖X − C‖² ≥ ‖X* − C‖² +
        // ‖X − X*‖²: the suboptimality of the returned X bounds its distance from X* (svec
        // norms are Frobenius norms). The √ makes an IPM's argmin far less accurate than its
        // optimum, so this bound, not 1e-7, is the honest tolerance.
        let d2 = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
        let sub = d2(&got, &svec(&c)) - want * want;
        let err2 = d2(&got, &want_x);
        assert!(
            err2 <= sub.max(0.0) + 1e-12,
            "n = {n}: ‖X − X*‖² = {err2} > suboptimality {sub}"
        );
        assert!(err2.sqrt() <= 1e-3, "n = {n}: projection differs by {}", err2.sqrt());
    }
}

#[test]
fn psd_matrix_with_negative_trace_is_primal_infeasible() {
    let n = 5;
    let nv = n * (n + 1) / 2;
    let (mut I, mut J, mut V) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..n {
        I.push(0);
        J.push(svec_index(k, k));
        V.push(1.0);
    }
    for k in 0..nv {
        I.push(1 + k);
        J.push(k);
        V.push(-1.0);
    }
    let A = CscMatrix::new_from_triplets(1 + nv, nv, I, J, V);
    let mut b = vec![0.0; 1 + nv];
    b[0] = -1.0;
    let s = solve(
        &CscMatrix::zeros((nv, nv)),
        &vec![0.0; nv],
        &A,
        &b,
        &[ZeroConeT(1), PSDTriangleConeT(n)],
    );
    assert_eq!(s.solution.status, SolverStatus::PrimalInfeasible);
}

//! Unit tests of the formulation without solving: the program evaluated at chosen points,
//! s = b − A·x, must equal the matrices it stands for (computed independently from the columns),
//! which pins the svec convention (order and √2), the SOC form of 2 × 2 LMIs, the scaling and
//! the objective maps.

use super::formulation::{ConicProblem, GainProblem, Goal, SampleColumns, build};
use super::{Structure, rescale_kv};
use crate::linalg::conic::svec_positions;
use clarabel::solver::SupportedConeT;
use nalgebra::DMatrix;
use proptest::prelude::*;

/// s = b − A·x.
fn slack(p: &ConicProblem, x: &[f64]) -> Vec<f64> {
    let mut s = p.b.clone();
    for (col, &xv) in x.iter().enumerate() {
        for idx in p.a.colptr[col]..p.a.colptr[col + 1] {
            s[p.a.rowval[idx]] -= p.a.nzval[idx] * xv;
        }
    }
    s
}

/// The slack split by cone.
fn blocks<'a>(p: &ConicProblem, s: &'a [f64]) -> Vec<(&'a [f64], SupportedConeT<f64>)> {
    let mut out = Vec::new();
    let mut o = 0;
    for c in &p.cones {
        let d = match c {
            SupportedConeT::NonnegativeConeT(d) | SupportedConeT::SecondOrderConeT(d) => *d,
            SupportedConeT::PSDTriangleConeT(m) => m * (m + 1) / 2,
            other => panic!("unexpected cone {other:?}"),
        };
        out.push((&s[o..o + d], c.clone()));
        o += d;
    }
    assert_eq!(o, s.len(), "cones cover every row");
    out
}

/// The symmetric matrix of an svec (off-diagonals divided by √2).
fn unsvec(v: &[f64], m: usize) -> DMatrix<f64> {
    let mut x = DMatrix::zeros(m, m);
    for (e, &(i, j)) in svec_positions(m).iter().enumerate() {
        let val = if i == j { v[e] } else { v[e] / std::f64::consts::SQRT_2 };
        x[(i, j)] = val;
        x[(j, i)] = val;
    }
    x
}

fn cols_from(m: usize, n: usize, v: &[f64], k: usize) -> SampleColumns {
    SampleColumns::new(m, n, v.iter().copied().cycle().take(m * n * k).collect()).unwrap()
}

fn random_w(n: usize, v: &[f64], full: bool) -> DMatrix<f64> {
    // Positive diagonal in [0.5, 1.5]·1e-3, small symmetric off-diagonal when full.
    let mut it = v.iter().copied().cycle();
    let mut w = DMatrix::zeros(n, n);
    for j in 0..n {
        w[(j, j)] = 1e-3 * (1.0 + 0.5 * it.next().unwrap_or(0.0));
        if full {
            for i in 0..j {
                let x = 1e-4 * it.next().unwrap_or(0.0);
                w[(i, j)] = x;
                w[(j, i)] = x;
            }
        }
    }
    w
}

fn assert_close(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64, what: &str) {
    let err = (a - b).amax();
    assert!(err <= tol, "{what}: differs by {err:e} (tolerance {tol:e})\n{a}\n{b}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, .. ProptestConfig::default() })]

    /// Stiffest, PSD cones: each sample gives svec((S_k − cI)/σ_ref) and svec((tI − S_k)/σ_ref),
    /// then the bounds (w − w_lo)/w_ref, (w_hi − w)/w_ref.
    #[test]
    fn stiffest_rows_are_the_lmis(
        m in prop_oneof![Just(2usize), Just(3), Just(6)], n in 1usize..6, k in 1usize..4,
        full in any::<bool>(), soc in any::<bool>(), v in proptest::collection::vec(-1.0f64..1.0, 40),
    ) {
        let cols = cols_from(m, n, &v, k);
        let (lo, hi, w0) = (vec![1e-4; n], vec![1e-2; n], vec![1e-3; n]);
        let c = 2e-4;
        let structure = if full { Structure::Full } else { Structure::Diagonal };
        let spec = GainProblem { goal: Goal::Stiffest, structure, sigma_req_m_per_n: c, w_lo: &lo, w_hi: &hi, w0: &w0, lmi2_as_soc: soc };
        let p = build(&cols, &spec);
        prop_assert!(p.layout.fixed_joints().is_empty());
        let w = random_w(n, &v[7..], full);
        let t = 3e-3;
        let x = p.layout.variables(&w, t, &[]);
        assert_close(&p.layout.compliance(&x), &w, 1e-18, "layout round trip");
        let s = slack(&p, &x);
        let bl = blocks(&p, &s);
        let sr = p.layout.sigma_ref;
        let eye = DMatrix::<f64>::identity(m, m);
        for kk in 0..k {
            let sk = cols.sensitivity(kk, &w);
            for (idx, want) in [(2 * kk, (&sk - &eye * c) / sr), (2 * kk + 1, (&eye * t - &sk) / sr)] {
                let (blk, cone) = &bl[idx];
                let tol = 1e-12 * want.amax().max(1.0);
                match cone {
                    SupportedConeT::PSDTriangleConeT(d) => {
                        prop_assert_eq!(*d, m);
                        prop_assert!(!(soc && m == 2), "2 × 2 LMIs are SOCs when asked");
                        assert_close(&unsvec(blk, m), &want, tol, "PSD block");
                    }
                    SupportedConeT::SecondOrderConeT(3) => {
                        prop_assert!(soc && m == 2);
                        let (a, b, cc) = (want[(0, 0)], want[(0, 1)], want[(1, 1)]);
                        prop_assert!((blk[0] - (a + cc)).abs() <= tol && (blk[1] - 2.0 * b).abs() <= tol && (blk[2] - (a - cc)).abs() <= tol);
                        // In the cone exactly when the 2 × 2 matrix is PSD.
                        let lmin = want.clone().symmetric_eigenvalues().min();
                        let in_cone = blk[0] - (blk[1] * blk[1] + blk[2] * blk[2]).sqrt();
                        prop_assert!(in_cone.signum() == lmin.signum() || lmin.abs() <= tol);
                    }
                    other => prop_assert!(false, "unexpected cone {:?}", other),
                }
            }
        }
        // Bounds.
        let rest = &bl[2 * k..];
        if full {
            let wr = p.layout.w_ref;
            let dlo = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&lo));
            let dhi = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&hi));
            let wants = [(&w - &dlo) / wr, (&dhi - &w) / wr];
            prop_assert_eq!(rest.len(), 2);
            for ((blk, cone), want) in rest.iter().zip(wants) {
                match cone {
                    SupportedConeT::PSDTriangleConeT(d) => assert_close(&unsvec(blk, *d), &want, 1e-12, "bound block"),
                    SupportedConeT::NonnegativeConeT(1) => prop_assert!((blk[0] - want[(0, 0)]).abs() <= 1e-12),
                    SupportedConeT::SecondOrderConeT(3) => prop_assert!((blk[0] - (want[(0, 0)] + want[(1, 1)])).abs() <= 1e-12),
                    other => prop_assert!(false, "unexpected cone {:?}", other),
                }
            }
        } else {
            prop_assert_eq!(rest.len(), 1);
            let (blk, _) = &rest[0];
            for i in 0..n {
                prop_assert!((blk[2 * i] - (w[(i, i)] - lo[i]) / p.layout.w_ref).abs() <= 1e-12);
                prop_assert!((blk[2 * i + 1] - (hi[i] - w[(i, i)]) / p.layout.w_ref).abs() <= 1e-12);
            }
        }
        // Objective: q·x maps to t.
        let qx: f64 = p.q.iter().zip(&x).map(|(a, b)| a * b).sum();
        prop_assert!((p.layout.objective(qx) - t).abs() <= 1e-15);
    }

    /// Target: (τ_k, svec(S_k − C*)/σ_ref) per sample, and the objective Σ τ_k; nominal:
    /// Σ w_i/w0_i; largest certifiable: the lower LMI with c as a variable, objective c.
    #[test]
    fn target_nominal_and_max_rows(
        m in prop_oneof![Just(2usize), Just(3)], n in 2usize..5, k in 1usize..4, v in proptest::collection::vec(-1.0f64..1.0, 40),
    ) {
        let cols = cols_from(m, n, &v, k);
        let (lo, hi) = (vec![1e-4; n], vec![1e-2; n]);
        let w0: Vec<f64> = (0..n).map(|i| 1e-3 * (1.0 + i as f64)).collect();
        let cstar = DMatrix::from_fn(m, m, |i, j| 1e-4 * (1.0 + (i + j) as f64));
        let w = random_w(n, &v[3..], false);
        let spec = GainProblem { goal: Goal::Target(cstar.clone()), structure: Structure::Diagonal, sigma_req_m_per_n: 1e-4,
            w_lo: &lo, w_hi: &hi, w0: &w0, lmi2_as_soc: false };
        let p = build(&cols, &spec);
        let tau: Vec<f64> = (0..k).map(|kk| (cols.sensitivity(kk, &w) - &cstar).norm()).collect();
        let x = p.layout.variables(&w, 0.0, &tau);
        let s = slack(&p, &x);
        let bl = blocks(&p, &s);
        for kk in 0..k {
            let (blk, cone) = &bl[2 * kk + 1];
            prop_assert!(matches!(cone, SupportedConeT::SecondOrderConeT(d) if *d == 1 + m * (m + 1) / 2));
            let want = (cols.sensitivity(kk, &w) - &cstar) / p.layout.sigma_ref;
            assert_close(&unsvec(&blk[1..], m), &want, 1e-12, "target block");
            // Frobenius norm = svec norm: τ_k sits exactly on the cone's boundary.
            let norm = blk[1..].iter().map(|x| x * x).sum::<f64>().sqrt();
            prop_assert!((blk[0] - norm).abs() <= 1e-12 * norm.max(1.0));
        }
        let qx: f64 = p.q.iter().zip(&x).map(|(a, b)| a * b).sum();
        let want: f64 = tau.iter().sum();
        prop_assert!((p.layout.objective(qx) - want).abs() <= 1e-12 * want);

        let spec = GainProblem { goal: Goal::Nominal, ..spec.clone() };
        let p = build(&cols, &spec);
        let x = p.layout.variables(&w, 0.0, &[]);
        let qx: f64 = p.q.iter().zip(&x).map(|(a, b)| a * b).sum();
        let want: f64 = (0..n).map(|i| w[(i, i)] / w0[i]).sum();
        prop_assert!((p.layout.objective(qx) - want).abs() <= 1e-12 * want);

        let spec = GainProblem { goal: Goal::MaxCertifiable, ..spec };
        let p = build(&cols, &spec);
        let c = 5e-5;
        let x = p.layout.variables(&w, c, &[]);
        let s = slack(&p, &x);
        let bl = blocks(&p, &s);
        let want = (cols.sensitivity(0, &w) - DMatrix::<f64>::identity(m, m) * c) / p.layout.sigma_ref;
        assert_close(&unsvec(bl[0].0, m), &want, 1e-12, "max-certifiable block");
        let qx: f64 = p.q.iter().zip(&x).map(|(a, b)| a * b).sum();
        prop_assert!((p.layout.objective(qx) - c).abs() <= 1e-15);
    }
}

#[test]
fn zero_columns_and_equal_bounds_fix_the_joint() {
    // Joint 1's column is zero at every sample; joint 2 has Kp_min = Kp_max.
    let m = 2;
    let data = vec![
        1.0, 0.5, 0.0, 0.0, 0.2, 0.9, // sample 0: columns 0, 1, 2
        0.8, -0.4, 0.0, 0.0, -0.3, 0.7, // sample 1
    ];
    let cols = SampleColumns::new(m, 3, data).unwrap();
    let (lo, hi, w0) = (vec![1e-4, 1e-4, 2e-3], vec![1e-2, 1e-2, 2e-3], vec![1e-3, 5e-2, 1e-3]);
    let spec = GainProblem {
        goal: Goal::Stiffest,
        structure: Structure::Full,
        sigma_req_m_per_n: 1e-4,
        w_lo: &lo,
        w_hi: &hi,
        w0: &w0,
        lmi2_as_soc: true,
    };
    let p = build(&cols, &spec);
    assert_eq!(p.layout.fixed_joints(), vec![1, 2]);
    // w0 of joint 1 is clamped into its bounds; joint 2 takes its only admissible value.
    assert_eq!(p.layout.fixed[1], Some(1e-2));
    assert_eq!(p.layout.fixed[2], Some(2e-3));
    assert_eq!(p.layout.entries, vec![(0, 0)]);
    // The fixed joint's contribution is the constant part of the rows.
    let w = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![3e-3, 1e-2, 2e-3]));
    let x = p.layout.variables(&w, 1e-2, &[]);
    let s = slack(&p, &x);
    let want = (cols.sensitivity(1, &w) - DMatrix::<f64>::identity(2, 2) * 1e-4) / p.layout.sigma_ref;
    // Sample 1's lower LMI is the third cone (two per sample), an SOC (a + c, 2b, a − c).
    let o = 6;
    assert!((s[o] - (want[(0, 0)] + want[(1, 1)])).abs() < 1e-12);
    assert!((s[o + 1] - 2.0 * want[(0, 1)]).abs() < 1e-12);
}

#[test]
fn sample_columns_reject_bad_shapes() {
    assert!(SampleColumns::new(2, 2, vec![]).is_err());
    assert!(SampleColumns::new(7, 2, vec![0.0; 14]).is_err());
    assert!(SampleColumns::new(2, 2, vec![0.0; 5]).is_err());
    assert!(SampleColumns::new(2, 2, vec![f64::NAN, 0.0, 0.0, 0.0]).is_err());
    let c = SampleColumns::new(2, 2, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]).unwrap();
    assert_eq!((c.samples(), c.column(1, 0)), (2, &[5.0, 6.0][..]));
}

#[test]
fn kv_rescaling_keeps_the_damping_ratio() {
    let (kv0, kp0, kp) = ([35.0, 13.1], [315.0, 111.0], [1260.0, 27.75]);
    let kv = rescale_kv(&kv0, &kp0, &kp);
    // Kp × 4 → Kv × 2; Kp / 4 → Kv / 2.
    assert!((kv[0] - 70.0).abs() < 1e-12 && (kv[1] - 6.55).abs() < 1e-12);
    // ζ = Kv / (2 √(Kp I)) is unchanged for any inertia I.
    for inertia in [0.1, 2.0] {
        for i in 0..2 {
            let z0 = kv0[i] / (2.0 * (kp0[i] * inertia).sqrt());
            let z = kv[i] / (2.0 * (kp[i] * inertia).sqrt());
            assert!((z - z0).abs() < 1e-12 * z0);
        }
    }
}

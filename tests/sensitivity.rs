//! Sensitivity identities (eqs. 14, 17–19): V = S⁻¹ = J⁻ᵀ Kp J⁻¹, σ(S)·σ(V) = 1, the paper's
//! misprint is not the inverse, σ(J) and manipulability against an SVD, the structured gain
//! against a direct solve, on the UMN arm, the Panda and a 6-row task.

use gaincert::analysis::metrics::{SensitivityProblem, evaluate, sensitivity, stiffness_v, structured_gain};
use gaincert::kinematics::{Jacobian, TaskSpace, jacobian};
use gaincert::model::{Chain, robot_json, urdf};
use nalgebra::{DMatrix, Matrix2, SMatrix, Vector2};
use proptest::prelude::*;
use std::path::Path;

fn umn() -> Chain {
    let p = Path::new("specs/umn/robot.json");
    robot_json::load(p, &std::fs::read_to_string(p).unwrap()).unwrap()
}

fn panda() -> Chain {
    let p = Path::new("specs/panda/panda.urdf");
    urdf::load(
        p,
        &std::fs::read_to_string(p).unwrap(),
        "panda_link0",
        "panda_hand_tcp",
        [0.0; 3],
    )
    .unwrap()
}

/// The task Jacobian as a dynamic matrix (rows = task dim), for independent nalgebra checks.
fn task_jacobian(task: &TaskSpace, j: &Jacobian) -> DMatrix<f64> {
    let m = task.dim();
    gaincert::with_task_dim!(task, M => {
        DMatrix::from_fn(m, j.n, |r, c| task.column::<M>(&j.lin[c], &j.ang[c])[r])
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn umn_v_is_inverse_and_paper_misprint_is_not(q1 in -3.0f64..3.0, q2 in 0.2f64..2.9, sign in prop::bool::ANY) {
        let chain = umn();
        let q = [q1, if sign { q2 } else { -q2 }];
        let kp = Matrix2::new(315.0, 0.0, 0.0, 111.0);
        let mut j = Jacobian::default();
        jacobian(&chain, &q, &mut j);
        let jm = Matrix2::new(j.lin[0].x, j.lin[1].x, j.lin[0].y, j.lin[1].y);
        // Closed form of the planar 2R: x = l1 c1 + l2 c12, y = l1 s1 + l2 s12.
        let (l1, l2) = (0.388, 0.398);
        let j_ref = Matrix2::new(
            -l1 * q[0].sin() - l2 * (q[0] + q[1]).sin(), -l2 * (q[0] + q[1]).sin(),
            l1 * q[0].cos() + l2 * (q[0] + q[1]).cos(), l2 * (q[0] + q[1]).cos(),
        );
        prop_assert!((jm - j_ref).norm() < 1e-12);
        let s: SMatrix<f64, 2, 2> = sensitivity::<2>(&TaskSpace::PlanarXy, &[1.0 / 315.0, 1.0 / 111.0], &j);
        let s_ref = j_ref * kp.try_inverse().unwrap() * j_ref.transpose();
        prop_assert!((s - s_ref).norm() < 1e-15);
        let v = stiffness_v(&s).unwrap();
        let jinv = j_ref.try_inverse().unwrap();
        let v_ref = jinv.transpose() * kp * jinv; // J⁻ᵀ Kp J⁻¹
        prop_assert!((v - v_ref).norm() <= 1e-9 * v_ref.norm(), "{v} vs {v_ref}");
        // σmax(V)·σmin(S) = 1 and σmin(V)·σmax(S) = 1.
        let es = s.symmetric_eigenvalues();
        let ev = v.symmetric_eigenvalues();
        prop_assert!((ev.max() * es.min() - 1.0).abs() < 1e-9);
        prop_assert!((ev.min() * es.max() - 1.0).abs() < 1e-9);
        // The paper's Jᵀ Kp J⁻¹ (eqs. 16–17) is not the inverse of S.
        let misprint = j_ref.transpose() * kp * jinv;
        prop_assert!((s * misprint - Matrix2::identity()).norm() > 1e-3);
    }

    #[test]
    fn metrics_match_svd_and_direct_solve_panda(q in proptest::collection::vec(-2.5f64..2.5, 7), l in 0.1f64..1.0, full in prop::bool::ANY) {
        let chain = panda();
        let task = if full { TaskSpace::Full { characteristic_length_m: l } } else { TaskSpace::Translation };
        let kp = [600.0, 600.0, 500.0, 450.0, 120.0, 100.0, 50.0];
        let mut dir = vec![0.0; task.dim()];
        dir[0] = 0.6;
        dir[2] = 0.8;
        let prob = SensitivityProblem { task, compliance: kp.iter().map(|k| 1.0 / k).collect(), directions: vec![dir.clone()] };
        let mut jac = Jacobian::default();
        let m = gaincert::with_task_dim!(task, M => evaluate::<M>(&chain, &prob, &prob.projector::<M>(), &q, &mut jac));
        let jt = task_jacobian(&task, &jac);
        let w = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(7, kp.iter().map(|k| 1.0 / k)));
        let s = &jt * w * jt.transpose();
        let es = s.clone().symmetric_eigenvalues();
        prop_assert!((m.sigma_min_s - es.min()).abs() <= 1e-11 * es.max());
        prop_assert!((m.sigma_max_s - es.max()).abs() <= 1e-11 * es.max());
        let sv = jt.clone().svd(false, false).singular_values;
        prop_assert!((m.sigma_min_j - sv.min()).abs() <= 1e-7 * sv.max(), "{} vs {}", m.sigma_min_j, sv.min());
        let manip: f64 = sv.iter().product();
        prop_assert!((m.manipulability - manip).abs() <= 1e-9 * manip.max(1e-12));
        // Structured gain ‖S⁻¹ n‖ against LU solve; never above 1/σmin(S).
        let x = s.clone().lu().solve(&nalgebra::DVector::from_vec(dir)).unwrap();
        prop_assert!((m.structured_gain_n_per_m - x.norm()).abs() <= 1e-8 * x.norm());
        prop_assert!(m.structured_gain_n_per_m <= (1.0 / es.min()) * (1.0 + 1e-9));
    }
}

#[test]
fn structured_gain_two_directions_is_the_projected_norm() {
    // With N spanning the whole task space, ‖S⁻¹N‖ = ‖S⁻¹‖ = 1/σmin(S).
    let s = SMatrix::<f64, 2, 2>::new(3e-4, 1e-4, 1e-4, 2e-3);
    let g = structured_gain(&s, &SMatrix::<f64, 2, 2>::identity());
    let e = s.symmetric_eigenvalues();
    assert!((g - 1.0 / e.min()).abs() < 1e-9 * g);
    // With one direction n, it is the norm of S⁻¹ n.
    let n = Vector2::new(1.0, 0.0);
    let g1 = structured_gain(&s, &(n * n.transpose()));
    let x = s.try_inverse().unwrap() * n;
    assert!((g1 - x.norm()).abs() < 1e-9 * g1);
    assert!(g1 < g);
}

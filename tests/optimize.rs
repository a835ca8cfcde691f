//! The gain optimiser end to end: closed-form optima of single-configuration planar 2R problems,
//! random problems re-checked by independent eigensolvers, the UMN arm (the paper's unstable
//! H0 = 0.0015 and the largest certifiable H0 for Kp in [50, 2000]), the 7-DOF Panda with 1 000
//! samples, typed errors for ill-posed requests, and the programs saved for the comparison of the
//! two LAPACK providers.

use gaincert::analysis::metrics::{SensitivityProblem, evaluate};
use gaincert::analysis::{CertifySettings, certify_path};
use gaincert::kinematics::{Jacobian, TaskSpace};
use gaincert::model::{Chain, robot_json};
use gaincert::optimize::formulation::{GainProblem, Goal, SampleColumns, build};
use gaincert::optimize::solve::run;
use gaincert::optimize::{
    LAPACK_PROVIDER, Objective, OptimizeError, Request, Solution, SolveStatus, Structure, TargetCompliance,
    max_certifiable_columns, max_certifiable_h0, optimize, optimize_columns,
};
use gaincert::study::Study;
use nalgebra::{DMatrix, Matrix2, Vector2};
use std::path::Path;

/// A planar 2R arm in the xy plane, links l1 and l2 (m), both joints about z.
fn two_link(l1: f64, l2: f64) -> Chain {
    let link = |name: &str| {
        format!(
            r#"{{ "name": "{name}", "mass_kg": 1.0, "com_m": [0.1, 0.0, 0.0], "inertia_kg_m2": {{ "ixx": 0.0, "iyy": 0.01, "izz": 0.01 }} }}"#
        )
    };
    let text = format!(
        r#"{{ "schema": "gaincert.robot.v1", "name": "two_link", "base_link": "base",
  "joints": [
    {{ "name": "j1", "type": "revolute", "origin": {{ "xyz_m": [0, 0, 0], "rpy_rad": [0, 0, 0] }}, "axis": [0, 0, 1], "link": {} }},
    {{ "name": "j2", "type": "revolute", "origin": {{ "xyz_m": [{l1}, 0, 0], "rpy_rad": [0, 0, 0] }}, "axis": [0, 0, 1], "link": {} }}
  ],
  "tip": {{ "offset_m": [{l2}, 0, 0] }} }}"#,
        link("l1"),
        link("l2")
    );
    robot_json::load(Path::new("two_link.json"), &text).expect("valid test robot")
}

/// Task columns of a planar 2R arm by hand: j1 = z × p, j2 = z × (p − p_elbow).
fn planar_columns(l1: f64, l2: f64, q: [f64; 2]) -> (Vector2<f64>, Vector2<f64>) {
    let (s1, c1) = q[0].sin_cos();
    let (s12, c12) = (q[0] + q[1]).sin_cos();
    let p = Vector2::new(l1 * c1 + l2 * c12, l1 * s1 + l2 * s12);
    (Vector2::new(-p.y, p.x), Vector2::new(-l2 * s12, l2 * c12))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

fn request(h0: f64, margin: f64, kp_min: f64, kp_max: f64, n: usize) -> Request {
    Request::stiffest(h0, margin, kp_min, kp_max, vec![1.0 / 300.0; n])
}

fn solved(r: Result<Solution, OptimizeError>) -> Solution {
    match r {
        Ok(s) => {
            assert!(s.min_eig_check.passed, "{:?}", s.min_eig_check);
            assert!(
                s.duality_gap_relative < 1e-7,
                "duality gap {} ({:?}, {} iterations, residuals {:?})",
                s.duality_gap_relative,
                s.status,
                s.iterations,
                s.residuals
            );
            s
        }
        Err(e) => panic!("expected a solution: {e}"),
    }
}

// ---- single configuration, closed forms ----

/// At a configuration with orthogonal task columns (l1 = 1, l2 = 0.5, q2 = 120°: j1·j2 =
/// l2(l1 cos q2 + l2) = 0), S = Σ a_i w_i u_i u_iᵀ with a_i = |j_i|² and orthonormal u_i: every
/// objective separates per joint.
#[test]
fn orthogonal_columns_closed_forms() {
    let (l1, l2) = (1.0, 0.5);
    let chain = two_link(l1, l2);
    let q2 = 2.0 * std::f64::consts::FRAC_PI_3;
    // q1 that puts j1 along x: p at angle −π/2.
    let phi0 = (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
    let q = vec![-std::f64::consts::FRAC_PI_2 - phi0, q2];
    let (u, v) = planar_columns(l1, l2, [q[0], q[1]]);
    assert!(
        u.dot(&v).abs() < 1e-14 && u.y.abs() < 1e-14,
        "the configuration is as derived"
    );
    let (a1, a2) = (u.norm_squared(), v.norm_squared()); // 0.75, 0.25
    assert!(rel(a1, 0.75) < 1e-14 && rel(a2, 0.25) < 1e-14);
    let task = TaskSpace::PlanarXy;
    let samples = vec![q.clone()];
    let (h0, margin) = (1e-3 / 1.1, 0.1);
    let c = 1e-3;

    for soc in [true, false] {
        // Stiffest, bounds inactive: t* = c with a_i w_i = c, Kp_i = a_i/c (750, 250), unique.
        let mut r = request(h0, margin, 50.0, 2000.0, 2);
        r.options.lmi2_as_soc = soc;
        let s = solved(optimize(&chain, &task, &samples, &r));
        assert!(rel(s.objective_value, c) < 1e-6, "t* = {} vs {c}", s.objective_value);
        assert!(
            rel(s.kp_nm_per_rad[0], a1 / c) < 1e-6 && rel(s.kp_nm_per_rad[1], a2 / c) < 1e-6,
            "{:?}",
            s.kp_nm_per_rad
        );

        // Stiffest with Kp_max,1 = 500 active: w1 ≥ 1/500 forces t* = a1/500 = 1.5e-3, Kp1 = 500.
        let mut rb = r.clone();
        rb.kp_max_nm_per_rad[0] = 500.0;
        let s = solved(optimize(&chain, &task, &samples, &rb));
        assert!(rel(s.objective_value, a1 / 500.0) < 1e-6, "t* = {}", s.objective_value);
        assert!(rel(s.kp_nm_per_rad[0], 500.0) < 1e-6);

        // Nominal: min Σ w_i/w0_i s.t. a_i w_i ≥ c, w ≥ 1/Kp_max → w_i = max(c/a_i, 1/2000).
        let mut rn = r.clone();
        rn.objective = Objective::Nominal;
        rn.w0_rad_per_nm = vec![1.0 / 315.0, 1.0 / 111.0];
        let s = solved(optimize(&chain, &task, &samples, &rn));
        let w = [(c / a1).max(1.0 / 2000.0), (c / a2).max(1.0 / 2000.0)];
        let want = w[0] * 315.0 + w[1] * 111.0;
        assert!(
            rel(s.objective_value, want) < 1e-6,
            "nominal {} vs {want}",
            s.objective_value
        );
        assert!(rel(s.compliance_rad_per_nm[0], w[0]) < 1e-6 && rel(s.compliance_rad_per_nm[1], w[1]) < 1e-6);

        // Target C* = diag(2e-3, 5e-4) in the task frame (u1 ∥ x, u2 ∥ y):
        // ‖S − C*‖² = Σ (a_i w_i − c_i*)², so w_i = clamp(c_i*/a_i, c/a_i, 1/50) and the
        // residual is only joint 2's: a2 w2 = c > c_2*.
        let mut rt = r.clone();
        rt.objective = Objective::Target;
        rt.target = Some(TargetCompliance::Diagonal(vec![2e-3, 5e-4]));
        let s = solved(optimize(&chain, &task, &samples, &rt));
        let resid = c - 5e-4;
        assert!(
            rel(s.objective_value, resid) < 1e-6,
            "target residual {}",
            s.objective_value
        );
        assert!(
            rel(s.compliance_rad_per_nm[1], c / a2) < 1e-6,
            "joint 2 is at its certificate bound"
        );
        // Joint 1 sits in a flat direction: f = √(x² + r²) ≈ r + x²/(2r) with x = a1·w1 − c1*,
        // so a suboptimality Δf (at most the duality gap) allows |x| ≤ √(2 r Δf).
        let x = (a1 * s.compliance_rad_per_nm[0] - 2e-3).abs();
        let bound = (2.0 * resid * 10.0 * (s.duality_gap + 1e-15)).sqrt();
        assert!(
            x <= bound,
            "joint 1 off its optimum by {x:e} > {bound:e} allowed by the gap {:e}",
            s.duality_gap
        );
    }

    // Largest certifiable: c_max = min_i a_i/Kp_min = 0.25/50 = 5e-3.
    let r = request(h0, margin, 50.0, 2000.0, 2);
    let m = max_certifiable_h0(&chain, &task, &samples, &r).unwrap();
    assert!(rel(m.sigma_min_m_per_n, a2 / 50.0) < 1e-6, "{m:?}");
    assert!(rel(m.h0_max_m_per_n, a2 / 50.0 / 1.1) < 1e-6);
    // Asking for more is infeasible and says what is achievable.
    let r = request(6e-3, margin, 50.0, 2000.0, 2);
    match optimize(&chain, &task, &samples, &r) {
        Err(e @ OptimizeError::Infeasible { .. }) => {
            assert!(!e.is_input_error());
            if let OptimizeError::Infeasible { max, .. } = &e {
                assert!(rel(max.sigma_min_m_per_n, 5e-3) < 1e-6);
            }
            println!("infeasible request: {e}");
        }
        other => panic!("expected Infeasible, got {other:?}"),
    }
}

/// Stiffest gains of a 2R arm at any configuration, bounds inactive. With S = w1 u uᵀ +
/// w2 v vᵀ and θ the angle between the task columns, t/c is the condition number κ of S, and
/// κ + 1/κ + 2 = T²/det = (4/sin²θ)·cosh²(ε/2) with ε = ln(w2|v|²/(w1|u|²)): smallest at ε = 0,
/// i.e. Kp_i = |j_i|²(1 − |cos θ|)/c, giving t* = c(1 + |cos θ|)/(1 − |cos θ|).
///
/// Near ε = 0, κ/κ* − 1 ≈ ε²(κ* + 1)/(4(κ* − 1)) = ε²/(4|cos θ|): the optimum is flat in the
/// ratio Kp1/Kp2, which an interior-point solver therefore locates only to
/// |ε| ≤ 2√(|cos θ|·δ) for a relative suboptimality δ (at most its duality gap). The optimal
/// value is tested to 1e-6, the ratio to that bound, the scale (λmin = c, sharp) to 1e-6.
#[test]
fn stiffest_gains_of_a_2r_arm_have_a_closed_form() {
    let chain = two_link(0.388, 0.398); // the UMN arm's link lengths
    let c = 1e-3;
    for (k, q) in [[0.3, 1.2], [-1.0, -2.0], [2.5, 0.6], [0.0, 2.9]].iter().enumerate() {
        let (u, v) = planar_columns(0.388, 0.398, *q);
        let cos = (u.dot(&v) / (u.norm() * v.norm())).abs();
        let want_t = c * (1.0 + cos) / (1.0 - cos);
        let want_kp = [u.norm_squared() * (1.0 - cos) / c, v.norm_squared() * (1.0 - cos) / c];
        for soc in [true, false] {
            let mut r = request(c, 0.0, 1e-3, 1e7, 2);
            r.options.lmi2_as_soc = soc;
            let s = solved(optimize(&chain, &TaskSpace::PlanarXy, &[q.to_vec()], &r));
            assert!(
                rel(s.objective_value, want_t) < 1e-6,
                "config {k}: t* = {} vs {want_t}",
                s.objective_value
            );
            let eps = ((s.kp_nm_per_rad[0] / s.kp_nm_per_rad[1]) / (want_kp[0] / want_kp[1]))
                .ln()
                .abs();
            let delta = 10.0 * (s.duality_gap_relative + 1e-12);
            let bound = 2.0 * (cos * delta).sqrt();
            assert!(eps <= bound, "config {k}: Kp ratio off by {eps:e} > {bound:e}");
            assert!(
                rel(s.min_eig_check.min_lambda_min_m_per_n, c) < 1e-6,
                "λmin = c at the optimum"
            );
            println!(
                "2R config {k}, soc {soc}: t* {:.9e} (closed form {want_t:.9e}), Kp {:?} (closed form {want_kp:?}), ratio error {eps:.1e} ≤ {bound:.1e}",
                s.objective_value, s.kp_nm_per_rad
            );
        }
        // The largest certifiable σmin at one configuration: λmin(J diag(1/Kp_min) Jᵀ).
        let kp_min = 80.0;
        let s_hi = (u * u.transpose() + v * v.transpose()) / kp_min;
        let want = s_hi.symmetric_eigenvalues().min();
        let m = max_certifiable_h0(
            &chain,
            &TaskSpace::PlanarXy,
            &[q.to_vec()],
            &request(c, 0.0, kp_min, 1e4, 2),
        )
        .unwrap();
        assert!(
            rel(m.sigma_min_m_per_n, want) < 1e-6,
            "config {k}: {} vs {want}",
            m.sigma_min_m_per_n
        );
    }
}

/// With a full W and a square invertible J the stiffest program reaches S = c·I exactly:
/// W* = c (JᵀJ)⁻¹, Kp* = JᵀJ / c, t* = c (bounds inactive).
#[test]
fn full_structure_reaches_an_isotropic_compliance() {
    let (l1, l2) = (0.388, 0.398);
    let chain = two_link(l1, l2);
    let c = 1e-3;
    for q in [[0.3, 1.2], [-1.0, -2.0]] {
        let (u, v) = planar_columns(l1, l2, q);
        let j = Matrix2::from_columns(&[u, v]);
        let kp_want = j.transpose() * j / c;
        let w_want = kp_want.try_inverse().unwrap();
        let mut r = request(c, 0.0, 1e-3, 1e7, 2);
        r.structure = Structure::Full;
        let s = solved(optimize(&chain, &TaskSpace::PlanarXy, &[q.to_vec()], &r));
        assert!(rel(s.objective_value, c) < 1e-6, "t* = {}", s.objective_value);
        let w = s.w_full_rad_per_nm.as_ref().unwrap();
        let kp = s.kp_full_nm_per_rad.as_ref().unwrap();
        let wn = w_want.norm();
        let kn = kp_want.norm();
        for a in 0..2 {
            for b in 0..2 {
                assert!(
                    (w[a][b] - w_want[(a, b)]).abs() < 1e-6 * wn,
                    "W[{a}][{b}] = {} vs {}",
                    w[a][b],
                    w_want[(a, b)]
                );
                assert!((kp[a][b] - kp_want[(a, b)]).abs() < 1e-6 * kn, "Kp[{a}][{b}]");
            }
        }
        // A full W relaxes the diagonal one: the diagonal optimum is never better.
        r.structure = Structure::Diagonal;
        let d = solved(optimize(&chain, &TaskSpace::PlanarXy, &[q.to_vec()], &r));
        assert!(d.objective_value >= s.objective_value * (1.0 - 1e-7));
    }
}

// ---- random problems ----

struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
    fn pick(&mut self, n: usize) -> usize {
        ((self.unit() * n as f64) as usize).min(n - 1)
    }
}

/// λmin of every S_k(W) by nalgebra's symmetric QR (independent of the crate's Jacobi check).
fn nalgebra_min_max(cols: &SampleColumns, w: &DMatrix<f64>) -> (f64, f64) {
    (0..cols.samples()).fold((f64::INFINITY, 0.0f64), |(lo, hi), k| {
        let e = cols.sensitivity(k, w).symmetric_eigenvalues();
        (lo.min(e.min()), hi.max(e.max()))
    })
}

#[test]
fn random_problems_satisfy_the_constraints_by_independent_eigensolvers() {
    let mut rng = Rng(42);
    let mut iterations = Vec::new();
    for case in 0..30 {
        let m = [2usize, 3, 6][rng.pick(3)];
        let n = m + rng.pick(8 - m);
        let k = 1 + rng.pick(25);
        let data: Vec<f64> = (0..m * n * k).map(|_| rng.range(-1.0, 1.0)).collect();
        let cols = SampleColumns::new(m, n, data).unwrap();
        let kp_min: Vec<f64> = (0..n).map(|_| rng.range(10.0, 200.0)).collect();
        let kp_max: Vec<f64> = kp_min.iter().map(|k| k * rng.range(2.0, 50.0)).collect();
        let w_hi = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(n, kp_min.iter().map(|k| 1.0 / k)));
        let (c_max, _) = nalgebra_min_max(&cols, &w_hi);
        let c = c_max * rng.range(0.2, 0.9); // feasible by monotonicity
        let objective = [Objective::Stiffest, Objective::Nominal, Objective::Target][rng.pick(3)];
        let structure = if rng.unit() < 0.4 {
            Structure::Full
        } else {
            Structure::Diagonal
        };
        let target = (objective == Objective::Target).then(|| {
            let g = DMatrix::from_fn(m, m, |_, _| rng.range(-1.0, 1.0));
            let cs = (&g * g.transpose()) * c;
            TargetCompliance::Full((0..m).map(|i| (0..m).map(|j| cs[(i, j)]).collect()).collect())
        });
        let r = Request {
            h0_req_m_per_n: c / 1.05,
            margin: 0.05,
            objective,
            structure,
            kp_min_nm_per_rad: kp_min.clone(),
            kp_max_nm_per_rad: kp_max.clone(),
            w0_rad_per_nm: kp_min.iter().map(|k| 2.0 / k).collect(),
            target,
            options: Default::default(),
        };
        let s = match optimize_columns(&cols, &r) {
            Ok(s) => s,
            Err(e) => panic!("case {case} (m {m}, n {n}, K {k}, {objective:?}, {structure:?}): {e}"),
        };
        let what = format!("case {case} (m {m}, n {n}, K {k}, {objective:?}, {structure:?})");
        assert!(s.min_eig_check.passed, "{what}: {:?}", s.min_eig_check);
        assert!(s.duality_gap_relative < 1e-7, "{what}: gap {}", s.duality_gap_relative);
        let w = match &s.w_full_rad_per_nm {
            Some(rows) => DMatrix::from_fn(n, n, |i, j| rows[i][j]),
            None => DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&s.compliance_rad_per_nm)),
        };
        let (lo, hi) = nalgebra_min_max(&cols, &w);
        assert!(lo >= c * (1.0 - 1e-7), "{what}: λmin {lo} < c {c}");
        // Bounds: diag(1/Kp_max) ⪯ W ⪯ diag(1/Kp_min), by eigenvalues.
        let d_lo = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(n, kp_max.iter().map(|k| 1.0 / k)));
        let tol = 1e-7 * w_hi.max();
        assert!(
            (&w - &d_lo).symmetric_eigenvalues().min() >= -tol,
            "{what}: below 1/Kp_max"
        );
        assert!(
            (&w_hi - &w).symmetric_eigenvalues().min() >= -tol,
            "{what}: above 1/Kp_min"
        );
        if objective == Objective::Stiffest {
            // t bounds every λmax, and cannot beat the feasible point w = 1/Kp_min... only
            // from below: the optimum is at most that point's worst λmax.
            assert!(
                hi <= s.objective_value * (1.0 + 1e-7),
                "{what}: λmax {hi} > t {}",
                s.objective_value
            );
            let (_, hi_at_wmax) = nalgebra_min_max(&cols, &w_hi);
            assert!(
                s.objective_value <= hi_at_wmax * (1.0 + 1e-7),
                "{what}: worse than a feasible point"
            );
        }
        iterations.push(s.iterations);
    }
    println!("random problems: iterations {iterations:?}");
}

// ---- the UMN arm ----

fn study_samples(study: &Study) -> Vec<Vec<f64>> {
    let cert = certify_path(
        &study.chain,
        &study.scenario().problem(),
        &study.trajectory.trajectory,
        &study.settings,
    );
    cert.samples
        .iter()
        .map(|s| {
            let mut q = vec![0.0; study.chain.dof()];
            study.trajectory.trajectory.position(s.t_s, &mut q);
            q
        })
        .collect()
}

/// Guaranteed certified lower bound of inf σmin(S) over the whole path for the given gains.
fn certified_sigma_min(study: &Study, kp: &[f64]) -> f64 {
    let prob = SensitivityProblem {
        compliance: kp.iter().map(|k| 1.0 / k).collect(),
        ..study.scenario().problem()
    };
    let cert = certify_path(
        &study.chain,
        &prob,
        &study.trajectory.trajectory,
        &CertifySettings::default(),
    );
    cert.lower_bound_sigma_min_s()
}

#[test]
fn umn_gains_for_the_papers_unstable_h0_and_the_largest_certifiable_h0() {
    let study = Study::load(Path::new("specs/umn/study.json")).unwrap();
    let samples = study_samples(&study);
    let w0 = study.gains.compliance();
    let n = study.chain.dof();
    let names: Vec<String> = study.chain.joint_names().iter().map(|s| s.to_string()).collect();

    // The largest certifiable H0 for Kp in [50, 2000] N·m/rad.
    let r = Request::stiffest(0.0015, 0.1, 50.0, 2000.0, w0.clone());
    let m = max_certifiable_h0(&study.chain, &study.task, &samples, &r).unwrap();
    // Independent value: the crate's point metrics (closed-form 2×2 eigenvalues) at Kp_min.
    let prob = SensitivityProblem {
        compliance: vec![1.0 / 50.0; n],
        ..study.scenario().problem()
    };
    let proj = prob.projector::<2>();
    let mut jac = Jacobian::default();
    let want = samples
        .iter()
        .map(|q| evaluate::<2>(&study.chain, &prob, &proj, q, &mut jac).sigma_min_s)
        .fold(f64::INFINITY, f64::min);
    assert!(
        rel(m.sigma_min_m_per_n, want) < 1e-6,
        "{} vs {want}",
        m.sigma_min_m_per_n
    );
    let certified = certified_sigma_min(&study, &m.kp_nm_per_rad);
    println!(
        "UMN, Kp in [50, 2000]: largest certifiable σmin over the {} samples = {:.6e} m/N (H0 < {:.6e} m/N; with 10 % \
         margin H0 ≤ {:.6e}); guaranteed bound over the path at Kp = 50: {:.6e} m/N; {} iterations, {:.4} s",
        samples.len(),
        m.sigma_min_m_per_n,
        m.sigma_min_m_per_n,
        m.h0_max_m_per_n,
        certified,
        m.iterations,
        m.solve_time_s
    );
    assert!(
        certified <= m.sigma_min_m_per_n * (1.0 + 1e-9),
        "the sampled sup bounds the guaranteed one"
    );

    // H0 = 0.0015 (the paper's unstable compensator) with 10 % margin.
    match optimize(&study.chain, &study.task, &samples, &r) {
        Ok(s) => {
            let cert = certified_sigma_min(&study, &s.kp_nm_per_rad);
            println!(
                "UMN, H0 = 0.0015 m/N, margin 10 %, Kp in [50, 2000]: Kp = {:?} ({names:?}), t = sup σmax = {:.6e} m/N, \
                 {} iterations, {:.4} s, gap {:.1e}; guaranteed σmin over the path {:.6e} m/N",
                s.kp_nm_per_rad, s.objective_value, s.iterations, s.solve_time_s, s.duality_gap_relative, cert
            );
            assert!(cert > 0.0015, "the synthesised gains certify H0 over the whole path");
        }
        Err(e) => {
            println!("UMN, H0 = 0.0015 m/N, margin 10 %, Kp in [50, 2000]: {e}");
            assert!(matches!(e, OptimizeError::Infeasible { .. }), "{e}");
            assert!(1.1 * 0.0015 > m.sigma_min_m_per_n);
        }
    }
    // With the lower bound released to 10 N·m/rad the request is feasible: the stiffest such gains.
    let r10 = Request::stiffest(0.0015, 0.1, 10.0, 2000.0, w0.clone());
    let s = solved(optimize(&study.chain, &study.task, &samples, &r10));
    let cert = certified_sigma_min(&study, &s.kp_nm_per_rad);
    let kv = gaincert::optimize::rescale_kv(
        &study.gains.kv_nm_s_per_rad,
        &study.gains.kp_nm_per_rad,
        &s.kp_nm_per_rad,
    );
    println!(
        "UMN, H0 = 0.0015 m/N, margin 10 %, Kp in [10, 2000]: Kp = {:?} N·m/rad, Kv (same damping ratio) = {:?} N·m·s/rad, \
         t = sup σmax = {:.6e} m/N, min σmin over samples {:.6e} m/N (c = {:.6e}), guaranteed over the path {:.6e} m/N, \
         {} iterations, {:.4} s",
        s.kp_nm_per_rad,
        kv,
        s.objective_value,
        s.min_eig_check.min_lambda_min_m_per_n,
        s.sigma_required_m_per_n,
        cert,
        s.iterations,
        s.solve_time_s
    );
    assert!(cert > 0.0015, "certified over the whole path, not only at the samples");
    assert!(s.min_eig_check.min_lambda_min_m_per_n >= 0.00165 * (1.0 - 1e-7));
    println!(
        "UMN working set: {} rounds, {} of {} samples",
        s.rounds,
        s.working_samples,
        samples.len()
    );

    // One program with every 40th sample agrees with the working-set solution on those samples.
    let sub: Vec<Vec<f64>> = samples.iter().step_by(40).cloned().collect();
    let ws = solved(optimize(&study.chain, &study.task, &sub, &r10));
    let mut all = r10.clone();
    all.options.working_set = false;
    match optimize(&study.chain, &study.task, &sub, &all) {
        Ok(d) => {
            println!(
                "UMN, {} samples in one program: t = {:.9e} ({:?}, {} iterations) vs working set t = {:.9e} ({} rounds)",
                sub.len(),
                d.objective_value,
                d.status,
                d.iterations,
                ws.objective_value,
                ws.rounds
            );
            assert!(rel(d.objective_value, ws.objective_value) < 1e-6);
        }
        Err(e) => println!("UMN, {} samples in one program: {e}", sub.len()),
    }
}

// ---- the Panda, 1 000 samples ----

fn panda_samples(k: usize) -> (Study, Vec<Vec<f64>>) {
    let study = Study::load(Path::new("specs/panda/study.json")).unwrap();
    let traj = &study.trajectory.trajectory;
    let (t0, t1) = (traj.t_start_s(), traj.t_end_s());
    let samples = (0..k)
        .map(|i| {
            let mut q = vec![0.0; study.chain.dof()];
            traj.position(t0 + (t1 - t0) * i as f64 / (k - 1) as f64, &mut q);
            q
        })
        .collect();
    (study, samples)
}

#[test]
fn panda_1000_samples_translation_task() {
    let (study, samples) = panda_samples(1000);
    assert_eq!(study.task, TaskSpace::Translation);
    let h0 = study.h0.proposed_m_per_n;
    let r = Request::stiffest(h0, 0.1, 50.0, 2000.0, study.gains.compliance());
    let s = solved(optimize(&study.chain, &study.task, &samples, &r));
    println!(
        "Panda, 1000 samples, translation, H0 = {h0} m/N, margin 10 %, Kp in [50, 2000]: Kp = {:.2?}, fixed joints {:?}, \
         t = {:.6e} m/N, {} iterations, solve {:.3} s (total {:.3} s), gap {:.1e}, provider {}",
        s.kp_nm_per_rad,
        s.fixed_joints,
        s.objective_value,
        s.iterations,
        s.solve_time_s,
        s.total_time_s,
        s.duality_gap_relative,
        LAPACK_PROVIDER
    );
    // Joint 7 turns about the TCP's axis: its column is zero and its gain is kept.
    assert_eq!(s.fixed_joints, vec![6]);
    // Wall time depends on what else runs on the (shared) machine: time this thread's CPU.
    let cpu0 = thread_cpu_s();
    let s2 = solved(optimize(&study.chain, &study.task, &samples, &r));
    let cpu = thread_cpu_s().zip(cpu0).map(|(a, b)| a - b);
    println!(
        "Panda again: {} rounds over {} of 1000 samples, {} iterations, wall {:.3} s, thread CPU {:?} s",
        s2.rounds, s2.working_samples, s2.iterations, s2.total_time_s, cpu
    );
    assert_eq!(s2.kp_nm_per_rad, s.kp_nm_per_rad, "deterministic");
    if let (Some(cpu), false) = (cpu, cfg!(debug_assertions)) {
        assert!(cpu <= 2.0, "solve took {cpu} s of CPU");
    }
    // Without the working set: one program with all 1000 samples, the same optimum.
    let mut all = r.clone();
    all.options.working_set = false;
    let cpu0 = thread_cpu_s();
    match optimize(&study.chain, &study.task, &samples, &all) {
        Ok(d) => {
            let cpu = thread_cpu_s().zip(cpu0).map(|(a, b)| a - b);
            println!(
                "Panda, all 1000 samples in one program: t = {:.9e} ({:?}), {} iterations, solve {:.3} s, thread CPU {:?} s",
                d.objective_value, d.status, d.iterations, d.solve_time_s, cpu
            );
            assert!(rel(d.objective_value, s.objective_value) < 1e-6);
        }
        Err(e) => println!("Panda, all 1000 samples in one program: {e}"),
    }
}

/// CPU time of the calling thread (s), from /proc (Linux; clock ticks of 1/100 s).
fn thread_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    let rest = &text[text.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // Fields 14 and 15 of stat(5) (utime, stime) are the 12th and 13th after the name.
    let (u, s): (f64, f64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
    Some((u + s) / 100.0)
}

/// Full W on the Panda: 6 × 6 bound LMIs (joint 7 fixed) take clarabel through dpotrf_,
/// dsyevr_ and dgesdd_; a 6-D task does too with its 6 × 6 sample LMIs.
#[test]
fn panda_full_structure_and_six_dimensional_task() {
    let (study, samples) = panda_samples(60);
    let h0 = study.h0.proposed_m_per_n;
    let mut r = Request::stiffest(h0, 0.1, 50.0, 2000.0, study.gains.compliance());
    let d = solved(optimize(&study.chain, &study.task, &samples, &r));
    r.structure = Structure::Full;
    let f = solved(optimize(&study.chain, &study.task, &samples, &r));
    println!(
        "Panda, 60 samples: diagonal t = {:.6e}, full t = {:.6e} m/N ({} iterations)",
        d.objective_value, f.objective_value, f.iterations
    );
    assert!(
        f.objective_value <= d.objective_value * (1.0 + 1e-7),
        "full relaxes diagonal"
    );
    let task6 = TaskSpace::Full {
        characteristic_length_m: 0.2,
    };
    let m = max_certifiable_h0(&study.chain, &task6, &samples, &r).unwrap();
    let mut r6 = Request::stiffest(0.5 * m.h0_max_m_per_n, 0.1, 50.0, 2000.0, study.gains.compliance());
    r6.structure = Structure::Full;
    let s6 = solved(optimize(&study.chain, &task6, &samples, &r6));
    println!(
        "Panda, 60 samples, 6-D task (L = 0.2 m): largest certifiable H0 {:.6e} m/N; full W at half of it: t = {:.6e} m/N, {} iterations",
        m.h0_max_m_per_n, s6.objective_value, s6.iterations
    );
}

// ---- ill-posed and infeasible requests ----

#[test]
fn ill_posed_requests_give_typed_errors() {
    let chain = two_link(0.388, 0.398);
    let task = TaskSpace::PlanarXy;
    let samples = vec![vec![0.3, 1.2]];
    let ok = request(1e-4, 0.1, 50.0, 2000.0, 2);
    let is_input = |r: &Request, s: &[Vec<f64>]| match optimize(&chain, &task, s, r) {
        Err(e) => {
            assert!(e.is_input_error(), "{e}");
            e
        }
        Ok(_) => panic!("accepted an ill-posed request"),
    };
    for h0 in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let e = is_input(
            &Request {
                h0_req_m_per_n: h0,
                ..ok.clone()
            },
            &samples,
        );
        assert!(
            matches!(e, OptimizeError::InvalidValue { ref field, .. } if field == "h0_req_m_per_n"),
            "{e}"
        );
    }
    let e = is_input(
        &Request {
            margin: -0.1,
            ..ok.clone()
        },
        &samples,
    );
    assert!(matches!(e, OptimizeError::InvalidValue { .. }));
    let mut crossed = ok.clone();
    crossed.kp_min_nm_per_rad[1] = 3000.0;
    let e = is_input(&crossed, &samples);
    assert!(
        matches!(e, OptimizeError::BoundsCrossed { ref joint, .. } if joint == "j2"),
        "{e}"
    );
    println!("{e}");
    let mut zero = ok.clone();
    zero.kp_min_nm_per_rad[0] = 0.0;
    assert!(matches!(is_input(&zero, &samples), OptimizeError::InvalidValue { .. }));
    let mut short = ok.clone();
    short.kp_max_nm_per_rad.pop();
    assert!(matches!(is_input(&short, &samples), OptimizeError::WrongLength { .. }));
    assert!(matches!(is_input(&ok, &[]), OptimizeError::NoSamples));
    assert!(matches!(is_input(&ok, &[vec![0.1]]), OptimizeError::WrongLength { .. }));
    assert!(matches!(
        is_input(&ok, &[vec![0.1, f64::NAN]]),
        OptimizeError::InvalidValue { .. }
    ));
    let target = Request {
        objective: Objective::Target,
        ..ok.clone()
    };
    assert!(matches!(is_input(&target, &samples), OptimizeError::Target(_)));
    let bad_target = Request {
        target: Some(TargetCompliance::Diagonal(vec![1e-3; 3])),
        ..target.clone()
    };
    assert!(matches!(is_input(&bad_target, &samples), OptimizeError::Target(_)));
    let asym = Request {
        target: Some(TargetCompliance::Full(vec![vec![1e-3, 1e-4], vec![0.0, 1e-3]])),
        ..target.clone()
    };
    assert!(matches!(is_input(&asym, &samples), OptimizeError::Target(_)));
    // Symmetric but indefinite: eigenvalues 1e-3 ± 2e-3, one of them negative.
    let indefinite = Request {
        target: Some(TargetCompliance::Full(vec![vec![1e-3, 2e-3], vec![2e-3, 1e-3]])),
        ..target.clone()
    };
    assert!(matches!(is_input(&indefinite, &samples), OptimizeError::Target(m) if m.contains("semi-definite")));
    let stray = Request {
        target: Some(TargetCompliance::Diagonal(vec![1e-3; 2])),
        ..ok.clone()
    };
    assert!(matches!(is_input(&stray, &samples), OptimizeError::Target(_)));
    // The same checks guard the largest-certifiable problem.
    assert!(max_certifiable_h0(&chain, &task, &samples, &crossed).is_err());
    assert!(max_certifiable_h0(&chain, &task, &[], &ok).is_err());
    // A singular sample (arm stretched out: q2 = 0) certifies nothing: infeasible, sup σmin = 0.
    let e = optimize(&chain, &task, &[vec![0.3, 0.0]], &ok).unwrap_err();
    assert!(
        matches!(&e, OptimizeError::Infeasible { max, .. } if max.sigma_min_m_per_n.abs() < 1e-9),
        "{e}"
    );
}

/// The solver itself certifies infeasibility (the optimiser checks the closed form first), and
/// its status reaches the caller typed.
#[test]
fn the_solver_reports_primal_infeasibility() {
    let chain = two_link(0.388, 0.398);
    let cols =
        SampleColumns::from_configurations(&chain, &TaskSpace::PlanarXy, &[vec![0.3, 1.2], vec![0.5, 1.0]]).unwrap();
    let m = max_certifiable_columns(&cols, &request(1e-4, 0.0, 50.0, 2000.0, 2)).unwrap();
    let (lo, hi, w0) = (vec![1.0 / 2000.0; 2], vec![1.0 / 50.0; 2], vec![1.0 / 300.0; 2]);
    for soc in [true, false] {
        for (c, want) in [
            (1.5 * m.sigma_min_m_per_n, SolveStatus::PrimalInfeasible),
            (0.5 * m.sigma_min_m_per_n, SolveStatus::Solved),
        ] {
            let spec = GainProblem {
                goal: Goal::Stiffest,
                structure: Structure::Diagonal,
                sigma_req_m_per_n: c,
                w_lo: &lo,
                w_hi: &hi,
                w0: &w0,
                lmi2_as_soc: soc,
            };
            let raw = run(&build(&cols, &spec), &Default::default()).unwrap();
            assert_eq!(raw.status, want, "c = {c}");
        }
    }
}

// ---- LAPACK providers ----

/// The optimiser's conic programs whose PSD cones reach LAPACK (n ≥ 4), for the comparison of
/// the two providers: each is saved in clarabel's JSON format (problem data and the settings
/// gaincert solves it with) to `CARGO_TARGET_TMPDIR/lapack_programs/`, with the objective and
/// status this provider reaches on the saved file in `manifest.json`. `crates/lapack-faer/tests/clarabel_sdp.rs`
/// solves them again with the provider it is built with (`.ci/run`: the system LAPACK) and
/// requires the objectives to agree to 1e-6 relative. One process links one provider (clarabel
/// calls the Fortran symbols), so the comparison spans two runs; keeping the programs as data
/// spares the second run a rebuild of gaincert.
#[test]
fn optimiser_programs_saved_for_the_provider_comparison() {
    use clarabel::solver::{DefaultSolver, IPSolver, SolverJSONReadWrite, SolverStatus};
    use gaincert::linalg::conic::solver;
    let (study, samples) = panda_samples(40);
    let w0 = study.gains.compliance();
    let (w_lo, w_hi) = (vec![1.0 / 2000.0; w0.len()], vec![1.0 / 50.0; w0.len()]);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("lapack_programs");
    std::fs::create_dir_all(&dir).unwrap();
    let opts = gaincert::optimize::SolverOptions::default();
    let mut programs = Vec::new();
    for (name, task, structure) in [
        (
            "panda_translation_diagonal",
            TaskSpace::Translation,
            Structure::Diagonal,
        ),
        ("panda_translation_full", TaskSpace::Translation, Structure::Full),
        (
            "panda_6d_full",
            TaskSpace::Full {
                characteristic_length_m: 0.2,
            },
            Structure::Full,
        ),
    ] {
        let cols = SampleColumns::from_configurations(&study.chain, &task, &samples).unwrap();
        let mut spec = GainProblem {
            goal: Goal::MaxCertifiable,
            structure,
            sigma_req_m_per_n: 0.0,
            w_lo: &w_lo,
            w_hi: &w_hi,
            w0: &w0,
            lmi2_as_soc: true,
        };
        let mut solve_and_save = |file: String, spec: &GainProblem| -> f64 {
            let prob = build(&cols, spec);
            // As the optimiser does (`solve::run`): clarabel's default step, then 95 % of the
            // distance to the cone boundary when it stops short of full accuracy (the saved file
            // is then the second attempt's, with its settings).
            let attempt = |fraction: f64| {
                let mut s = solver(&prob.program(), &opts.clarabel(fraction)).unwrap();
                s.save_to_file(&mut std::fs::File::create(dir.join(&file)).unwrap())
                    .unwrap();
                s.solve();
                s
            };
            let mut solved = attempt(0.99);
            if solved.solution.status != SolverStatus::Solved {
                solved = attempt(0.95);
            }
            assert!(
                matches!(
                    solved.solution.status,
                    SolverStatus::Solved | SolverStatus::AlmostSolved
                ),
                "{file}: {:?}",
                solved.solution.status
            );
            // The reference is the saved file solved again: saving undoes clarabel's scaling, so
            // the data read back differ from the built ones by rounding, which moves the optimum
            // of a flat program by more than the providers do. Both runs then solve the same
            // f64s and differ by the provider alone.
            let mut again =
                DefaultSolver::<f64>::load_from_file(&mut std::fs::File::open(dir.join(&file)).unwrap(), None).unwrap();
            again.solve();
            programs.push(serde_json::json!({
                "file": file,
                "objective": again.solution.obj_val,
                "dual_objective": again.solution.obj_val_dual,
                "status": format!("{:?}", again.solution.status),
            }));
            prob.layout.objective(solved.solution.obj_val)
        };
        let max_sigma = solve_and_save(format!("{name}_max_sigma.json"), &spec);
        assert!(max_sigma > 0.0, "{name}: largest certifiable σmin {max_sigma}");
        spec.goal = Goal::Stiffest;
        spec.sigma_req_m_per_n = 0.5 * max_sigma;
        solve_and_save(format!("{name}.json"), &spec);
    }
    let manifest = serde_json::json!({ "provider": LAPACK_PROVIDER, "programs": programs });
    std::fs::write(
        dir.join("manifest.json"),
        serde_json::to_string_pretty(&manifest).unwrap(),
    )
    .unwrap();
    println!("{LAPACK_PROVIDER}: {manifest}");
}

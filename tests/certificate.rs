//! The certified lower bound never exceeds the true infimum (checked by very dense sampling) and
//! closes to the requested tolerance; the Lipschitz constants really bound σmin(S).

use gaincert::analysis::bounds::lipschitz;
use gaincert::analysis::certify::{CertifySettings, certify_path, sample_path, segment_bounds};
use gaincert::analysis::metrics::{SensitivityProblem, evaluate};
use gaincert::kinematics::{Jacobian, TaskSpace};
use gaincert::model::{Chain, robot_json, urdf};
use gaincert::trajectory::{BoundedPath, CommandedPath};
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

/// q(t) = a + b t + c t² per joint on [0, 1]: |q̇| on [ta, tb] is at most max(|q̇(ta)|, |q̇(tb)|)
/// because q̇ is linear — an exact velocity bound, and |q̈| = |2c| — independent of the code
/// under test.
struct Quadratic {
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    knots: Vec<f64>,
}

impl CommandedPath for Quadratic {
    fn dof(&self) -> usize {
        self.a.len()
    }
    fn t_start_s(&self) -> f64 {
        0.0
    }
    fn t_end_s(&self) -> f64 {
        1.0
    }
    fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        self.position(t, q);
        for k in 0..q.len() {
            qd[k] = self.b[k] + 2.0 * self.c[k] * t;
            qdd[k] = 2.0 * self.c[k];
        }
    }
}

impl BoundedPath for Quadratic {
    fn knots_s(&self) -> &[f64] {
        &self.knots
    }
    fn position(&self, t: f64, q: &mut [f64]) {
        for k in 0..q.len() {
            q[k] = self.a[k] + self.b[k] * t + self.c[k] * t * t;
        }
    }
    fn velocity_bound(&self, ta: f64, tb: f64, out: &mut [f64]) {
        for k in 0..out.len() {
            let v = |t: f64| (self.b[k] + 2.0 * self.c[k] * t).abs();
            out[k] = v(ta).max(v(tb));
        }
    }
    fn acceleration_bound(&self, _ta: f64, _tb: f64, out: &mut [f64]) {
        for k in 0..out.len() {
            out[k] = (2.0 * self.c[k]).abs();
        }
    }
}

fn problem(chain: &Chain, task: TaskSpace, kp: &[f64]) -> SensitivityProblem {
    let dim = task.dim();
    let mut n = vec![0.0; dim];
    n[0] = 1.0;
    assert_eq!(kp.len(), chain.dof());
    SensitivityProblem {
        task,
        compliance: kp.iter().map(|k| 1.0 / k).collect(),
        directions: vec![n],
    }
}

fn dense_min(chain: &Chain, prob: &SensitivityProblem, path: &dyn BoundedPath, n: usize) -> (f64, f64) {
    dense_on(chain, prob, path, 0.0, 1.0, n)
}

#[test]
fn sharp_minimum_between_samples_is_bounded_and_resolved() {
    // The elbow passes close to the stretched-out singularity (q2 = 0) at an awkward time:
    // q2(t) = 0.03 + 6 (t − 0.4123)², a sharp dip of σmin(S) between the initial samples.
    let chain = umn();
    let t0: f64 = 0.4123;
    let path = Quadratic {
        a: vec![-0.3, 0.03 + 6.0 * t0 * t0],
        b: vec![0.6, -12.0 * t0],
        c: vec![0.0, 6.0],
        knots: vec![0.0, 1.0],
    };
    let prob = problem(&chain, TaskSpace::PlanarXy, &[315.0, 111.0]);
    let settings = CertifySettings {
        tolerance: 1e-3,
        max_samples: 1 << 20,
        initial_samples: 8,
    };
    let pc = certify_path(&chain, &prob, &path, &settings);
    let (truth, gtruth) = dense_min(&chain, &prob, &path, 2_000_000);
    let lb = pc.lower_bound_sigma_min_s();
    assert!(pc.converged);
    assert!(
        lb <= truth,
        "certified bound {lb} above the dense-sampled infimum {truth}"
    );
    // Tightness: the bound is within the tolerance of the best sample, which is ≥ the truth.
    assert!(
        lb >= truth * (1.0 - 1.5e-3),
        "bound {lb} not within tolerance of {truth}"
    );
    let gub = pc.upper_bound_structured();
    assert!(
        gub >= gtruth,
        "structured upper bound {gub} below the dense maximum {gtruth}"
    );
    assert!(gub <= gtruth * (1.0 + 2e-3));
    // The dip is where it should be.
    let (i, _) = pc.argmin_sigma_min_s();
    assert!((pc.samples[i].t_s - t0).abs() < 0.01, "argmin at {}", pc.samples[i].t_s);
}

#[test]
fn exact_singularity_gives_zero_bound() {
    // q2 crosses 0 (arm stretched out: J singular) exactly at t = 0.5.
    let chain = umn();
    let path = Quadratic {
        a: vec![0.1, -0.4],
        b: vec![0.2, 0.8],
        c: vec![0.0, 0.0],
        knots: vec![0.0, 1.0],
    };
    let prob = problem(&chain, TaskSpace::PlanarXy, &[315.0, 111.0]);
    let pc = certify_path(
        &chain,
        &prob,
        &path,
        &CertifySettings {
            initial_samples: 64,
            ..Default::default()
        },
    );
    let lb = pc.lower_bound_sigma_min_s();
    assert_eq!(lb, 0.0, "a path through a singularity must not certify any H0");
    assert!(pc.upper_bound_structured().is_infinite());
    assert_eq!(pc.lower_bound_sigma_min_j(), 0.0);
    let (_, smin) = pc.argmin_sigma_min_s();
    assert!(smin < 1e-12, "the singular sample has σmin(S) = {smin}");
}

#[test]
fn near_singularity_not_sampled_exactly_still_bounded() {
    // Crosses q2 = 0 at t = 1/3, which no dyadic refinement sample hits exactly.
    let chain = umn();
    let path = Quadratic {
        a: vec![0.1, -0.4],
        b: vec![0.2, 1.2],
        c: vec![0.0, 0.0],
        knots: vec![0.0, 1.0],
    };
    let prob = problem(&chain, TaskSpace::PlanarXy, &[315.0, 111.0]);
    let pc = certify_path(
        &chain,
        &prob,
        &path,
        &CertifySettings {
            initial_samples: 16,
            max_samples: 20_000,
            tolerance: 1e-3,
        },
    );
    let lb = pc.lower_bound_sigma_min_s();
    let (_, smin) = pc.argmin_sigma_min_s();
    assert!(lb <= 1e-9 && lb <= smin, "bound {lb}, best sample {smin}");
    assert!(!pc.converged || smin == 0.0);
}

/// Example Panda gains (N·m/rad) for the paths of [`panda_path`].
const PANDA_KP: [f64; 7] = [600.0, 600.0, 500.0, 450.0, 120.0, 100.0, 50.0];

/// The c of a curved [`panda_path`].
const PANDA_CURVATURE: [f64; 7] = [-0.3, 0.2, 0.4, -0.5, 0.1, 0.3, -0.2];

/// A Panda path through a mid-workspace configuration: q = a + b t + c t².
fn panda_path(c: Vec<f64>, knots: Vec<f64>) -> Quadratic {
    Quadratic {
        a: vec![0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8],
        b: vec![0.8, 0.9, -0.5, 1.6, 0.7, -0.6, 0.3],
        c,
        knots,
    }
}

#[test]
fn panda_translation_bound_below_dense_minimum() {
    let chain = panda();
    let path = panda_path(PANDA_CURVATURE.to_vec(), vec![0.0, 0.5, 1.0]);
    let prob = problem(&chain, TaskSpace::Translation, &PANDA_KP);
    let pc = certify_path(&chain, &prob, &path, &CertifySettings::default());
    let (truth, _) = dense_min(&chain, &prob, &path, 400_000);
    let lb = pc.lower_bound_sigma_min_s();
    assert!(pc.converged);
    assert!(lb <= truth && lb >= truth * (1.0 - 2e-3), "bound {lb} vs dense {truth}");
    assert!(pc.upper_bound_sigma_max_s() >= pc.argmax_sigma_max_s().1);
}

/// Minimum of σmin(S) and maximum of ‖S⁻¹N‖ over n + 1 evenly spaced times of [ta, tb].
fn dense_on(
    chain: &Chain,
    prob: &SensitivityProblem,
    path: &dyn BoundedPath,
    ta: f64,
    tb: f64,
    n: usize,
) -> (f64, f64) {
    let mut jac = Jacobian::default();
    let mut q = vec![0.0; path.dof()];
    let (mut lo, mut g) = (f64::INFINITY, 0.0f64);
    gaincert::with_task_dim!(prob.task, M => {
        let proj = prob.projector::<M>();
        for i in 0..=n {
            path.position(ta + (tb - ta) * i as f64 / n as f64, &mut q);
            let m = evaluate::<M>(chain, prob, &proj, &q, &mut jac);
            lo = lo.min(m.sigma_min_s);
            g = g.max(m.structured_gain_n_per_m);
        }
    });
    (lo, g)
}

#[test]
fn segment_bounds_hold_and_close_to_second_order() {
    // One segment of a smooth Panda path, shrunk 4×: the bounds stay valid, and their gaps to
    // the ends' values shrink by at least 8× (second order: 16×, up to a factor 2 from which
    // end's value is smaller; a first-order bound's gap would shrink 4×).
    let chain = panda();
    let path = panda_path(PANDA_CURVATURE.to_vec(), vec![0.0, 1.0]);
    let prob = problem(&chain, TaskSpace::Translation, &PANDA_KP);
    let gaps = |dt: f64| {
        let ta = 0.37;
        let s = sample_path(&chain, &prob, &path, &[ta, ta + dt], true);
        let seg = segment_bounds(&chain, &prob, &path, true, &s[0], &s[1]);
        let (lo, g) = dense_on(&chain, &prob, &path, ta, ta + dt, 2000);
        assert!(
            seg.lb_sigma_min_s <= lo,
            "dt {dt}: bound {} above the dense minimum {lo}",
            seg.lb_sigma_min_s
        );
        assert!(
            seg.ub_structured >= g,
            "dt {dt}: bound {} below the dense maximum {g}",
            seg.ub_structured
        );
        let ends_lo = s[0].m.sigma_min_s.min(s[1].m.sigma_min_s);
        let ends_g = s[0].m.structured_gain_n_per_m.max(s[1].m.structured_gain_n_per_m);
        (ends_lo - seg.lb_sigma_min_s, seg.ub_structured - ends_g)
    };
    let (wide, narrow) = (gaps(0.02), gaps(0.005));
    assert!(wide.0 > 0.0 && narrow.0 > 0.0 && wide.1 > 0.0 && narrow.1 > 0.0);
    assert!(wide.0 >= 8.0 * narrow.0, "σmin gaps {wide:?} → {narrow:?}");
    assert!(wide.1 >= 8.0 * narrow.1, "structured gaps {wide:?} → {narrow:?}");
}

#[test]
fn certificate_is_identical_across_thread_counts() {
    let chain = panda();
    let path = panda_path(vec![0.0; 7], vec![0.0, 1.0]);
    let prob = problem(&chain, TaskSpace::Translation, &PANDA_KP);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| certify_path(&chain, &prob, &path, &CertifySettings::default()))
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.samples.len(), b.samples.len());
    assert!(
        a.samples
            .iter()
            .zip(&b.samples)
            .all(|(x, y)| x.t_s.to_bits() == y.t_s.to_bits() && x.m == y.m)
    );
    assert_eq!(
        a.lower_bound_sigma_min_s().to_bits(),
        b.lower_bound_sigma_min_s().to_bits()
    );
}

fn sigma_at<const M: usize>(chain: &Chain, prob: &SensitivityProblem, q: &[f64]) -> (f64, f64) {
    let mut jac = Jacobian::default();
    let m = evaluate::<M>(chain, prob, &prob.projector::<M>(), q, &mut jac);
    (m.sigma_min_s, m.sigma_min_j)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// |σmin(S(q1)) − σmin(S(q2))| ≤ Σ c_k |Δq_k| and likewise for σmin(J) with e_k, for
    /// arbitrary pairs (not only close ones) on the Panda.
    #[test]
    fn lipschitz_constants_bound_the_change_panda(
        q1 in proptest::collection::vec(-2.8f64..2.8, 7),
        dq in proptest::collection::vec(-0.5f64..0.5, 7),
    ) {
        let chain = panda();
        let prob = problem(&chain, TaskSpace::Translation, &PANDA_KP);
        let lip = lipschitz(&chain, &prob.task, &prob.compliance);
        let q2: Vec<f64> = q1.iter().zip(&dq).map(|(a, b)| a + b).collect();
        let (s1, j1) = sigma_at::<3>(&chain, &prob, &q1);
        let (s2, j2) = sigma_at::<3>(&chain, &prob, &q2);
        let bound_s: f64 = (0..7).map(|k| lip.s[k] * dq[k].abs()).sum();
        let bound_j: f64 = (0..7).map(|k| lip.j[k] * dq[k].abs()).sum();
        prop_assert!((s1 - s2).abs() <= bound_s * (1.0 + 1e-12) + 1e-15, "{} > {}", (s1 - s2).abs(), bound_s);
        prop_assert!((j1 - j2).abs() <= bound_j * (1.0 + 1e-12) + 1e-12);
    }

    #[test]
    fn lipschitz_constants_bound_the_change_full_task(
        q1 in proptest::collection::vec(-2.8f64..2.8, 7),
        dq in proptest::collection::vec(-0.3f64..0.3, 7),
        l in 0.05f64..1.0,
    ) {
        let chain = panda();
        let prob = problem(&chain, TaskSpace::Full { characteristic_length_m: l }, &PANDA_KP);
        let lip = lipschitz(&chain, &prob.task, &prob.compliance);
        let q2: Vec<f64> = q1.iter().zip(&dq).map(|(a, b)| a + b).collect();
        let (s1, _) = sigma_at::<6>(&chain, &prob, &q1);
        let (s2, _) = sigma_at::<6>(&chain, &prob, &q2);
        let bound_s: f64 = (0..7).map(|k| lip.s[k] * dq[k].abs()).sum();
        prop_assert!((s1 - s2).abs() <= bound_s * (1.0 + 1e-12) + 1e-15);
    }
}

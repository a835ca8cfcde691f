//! Local Lipschitz constants (valid over a joint box, from the box's own geometry) are never
//! looser than the global ones and never violated: checked on random chains by sampling inside
//! the box, independently of the bound's derivation. The Panda study's guaranteed singular
//! margin is compared with a singular configuration found by a search.

use gaincert::analysis::bounds::{
    CentreData, Lipschitz, centre_data, lipschitz, lipschitz_over_box, local_reach_bounds, sigma_min_s_second_order,
};
use gaincert::analysis::certify::{Protected, certify_path};
use gaincert::analysis::metrics::{SensitivityProblem, evaluate};
use gaincert::kinematics::{Jacobian, TaskSpace, jacobian};
use gaincert::model::{Chain, robot_json};
use gaincert::study::Study;
use proptest::prelude::*;
use std::path::Path;

/// Prismatic joints travel within ±0.3 m; boxes keep inside it (the global reach assumes it).
const TRAVEL_M: f64 = 0.3;

/// One random joint: prismatic or not, origin xyz, rpy, axis.
type JointSpec = (bool, [f64; 3], [f64; 3], [f64; 3]);

fn chain_json(joints: &[JointSpec], tip: [f64; 3]) -> String {
    let js: Vec<String> = joints
        .iter()
        .enumerate()
        .map(|(i, (prismatic, xyz, rpy, axis))| {
            let (kind, limits) = if *prismatic {
                (
                    "prismatic",
                    format!(r#"{{ "lower_m": {}, "upper_m": {} }}"#, -TRAVEL_M, TRAVEL_M),
                )
            } else {
                ("revolute", r#"{ "lower_rad": -3.2, "upper_rad": 3.2 }"#.to_string())
            };
            format!(
                r#"{{ "name": "j{i}", "type": "{kind}", "origin": {{ "xyz_m": {xyz:?}, "rpy_rad": {rpy:?} }},
                    "axis": {axis:?}, "limits": {limits},
                    "link": {{ "name": "l{i}", "mass_kg": 1.0, "com_m": [0, 0, 0],
                              "inertia_kg_m2": {{ "ixx": 0.01, "iyy": 0.01, "izz": 0.01 }} }} }}"#
            )
        })
        .collect();
    format!(
        r#"{{ "schema": "gaincert.robot.v1", "name": "random", "base_link": "base",
             "joints": [{}], "tip": {{ "offset_m": {tip:?} }} }}"#,
        js.join(",")
    )
}

fn joint_spec() -> impl Strategy<Value = JointSpec> {
    let v3 = |r: f64| [-r..r, -r..r, -r..r];
    (
        proptest::bool::weighted(0.2),
        v3(0.4),
        v3(3.1),
        v3(1.0).prop_filter("axis", |a| a.iter().map(|x| x * x).sum::<f64>() > 0.04),
    )
}

/// A random chain of 2–7 joints, a task, compliances, a box (centre, half-widths) and two
/// points in the box given as fractions in [−1, 1] of each half-width.
#[derive(Debug, Clone)]
struct Case {
    joints: Vec<JointSpec>,
    tip: [f64; 3],
    full_task_l: Option<f64>,
    kp: Vec<f64>,
    centre: Vec<f64>,
    half: Vec<f64>,
    u1: Vec<f64>,
    u2: Vec<f64>,
}

fn case() -> impl Strategy<Value = Case> {
    (2usize..=7).prop_flat_map(|n| {
        let unit = || proptest::collection::vec(-1.0f64..1.0, n);
        (
            proptest::collection::vec(joint_spec(), n),
            [-0.3f64..0.3, -0.3..0.3, -0.3..0.3],
            proptest::option::of(0.05f64..1.0),
            proptest::collection::vec(10.0f64..1000.0, n),
            unit(),
            proptest::collection::vec(0.0f64..0.5, n),
            unit(),
            unit(),
        )
            .prop_map(|(joints, tip, full_task_l, kp, c, half, u1, u2)| Case {
                joints,
                tip,
                full_task_l,
                kp,
                centre: c,
                half,
                u1,
                u2,
            })
    })
}

impl Case {
    fn chain(&self) -> Chain {
        robot_json::load(Path::new("random.json"), &chain_json(&self.joints, self.tip)).expect("generated chain loads")
    }

    fn problem(&self) -> SensitivityProblem {
        SensitivityProblem {
            task: match self.full_task_l {
                Some(l) => TaskSpace::Full {
                    characteristic_length_m: l,
                },
                None => TaskSpace::Translation,
            },
            compliance: self.kp.iter().map(|k| 1.0 / k).collect(),
            directions: Vec::new(),
        }
    }

    /// Centre and half-widths; prismatic boxes stay inside the travel.
    fn box_of(&self) -> (Vec<f64>, Vec<f64>) {
        let mut c = Vec::new();
        let mut h = Vec::new();
        for (k, (prismatic, ..)) in self.joints.iter().enumerate() {
            if *prismatic {
                c.push(0.5 * TRAVEL_M * self.centre[k]);
                h.push(self.half[k].min(0.5 * TRAVEL_M));
            } else {
                c.push(3.0 * self.centre[k]);
                h.push(self.half[k]);
            }
        }
        (c, h)
    }

    /// The chain, problem, box (centre, half-widths), the centre's data and the local constants.
    fn local_constants(&self) -> (Chain, SensitivityProblem, Vec<f64>, Vec<f64>, CentreData, Lipschitz) {
        let (chain, prob) = (self.chain(), self.problem());
        let (centre, h) = self.box_of();
        let mut jac = Jacobian::default();
        jacobian(&chain, &centre, &mut jac);
        let at = centre_data(&prob.task, &prob.compliance, &jac);
        let local = lipschitz_over_box(&chain, &prob.task, &prob.compliance, &at, &h);
        (chain, prob, centre, h, at, local)
    }

    fn point(&self, u: &[f64]) -> Vec<f64> {
        let (c, h) = self.box_of();
        (0..c.len()).map(|k| c[k] + u[k] * h[k]).collect()
    }
}

/// Rounding allowance of σmin(J) = √λmin(J Jᵀ): λmin carries an error of a few ε λmax, which
/// the square root turns into √(64 ε) ‖J‖ where λmin is near 0 (always, when the chain has
/// fewer joints than task rows).
fn sigma_j_rounding(jac: &Jacobian) -> f64 {
    let norm2: f64 = (0..jac.n)
        .map(|i| jac.lin[i].norm_squared() + jac.ang[i].norm_squared())
        .sum();
    1e-9 + (64.0 * f64::EPSILON * norm2).sqrt()
}

fn sigmas(chain: &Chain, prob: &SensitivityProblem, q: &[f64], jac: &mut Jacobian) -> (f64, f64) {
    gaincert::with_task_dim!(prob.task, M => {
        let m = evaluate::<M>(chain, prob, &prob.projector::<M>(), q, jac);
        (m.sigma_min_s, m.sigma_min_j)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Over a random box of a random chain: the local constants are at most the global ones,
    /// the local reach bounds every Jacobian column inside the box, and the Weyl bound with the
    /// local constants holds between any two points of the box.
    #[test]
    fn local_constants_hold_inside_the_box_and_never_exceed_the_global_ones(c in case()) {
        let (chain, prob, _, h, centre_at, local) = c.local_constants();
        let n = chain.dof();
        let mut jac = Jacobian::default();
        let global = lipschitz(&chain, &prob.task, &prob.compliance);
        for k in 0..n {
            prop_assert!(local.s[k] <= global.s[k] && local.j[k] <= global.j[k], "joint {k}: {local:?} vs {global:?}");
        }
        let reach = local_reach_bounds(&chain, &centre_at.joint_to_tip_m, &h);
        let (q1, q2) = (c.point(&c.u1), c.point(&c.u2));
        for q in [&q1, &q2] {
            jacobian(&chain, q, &mut jac);
            for i in 0..n {
                let col = jac.lin[i].norm();
                prop_assert!(col <= reach[i] * (1.0 + 1e-12) + 1e-14, "column {i}: {col} > {}", reach[i]);
            }
        }
        let (s1, j1) = sigmas(&chain, &prob, &q1, &mut jac);
        let round_j1 = sigma_j_rounding(&jac);
        let (s2, j2) = sigmas(&chain, &prob, &q2, &mut jac);
        let round_j = round_j1 + sigma_j_rounding(&jac);
        let bound_s: f64 = (0..n).map(|k| local.s[k] * (q1[k] - q2[k]).abs()).sum();
        let bound_j: f64 = (0..n).map(|k| local.j[k] * (q1[k] - q2[k]).abs()).sum();
        // Rounding of the closed-form eigenvalues: a few ε of the largest eigenvalue.
        let round_s = 1e-12 * global.s_inf_norm().max(1e-3);
        prop_assert!((s1 - s2).abs() <= bound_s + round_s, "σmin(S): {} > {bound_s}", (s1 - s2).abs());
        prop_assert!((j1 - j2).abs() <= bound_j + round_j, "σmin(J): {} > {bound_j}", (j1 - j2).abs());
    }

    /// The dense version of the same statement along a straight line through the box: the
    /// local constants bound σmin(S) at 64 points against the centre's value.
    #[test]
    fn local_constants_are_never_violated_along_a_line_through_the_box(c in case()) {
        let (chain, prob, centre, h, _, local) = c.local_constants();
        let n = chain.dof();
        let mut jac = Jacobian::default();
        let (s0, j0) = sigmas(&chain, &prob, &centre, &mut jac);
        let round_j0 = sigma_j_rounding(&jac);
        for i in 0..=64 {
            let u = -1.0 + 2.0 * i as f64 / 64.0;
            let q: Vec<f64> = (0..n).map(|k| centre[k] + u * c.u1[k] * h[k]).collect();
            let (s, j) = sigmas(&chain, &prob, &q, &mut jac);
            let bs: f64 = (0..n).map(|k| local.s[k] * (q[k] - centre[k]).abs()).sum();
            let bj: f64 = (0..n).map(|k| local.j[k] * (q[k] - centre[k]).abs()).sum();
            prop_assert!((s - s0).abs() <= bs + 1e-12 * local.s_inf_norm().max(1e-3));
            prop_assert!((j - j0).abs() <= bj + round_j0 + sigma_j_rounding(&jac));
        }
    }

    /// The second-order bound of σmin(S) over the box is never above σmin(S) at any sampled
    /// point of it: the two random points, the box's vertices nearest them, the vertex the
    /// bound points to and 64 points on a line through the centre.
    #[test]
    fn the_second_order_bound_holds_inside_the_box(c in case()) {
        let (chain, prob) = (c.chain(), c.problem());
        let (centre, h) = c.box_of();
        let n = chain.dof();
        let mut jac = Jacobian::default();
        jacobian(&chain, &centre, &mut jac);
        let second = sigma_min_s_second_order(&chain, &prob.task, &prob.compliance, &jac, &h);
        let bound = second.lower_bound;
        let sign = |u: &[f64]| -> Vec<f64> { u.iter().map(|x| x.signum()).collect() };
        let mut points = vec![
            c.point(&c.u1),
            c.point(&c.u2),
            c.point(&sign(&c.u1)),
            c.point(&sign(&c.u2)),
            c.point(&second.vertex[..n]),
        ];
        points.extend((0..=64).map(|i| {
            let u = -1.0 + 2.0 * i as f64 / 64.0;
            (0..n).map(|k| centre[k] + u * c.u1[k] * h[k]).collect::<Vec<f64>>()
        }));
        let (s0, _) = sigmas(&chain, &prob, &centre, &mut jac);
        for q in &points {
            let (s, _) = sigmas(&chain, &prob, q, &mut jac);
            // The closed-form eigenvalues' rounding at the sample: a few ε of σmax(S).
            prop_assert!(bound <= s + 1e-13 * s0.max(1e-6), "bound {bound} > σmin(S) = {s} at {q:?}");
        }
    }
}

/// Around a Panda configuration the second-order bound's gap to the box's sampled minimum is
/// O(h²): halving the box divides it by about 4. The first-order bound's gap is a h + b h²
/// (its local constants shrink with the box too), so halving divides it by 2 to 4. Both
/// bounds stay below the sampled minimum.
#[test]
fn the_second_order_bound_closes_quadratically_on_panda_boxes() {
    let study = Study::load(Path::new("specs/panda/study.json")).unwrap();
    let scenario = study.scenario();
    let (chain, prob) = (scenario.chain(), scenario.problem());
    let q0 = [0.3, -0.4, 0.5, -2.0, 0.2, 1.9, 0.7];
    let mut jac = Jacobian::default();
    let (s0, _) = sigmas(chain, &prob, &q0, &mut jac);
    let gaps = |half: f64| -> (f64, f64) {
        let h = [half; 7];
        let mut jac = Jacobian::default();
        jacobian(chain, &q0, &mut jac);
        let local = lipschitz_over_box(
            chain,
            &prob.task,
            &prob.compliance,
            &centre_data(&prob.task, &prob.compliance, &jac),
            &h,
        );
        let first = s0 - (0..7).map(|k| local.s[k] * h[k]).sum::<f64>();
        let second = sigma_min_s_second_order(chain, &prob.task, &prob.compliance, &jac, &h).lower_bound;
        // The minimum over the vertices, where the affine model attains its minimum.
        let sampled = (0..128u32)
            .map(|v| {
                let q: Vec<f64> = (0..7)
                    .map(|k| q0[k] + if v >> k & 1 == 1 { h[k] } else { -h[k] })
                    .collect();
                sigmas(chain, &prob, &q, &mut jac).0
            })
            .fold(f64::INFINITY, f64::min);
        println!("±{half} rad: sampled min {sampled:.6e}, first-order bound {first:.6e}, second-order {second:.6e}");
        assert!(second <= sampled && first <= sampled);
        (sampled - first, sampled - second)
    };
    let (f1, s1) = gaps(0.01);
    let (f2, s2) = gaps(0.005);
    println!(
        "gap ratios on halving: first order {:.2}, second order {:.2}",
        f1 / f2,
        s1 / s2
    );
    assert!((1.9..4.1).contains(&(f1 / f2)), "first order: {}", f1 / f2);
    assert!((3.2..5.0).contains(&(s1 / s2)), "second order: {}", s1 / s2);
}

/// The exact derivative norms at the centre (from the closed-form column partials) equal
/// central finite differences of S and J on the Panda, to the differences' truncation error.
#[test]
fn centre_derivative_norms_match_finite_differences() {
    let study = Study::load(Path::new("specs/panda/study.json")).unwrap();
    let scenario = study.scenario();
    let (chain, prob) = (scenario.chain(), scenario.problem());
    let q0 = [0.3, -0.4, 0.5, -2.0, 0.2, 1.9, 0.7];
    let mut jac = Jacobian::default();
    jacobian(chain, &q0, &mut jac);
    let c = centre_data(&prob.task, &prob.compliance, &jac);
    let matrices = |q: &[f64], jac: &mut Jacobian| {
        jacobian(chain, q, jac);
        let cols: Vec<nalgebra::Vector3<f64>> = (0..7).map(|i| jac.lin[i]).collect();
        let s: nalgebra::Matrix3<f64> = (0..7).map(|i| cols[i] * cols[i].transpose() * prob.compliance[i]).sum();
        (s, cols)
    };
    let eps = 1e-6;
    for k in 0..7 {
        let (mut qp, mut qm) = (q0, q0);
        qp[k] += eps;
        qm[k] -= eps;
        let (sp, jp) = matrices(&qp, &mut jac);
        let (sm, jm) = matrices(&qm, &mut jac);
        let ds = (sp - sm) / (2.0 * eps);
        let ds_norm = ds.symmetric_eigen().eigenvalues.amax();
        let dj_norm = (0..7)
            .map(|i| ((jp[i] - jm[i]) / (2.0 * eps)).norm_squared())
            .sum::<f64>()
            .sqrt();
        assert!(
            (c.ds[k] - ds_norm).abs() <= 1e-6 * ds_norm.max(1e-9),
            "∂S/∂θ{k}: {} vs {ds_norm}",
            c.ds[k]
        );
        assert!(
            (c.dj[k] - dj_norm).abs() <= 1e-6 * dj_norm.max(1e-9),
            "∂J/∂θ{k}: {} vs {dj_norm}",
            c.dj[k]
        );
    }
}

/// The Panda study's guaranteed singular margin: sound (no singular configuration inside the
/// tube, by sampling; below the distance to a near-singular configuration found by a search,
/// an upper bound of the true distance) and at least the global constants' margin. The ratio
/// of the distance found to the margin is printed (`--nocapture`).
#[test]
fn panda_singular_margin_is_sound_and_at_least_the_global_one() {
    let study = Study::load(Path::new("specs/panda/study.json")).unwrap();
    let scenario = study.scenario();
    let (chain, prob) = (scenario.chain(), scenario.problem());
    let path = &study.trajectory.trajectory;
    let pc = certify_path(chain, &prob, path, scenario.settings());
    let margin = pc.radius_rad(chain, &prob, path, Protected::SigmaMinJ);
    let global = pc.lower_bound_sigma_min_j() / pc.lipschitz.j_inf_norm();
    assert!(margin >= global, "local margin {margin} below the global one {global}");
    let n = chain.dof();
    let mut jac = Jacobian::default();
    let sigma_j = |q: &[f64], jac: &mut Jacobian| sigmas(chain, &prob, q, jac).1;

    // Soundness: random points in the tube of radius `margin` around 200 path points.
    let mut rng = 0x9e3779b97f4a7c15u64;
    let mut uniform = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let (t0, t1) = (path.t_start_s(), path.t_end_s());
    let mut q = vec![0.0; n];
    let mut q_path = Vec::new();
    for i in 0..=200 {
        path.position(t0 + (t1 - t0) * i as f64 / 200.0, &mut q);
        q_path.push(q.clone());
        for _ in 0..50 {
            let p: Vec<f64> = q.iter().map(|x| x + margin * (2.0 * uniform() - 1.0)).collect();
            assert!(
                sigma_j(&p, &mut jac) > 0.0,
                "singular point inside the guaranteed tube at {p:?}"
            );
        }
    }

    // A singular configuration near the path: from each path point, minimise σmin(J) over the
    // ℓ∞ box of radius ρ by projected descent; the smallest ρ at which it reaches ~0 bounds the
    // true distance from above.
    let min_in_box = |centre: &[f64], rho: f64, jac: &mut Jacobian| -> f64 {
        let mut best = f64::INFINITY;
        for start in 0..4 {
            let mut x: Vec<f64> = centre.to_vec();
            if start > 0 {
                for (k, xk) in x.iter_mut().enumerate() {
                    *xk += rho * if (k + start) % 2 == 0 { 0.5 } else { -0.5 };
                }
            }
            let mut step = 0.25 * rho;
            let mut f = sigma_j(&x, jac);
            for _ in 0..400 {
                let mut g = vec![0.0; n];
                for k in 0..n {
                    let mut xp = x.clone();
                    xp[k] += 1e-7;
                    g[k] = (sigma_j(&xp, jac) - f) / 1e-7;
                }
                let gn = g.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
                let trial: Vec<f64> = (0..n)
                    .map(|k| (x[k] - step * g[k] / gn).clamp(centre[k] - rho, centre[k] + rho))
                    .collect();
                let ft = sigma_j(&trial, jac);
                if ft < f {
                    x = trial;
                    f = ft;
                    step *= 1.2;
                } else {
                    step *= 0.5;
                }
            }
            best = best.min(f);
        }
        best
    };
    let threshold = 1e-4 * pc.argmin_sigma_min_j().1;
    // How far out the search looks, in margins.
    const SEARCH_RADII: f64 = 30.0;
    let mut found = f64::INFINITY;
    for qp in q_path.iter().step_by(20) {
        let (mut lo, mut hi) = (margin, SEARCH_RADII * margin);
        if min_in_box(qp, hi, &mut jac) > threshold {
            continue;
        }
        for _ in 0..12 {
            let mid = 0.5 * (lo + hi);
            if min_in_box(qp, mid, &mut jac) <= threshold {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        found = found.min(hi);
    }
    // A search that finds nothing within its radius proves nothing; one that does must lie
    // outside the guaranteed tube.
    assert!(
        margin <= found * (1.0 + 1e-9),
        "margin {margin} beyond a near-singular point at {found}"
    );
    println!(
        "singular margin {margin:.4e} rad (global constants: {global:.4e}); nearest near-singular configuration found: {found:.4e} rad ({:.2}× the margin; ∞: none within {SEARCH_RADII}×)",
        found / margin
    );
}

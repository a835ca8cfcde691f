//! The geometric Jacobian, `column_partial` and `jacobian_dot` against central finite
//! differences of forward kinematics, on the shipped robots (UMN arm, Panda, UR5), a fixture
//! with prismatic joints and random chains.
//!
//! Step and tolerance. A central difference with step h has truncation error
//! (h²/6)·|∂³f/∂q³|. For a revolute joint k, ∂³p/∂q_k³ = a_k×(a_k×(a_k×(p − p_k))), so
//! |∂³p| ≤ L, the chain's length scale (sum of the joint-origin offsets, the tip offset and the
//! prismatic travel, which bounds every lever arm); for a prismatic joint p is linear in q_k.
//! The same bound holds one derivative up for the Jacobian columns. With h = 1e-6 truncation is
//! ≤ 1.7e-13·L. Rounding: forward kinematics of ≤ 8 joints is exact to a few tens of ε·L
//! (ε = 2.2e-16), so the quotient's rounding error is ≲ 30·ε·L/(2h) ≈ 3e-9·L. The tolerance
//! 1e-7·L is 30× above both together, while any real error (a wrong axis, sign or lever arm)
//! is of order L.
//!
//! For the rotational columns R(q + h e_k)·R(q − h e_k)ᵀ = Rot(a_k, 2h) exactly (a_k the world
//! axis of joint k, R the tip orientation), so the skew part of that product divided by 2h is
//! a_k·sin(2h)/(2h): truncation (2h)²/6 ≈ 7e-13, rounding ≈ 10·ε/(2h) ≈ 1e-9; tolerance 1e-7.

use super::*;
use crate::model::{Inertial, Joint, JointKind, JointLimits, pose_from_xyz_rpy, robot_json, urdf};
use proptest::prelude::*;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::LazyLock;

/// Finite-difference step (rad or m).
const H: f64 = 1e-6;
/// Tolerance relative to the length scale L (see the module comment).
const TOL_REL: f64 = 1e-7;
/// Tolerance of the rotational columns and their derivatives (rad/rad, dimensionless).
const TOL_ROT: f64 = 1e-7;

fn repo_file(rel: &str) -> (PathBuf, String) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    (path, text)
}

fn load_json(rel: &str) -> Chain {
    let (path, text) = repo_file(rel);
    robot_json::load(&path, &text).unwrap_or_else(|e| panic!("{e}"))
}

fn load_urdf(rel: &str, base: &str, tip: &str) -> Chain {
    let (path, text) = repo_file(rel);
    urdf::load(&path, &text, base, tip, [0.0; 3]).unwrap_or_else(|e| panic!("{e}"))
}

static UMN: LazyLock<Chain> = LazyLock::new(|| load_json("specs/umn/robot.json"));
static PRISMATIC: LazyLock<Chain> = LazyLock::new(|| load_json("tests/data/prismatic_chain.robot.json"));
static PANDA: LazyLock<Chain> = LazyLock::new(|| load_urdf("specs/panda/panda.urdf", "panda_link0", "panda_hand_tcp"));
static UR5: LazyLock<Chain> = LazyLock::new(|| load_urdf("specs/ur5/ur5_robot.urdf", "base_link", "tool0"));

fn jac(chain: &Chain, q: &[f64]) -> Jacobian {
    let mut j = Jacobian::default();
    jacobian(chain, q, &mut j);
    j
}

/// q + s·dir.
fn shifted(q: &[f64], dir: &[f64], s: f64) -> Vec<f64> {
    q.iter().zip(dir).map(|(a, d)| a + s * d).collect()
}

fn unit(n: usize, k: usize) -> Vec<f64> {
    (0..n).map(|i| if i == k { 1.0 } else { 0.0 }).collect()
}

/// Length scale L of the module comment: bounds |p − p_k| and |∂ⁿp/∂q_kⁿ| for q within limits.
fn length_scale(chain: &Chain) -> f64 {
    let mut l = chain.tip_in_last_m.norm();
    for j in &chain.joints {
        l += j.origin.translation.vector.norm();
        if j.kind == JointKind::Prismatic {
            let lim = j.limits.expect("Chain::new rejects prismatic joints without limits");
            l += lim.lower.abs().max(lim.upper.abs());
        }
    }
    l.max(1e-3)
}

/// vee of the skew part of m: for m = Rot(a, θ) this is a·sin θ.
fn skew_vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(m[(2, 1)] - m[(1, 2)], m[(0, 2)] - m[(2, 0)], m[(1, 0)] - m[(0, 1)]) * 0.5
}

/// Maps u ∈ [0, 1]ⁿ into the joint limits ([−π, π] for unlimited joints).
fn q_in_limits(chain: &Chain, u: &[f64]) -> Vec<f64> {
    chain
        .joints
        .iter()
        .zip(u)
        .map(|(j, &u)| {
            let (lo, hi) = j.limits.map_or((-PI, PI), |l| (l.lower, l.upper));
            lo + u * (hi - lo)
        })
        .collect()
}

/// Jacobian columns vs central differences of `tip_position` (translation) and of the tip
/// rotation (rotation). Returns the largest error as a fraction of its tolerance.
fn check_jacobian_fd(chain: &Chain, q: &[f64]) -> f64 {
    let n = chain.dof();
    let l = length_scale(chain);
    let j0 = jac(chain, q);
    assert_eq!(j0.n, n);
    let r = j0.world_tip_rot;
    assert!(
        (r.transpose() * r - Matrix3::identity()).norm() < 1e-12,
        "tip rotation not orthonormal: {r}"
    );
    assert!((r.determinant() - 1.0).abs() < 1e-12);
    let mut worst: f64 = 0.0;
    for k in 0..n {
        let e = unit(n, k);
        let (qp, qm) = (shifted(q, &e, H), shifted(q, &e, -H));
        let fd_lin = (tip_position(chain, &qp) - tip_position(chain, &qm)) / (2.0 * H);
        let err = (fd_lin - j0.lin[k]).norm();
        assert!(
            err <= TOL_REL * l,
            "{}: lin column {k} at q={q:?}: analytic {:?} vs FD {:?} (error {err:e} > {:e})",
            chain.name,
            j0.lin[k],
            fd_lin,
            TOL_REL * l
        );
        worst = worst.max(err / (TOL_REL * l));
        let (jp, jm) = (jac(chain, &qp), jac(chain, &qm));
        let fd_ang = skew_vee(&(jp.world_tip_rot * jm.world_tip_rot.transpose())) / (2.0 * H);
        let err = (fd_ang - j0.ang[k]).norm();
        assert!(
            err <= TOL_ROT,
            "{}: ang column {k} at q={q:?}: analytic {:?} vs FD {:?} (error {err:e})",
            chain.name,
            j0.ang[k],
            fd_ang
        );
        worst = worst.max(err / TOL_ROT);
    }
    worst
}

/// `column_partial(j, i, k)` vs central differences of column i in q_k; also the symmetry
/// ∂lin_i/∂q_k = ∂lin_k/∂q_i (both are ∂²p/∂q_i∂q_k), which holds exactly.
fn check_column_partials_fd(chain: &Chain, q: &[f64]) -> f64 {
    let n = chain.dof();
    let l = length_scale(chain);
    let j0 = jac(chain, q);
    let mut worst: f64 = 0.0;
    for k in 0..n {
        let e = unit(n, k);
        let (jp, jm) = (jac(chain, &shifted(q, &e, H)), jac(chain, &shifted(q, &e, -H)));
        for i in 0..n {
            let fd_lin = (jp.lin[i] - jm.lin[i]) / (2.0 * H);
            let fd_ang = (jp.ang[i] - jm.ang[i]) / (2.0 * H);
            let (d_lin, d_ang) = column_partial(&j0, i, k);
            let (el, ea) = ((fd_lin - d_lin).norm(), (fd_ang - d_ang).norm());
            assert!(
                el <= TOL_REL * l && ea <= TOL_ROT,
                "{}: d col {i} / d q{k} at q={q:?}: analytic ({d_lin:?}, {d_ang:?}) vs FD ({fd_lin:?}, {fd_ang:?})",
                chain.name
            );
            worst = worst.max(el / (TOL_REL * l)).max(ea / TOL_ROT);
            let sym = (d_lin - column_partial(&j0, k, i).0).norm();
            assert!(
                sym <= 1e-12 * l,
                "{}: d lin{i}/d q{k} != d lin{k}/d q{i} (diff {sym:e})",
                chain.name
            );
        }
    }
    worst
}

/// `jacobian_dot` vs (J(q + h q̇) − J(q − h q̇))/2h and vs Σ_k q̇_k ∂J/∂q_k from `column_partial`.
fn check_jacobian_dot_fd(chain: &Chain, q: &[f64], qd: &[f64]) -> f64 {
    let n = chain.dof();
    let l = length_scale(chain);
    let j0 = jac(chain, q);
    let mut lin = [Vector3::zeros(); MAX_JOINTS];
    let mut ang = [Vector3::zeros(); MAX_JOINTS];
    jacobian_dot(&j0, qd, &mut lin, &mut ang);
    let (jp, jm) = (jac(chain, &shifted(q, qd, H)), jac(chain, &shifted(q, qd, -H)));
    let qd_sum: f64 = qd.iter().map(|v| v.abs()).sum();
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let fd_lin = (jp.lin[i] - jm.lin[i]) / (2.0 * H);
        let fd_ang = (jp.ang[i] - jm.ang[i]) / (2.0 * H);
        let (el, ea) = ((fd_lin - lin[i]).norm(), (fd_ang - ang[i]).norm());
        assert!(
            el <= TOL_REL * l && ea <= TOL_ROT,
            "{}: J̇ column {i} at q={q:?}, q̇={qd:?}: analytic ({:?}, {:?}) vs FD ({fd_lin:?}, {fd_ang:?})",
            chain.name,
            lin[i],
            ang[i]
        );
        worst = worst.max(el / (TOL_REL * l)).max(ea / TOL_ROT);
        let (mut sl, mut sa) = (Vector3::zeros(), Vector3::zeros());
        for (k, &v) in qd.iter().enumerate() {
            let (a, b) = column_partial(&j0, i, k);
            sl += a * v;
            sa += b * v;
        }
        let tol = 1e-12 * l * qd_sum.max(1.0);
        assert!(
            (sl - lin[i]).norm() <= tol && (sa - ang[i]).norm() <= tol,
            "{}: J̇ column {i} != Σ q̇_k ∂col_i/∂q_k",
            chain.name
        );
    }
    worst
}

/// All three checks; the largest error as a fraction of its tolerance.
fn check_all(chain: &Chain, q: &[f64], qd: &[f64]) -> f64 {
    check_jacobian_fd(chain, q)
        .max(check_column_partials_fd(chain, q))
        .max(check_jacobian_dot_fd(chain, q, qd))
}

fn arb_state(n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (
        prop::collection::vec(0.0..=1.0f64, n),
        prop::collection::vec(-1.0..=1.0f64, n),
    )
}

#[test]
fn shipped_models_load_with_the_expected_joints() {
    // Preconditions of the tests below, so that a loader regression shows here by name.
    assert_eq!(UMN.dof(), 2);
    assert_eq!(PRISMATIC.dof(), 5);
    assert_eq!(
        PRISMATIC
            .joints
            .iter()
            .filter(|j| j.kind == JointKind::Prismatic)
            .count(),
        3
    );
    assert_eq!(PANDA.dof(), 7);
    assert_eq!(UR5.dof(), 6);
    assert_eq!(
        UR5.joint_names(),
        [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint"
        ]
    );
}

#[test]
fn umn_jacobian_matches_the_planar_two_link_closed_form() {
    // Planar 2R arm in the xy plane: p = (l1 c1 + l2 c12, l1 s1 + l2 s12).
    let chain = &*UMN;
    for j in &chain.joints {
        assert_eq!(j.axis, Vector3::z(), "UMN arm joints turn about z");
    }
    let l1 = chain.joints[1].origin.translation.vector;
    assert_eq!(
        (l1.y, l1.z, chain.tip_in_last_m.y, chain.tip_in_last_m.z),
        (0.0, 0.0, 0.0, 0.0)
    );
    let (l1, l2) = (l1.x, chain.tip_in_last_m.x);
    for &(q1, q3) in &[(0.0, 0.0), (0.3, 1.2), (-2.0, 0.7), (1.0, -3.0), (3.1, 2.5)] {
        let j = jac(chain, &[q1, q3]);
        let (s1, c1, s12, c12) = (q1.sin(), q1.cos(), (q1 + q3).sin(), (q1 + q3).cos());
        let p = Vector3::new(l1 * c1 + l2 * c12, l1 * s1 + l2 * s12, 0.0);
        let j1 = Vector3::new(-l1 * s1 - l2 * s12, l1 * c1 + l2 * c12, 0.0);
        let j2 = Vector3::new(-l2 * s12, l2 * c12, 0.0);
        assert!((j.world_tip_m - p).norm() < 1e-15);
        assert!((j.lin[0] - j1).norm() < 1e-15 && (j.lin[1] - j2).norm() < 1e-15);
        assert_eq!((j.ang[0], j.ang[1]), (Vector3::z(), Vector3::z()));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn umn_derivatives_match_finite_differences((u, qd) in arb_state(2)) {
        check_all(&UMN, &q_in_limits(&UMN, &u), &qd);
    }

    #[test]
    fn prismatic_fixture_derivatives_match_finite_differences((u, qd) in arb_state(5)) {
        check_all(&PRISMATIC, &q_in_limits(&PRISMATIC, &u), &qd);
    }

    #[test]
    fn panda_derivatives_match_finite_differences((u, qd) in arb_state(7)) {
        check_all(&PANDA, &q_in_limits(&PANDA, &u), &qd);
    }

    #[test]
    fn ur5_derivatives_match_finite_differences((u, qd) in arb_state(6)) {
        check_all(&UR5, &q_in_limits(&UR5, &u), &qd);
    }
}

/// One random joint: origin, axis (not normalised), kind, limits as (lower, span).
type JointParams = ([f64; 3], [f64; 3], [f64; 3], bool, (f64, f64));

fn arb_joint_params() -> impl Strategy<Value = JointParams> {
    (
        prop::array::uniform3(-0.5..0.5f64),
        prop::array::uniform3(-PI..PI),
        prop::array::uniform3(-1.0..1.0f64)
            .prop_filter("axis must not be near zero", |a| Vector3::from(*a).norm() > 0.1),
        any::<bool>(),
        (-1.0..0.5f64, 0.01..1.0f64),
    )
}

fn build_chain(params: &[JointParams], tip: [f64; 3]) -> Chain {
    let joints = params
        .iter()
        .enumerate()
        .map(|(i, &(xyz, rpy, axis, prismatic, (lo, span)))| Joint {
            name: format!("j{i}"),
            kind: if prismatic {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            },
            origin: pose_from_xyz_rpy(xyz, rpy),
            axis: Vector3::from(axis).normalize(),
            limits: Some(JointLimits {
                lower: lo,
                upper: lo + span,
            }),
            armature: 0.0,
            body: Inertial::zero(),
        })
        .collect();
    Chain::new(
        "random".into(),
        "base".into(),
        "tip".into(),
        joints,
        tip.into(),
        Inertial::zero(),
    )
    .expect("random chains are built valid: 1..=8 uniquely named joints, all with limits")
}

fn arb_chain_state() -> impl Strategy<Value = (Chain, Vec<f64>, Vec<f64>)> {
    (
        prop::collection::vec(arb_joint_params(), 1..=8),
        prop::array::uniform3(-0.5..0.5f64),
    )
        .prop_flat_map(|(params, tip)| {
            let chain = build_chain(&params, tip);
            let n = chain.dof();
            (Just(chain), arb_state(n)).prop_map(|(c, (u, qd))| {
                let q = q_in_limits(&c, &u);
                (c, q, qd)
            })
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_chain_derivatives_match_finite_differences((chain, q, qd) in arb_chain_state()) {
        check_all(&chain, &q, &qd);
    }

    /// Forward kinematics vs a naive product of 4×4 transforms built from the joints' public
    /// data: the recursion's precomputed Rodrigues constants must reproduce it.
    #[test]
    fn random_chain_tip_matches_naive_transform_product((chain, q, _qd) in arb_chain_state()) {
        let mut t = nalgebra::Matrix4::<f64>::identity();
        for (j, &qi) in chain.joints.iter().zip(&q) {
            t *= j.origin.to_homogeneous();
            let motion = match j.kind {
                JointKind::Revolute => nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(j.axis), qi)
                    .to_homogeneous(),
                JointKind::Prismatic => nalgebra::Translation3::from(j.axis * qi).to_homogeneous(),
            };
            t *= motion;
        }
        let tip = t * chain.tip_in_last_m.push(1.0);
        let l = length_scale(&chain);
        let j = jac(&chain, &q);
        prop_assert!((j.world_tip_m - tip.xyz()).norm() <= 1e-13 * l, "{:?} vs {:?}", j.world_tip_m, tip.xyz());
        prop_assert!((j.world_tip_rot - t.fixed_view::<3, 3>(0, 0)).norm() <= 1e-13);
    }
}

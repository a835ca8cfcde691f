//! Robot models and forward kinematics against independent references: the published DH
//! parameters of the UR5 and the Panda, naive transform products over the URDF tree, closed-form
//! box inertias; and the loaders' errors on bad URDF and robot JSON files.

use gaincert::kinematics::{Jacobian, jacobian, tip_position};
use gaincert::model::{Chain, Inertial, JointKind, robot_json, urdf};
use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, Unit, Vector3};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::{Path, PathBuf};

fn repo_file(rel: &str) -> (PathBuf, String) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    (path, text)
}

fn load_urdf(rel: &str, base: &str, tip: &str, offset: [f64; 3]) -> Chain {
    let (path, text) = repo_file(rel);
    urdf::load(&path, &text, base, tip, offset).unwrap_or_else(|e| panic!("{e}"))
}

fn jac(chain: &Chain, q: &[f64]) -> Jacobian {
    let mut j = Jacobian::default();
    jacobian(chain, q, &mut j);
    j
}

// ---------------------------------------------------------------------------------------------
// Independent transform helpers (written out, not via the crate's pose code).

/// URDF rpy: R = Rz(yaw)·Ry(pitch)·Rx(roll).
fn rpy_matrix([r, p, y]: [f64; 3]) -> Matrix3<f64> {
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, r.cos(), -r.sin(), 0.0, r.sin(), r.cos());
    let ry = Matrix3::new(p.cos(), 0.0, p.sin(), 0.0, 1.0, 0.0, -p.sin(), 0.0, p.cos());
    let rz = Matrix3::new(y.cos(), -y.sin(), 0.0, y.sin(), y.cos(), 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

/// Inverse of [`rpy_matrix`] away from pitch = ±π/2 (callers keep |cos pitch| > 1e-3).
fn matrix_rpy(m: &Matrix3<f64>) -> [f64; 3] {
    let pitch = (-m[(2, 0)]).atan2((m[(0, 0)].powi(2) + m[(1, 0)].powi(2)).sqrt());
    [m[(2, 1)].atan2(m[(2, 2)]), pitch, m[(1, 0)].atan2(m[(0, 0)])]
}

fn homogeneous(r: &Matrix3<f64>, t: &Vector3<f64>) -> Matrix4<f64> {
    let mut m = Matrix4::<f64>::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(t);
    m
}

fn xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Matrix4<f64> {
    homogeneous(&rpy_matrix(rpy), &Vector3::from(xyz))
}

fn rot(m: &Matrix4<f64>) -> Matrix3<f64> {
    m.fixed_view::<3, 3>(0, 0).into_owned()
}

fn pos(m: &Matrix4<f64>) -> Vector3<f64> {
    m.fixed_view::<3, 1>(0, 3).into_owned()
}

/// Motion of a URDF joint at q: rotation about, or translation along, the unit axis.
fn joint_motion(kind: &str, axis: [f64; 3], q: f64) -> Matrix4<f64> {
    match kind {
        "revolute" | "continuous" => {
            Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::from(axis)), q).to_homogeneous()
        }
        "prismatic" => Translation3::from(Vector3::from(axis).normalize() * q).to_homogeneous(),
        _ => Matrix4::<f64>::identity(),
    }
}

// ---------------------------------------------------------------------------------------------
// UR5 vs its published DH parameters.

/// Classic DH: T = Rz(θ)·Tz(d)·Tx(a)·Rx(α).
fn dh_classic(theta: f64, d: f64, a: f64, alpha: f64) -> Matrix4<f64> {
    let (st, ct, sa, ca) = (theta.sin(), theta.cos(), alpha.sin(), alpha.cos());
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct,
        st,
        ct * ca,
        -ct * sa,
        a * st,
        0.0,
        sa,
        ca,
        d,
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// Modified (Craig) DH: T = Rx(α_{i−1})·Tx(a_{i−1})·Rz(θ_i)·Tz(d_i).
fn dh_modified(a: f64, alpha: f64, theta: f64, d: f64) -> Matrix4<f64> {
    let (st, ct, sa, ca) = (theta.sin(), theta.cos(), alpha.sin(), alpha.cos());
    Matrix4::new(
        ct,
        -st,
        0.0,
        a,
        st * ca,
        ct * ca,
        -sa,
        -d * sa,
        st * sa,
        ct * sa,
        ca,
        d * ca,
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// UR5 base-to-flange transform from Universal Robots' published DH table.
fn ur5_dh(q: &[f64]) -> Matrix4<f64> {
    const D: [f64; 6] = [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823];
    const A: [f64; 6] = [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0];
    const ALPHA: [f64; 6] = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
    (0..6).fold(Matrix4::<f64>::identity(), |t, i| {
        t * dh_classic(q[i], D[i], A[i], ALPHA[i])
    })
}

/// The file's `base_link-base_fixed_joint` has rpy = (0, 0, −π): the `base` frame (the UR
/// controller's frame, in which the DH table is written) is `base_link` turned by −π about z,
/// so a DH-base point p maps to base_link as Rz(−π)·p = (−x, −y, z). tool0 is 0.0823 m along the
/// wrist-3 axis from wrist_3_link, i.e. the origin of DH frame 6 (d6 along z5). The joint zero
/// positions agree with the DH table (no angle offsets): that is what this test checks.
const UR5_BASE_LINK_FROM_DH_BASE: Matrix3<f64> = Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0);

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn ur5_tool0_position_matches_the_dh_table(q in prop::collection::vec(-2.0 * PI..2.0 * PI, 6)) {
        static UR5: std::sync::LazyLock<Chain> =
            std::sync::LazyLock::new(|| load_urdf("specs/ur5/ur5_robot.urdf", "base_link", "tool0", [0.0; 3]));
        let j = jac(&UR5, &q);
        let t = ur5_dh(&q);
        let expected = UR5_BASE_LINK_FROM_DH_BASE * pos(&t);
        // The URDF rounds π/2 to 1.57079632679 (5e-12 rad) over < 1 m of arm: ≈ 5e-12 m.
        prop_assert!((j.world_tip_m - expected).norm() < 1e-9, "URDF {:?} vs DH {:?}", j.world_tip_m, expected);
        // Orientation: the wrist-3 link frame and DH frame 6 differ by a constant rotation.
        let c = |j: &Jacobian, t: &Matrix4<f64>| j.world_tip_rot.transpose() * UR5_BASE_LINK_FROM_DH_BASE * rot(t);
        let zero = [0.0; 6];
        let c0 = c(&jac(&UR5, &zero), &ur5_dh(&zero));
        prop_assert!((c(&j, &t) - c0).norm() < 1e-9);
    }
}

// ---------------------------------------------------------------------------------------------
// Panda vs Franka's published modified-DH parameters.

/// Panda base-to-frame-7 transform (Franka Emika's modified-DH table).
fn panda_dh7(q: &[f64]) -> Matrix4<f64> {
    const A: [f64; 7] = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088];
    const D: [f64; 7] = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0];
    const ALPHA: [f64; 7] = [0.0, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2];
    (0..7).fold(Matrix4::<f64>::identity(), |t, i| {
        t * dh_modified(A[i], ALPHA[i], q[i], D[i])
    })
}

/// Flange: a = 0, d = 0.107, α = 0, θ = 0 after frame 7.
const PANDA_FLANGE_D_M: f64 = 0.107;
/// panda_hand_tcp: 0.1034 m along the flange z axis (franka_description's hand TCP).
const PANDA_TCP_M: f64 = 0.1034;

fn arb_panda_q() -> impl Strategy<Value = Vec<f64>> {
    // Franka's joint limits (rad); FK holds everywhere but these are the configurations that matter.
    let lim = [
        (-2.8973, 2.8973),
        (-1.7628, 1.7628),
        (-2.8973, 2.8973),
        (-3.0718, -0.0698),
        (-2.8973, 2.8973),
        (-0.0175, 3.7525),
        (-2.8973, 2.8973),
    ];
    lim.map(|(lo, hi)| lo..hi).to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn panda_link8_matches_the_modified_dh_table(q in arb_panda_q()) {
        static LINK8: std::sync::LazyLock<Chain> =
            std::sync::LazyLock::new(|| load_urdf("specs/panda/panda.urdf", "panda_link0", "panda_link8", [0.0; 3]));
        static TCP: std::sync::LazyLock<Chain> =
            std::sync::LazyLock::new(|| load_urdf("specs/panda/panda.urdf", "panda_link0", "panda_hand_tcp", [0.0; 3]));
        static HAND: std::sync::LazyLock<Chain> = std::sync::LazyLock::new(|| {
            load_urdf("specs/panda/panda.urdf", "panda_link0", "panda_hand", [0.0, 0.0, PANDA_TCP_M])
        });
        let t7 = panda_dh7(&q);
        let z7 = rot(&t7).column(2).into_owned();
        let flange = pos(&t7) + z7 * PANDA_FLANGE_D_M;
        let j = jac(&LINK8, &q);
        prop_assert!((j.world_tip_m - flange).norm() < 1e-9, "URDF {:?} vs DH {:?}", j.world_tip_m, flange);
        // franka_description's link frames are the DH frames: panda_link7 = DH frame 7.
        prop_assert!((j.world_tip_rot - rot(&t7)).norm() < 1e-9);
        let tcp = flange + z7 * PANDA_TCP_M;
        prop_assert!((tip_position(&TCP, &q) - tcp).norm() < 1e-9);
        // The loader's tip offset (in the tip link's frame) is the same point as the TCP link.
        prop_assert!((tip_position(&HAND, &q) - tcp).norm() < 1e-9);
    }
}

// ---------------------------------------------------------------------------------------------
// Mass properties: the chain's bodies must carry the whole URDF tree's mass, first and second
// moments, computed here by a naive walk over every link with off-chain joints at 0.

/// World-frame total mass, first moment Σ m c and second moment about the world origin.
fn moments(bodies: impl Iterator<Item = (Matrix4<f64>, Inertial)>) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let (mut m, mut mc, mut i0) = (0.0, Vector3::zeros(), Matrix3::zeros());
    for (t, b) in bodies {
        let r = rot(&t);
        let c = r * b.com_m + pos(&t);
        m += b.mass_kg;
        mc += c * b.mass_kg;
        i0 += r * b.inertia_kg_m2 * r.transpose()
            + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * b.mass_kg;
    }
    (m, mc, i0)
}

fn tree_moments(text: &str, base: &str, chain: &Chain, q: &[f64]) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let robot = urdf_rs::read_from_string(text).expect("shipped URDF parses");
    let mut stack = vec![(base.to_string(), Matrix4::<f64>::identity())];
    let mut bodies = Vec::new();
    while let Some((name, t)) = stack.pop() {
        let link = robot.links.iter().find(|l| l.name == name).expect("link exists");
        let o = &link.inertial.origin;
        let i = &link.inertial.inertia;
        let body = Inertial {
            mass_kg: link.inertial.mass.value,
            com_m: Vector3::zeros(),
            inertia_kg_m2: Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz),
        };
        bodies.push((t * xyz_rpy(o.xyz.0, o.rpy.0), body));
        for j in robot.joints.iter().filter(|j| j.parent.link == name) {
            let qj = chain.joint_index(&j.name).map_or(0.0, |k| q[k]);
            let kind = format!("{:?}", j.joint_type).to_lowercase();
            let tc = t * xyz_rpy(j.origin.xyz.0, j.origin.rpy.0) * joint_motion(&kind, j.axis.xyz.0, qj);
            stack.push((j.child.link.clone(), tc));
        }
    }
    moments(bodies.into_iter())
}

fn chain_moments(chain: &Chain, q: &[f64]) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let mut t = Matrix4::<f64>::identity();
    let mut bodies = vec![(t, chain.base_body)];
    for (j, &qi) in chain.joints.iter().zip(q) {
        let kind = if j.kind == JointKind::Prismatic {
            "prismatic"
        } else {
            "revolute"
        };
        t = t * j.origin.to_homogeneous() * joint_motion(kind, j.axis.into(), qi);
        bodies.push((t, j.body));
    }
    moments(bodies.into_iter())
}

fn check_moments(rel: &str, base: &str, tip: &str, q: &[f64]) {
    let chain = load_urdf(rel, base, tip, [0.0; 3]);
    let (_, text) = repo_file(rel);
    let (m0, mc0, i0) = tree_moments(&text, base, &chain, q);
    let (m1, mc1, i1) = chain_moments(&chain, q);
    assert!(m0 > 1.0, "{rel}: test needs massive links, total {m0}");
    assert!((m0 - m1).abs() < 1e-12 * m0, "{rel}: mass {m1} vs tree {m0}");
    assert!(
        (mc0 - mc1).norm() < 1e-12 * m0,
        "{rel}: first moment {mc1:?} vs tree {mc0:?}"
    );
    assert!(
        (i0 - i1).norm() < 1e-12 * i0.norm(),
        "{rel}: second moment {i1} vs tree {i0}"
    );
}

#[test]
fn panda_bodies_carry_the_whole_tree_mass_properties() {
    // Hand and fingers (a prismatic side branch, locked at 0, and a mimic joint off the chain).
    for q in [[0.0; 7], [0.3, -0.5, 1.1, -2.0, 0.4, 1.9, -0.7]] {
        check_moments("specs/panda/panda.urdf", "panda_link0", "panda_hand_tcp", &q);
        check_moments("specs/panda/panda.urdf", "panda_link0", "panda_link8", &q);
    }
}

#[test]
fn ur5_bodies_carry_the_whole_tree_mass_properties() {
    for q in [[0.0; 6], [0.3, -1.5, 1.1, -2.0, 0.4, 2.9]] {
        check_moments("specs/ur5/ur5_robot.urdf", "base_link", "tool0", &q);
    }
}

// ---------------------------------------------------------------------------------------------
// Generated URDFs: fixed-joint folding and inertia merging.

struct UJoint {
    name: String,
    kind: &'static str,
    parent: String,
    child: String,
    xyz: [f64; 3],
    rpy: [f64; 3],
    axis: [f64; 3],
    limits: Option<(f64, f64)>,
}

/// A link's inertial: origin xyz, mass, inertia tensor (axes of the link frame).
type UInertial = ([f64; 3], f64, Matrix3<f64>);

fn urdf_text(links: &[(String, Option<UInertial>)], joints: &[UJoint]) -> String {
    let v = |a: [f64; 3]| format!("{} {} {}", a[0], a[1], a[2]);
    let mut s = String::from("<?xml version=\"1.0\"?>\n<robot name=\"generated\">\n");
    for (name, inertial) in links {
        match inertial {
            None => s += &format!("  <link name=\"{name}\"/>\n"),
            Some((com, m, i)) => {
                s += &format!(
                    "  <link name=\"{name}\"><inertial><origin xyz=\"{}\" rpy=\"0 0 0\"/><mass value=\"{m}\"/>\
                     <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/></inertial></link>\n",
                    v(*com),
                    i[(0, 0)],
                    i[(0, 1)],
                    i[(0, 2)],
                    i[(1, 1)],
                    i[(1, 2)],
                    i[(2, 2)]
                )
            }
        }
    }
    for j in joints {
        s += &format!(
            "  <joint name=\"{}\" type=\"{}\"><parent link=\"{}\"/><child link=\"{}\"/><origin xyz=\"{}\" rpy=\"{}\"/>",
            j.name,
            j.kind,
            j.parent,
            j.child,
            v(j.xyz),
            v(j.rpy)
        );
        if j.kind != "fixed" {
            s += &format!("<axis xyz=\"{}\"/>", v(j.axis));
        }
        if let Some((lo, hi)) = j.limits {
            s += &format!("<limit lower=\"{lo}\" upper=\"{hi}\" effort=\"1\" velocity=\"1\"/>");
        }
        s += "</joint>\n";
    }
    s + "</robot>\n"
}

/// One moving joint of a generated chain: its origin O (xyz, rpy), axis, prismatic or not,
/// and the fixed joints F₁…F_m (xyz, rpy) to insert before it in the interleaved version.
type MovingParams = ([f64; 3], [f64; 3], [f64; 3], bool, Vec<([f64; 3], [f64; 3])>);

fn arb_pose() -> impl Strategy<Value = ([f64; 3], [f64; 3])> {
    (prop::array::uniform3(-0.4..0.4f64), prop::array::uniform3(-PI..PI))
}

fn arb_moving() -> impl Strategy<Value = MovingParams> {
    (
        prop::array::uniform3(-0.4..0.4f64),
        prop::array::uniform3(-PI..PI),
        prop::array::uniform3(-1.0..1.0f64).prop_filter("non-zero axis", |a| Vector3::from(*a).norm() > 0.1),
        any::<bool>(),
        prop::collection::vec(arb_pose(), 0..=2),
    )
}

/// The plain URDF (moving joints only, origins O_i) and the interleaved one (fixed joints F
/// before each moving joint, whose origin becomes G = (ΠF)⁻¹·O, and after the last one, with
/// the tip offset moved to the new tip link). Returns (plain, plain tip offset, interleaved,
/// interleaved tip offset, interleaved joints for the naive FK, min |cos pitch| of the G's).
fn fold_pair(
    moving: &[MovingParams],
    tail: &[([f64; 3], [f64; 3])],
    tip: [f64; 3],
) -> (String, [f64; 3], String, [f64; 3], Vec<UJoint>, f64) {
    let (mut plain_links, mut plain_joints) = (vec![("base".to_string(), None)], Vec::new());
    let (mut links, mut joints) = (vec![("base".to_string(), None)], Vec::new());
    let mut min_cos: f64 = 1.0;
    let (mut prev_plain, mut prev) = ("base".to_string(), "base".to_string());
    for (i, (xyz, rpy, axis, prismatic, fixed)) in moving.iter().enumerate() {
        let kind = if *prismatic { "prismatic" } else { "revolute" };
        let limits = Some((-0.5, 0.5));
        let child = format!("l{i}");
        plain_links.push((child.clone(), None));
        plain_joints.push(UJoint {
            name: format!("m{i}"),
            kind,
            parent: prev_plain.clone(),
            child: child.clone(),
            xyz: *xyz,
            rpy: *rpy,
            axis: *axis,
            limits,
        });
        prev_plain = child.clone();
        let mut f_total = Matrix4::<f64>::identity();
        for (k, (fx, fr)) in fixed.iter().enumerate() {
            let fl = format!("f{i}_{k}");
            links.push((fl.clone(), None));
            joints.push(UJoint {
                name: format!("fixed{i}_{k}"),
                kind: "fixed",
                parent: prev.clone(),
                child: fl.clone(),
                xyz: *fx,
                rpy: *fr,
                axis: [1.0, 0.0, 0.0],
                limits: None,
            });
            f_total *= xyz_rpy(*fx, *fr);
            prev = fl;
        }
        let g = f_total.try_inverse().expect("rigid transforms are invertible") * xyz_rpy(*xyz, *rpy);
        let g_rot = rot(&g);
        min_cos = min_cos.min((g_rot[(0, 0)].powi(2) + g_rot[(1, 0)].powi(2)).sqrt());
        links.push((child.clone(), None));
        joints.push(UJoint {
            name: format!("m{i}"),
            kind,
            parent: prev.clone(),
            child: child.clone(),
            xyz: pos(&g).into(),
            rpy: matrix_rpy(&g_rot),
            axis: *axis,
            limits,
        });
        prev = child;
    }
    let mut f_tail = Matrix4::<f64>::identity();
    for (k, (fx, fr)) in tail.iter().enumerate() {
        let fl = format!("tail{k}");
        links.push((fl.clone(), None));
        joints.push(UJoint {
            name: format!("tail_fixed{k}"),
            kind: "fixed",
            parent: prev.clone(),
            child: fl.clone(),
            xyz: *fx,
            rpy: *fr,
            axis: [1.0, 0.0, 0.0],
            limits: None,
        });
        f_tail *= xyz_rpy(*fx, *fr);
        prev = fl;
    }
    let plain_tip = f_tail * Vector3::from(tip).push(1.0);
    (
        urdf_text(&plain_links, &plain_joints),
        plain_tip.xyz().into(),
        urdf_text(&links, &joints),
        tip,
        joints,
        min_cos,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Fixed joints interleaved anywhere on the path give the same chain (origins, tip,
    /// Jacobian) as the chain written without them, and the same tip as a naive product of
    /// every joint's transform.
    #[test]
    fn fixed_joints_fold_into_the_equivalent_chain(
        moving in prop::collection::vec(arb_moving(), 1..=5),
        tail in prop::collection::vec(arb_pose(), 0..=2),
        tip in prop::array::uniform3(-0.3..0.3f64),
        u in prop::collection::vec(-0.5..0.5f64, 5),
    ) {
        let (plain, plain_tip, inter, inter_tip, inter_joints, min_cos) = fold_pair(&moving, &tail, tip);
        prop_assume!(min_cos > 1e-3); // rpy extraction is ill-conditioned at gimbal lock
        let tip_link = if tail.is_empty() { format!("l{}", moving.len() - 1) } else { format!("tail{}", tail.len() - 1) };
        let a = urdf::load(Path::new("plain.urdf"), &plain, "base", &format!("l{}", moving.len() - 1), plain_tip)
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        let b = urdf::load(Path::new("interleaved.urdf"), &inter, "base", &tip_link, inter_tip)
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(a.joint_names(), b.joint_names());
        let q = &u[..a.dof()];
        for (ja, jb) in a.joints.iter().zip(&b.joints) {
            prop_assert!((ja.origin.to_homogeneous() - jb.origin.to_homogeneous()).norm() < 1e-12);
            prop_assert!((ja.axis - jb.axis).norm() < 1e-15);
        }
        let (ja, jb) = (jac(&a, q), jac(&b, q));
        prop_assert!((ja.world_tip_m - jb.world_tip_m).norm() < 1e-12);
        prop_assert!((ja.world_tip_rot - jb.world_tip_rot).norm() < 1e-12);
        for i in 0..a.dof() {
            prop_assert!((ja.lin[i] - jb.lin[i]).norm() < 1e-12 && (ja.ang[i] - jb.ang[i]).norm() < 1e-12);
        }
        // Naive FK over the interleaved file's joints in order (it is a single path).
        let mut t = Matrix4::<f64>::identity();
        let mut k = 0;
        for j in &inter_joints {
            let qj = if j.kind == "fixed" { 0.0 } else { k += 1; q[k - 1] };
            t = t * xyz_rpy(j.xyz, j.rpy) * joint_motion(j.kind, j.axis, qj);
        }
        let naive = (t * Vector3::from(inter_tip).push(1.0)).xyz();
        prop_assert!((jb.world_tip_m - naive).norm() < 1e-12, "{:?} vs naive {:?}", jb.world_tip_m, naive);
    }
}

/// Inertia of a uniform box (mass m, edges x, y, z) about its centre, box axes.
fn box_inertia(m: f64, [x, y, z]: [f64; 3]) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(y * y + z * z, x * x + z * z, x * x + y * y)) * (m / 12.0)
}

/// A URDF whose body `body` (moved by j1, or the base) is a uniform box of mass 2m, edges
/// (2a, b, c), centre c0 and orientation Q in the body's frame — written either as one link or
/// as two half boxes (a, b, c) in two links joined by a fixed joint with pose `split`. With
/// `on_path`, the next joint hangs off the second half (the fixed joint is on the chain);
/// otherwise the second half is a side branch.
fn split_box_urdf(split: Option<([f64; 3], [f64; 3])>, on_path: bool, in_base: bool) -> (String, Inertial) {
    let (m, a, b, c) = (1.5, 0.4, 0.1, 0.06);
    let c0 = Vector3::new(0.25, -0.03, 0.04);
    let q_box = rpy_matrix([0.3, -0.6, 1.1]);
    let whole = Inertial {
        mass_kg: 2.0 * m,
        com_m: c0,
        inertia_kg_m2: q_box * box_inertia(2.0 * m, [2.0 * a, b, c]) * q_box.transpose(),
    };
    let half = q_box * box_inertia(m, [a, b, c]) * q_box.transpose();
    let dx = q_box * Vector3::new(a / 2.0, 0.0, 0.0);
    let body = if in_base { "base" } else { "body" };
    let mut links = vec![("tip".to_string(), None)];
    let mut joints = vec![];
    let mut attach = body.to_string();
    match split {
        None => links.push((body.into(), Some((c0.into(), 2.0 * m, whole.inertia_kg_m2)))),
        Some((xyz, rpy)) => {
            let f = xyz_rpy(xyz, rpy);
            let (fr, ft) = (rot(&f), pos(&f));
            links.push((body.into(), Some(((c0 - dx).into(), m, half))));
            // The second half in the child frame: centre F⁻¹(c0 + dx), tensor Rᵀ·I·R.
            let com_b = fr.transpose() * (c0 + dx - ft);
            links.push((format!("{body}_b"), Some((com_b.into(), m, fr.transpose() * half * fr))));
            joints.push(UJoint {
                name: "split".into(),
                kind: "fixed",
                parent: body.into(),
                child: format!("{body}_b"),
                xyz,
                rpy,
                axis: [1.0, 0.0, 0.0],
                limits: None,
            });
            if on_path {
                attach = format!("{body}_b");
            }
        }
    }
    let rev = |name: &str, parent: &str, child: &str| UJoint {
        name: name.into(),
        kind: "revolute",
        parent: parent.into(),
        child: child.into(),
        xyz: [0.1, 0.2, 0.3],
        rpy: [0.2, 0.1, -0.4],
        axis: [0.0, 1.0, 0.0],
        limits: Some((-1.0, 1.0)),
    };
    if in_base {
        joints.push(rev("j1", &attach, "tip"));
    } else {
        links.push(("base".into(), None));
        joints.push(rev("j1", "base", body));
        joints.push(rev("j2", &attach, "tip"));
    }
    (urdf_text(&links, &joints), whole)
}

fn assert_inertial_close(got: &Inertial, want: &Inertial, what: &str) {
    assert!(
        (got.mass_kg - want.mass_kg).abs() < 1e-12,
        "{what}: mass {} vs {}",
        got.mass_kg,
        want.mass_kg
    );
    assert!(
        (got.com_m - want.com_m).norm() < 1e-12,
        "{what}: com {:?} vs {:?}",
        got.com_m,
        want.com_m
    );
    assert!(
        (got.inertia_kg_m2 - want.inertia_kg_m2).norm() < 1e-12 * want.inertia_kg_m2.norm(),
        "{what}: inertia {} vs {}",
        got.inertia_kg_m2,
        want.inertia_kg_m2
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// A link split into two fixed-joined halves (any fixed pose, on the chain or as a side
    /// branch, in a moving body or the base) merges to the closed-form inertia of the whole box.
    #[test]
    fn split_link_merges_to_the_whole_box(split in arb_pose(), on_path in any::<bool>(), in_base in any::<bool>()) {
        for s in [None, Some(split)] {
            let (text, whole) = split_box_urdf(s, on_path, in_base);
            let chain = urdf::load(Path::new("split.urdf"), &text, "base", "tip", [0.0; 3])
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            let got = if in_base { chain.base_body } else { chain.joints[0].body };
            assert_inertial_close(&got, &whole, &format!("split {s:?}, on_path {on_path}, in_base {in_base}"));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// URDF import errors.

fn urdf_err(file: &str, base: &str, tip: &str) -> gaincert::input::InputError {
    let (path, text) = repo_file(&format!("tests/data/urdf/{file}"));
    match urdf::load(&path, &text, base, tip, [0.0; 3]) {
        Ok(c) => panic!("{file}: expected an error, loaded {} joints", c.dof()),
        Err(e) => {
            assert_eq!(e.file, path, "the error names the file");
            e
        }
    }
}

fn assert_urdf_err(file: &str, base: &str, tip: &str, field: Option<&str>, words: &[&str]) {
    let e = urdf_err(file, base, tip);
    assert_eq!(e.field.as_deref(), field, "{file}: {e}");
    for w in words {
        assert!(e.message.contains(w), "{file}: message should mention {w:?}: {e}");
    }
}

#[test]
fn urdf_fixture_loads_with_fixed_and_side_links_folded() {
    let chain = load_urdf("tests/data/urdf/serial3.urdf", "base", "flange", [0.0, 0.0, 0.0]);
    assert_eq!(chain.joint_names(), ["j1", "j2", "j3"]);
    assert_eq!(chain.joints[1].kind, JointKind::Prismatic);
    assert_eq!(chain.joints[2].limits, None, "continuous joints have no limits");
    assert_eq!(chain.tip_in_last_m, Vector3::new(0.05, 0.0, 0.0));
    assert!(
        (chain.joints[0].body.mass_kg - 2.2).abs() < 1e-15,
        "link1 carries the fixed sensor"
    );
}

#[test]
fn urdf_floating_joint_on_the_path_is_named() {
    assert_urdf_err(
        "floating_on_path.urdf",
        "base",
        "flange",
        Some("joint[j2]"),
        &["`j2`", "floating"],
    );
}

#[test]
fn urdf_planar_joint_on_the_path_is_named() {
    assert_urdf_err(
        "planar_on_path.urdf",
        "base",
        "flange",
        Some("joint[j2]"),
        &["`j2`", "planar"],
    );
}

#[test]
fn urdf_missing_link_is_named() {
    assert_urdf_err(
        "missing_link.urdf",
        "base",
        "flange",
        Some("joint[j2].child"),
        &["`j2`", "`ghost`"],
    );
}

#[test]
fn urdf_tip_not_below_base_is_named() {
    // flange and sensor are on different branches below link1.
    assert_urdf_err(
        "serial3.urdf",
        "sensor",
        "flange",
        Some("link[flange]"),
        &["`flange`", "`sensor`", "not below"],
    );
    // Base below the tip.
    assert_urdf_err(
        "serial3.urdf",
        "link2",
        "link1",
        Some("link[link1]"),
        &["`link1`", "`link2`"],
    );
}

#[test]
fn urdf_zero_axis_is_named() {
    assert_urdf_err(
        "zero_axis.urdf",
        "base",
        "flange",
        Some("joint[j2].axis"),
        &["`j2`", "zero-length"],
    );
}

/// A second link or joint of the same name is refused (the tree is built by name, so it would
/// silently replace the first).
#[test]
fn urdf_duplicate_names_are_refused() {
    let (path, text) = repo_file("tests/data/urdf/serial3.urdf");
    let twice = |tag: &str, name: &str| {
        let open = format!("<{tag} name=\"{name}\"");
        let at = text.find(&open).unwrap_or_else(|| panic!("{open}"));
        let end = text[at..]
            .find(&format!("</{tag}>"))
            .map(|e| at + e + tag.len() + 3)
            .unwrap();
        format!("{}{}{}", &text[..end], &text[at..end], &text[end..])
    };
    for (tag, name) in [("link", "base"), ("joint", "j2")] {
        let e = urdf::load(&path, &twice(tag, name), "base", "flange", [0.0; 3]).unwrap_err();
        assert_eq!(e.field.as_deref(), Some(format!("{tag}[{name}]").as_str()), "{e}");
        assert!(e.message.contains("unique"), "{e}");
    }
}

/// Elements nested far deeper than any URDF are refused with their line and column before the
/// recursive parser sees them (15 000 levels once overflowed its stack).
#[test]
fn urdf_deep_nesting_is_refused_not_a_stack_overflow() {
    let deep = format!(
        "<robot name=\"r\">\n{}{}</robot>",
        "<link name=\"a\">".repeat(15_000),
        "</link>".repeat(15_000)
    );
    let e = urdf::load(Path::new("deep.urdf"), &deep, "base", "flange", [0.0; 3]).unwrap_err();
    assert!(e.message.contains("nested 65 deep"), "{e}");
    assert_eq!(e.line_col.map(|l| l.0), Some(2), "{e}");
}

#[test]
fn urdf_unknown_base_or_tip_link_is_named() {
    assert_urdf_err("serial3.urdf", "nope", "flange", Some("link[nope]"), &["`nope`"]);
    assert_urdf_err("serial3.urdf", "base", "tool0", Some("link[tool0]"), &["`tool0`"]);
}

#[test]
fn urdf_malformed_xml_names_the_element_and_line() {
    let e = urdf_err("malformed.urdf", "base", "flange");
    assert!(e.message.starts_with("malformed URDF"), "{e}");
    assert!(!e.message.contains('\n'), "{e}");
    // `<link name="link3">` is never closed: the mismatch shows at `</robot>`, and XML has
    // lines, so the error must carry that line and name the unclosed element.
    let (_, text) = repo_file("tests/data/urdf/malformed.urdf");
    let line = 1 + text
        .lines()
        .position(|l| l.contains("</robot>"))
        .expect("fixture ends with </robot>");
    assert_eq!(e.line_col.map(|(l, _)| l), Some(line), "{e}");
    assert!(e.message.contains("link"), "{e}");
}

#[test]
fn urdf_mimic_joint_on_the_path_is_named() {
    assert_urdf_err(
        "mimic_on_path.urdf",
        "base",
        "flange",
        Some("joint[j2]"),
        &["`j2`", "mimic"],
    );
    // Off the path a mimic joint is harmless: the Panda's second finger mimics the first.
    load_urdf("specs/panda/panda.urdf", "panda_link0", "panda_hand_tcp", [0.0; 3]);
}

#[test]
fn urdf_prismatic_joint_without_limits_is_named() {
    assert_urdf_err(
        "prismatic_no_limits.urdf",
        "base",
        "flange",
        Some("joint[j2].limit"),
        &["`j2`"],
    );
}

#[test]
fn urdf_no_moving_joint_is_an_error() {
    let e = urdf_err("serial3.urdf", "link3", "flange");
    assert!(
        e.message.contains("no moving joint") && e.message.contains("`link3`"),
        "{e}"
    );
}

#[test]
fn urdf_non_finite_origin_is_named() {
    // urdf-rs parses "nan" as a float; a NaN origin would poison every Jacobian downstream.
    assert_urdf_err(
        "nan_origin.urdf",
        "base",
        "flange",
        Some("joint[j2].origin"),
        &["`j2`", "finite"],
    );
}

#[test]
fn urdf_non_finite_inertial_origin_is_named() {
    assert_urdf_err(
        "nan_inertial_origin.urdf",
        "base",
        "flange",
        Some("link[link2].inertial.origin"),
        &["finite"],
    );
}

// ---------------------------------------------------------------------------------------------
// Robot JSON errors.

fn robot_json_value() -> serde_json::Value {
    serde_json::json!({
        "schema": "gaincert.robot.v1",
        "name": "two",
        "base_link": "base",
        "joints": [
            { "name": "shoulder", "type": "revolute",
              "origin": { "xyz_m": [0.0, 0.0, 0.1], "rpy_rad": [0.0, 0.0, 0.0] }, "axis": [0.0, 0.0, 1.0],
              "limits": { "lower_rad": -1.0, "upper_rad": 1.0 },
              "link": { "name": "l1", "mass_kg": 1.0, "com_m": [0.1, 0.0, 0.0],
                        "inertia_kg_m2": { "ixx": 0.001, "iyy": 0.01, "izz": 0.01 } } },
            { "name": "slide", "type": "prismatic",
              "origin": { "xyz_m": [0.3, 0.0, 0.0], "rpy_rad": [0.0, 0.0, 0.0] }, "axis": [1.0, 0.0, 0.0],
              "limits": { "lower_m": 0.0, "upper_m": 0.2 },
              "link": { "name": "l2", "mass_kg": 0.5, "com_m": [0.0, 0.0, 0.0],
                        "inertia_kg_m2": { "ixx": 0.001, "iyy": 0.001, "izz": 0.001 } } }
        ],
        "tip": { "offset_m": [0.05, 0.0, 0.0] }
    })
}

fn json_result(v: &serde_json::Value) -> Result<Chain, gaincert::input::InputError> {
    robot_json::load(
        Path::new("robot.json"),
        &serde_json::to_string_pretty(v).expect("a Value serialises"),
    )
}

fn json_err(v: &serde_json::Value) -> gaincert::input::InputError {
    match json_result(v) {
        Ok(_) => panic!("expected an error for {v}"),
        Err(e) => {
            assert_eq!(e.file, Path::new("robot.json"));
            e
        }
    }
}

#[test]
fn robot_json_template_is_valid() {
    let c = json_result(&robot_json_value()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.joint_names(), ["shoulder", "slide"]);
    assert_eq!(c.tip_link, "l2");
}

#[test]
fn robot_json_unknown_key_is_named() {
    let mut v = robot_json_value();
    v["joints"][0]["lenght_m"] = 0.3.into();
    let e = json_err(&v);
    assert!(e.message.contains("unknown field `lenght_m`"), "{e}");
    assert!(e.field.as_deref().is_some_and(|f| f.starts_with("joints[0]")), "{e}");
    assert!(e.line_col.is_some());
}

#[test]
fn robot_json_zero_axis_is_named() {
    let mut v = robot_json_value();
    v["joints"][1]["axis"] = serde_json::json!([0.0, 0.0, 0.0]);
    let e = json_err(&v);
    assert_eq!(e.field.as_deref(), Some("joints[1].axis"), "{e}");
    assert!(
        e.message.contains("`slide`") && e.message.contains("zero-length"),
        "{e}"
    );
}

#[test]
fn robot_json_wrong_schema_is_named() {
    let mut v = robot_json_value();
    v["schema"] = "gaincert.robot.v2".into();
    let e = json_err(&v);
    assert_eq!(e.field.as_deref(), Some("schema"), "{e}");
    assert!(
        e.message.contains("gaincert.robot.v1") && e.message.contains("v2"),
        "{e}"
    );
}

#[test]
fn robot_json_lower_not_below_upper_is_named() {
    for (lo, hi) in [(1.0, 1.0), (1.0, -1.0)] {
        let mut v = robot_json_value();
        v["joints"][0]["limits"] = serde_json::json!({ "lower_rad": lo, "upper_rad": hi });
        let e = json_err(&v);
        assert_eq!(e.field.as_deref(), Some("joints[0].limits"), "{e}");
        assert!(e.message.contains("below"), "{e}");
    }
}

#[test]
fn robot_json_non_number_is_named_with_position() {
    // JSON has no NaN; the nearest bad input is a string (or an overflowing literal).
    let mut v = robot_json_value();
    v["joints"][1]["origin"]["xyz_m"][0] = "NaN".into();
    let e = json_err(&v);
    assert_eq!(e.field.as_deref(), Some("joints[1].origin.xyz_m[0]"), "{e}");
    assert!(e.message.contains("invalid type"), "{e}");
    assert!(e.line_col.is_some_and(|(l, _)| l > 1), "{e:?}");
    let text = serde_json::to_string(&robot_json_value())
        .expect("serialises")
        .replace("\"mass_kg\":0.5", "\"mass_kg\":1e999");
    assert!(text.contains("1e999"));
    let e = robot_json::load(Path::new("robot.json"), &text).expect_err("1e999 is out of range");
    assert_eq!(e.field.as_deref(), Some("joints[1].link.mass_kg"), "{e}");
}

#[test]
fn robot_json_prismatic_with_rad_limits_is_named() {
    let mut v = robot_json_value();
    v["joints"][1]["limits"] = serde_json::json!({ "lower_rad": 0.0, "upper_rad": 0.2 });
    let e = json_err(&v);
    assert_eq!(e.field.as_deref(), Some("joints[1].limits"), "{e}");
    assert!(e.message.contains("lower_m") && e.message.contains("prismatic"), "{e}");
    // And the converse.
    let mut v = robot_json_value();
    v["joints"][0]["limits"] = serde_json::json!({ "lower_m": -1.0, "upper_m": 1.0 });
    let e = json_err(&v);
    assert_eq!(e.field.as_deref(), Some("joints[0].limits"), "{e}");
    assert!(e.message.contains("lower_rad"), "{e}");
}

#[test]
fn robot_json_duplicate_joint_names_are_named() {
    let mut v = robot_json_value();
    v["joints"][1]["name"] = "shoulder".into();
    let e = json_err(&v);
    assert_eq!(e.field.as_deref(), Some("joints"), "{e}");
    assert!(e.message.contains("`shoulder`") && e.message.contains("twice"), "{e}");
}

#[test]
fn robot_json_prismatic_without_limits_and_empty_chain_are_errors() {
    let mut v = robot_json_value();
    v["joints"][1]
        .as_object_mut()
        .expect("joint is an object")
        .remove("limits");
    let e = json_err(&v);
    assert!(e.message.contains("`slide`") && e.message.contains("no limits"), "{e}");
    let mut v = robot_json_value();
    v["joints"] = serde_json::json!([]);
    let e = json_err(&v);
    assert!(e.message.contains("no moving joint"), "{e}");
}

#[test]
fn robot_json_bad_mass_properties_are_named() {
    let mut v = robot_json_value();
    v["joints"][0]["link"]["mass_kg"] = (-1.0).into();
    assert_eq!(json_err(&v).field.as_deref(), Some("joints[0].link.mass_kg"));
    let mut v = robot_json_value();
    // Principal moments 0.001, 0.001, 0.01 violate Izz ≤ Ixx + Iyy.
    v["joints"][0]["link"]["inertia_kg_m2"] = serde_json::json!({ "ixx": 0.001, "iyy": 0.001, "izz": 0.01 });
    let e = json_err(&v);
    assert_eq!(e.field.as_deref(), Some("joints[0].link.inertia_kg_m2"), "{e}");
    assert!(e.message.contains("triangle"), "{e}");
}

//! URDF import (via urdf-rs): the serial chain from a named base link to a named tip link.
//!
//! Fixed joints on the path are composed into the next moving joint's origin (or into the tip
//! transform); the inertia of every link rigidly carried by a moving body — fixed children and
//! side branches, with any side-branch joints locked at 0 — is merged into that body. Revolute,
//! continuous and prismatic joints are supported; floating, planar and spherical joints on the
//! path, mimic joints, missing links, zero-length axes and tips not below the base are errors
//! naming the element.

use super::{Chain, Inertial, Joint, JointKind, JointLimits, pose_from_xyz_rpy};
use crate::input::InputError;
use nalgebra::{Isometry3, Matrix3, Vector3};
use std::collections::HashMap;
use std::path::Path;
use urdf_rs::JointType;

/// Loads the chain `base_link → tip_link` of a URDF text; `tip_offset_m` is the tip point in
/// the tip link's frame.
pub fn load(
    path: &Path,
    text: &str,
    base_link: &str,
    tip_link: &str,
    tip_offset_m: [f64; 3],
) -> Result<Chain, InputError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| xml_error(path, text, &e.to_string()))?;
    let err = |field: String, msg: String| InputError::new(path, Some(&field), msg);
    // urdf-rs parses "nan"/"inf" as floats and does not check them.
    for j in &robot.joints {
        if !(super::finite3(j.origin.xyz.0) && super::finite3(j.origin.rpy.0)) {
            return Err(err(
                format!("joint[{}].origin", j.name),
                format!("joint `{}` has a non-finite origin: expected finite numbers", j.name),
            ));
        }
    }
    for l in &robot.links {
        let o = &l.inertial.origin;
        if !(super::finite3(o.xyz.0) && super::finite3(o.rpy.0)) {
            return Err(err(
                format!("link[{}].inertial.origin", l.name),
                format!(
                    "link `{}` has a non-finite inertial origin: expected finite numbers",
                    l.name
                ),
            ));
        }
    }

    let links: HashMap<&str, &urdf_rs::Link> = robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    for name in [base_link, tip_link] {
        if !links.contains_key(name) {
            return Err(err(
                format!("link[{name}]"),
                format!("no link named `{name}` in the URDF"),
            ));
        }
    }
    // Every joint's parent and child must exist; each child has exactly one parent joint.
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains_key(l.as_str()) {
                return Err(err(
                    format!("joint[{}].{role}", j.name),
                    format!("joint `{}` names missing link `{l}`", j.name),
                ));
            }
        }
        if parent_joint.insert(j.child.link.as_str(), j).is_some() {
            return Err(err(
                format!("joint[{}].child", j.name),
                format!("link `{}` has two parent joints", j.child.link),
            ));
        }
    }
    // Walk up from the tip to the base.
    let mut path_joints: Vec<&urdf_rs::Joint> = Vec::new();
    let mut cur = tip_link;
    while cur != base_link {
        let Some(j) = parent_joint.get(cur) else {
            return Err(err(
                format!("link[{tip_link}]"),
                format!(
                    "tip link `{tip_link}` is not below base link `{base_link}` (the branch from it ends at root link `{cur}`)"
                ),
            ));
        };
        path_joints.push(j);
        cur = j.parent.link.as_str();
        if path_joints.len() > robot.joints.len() {
            return Err(err("joint".into(), "the URDF's joints form a cycle".into()));
        }
    }
    path_joints.reverse();

    // Children of each link, for the rigid-subtree inertia merge.
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let on_path: Vec<&str> = std::iter::once(base_link)
        .chain(path_joints.iter().map(|j| j.child.link.as_str()))
        .collect();

    // Inertia of a link and everything rigidly attached to it that is not on the path, in the link frame.
    fn subtree(
        link: &str,
        links: &HashMap<&str, &urdf_rs::Link>,
        children: &HashMap<&str, Vec<&urdf_rs::Joint>>,
        on_path: &[&str],
    ) -> Inertial {
        let l = links[link];
        let o = &l.inertial.origin;
        let i = &l.inertial.inertia;
        let own = Inertial {
            mass_kg: l.inertial.mass.value,
            com_m: Vector3::zeros(),
            inertia_kg_m2: Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz),
        }
        .transformed(&pose_from_xyz_rpy(o.xyz.0, o.rpy.0));
        let mut acc = own;
        for j in children.get(link).map(|v| v.as_slice()).unwrap_or(&[]) {
            if on_path.contains(&j.child.link.as_str()) {
                continue;
            }
            let sub = subtree(&j.child.link, links, children, on_path);
            acc = acc.merged(&sub.transformed(&pose_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0)));
        }
        acc
    }

    for l in &robot.links {
        let i = &l.inertial.inertia;
        let t = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
        if !(l.inertial.mass.value.is_finite() && l.inertial.mass.value >= 0.0) {
            return Err(err(
                format!("link[{}].inertial.mass", l.name),
                "mass must be finite and ≥ 0".into(),
            ));
        }
        super::robot_json::check_inertia(&t).map_err(|m| err(format!("link[{}].inertial.inertia", l.name), m))?;
    }

    let mut joints = Vec::new();
    let mut pending = Isometry3::identity(); // fixed transforms since the last moving joint
    let mut base_body = subtree(base_link, &links, &children, &on_path);
    for j in &path_joints {
        let origin = pose_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
        let child_body = subtree(&j.child.link, &links, &children, &on_path);
        let field = format!("joint[{}]", j.name);
        if j.mimic.is_some() {
            return Err(err(
                field,
                format!(
                    "joint `{}` is a mimic joint; mimic joints are not supported on the chain",
                    j.name
                ),
            ));
        }
        let kind = match &j.joint_type {
            JointType::Fixed => {
                pending *= origin;
                // A fixed child is carried by the last moving body (or the base).
                let body = child_body.transformed(&pending);
                match joints.last_mut() {
                    Some(last) => {
                        let lj: &mut Joint = last;
                        lj.body = lj.body.merged(&body);
                    }
                    None => base_body = base_body.merged(&body),
                }
                continue;
            }
            JointType::Revolute | JointType::Continuous => JointKind::Revolute,
            JointType::Prismatic => JointKind::Prismatic,
            other => {
                return Err(err(
                    field,
                    format!(
                        "joint `{}` is {other:?}; only revolute, continuous, prismatic and fixed joints are supported",
                        j.name
                    )
                    .replace("Floating", "floating")
                    .replace("Planar", "planar")
                    .replace("Spherical", "spherical"),
                ));
            }
        };
        let axis = Vector3::from(j.axis.xyz.0);
        if !axis.iter().all(|x| x.is_finite()) || axis.norm() < 1e-12 {
            return Err(err(
                format!("{field}.axis"),
                format!("joint `{}` has a zero-length or non-finite axis", j.name),
            ));
        }
        let limits = if matches!(j.joint_type, JointType::Continuous) {
            None
        } else {
            let (lo, hi) = (j.limit.lower, j.limit.upper);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                if kind == JointKind::Prismatic || lo.is_finite() || hi.is_finite() {
                    return Err(err(
                        format!("{field}.limit"),
                        format!(
                            "joint `{}` needs finite limits with lower < upper, got [{lo}, {hi}]",
                            j.name
                        ),
                    ));
                }
                None
            } else {
                Some(JointLimits { lower: lo, upper: hi })
            }
        };
        let armature = 0.0;
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            origin: pending * origin,
            axis: axis.normalize(),
            limits,
            armature,
            body: child_body,
        });
        pending = Isometry3::identity();
    }
    if !super::finite3(tip_offset_m) {
        return Err(InputError::new(path, Some("tip_offset_m"), "expected finite numbers"));
    }
    let tip_in_last = pending.transform_point(&tip_offset_m.into()).coords;
    Chain::new(
        robot.name.clone(),
        base_link.into(),
        tip_link.into(),
        joints,
        tip_in_last,
        base_body,
    )
    .map_err(|e| InputError::new(path, None, e.to_string()))
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// urdf-rs reports XML syntax errors without a position; xml-rs (already a dependency of
/// urdf-rs) finds the first one with its line and column.
fn xml_error(path: &Path, text: &str, urdf_msg: &str) -> InputError {
    use xml::common::Position;
    for ev in xml::reader::EventReader::from_str(text) {
        match ev {
            Err(x) => {
                let p = x.position();
                return InputError::new(path, None, format!("malformed URDF: {}", one_line(x.msg())))
                    .at(p.row as usize + 1, p.column as usize + 1);
            }
            Ok(xml::reader::XmlEvent::EndDocument) => break,
            Ok(_) => {}
        }
    }
    InputError::new(path, None, format!("malformed URDF: {}", one_line(urdf_msg)))
}

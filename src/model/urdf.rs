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
use crate::settings;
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
    check_depth(path, text)?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| xml_error(path, text, &e.to_string()))?;
    check_unique_names(path, &robot)?;
    check_origins(path, &robot)?;
    let tree = Tree::new(path, &robot, base_link, tip_link)?;
    check_inertials(path, &robot)?;
    let (joints, base_body, tip_frame) = chain_joints(path, &tree)?;
    if !super::finite3(tip_offset_m) {
        return Err(InputError::new(path, Some("tip_offset_m"), "expected finite numbers"));
    }
    let tip_in_last = tip_frame.transform_point(&tip_offset_m.into()).coords;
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

/// An error about the URDF element `field`.
fn err(path: &Path, field: String, msg: String) -> InputError {
    InputError::new(path, Some(&field), msg)
}

/// Joint and inertial origins must be finite (urdf-rs parses "nan"/"inf" as floats and does
/// not check them).
fn check_origins(path: &Path, robot: &urdf_rs::Robot) -> Result<(), InputError> {
    for j in &robot.joints {
        if !(super::finite3(j.origin.xyz.0) && super::finite3(j.origin.rpy.0)) {
            return Err(err(
                path,
                format!("joint[{}].origin", j.name),
                format!("joint `{}` has a non-finite origin: expected finite numbers", j.name),
            ));
        }
    }
    for l in &robot.links {
        let o = &l.inertial.origin;
        if !(super::finite3(o.xyz.0) && super::finite3(o.rpy.0)) {
            return Err(err(
                path,
                format!("link[{}].inertial.origin", l.name),
                format!(
                    "link `{}` has a non-finite inertial origin: expected finite numbers",
                    l.name
                ),
            ));
        }
    }
    Ok(())
}

/// Every link's mass must be finite and ≥ 0, its inertia a valid inertia tensor.
fn check_inertials(path: &Path, robot: &urdf_rs::Robot) -> Result<(), InputError> {
    for l in &robot.links {
        if !(l.inertial.mass.value.is_finite() && l.inertial.mass.value >= 0.0) {
            return Err(err(
                path,
                format!("link[{}].inertial.mass", l.name),
                "mass must be finite and ≥ 0".into(),
            ));
        }
        super::robot_json::check_inertia(&inertia_matrix(&l.inertial.inertia))
            .map_err(|m| err(path, format!("link[{}].inertial.inertia", l.name), m))?;
    }
    Ok(())
}

/// The symmetric inertia tensor (kg·m²) of a URDF `<inertia>`.
fn inertia_matrix(i: &urdf_rs::Inertia) -> Matrix3<f64> {
    Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz)
}

/// The URDF's link tree with the path from the base link to the tip link.
struct Tree<'r> {
    links: HashMap<&'r str, &'r urdf_rs::Link>,
    /// The joints below each link.
    children: HashMap<&'r str, Vec<&'r urdf_rs::Joint>>,
    /// The joints from the base link to the tip link.
    path_joints: Vec<&'r urdf_rs::Joint>,
    /// The base link, then the child link of every path joint.
    on_path: Vec<&'r str>,
}

impl<'r> Tree<'r> {
    /// The tree of `robot`; the links and joints must be consistent and the tip below the base.
    fn new(path: &Path, robot: &'r urdf_rs::Robot, base_link: &'r str, tip_link: &'r str) -> Result<Self, InputError> {
        let links: HashMap<&str, &urdf_rs::Link> = robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
        for name in [base_link, tip_link] {
            if !links.contains_key(name) {
                return Err(err(
                    path,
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
                        path,
                        format!("joint[{}].{role}", j.name),
                        format!("joint `{}` names missing link `{l}`", j.name),
                    ));
                }
            }
            if parent_joint.insert(j.child.link.as_str(), j).is_some() {
                return Err(err(
                    path,
                    format!("joint[{}].child", j.name),
                    format!("link `{}` has two parent joints", j.child.link),
                ));
            }
        }
        let path_joints = walk_up(path, &parent_joint, base_link, tip_link, robot.joints.len())?;
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for j in &robot.joints {
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        let on_path: Vec<&str> = std::iter::once(base_link)
            .chain(path_joints.iter().map(|j| j.child.link.as_str()))
            .collect();
        Ok(Self {
            links,
            children,
            path_joints,
            on_path,
        })
    }

    /// Inertia of a link and everything rigidly attached to it that is not on the path, in
    /// the link frame.
    fn subtree(&self, link: &str) -> Inertial {
        let l = self.links[link];
        let o = &l.inertial.origin;
        let own = Inertial {
            mass_kg: l.inertial.mass.value,
            com_m: Vector3::zeros(),
            inertia_kg_m2: inertia_matrix(&l.inertial.inertia),
        }
        .transformed(&pose_from_xyz_rpy(o.xyz.0, o.rpy.0));
        let mut acc = own;
        for j in self.children.get(link).map(|v| v.as_slice()).unwrap_or(&[]) {
            if self.on_path.contains(&j.child.link.as_str()) {
                continue;
            }
            let sub = self.subtree(&j.child.link);
            acc = acc.merged(&sub.transformed(&pose_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0)));
        }
        acc
    }
}

/// The joints from `base_link` to `tip_link` (base first), walking up from the tip.
fn walk_up<'r>(
    path: &Path,
    parent_joint: &HashMap<&str, &'r urdf_rs::Joint>,
    base_link: &str,
    tip_link: &str,
    n_joints: usize,
) -> Result<Vec<&'r urdf_rs::Joint>, InputError> {
    let mut path_joints: Vec<&urdf_rs::Joint> = Vec::new();
    let mut cur = tip_link;
    while cur != base_link {
        let Some(j) = parent_joint.get(cur) else {
            return Err(err(
                path,
                format!("link[{tip_link}]"),
                format!(
                    "tip link `{tip_link}` is not below base link `{base_link}` (the branch from it ends at root link `{cur}`)"
                ),
            ));
        };
        path_joints.push(*j);
        cur = j.parent.link.as_str();
        if path_joints.len() > n_joints {
            return Err(err(path, "joint".into(), "the URDF's joints form a cycle".into()));
        }
    }
    path_joints.reverse();
    Ok(path_joints)
}

/// The moving joints of the path, the base body, and the fixed transforms after the last
/// moving joint (the tip link's frame in the last body's frame). Fixed joints are composed
/// into the next moving joint's origin; their child bodies merge into the body carrying them.
fn chain_joints(path: &Path, tree: &Tree) -> Result<(Vec<Joint>, Inertial, Isometry3<f64>), InputError> {
    let mut joints: Vec<Joint> = Vec::new();
    let mut pending = Isometry3::identity(); // fixed transforms since the last moving joint
    let mut base_body = tree.subtree(tree.on_path[0]);
    for j in &tree.path_joints {
        let origin = pose_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
        let child_body = tree.subtree(&j.child.link);
        let field = format!("joint[{}]", j.name);
        if j.mimic.is_some() {
            return Err(err(
                path,
                field,
                format!(
                    "joint `{}` is a mimic joint; mimic joints are not supported on the chain",
                    j.name
                ),
            ));
        }
        let Some(kind) = joint_kind(path, j, &field)? else {
            pending *= origin;
            // A fixed child is carried by the last moving body (or the base).
            let body = child_body.transformed(&pending);
            match joints.last_mut() {
                Some(last) => last.body = last.body.merged(&body),
                None => base_body = base_body.merged(&body),
            }
            continue;
        };
        let axis = Vector3::from(j.axis.xyz.0);
        if !axis.iter().all(|x| x.is_finite()) || axis.norm() < 1e-12 {
            return Err(err(
                path,
                format!("{field}.axis"),
                format!("joint `{}` has a zero-length or non-finite axis", j.name),
            ));
        }
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            origin: pending * origin,
            axis: axis.normalize(),
            limits: joint_limits(path, j, kind, &field)?,
            armature: 0.0,
            body: child_body,
        });
        pending = Isometry3::identity();
    }
    Ok((joints, base_body, pending))
}

/// The kind of a path joint; `None` for a fixed joint.
fn joint_kind(path: &Path, j: &urdf_rs::Joint, field: &str) -> Result<Option<JointKind>, InputError> {
    match &j.joint_type {
        JointType::Fixed => Ok(None),
        JointType::Revolute | JointType::Continuous => Ok(Some(JointKind::Revolute)),
        JointType::Prismatic => Ok(Some(JointKind::Prismatic)),
        other => Err(err(
            path,
            field.to_owned(),
            format!(
                "joint `{}` is {other:?}; only revolute, continuous, prismatic and fixed joints are supported",
                j.name
            )
            .replace("Floating", "floating")
            .replace("Planar", "planar")
            .replace("Spherical", "spherical"),
        )),
    }
}

/// The limits of a moving joint: none for a continuous joint, or for a revolute one with both
/// limits non-finite; otherwise finite with lower < upper.
fn joint_limits(
    path: &Path,
    j: &urdf_rs::Joint,
    kind: JointKind,
    field: &str,
) -> Result<Option<JointLimits>, InputError> {
    if matches!(j.joint_type, JointType::Continuous) {
        return Ok(None);
    }
    let (lo, hi) = (j.limit.lower, j.limit.upper);
    if lo.is_finite() && hi.is_finite() && lo < hi {
        return Ok(Some(JointLimits { lower: lo, upper: hi }));
    }
    if kind == JointKind::Prismatic || lo.is_finite() || hi.is_finite() {
        return Err(err(
            path,
            format!("{field}.limit"),
            format!(
                "joint `{}` needs finite limits with lower < upper, got [{lo}, {hi}]",
                j.name
            ),
        ));
    }
    Ok(None)
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Refuses elements nested deeper than [`settings::MAX_XML_DEPTH`] before urdf-rs parses the
/// file: its parser recurses per level, and a deep enough file overflows the stack (an abort, not
/// an error). xml-rs reads the events without recursion; syntax errors are left to the parse
/// that follows.
fn check_depth(path: &Path, text: &str) -> Result<(), InputError> {
    use xml::common::Position;
    use xml::reader::XmlEvent;
    let mut depth = 0usize;
    let mut reader = xml::reader::EventReader::from_str(text);
    loop {
        match reader.next() {
            Ok(XmlEvent::StartElement { name, .. }) => {
                depth += 1;
                if depth > settings::MAX_XML_DEPTH {
                    let p = reader.position();
                    return Err(InputError::new(
                        path,
                        Some(&name.local_name),
                        format!(
                            "elements nested {depth} deep; a URDF needs a few levels, at most {} are read",
                            settings::MAX_XML_DEPTH
                        ),
                    )
                    .at(p.row as usize + 1, p.column as usize + 1));
                }
            }
            Ok(XmlEvent::EndElement { .. }) => depth = depth.saturating_sub(1),
            Ok(XmlEvent::EndDocument) | Err(_) => return Ok(()),
            Ok(_) => {}
        }
    }
}

/// Link names and joint names must each be unique: the tree is built by name, and a second
/// link of the same name would silently replace the first.
fn check_unique_names(path: &Path, robot: &urdf_rs::Robot) -> Result<(), InputError> {
    let mut seen = std::collections::HashSet::new();
    for l in &robot.links {
        if !seen.insert(l.name.as_str()) {
            return Err(err(
                path,
                format!("link[{}]", l.name),
                format!("a second link named `{}`: link names must be unique", l.name),
            ));
        }
    }
    seen.clear();
    for j in &robot.joints {
        if !seen.insert(j.name.as_str()) {
            return Err(err(
                path,
                format!("joint[{}]", j.name),
                format!("a second joint named `{}`: joint names must be unique", j.name),
            ));
        }
    }
    Ok(())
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
    let e = InputError::new(path, None, format!("malformed URDF: {}", one_line(urdf_msg)));
    match unknown_value_position(text, urdf_msg) {
        Some((line, column)) => e.at(line, column),
        None => e,
    }
}

/// Where the value urdf-rs names in "unknown variant `X`" first stands as an attribute value
/// (`"X"` or `'X'`): urdf-rs reports it without a position.
fn unknown_value_position(text: &str, urdf_msg: &str) -> Option<(usize, usize)> {
    let rest = &urdf_msg[urdf_msg.find("unknown variant `")? + "unknown variant `".len()..];
    let value = &rest[..rest.find('`')?];
    let off = [format!("\"{value}\""), format!("'{value}'")]
        .iter()
        .filter_map(|q| text.find(q.as_str()))
        .min()?;
    let line = text[..off].matches('\n').count() + 1;
    let column = text[..off].chars().rev().take_while(|&c| c != '\n').count() + 1;
    Some((line, column))
}

//! The gaincert robot JSON format (`"schema": "gaincert.robot.v1"`): a serial chain given by
//! joint origins (xyz + rpy, URDF convention), axes, limits and link inertials — the data a
//! URDF carries, so both load into the same [`Chain`].
//!
//! ```json
//! { "schema": "gaincert.robot.v1", "name": "umn", "base_link": "base",
//!   "joints": [ { "name": "joint1", "type": "revolute",
//!                 "origin": { "xyz_m": [0,0,0], "rpy_rad": [0,0,0] }, "axis": [0,0,1],
//!                 "armature_kg_m2": 0.05,
//!                 "link": { "name": "link1", "mass_kg": 4.0, "com_m": [0.26675,0,0],
//!                           "inertia_kg_m2": { "ixx": 0, "iyy": 0, "izz": 0.066648 } } } ],
//!   "tip": { "offset_m": [0.398, 0, 0] } }
//! ```
//! Every object accepts a free-text `"comment"` (JSON has no comments; chosen values say why).

use super::{Chain, Inertial, Joint, JointKind, JointLimits, pose_from_xyz_rpy};
use crate::input::{InputError, finite, non_negative, parse_json};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::path::Path;

/// Top-level robot file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotDto {
    /// Must be `gaincert.robot.v1`.
    pub schema: String,
    /// Robot name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// Name of the base link (the world frame).
    pub base_link: String,
    /// Moving joints from base to tip.
    pub joints: Vec<JointDto>,
    /// The tip point.
    pub tip: TipDto,
}

/// A pose in the parent frame.
#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
pub struct PoseDto {
    /// Translation (m).
    pub xyz_m: [f64; 3],
    /// Roll, pitch, yaw (rad), URDF convention R = Rz(y) Ry(p) Rx(r).
    pub rpy_rad: [f64; 3],
}

/// Joint type in the robot file.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum JointTypeDto {
    /// Limited or unlimited rotation.
    Revolute,
    /// Translation.
    Prismatic,
}

/// Joint limits; `_rad` for revolute joints, `_m` for prismatic ones.
#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
pub struct LimitsDto {
    /// Lower limit of a revolute joint (rad).
    pub lower_rad: Option<f64>,
    /// Upper limit of a revolute joint (rad).
    pub upper_rad: Option<f64>,
    /// Lower limit of a prismatic joint (m).
    pub lower_m: Option<f64>,
    /// Upper limit of a prismatic joint (m).
    pub upper_m: Option<f64>,
}

/// Inertia tensor entries about the centre of mass (kg·m²).
#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
pub struct InertiaDto {
    /// Ixx.
    pub ixx: f64,
    /// Iyy.
    pub iyy: f64,
    /// Izz.
    pub izz: f64,
    /// Ixy.
    #[serde(default)]
    pub ixy: f64,
    /// Ixz.
    #[serde(default)]
    pub ixz: f64,
    /// Iyz.
    #[serde(default)]
    pub iyz: f64,
}

/// The link a joint moves.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkDto {
    /// Link name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of mass in the joint frame (m).
    pub com_m: [f64; 3],
    /// Inertia about the centre of mass, joint-frame axes (kg·m²).
    pub inertia_kg_m2: InertiaDto,
}

/// One moving joint.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDto {
    /// Joint name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// `revolute` or `prismatic`.
    #[serde(rename = "type")]
    pub kind: JointTypeDto,
    /// Pose of the joint frame in the previous joint frame (the base frame for the first).
    pub origin: PoseDto,
    /// Axis in the joint frame (normalised on load; must be non-zero).
    pub axis: [f64; 3],
    /// Limits; omit for an unlimited (continuous) revolute joint.
    #[serde(default)]
    pub limits: Option<LimitsDto>,
    /// Reflected rotor inertia (kg·m² or kg); 0 when absent.
    #[serde(default)]
    pub armature_kg_m2: Option<f64>,
    /// The body this joint moves.
    pub link: LinkDto,
}

/// The tip point.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TipDto {
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// Tip point in the last link's frame (m).
    pub offset_m: [f64; 3],
}

/// Loads a robot JSON file into a chain.
pub fn load(path: &Path, text: &str) -> Result<Chain, InputError> {
    let dto: RobotDto = parse_json(path, text)?;
    from_dto(path, dto)
}

/// Validates a parsed robot file.
pub fn from_dto(path: &Path, dto: RobotDto) -> Result<Chain, InputError> {
    if dto.schema != "gaincert.robot.v1" {
        return Err(InputError::new(
            path,
            Some("schema"),
            format!("expected \"gaincert.robot.v1\", got {:?}", dto.schema),
        ));
    }
    let mut joints = Vec::with_capacity(dto.joints.len());
    let tip_link = dto
        .joints
        .last()
        .map(|j| j.link.name.clone())
        .unwrap_or_else(|| dto.base_link.clone());
    for (i, j) in dto.joints.into_iter().enumerate() {
        let f = |s: &str| format!("joints[{i}].{s}");
        let pose = vec3(path, &f("origin.xyz_m"), j.origin.xyz_m)?;
        let rpy = vec3(path, &f("origin.rpy_rad"), j.origin.rpy_rad)?;
        let axis = Vector3::from(vec3(path, &f("axis"), j.axis)?);
        if axis.norm() < 1e-12 {
            return Err(InputError::new(
                path,
                Some(&f("axis")),
                format!("joint `{}` has a zero-length axis", j.name),
            ));
        }
        let kind = match j.kind {
            JointTypeDto::Revolute => JointKind::Revolute,
            JointTypeDto::Prismatic => JointKind::Prismatic,
        };
        let limits = match j.limits {
            None => None,
            Some(l) => {
                let (lo, hi, lo_name, hi_name, wrong) = match kind {
                    JointKind::Revolute => (
                        l.lower_rad,
                        l.upper_rad,
                        "lower_rad",
                        "upper_rad",
                        l.lower_m.or(l.upper_m),
                    ),
                    JointKind::Prismatic => (l.lower_m, l.upper_m, "lower_m", "upper_m", l.lower_rad.or(l.upper_rad)),
                };
                if wrong.is_some() {
                    return Err(InputError::new(
                        path,
                        Some(&f("limits")),
                        format!("a {kind:?} joint takes limits `{lo_name}`/`{hi_name}`").to_lowercase(),
                    ));
                }
                let lo = lo.ok_or_else(|| InputError::new(path, Some(&f(&format!("limits.{lo_name}"))), "missing"))?;
                let hi = hi.ok_or_else(|| InputError::new(path, Some(&f(&format!("limits.{hi_name}"))), "missing"))?;
                finite(path, &f(&format!("limits.{lo_name}")), lo)?;
                finite(path, &f(&format!("limits.{hi_name}")), hi)?;
                if lo >= hi {
                    return Err(InputError::new(
                        path,
                        Some(&f("limits")),
                        format!("lower limit {lo} must be below upper limit {hi}"),
                    ));
                }
                Some(JointLimits { lower: lo, upper: hi })
            }
        };
        let armature = non_negative(path, &f("armature_kg_m2"), j.armature_kg_m2.unwrap_or(0.0))?;
        let body = inertial(path, &f("link"), &j.link)?;
        joints.push(Joint {
            name: j.name,
            kind,
            origin: pose_from_xyz_rpy(pose, rpy),
            axis: axis.normalize(),
            limits,
            armature,
            body,
        });
    }
    let tip = Vector3::from(vec3(path, "tip.offset_m", dto.tip.offset_m)?);
    Chain::new(dto.name, dto.base_link, tip_link, joints, tip, Inertial::zero())
        .map_err(|e| InputError::new(path, Some("joints"), e.to_string()))
}

fn vec3(path: &Path, field: &str, v: [f64; 3]) -> Result<[f64; 3], InputError> {
    if super::finite3(v) {
        Ok(v)
    } else {
        Err(InputError::new(
            path,
            Some(field),
            format!("expected finite numbers, got {v:?}"),
        ))
    }
}

fn inertial(path: &Path, field: &str, l: &LinkDto) -> Result<Inertial, InputError> {
    let m = non_negative(path, &format!("{field}.mass_kg"), l.mass_kg)?;
    let com = vec3(path, &format!("{field}.com_m"), l.com_m)?;
    let i = l.inertia_kg_m2;
    let t = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
    check_inertia(&t).map_err(|msg| InputError::new(path, Some(&format!("{field}.inertia_kg_m2")), msg))?;
    Ok(Inertial {
        mass_kg: m,
        com_m: com.into(),
        inertia_kg_m2: t,
    })
}

/// An inertia tensor about the centre of mass must be finite, symmetric positive semidefinite
/// and satisfy the triangle inequalities of its principal moments.
pub(crate) fn check_inertia(t: &Matrix3<f64>) -> Result<(), String> {
    if t.iter().any(|x| !x.is_finite()) {
        return Err("inertia entries must be finite".into());
    }
    let e = t.symmetric_eigenvalues();
    let scale = e.amax().max(1e-300);
    if e.min() < -1e-9 * scale {
        return Err(format!(
            "inertia tensor is not positive semidefinite (principal moments {e:?})"
        ));
    }
    let (a, b, c) = (e[0], e[1], e[2]);
    let tol = 1e-9 * scale;
    if a + b < c - tol || a + c < b - tol || b + c < a - tol {
        return Err(format!(
            "principal moments {a}, {b}, {c} violate the triangle inequality"
        ));
    }
    Ok(())
}

//! Robot models: an immutable serial chain of revolute and prismatic joints.
//!
//! One internal model serves both input formats (gaincert robot JSON and URDF): a chain of
//! moving joints, each with its origin in the parent frame, its axis in its own frame, its
//! limits, and the rigid body it moves (fixed children already folded in). The model is plain
//! data, `Send + Sync`, and every function over it is pure.

pub mod compensator;
pub mod gains;
pub mod robot_json;
pub mod urdf;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

pub use compensator::Compensator;
pub use gains::{Gains, GainsError};

/// Largest number of moving joints a chain may have. Kinematic buffers are fixed-size arrays
/// of this length so that the hot path never allocates; longer chains are rejected at load.
pub const MAX_JOINTS: usize = 16;

/// Kind of a moving joint. Continuous URDF joints are revolute joints without limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Rotation about the axis; the joint variable is in rad.
    Revolute,
    /// Translation along the axis; the joint variable is in m.
    Prismatic,
}

/// Position limits of a joint, in rad (revolute) or m (prismatic).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct JointLimits {
    /// Lower limit (rad or m).
    pub lower: f64,
    /// Upper limit (rad or m).
    pub upper: f64,
}

/// Mass properties of a rigid body, expressed in the frame of the joint that moves it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of mass in the body frame (m).
    pub com_m: Vector3<f64>,
    /// Inertia tensor about the centre of mass, body-frame axes (kg·m²).
    pub inertia_kg_m2: Matrix3<f64>,
}

impl Inertial {
    /// A massless body.
    pub fn zero() -> Self {
        Self {
            mass_kg: 0.0,
            com_m: Vector3::zeros(),
            inertia_kg_m2: Matrix3::zeros(),
        }
    }

    /// This inertial seen from another frame: `frame_from_body` maps body coordinates into it.
    pub fn transformed(&self, frame_from_body: &Isometry3<f64>) -> Self {
        let r = frame_from_body.rotation.to_rotation_matrix();
        Self {
            mass_kg: self.mass_kg,
            com_m: frame_from_body.transform_point(&self.com_m.into()).coords,
            inertia_kg_m2: r.matrix() * self.inertia_kg_m2 * r.matrix().transpose(),
        }
    }

    /// Rigid union of two bodies expressed in the same frame (parallel-axis theorem).
    pub fn merged(&self, other: &Inertial) -> Self {
        let m = self.mass_kg + other.mass_kg;
        if m <= 0.0 {
            return Self {
                mass_kg: 0.0,
                com_m: Vector3::zeros(),
                inertia_kg_m2: self.inertia_kg_m2 + other.inertia_kg_m2,
            };
        }
        let com = (self.com_m * self.mass_kg + other.com_m * other.mass_kg) / m;
        let shift = |b: &Inertial| {
            let d = b.com_m - com;
            b.inertia_kg_m2 + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass_kg
        };
        Self {
            mass_kg: m,
            com_m: com,
            inertia_kg_m2: shift(self) + shift(other),
        }
    }
}

/// One moving joint of the chain together with the body it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Joint name (keys the gains and trajectory columns).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Pose of the joint frame in the previous joint's frame (or the base frame) at q = 0,
    /// with any fixed joints in between already composed in.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position limits, if the joint has any.
    pub limits: Option<JointLimits>,
    /// Reflected rotor inertia on the joint axis (kg·m², or kg for prismatic): adds to M_ii.
    pub armature: f64,
    /// The body moved by this joint, in the joint frame.
    pub body: Inertial,
}

impl Joint {
    /// The unit of the joint's position: `rad` (revolute) or `m` (prismatic).
    pub fn unit(&self) -> &'static str {
        match self.kind {
            JointKind::Revolute => "rad",
            JointKind::Prismatic => "m",
        }
    }

    /// Why position `q` (rad or m) is outside the joint's limits, or `None` if it is within
    /// them (or the joint has none).
    pub fn limit_violation(&self, q: f64) -> Option<String> {
        let l = self.limits?;
        (!(q >= l.lower && q <= l.upper)).then(|| {
            format!(
                "joint `{}` at {q} {} is outside its limits [{}, {}]",
                self.name,
                self.unit(),
                l.lower,
                l.upper
            )
        })
    }
}

/// An immutable serial chain from a base frame (the world frame) to a tip point.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// Robot name (for reports).
    pub name: String,
    /// Name of the base link; the world frame is the base link's frame.
    pub base_link: String,
    /// Name of the link carrying the tip point.
    pub tip_link: String,
    /// Moving joints from base to tip.
    pub joints: Vec<Joint>,
    /// The tip point in the last joint's frame (tip-link offset and fixed joints folded in), m.
    pub tip_in_last_m: Vector3<f64>,
    /// Mass properties of everything rigidly attached to the base (not moved by any joint).
    pub base_body: Inertial,
    /// Per-joint constants of the forward-kinematics recursion, derived once at construction.
    pub(crate) fast: Vec<FastJoint>,
    /// B_n of the last joint (its axis-aligned frame in its joint frame).
    pub(crate) last_alignment: Matrix3<f64>,
    /// The tip point in the last joint's axis-aligned frame, B_nᵀ·tip.
    pub(crate) tip_aligned_m: Vector3<f64>,
}

/// Constants of one joint's step in the forward-kinematics recursion: the joint's rotation
/// composed with its origin, written as `R0·Rot(a, q) = K + cos q · C + sin q · S` (Rodrigues).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FastJoint {
    /// Origin translation in the parent frame.
    pub p0: Vector3<f64>,
    /// Origin rotation R0 (used for prismatic joints).
    pub r0: Matrix3<f64>,
    /// R0·a·aᵀ.
    pub k: Matrix3<f64>,
    /// R0 − R0·a·aᵀ.
    pub c: Matrix3<f64>,
    /// R0·[a]×.
    pub s: Matrix3<f64>,
    /// Axis in the parent frame, R0·a.
    pub axis_parent: Vector3<f64>,
    /// Whether the joint is prismatic.
    pub prismatic: bool,
    /// Origin rotation in axis-aligned frames: B_{i−1}ᵀ R0 B_i, where B_i turns e_z onto the
    /// joint's axis. In these frames every joint turns (or slides) about its local z, which
    /// makes a forward-kinematics step a 3×3 product and a 2-column rotation.
    pub aligned_r0: Matrix3<f64>,
    /// Origin translation in the parent's axis-aligned frame: B_{i−1}ᵀ p0.
    pub aligned_p0: Vector3<f64>,
}

/// A rotation B with B e_z = a (a unit).
fn align_z_to(a: &Vector3<f64>) -> Matrix3<f64> {
    match Rotation3::rotation_between(&Vector3::z(), a) {
        Some(r) => *r.matrix(),
        // a = −e_z: a half turn about x.
        None => Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0),
    }
}

impl FastJoint {
    fn new(j: &Joint, b_parent: &Matrix3<f64>, b: &Matrix3<f64>) -> Self {
        let r0 = *j.origin.rotation.to_rotation_matrix().matrix();
        let a = j.axis;
        let aat = a * a.transpose();
        Self {
            p0: j.origin.translation.vector,
            r0,
            k: r0 * aat,
            c: r0 - r0 * aat,
            s: r0 * a.cross_matrix(),
            axis_parent: r0 * a,
            prismatic: j.kind == JointKind::Prismatic,
            aligned_r0: b_parent.transpose() * r0 * b,
            aligned_p0: b_parent.transpose() * j.origin.translation.vector,
        }
    }
}

/// Errors in building a chain from validated parts.
#[derive(Debug, Error, PartialEq)]
pub enum ModelError {
    /// The chain has no moving joint.
    #[error("the chain from `{base}` to `{tip}` has no moving joint")]
    NoMovingJoint {
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
    },
    /// Too many moving joints for the fixed-size buffers.
    #[error("the chain has {n} moving joints; gaincert supports at most {MAX_JOINTS}")]
    TooManyJoints {
        /// Number of moving joints found.
        n: usize,
    },
    /// Two moving joints share a name.
    #[error("joint name `{0}` appears twice in the chain")]
    DuplicateJoint(String),
    /// A prismatic joint needs limits for the geometric bounds of the certificate.
    #[error("prismatic joint `{0}` has no limits: the certificate's geometric bounds need its travel")]
    PrismaticWithoutLimits(String),
}

impl Chain {
    /// Builds a chain after the structural checks every loader shares.
    pub fn new(
        name: String,
        base_link: String,
        tip_link: String,
        joints: Vec<Joint>,
        tip_in_last_m: Vector3<f64>,
        base_body: Inertial,
    ) -> Result<Self, ModelError> {
        if joints.is_empty() {
            return Err(ModelError::NoMovingJoint {
                base: base_link,
                tip: tip_link,
            });
        }
        if joints.len() > MAX_JOINTS {
            return Err(ModelError::TooManyJoints { n: joints.len() });
        }
        for (i, j) in joints.iter().enumerate() {
            if joints[..i].iter().any(|o| o.name == j.name) {
                return Err(ModelError::DuplicateJoint(j.name.clone()));
            }
            if j.kind == JointKind::Prismatic && j.limits.is_none() {
                return Err(ModelError::PrismaticWithoutLimits(j.name.clone()));
            }
        }
        let mut fast = Vec::with_capacity(joints.len());
        let mut b_parent = Matrix3::identity();
        for j in &joints {
            let b = align_z_to(&j.axis);
            fast.push(FastJoint::new(j, &b_parent, &b));
            b_parent = b;
        }
        let last_alignment = b_parent;
        let tip_aligned_m = last_alignment.transpose() * tip_in_last_m;
        Ok(Self {
            name,
            base_link,
            tip_link,
            joints,
            tip_in_last_m,
            base_body,
            fast,
            last_alignment,
            tip_aligned_m,
        })
    }

    /// Number of moving joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Joint names in chain order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }
}

/// URDF's `rpy` convention: R = Rz(yaw)·Ry(pitch)·Rx(roll) (fixed axes x, y, z).
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Checks that a 3-vector of user input is finite.
pub(crate) fn finite3(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_inertia_matches_parallel_axis_for_two_point_masses() {
        let a = Inertial {
            mass_kg: 1.0,
            com_m: Vector3::new(1.0, 0.0, 0.0),
            inertia_kg_m2: Matrix3::zeros(),
        };
        let b = Inertial {
            mass_kg: 3.0,
            com_m: Vector3::new(-1.0, 0.0, 0.0),
            inertia_kg_m2: Matrix3::zeros(),
        };
        let m = a.merged(&b);
        assert_eq!(m.mass_kg, 4.0);
        assert!((m.com_m.x + 0.5).abs() < 1e-15);
        // Point masses at distances 1.5 and 0.5 from the joint COM: Izz = 1·1.5² + 3·0.5² = 3.
        assert!((m.inertia_kg_m2[(2, 2)] - 3.0).abs() < 1e-12);
        assert!(m.inertia_kg_m2[(0, 0)].abs() < 1e-12);
    }

    #[test]
    fn rpy_is_fixed_axis_xyz() {
        let p = pose_from_xyz_rpy([0.0; 3], [0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let v = p.transform_vector(&Vector3::x());
        assert!((v - Vector3::y()).norm() < 1e-15);
        let p = pose_from_xyz_rpy(
            [0.0; 3],
            [std::f64::consts::FRAC_PI_2, 0.0, std::f64::consts::FRAC_PI_2],
        );
        // Rx first then Rz: y -> z (Rx) -> z (Rz).
        let v = p.transform_vector(&Vector3::y());
        assert!((v - Vector3::z()).norm() < 1e-15);
    }
}

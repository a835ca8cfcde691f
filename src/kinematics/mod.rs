//! Forward kinematics, the world-frame geometric Jacobian and its derivatives, and the task
//! space selection. The hot path ([`jacobian`]) is allocation-free: results go into a
//! caller-owned fixed-size [`Jacobian`].

pub mod ik;

use crate::model::{Chain, MAX_JOINTS};
use nalgebra::{Matrix3, SVector, Vector3};

/// Tip pose and the world-frame geometric Jacobian of the tip point at one configuration.
///
/// Column i maps q̇_i to the tip's linear velocity (`lin`) and the tip body's angular velocity
/// (`ang`): for a revolute joint lin_i = a_i × (p − p_i), ang_i = a_i; for a prismatic joint
/// lin_i = a_i, ang_i = 0 (a_i world axis, p_i joint origin, p tip point).
#[derive(Debug, Clone, Copy)]
pub struct Jacobian {
    /// Number of valid columns (the chain's dof).
    pub n: usize,
    /// Translational columns (m/rad or m/m).
    pub lin: [Vector3<f64>; MAX_JOINTS],
    /// Rotational columns (rad/rad, zero for prismatic joints).
    pub ang: [Vector3<f64>; MAX_JOINTS],
    /// World position of each joint frame's origin (m).
    pub world_joint_pos_m: [Vector3<f64>; MAX_JOINTS],
    /// World axis of each joint.
    pub world_axis: [Vector3<f64>; MAX_JOINTS],
    /// Whether joint i is prismatic.
    pub prismatic: [bool; MAX_JOINTS],
    /// World position of the tip point (m).
    pub world_tip_m: Vector3<f64>,
    /// World orientation of the last joint frame.
    pub world_tip_rot: Matrix3<f64>,
}

impl Default for Jacobian {
    fn default() -> Self {
        Self {
            n: 0,
            lin: [Vector3::zeros(); MAX_JOINTS],
            ang: [Vector3::zeros(); MAX_JOINTS],
            world_joint_pos_m: [Vector3::zeros(); MAX_JOINTS],
            world_axis: [Vector3::zeros(); MAX_JOINTS],
            prismatic: [false; MAX_JOINTS],
            world_tip_m: Vector3::zeros(),
            world_tip_rot: Matrix3::identity(),
        }
    }
}

/// Forward kinematics and geometric Jacobian at `q` (chain order, rad or m) into `out`.
///
/// `q.len()` must equal `chain.dof()`; callers validate lengths at the input boundary.
pub fn jacobian(chain: &Chain, q: &[f64], out: &mut Jacobian) {
    let n = chain.dof();
    debug_assert_eq!(q.len(), n);
    // Recursion in axis-aligned frames (see `FastJoint`): each joint turns about its local z, so
    // its world axis is the third column of the frame and the rotation touches two columns.
    let mut r = Matrix3::identity();
    let mut p = Vector3::zeros();
    for (i, (fj, &qi)) in chain.fast.iter().zip(q).enumerate() {
        p += r * fj.aligned_p0;
        r *= fj.aligned_r0;
        let a = r.column(2).into_owned();
        out.world_joint_pos_m[i] = p;
        out.world_axis[i] = a;
        out.prismatic[i] = fj.prismatic;
        if fj.prismatic {
            p += a * qi;
        } else {
            let (s, c) = qi.sin_cos();
            let (c0, c1) = (r.column(0).into_owned(), r.column(1).into_owned());
            r.set_column(0, &(c0 * c + c1 * s));
            r.set_column(1, &(c1 * c - c0 * s));
        }
    }
    let tip = p + r * chain.tip_aligned_m;
    let r = r * chain.last_alignment.transpose();
    for i in 0..n {
        let a = out.world_axis[i];
        if out.prismatic[i] {
            out.lin[i] = a;
            out.ang[i] = Vector3::zeros();
        } else {
            out.lin[i] = a.cross(&(tip - out.world_joint_pos_m[i]));
            out.ang[i] = a;
        }
    }
    out.n = n;
    out.world_tip_m = tip;
    out.world_tip_rot = r;
}

/// World position of the tip point at `q` (m).
pub fn tip_position(chain: &Chain, q: &[f64]) -> Vector3<f64> {
    let mut j = Jacobian::default();
    jacobian(chain, q, &mut j);
    j.world_tip_m
}

/// ∂(column i)/∂q_k of the geometric Jacobian, given the Jacobian at the same configuration.
///
/// Closed forms (a_k world axes): for revolute k ≤ i, rotating joint k rotates column i:
/// a_k × col_i; for k > i only the tip moves, so ∂lin_i/∂q_k = a_i × lin_k for revolute i
/// (0 for prismatic i); prismatic k < i translates column i rigidly (0).
pub fn column_partial(j: &Jacobian, i: usize, k: usize) -> (Vector3<f64>, Vector3<f64>) {
    let z = Vector3::zeros();
    if k <= i {
        if j.prismatic[k] || (k == i && j.prismatic[i]) {
            // Prismatic k ≤ i: translation leaves column i unchanged; k == i prismatic: a_i fixed.
            return (z, z);
        }
        let ak = j.world_axis[k];
        (ak.cross(&j.lin[i]), ak.cross(&j.ang[i]))
    } else if j.prismatic[i] {
        (z, z)
    } else {
        (j.world_axis[i].cross(&j.lin[k]), z)
    }
}

/// J̇ = Σ_k q̇_k ∂J/∂q_k at the configuration of `j`, into `out_lin`/`out_ang` (O(n) form).
pub fn jacobian_dot(j: &Jacobian, qd: &[f64], out_lin: &mut [Vector3<f64>], out_ang: &mut [Vector3<f64>]) {
    let n = j.n;
    // ω_i: angular velocity of joint i's frame including its own rotation (Σ_{k≤i} revolute).
    // v_suffix_i: Σ_{k>i} q̇_k lin_k (tip velocity due to joints after i).
    let mut v_suffix = [Vector3::zeros(); MAX_JOINTS];
    let mut acc = Vector3::zeros();
    for i in (0..n).rev() {
        v_suffix[i] = acc;
        acc += j.lin[i] * qd[i];
    }
    let mut omega = Vector3::zeros();
    for i in 0..n {
        if !j.prismatic[i] {
            omega += j.world_axis[i] * qd[i];
            out_lin[i] = omega.cross(&j.lin[i]) + j.world_axis[i].cross(&v_suffix[i]);
            out_ang[i] = omega.cross(&j.ang[i]);
        } else {
            // a_i rotates with the revolute joints before it (ω excludes none after i).
            out_lin[i] = omega.cross(&j.lin[i]);
            out_ang[i] = Vector3::zeros();
        }
    }
}

/// Which rows of the geometric Jacobian form the task: the dimension of S = J Kp⁻¹ Jᵀ.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum TaskSpace {
    /// World x and y translation (2 rows), for planar arms moving in the xy plane: a 3-row S of
    /// a planar arm is singular by construction.
    PlanarXy,
    /// World translation (3 rows).
    Translation,
    /// Translation and rotation (6 rows). Rotational rows are multiplied by a characteristic
    /// length L so that every task coordinate is a length (L·δφ ≈ δx): S is then in m/N
    /// throughout and its singular values compare with H0.
    Full {
        /// Characteristic length L (m).
        characteristic_length_m: f64,
    },
}

impl TaskSpace {
    /// Number of task rows m.
    pub fn dim(&self) -> usize {
        match self {
            TaskSpace::PlanarXy => 2,
            TaskSpace::Translation => 3,
            TaskSpace::Full { .. } => 6,
        }
    }

    /// Name as used in files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            TaskSpace::PlanarXy => "planar_xy",
            TaskSpace::Translation => "translation",
            TaskSpace::Full { .. } => "full",
        }
    }

    /// Task column i (m/rad) as an M-vector; `M` must equal `self.dim()`.
    #[inline(always)]
    pub fn column<const M: usize>(&self, lin: &Vector3<f64>, ang: &Vector3<f64>) -> SVector<f64, M> {
        let mut c = SVector::<f64, M>::zeros();
        match self {
            TaskSpace::PlanarXy => {
                c[0] = lin.x;
                c[1] = lin.y;
            }
            TaskSpace::Translation => {
                c[0] = lin.x;
                c[1] = lin.y;
                c[2] = lin.z;
            }
            TaskSpace::Full {
                characteristic_length_m: l,
            } => {
                for r in 0..3 {
                    c[r] = lin[r];
                    c[r + 3] = l * ang[r];
                }
            }
        }
        c
    }

    /// Task coordinates of a world point (the rows of the position this task controls).
    pub fn point<const M: usize>(&self, p: &Vector3<f64>) -> SVector<f64, M> {
        self.column::<M>(p, &Vector3::zeros())
    }
}

#[cfg(test)]
mod tests;

//! Inverse kinematics of the tip point for Cartesian trajectory primitives.
//!
//! Two solvers: the closed form of a planar 2R arm (two revolute joints whose world axes are
//! both ±z, task `planar_xy`), and damped least squares on the position rows of the task
//! (x, y for `planar_xy`; x, y, z for `translation` and `full`: the primitives prescribe the
//! tip point only, orientation is left free). The trajectory builder that uses them lives in
//! the trajectory module, the layer above.

use super::{Jacobian, TaskSpace, jacobian};
use crate::model::{Chain, JointKind, MAX_JOINTS};
use nalgebra::{SMatrix, SVector, Vector3};
use std::f64::consts::PI;
use thiserror::Error;

/// Elbow branch of a planar 2R arm: the sign of the relative link angle (see [`Planar2R`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Elbow {
    /// Relative link angle in (0, π): q2 > 0 for an arm without offsets.
    Positive,
    /// Relative link angle in (−π, 0): q2 < 0 for an arm without offsets.
    Negative,
}

impl Elbow {
    /// Name as used in files.
    pub fn name(&self) -> &'static str {
        match self {
            Elbow::Positive => "positive",
            Elbow::Negative => "negative",
        }
    }
}

/// Why an IK solve failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IkError {
    /// The target is outside the annulus a planar 2R arm reaches.
    #[error(
        "the target is {distance_m:.6} m from joint 1 in the xy plane; the planar 2R arm reaches only {min_m:.6} m to {max_m:.6} m"
    )]
    OutOfReach2R {
        /// Distance of the target from joint 1's axis (m).
        distance_m: f64,
        /// Smallest reachable distance |‖a‖ − ‖b‖| (m).
        min_m: f64,
        /// Largest reachable distance ‖a‖ + ‖b‖ (m).
        max_m: f64,
    },
    /// Damped least squares stopped with a residual above the acceptance threshold.
    #[error(
        "damped least squares stopped {residual_m:.3e} m from the target after {iterations} iterations (accepted: ≤ {DLS_ACCEPT_M:e} m): the point is out of reach, or the start is too far from the seed"
    )]
    NotConverged {
        /// Remaining distance to the target in the task's position rows (m).
        residual_m: f64,
        /// Iterations performed.
        iterations: usize,
    },
}

/// Largest accepted DLS residual (m).
pub const DLS_ACCEPT_M: f64 = 1e-9;
/// DLS stops iterating below this residual (m): about the rounding of forward kinematics.
const DLS_TARGET_M: f64 = 1e-13;
/// Iteration cap of one DLS solve.
const DLS_MAX_ITER: usize = 500;
/// Tolerance on the world axes being ±z for the planar 2R detection.
const AXIS_TOL: f64 = 1e-9;

/// Wraps an angle to (−π, π].
fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}

/// A planar 2R arm with general link offsets, for the closed-form IK.
///
/// With o the position of joint 1, a = p2(0) − o and b = p(0) − p2(0) (xy parts; p2 the
/// position of joint 2, p the tip, at q = 0), and s_i the sign of joint i's world axis z:
/// p(q) = o + Rz(s1 q1)(a + Rz(s2 q2) b). The *relative link angle* is the angle from a to
/// Rz(s2 q2) b measured about joint 2's axis: ρ = wrap(q2 + s2 (∠b − ∠a)); it equals q2 for
/// an arm without offsets (a, b along the same line, as the UMN arm). [`Elbow`] is its sign.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Planar2R {
    origin_xy_m: [f64; 2],
    a_m: [f64; 2],
    b_m: [f64; 2],
    s1: f64,
    s2: f64,
}

impl Planar2R {
    /// Detects a planar 2R arm: the task is `planar_xy` and the chain has exactly 2 revolute
    /// joints whose world axes are ±z at q = 0, with non-zero links a and b. `None` otherwise.
    pub fn detect(chain: &Chain, task: &TaskSpace) -> Option<Self> {
        if *task != TaskSpace::PlanarXy
            || chain.dof() != 2
            || chain.joints.iter().any(|j| j.kind != JointKind::Revolute)
        {
            return None;
        }
        let mut jac = Jacobian::default();
        jacobian(chain, &[0.0, 0.0], &mut jac);
        let mut s = [0.0; 2];
        for (i, si) in s.iter_mut().enumerate() {
            let ax = jac.world_axis[i];
            if ax.x.abs() > AXIS_TOL || ax.y.abs() > AXIS_TOL || (ax.z.abs() - 1.0).abs() > AXIS_TOL {
                return None;
            }
            *si = ax.z.signum();
        }
        let o = jac.world_joint_pos_m[0];
        let p2 = jac.world_joint_pos_m[1];
        let p = jac.world_tip_m;
        let a = [p2.x - o.x, p2.y - o.y];
        let b = [p.x - p2.x, p.y - p2.y];
        if a[0].hypot(a[1]) < 1e-12 || b[0].hypot(b[1]) < 1e-12 {
            return None;
        }
        Some(Self {
            origin_xy_m: [o.x, o.y],
            a_m: a,
            b_m: b,
            s1: s[0],
            s2: s[1],
        })
    }

    /// Relative link angle ρ (rad, in (−π, π]) at joint-2 angle `q2_rad`.
    pub fn relative_link_angle_rad(&self, q2_rad: f64) -> f64 {
        let offset = self.b_m[1].atan2(self.b_m[0]) - self.a_m[1].atan2(self.a_m[0]);
        wrap(q2_rad + self.s2 * offset)
    }

    /// Closed-form IK: joint angles (each wrapped to (−π, π]) putting the tip's xy at
    /// `target_xy_m` on the given elbow branch. Law of cosines: ‖a + Rz(θ2) b‖ = ‖d‖ with
    /// d = target − o gives cos ρ = (‖d‖² − ‖a‖² − ‖b‖²) / (2‖a‖‖b‖).
    pub fn solve(&self, target_xy_m: [f64; 2], elbow: Elbow) -> Result<[f64; 2], IkError> {
        let (a, b) = (self.a_m, self.b_m);
        let la = a[0].hypot(a[1]);
        let lb = b[0].hypot(b[1]);
        let d = [
            target_xy_m[0] - self.origin_xy_m[0],
            target_xy_m[1] - self.origin_xy_m[1],
        ];
        let ld = d[0].hypot(d[1]);
        let c = (ld * ld - la * la - lb * lb) / (2.0 * la * lb);
        // Rounding at the workspace boundary may give |c| slightly above 1.
        if c.is_nan() || c.abs() > 1.0 + 1e-12 {
            return Err(IkError::OutOfReach2R {
                distance_m: ld,
                min_m: (la - lb).abs(),
                max_m: la + lb,
            });
        }
        let e = match elbow {
            Elbow::Positive => 1.0,
            Elbow::Negative => -1.0,
        };
        let rho = e * c.clamp(-1.0, 1.0).acos();
        let offset = b[1].atan2(b[0]) - a[1].atan2(a[0]);
        // World rotation of link 2 relative to its q = 0 direction.
        let theta2 = self.s2 * rho - offset;
        let (s2t, c2t) = theta2.sin_cos();
        let v = [a[0] + c2t * b[0] - s2t * b[1], a[1] + s2t * b[0] + c2t * b[1]];
        let theta1 = d[1].atan2(d[0]) - v[1].atan2(v[0]);
        Ok([wrap(self.s1 * theta1), wrap(self.s2 * theta2)])
    }
}

/// Number of position rows the IK matches for a task: 2 (x, y) for `planar_xy`, else 3.
pub fn position_rows(task: &TaskSpace) -> usize {
    match task {
        TaskSpace::PlanarXy => 2,
        TaskSpace::Translation | TaskSpace::Full { .. } => 3,
    }
}

fn rows<const M: usize>(v: &Vector3<f64>) -> SVector<f64, M> {
    SVector::<f64, M>::from_fn(|r, _| v[r])
}

/// Damped least squares IK of the tip position, starting from and overwriting `q` (chain
/// order, rad or m); returns the final residual (m) in the task's position rows (see
/// [`position_rows`]; `target_world_m.z` is ignored for `planar_xy`).
///
/// Step Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e (Nakamura & Hanafusa; Wampler), J the position rows of the
/// geometric Jacobian and e the position error, with Levenberg–Marquardt control of λ: a step
/// is accepted only if it reduces ‖e‖. Each step is the minimum-norm joint update for its
/// damping, so solving knot to knot from the previous solution follows the minimal-motion
/// branch of a redundant arm. Joint limits are not enforced here (callers check them).
pub fn solve_dls(
    chain: &Chain,
    task: &TaskSpace,
    target_world_m: &Vector3<f64>,
    q: &mut [f64],
) -> Result<f64, IkError> {
    if position_rows(task) == 2 {
        dls::<2>(chain, &rows::<2>(target_world_m), q)
    } else {
        dls::<3>(chain, &rows::<3>(target_world_m), q)
    }
}

fn dls<const M: usize>(chain: &Chain, target: &SVector<f64, M>, q: &mut [f64]) -> Result<f64, IkError> {
    let n = chain.dof();
    let mut jac = Jacobian::default();
    let mut trial_jac = Jacobian::default();
    let mut trial = [0.0; MAX_JOINTS];
    jacobian(chain, q, &mut jac);
    let mut e = target - rows::<M>(&jac.world_tip_m);
    let mut err = e.norm();
    // Relative damping μ: λ² = μ · trace(J Jᵀ)/M, so it is independent of the arm's scale.
    let mut mu = 1e-6;
    let mut iterations = 0;
    'outer: while iterations < DLS_MAX_ITER && err > DLS_TARGET_M {
        iterations += 1;
        let mut a = SMatrix::<f64, M, M>::zeros();
        for i in 0..n {
            let c = rows::<M>(&jac.lin[i]);
            a += c * c.transpose();
        }
        let scale = a.trace() / M as f64 + f64::MIN_POSITIVE;
        loop {
            let damped = a + SMatrix::<f64, M, M>::identity() * (mu * scale);
            if let Some(ch) = damped.cholesky() {
                let y = ch.solve(&e);
                for i in 0..n {
                    trial[i] = q[i] + rows::<M>(&jac.lin[i]).dot(&y);
                }
                jacobian(chain, &trial[..n], &mut trial_jac);
                let e_trial = target - rows::<M>(&trial_jac.world_tip_m);
                let err_trial = e_trial.norm();
                if err_trial < err {
                    q.copy_from_slice(&trial[..n]);
                    std::mem::swap(&mut jac, &mut trial_jac);
                    (e, err) = (e_trial, err_trial);
                    mu = (mu * 0.1).max(1e-15);
                    continue 'outer;
                }
            }
            mu *= 10.0;
            if mu > 1e12 {
                // No step reduces the error: a local minimum (unreachable) or rounding level.
                break 'outer;
            }
        }
    }
    if err <= DLS_ACCEPT_M {
        Ok(err)
    } else {
        Err(IkError::NotConverged {
            residual_m: err,
            iterations,
        })
    }
}

/// q̇ = J⁺ ẋ with J the task's position rows at `jac` and J⁺ = Jᵀ (J Jᵀ)⁻¹ (minimum-norm
/// joint velocity); `None` at a singular configuration.
pub fn pseudo_inverse_velocity(
    jac: &Jacobian,
    task: &TaskSpace,
    tip_velocity_m_per_s: &Vector3<f64>,
    qd: &mut [f64],
) -> Option<()> {
    fn go<const M: usize>(jac: &Jacobian, xd: &SVector<f64, M>, qd: &mut [f64]) -> Option<()> {
        let mut a = SMatrix::<f64, M, M>::zeros();
        for i in 0..jac.n {
            let c = rows::<M>(&jac.lin[i]);
            a += c * c.transpose();
        }
        // Reject (near-)singular J Jᵀ: det / trace^M ≤ λmin/λmax (eigenvalues ≥ 0, λmax ≤ trace).
        let ch = a.cholesky()?;
        let det: f64 = ch.l_dirty().diagonal().iter().map(|d| d * d).product();
        if det.is_nan() || det <= 1e-12 * a.trace().powi(M as i32) {
            return None;
        }
        let y = ch.solve(xd);
        for (qdi, lin) in qd.iter_mut().zip(&jac.lin[..jac.n]) {
            *qdi = rows::<M>(lin).dot(&y);
        }
        Some(())
    }
    if position_rows(task) == 2 {
        go::<2>(jac, &rows::<2>(tip_velocity_m_per_s), qd)
    } else {
        go::<3>(jac, &rows::<3>(tip_velocity_m_per_s), qd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::tip_position;
    use crate::model::{Inertial, Joint, pose_from_xyz_rpy};

    fn revolute(name: &str, xyz: [f64; 3], rpy: [f64; 3], axis: [f64; 3]) -> Joint {
        Joint {
            name: name.into(),
            kind: JointKind::Revolute,
            origin: pose_from_xyz_rpy(xyz, rpy),
            axis: Vector3::from(axis),
            limits: None,
            armature: 0.0,
            body: Inertial::zero(),
        }
    }

    /// A 2R arm with link offsets and a flipped second axis.
    fn offset_arm() -> Chain {
        let joints = vec![
            revolute("j1", [0.1, -0.2, 0.3], [0.0, 0.0, 0.4], [0.0, 0.0, 1.0]),
            revolute("j2", [0.5, 0.12, 0.05], [PI, 0.0, 0.2], [0.0, 0.0, 1.0]),
        ];
        Chain::new(
            "offset".into(),
            "base".into(),
            "tip".into(),
            joints,
            Vector3::new(0.3, 0.07, 0.0),
            Inertial::zero(),
        )
        .unwrap()
    }

    #[test]
    fn closed_form_inverts_forward_kinematics_with_offsets_and_flipped_axis() {
        let chain = offset_arm();
        let arm = Planar2R::detect(&chain, &TaskSpace::PlanarXy).expect("planar 2R");
        assert_eq!(arm.s2, -1.0, "joint 2 is flipped by the roll of π");
        for &(q1, q2) in &[(0.3, 0.9), (-2.0, -1.1), (2.9, 2.5), (1.0, -0.2)] {
            let p = tip_position(&chain, &[q1, q2]);
            let rho = arm.relative_link_angle_rad(q2);
            let elbow = if rho > 0.0 { Elbow::Positive } else { Elbow::Negative };
            let q = arm.solve([p.x, p.y], elbow).unwrap();
            assert!(
                (wrap(q[0] - q1)).abs() < 1e-12 && (wrap(q[1] - q2)).abs() < 1e-12,
                "{q:?} vs {q1} {q2}"
            );
            // The other branch reaches the same point.
            let other = if elbow == Elbow::Positive {
                Elbow::Negative
            } else {
                Elbow::Positive
            };
            let qo = arm.solve([p.x, p.y], other).unwrap();
            let po = tip_position(&chain, &qo);
            assert!((po.xy() - p.xy()).norm() < 1e-12);
            assert!(arm.relative_link_angle_rad(qo[1]) * rho < 0.0);
        }
    }

    #[test]
    fn closed_form_rejects_points_outside_the_annulus() {
        let chain = offset_arm();
        let arm = Planar2R::detect(&chain, &TaskSpace::PlanarXy).unwrap();
        let e = arm.solve([10.0, 0.0], Elbow::Positive).unwrap_err();
        assert!(matches!(e, IkError::OutOfReach2R { .. }), "{e}");
        assert!(Planar2R::detect(&chain, &TaskSpace::Translation).is_none());
    }

    #[test]
    fn dls_reaches_a_reachable_point_and_reports_an_unreachable_one() {
        let chain = offset_arm();
        let target = tip_position(&chain, &[0.7, 1.2]);
        let mut q = [0.5, 1.0];
        let r = solve_dls(&chain, &TaskSpace::PlanarXy, &target, &mut q).unwrap();
        assert!(r <= DLS_ACCEPT_M);
        assert!((tip_position(&chain, &q).xy() - target.xy()).norm() <= DLS_ACCEPT_M);
        let mut q = [0.5, 1.0];
        let e = solve_dls(&chain, &TaskSpace::PlanarXy, &Vector3::new(5.0, 0.0, 0.0), &mut q).unwrap_err();
        assert!(
            matches!(e, IkError::NotConverged { residual_m, .. } if residual_m > 1.0),
            "{e}"
        );
    }

    #[test]
    fn wrap_maps_into_half_open_interval() {
        assert_eq!(wrap(PI), PI);
        assert!((wrap(-PI) - PI).abs() < 1e-15);
        assert!((wrap(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
    }
}

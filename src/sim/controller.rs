//! The sampled compliant-motion controller of eq. (8) with the force compensator.
//!
//! At each sample t_k (period T) the controller reads the measured joint state θ, θ̇ and the
//! sensed contact force F (task coordinates, see [`task_force`]) and computes
//!
//! τ_k = M̂(θ_d) θ̈_d + Ĉ(θ_d, θ̇_d) + Kv (θ̇_d − θ̇ − Δθ̇) + Kp (θ_d − θ − Δθ),
//!
//! which is eq. (8), τ = M̂θ̈_d + Ĉ + Kv(θ̇_d − θ̇) + Kp(θ_d − θ) − (Kv Δθ̇ + Kp Δθ), held constant
//! (zero-order hold) until the next sample. M̂ = `model_mismatch_m`·M and Ĉ = `model_mismatch_c`·C
//! (gravity included in C).
//!
//! **Compensator** Δx = H F along unit task directions d_j, H = H0 / (τ_h s + 1) per direction:
//! Δx = Σ_j d_j x_j with filter states x_j. The filter is discretised by its **zero-order-hold
//! equivalent**, x_{k+1} = e^{−T/τ_h} x_k + (1 − e^{−T/τ_h}) H0 (d_j·F_k): the sampled force is
//! held between samples, so the ZOH equivalent is the exact solution of the continuous filter
//! driven by the held input (exact pole e^{−T/τ_h}, exact DC gain H0), whereas Tustin or Euler
//! would warp the pole at T/τ_h = 0.136. The output at t_k is x_k (H is strictly proper: no direct
//! feed-through of F_k); its rate is the continuous filter derivative at the sample,
//! Δẋ_k = Σ_j d_j (H0 (d_j·F_k) − x_j)/τ_h — not a finite difference.
//!
//! **Joint-space compensation.** Δθ = J⁺ Δx with the compliance-weighted pseudo-inverse
//! J⁺ = W Jᵀ (J W Jᵀ)⁻¹, W = Kp⁻¹ (for a square J, J⁺ = J⁻¹; note J W Jᵀ is the sensitivity S of
//! eq. 14). Δθ̇ is the exact time derivative of J⁺(θ) Δx:
//! Δθ̇ = J⁺ (Δẋ − J̇ Δθ) + (1 − J⁺J) W J̇ᵀ S⁻¹ Δx, which for a square J is J⁻¹(Δẋ − J̇ Δθ)
//! (the J̇ part is dropped when `include_jdot_term` is false). J and J̇ are evaluated at the
//! measured θ, θ̇ (or at θ_d, θ̇_d with `JacobianAt::Desired`).

use super::JacobianAt;
use super::dynamics::{Frames, RigidBodyModel};
use super::lanes::Lane;
use crate::kinematics::{Jacobian, TaskSpace, jacobian, jacobian_dot};
use crate::linalg::{SquareBuf, cholesky_in_place, cholesky_solve};
use crate::model::{Chain, MAX_JOINTS};
use crate::trajectory::CommandedPath;
use nalgebra::Vector3;

/// Largest task dimension (the `full` task space).
pub const MAX_TASK: usize = 6;

/// Task coordinates of a (linear, angular) pair of world vectors: the rows the task space keeps
/// (angular rows scaled by the characteristic length). Returns the task dimension.
#[inline(always)]
pub fn task_rows(task: &TaskSpace, lin: &Vector3<f64>, ang: &Vector3<f64>, out: &mut [f64; MAX_TASK]) -> usize {
    match task {
        TaskSpace::PlanarXy => {
            out[0] = lin.x;
            out[1] = lin.y;
            2
        }
        TaskSpace::Translation => {
            out[0] = lin.x;
            out[1] = lin.y;
            out[2] = lin.z;
            3
        }
        TaskSpace::Full {
            characteristic_length_m: l,
        } => {
            for r in 0..3 {
                out[r] = lin[r];
                out[r + 3] = l * ang[r];
            }
            6
        }
    }
}

/// The sensed force in task coordinates: the force the robot applies to the environment,
/// F_env (world, N), and for the `full` task space its moment about the tip point,
/// `contact_from_tip_m` × F_env, divided by the characteristic length L (the work-conjugate of
/// the task coordinate L·φ). This is the f of the compensator Δx = H f: with H0 > 0 it retracts
/// the reference from the wall. The moment is formed only for the task space that uses it.
///
/// In lane form ([`Lane`]): the integrator's stages pass their vectors as they are, and a
/// task space without the moment never moves the contact offset out of its register.
#[inline(always)]
pub(crate) fn task_force<L: Lane>(
    task: &TaskSpace,
    f_env_world_n: L,
    contact_from_tip_m: L,
    out: &mut [f64; MAX_TASK],
) -> usize {
    match task {
        TaskSpace::Full {
            characteristic_length_m: l,
        } => {
            let f = f_env_world_n.to_v4();
            let moment_about_tip_nm = contact_from_tip_m.cross(f_env_world_n).to_v4();
            for r in 0..3 {
                out[r] = f.0[r];
                out[r + 3] = moment_about_tip_nm.0[r] / l;
            }
            6
        }
        _ => task_rows(task, &f_env_world_n.to_v4().na(), &Vector3::zeros(), out),
    }
}

/// What the controller holds over one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Held {
    /// Torque τ_k of the sampled controller (N·m or N).
    pub tau: [f64; MAX_JOINTS],
    /// Reference velocity θ̇_d − Δθ̇ of the continuous share of Kv (rad/s).
    pub qd_ref: [f64; MAX_JOINTS],
}

impl Held {
    pub(crate) fn zero() -> Self {
        Self {
            tau: [0.0; MAX_JOINTS],
            qd_ref: [0.0; MAX_JOINTS],
        }
    }
}

/// One controller sample's outputs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ControlOut {
    pub held: Held,
    /// Δx_k (task coordinates, m).
    pub delta_x: [f64; MAX_TASK],
    /// θ_d(t_k).
    pub q_des: [f64; MAX_JOINTS],
    /// J W Jᵀ was singular at this sample: the compensation could not be mapped to the joints.
    pub singular: bool,
}

/// Constants of the controller.
#[derive(Debug, Clone)]
pub(crate) struct Controller<'a> {
    pub chain: &'a Chain,
    pub model: &'a RigidBodyModel,
    pub task: TaskSpace,
    pub n: usize,
    pub m: usize,
    pub kp: [f64; MAX_JOINTS],
    /// Kv acting through the sampled controller, (1 − α) Kv.
    pub kv_sampled: [f64; MAX_JOINTS],
    /// W = Kp⁻¹.
    pub w: [f64; MAX_JOINTS],
    pub dirs: [[f64; MAX_TASK]; MAX_TASK],
    pub n_dirs: usize,
    pub h0: f64,
    pub tau_h: f64,
    /// e^{−T/τ_h}.
    pub decay: f64,
    pub include_kv_dtheta_dot: bool,
    pub include_jdot_term: bool,
    pub jacobian_at: JacobianAt,
    pub mismatch_m: f64,
    pub mismatch_c: f64,
}

/// Scratch space of the controller.
#[derive(Debug, Clone)]
pub(crate) struct CtrlWs {
    pub fr: Frames,
    pub jac: Jacobian,
    pub jd_lin: [Vector3<f64>; MAX_JOINTS],
    pub jd_ang: [Vector3<f64>; MAX_JOINTS],
}

impl CtrlWs {
    pub(crate) fn new() -> Self {
        Self {
            fr: Frames::new(),
            jac: Jacobian::default(),
            jd_lin: [Vector3::zeros(); MAX_JOINTS],
            jd_ang: [Vector3::zeros(); MAX_JOINTS],
        }
    }
}

/// Maps a task-space compensation (Δx, Δẋ) to joint space (Δθ, Δθ̇) by the compliance-weighted
/// pseudo-inverse and its exact time derivative (module docs). `jt`/`jdt` are the task Jacobian
/// and its derivative (m×n rows), `w` = Kp⁻¹. Returns false if J W Jᵀ is singular.
#[allow(clippy::too_many_arguments)]
pub(crate) fn map_compensation(
    n: usize,
    m: usize,
    jt: &[[f64; MAX_JOINTS]; MAX_TASK],
    jdt: Option<&[[f64; MAX_JOINTS]; MAX_TASK]>,
    w: &[f64; MAX_JOINTS],
    dx: &[f64; MAX_TASK],
    dxd: &[f64; MAX_TASK],
    dq: &mut [f64; MAX_JOINTS],
    dqd: &mut [f64; MAX_JOINTS],
) -> bool {
    let mut s = SquareBuf::zeros(m);
    for r in 0..m {
        for c in 0..=r {
            let mut v = 0.0;
            for i in 0..n {
                v += jt[r][i] * w[i] * jt[c][i];
            }
            s.a[r][c] = v;
            s.a[c][r] = v;
        }
    }
    if cholesky_in_place(&mut s).is_err() {
        return false;
    }
    // y = S⁻¹ Δx, Δθ = W Jᵀ y.
    let mut y = *dx;
    cholesky_solve(&s, &mut y[..m]);
    let wjt = |v: &[f64; MAX_TASK], i: usize| -> f64 {
        let mut acc = 0.0;
        for r in 0..m {
            acc += jt[r][i] * v[r];
        }
        w[i] * acc
    };
    for i in 0..n {
        dq[i] = wjt(&y, i);
    }
    // Δθ̇ = u + W Jᵀ S⁻¹ (Δẋ − J̇ Δθ − J u), u = W J̇ᵀ y.
    let mut u = [0.0; MAX_JOINTS];
    let mut rhs = *dxd;
    if let Some(jdt) = jdt {
        for i in 0..n {
            let mut acc = 0.0;
            for r in 0..m {
                acc += jdt[r][i] * y[r];
            }
            u[i] = w[i] * acc;
        }
        for r in 0..m {
            let mut acc = 0.0;
            for i in 0..n {
                acc += jdt[r][i] * dq[i] + jt[r][i] * u[i];
            }
            rhs[r] -= acc;
        }
    }
    cholesky_solve(&s, &mut rhs[..m]);
    for i in 0..n {
        dqd[i] = u[i] + wjt(&rhs, i);
    }
    true
}

impl Controller<'_> {
    /// The controller at sample time `t`: reads θ, θ̇ and the sensed task force `f_task`,
    /// returns the held outputs and advances the compensator state `xh` to the next sample.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn sample(
        &self,
        ws: &mut CtrlWs,
        cmd: &dyn CommandedPath,
        t: f64,
        q: &[f64],
        qd: &[f64],
        f_task: &[f64; MAX_TASK],
        xh: &mut [f64; MAX_TASK],
    ) -> ControlOut {
        let n = self.n;
        let mut q_des = [0.0; MAX_JOINTS];
        let mut qd_des = [0.0; MAX_JOINTS];
        let mut qdd_des = [0.0; MAX_JOINTS];
        cmd.eval(t, &mut q_des[..n], &mut qd_des[..n], &mut qdd_des[..n]);
        let ff = self.feedforward(ws, &q_des, &qd_des, &qdd_des);
        let comp = self.compensator_output(f_task, xh);

        let mut dq = [0.0; MAX_JOINTS];
        let mut dqd = [0.0; MAX_JOINTS];
        let mut singular = false;
        // With no compensation (H0 = 0 or no force yet) Δθ = Δθ̇ = 0 exactly; skip the algebra.
        if comp.active {
            let (qj, qdj) = match self.jacobian_at {
                JacobianAt::Measured => (q, qd),
                JacobianAt::Desired => (&q_des[..n], &qd_des[..n]),
            };
            singular = !self.joint_compensation(ws, qj, qdj, &comp, &mut dq, &mut dqd);
        }

        let mut held = Held::zero();
        for i in 0..n {
            let comp_rate = if self.include_kv_dtheta_dot { dqd[i] } else { 0.0 };
            let qd_ref = qd_des[i] - comp_rate;
            held.qd_ref[i] = qd_ref;
            held.tau[i] = ff[i] + self.kv_sampled[i] * (qd_ref - qd[i]) + self.kp[i] * (q_des[i] - dq[i] - q[i]);
        }

        // Advance the ZOH-equivalent compensator filter to t_{k+1}.
        for j in 0..self.n_dirs {
            xh[j] = self.decay * xh[j] + (1.0 - self.decay) * self.h0 * comp.proj[j];
        }
        ControlOut {
            held,
            delta_x: comp.dx,
            q_des,
            singular,
        }
    }

    /// Feedforward M̂(θ_d) θ̈_d + Ĉ(θ_d, θ̇_d).
    fn feedforward(
        &self,
        ws: &mut CtrlWs,
        q_des: &[f64; MAX_JOINTS],
        qd_des: &[f64; MAX_JOINTS],
        qdd_des: &[f64; MAX_JOINTS],
    ) -> [f64; MAX_JOINTS] {
        let n = self.n;
        let mut ff = [0.0; MAX_JOINTS];
        self.model.update_frames(&q_des[..n], &mut ws.fr);
        self.model
            .rnea_frames(&mut ws.fr, &qd_des[..n], Some(&qdd_des[..n]), true, &mut ff[..n]);
        if self.mismatch_m != 1.0 || self.mismatch_c != 1.0 {
            let mut bias = [0.0; MAX_JOINTS];
            self.model
                .rnea_frames(&mut ws.fr, &qd_des[..n], None, true, &mut bias[..n]);
            for i in 0..n {
                ff[i] = self.mismatch_m * (ff[i] - bias[i]) + self.mismatch_c * bias[i];
            }
        }
        ff
    }

    /// Compensator output Δx_k = Σ d_j x_j and its rate Δẋ_k from the filter states `xh` and
    /// the sensed force.
    fn compensator_output(&self, f_task: &[f64; MAX_TASK], xh: &[f64; MAX_TASK]) -> Compensation {
        let m = self.m;
        let mut c = Compensation {
            dx: [0.0; MAX_TASK],
            dxd: [0.0; MAX_TASK],
            proj: [0.0; MAX_TASK],
            active: false,
        };
        for j in 0..self.n_dirs {
            let d = &self.dirs[j];
            let mut p = 0.0;
            for r in 0..m {
                p += d[r] * f_task[r];
            }
            c.proj[j] = p;
            let rate = (self.h0 * p - xh[j]) / self.tau_h;
            c.active |= xh[j] != 0.0 || rate != 0.0;
            for r in 0..m {
                c.dx[r] += d[r] * xh[j];
                c.dxd[r] += d[r] * rate;
            }
        }
        c
    }

    /// (Δθ, Δθ̇) of the compensation with J (and J̇) at (`qj`, `qdj`); false if J W Jᵀ is
    /// singular.
    fn joint_compensation(
        &self,
        ws: &mut CtrlWs,
        qj: &[f64],
        qdj: &[f64],
        comp: &Compensation,
        dq: &mut [f64; MAX_JOINTS],
        dqd: &mut [f64; MAX_JOINTS],
    ) -> bool {
        let (n, m) = (self.n, self.m);
        jacobian(self.chain, qj, &mut ws.jac);
        let mut jt = [[0.0; MAX_JOINTS]; MAX_TASK];
        let mut col = [0.0; MAX_TASK];
        for i in 0..n {
            task_rows(&self.task, &ws.jac.lin[i], &ws.jac.ang[i], &mut col);
            for r in 0..m {
                jt[r][i] = col[r];
            }
        }
        let mut jdt = [[0.0; MAX_JOINTS]; MAX_TASK];
        if self.include_jdot_term {
            jacobian_dot(&ws.jac, qdj, &mut ws.jd_lin[..n], &mut ws.jd_ang[..n]);
            for i in 0..n {
                task_rows(&self.task, &ws.jd_lin[i], &ws.jd_ang[i], &mut col);
                for r in 0..m {
                    jdt[r][i] = col[r];
                }
            }
        }
        let jd = self.include_jdot_term.then_some(&jdt);
        map_compensation(n, m, &jt, jd, &self.w, &comp.dx, &comp.dxd, dq, dqd)
    }
}

/// The compensator's output at one sample.
struct Compensation {
    /// Δx_k (task coordinates, m).
    dx: [f64; MAX_TASK],
    /// Δẋ_k (m/s).
    dxd: [f64; MAX_TASK],
    /// d_j·F_k per direction (N).
    proj: [f64; MAX_TASK],
    /// Some filter state or rate is non-zero: there is a compensation to map.
    active: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Δθ̇ must be the time derivative of Δθ(t) = J⁺(θ(t)) Δx(t) along a motion θ(t) = θ0 + θ̇ t,
    /// Δx(t) = Δx0 + Δẋ t: checked by central differences on a redundant 3-joint planar arm
    /// (translation rows x, y: m = 2 < n = 3, so the null-space term matters).
    #[test]
    fn compensation_rate_is_the_exact_derivative_of_the_weighted_pseudo_inverse() {
        use crate::model::{Inertial, Joint, JointKind, pose_from_xyz_rpy};
        let joint = |name: &str, x: f64| Joint {
            name: name.into(),
            kind: JointKind::Revolute,
            origin: pose_from_xyz_rpy([x, 0.0, 0.0], [0.0; 3]),
            axis: Vector3::z(),
            limits: None,
            armature: 0.0,
            body: Inertial::zero(),
        };
        let chain = Chain::new(
            "p3".into(),
            "b".into(),
            "t".into(),
            vec![joint("a", 0.0), joint("b", 0.4), joint("c", 0.35)],
            Vector3::new(0.3, 0.0, 0.0),
            Inertial::zero(),
        )
        .unwrap();
        let task = TaskSpace::PlanarXy;
        let n = 3;
        let m = 2;
        let mut w = [0.0; MAX_JOINTS];
        w[..3].copy_from_slice(&[1.0 / 300.0, 1.0 / 120.0, 1.0 / 50.0]);
        let q0 = [0.3, 0.9, -0.6];
        let qdot = [0.7, -1.1, 0.4];
        let dx0 = [0.004, -0.002];
        let dxdot = [0.03, 0.05];
        let delta_theta = |t: f64, with_rate: bool| -> ([f64; MAX_JOINTS], [f64; MAX_JOINTS]) {
            let q: Vec<f64> = (0..n).map(|i| q0[i] + qdot[i] * t).collect();
            let mut jac = Jacobian::default();
            jacobian(&chain, &q, &mut jac);
            let (mut jt, mut jdt) = ([[0.0; MAX_JOINTS]; MAX_TASK], [[0.0; MAX_JOINTS]; MAX_TASK]);
            let mut lin = [Vector3::zeros(); MAX_JOINTS];
            let mut ang = [Vector3::zeros(); MAX_JOINTS];
            jacobian_dot(&jac, &qdot, &mut lin[..n], &mut ang[..n]);
            let mut col = [0.0; MAX_TASK];
            for i in 0..n {
                task_rows(&task, &jac.lin[i], &jac.ang[i], &mut col);
                for r in 0..m {
                    jt[r][i] = col[r];
                }
                task_rows(&task, &lin[i], &ang[i], &mut col);
                for r in 0..m {
                    jdt[r][i] = col[r];
                }
            }
            let mut dx = [0.0; MAX_TASK];
            let mut dxd = [0.0; MAX_TASK];
            for r in 0..m {
                dx[r] = dx0[r] + dxdot[r] * t;
                dxd[r] = dxdot[r];
            }
            let (mut dq, mut dqd) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
            assert!(map_compensation(
                n,
                m,
                &jt,
                with_rate.then_some(&jdt),
                &w,
                &dx,
                &dxd,
                &mut dq,
                &mut dqd
            ));
            (dq, dqd)
        };
        let eps = 1e-6;
        let (plus, _) = delta_theta(eps, true);
        let (minus, _) = delta_theta(-eps, true);
        let (_, rate) = delta_theta(0.0, true);
        let (_, rate_no_jdot) = delta_theta(0.0, false);
        let mut worst_missing = 0.0f64;
        for i in 0..n {
            let fd = (plus[i] - minus[i]) / (2.0 * eps);
            assert!(
                (rate[i] - fd).abs() < 1e-8 * (1.0 + fd.abs()),
                "joint {i}: {} vs FD {fd}",
                rate[i]
            );
            worst_missing = worst_missing.max((rate_no_jdot[i] - fd).abs());
        }
        // Without the J̇ part the rate is visibly wrong on this moving arm (the test can fail).
        assert!(worst_missing > 1e-4, "{worst_missing}");
    }
}

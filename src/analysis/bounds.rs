//! Lipschitz constants of σmin(S(θ)) and σmin(J(θ)) from the chain's geometry and joint limits.
//!
//! Weyl's inequality gives |σmin(S(θ₁)) − σmin(S(θ₂))| ≤ ‖S(θ₁) − S(θ₂)‖₂, and along any path
//! ‖S(θ₁) − S(θ₂)‖₂ ≤ Σ_k c_k |Δθ_k| with c_k ≥ sup ‖∂S/∂θ_k‖₂. With S = Σ_i w_i t_i t_iᵀ
//! (t_i task column i): ∂S/∂θ_k = Σ_i w_i (∂t_i/∂θ_k t_iᵀ + t_i ∂t_iᵀ/∂θ_k), so
//! c_k = 2 Σ_i w_i ‖∂t_i/∂θ_k‖_max ‖t_i‖_max. The column bounds come from the chain:
//! ‖lin_i‖ ≤ r_i, the largest possible distance from joint i to the tip (sum of the link
//! offsets after it, prismatic travel at its limits, and the tip offset), and from the closed
//! forms of [`crate::kinematics::column_partial`]: ‖∂lin_i/∂θ_k‖ ≤ r_i for revolute k ≤ i,
//! ≤ r_k for k > i. The same constants hold for singular values of J (|Δσmin(J)| ≤ ‖ΔJ‖₂ ≤
//! ‖ΔJ‖_F ≤ Σ_k e_k |Δθ_k|, e_k = √Σ_i ‖∂t_i/∂θ_k‖²_max).
//!
//! [`lipschitz`] gives global bounds (valid at every configuration), conservative by the ratio
//! of the summed link lengths to the actual distances. [`lipschitz_over_box`] gives the same
//! constants valid over a joint box only, from the actual distances d_i = ‖p − p_i‖ at a
//! configuration θ_c of the box ([`local_reach_bounds`]): they are never looser than the global
//! ones and approach the true sup ‖∂S/∂θ_k‖ as the box shrinks.

use crate::kinematics::{Jacobian, TaskSpace, column_partial};
use crate::linalg::sym_extremes;
use crate::model::{Chain, JointKind, MAX_JOINTS};
use nalgebra::{SMatrix, SVector};

/// Per-joint Lipschitz constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lipschitz {
    /// Number of joints.
    pub n: usize,
    /// c_k ≥ sup‖∂S/∂θ_k‖₂ (m/N per rad, or per m for prismatic joints).
    pub s: [f64; MAX_JOINTS],
    /// e_k ≥ sup‖∂J_task/∂θ_k‖₂ (m/rad per rad).
    pub j: [f64; MAX_JOINTS],
}

impl Lipschitz {
    /// Σ_k c_k: the Lipschitz constant of σmin(S) in the ℓ∞ joint norm.
    pub fn s_inf_norm(&self) -> f64 {
        self.s[..self.n].iter().sum()
    }

    /// Σ_k e_k: the Lipschitz constant of σmin(J) in the ℓ∞ joint norm.
    pub fn j_inf_norm(&self) -> f64 {
        self.j[..self.n].iter().sum()
    }
}

/// Upper bounds r_i on ‖lin_i‖ (m per rad): the reach from joint i to the tip point.
pub fn reach_bounds(chain: &Chain) -> [f64; MAX_JOINTS] {
    // For revolute i, p − p_i is the chain after joint i: ‖p − p_i‖ ≤ Σ_{j>i}(‖origin_j‖ +
    // travel_j) + ‖tip‖, whatever the joint angles.
    let mut r = [0.0; MAX_JOINTS];
    let mut acc = chain.tip_in_last_m.norm();
    for i in (0..chain.dof()).rev() {
        let j = &chain.joints[i];
        r[i] = match j.kind {
            JointKind::Revolute => acc,
            JointKind::Prismatic => 1.0, // lin_i = a_i
        };
        let travel = match (j.kind, j.limits) {
            (JointKind::Prismatic, Some(l)) => l.lower.abs().max(l.upper.abs()),
            _ => 0.0,
        };
        acc += travel + j.origin.translation.vector.norm();
    }
    r
}

/// The distances d_i = ‖p − p_i‖ from each joint origin to the tip point at the configuration of
/// `jac` (m); zero past the chain's dof.
pub fn joint_to_tip_m(jac: &Jacobian) -> [f64; MAX_JOINTS] {
    let mut d = [0.0; MAX_JOINTS];
    for (di, p) in d.iter_mut().zip(&jac.world_joint_pos_m[..jac.n]) {
        *di = (jac.world_tip_m - p).norm();
    }
    d
}

/// Upper bounds R_i on ‖lin_i‖ (m per rad) over every θ with |θ_k − θ_c,k| ≤ h_k, from the
/// distances `d_centre` = [`joint_to_tip_m`] at θ_c (a centred form).
///
/// For revolute i, ‖lin_i‖ ≤ d_i = ‖p − p_i‖, which joints k ≤ i leave unchanged (they move p
/// and p_i rigidly together); for k > i, ∂(p − p_i)/∂θ_k = a_k × (p − p_k) (revolute k, norm
/// ≤ d_k) or a_k (prismatic k, norm 1). Hence, from the tip backwards,
/// R_i = d_i(θ_c) + Σ_{k>i} g_k h_k with g_k = R_k (revolute) or 1 (prismatic), each capped by
/// the global [`reach_bounds`]; prismatic columns keep their bound 1.
pub fn local_reach_bounds(chain: &Chain, d_centre: &[f64; MAX_JOINTS], h: &[f64]) -> [f64; MAX_JOINTS] {
    let mut r = reach_bounds(chain);
    // Σ_{k>i} g_k h_k, accumulated from the tip.
    let mut spread = 0.0;
    for i in (0..chain.dof()).rev() {
        if chain.joints[i].kind == JointKind::Prismatic {
            spread += h[i];
        } else {
            r[i] = r[i].min(d_centre[i] + spread);
            spread += r[i] * h[i];
        }
    }
    r
}

/// Global Lipschitz constants for a task and joint compliances w (rad/(N·m)).
pub fn lipschitz(chain: &Chain, task: &TaskSpace, w: &[f64]) -> Lipschitz {
    ColumnBounds::new(chain, task, reach_bounds(chain)).lipschitz(w)
}

/// Exact data at the configuration a box is centred on, for [`lipschitz_over_box`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentreData {
    /// d_i = ‖p − p_i‖, joint origin i to the tip point (m).
    pub joint_to_tip_m: [f64; MAX_JOINTS],
    /// ‖∂S/∂θ_k‖₂ at the centre, with a rounding allowance.
    pub ds: [f64; MAX_JOINTS],
    /// ‖∂J_task/∂θ_k‖_F at the centre, with a rounding allowance.
    pub dj: [f64; MAX_JOINTS],
}

/// The [`CentreData`] of the configuration of `jac` for a task and joint compliances w.
pub fn centre_data(task: &TaskSpace, w: &[f64], jac: &Jacobian) -> CentreData {
    crate::with_task_dim!(task, M => centre_data_m::<M>(task, w, jac))
}

fn centre_data_m<const M: usize>(task: &TaskSpace, w: &[f64], jac: &Jacobian) -> CentreData {
    let n = jac.n;
    let mut out = CentreData {
        joint_to_tip_m: joint_to_tip_m(jac),
        ds: [0.0; MAX_JOINTS],
        dj: [0.0; MAX_JOINTS],
    };
    let cols: [SVector<f64, M>; MAX_JOINTS] = std::array::from_fn(|i| {
        if i < n {
            task.column::<M>(&jac.lin[i], &jac.ang[i])
        } else {
            SVector::zeros()
        }
    });
    for k in 0..n {
        // ∂S/∂θ_k = Σ_i w_i (∂t_i t_iᵀ + t_i ∂t_iᵀ), ∂t_i from the closed forms.
        let mut ds = SMatrix::<f64, M, M>::zeros();
        let mut magnitude = 0.0;
        let mut dj2 = 0.0;
        for i in 0..n {
            let (dl, da) = column_partial(jac, i, k);
            let dt = task.column::<M>(&dl, &da);
            let outer = dt * cols[i].transpose();
            ds += (outer + outer.transpose()) * w[i];
            magnitude += 2.0 * w[i] * dt.norm() * cols[i].norm();
            dj2 += dt.norm_squared();
        }
        let (lo, hi) = sym_extremes(&ds);
        // Rounding of the sums and of the closed-form eigenvalues, relative to their terms.
        out.ds[k] = lo.abs().max(hi.abs()) + 64.0 * f64::EPSILON * magnitude;
        out.dj[k] = dj2.sqrt() * (1.0 + 16.0 * f64::EPSILON);
    }
    out
}

/// Lipschitz constants valid over the joint box |θ_k − θ_c,k| ≤ h_k, from the exact data at
/// θ_c: the smaller of two bounds, each at most the global constant.
///
/// - First order: the module's constants with the reach [`local_reach_bounds`] of the box.
/// - Centred form: over the box, column i of ∂J/∂θ_k moves by at most
///   G_ik = Σ_l sup‖∂²t_i/∂θ_k∂θ_l‖ h_l, so sup‖∂S/∂θ_k‖ ≤ ‖∂S/∂θ_k(θ_c)‖ +
///   Σ_i 2 w_i (‖t_i‖ G_ik + ‖∂t_i/∂θ_k‖ Σ_l ‖∂t_i/∂θ_l‖ h_l) and sup‖∂J/∂θ_k‖_F ≤
///   ‖∂J/∂θ_k(θ_c)‖_F + √Σ_i G_ik². It tends to the exact derivative norm as the box shrinks.
///
/// The second partials follow from differentiating the closed forms of
/// [`crate::kinematics::column_partial`] once more: for revolute k ≤ i, ∂_l(a_k × lin_i) =
/// [l < k] (a_l × a_k) × lin_i + a_k × ∂_l lin_i; for k > i, ∂_l(a_i × lin_k) = [l < i] (a_l ×
/// a_i) × lin_k + a_i × ∂_l lin_k; the rotational rows (a_k × a_i for k < i) add
/// L([l < k] + [l < i]). Summed over l with weights h_l, [l < k] becomes the prefix sum P_k of
/// the revolute h_l, which keeps the whole computation O(n²).
pub fn lipschitz_over_box(chain: &Chain, task: &TaskSpace, w: &[f64], centre: &CentreData, h: &[f64]) -> Lipschitz {
    let n = chain.dof();
    let b = ColumnBounds::new(chain, task, local_reach_bounds(chain, &centre.joint_to_tip_m, h));
    let mut out = b.lipschitz(w);
    // P_k = Σ_{l<k, revolute} h_l; F_i = Σ_l ‖∂t_i/∂θ_l‖ h_l; FL_i likewise for lin_i.
    let mut prefix = [0.0; MAX_JOINTS];
    for k in 1..n {
        prefix[k] = prefix[k - 1] + if b.revolute[k - 1] { h[k - 1] } else { 0.0 };
    }
    let mut f = [0.0; MAX_JOINTS];
    let mut f_lin = [0.0; MAX_JOINTS];
    for i in 0..n {
        for l in 0..n {
            let lin = b.first_lin(i, l);
            f[i] += b.with_ang(lin, b.first_ang(i, l)) * h[l];
            f_lin[i] += lin * h[l];
        }
    }
    for k in 0..n {
        let mut cs = centre.ds[k];
        let mut g2 = 0.0;
        for i in 0..n {
            let lin = if k <= i && b.revolute[k] {
                b.lin[i] * prefix[k] + f_lin[i]
            } else if k > i && b.revolute[i] {
                b.lin[k] * prefix[i] + f_lin[k]
            } else {
                0.0
            };
            let g = lin + b.l * b.first_ang(i, k) * (prefix[k] + prefix[i]);
            let first = b.with_ang(b.first_lin(i, k), b.first_ang(i, k));
            cs += 2.0 * w[i] * (b.col(i) * g + first * f[i]);
            g2 += g * g;
        }
        out.s[k] = out.s[k].min(cs);
        out.j[k] = out.j[k].min(centre.dj[k] + g2.sqrt());
    }
    out
}

/// Bounds on the task columns and their first partials from reach bounds r ≥ ‖lin_i‖.
struct ColumnBounds {
    /// n, the chain's dof.
    n: usize,
    /// ‖lin_i‖ bounds.
    lin: [f64; MAX_JOINTS],
    revolute: [bool; MAX_JOINTS],
    /// Characteristic length of rotational rows (0 without them).
    l: f64,
}

impl ColumnBounds {
    fn new(chain: &Chain, task: &TaskSpace, lin: [f64; MAX_JOINTS]) -> Self {
        let n = chain.dof();
        ColumnBounds {
            n,
            lin,
            revolute: std::array::from_fn(|i| i < n && chain.joints[i].kind == JointKind::Revolute),
            l: characteristic_length(task),
        }
    }

    /// √(lin² + (L·ang)²): a task column's bound from its translational and rotational parts.
    #[inline]
    fn with_ang(&self, lin: f64, ang: f64) -> f64 {
        if ang == 0.0 || self.l == 0.0 {
            lin
        } else {
            (lin * lin + self.l * self.l * ang * ang).sqrt()
        }
    }

    /// ‖t_i‖.
    #[inline]
    fn col(&self, i: usize) -> f64 {
        if self.revolute[i] {
            self.with_ang(self.lin[i], 1.0)
        } else {
            1.0
        }
    }

    /// ‖∂lin_i/∂θ_k‖ from the closed forms of column_partial.
    #[inline]
    fn first_lin(&self, i: usize, k: usize) -> f64 {
        if k <= i {
            if self.revolute[k] { self.lin[i] } else { 0.0 }
        } else if self.revolute[i] {
            self.lin[k]
        } else {
            0.0
        }
    }

    /// ‖∂ang_i/∂θ_k‖ (before the factor L): a_k × a_i for revolute k < i.
    #[inline]
    fn first_ang(&self, i: usize, k: usize) -> f64 {
        if k < i && self.revolute[k] && self.revolute[i] {
            1.0
        } else {
            0.0
        }
    }

    /// The module's first-order constants: c_k = 2 Σ_i w_i ‖∂t_i/∂θ_k‖ ‖t_i‖,
    /// e_k = √Σ_i ‖∂t_i/∂θ_k‖².
    fn lipschitz(&self, w: &[f64]) -> Lipschitz {
        let mut out = Lipschitz {
            n: self.n,
            s: [0.0; MAX_JOINTS],
            j: [0.0; MAX_JOINTS],
        };
        for k in 0..self.n {
            let mut cs = 0.0;
            let mut cj2 = 0.0;
            for i in 0..self.n {
                let d = self.with_ang(self.first_lin(i, k), self.first_ang(i, k));
                cs += 2.0 * w[i] * d * self.col(i);
                cj2 += d * d;
            }
            out.s[k] = cs;
            out.j[k] = cj2.sqrt();
        }
        out
    }
}

fn characteristic_length(task: &TaskSpace) -> f64 {
    match task {
        TaskSpace::Full {
            characteristic_length_m,
        } => *characteristic_length_m,
        _ => 0.0,
    }
}

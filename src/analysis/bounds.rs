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
//! These are global bounds (valid at every configuration); they are conservative by the ratio
//! of the summed link lengths to the actual distances, which costs only extra samples.

use crate::kinematics::TaskSpace;
use crate::model::{Chain, JointKind, MAX_JOINTS};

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

/// Lipschitz constants for a task and joint compliances w (rad/(N·m)).
pub fn lipschitz(chain: &Chain, task: &TaskSpace, w: &[f64]) -> Lipschitz {
    let n = chain.dof();
    let r = reach_bounds(chain);
    let l = match task {
        TaskSpace::Full {
            characteristic_length_m,
        } => *characteristic_length_m,
        _ => 0.0,
    };
    let rev = |i: usize| chain.joints[i].kind == JointKind::Revolute;
    // ‖t_i‖ bound.
    let col = |i: usize| if rev(i) { (r[i] * r[i] + l * l).sqrt() } else { 1.0 };
    // ‖∂t_i/∂θ_k‖ bound from the closed forms of column_partial.
    let dcol = |i: usize, k: usize| -> f64 {
        if k <= i {
            if !rev(k) || (k == i && !rev(i)) {
                0.0
            } else if rev(i) {
                (r[i] * r[i] + l * l).sqrt() // a_k × lin_i, a_k × a_i (scaled by L)
            } else {
                1.0 // a_k × a_i
            }
        } else if !rev(i) {
            0.0
        } else {
            r[k] // a_i × lin_k
        }
    };
    let mut out = Lipschitz {
        n,
        s: [0.0; MAX_JOINTS],
        j: [0.0; MAX_JOINTS],
    };
    for k in 0..n {
        let mut cs = 0.0;
        let mut cj2 = 0.0;
        for i in 0..n {
            let d = dcol(i, k);
            cs += 2.0 * w[i] * d * col(i);
            cj2 += d * d;
        }
        out.s[k] = cs;
        out.j[k] = cj2.sqrt();
    }
    out
}

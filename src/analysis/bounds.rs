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

/// ∂S/∂θ_k at the configuration of `jac` (S = J W Jᵀ, eq. 14 of Part II, differentiated with
/// the closed-form column partials), with the sum of the magnitudes of its terms (for rounding
/// allowances) and ‖∂J_task/∂θ_k‖²_F.
struct Partials<const M: usize> {
    ds: [SMatrix<f64, M, M>; MAX_JOINTS],
    magnitude: [f64; MAX_JOINTS],
    dj2: [f64; MAX_JOINTS],
}

fn partials<const M: usize>(task: &TaskSpace, w: &[f64], jac: &Jacobian) -> Partials<M> {
    let n = jac.n;
    let cols: [SVector<f64, M>; MAX_JOINTS] = std::array::from_fn(|i| {
        if i < n {
            task.column::<M>(&jac.lin[i], &jac.ang[i])
        } else {
            SVector::zeros()
        }
    });
    let mut out = Partials {
        ds: [SMatrix::zeros(); MAX_JOINTS],
        magnitude: [0.0; MAX_JOINTS],
        dj2: [0.0; MAX_JOINTS],
    };
    for k in 0..n {
        // ∂S/∂θ_k = Σ_i w_i (∂t_i t_iᵀ + t_i ∂t_iᵀ), ∂t_i from the closed forms.
        for i in 0..n {
            let (dl, da) = column_partial(jac, i, k);
            let dt = task.column::<M>(&dl, &da);
            let outer = dt * cols[i].transpose();
            out.ds[k] += (outer + outer.transpose()) * w[i];
            out.magnitude[k] += 2.0 * w[i] * dt.norm() * cols[i].norm();
            out.dj2[k] += dt.norm_squared();
        }
    }
    out
}

fn centre_data_m<const M: usize>(task: &TaskSpace, w: &[f64], jac: &Jacobian) -> CentreData {
    centre_data_of(&partials::<M>(task, w, jac), jac)
}

/// The [`CentreData`] from the partials at the configuration of `jac`.
fn centre_data_of<const M: usize>(p: &Partials<M>, jac: &Jacobian) -> CentreData {
    let mut out = CentreData {
        joint_to_tip_m: joint_to_tip_m(jac),
        ds: [0.0; MAX_JOINTS],
        dj: [0.0; MAX_JOINTS],
    };
    for k in 0..jac.n {
        let (lo, hi) = sym_extremes(&p.ds[k]);
        // Rounding of the sums and of the closed-form eigenvalues, relative to their terms.
        out.ds[k] = lo.abs().max(hi.abs()) + 64.0 * f64::EPSILON * p.magnitude[k];
        out.dj[k] = p.dj2[k].sqrt() * (1.0 + 16.0 * f64::EPSILON);
    }
    out
}

/// A second-order lower bound of σmin(S(θ)) over the joint box |θ_k − θ_c,k| ≤ h_k, θ_c the
/// configuration of `jac`.
///
/// Taylor's theorem with the integral remainder gives S(θ) = S(θ_c) + Σ_k ∂_kS(θ_c) Δ_k + R
/// with ‖R‖₂ ≤ ½ Σ_kl M_kl h_k h_l, M_kl ≥ sup over the box of ‖∂²S/∂θ_k∂θ_l‖₂; and
/// λmin(S(θ_c) + Σ_k ∂_kS Δ_k) is concave in Δ (a minimum of linear functions), so its
/// minimum over the box is at one of the 2ⁿ vertices, visited in Gray-code order (one rank-M
/// update each). With ∂²S/∂θ_k∂θ_l = Σ_i w_i (∂²_kl t_i t_iᵀ + ∂_k t_i ∂_l t_iᵀ + transposes),
/// M_kl = 2 Σ_i w_i (‖t_i‖ g_ikl + ‖∂_k t_i‖ ‖∂_l t_i‖) with the box's column bounds and the
/// second-partial bounds g_ikl of [`lipschitz_over_box`]. The gap to the true minimum is
/// O(h²), where the first-order bound's is O(h): boxes close with far fewer splits.
pub fn sigma_min_s_second_order(chain: &Chain, task: &TaskSpace, w: &[f64], jac: &Jacobian, h: &[f64]) -> SecondOrder {
    crate::with_task_dim!(task, M => second_order_m::<M>(chain, task, w, jac, h))
}

/// What [`sigma_min_s_second_order`] gives over a box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrder {
    /// The guaranteed lower bound of σmin(S) over the box (m/N).
    pub lower_bound: f64,
    /// The vertex where the affine model is smallest, as signs ±1 of the half-widths: where
    /// to look for the box's minimum.
    pub vertex: [f64; MAX_JOINTS],
    /// The joint whose half-width contributes most to the remainder (h_k Σ_l M_kl h_l): the
    /// split that tightens the bound most.
    pub split: usize,
}

fn second_order_m<const M: usize>(
    chain: &Chain,
    task: &TaskSpace,
    w: &[f64],
    jac: &Jacobian,
    h: &[f64],
) -> SecondOrder {
    let b = ColumnBounds::new(chain, task, local_reach_bounds(chain, &joint_to_tip_m(jac), h));
    second_order_with(&b, &partials::<M>(task, w, jac), task, w, jac, h)
}

/// The second-order bound from the partials at the centre and the box's column bounds.
fn second_order_with<const M: usize>(
    b: &ColumnBounds,
    p: &Partials<M>,
    task: &TaskSpace,
    w: &[f64],
    jac: &Jacobian,
    h: &[f64],
) -> SecondOrder {
    let n = jac.n;
    let centre = crate::analysis::metrics::sensitivity::<M>(task, w, jac);
    // Vertex minimum of the affine model, from the all-minus vertex.
    let mut a = centre;
    let mut spread = 0.0;
    for k in 0..n {
        a -= p.ds[k] * h[k];
        spread += 2.0 * h[k] * p.magnitude[k];
    }
    let mut plus = [false; MAX_JOINTS];
    let mut min = sym_extremes(&a).0;
    let mut argmin = plus;
    for g in 1u32..(1u32 << n) {
        let k = g.trailing_zeros() as usize;
        let step = p.ds[k] * (2.0 * h[k]);
        if plus[k] {
            a -= step;
        } else {
            a += step;
        }
        plus[k] = !plus[k];
        let value = sym_extremes(&a).0;
        if value < min {
            min = value;
            argmin = plus;
        }
    }
    let rev_before = |l: usize, k: usize| if l < k && b.revolute[l] { 1.0 } else { 0.0 };
    let mut remainder = 0.0;
    let (mut split, mut largest) = (0, f64::NEG_INFINITY);
    for k in 0..n {
        let mut share = 0.0;
        for l in 0..n {
            let mut m_kl = 0.0;
            for i in 0..n {
                let lin = if k <= i && b.revolute[k] {
                    b.lin[i] * rev_before(l, k) + b.first_lin(i, l)
                } else if k > i && b.revolute[i] {
                    b.lin[k] * rev_before(l, i) + b.first_lin(k, l)
                } else {
                    0.0
                };
                let g = lin + b.l * b.first_ang(i, k) * (rev_before(l, k) + rev_before(l, i));
                let first_k = b.with_ang(b.first_lin(i, k), b.first_ang(i, k));
                let first_l = b.with_ang(b.first_lin(i, l), b.first_ang(i, l));
                m_kl += 2.0 * w[i] * (b.col(i) * g + first_k * first_l);
            }
            share += m_kl * h[k] * h[l];
        }
        remainder += 0.5 * share;
        if share > largest {
            (split, largest) = (k, share);
        }
    }
    // Rounding: the closed-form eigenvalues and 2ⁿ accumulated updates, relative to the terms.
    let (_, top) = sym_extremes(&centre);
    let magnitude = top.abs() + spread;
    SecondOrder {
        lower_bound: min - remainder - (64.0 + 4.0 * (1u64 << n) as f64) * f64::EPSILON * magnitude,
        vertex: std::array::from_fn(|k| if argmin[k] { 1.0 } else { -1.0 }),
        split,
    }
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
    let b = ColumnBounds::new(chain, task, local_reach_bounds(chain, &centre.joint_to_tip_m, h));
    lipschitz_with(&b, w, centre, h)
}

/// Both bounds a branch-and-bound box needs, from the exact data at its centre (the
/// configuration of `jac`): the constants of [`lipschitz_over_box`] and the bound of
/// [`sigma_min_s_second_order`], with the partials and the box's column bounds computed once.
pub fn box_bounds(chain: &Chain, task: &TaskSpace, w: &[f64], jac: &Jacobian, h: &[f64]) -> (Lipschitz, SecondOrder) {
    crate::with_task_dim!(task, M => {
        let p = partials::<M>(task, w, jac);
        let centre = centre_data_of(&p, jac);
        let b = ColumnBounds::new(chain, task, local_reach_bounds(chain, &centre.joint_to_tip_m, h));
        (lipschitz_with(&b, w, &centre, h), second_order_with(&b, &p, task, w, jac, h))
    })
}

/// [`lipschitz_over_box`] with the box's column bounds.
fn lipschitz_with(b: &ColumnBounds, w: &[f64], centre: &CentreData, h: &[f64]) -> Lipschitz {
    let mut out = b.lipschitz(w);
    let (s, j) = second_partial_sums(b, w, h, &centre.ds);
    for k in 0..b.n {
        out.s[k] = out.s[k].min(s[k]);
        out.j[k] = out.j[k].min(centre.dj[k] + j[k]);
    }
    out
}

/// For weights u ≥ 0 and each k: `base`_k + Σ_l M_kl u_l, with M_kl ≥ sup over the box of
/// ‖∂²S/∂θ_k∂θ_l‖₂ (the box's column bounds `b`, see [`lipschitz_over_box`]), and
/// √Σ_i G_ik², G_ik = Σ_l sup‖∂²t_i/∂θ_k∂θ_l‖ u_l, the same for ‖∂J/∂θ_k‖_F.
fn second_partial_sums(
    b: &ColumnBounds,
    w: &[f64],
    u: &[f64],
    base: &[f64; MAX_JOINTS],
) -> ([f64; MAX_JOINTS], [f64; MAX_JOINTS]) {
    let n = b.n;
    let rev = &b.revolute;
    // ‖t_i‖; P_i = Σ_{l<i, revolute} u_l; T_i = Σ_{l>i} ‖lin_l‖ u_l.
    let col: [f64; MAX_JOINTS] = std::array::from_fn(|i| if i < n { b.col(i) } else { 0.0 });
    let mut prefix = [0.0; MAX_JOINTS];
    for k in 1..n {
        prefix[k] = prefix[k - 1] + if rev[k - 1] { u[k - 1] } else { 0.0 };
    }
    let mut tail = [0.0; MAX_JOINTS];
    for i in (0..n.saturating_sub(1)).rev() {
        tail[i] = tail[i + 1] + b.lin[i + 1] * u[i + 1];
    }
    // F_i = Σ_l ‖∂t_i/∂θ_l‖ u_l and FL_i likewise for lin_i, from the closed forms summed over l:
    // revolute l < i gives ‖lin_i‖ (with the rotational row a_l × a_i when i is revolute),
    // l = i gives ‖lin_i‖ and l > i gives ‖lin_l‖ (both only for revolute i).
    let mut f = [0.0; MAX_JOINTS];
    let mut f_lin = [0.0; MAX_JOINTS];
    for i in 0..n {
        let own = if rev[i] { u[i] * b.lin[i] + tail[i] } else { 0.0 };
        f_lin[i] = b.lin[i] * prefix[i] + own;
        f[i] = if rev[i] { col[i] } else { b.lin[i] } * prefix[i] + own;
    }
    let (mut s, mut j) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
    for k in 0..n {
        let mut cs = base[k];
        let mut g2 = 0.0;
        for i in 0..n {
            // ‖∂lin_i/∂θ_k‖ moves by `lin` over the box; the rotational row a_k × a_i exists
            // for revolute k < i; `first` is ‖∂t_i/∂θ_k‖ (ColumnBounds::first_lin, first_ang).
            let ang = k < i && rev[k] && rev[i];
            let (lin, first) = if k <= i {
                if rev[k] {
                    (b.lin[i] * prefix[k] + f_lin[i], if ang { col[i] } else { b.lin[i] })
                } else {
                    (0.0, 0.0)
                }
            } else if rev[i] {
                (b.lin[k] * prefix[i] + f_lin[k], b.lin[k])
            } else {
                (0.0, 0.0)
            };
            let g = if ang { lin + b.l * (prefix[k] + prefix[i]) } else { lin };
            cs += 2.0 * w[i] * (col[i] * g + first * f[i]);
            g2 += g * g;
        }
        s[k] = cs;
        j[k] = g2.sqrt();
    }
    (s, j)
}

/// What the bounds between two samples of a trajectory need from the joint box around one end
/// that contains the segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentBox {
    /// Lipschitz constants valid over the box.
    pub lipschitz: Lipschitz,
    /// An upper bound on ‖d²S(θ(t))/dt²‖₂ along the segment (m/N per s²).
    pub curvature: f64,
}

/// The [`SegmentBox`] of the box |θ_k − θ_c,k| ≤ h_k around a sample θ_c (`d_centre` its
/// [`joint_to_tip_m`]) for a segment along which |θ̇_k| ≤ v_k and |θ̈_k| ≤ a_k.
///
/// The constants are [`lipschitz_over_box`]'s with the exact data `centre`, or without it the
/// first-order ones from the box's reach alone (cheaper; both at most the global constants).
/// The curvature: d²S/dt² = Σ_kl ∂²S/∂θ_k∂θ_l θ̇_k θ̇_l + Σ_k ∂S/∂θ_k θ̈_k, so
/// ‖S̈‖ ≤ Σ_k v_k Σ_l M_kl v_l + Σ_k c_k a_k with the box's second-partial bounds M_kl.
#[allow(clippy::too_many_arguments)]
pub fn segment_box(
    chain: &Chain,
    task: &TaskSpace,
    w: &[f64],
    d_centre: &[f64; MAX_JOINTS],
    centre: Option<&CentreData>,
    h: &[f64],
    v: &[f64],
    a: &[f64],
) -> SegmentBox {
    let b = ColumnBounds::new(chain, task, local_reach_bounds(chain, d_centre, h));
    let lipschitz = match centre {
        Some(c) => lipschitz_with(&b, w, c, h),
        None => b.lipschitz(w),
    };
    let (rows, _) = second_partial_sums(&b, w, v, &[0.0; MAX_JOINTS]);
    let curvature = (0..b.n).map(|k| v[k] * rows[k] + lipschitz.s[k] * a[k]).sum();
    SegmentBox { lipschitz, curvature }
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

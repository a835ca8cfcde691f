//! The guaranteed certificate over a trajectory: a certified lower bound on inf σmin(S(θ(t))),
//! not only a sample minimum, by Weyl's inequality and adaptive refinement.
//!
//! Between two samples t_a < t_b the joints move at most |Δθ_k| ≤ v_k (t − t_a), where v_k is
//! a rigorous bound on |θ̇_k| over the segment ([`BoundedPath::velocity_bound`]), so the segment
//! stays in the joint boxes of half-widths v_k (t_b − t_a) around θ(t_a) and around θ(t_b). With
//! Lipschitz constants c_k valid over those boxes ([`super::bounds::lipschitz_over_box`], the
//! smaller of the two), D = Σ_k c_k v_k (t_b − t_a) bounds the change of S from either end, so on
//! the segment
//!
//! σmin(S(t)) ≥ max(σ_a − D·u, σ_b − D·(1−u)) ≥ (σ_a + σ_b − D)/2   (u = (t−t_a)/(t_b−t_a)).
//!
//! A second-order bound from a rigorous bound on ‖d²S/dt²‖ (with the path's acceleration
//! bounds) closes the gap as (t_b − t_a)² instead ([`segment_bounds`]); each segment takes the
//! better of the two.
//!
//! Segments whose bound keeps the global bound more than the tolerance below the best sample
//! are bisected until the gap closes or the sample budget is spent (then the bound still holds;
//! only its tightness is reported as not reached). The same argument bounds sup σmax(S) from
//! above, σmin(J) from below, and the structured gain ‖S⁻¹N‖ from above (see
//! [`structured_upper`]). Floating-point rounding of the eigenvalue closed forms is covered by
//! subtracting 64·ε·σmax(S) from every lower bound.
//!
//! The same boxes, widened by ρ, give guaranteed joint-space radii around the path
//! ([`PathCertificate::radius_rad`]): the singular margin and the eq. (19) radius.

use super::bounds::{CentreData, Lipschitz, centre_data, joint_to_tip_m, lipschitz, lipschitz_over_box, segment_box};
use super::metrics::{PointMetrics, SensitivityProblem, evaluate_each};
use crate::kinematics::{Jacobian, jacobian};
use crate::model::{Chain, MAX_JOINTS};
use crate::trajectory::BoundedPath;
use rayon::prelude::*;

/// Settings of the adaptive refinement; defaults in [`crate::settings`] (`CERTIFY_*`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CertifySettings {
    /// Relative gap between the best sample and the certified bound at which refinement stops.
    pub tolerance: f64,
    /// Sample budget.
    pub max_samples: usize,
    /// Uniform samples before refinement, in addition to the path's knots.
    pub initial_samples: usize,
}

impl Default for CertifySettings {
    fn default() -> Self {
        use crate::settings::{CERTIFY_INITIAL_SAMPLES, CERTIFY_MAX_SAMPLES, CERTIFY_TOLERANCE};
        Self {
            tolerance: CERTIFY_TOLERANCE,
            max_samples: CERTIFY_MAX_SAMPLES,
            initial_samples: CERTIFY_INITIAL_SAMPLES,
        }
    }
}

/// One sample of the trajectory.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Sample {
    /// Time (s).
    pub t_s: f64,
    /// Metrics at θ(t).
    pub m: PointMetrics,
    /// Exact data at θ(t) for the Lipschitz constants over boxes around it, where they were
    /// needed ([`centre_of`] computes it otherwise): the ends of segments that use the local
    /// constants.
    #[serde(skip)]
    pub centre: Option<CentreData>,
    /// Distances from each joint origin to the tip point at θ(t) (m): the reach of the boxes
    /// around it ([`super::bounds::local_reach_bounds`]).
    #[serde(skip)]
    pub joint_to_tip_m: [f64; MAX_JOINTS],
}

/// Certified bounds over one segment between consecutive samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentBounds {
    /// Whether the centred constants of the segment's boxes were used (else the first-order
    /// ones of the reach of the box around its first sample, which need no exact data).
    pub local: bool,
    /// Lower bound of σmin(S) on the segment (m/N; may be negative: no information).
    pub lb_sigma_min_s: f64,
    /// Upper bound of σmax(S) on the segment (m/N).
    pub ub_sigma_max_s: f64,
    /// Upper bound of ‖S⁻¹N‖ on the segment (N/m; ∞ when S may be singular there).
    pub ub_structured: f64,
    /// Lower bound of σmin(J) on the segment (m/rad).
    pub lb_sigma_min_j: f64,
    /// Half-widths v_k (t_b − t_a) of the joint boxes around either end that contain the
    /// segment (rad, or m for prismatic joints).
    pub swept_h: [f64; MAX_JOINTS],
}

/// What the refinement reached.
#[derive(Debug, Clone, PartialEq)]
pub struct PathCertificate {
    /// Samples in time order.
    pub samples: Vec<Sample>,
    /// Bounds on each segment between samples k and k+1.
    pub segments: Vec<SegmentBounds>,
    /// Global Lipschitz constants (each segment uses tighter ones valid over its own boxes).
    pub lipschitz: Lipschitz,
    /// Whether the gaps closed within the tolerance before the budget ran out.
    pub converged: bool,
    /// Refinement rounds.
    pub rounds: usize,
}

/// Index and value of the smallest (or largest) element, first index on ties.
fn arg_by(v: impl Iterator<Item = f64>, better: impl Fn(f64, f64) -> bool) -> (usize, f64) {
    let mut best = (0, f64::NAN);
    for (i, x) in v.enumerate() {
        if i == 0 || better(x, best.1) {
            best = (i, x);
        }
    }
    best
}

impl PathCertificate {
    /// Index and value of the sample with the smallest σmin(S).
    pub fn argmin_sigma_min_s(&self) -> (usize, f64) {
        arg_by(self.samples.iter().map(|s| s.m.sigma_min_s), |a, b| a < b)
    }

    /// Certified lower bound of inf σmin(S) over the path (m/N), ≥ 0.
    pub fn lower_bound_sigma_min_s(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| s.lb_sigma_min_s)
            .fold(f64::INFINITY, f64::min)
            .max(0.0)
    }

    /// Largest sampled σmax(S) and its index.
    pub fn argmax_sigma_max_s(&self) -> (usize, f64) {
        arg_by(self.samples.iter().map(|s| s.m.sigma_max_s), |a, b| a > b)
    }

    /// Certified upper bound of sup σmax(S) (m/N).
    pub fn upper_bound_sigma_max_s(&self) -> f64 {
        self.segments.iter().map(|s| s.ub_sigma_max_s).fold(0.0, f64::max)
    }

    /// Largest sampled structured gain ‖S⁻¹N‖ and its index.
    pub fn argmax_structured(&self) -> (usize, f64) {
        arg_by(self.samples.iter().map(|s| s.m.structured_gain_n_per_m), |a, b| a > b)
    }

    /// Certified upper bound of sup ‖S⁻¹N‖ (N/m); ∞ when not bounded.
    pub fn upper_bound_structured(&self) -> f64 {
        self.segments.iter().map(|s| s.ub_structured).fold(0.0, f64::max)
    }

    /// Smallest sampled σmin(J) and its index.
    pub fn argmin_sigma_min_j(&self) -> (usize, f64) {
        arg_by(self.samples.iter().map(|s| s.m.sigma_min_j), |a, b| a < b)
    }

    /// Certified lower bound of σmin(J) over the path (m/rad), ≥ 0.
    pub fn lower_bound_sigma_min_j(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| s.lb_sigma_min_j)
            .fold(f64::INFINITY, f64::min)
            .max(0.0)
    }

    /// Smallest sampled manipulability and its index.
    pub fn argmin_manipulability(&self) -> (usize, f64) {
        arg_by(self.samples.iter().map(|s| s.m.manipulability), |a, b| a < b)
    }

    /// Guaranteed joint-space radius (rad, ℓ∞ norm; m for prismatic joints) of the tube around
    /// the path inside which `protected` stays positive: every θ with ‖θ − θ(t)‖∞ < ρ for some t
    /// has σmin(J(θ)) > 0 (the singular margin) or σmin(S(θ)) > H0 (eq. 19 still certifies H0).
    ///
    /// On segment a–b with certified lower bound L and velocity bounds v, the tube of radius ρ
    /// lies in the box of half-widths v_k (t_b − t_a) + ρ around either end, where the quantity
    /// drops by at most C(ρ)·ρ, C the ℓ∞ Lipschitz constant over that box; ρ is valid for the
    /// segment when C(ρ)·ρ ≤ L ([`Tube`]). The tube's radius is the smallest segment radius.
    /// Segments are visited from the smallest L up; a segment is skipped when the radius found
    /// so far is already valid for it (L / C_global bounds its radius from below for free, one
    /// constant at the current radius decides the rest), so most segments cost at most one
    /// constant.
    pub fn radius_rad(
        &self,
        chain: &Chain,
        prob: &SensitivityProblem,
        path: &dyn BoundedPath,
        protected: Protected,
    ) -> f64 {
        let n = chain.dof();
        if self.segments.is_empty() {
            return 0.0;
        }
        let lower = |i: usize| protected.lower(&self.segments[i]);
        let mut order: Vec<usize> = (0..self.segments.len()).collect();
        order.sort_by(|&x, &y| lower(x).total_cmp(&lower(y)).then(x.cmp(&y)));
        if lower(order[0]) <= 0.0 || lower(order[0]).is_nan() {
            return 0.0;
        }
        let global = protected.constant(&self.lipschitz);
        let mut centres: Vec<Option<CentreData>> = self.samples.iter().map(|s| s.centre).collect();
        let mut centre = |i: usize| *centres[i].get_or_insert_with(|| centre_of(chain, prob, path, &self.samples[i]));
        let mut best = f64::INFINITY;
        for i in order {
            // Valid radius of segment i from the global constant; L only grows from here on.
            if lower(i) >= best * global {
                break;
            }
            let ends = [centre(i), centre(i + 1)];
            let tube = Tube {
                chain,
                prob,
                centres: [&ends[0], &ends[1]],
                swept_h: &self.segments[i].swept_h[..n],
                lower: lower(i),
                protected,
            };
            if !(best.is_finite() && tube.holds(best)) {
                best = best.min(tube.radius());
            }
        }
        best
    }

    /// Relative gap between the sample minimum and the certified bound of σmin(S).
    pub fn gap_relative(&self) -> f64 {
        let (_, best) = self.argmin_sigma_min_s();
        if best > 0.0 {
            (best - self.lower_bound_sigma_min_s()) / best
        } else {
            0.0
        }
    }
}

/// Relative width of the bracket at which [`Tube::radius`] stops.
const RADIUS_RELATIVE_TOLERANCE: f64 = 1e-3;

/// Most constants [`Tube::radius`] evaluates.
const RADIUS_MAX_ITERATIONS: usize = 16;

/// The boxes of half-widths `swept_h` + ρ around the configurations of `centres` (each covers
/// the set whose protected margin has the certified lower bound `lower`), as functions of ρ.
pub struct Tube<'a> {
    /// The chain.
    pub chain: &'a Chain,
    /// The sensitivity problem (task and compliances).
    pub prob: &'a SensitivityProblem,
    /// Exact data at the box centres.
    pub centres: [&'a CentreData; 2],
    /// Half-widths of the boxes at ρ = 0 (rad, or m for prismatic joints).
    pub swept_h: &'a [f64],
    /// Certified lower bound of the protected margin on the swept set.
    pub lower: f64,
    /// The protected quantity.
    pub protected: Protected,
}

impl Tube<'_> {
    /// C(ρ): the ℓ∞ Lipschitz constant of the protected quantity over either box widened by ρ
    /// (the smaller: each box covers the tube); nondecreasing in ρ.
    fn constant(&self, rho: f64) -> f64 {
        self.ends()
            .map(|d| self.constant_around(d, rho))
            .fold(f64::INFINITY, f64::min)
    }

    /// The distinct box centres.
    fn ends(&self) -> impl Iterator<Item = &CentreData> {
        let same = std::ptr::eq(self.centres[0], self.centres[1]);
        self.centres.iter().copied().take(if same { 1 } else { 2 })
    }

    /// The constant over the box around one centre, widened by ρ.
    fn constant_around(&self, centre: &CentreData, rho: f64) -> f64 {
        let mut h = [0.0; MAX_JOINTS];
        let n = self.swept_h.len();
        for k in 0..n {
            h[k] = self.swept_h[k] + rho;
        }
        let l = lipschitz_over_box(self.chain, &self.prob.task, &self.prob.compliance, centre, &h[..n]);
        self.protected.constant(&l)
    }

    /// Whether ρ is a valid radius: C(ρ)·ρ ≤ L, so within ρ of the swept set the margin stays
    /// ≥ 0 (and so does every smaller ρ, C being nondecreasing). One box whose constant
    /// suffices decides it.
    pub fn holds(&self, rho: f64) -> bool {
        self.lower > 0.0 && self.ends().any(|d| self.constant_around(d, rho) * rho <= self.lower)
    }

    /// The largest valid radius, to [`RADIUS_RELATIVE_TOLERANCE`] from below.
    ///
    /// The alternating fixed-point iteration u₀ = L/C(0), l_m = L/C(u_{m−1}), u_m = L/C(l_m)
    /// brackets it: each l_m is valid (l_m ≤ u_{m−1}, so C(l_m)·l_m ≤ C(u_{m−1})·l_m = L), no
    /// ρ > u_m is (C(ρ) ≥ C(l_m)), the l_m increase and the u_m decrease. It converges
    /// geometrically with ratio ρC′(ρ)/C(ρ) at the fixed point, in a few constants where C
    /// grows slowly. ∞ when the quantity cannot change (all constants zero); 0 when `lower` ≤ 0
    /// or a constant is NaN (no information: claim nothing).
    pub fn radius(&self) -> f64 {
        if self.lower.is_nan() || self.lower <= 0.0 {
            return 0.0;
        }
        let at_zero = self.constant(0.0);
        if at_zero.is_nan() {
            return 0.0;
        }
        if at_zero <= 0.0 {
            return f64::INFINITY;
        }
        let mut hi = self.lower / at_zero;
        let mut lo = 0.0_f64;
        for _ in 0..RADIUS_MAX_ITERATIONS {
            let c = self.constant(hi);
            if c.is_nan() {
                break;
            }
            // Less an ulp's rounding of the quotient, so that C(lo)·lo ≤ L holds in floating point.
            lo = lo.max(self.lower / c * (1.0 - 4.0 * f64::EPSILON));
            if hi - lo <= RADIUS_RELATIVE_TOLERANCE * lo {
                break;
            }
            let c = self.constant(lo);
            if c.is_nan() {
                break;
            }
            hi = hi.min(self.lower / c);
            if hi - lo <= RADIUS_RELATIVE_TOLERANCE * lo {
                break;
            }
        }
        lo
    }
}

/// The quantity a joint-space radius keeps positive ([`PathCertificate::radius_rad`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Protected {
    /// σmin(J) > 0: no kinematic singularity (the singular margin).
    SigmaMinJ,
    /// σmin(S) > H0: eq. (19) still certifies H0 (m/N).
    SigmaMinS {
        /// The compensator gain H0 (m/N).
        h0_m_per_n: f64,
    },
}

/// The local joint-space radius around one sample of `path`: the [`Tube`] of its configuration
/// alone.
pub fn sample_radius_rad(
    chain: &Chain,
    prob: &SensitivityProblem,
    path: &dyn BoundedPath,
    s: &Sample,
    protected: Protected,
) -> f64 {
    let lower = match protected {
        Protected::SigmaMinJ => s.m.sigma_min_j,
        Protected::SigmaMinS { h0_m_per_n } => s.m.sigma_min_s - h0_m_per_n - rounding(s.m.sigma_max_s),
    };
    let h = [0.0; MAX_JOINTS];
    let centre = centre_of(chain, prob, path, s);
    Tube {
        chain,
        prob,
        centres: [&centre, &centre],
        swept_h: &h[..chain.dof()],
        lower,
        protected,
    }
    .radius()
}

impl Protected {
    /// The certified lower bound of the protected margin on a segment.
    fn lower(&self, s: &SegmentBounds) -> f64 {
        match self {
            Protected::SigmaMinJ => s.lb_sigma_min_j,
            Protected::SigmaMinS { h0_m_per_n } => s.lb_sigma_min_s - h0_m_per_n,
        }
    }

    /// The ℓ∞ Lipschitz constant of the protected quantity.
    fn constant(&self, l: &Lipschitz) -> f64 {
        match self {
            Protected::SigmaMinJ => l.j_inf_norm(),
            Protected::SigmaMinS { .. } => l.s_inf_norm(),
        }
    }
}

/// Rounding allowance of the eigenvalue closed forms: 64 ε ‖S‖.
fn rounding(sigma_max: f64) -> f64 {
    64.0 * f64::EPSILON * sigma_max.abs()
}

/// Upper bound of ‖S(t)⁻¹N‖ on a segment, from the end values g_a, g_b, the change bound D and
/// a lower bound `lb` of σmin(S) on the segment: ‖S(t)⁻¹N − S_a⁻¹N‖ ≤ ‖S(t)⁻¹‖·‖S_a − S(t)‖·g_a
/// ≤ g_a·D·u/lb, and likewise from t_b; the bound is the larger value where the two meet.
pub fn structured_upper(g_a: f64, g_b: f64, d: f64, lb: f64) -> f64 {
    if lb <= 0.0 || !g_a.is_finite() || !g_b.is_finite() {
        return f64::INFINITY;
    }
    let x = if g_a + g_b > 0.0 {
        ((lb * (g_b - g_a) + g_b * d) / (g_a + g_b)).clamp(0.0, d)
    } else {
        0.0
    };
    (g_a * (1.0 + x / lb)).max(g_a).max(g_b)
}

/// Certified bounds on one segment between samples `a` and `b`, from the joint boxes of
/// half-widths h_k = v_k (t_b − t_a) around either end (v_k, a_k the path's velocity and
/// acceleration bounds over the segment), each of which contains the segment: with the
/// first-order constants of the reach of the box around `a`, or `local`ly with the centred
/// constants of both boxes (tighter, and dearer: they need the exact data at both ends).
///
/// Each bound is the better of two. First order: D = Σ_k c_k h_k bounds ‖ΔS‖ from either end
/// (the module's argument). Second order: with M ≥ sup ‖S̈‖ on the segment
/// ([`super::bounds::segment_box`]) and e = ½ M Δt², Taylor's theorem gives
/// S(t_a + τ) = S_a + Ṡ_a τ + R, ‖R‖ ≤ ½ M τ² ≤ e; λmin of the affine part is concave in τ,
/// so it is at least its value at τ = 0 (σ_a) or at τ = Δt, where the affine part is S_b − R(Δt)
/// (≥ σ_b − e). Hence σmin(S) ≥ min(σ_a, σ_b − e) − e on the segment, and likewise from b.
/// The same argument bounds σmax(S) (convex) from above, and ‖S⁻¹N‖ (convex along the affine
/// part of X = S⁻¹N) with ‖Ẍ‖ ≤ g (M + 2 C²/σ)/σ, from X'' = −S⁻¹(S̈X + 2ṠX'),
/// C = Σ_k c_k v_k ≥ ‖Ṡ‖, g and σ the first-order bounds. The gap is O(Δt²) where the first
/// order's is O(Δt).
pub fn segment_bounds(
    chain: &Chain,
    prob: &SensitivityProblem,
    path: &dyn BoundedPath,
    local: bool,
    a: &Sample,
    b: &Sample,
) -> SegmentBounds {
    let n = path.dof();
    let dt = b.t_s - a.t_s;
    let (mut v, mut acc, mut h) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
    path.velocity_bound(a.t_s, b.t_s, &mut v[..n]);
    path.acceleration_bound(a.t_s, b.t_s, &mut acc[..n]);
    for k in 0..n {
        h[k] = v[k] * dt;
    }
    let over_box = |s: &Sample| {
        let centre = local.then(|| centre_of(chain, prob, path, s));
        let (task, w) = (&prob.task, &prob.compliance);
        segment_box(
            chain,
            task,
            w,
            &s.joint_to_tip_m,
            centre.as_ref(),
            &h[..n],
            &v[..n],
            &acc[..n],
        )
    };
    // Without the exact data, the box around a alone: the segment's first, cheap bound.
    let box_a = over_box(a);
    let box_b = if local { over_box(b) } else { box_a };
    let (la, lb) = (&box_a.lipschitz, &box_b.lipschitz);
    let (mut ds, mut dj, mut ds_dt) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let c = la.s[k].min(lb.s[k]);
        ds += c * h[k];
        ds_dt += c * v[k];
        dj += la.j[k].min(lb.j[k]) * h[k];
    }
    let curvature = box_a.curvature.min(box_b.curvature);
    // The remainder ½ M Δt², with an allowance for the rounding of M.
    let e = 0.5 * curvature * dt * dt * (1.0 + 64.0 * f64::EPSILON);
    let (ma, mb) = (&a.m, &b.m);
    let eps = rounding(ma.sigma_max_s.max(mb.sigma_max_s));
    let first_lb = (0.5 * (ma.sigma_min_s + mb.sigma_min_s - ds))
        .min(ma.sigma_min_s)
        .min(mb.sigma_min_s);
    let lb = first_lb.max(second_order_lower(ma.sigma_min_s, mb.sigma_min_s, e)) - eps;
    let first_ub = (0.5 * (ma.sigma_max_s + mb.sigma_max_s + ds))
        .max(ma.sigma_max_s)
        .max(mb.sigma_max_s);
    let ub = first_ub.min(-second_order_lower(-ma.sigma_max_s, -mb.sigma_max_s, e)) + eps;
    let (ga, gb) = (ma.structured_gain_n_per_m, mb.structured_gain_n_per_m);
    let mut g = structured_upper(ga, gb, ds, lb);
    if lb > 0.0 && ga.is_finite() && gb.is_finite() {
        let sup_x = g.min(1.0 / lb);
        let e_x = 0.5 * sup_x * (curvature + 2.0 * ds_dt * ds_dt / lb) / lb * dt * dt * (1.0 + 64.0 * f64::EPSILON);
        g = g.min(-second_order_lower(-ga, -gb, e_x));
    }
    if g.is_finite() {
        // Cholesky-solve rounding, relative κ ε with κ ≤ ub/lb.
        g *= 1.0 + 64.0 * f64::EPSILON * (ub / lb);
    }
    if lb > 0.0 {
        // ‖S⁻¹N‖ ≤ ‖S⁻¹‖ ≤ 1/lb: never above eq. (19)'s bound (the division's rounding is
        // within lb's own allowance, 64 ε σmax ≥ 64 ε lb).
        g = g.min(1.0 / lb);
    }
    let lbj = (0.5 * (ma.sigma_min_j + mb.sigma_min_j - dj))
        .min(ma.sigma_min_j)
        .min(mb.sigma_min_j);
    SegmentBounds {
        local,
        lb_sigma_min_s: lb,
        ub_sigma_max_s: ub,
        ub_structured: g,
        lb_sigma_min_j: lbj,
        swept_h: h,
    }
}

/// The second-order lower bound max(min(x_a, x_b − e), min(x_b, x_a − e)) − e of a concave
/// function's values along a segment (see [`segment_bounds`]); an upper bound of a convex one
/// is −second_order_lower(−x_a, −x_b, e).
fn second_order_lower(x_a: f64, x_b: f64, e: f64) -> f64 {
    x_a.min(x_b - e).max(x_b.min(x_a - e)) - e
}

/// Evaluates the metrics at times `ts` in parallel (order preserved; deterministic), with the
/// centre data when `centres`.
pub fn sample_path(
    chain: &Chain,
    prob: &SensitivityProblem,
    path: &dyn BoundedPath,
    ts: &[f64],
    centres: bool,
) -> Vec<Sample> {
    evaluate_each(
        chain,
        prob,
        ts.len(),
        |k, q| path.position(ts[k], q),
        |jac, m| {
            let centre = centres.then(|| centre_data(&prob.task, &prob.compliance, jac));
            (m, centre, joint_to_tip_m(jac))
        },
    )
    .into_iter()
    .zip(ts)
    .map(|((m, centre, joint_to_tip_m), &t_s)| Sample {
        t_s,
        m,
        centre,
        joint_to_tip_m,
    })
    .collect()
}

/// Samples at times `ts`, configuration `k` written into `q` by `config(k, q)` (parallel, in
/// order), without centre data.
pub fn samples_at(
    chain: &Chain,
    prob: &SensitivityProblem,
    ts: &[f64],
    config: impl Fn(usize, &mut [f64]) + Sync,
) -> Vec<Sample> {
    evaluate_each(chain, prob, ts.len(), config, |jac, m| (m, joint_to_tip_m(jac)))
        .into_iter()
        .zip(ts)
        .map(|((m, joint_to_tip_m), &t_s)| Sample {
            t_s,
            m,
            centre: None,
            joint_to_tip_m,
        })
        .collect()
}

/// The centre data of sample `s` of `path`: stored, or computed at θ(t_s).
pub fn centre_of(chain: &Chain, prob: &SensitivityProblem, path: &dyn BoundedPath, s: &Sample) -> CentreData {
    s.centre.unwrap_or_else(|| {
        let mut q = [0.0; MAX_JOINTS];
        let n = chain.dof();
        path.position(s.t_s, &mut q[..n]);
        let mut jac = Jacobian::default();
        jacobian(chain, &q[..n], &mut jac);
        centre_data(&prob.task, &prob.compliance, &jac)
    })
}

/// Stores the centre data of the samples `idx` (in parallel) where it is missing.
fn fill_centres(
    chain: &Chain,
    prob: &SensitivityProblem,
    path: &dyn BoundedPath,
    samples: &mut [Sample],
    idx: impl Iterator<Item = usize>,
) {
    let mut missing: Vec<usize> = idx.filter(|&i| samples[i].centre.is_none()).collect();
    missing.dedup();
    let data: Vec<CentreData> = missing
        .par_iter()
        .map(|&i| centre_of(chain, prob, path, &samples[i]))
        .collect();
    for (i, c) in missing.into_iter().zip(data) {
        samples[i].centre = Some(c);
    }
}

/// Runs the adaptive certificate over a path. `structured` enables refinement for the
/// structured bound (when compensator directions are given).
pub fn certify_path(
    chain: &Chain,
    prob: &SensitivityProblem,
    path: &dyn BoundedPath,
    settings: &CertifySettings,
) -> PathCertificate {
    let lip = lipschitz(chain, &prob.task, &prob.compliance);
    let (t0, t1) = (path.t_start_s(), path.t_end_s());
    let mut ts: Vec<f64> = path.knots_s().to_vec();
    let n0 = settings.initial_samples.max(1);
    ts.extend((0..=n0).map(|i| t0 + (t1 - t0) * (i as f64) / (n0 as f64)));
    ts.sort_by(f64::total_cmp);
    ts.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * (t1 - t0).abs().max(1e-300));
    // Centre data only where a segment gets the local constants (see `fill_centres`).
    let mut samples = sample_path(chain, prob, path, &ts, false);
    let mut segments: Vec<SegmentBounds> = samples
        .par_windows(2)
        .map(|w| segment_bounds(chain, prob, path, false, &w[0], &w[1]))
        .collect();
    let structured = !prob.directions.is_empty();
    let tol = settings.tolerance;
    let min_dt = 1e-12 * (t1 - t0).abs().max(1e-300);
    let mut rounds = 0;
    let converged = loop {
        rounds += 1;
        let best_lo = samples.iter().map(|s| s.m.sigma_min_s).fold(f64::INFINITY, f64::min);
        let best_hi = samples.iter().map(|s| s.m.sigma_max_s).fold(0.0, f64::max);
        let best_g = samples.iter().map(|s| s.m.structured_gain_n_per_m).fold(0.0, f64::max);
        let need = |seg: &SegmentBounds| {
            (best_lo > 0.0 && seg.lb_sigma_min_s < (1.0 - tol) * best_lo)
                || seg.ub_sigma_max_s > (1.0 + tol) * best_hi
                || (structured && best_g.is_finite() && seg.ub_structured > (1.0 + tol) * best_g)
        };
        // A flagged segment first gets the local constants; only then is it split.
        let tighten: Vec<usize> = (0..segments.len())
            .filter(|&i| !segments[i].local && need(&segments[i]))
            .collect();
        if !tighten.is_empty() {
            fill_centres(
                chain,
                prob,
                path,
                &mut samples,
                tighten.iter().flat_map(|&i| [i, i + 1]),
            );
            let tightened: Vec<SegmentBounds> = tighten
                .par_iter()
                .map(|&i| segment_bounds(chain, prob, path, true, &samples[i], &samples[i + 1]))
                .collect();
            for (i, s) in tighten.into_iter().zip(tightened) {
                segments[i] = s;
            }
            continue;
        }
        let split: Vec<usize> = (0..segments.len())
            .filter(|&i| need(&segments[i]) && samples[i + 1].t_s - samples[i].t_s > min_dt)
            .collect();
        if split.is_empty() {
            // Converged unless a flagged segment could not be split further.
            break segments.iter().all(|s| !need(s));
        }
        if samples.len() + split.len() > settings.max_samples {
            break false;
        }
        let mids: Vec<f64> = split
            .iter()
            .map(|&i| 0.5 * (samples[i].t_s + samples[i + 1].t_s))
            .collect();
        let new = sample_path(chain, prob, path, &mids, true);
        // Merge: sample i, then (if split) its midpoint.
        let mut merged = Vec::with_capacity(samples.len() + new.len());
        let mut is_new = Vec::with_capacity(samples.len() + new.len());
        let mut it = split.iter().zip(new).peekable();
        for (i, s) in samples.iter().enumerate() {
            merged.push(*s);
            is_new.push(false);
            if let Some(&(&k, m)) = it.peek()
                && k == i
            {
                merged.push(m);
                is_new.push(true);
                it.next();
            }
        }
        // Recompute bounds of segments touching a new sample (local constants, so their old
        // ends need centre data too); keep the others.
        let touches_new = |i: usize| (i > 0 && is_new[i - 1]) || is_new.get(i + 1).copied().unwrap_or(false);
        fill_centres(
            chain,
            prob,
            path,
            &mut merged,
            (0..is_new.len()).filter(|&i| touches_new(i)),
        );
        let mut old = segments.into_iter();
        let mut jobs: Vec<Option<SegmentBounds>> = Vec::with_capacity(merged.len() - 1);
        for i in 0..merged.len() - 1 {
            if is_new[i] || is_new[i + 1] {
                if !is_new[i] {
                    old.next(); // the old segment i..i+1 was split
                }
                jobs.push(None);
            } else {
                jobs.push(old.next());
            }
        }
        segments = jobs
            .into_par_iter()
            .enumerate()
            .map(|(i, s)| s.unwrap_or_else(|| segment_bounds(chain, prob, path, true, &merged[i], &merged[i + 1])))
            .collect();
        samples = merged;
    };
    PathCertificate {
        samples,
        segments,
        lipschitz: lip,
        converged,
        rounds,
    }
}

//! The guaranteed certificate over a trajectory: a certified lower bound on inf σmin(S(θ(t))),
//! not only a sample minimum, by Weyl's inequality and adaptive refinement.
//!
//! Between two samples t_a < t_b the joints move at most |Δθ_k| ≤ v_k (t − t_a), where v_k is
//! a rigorous bound on |θ̇_k| over the segment ([`BoundedPath::velocity_bound`]). With the
//! Lipschitz constants c_k of [`super::bounds`], D = Σ_k c_k v_k (t_b − t_a) bounds the change
//! of S from either end, so on the segment
//!
//! σmin(S(t)) ≥ max(σ_a − D·u, σ_b − D·(1−u)) ≥ (σ_a + σ_b − D)/2   (u = (t−t_a)/(t_b−t_a)).
//!
//! Segments whose bound keeps the global bound more than the tolerance below the best sample
//! are bisected until the gap closes or the sample budget is spent (then the bound still holds;
//! only its tightness is reported as not reached). The same argument bounds sup σmax(S) from
//! above, σmin(J) from below, and the structured gain ‖S⁻¹N‖ from above (see
//! [`structured_upper`]). Floating-point rounding of the eigenvalue closed forms is covered by
//! subtracting 64·ε·σmax(S) from every lower bound.

use super::bounds::{Lipschitz, lipschitz};
use super::metrics::{PointMetrics, SensitivityProblem, metrics_at};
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
}

/// Certified bounds over one segment between consecutive samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentBounds {
    /// Lower bound of σmin(S) on the segment (m/N; may be negative: no information).
    pub lb_sigma_min_s: f64,
    /// Upper bound of σmax(S) on the segment (m/N).
    pub ub_sigma_max_s: f64,
    /// Upper bound of ‖S⁻¹N‖ on the segment (N/m; ∞ when S may be singular there).
    pub ub_structured: f64,
    /// Lower bound of σmin(J) on the segment (m/rad).
    pub lb_sigma_min_j: f64,
}

/// What the refinement reached.
#[derive(Debug, Clone, PartialEq)]
pub struct PathCertificate {
    /// Samples in time order.
    pub samples: Vec<Sample>,
    /// Bounds on each segment between samples k and k+1.
    pub segments: Vec<SegmentBounds>,
    /// Lipschitz constants used.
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

/// Certified bounds on one segment between samples `a` and `b`.
pub fn segment_bounds(path: &dyn BoundedPath, lip: &Lipschitz, a: &Sample, b: &Sample) -> SegmentBounds {
    let mut v = [0.0; MAX_JOINTS];
    let n = path.dof();
    path.velocity_bound(a.t_s, b.t_s, &mut v[..n]);
    let dt = b.t_s - a.t_s;
    let mut ds = 0.0;
    let mut dj = 0.0;
    for k in 0..n {
        ds += lip.s[k] * v[k] * dt;
        dj += lip.j[k] * v[k] * dt;
    }
    let (ma, mb) = (&a.m, &b.m);
    let eps = rounding(ma.sigma_max_s.max(mb.sigma_max_s));
    let lb = (0.5 * (ma.sigma_min_s + mb.sigma_min_s - ds))
        .min(ma.sigma_min_s)
        .min(mb.sigma_min_s)
        - eps;
    let ub = (0.5 * (ma.sigma_max_s + mb.sigma_max_s + ds))
        .max(ma.sigma_max_s)
        .max(mb.sigma_max_s)
        + eps;
    let mut g = structured_upper(ma.structured_gain_n_per_m, mb.structured_gain_n_per_m, ds, lb);
    if g.is_finite() {
        // Cholesky-solve rounding, relative κ ε with κ ≤ ub/lb.
        g *= 1.0 + 64.0 * f64::EPSILON * (ub / lb);
    }
    let lbj = (0.5 * (ma.sigma_min_j + mb.sigma_min_j - dj))
        .min(ma.sigma_min_j)
        .min(mb.sigma_min_j);
    SegmentBounds {
        lb_sigma_min_s: lb,
        ub_sigma_max_s: ub,
        ub_structured: g,
        lb_sigma_min_j: lbj,
    }
}

/// Evaluates the metrics at times `ts` in parallel (order preserved; deterministic).
pub fn sample_path(chain: &Chain, prob: &SensitivityProblem, path: &dyn BoundedPath, ts: &[f64]) -> Vec<Sample> {
    metrics_at(chain, prob, ts.len(), |k, q| path.position(ts[k], q))
        .into_iter()
        .zip(ts)
        .map(|(m, &t_s)| Sample { t_s, m })
        .collect()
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
    let mut samples = sample_path(chain, prob, path, &ts);
    let mut segments: Vec<SegmentBounds> = samples
        .par_windows(2)
        .map(|w| segment_bounds(path, &lip, &w[0], &w[1]))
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
        let new = sample_path(chain, prob, path, &mids);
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
        // Recompute bounds of segments touching a new sample; keep the others.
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
            .map(|(i, s)| s.unwrap_or_else(|| segment_bounds(path, &lip, &merged[i], &merged[i + 1])))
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

//! The automatic stable/unstable classifier of a contact run, and its metrics.
//!
//! A run is judged on its normal-force record sampled at the controller period, plus the
//! per-period maximum force and contact-loss counts taken at every integration step.
//!
//! **Windows.** The *impact transient* starts at the first contact (first integration step with
//! f_n > 0) and lasts `impact_transient_s` (default max(0.1 s, 4 τ_h): four compensator time
//! constants, after which the compensator's own transient has decayed to e⁻⁴ ≈ 2 %). The
//! *steady sliding window* is the part of the first commanded-contact interval (commanded tip
//! penetration δ_d(t) > 0, the interval that ends after the first contact) where δ_d is at least
//! `steady_penetration_fraction` (default ½) of its maximum over the interval, after the impact
//! transient, and ending at least `end_margin_s` before the commanded contact ends. The fraction
//! keeps the window away from the ends of a curved path, where the commanded force tends to zero
//! and the robot may leave the wall early (tracking lag, friction) without any instability.
//! Runs whose commanded path touches the wall several times are judged on that first interval.
//!
//! **Metrics.** Impact peak force (max f_n over the transient, at integration-step resolution);
//! mean normal force over the steady window; contact losses (in-contact → free transitions at
//! integration-step resolution) inside the steady window; the oscillation envelope: the force
//! minus a local quadratic least-squares fit over a sliding window of `detrend_window_s` (which
//! removes the slowly varying force profile of a curved path, including its curvature, while an
//! oscillation of period below the window stays in the residual), peak-to-peak in the first and last thirds of the
//! steady window, their ratio (growth ratio) and the implied exponential rate
//! ln(ratio) / (distance between the thirds' centres); divergence.
//!
//! **Rules, in order.** (1) non-finite state, joint error beyond `divergence_joint_error_rad`
//! or penetration beyond `divergence_penetration_m` → unstable (divergent); (2) no contact →
//! inconclusive; (3) steady window shorter than 9 samples → inconclusive; (4) more than
//! `max_contact_losses` contact losses in the steady window → unstable (contact loss);
//! (5) last-third peak-to-peak above `oscillation_floor_fraction` × mean force and growth ratio
//! ≥ `growth_ratio_threshold` → unstable (growing or sustained oscillation); (6) last-third
//! oscillation above the floor but shrinking → stable (decaying oscillation); (7) otherwise
//! stable (steady contact).

use crate::settings;
use serde::Serialize;

/// Thresholds of the classifier (see the module documentation for how each is used).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VerdictOptions {
    /// Impact transient length (s); `None` = max(0.1 s, 4 τ_h).
    pub impact_transient_s: Option<f64>,
    /// Margin before the end of commanded contact excluded from the steady window (s).
    pub end_margin_s: f64,
    /// The steady window keeps the samples where the commanded penetration is at least this
    /// fraction of its maximum over the contact interval.
    pub steady_penetration_fraction: f64,
    /// Width of the sliding local-linear detrending window (s).
    pub detrend_window_s: f64,
    /// Oscillation floor: peak-to-peak below this fraction of the mean steady force is noise.
    pub oscillation_floor_fraction: f64,
    /// Growth ratio (last/first third peak-to-peak) at or above which an oscillation is unstable.
    pub growth_ratio_threshold: f64,
    /// Largest number of contact losses in the steady window still judged stable.
    pub max_contact_losses: u32,
    /// Joint tracking error |θ − θ_d| beyond which the run has diverged (rad or m).
    pub divergence_joint_error_rad: f64,
    /// Wall penetration beyond which the run has diverged (m).
    pub divergence_penetration_m: f64,
}

impl Default for VerdictOptions {
    fn default() -> Self {
        Self {
            impact_transient_s: None,
            end_margin_s: settings::VERDICT_END_MARGIN_S,
            steady_penetration_fraction: settings::VERDICT_STEADY_PENETRATION_FRACTION,
            detrend_window_s: settings::VERDICT_DETREND_WINDOW_S,
            oscillation_floor_fraction: settings::VERDICT_OSCILLATION_FLOOR_FRACTION,
            growth_ratio_threshold: settings::VERDICT_GROWTH_RATIO_THRESHOLD,
            max_contact_losses: settings::VERDICT_MAX_CONTACT_LOSSES,
            divergence_joint_error_rad: settings::VERDICT_DIVERGENCE_JOINT_ERROR_RAD,
            divergence_penetration_m: settings::VERDICT_DIVERGENCE_PENETRATION_M,
        }
    }
}

impl VerdictOptions {
    /// The impact transient length for a compensator time constant τ_h (s).
    pub fn transient_s(&self, tau_h_s: f64) -> f64 {
        self.impact_transient_s.unwrap_or(
            (settings::VERDICT_IMPACT_TRANSIENT_TAU_H * tau_h_s).max(settings::VERDICT_MIN_IMPACT_TRANSIENT_S),
        )
    }
}

/// Outcome of the classifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunVerdict {
    /// The contact settled (or its oscillation decays).
    Stable,
    /// Divergence, contact loss after the transient, or a non-decaying oscillation.
    Unstable,
    /// Nothing to judge: no contact, or no steady window.
    Inconclusive,
}

/// Which rule decided the verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum VerdictReason {
    /// Steady contact, oscillation below the floor.
    SteadyContact,
    /// An oscillation above the floor that shrinks over the window.
    DecayingOscillation,
    /// Contact lost after the impact transient.
    ContactLoss,
    /// An oscillation above the floor that does not shrink.
    GrowingOscillation,
    /// Non-finite state, joint error or penetration beyond bounds, or a singular Jacobian/inertia.
    Divergent,
    /// The robot never touched the wall.
    NoContact,
    /// The steady window is empty or too short.
    NoSteadyWindow,
}

/// Metrics of one run (SI units; `None` where the window they need does not exist).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// Time of first contact (s).
    pub first_contact_s: Option<f64>,
    /// Peak normal force in the impact transient (N).
    pub impact_peak_force_n: Option<f64>,
    /// The steady sliding window [start, end] (s).
    pub steady_window_s: Option<[f64; 2]>,
    /// Mean normal force over the steady window (N).
    pub mean_steady_normal_force_n: Option<f64>,
    /// Contact losses inside the steady window.
    pub contact_losses_after_transient: u32,
    /// Peak-to-peak detrended force in the first third of the steady window (N).
    pub oscillation_pp_first_n: Option<f64>,
    /// Peak-to-peak detrended force in the last third of the steady window (N).
    pub oscillation_pp_last_n: Option<f64>,
    /// Last/first third peak-to-peak ratio.
    pub envelope_growth_ratio: Option<f64>,
    /// ln(growth ratio) / distance between the thirds' centres (1/s).
    pub envelope_growth_rate_per_s: Option<f64>,
    /// Largest joint tracking error |θ − θ_d| over the run (rad or m).
    pub max_joint_error_rad: f64,
    /// Largest wall penetration over the run (m).
    pub max_penetration_m: f64,
    /// Whether the run diverged (rule 1).
    pub diverged: bool,
}

/// The classifier's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VerdictReport {
    /// Stable, unstable or inconclusive.
    pub verdict: RunVerdict,
    /// The deciding rule.
    pub reason: VerdictReason,
    /// One sentence for reports.
    pub explanation: String,
    /// The metrics the rules used.
    pub metrics: Metrics,
}

/// What the classifier reads from a run. Slices are indexed by controller sample k (time
/// `t_s[k]`); per-period entries describe [t_k, t_{k+1}).
#[derive(Debug, Clone, Copy)]
pub struct ForceRecord<'a> {
    /// Sample times (s), increasing.
    pub t_s: &'a [f64],
    /// Normal force at the samples (N).
    pub normal_force_n: &'a [f64],
    /// Largest normal force over each period at integration-step resolution (N).
    pub normal_force_max_n: &'a [f64],
    /// Contact losses within each period at integration-step resolution.
    pub contact_losses: &'a [u32],
    /// Penetration of the commanded tip position at the samples (m).
    pub commanded_penetration_m: &'a [f64],
    /// First contact at integration-step resolution (s).
    pub first_contact_s: Option<f64>,
    /// Largest joint tracking error (rad or m).
    pub max_joint_error_rad: f64,
    /// Largest penetration (m).
    pub max_penetration_m: f64,
    /// A fault stopped the run (non-finite state, singular inertia or Jacobian).
    pub fault: Option<&'a str>,
}

/// Contact losses per period counted from sampled forces alone (a transition f_n > 0 → f_n = 0
/// between samples k and k+1 is charged to period k): for records without finer resolution.
pub fn contact_losses_from_samples(normal_force_n: &[f64]) -> Vec<u32> {
    let mut out = vec![0; normal_force_n.len()];
    for k in 0..normal_force_n.len().saturating_sub(1) {
        if normal_force_n[k] > 0.0 && normal_force_n[k + 1] <= 0.0 {
            out[k] = 1;
        }
    }
    out
}

/// Mean of `f` over samples with t in [w0, w1] (`None` if there are none).
pub fn mean_over(t_s: &[f64], f: &[f64], window_s: [f64; 2]) -> Option<f64> {
    let (mut s, mut c) = (0.0, 0usize);
    for (t, v) in t_s.iter().zip(f) {
        if *t >= window_s[0] && *t <= window_s[1] {
            s += v;
            c += 1;
        }
    }
    (c > 0).then(|| s / c as f64)
}

/// Force minus its local quadratic least-squares fit over the samples within ±w/2 of each
/// sample (a Savitzky–Golay-type smoother of order 2 on possibly uneven samples).
fn detrended(t: &[f64], f: &[f64], w: f64) -> Vec<f64> {
    let n = t.len();
    let mut out = vec![0.0; n];
    let (mut lo, mut hi) = (0usize, 0usize);
    for k in 0..n {
        while t[lo] < t[k] - 0.5 * w {
            lo += 1;
        }
        while hi < n && t[hi] <= t[k] + 0.5 * w {
            hi += 1;
        }
        // Normal equations of f ≈ a + b u + c u², u = (t − t_k)/w (scaled for conditioning).
        let mut g = nalgebra::Matrix3::<f64>::zeros();
        let mut r = nalgebra::Vector3::<f64>::zeros();
        for j in lo..hi {
            let u = (t[j] - t[k]) / w;
            let phi = nalgebra::Vector3::new(1.0, u, u * u);
            g += phi * phi.transpose();
            r += phi * f[j];
        }
        let fit = if hi - lo >= 3 {
            g.lu().solve(&r).map(|c| c[0])
        } else {
            None
        };
        out[k] = f[k] - fit.unwrap_or_else(|| f[lo..hi].iter().sum::<f64>() / (hi - lo) as f64);
    }
    out
}

fn peak_to_peak(v: &[f64]) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &x in v {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if v.is_empty() { 0.0 } else { hi - lo }
}

/// Classifies a run (rules in the module documentation). `transient_s` is the impact transient
/// length, usually [`VerdictOptions::transient_s`].
pub fn classify(rec: &ForceRecord, opts: &VerdictOptions, transient_s: f64) -> VerdictReport {
    let mut m = Metrics::of_record(rec);
    if let Some(why) = divergence(rec, opts) {
        m.diverged = true;
        return VerdictReport::new(RunVerdict::Unstable, VerdictReason::Divergent, why, m);
    }
    let Some(t_contact) = rec.first_contact_s else {
        return VerdictReport::new(
            RunVerdict::Inconclusive,
            VerdictReason::NoContact,
            "the robot never touched the wall".into(),
            m,
        );
    };
    let t_transient_end = t_contact + transient_s;
    m.impact_peak_force_n = impact_peak_n(rec, t_contact, t_transient_end);
    let Some(t_cmd_end) = commanded_contact_end_s(rec, t_contact) else {
        return VerdictReport::new(
            RunVerdict::Inconclusive,
            VerdictReason::NoSteadyWindow,
            "the commanded path is not in contact after the first contact".into(),
            m,
        );
    };
    let [w0, w1] = steady_window_s(rec, opts, t_transient_end, t_cmd_end);
    let t = rec.t_s;
    let idx: Vec<usize> = (0..t.len()).filter(|&k| t[k] >= w0 && t[k] <= w1).collect();
    if idx.len() < 9 {
        return VerdictReport::new(
            RunVerdict::Inconclusive,
            VerdictReason::NoSteadyWindow,
            format!(
                "the steady window [{w0:.3}, {w1:.3}] s holds {} samples (9 needed)",
                idx.len()
            ),
            m,
        );
    }
    m.steady_window_s = Some([w0, w1]);
    m.mean_steady_normal_force_n = mean_over(t, rec.normal_force_n, [w0, w1]);
    m.contact_losses_after_transient = idx.iter().map(|&k| rec.contact_losses[k]).sum();
    let env = Envelope::over(t, rec.normal_force_n, opts.detrend_window_s, &idx);
    m.oscillation_pp_first_n = Some(env.pp_first_n);
    m.oscillation_pp_last_n = Some(env.pp_last_n);
    m.envelope_growth_ratio = Some(env.growth_ratio);
    m.envelope_growth_rate_per_s = env.growth_rate_per_s;
    judge_steady(m, opts, [w0, w1], &env)
}

impl VerdictReport {
    fn new(verdict: RunVerdict, reason: VerdictReason, explanation: String, metrics: Metrics) -> Self {
        Self {
            verdict,
            reason,
            explanation,
            metrics,
        }
    }
}

impl Metrics {
    /// The metrics known before any window is found: the record's first contact and extremes.
    fn of_record(rec: &ForceRecord) -> Self {
        Self {
            first_contact_s: rec.first_contact_s,
            impact_peak_force_n: None,
            steady_window_s: None,
            mean_steady_normal_force_n: None,
            contact_losses_after_transient: 0,
            oscillation_pp_first_n: None,
            oscillation_pp_last_n: None,
            envelope_growth_ratio: None,
            envelope_growth_rate_per_s: None,
            max_joint_error_rad: rec.max_joint_error_rad,
            max_penetration_m: rec.max_penetration_m,
            diverged: false,
        }
    }
}

/// Rule (1): why the run diverged, if it did.
fn divergence(rec: &ForceRecord, opts: &VerdictOptions) -> Option<String> {
    let non_finite = rec.normal_force_n.iter().any(|f| !f.is_finite())
        || !rec.max_joint_error_rad.is_finite()
        || !rec.max_penetration_m.is_finite();
    if rec.fault.is_some() || non_finite {
        let why = rec.fault.unwrap_or("non-finite state");
        return Some(format!("the run diverged: {why}"));
    }
    if rec.max_joint_error_rad > opts.divergence_joint_error_rad {
        return Some(format!(
            "joint tracking error {:.3} exceeds the divergence bound {}",
            rec.max_joint_error_rad, opts.divergence_joint_error_rad
        ));
    }
    if rec.max_penetration_m > opts.divergence_penetration_m {
        return Some(format!(
            "wall penetration {:.4} m exceeds the divergence bound {} m",
            rec.max_penetration_m, opts.divergence_penetration_m
        ));
    }
    None
}

/// Impact peak: the largest force over the periods overlapping [first contact, end of the
/// transient], at integration-step resolution (N).
fn impact_peak_n(rec: &ForceRecord, t_contact_s: f64, t_transient_end_s: f64) -> Option<f64> {
    let t = rec.t_s;
    let n = t.len();
    let mut peak: Option<f64> = None;
    for k in 0..n {
        let t_next = if k + 1 < n { t[k + 1] } else { f64::INFINITY };
        if t_next > t_contact_s && t[k] <= t_transient_end_s {
            let v = rec.normal_force_max_n[k].max(rec.normal_force_n[k]);
            peak = Some(peak.map_or(v, |p| p.max(v)));
        }
    }
    peak
}

/// Last sample of the first commanded-contact interval that ends after the first contact (s).
fn commanded_contact_end_s(rec: &ForceRecord, t_contact_s: f64) -> Option<f64> {
    let (t, pen) = (rec.t_s, rec.commanded_penetration_m);
    let n = t.len();
    (0..n)
        .find(|&k| pen[k] > 0.0 && (k + 1 == n || pen[k + 1] <= 0.0) && t[k] >= t_contact_s)
        .map(|k| t[k])
}

/// The steady sliding window [w0, w1] (s): the part of the commanded contact ending at
/// `t_cmd_end_s` where δ_d ≥ fraction · max δ_d, after the transient and `end_margin_s` before
/// the end.
fn steady_window_s(rec: &ForceRecord, opts: &VerdictOptions, t_transient_end_s: f64, t_cmd_end_s: f64) -> [f64; 2] {
    let (t, pen) = (rec.t_s, rec.commanded_penetration_m);
    let k_end = t.iter().rposition(|&tk| tk <= t_cmd_end_s).unwrap_or(0);
    let mut k_begin = k_end;
    while k_begin > 0 && pen[k_begin - 1] > 0.0 {
        k_begin -= 1;
    }
    let pen_max = pen[k_begin..=k_end].iter().copied().fold(0.0, f64::max);
    let level = opts.steady_penetration_fraction * pen_max;
    let steady = |k: &usize| pen[*k] >= level;
    let (s0, s1) = match ((k_begin..=k_end).find(steady), (k_begin..=k_end).rfind(steady)) {
        (Some(a), Some(b)) => (t[a], t[b]),
        _ => (t_cmd_end_s, t_cmd_end_s),
    };
    [t_transient_end_s.max(s0), (t_cmd_end_s - opts.end_margin_s).min(s1)]
}

/// The oscillation envelope over the steady window's samples `idx`: peak-to-peak of the
/// detrended force in its first and last thirds, their ratio and the implied rate.
struct Envelope {
    pp_first_n: f64,
    pp_last_n: f64,
    growth_ratio: f64,
    growth_rate_per_s: Option<f64>,
}

impl Envelope {
    fn over(t: &[f64], f: &[f64], detrend_window_s: f64, idx: &[usize]) -> Self {
        let resid = detrended(t, f, detrend_window_s);
        let third = idx.len() / 3;
        let first: Vec<f64> = idx[..third].iter().map(|&k| resid[k]).collect();
        let last: Vec<f64> = idx[idx.len() - third..].iter().map(|&k| resid[k]).collect();
        let (pp1, pp3) = (peak_to_peak(&first), peak_to_peak(&last));
        let ratio = if pp1 > 0.0 {
            pp3 / pp1
        } else if pp3 > 0.0 {
            f64::INFINITY
        } else {
            1.0
        };
        let span = t[idx[idx.len() - 1 - third / 2]] - t[idx[third / 2]];
        Self {
            pp_first_n: pp1,
            pp_last_n: pp3,
            growth_ratio: ratio,
            growth_rate_per_s: (span > 0.0 && ratio.is_finite() && ratio > 0.0).then(|| ratio.ln() / span),
        }
    }
}

/// Rules (4)–(7) on a steady window [w0, w1] with its metrics filled in.
fn judge_steady(m: Metrics, opts: &VerdictOptions, [w0, w1]: [f64; 2], env: &Envelope) -> VerdictReport {
    let (pp3, ratio) = (env.pp_last_n, env.growth_ratio);
    let mean = m.mean_steady_normal_force_n.unwrap_or(0.0);
    if m.contact_losses_after_transient > opts.max_contact_losses {
        return VerdictReport::new(
            RunVerdict::Unstable,
            VerdictReason::ContactLoss,
            format!(
                "{} contact loss(es) during steady sliding [{w0:.3}, {w1:.3}] s",
                m.contact_losses_after_transient
            ),
            m,
        );
    }
    let floor = opts.oscillation_floor_fraction * mean.abs();
    if pp3 > floor && ratio >= opts.growth_ratio_threshold {
        return VerdictReport::new(
            RunVerdict::Unstable,
            VerdictReason::GrowingOscillation,
            format!("force oscillation of {pp3:.3} N peak-to-peak does not decay (growth ratio {ratio:.3})"),
            m,
        );
    }
    if pp3 > floor {
        return VerdictReport::new(
            RunVerdict::Stable,
            VerdictReason::DecayingOscillation,
            format!("force oscillation decays (growth ratio {ratio:.3}, {pp3:.3} N peak-to-peak at the end)"),
            m,
        );
    }
    VerdictReport::new(
        RunVerdict::Stable,
        VerdictReason::SteadyContact,
        format!("steady contact: mean normal force {mean:.2} N, oscillation {pp3:.3} N peak-to-peak"),
        m,
    )
}

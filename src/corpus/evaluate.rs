//! One corpus study judged against its own simulator: the eq. (19) bound, the sampled-data
//! certificate and its frozen-time prediction, and the simulated stability boundary in H0
//! (bisection on verdicts) from two starts at both ends of the wall-stiffness range.
//!
//! - **Impact start**: the run as `simulate` does it, the compensator on from the commanded
//!   start, so the impact transient happens at H0.
//! - **Sliding start** ([`Start::Sliding`]): in steady sliding at H0 from the instant the impact
//!   run's verdict starts judging (the first commanded contact plus the verdict's impact window):
//!   the motion the certificate is about (sliding with contact kept).
//!
//! A run is unstable when its verdict is `unstable`; `inconclusive` counts as not unstable, as in
//! [`crate::sim::monodromy::stability_boundary`].

use crate::input::InputError;
use crate::settings;
use crate::sim::monodromy::{BoundaryOptions, bisect};
use crate::sim::{RunVerdict, Start, simulate_with};
use crate::study::Study;
use crate::validation::RunRole;
use crate::validation::certificate::certify_scenario;
use crate::validation::closed_loop::sim_setup;
use crate::validation::sampled::sampled_section_of;
use serde::Serialize;
use std::path::Path;

/// The simulated boundary's relative bisection tolerance.
pub const SIMULATED_RELATIVE_TOLERANCE: f64 = 0.01;
/// The factor on the predicted boundary at which the simulation should be unstable.
pub const ABOVE_PREDICTED: f64 = 1.1;
/// At the sampled-certified H0 the sliding start's push is scaled down, where needed, so that
/// the start lies at V/c ≤ this: half the certified region's radius in the P-norm. The
/// certificate claims its region only; a start outside it tests nothing it says.
pub const SLIDING_START_LEVEL: f64 = 0.25;

/// Verdicts of one H0 at the two ends of the stiffness range, [lo, hi].
pub type EndVerdicts = [RunVerdict; 2];

/// One study's results.
#[derive(Debug, Clone, Serialize)]
pub struct StudyResult {
    /// Largest H0 certified by eq. (19) (m/N).
    pub eq19_h0_m_per_n: f64,
    /// Largest sampled-certified H0 (m/N); `None`: not even H0 = 0.
    pub sampled_h0_m_per_n: Option<f64>,
    /// Why the bisection stopped above it (or why H0 = 0 is not certified).
    pub sampled_reason: Option<String>,
    /// The frozen-time predicted boundary's stable end (m/N).
    pub predicted_h0_m_per_n: Option<f64>,
    /// Simulated boundary from the sliding start at [k_lo, k_hi] (bracket midpoints, m/N;
    /// `None`: no unstable H0 found).
    pub simulated_sliding_m_per_n: [Option<f64>; 2],
    /// Simulated boundary from the impact start, same layout.
    pub simulated_impact_m_per_n: [Option<f64>; 2],
    /// Verdicts at H0 = 0 (both starts coincide there).
    pub at_zero: EndVerdicts,
    /// Sliding-start verdicts at the sampled-certified H0, from the start pushed by
    /// `sliding_push_at_certified`.
    pub sliding_at_certified: Option<EndVerdicts>,
    /// V / c of the sliding start with the default push
    /// ([`crate::settings::SLIDING_START_PUSH_FRACTION`]) at the sampled-certified H0, at
    /// [k_lo, k_hi] (`None` where the steady sliding state was not found).
    pub sliding_region_ratio_at_certified: Option<[Option<f64>; 2]>,
    /// The push fraction of each end's sliding run at the sampled-certified H0: the default,
    /// scaled so that the start lies at V/c = [`SLIDING_START_LEVEL`] where the default's is
    /// above it.
    pub sliding_push_at_certified: Option<[f64; 2]>,
    /// Impact-start verdicts at the sampled-certified H0.
    pub impact_at_certified: Option<EndVerdicts>,
    /// V / c of the impact run's state at the sliding start's instant (after the impact
    /// transient) relative to the sliding state, at the sampled-certified H0, at [k_lo, k_hi]:
    /// above 1 the state is outside the certified region, which the certificate does not cover
    /// (`None` where the sliding state was not found).
    pub impact_region_ratio_at_certified: Option<[Option<f64>; 2]>,
    /// Sliding-start verdicts at [`ABOVE_PREDICTED`] × the predicted boundary.
    pub sliding_above_predicted: Option<EndVerdicts>,
    /// Sliding-start verdicts at eq. (19)'s largest certified H0.
    pub sliding_at_eq19: EndVerdicts,
    /// Impact-start verdicts at eq. (19)'s largest certified H0.
    pub impact_at_eq19: EndVerdicts,
}

impl StudyResult {
    /// A sliding run at the sampled-certified H0 is unstable: the certificate is refuted.
    pub fn refuted(&self) -> bool {
        self.sliding_at_certified.is_some_and(any_unstable)
    }

    /// An impact run at the sampled-certified H0 is unstable (outside the certificate's local
    /// scope unless its post-impact state is in the certified region).
    pub fn impact_unstable_at_certified(&self) -> bool {
        self.impact_at_certified.is_some_and(any_unstable)
    }

    /// An impact run at the sampled-certified H0 is unstable although its post-impact state is
    /// not shown outside the certified region (inside it, or not computed): the certificate did
    /// not flag it.
    pub fn impact_unstable_unflagged(&self) -> bool {
        let (Some(v), Some(r)) = (self.impact_at_certified, self.impact_region_ratio_at_certified) else {
            return false;
        };
        v.iter()
            .zip(r)
            .any(|(v, r)| *v == RunVerdict::Unstable && !r.is_some_and(|r| r > 1.0))
    }

    /// Unstable at H0 = 0 yet certified (must never happen).
    pub fn certified_though_unstable_at_zero(&self) -> bool {
        any_unstable(self.at_zero) && self.sampled_h0_m_per_n.is_some()
    }

    /// Sampled-certified H0 over the smaller simulated sliding boundary of the two ends.
    pub fn tightness(&self) -> Option<f64> {
        let sim = min_some(self.simulated_sliding_m_per_n)?;
        (sim > 0.0).then_some(self.sampled_h0_m_per_n? / sim)
    }

    /// Eq. (19)'s bound over the smaller simulated sliding boundary.
    pub fn eq19_ratio(&self) -> Option<f64> {
        let sim = min_some(self.simulated_sliding_m_per_n)?;
        (sim > 0.0).then_some(self.eq19_h0_m_per_n / sim)
    }
}

/// The push fraction that puts a sliding start whose default push has the level `ratio` at
/// [`SLIDING_START_LEVEL`] (V grows as the push squared); the default where it is already
/// inside, or where the level is unknown.
fn push_inside_region(ratio: Option<f64>) -> f64 {
    let default = settings::SLIDING_START_PUSH_FRACTION;
    match ratio {
        Some(r) if r > SLIDING_START_LEVEL => default * (SLIDING_START_LEVEL / r).sqrt(),
        _ => default,
    }
}

/// Whether either end's verdict is unstable.
pub fn any_unstable(v: EndVerdicts) -> bool {
    v.contains(&RunVerdict::Unstable)
}

fn min_some(v: [Option<f64>; 2]) -> Option<f64> {
    match v {
        [Some(a), Some(b)] => Some(a.min(b)),
        [a, b] => a.or(b),
    }
}

/// Evaluates the study file `path` (a generated study: `environment` and `simulation`
/// sections).
pub fn evaluate(path: &Path) -> Result<StudyResult, InputError> {
    let study = Study::load(path)?;
    let scenario = study.scenario();
    let (_, cert) = certify_scenario(&scenario);
    let setup = sim_setup(&scenario)?;
    let fail = |e: crate::sim::SimError| InputError::new(path, None, format!("corpus evaluation: {e}"));
    let section = sampled_section_of(&setup, &study.wall_ranges, &[(0.0, RunRole::Proposed)]).map_err(fail)?;
    let ends = study.wall_ranges.stiffness_or(setup.environment());
    let sliding = Start::sliding_after_impact(&setup);
    let verdicts_from =
        |h0: f64, starts: [Start; 2]| [0, 1].map(|e| simulate_with(&setup, ends[e], h0, starts[e]).verdict());
    let verdicts = |h0: f64, start: Start| verdicts_from(h0, [start; 2]);
    let boundary = |start: Start| -> Result<[Option<f64>; 2], InputError> {
        let mut out = [None; 2];
        for (o, &k) in out.iter_mut().zip(&ends) {
            let mut opts = BoundaryOptions::with_upper(cert.h0.max_certified.max(1e-5));
            opts.relative_tolerance = SIMULATED_RELATIVE_TOLERANCE;
            *o = bisect(opts.initial_upper_m_per_n, &opts, |h0| {
                Ok(simulate_with(&setup, k, h0, start).verdict() == RunVerdict::Unstable)
            })
            .map_err(fail)?
            .estimate_m_per_n();
        }
        Ok(out)
    };
    let certified = section.max_certified.as_ref().and_then(|m| m.certified_h0_m_per_n);
    let predicted = section.predicted_boundary.and_then(|b| b.stable_h0_m_per_n);
    // Above the largest certified H0, or at H0 = 0 when nothing is (the section has no
    // bisection then).
    let reason = section
        .max_certified
        .as_ref()
        .and_then(|m| m.reason_not_certified.as_ref())
        .or_else(|| section.requested.first().and_then(|v| v.reason.as_ref()))
        .map(|r| r.describe())
        .or_else(|| section.note.clone());
    let eq19 = cert.h0.max_certified;
    let sliding_ratio = section.sliding_start.as_ref().map(|p| p.region_ratio);
    let pushes = sliding_ratio.map(|r| r.map(push_inside_region));
    Ok(StudyResult {
        eq19_h0_m_per_n: eq19,
        sampled_h0_m_per_n: certified,
        sampled_reason: reason,
        predicted_h0_m_per_n: predicted,
        simulated_sliding_m_per_n: boundary(sliding)?,
        simulated_impact_m_per_n: boundary(Start::Impact)?,
        at_zero: verdicts(0.0, Start::Impact),
        sliding_at_certified: certified.map(|h| {
            let push = pushes.unwrap_or([settings::SLIDING_START_PUSH_FRACTION; 2]);
            verdicts_from(h, push.map(|f| sliding.with_push(f)))
        }),
        sliding_region_ratio_at_certified: sliding_ratio,
        sliding_push_at_certified: certified.and(pushes),
        impact_at_certified: certified.map(|h| verdicts(h, Start::Impact)),
        impact_region_ratio_at_certified: section.post_impact.as_ref().map(|p| p.region_ratio),
        sliding_above_predicted: predicted.map(|h| verdicts(ABOVE_PREDICTED * h, sliding)),
        sliding_at_eq19: verdicts(eq19, sliding),
        impact_at_eq19: verdicts(eq19, Start::Impact),
    })
}

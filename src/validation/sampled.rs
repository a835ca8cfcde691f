//! The certificate's `sampled` section: the sampled-data certificate of the loop as implemented
//! (the study's `environment` and `simulation`), beside eq. (19)'s continuous-time condition, and
//! the criterion the gate uses.
//!
//! For the study's main trajectory: ρ of the one-period map along the commanded contact for each
//! requested H0 ([`crate::sim::path_map`]), the frozen-time **predicted** boundary, the
//! parameter-dependent Lyapunov certificate of each requested H0 and the largest
//! sampled-certified H0 by bisection ([`crate::sim::lyapunov`]), over the wall-stiffness nodes
//! of `environment.stiffness_range_n_per_m` (or the single k_e).

use super::RunRole;
use super::closed_loop::sim_setup;
use crate::input::InputError;
use crate::settings;
use crate::sim::lyapunov::{CertifiedBoundary, LyapunovOptions, LyapunovSolution, NotCertified, SampledAnalysis};
use crate::sim::monodromy::{
    BoundaryOptions, Bracket, MonodromyOptions, commanded_contact_intervals_s, impact_deviation, sliding_deviation,
    steady_contact_intervals_s,
};
use crate::sim::path_map::{PathAnalysis, PathGrid, PathRadii};
use crate::sim::{Environment, SimError, SimSetup, Start, WallRanges};
use crate::study::Scenario;
use serde::Serialize;
use std::time::Instant;

/// Which condition the gate applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// Eq. (19) of Part II: the continuous-time small-gain condition (does not cover sampling).
    Eq19,
    /// The sampled-data certificate of the loop as implemented.
    Sampled,
    /// Both must hold.
    Both,
}

impl Criterion {
    /// The default: `sampled` for a study that describes the implementation (`environment` and
    /// `simulation`), `eq19` otherwise.
    pub fn default_for(scenario: &Scenario) -> Self {
        let s = scenario.study();
        if s.environment.is_some() && s.simulation.is_some() {
            Self::Sampled
        } else {
            Self::Eq19
        }
    }

    /// Whether the sampled-data certificate is needed.
    pub fn needs_sampled(&self) -> bool {
        matches!(self, Self::Sampled | Self::Both)
    }

    /// The gate's verdict from the two conditions' verdicts.
    pub fn passes(&self, eq19: bool, sampled: bool) -> bool {
        match self {
            Self::Eq19 => eq19,
            Self::Sampled => sampled,
            Self::Both => eq19 && sampled,
        }
    }

    /// The name used in files and messages.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Eq19 => "eq19",
            Self::Sampled => "sampled",
            Self::Both => "both",
        }
    }
}

/// The sampled-data verdict of one requested H0.
#[derive(Debug, Clone, Serialize)]
pub struct SampledVerdict {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// Proposed or compared.
    pub role: RunRole,
    /// Certified for the sampled loop.
    pub certified: bool,
    /// Decrease rate γ of the certificate.
    pub gamma: Option<f64>,
    /// Why it is not certified.
    pub reason: Option<NotCertified>,
    /// max ρ along the path (frozen-time).
    pub max_spectral_radius: f64,
}

/// The `sampled` section.
#[derive(Debug, Clone, Serialize)]
pub struct SampledSection {
    /// What was computed.
    pub method: &'static str,
    /// The wall stiffness range covered (N/m): [k_e, k_e] without a range in the study.
    pub stiffness_range_n_per_m: [f64; 2],
    /// The friction coefficient range covered: [μ, μ] without a range in the study.
    pub friction_coefficient_range: [f64; 2],
    /// The commanded-contact intervals of the main trajectory (s); empty: no contact.
    pub contact_intervals_s: Vec<[f64; 2]>,
    /// The part of each the certificate covers (s): from the first to the last sample whose
    /// commanded penetration is at least the verdict's `steady_penetration_fraction` of the
    /// interval's largest (contact is made and lost outside it).
    pub certified_intervals_s: Vec<[f64; 2]>,
    /// Set when there is no commanded contact: nothing to certify for the compensator.
    pub note: Option<String>,
    /// Without commanded contact: the free-motion sampled loop at H0 = 0 along the path.
    pub free_motion: Option<FreeMotion>,
    /// The coarsest grid (instants, stiffness nodes); the certificate refines it (see
    /// `max_certified.refinements`).
    pub grid: Option<PathGrid>,
    /// ρ along the path for each requested H0 (frozen-time).
    pub spectral_radius: Vec<PathRadii>,
    /// The frozen-time predicted boundary in H0 (ρ_max crosses 1): a prediction, not a
    /// certificate.
    pub predicted_boundary: Option<Bracket>,
    /// Each requested H0 (proposed first).
    pub requested: Vec<SampledVerdict>,
    /// The largest sampled-certified H0 (bisection on feasibility, up to the predicted boundary).
    pub max_certified: Option<CertifiedBoundary>,
    /// The impact run at that H0 once its transient is over, against the certified region.
    pub post_impact: Option<RegionCheck>,
    /// The sliding start at that H0 and the same sample (pushed by
    /// [`crate::settings::SLIDING_START_PUSH_FRACTION`] of the compression), against the region.
    pub sliding_start: Option<RegionCheck>,
    /// The options.
    pub options: LyapunovOptions,
    /// Wall-clock time of the section (s): printed, not written, so that certificates and
    /// check outputs are the same bytes on every run and thread count.
    #[serde(skip)]
    pub time_s: f64,
}

/// Where a run at the largest sampled-certified H0 stands against the certified region at the
/// sample after the impact transient: the level V(δz)/c of its deviation from the steady
/// sliding state there ([`crate::sim::lyapunov::LyapunovSolution::region_ratio`]). At most 1:
/// inside the certified region (the certificate covers the run from there on); above 1 the run
/// starts outside it, and the certificate does not claim its stability.
#[derive(Debug, Clone, Serialize)]
pub struct RegionCheck {
    /// The H0 (m/N).
    pub h0_m_per_n: f64,
    /// The sample instant (s): the first commanded contact plus the verdict's impact transient.
    pub at_s: f64,
    /// V(δz)/c at the two ends of the stiffness range (with the study's μ); `None` where the
    /// steady sliding state was not found.
    pub region_ratio: [Option<f64>; 2],
}

/// A deviation from the steady sliding state and its sample instant (s).
type DeviationResult = Result<(f64, Vec<f64>), SimError>;

impl RegionCheck {
    /// The impact run ([`impact_deviation`]) and the sliding start with the default push
    /// ([`sliding_deviation`]) at the largest certified H0, against its certificate.
    fn of(setup: &SimSetup, range: [f64; 2], h0: f64, solution: &LyapunovSolution) -> Option<[Self; 2]> {
        let Start::Sliding { at_s, push_fraction } = Start::sliding_after_impact(setup) else {
            return None;
        };
        let ratio = |deviation: &dyn Fn(&Environment) -> DeviationResult| {
            range.map(|k| {
                let mut env = *setup.environment();
                env.stiffness_n_per_m = k;
                let (t, dz) = deviation(&env).ok()?;
                solution.region_ratio(t, &dz)
            })
        };
        let check = |region_ratio| Self {
            h0_m_per_n: h0,
            at_s,
            region_ratio,
        };
        Some([
            check(ratio(&|env| impact_deviation(setup, env, h0, at_s))),
            check(ratio(&|env| sliding_deviation(setup, env, h0, at_s, push_fraction))),
        ])
    }
}

/// The free-motion check of a trajectory without commanded contact: ρ of the one-period map at
/// H0 = 0 with the command frozen at instants spread over the trajectory (frozen-time).
#[derive(Debug, Clone, Serialize)]
pub struct FreeMotion {
    /// The instants (s, controller samples).
    pub instants_s: Vec<f64>,
    /// ρ at each.
    pub spectral_radius: Vec<f64>,
    /// The largest (< 1 to pass).
    pub max_spectral_radius: f64,
}

impl SampledSection {
    /// Whether `h0_m_per_n` is certified for the sampled loop: a requested H0 by its own verdict,
    /// any other by the bisection (H0 ≤ the largest sampled-certified H0; feasibility is taken
    /// as monotone in H0, as the bisection does). Without commanded contact, as the proposed H0.
    pub fn certifies(&self, h0_m_per_n: f64) -> bool {
        if let Some(v) = self.requested.iter().find(|v| v.h0_m_per_n == h0_m_per_n) {
            return v.certified;
        }
        if self.contact_intervals_s.is_empty() {
            return self.proposed_certified();
        }
        (self.max_certified.as_ref())
            .and_then(|m| m.certified_h0_m_per_n)
            .is_some_and(|c| h0_m_per_n <= c)
    }

    /// The largest sampled-certified H0 (m/N), when there is contact and one is certified.
    pub fn max_certified_h0_m_per_n(&self) -> Option<f64> {
        self.max_certified.as_ref().and_then(|m| m.certified_h0_m_per_n)
    }

    /// Whether the proposed H0 is certified for the sampled loop. Without commanded contact the
    /// compensator never acts: it passes when the free-motion loop has ρ < 1 along the path.
    pub fn proposed_certified(&self) -> bool {
        match self.requested.first() {
            Some(v) => v.certified,
            None => self.free_motion.as_ref().is_none_or(|f| f.max_spectral_radius < 1.0),
        }
    }
}

/// The free-motion check at [`settings::SAMPLED_FREE_MOTION_POINTS`] instants spread evenly over
/// the trajectory, both ends included.
fn free_motion(setup: &SimSetup<'_>, mono: &MonodromyOptions) -> Result<FreeMotion, SimError> {
    let (t0, t1) = (setup.commanded().t_start_s(), setup.commanded().t_end_s());
    let m = settings::SAMPLED_FREE_MOTION_POINTS;
    let mut fm = FreeMotion {
        instants_s: Vec::with_capacity(m),
        spectral_radius: Vec::with_capacity(m),
        max_spectral_radius: 0.0,
    };
    for i in 0..m {
        let t = t0 + (t1 - t0) * i as f64 / (m - 1) as f64;
        let (t, rho) = crate::sim::monodromy::free_motion_radius(setup, t, mono)?;
        fm.instants_s.push(t);
        fm.spectral_radius.push(rho);
        fm.max_spectral_radius = fm.max_spectral_radius.max(rho);
    }
    Ok(fm)
}

/// Stiffness nodes over `[lo, hi]`: `count` geometric nodes, both ends; one node if lo = hi.
fn stiffness_nodes([lo, hi]: [f64; 2], count: usize) -> Vec<f64> {
    if lo == hi || count < 2 {
        return vec![lo];
    }
    (0..count)
        .map(|i| lo * (hi / lo).powf(i as f64 / (count - 1) as f64))
        .collect()
}

/// Friction nodes over `[lo, hi]`: `count` evenly spaced nodes, both ends; one node if lo = hi
/// (friction enters the force linearly, and μ = 0 is a valid end).
fn friction_nodes([lo, hi]: [f64; 2], count: usize) -> Vec<f64> {
    if lo == hi || count < 2 {
        return vec![lo];
    }
    (0..count)
        .map(|i| lo + (hi - lo) * i as f64 / (count - 1) as f64)
        .collect()
}

/// The `sampled` section for the scenario's main trajectory and H0 values.
pub fn sampled_section(scenario: &Scenario) -> Result<SampledSection, InputError> {
    let setup = sim_setup(scenario)?;
    let study = scenario.study();
    let h0s: Vec<(f64, RunRole)> = std::iter::once((scenario.h0().proposed_m_per_n, RunRole::Proposed))
        .chain(scenario.h0().compare_m_per_n.iter().map(|&h| (h, RunRole::Compare)))
        .collect();
    sampled_section_of(&setup, &study.wall_ranges, &h0s)
        .map_err(|e| InputError::new(&study.path, None, format!("sampled-data certificate: {e}")))
}

/// The `sampled` section of one set-up (a study's trajectory with its robot, gains, environment
/// and controller) for the H0 values `h0s` (proposed first) over the wall-stiffness and
/// friction ranges (each `None`: the set-up's single value).
pub fn sampled_section_of(
    setup: &SimSetup<'_>,
    ranges: &WallRanges,
    h0s: &[(f64, RunRole)],
) -> Result<SampledSection, SimError> {
    let t0 = Instant::now();
    let range = ranges.stiffness_or(setup.environment());
    let friction_range = ranges.friction_or(setup.environment());
    let opts = LyapunovOptions::default();
    let mono = MonodromyOptions::default();
    let intervals = commanded_contact_intervals_s(setup);
    let mut section = SampledSection {
        method: "parameter-dependent Lyapunov function of the sampled loop's one-period maps along the commanded \
                 contact (frozen-time linearisation, task coordinates, clarabel SDP re-verified by Cholesky)",
        stiffness_range_n_per_m: range,
        friction_coefficient_range: friction_range,
        contact_intervals_s: intervals.clone(),
        certified_intervals_s: steady_contact_intervals_s(setup),
        note: None,
        free_motion: None,
        grid: None,
        spectral_radius: Vec::new(),
        predicted_boundary: None,
        requested: Vec::new(),
        max_certified: None,
        post_impact: None,
        sliding_start: None,
        options: opts,
        time_s: 0.0,
    };
    if intervals.is_empty() {
        section.note = Some(NO_CONTACT_NOTE.into());
        section.free_motion = Some(free_motion(setup, &mono)?);
        section.time_s = t0.elapsed().as_secs_f64();
        return Ok(section);
    }
    let analysis = SampledAnalysis::new(
        setup,
        &stiffness_nodes(range, opts.stiffness_nodes),
        &friction_nodes(friction_range, opts.friction_nodes),
        &opts,
        &mono,
    )?;
    let radii_grid = PathAnalysis::new(setup, analysis.grid().clone(), &mono);
    for &(h, _) in h0s {
        section.spectral_radius.push(radii_grid.radii(h)?);
    }
    let upper = h0s
        .iter()
        .map(|h| h.0)
        .fold(settings::SAMPLED_INITIAL_UPPER_M_PER_N, f64::max);
    let mut bopts = BoundaryOptions::with_upper(upper);
    bopts.relative_tolerance = opts.relative_tolerance;
    let predicted = radii_grid.predicted_boundary(&bopts)?;
    let mut known = None;
    for (&(h, role), radii) in h0s.iter().zip(&section.spectral_radius) {
        // A frozen map with ρ ≥ 1 on the coarse grid already rules out a Lyapunov function; a
        // cell whose map could not be computed is reported as such, not as instability.
        let failed = radii.cells.iter().find(|c| c.failure.is_some());
        let r = if let Some(c) = failed {
            Err(NotCertified::CellFailed {
                freeze_time_s: c.freeze_time_s,
                stiffness_n_per_m: c.stiffness_n_per_m,
                friction_coefficient: c.friction_coefficient,
                reason: c.failure.clone().unwrap_or_default(),
            })
        } else if radii.max_spectral_radius >= 1.0 {
            Err(NotCertified::FrozenUnstable {
                max_spectral_radius: radii.max_spectral_radius,
            })
        } else {
            analysis.certify(h)
        };
        section.requested.push(SampledVerdict {
            h0_m_per_n: h,
            role,
            certified: r.is_ok(),
            gamma: r.as_ref().ok().map(|s| s.gamma),
            reason: r.as_ref().err().cloned(),
            max_spectral_radius: radii.max_spectral_radius,
        });
        if let Ok(sol) = r
            && known.as_ref().is_none_or(|(k, _)| h > *k)
        {
            known = Some((h, sol));
        }
    }
    // Certification needs ρ < 1 on the grid: nothing above the predicted stable end can pass.
    section.max_certified = predicted
        .bracket
        .stable_h0_m_per_n
        .map(|hi| analysis.certified_boundary(hi, known));
    if let Some([impact, sliding]) = section.max_certified.as_ref().and_then(|m| {
        let (h, sol) = (m.certified_h0_m_per_n?, m.at_certified.as_ref()?);
        RegionCheck::of(setup, range, h, sol)
    }) {
        section.post_impact = Some(impact);
        section.sliding_start = Some(sliding);
    }
    section.grid = Some(analysis.grid().clone());
    section.predicted_boundary = Some(predicted.bracket);
    section.time_s = t0.elapsed().as_secs_f64();
    Ok(section)
}

/// The note of a trajectory without commanded contact.
pub const NO_CONTACT_NOTE: &str = "no commanded contact on the trajectory: there is no contact loop to certify for \
     the compensator; the gate passes it when the free-motion sampled loop at H0 = 0 has spectral radius < 1 along \
     the path (frozen-time)";

/// Computes the `sampled` section when `criterion` needs it and sets the certificate's verdict
/// by the criterion: eq. (19), the sampled-data certificate, or both. Eq. (19) is always kept in
/// the certificate as the paper's continuous-time condition.
pub fn apply_criterion(
    cert: &mut super::certificate::Certificate,
    scenario: &Scenario,
    criterion: Criterion,
) -> Result<(), InputError> {
    let eq19 = cert.verdict.eq19_certified;
    cert.verdict.criterion = criterion;
    if !criterion.needs_sampled() {
        if criterion == Criterion::Eq19 && Criterion::default_for(scenario) == Criterion::Eq19 {
            cert.verdict
                .message
                .push_str("\nnote: eq. (19) is a continuous-time condition; it does not cover the sampled controller");
        }
        return Ok(());
    }
    let section = sampled_section(scenario)?;
    let sampled = section.proposed_certified();
    cert.verdict.proposed_certified = criterion.passes(eq19, sampled);
    cert.verdict.message = format!("{}\n{}", sampled_message(&section), cert.verdict.message);
    cert.verdict.sampled_certified = Some(sampled);
    cert.sampled = Some(section);
    Ok(())
}

/// The walls covered: "k_e = 80000 N/m" or "k_e in [lo, hi] N/m", and ", μ in [lo, hi]" with a
/// friction range.
fn wall_words(s: &SampledSection) -> String {
    let ([klo, khi], [mlo, mhi]) = (s.stiffness_range_n_per_m, s.friction_coefficient_range);
    let k = if klo == khi {
        format!("k_e = {klo} N/m")
    } else {
        format!("k_e in [{klo}, {khi}] N/m")
    };
    if mlo == mhi {
        k
    } else {
        format!("{k}, μ in [{mlo}, {mhi}]")
    }
}

/// The sampled-data lines of the verdict.
fn sampled_message(s: &SampledSection) -> String {
    let Some(p) = s.requested.first() else {
        let free = s.free_motion.as_ref().map_or(String::new(), |f| {
            format!(
                "; free-motion sampled loop at H0 = 0: max ρ {:.4} along the path ({})",
                f.max_spectral_radius,
                if f.max_spectral_radius < 1.0 {
                    "< 1, passes"
                } else {
                    "≥ 1, FAILS"
                }
            )
        });
        return format!("SAMPLED: {}{free}", s.note.as_deref().unwrap_or("nothing to certify"));
    };
    let max = s
        .max_certified
        .as_ref()
        .and_then(|m| m.certified_h0_m_per_n)
        .map_or("no H0 is certified for the sampled loop".to_owned(), |h| {
            format!("the largest H0 certified for the sampled loop is {h:.4e} m/N")
        });
    let predicted = s
        .predicted_boundary
        .and_then(|b| b.stable_h0_m_per_n)
        .map_or(String::new(), |h| {
            format!("; frozen-time predicted boundary {h:.4e} m/N (a prediction, not a certificate)")
        });
    let range = wall_words(s);
    if p.certified {
        format!(
            "CERTIFIED for the sampled controller: H0 = {} m/N ({range}, Lyapunov decrease γ = {:.4} per period); {max}{predicted}",
            p.h0_m_per_n,
            p.gamma.unwrap_or(f64::NAN)
        )
    } else {
        format!(
            "NOT CERTIFIED for the sampled controller: H0 = {} m/N ({range}): {}; {max}{predicted}. \
             The sample-and-hold delays the compensator's force feedback (and the Kv Δθ̇ term feeds the \
             force rate back through the hold), which eq. (19)'s continuous-time condition does not see",
            p.h0_m_per_n,
            p.reason.as_ref().map_or("not certified".into(), |r| r.describe())
        )
    }
}

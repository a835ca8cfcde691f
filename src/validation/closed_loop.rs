//! Closed-loop validation of a certificate: the full simulation (src/sim) for every requested
//! H0 and for the largest certified H0, force reductions against H0 = 0, σ(S) along the
//! simulated *actual* path (the paper's Fig. 4 uses it), and the actual stability boundary in
//! H0 (bisection on simulation verdicts and on the spectral radius of the sampled map).
//!
//! A certified H0 whose run is unstable is a counterexample to the certificate: a sufficient
//! condition derived in continuous time failing for the sampled implementation. It is reported
//! (and makes `certify --validate` exit 1), never hidden.

use super::RunRole;
use super::certificate::Certificate;
use crate::analysis::metrics::metrics_at;
use crate::input::InputError;
use crate::sim::monodromy::{BoundaryOptions, StabilityBoundary, stability_boundary};
use crate::sim::{Metrics, RunVerdict, SimRun, SimSetup, Start, force_reduction, simulate_with};
use crate::study::Scenario;
use rayon::prelude::*;
use serde::Serialize;

/// The simulation set-up of a scenario's main trajectory; bad input if the study lacks the
/// `environment` or `simulation` section.
pub fn sim_setup<'a>(scenario: &'a Scenario) -> Result<SimSetup<'a>, InputError> {
    let study = scenario.study();
    let env = study.environment.ok_or_else(|| {
        InputError::new(
            &study.path,
            Some("environment"),
            "missing: simulation and --validate need the contact environment",
        )
    })?;
    let opts = study.simulation.ok_or_else(|| {
        InputError::new(
            &study.path,
            Some("simulation"),
            "missing: simulation and --validate need the controller/integrator settings",
        )
    })?;
    SimSetup::new(
        &study.chain,
        scenario.gains(),
        study.task,
        &study.trajectory.trajectory,
        env,
        study.compensator.clone(),
        opts,
    )
    .map_err(|e| InputError::new(&study.path, None, format!("cannot set up the simulation: {e}")))
}

/// σ(S) along a simulated path (at each controller sample).
#[derive(Debug, Clone, Serialize)]
pub struct ActualPath {
    /// Smallest σmin(S) over the samples of the actual path (m/N). Sampled, not a guaranteed
    /// bound: the actual path is known only at the samples.
    pub inf_sigma_min_s: f64,
    /// Time of that sample (s).
    pub at_t_s: f64,
    /// Largest σmax(S) (m/N).
    pub sup_sigma_max_s: f64,
}

/// One simulated run.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// Why this H0 was simulated.
    pub role: RunRole,
    /// Whether eq. (19) certifies this H0.
    pub certified: bool,
    /// Whether the sampled-data certificate does, when the certificate has that section
    /// ([`super::sampled::SampledSection::certifies`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sampled_certified: Option<bool>,
    /// `stable`, `unstable` or `inconclusive`.
    pub verdict: RunVerdict,
    /// The classifier's explanation.
    pub explanation: String,
    /// The classifier's metrics.
    pub metrics: Metrics,
    /// 1 − mean steady force / mean steady force at H0 = 0.
    pub force_reduction: Option<f64>,
    /// σ(S) along this run's actual path.
    pub actual_path: ActualPath,
    /// Warnings of the run (integration step etc.).
    pub warnings: Vec<String>,
    /// How the run started (shown only for a sliding start).
    #[serde(skip_serializing_if = "Start::is_impact")]
    pub start: Start,
}

/// The `validation` section of a certificate.
#[derive(Debug, Clone, Serialize)]
pub struct Validation {
    /// Runs in order: proposed, compared, largest certified (eq. 19, then sampled-data), baseline
    /// if added.
    pub runs: Vec<RunSummary>,
    /// The criterion the runs are judged by (the certificate's).
    pub criterion: super::sampled::Criterion,
    /// H0 values the criterion certifies whose run is unstable (counterexamples to the
    /// certificate).
    pub counterexamples_m_per_n: Vec<f64>,
    /// H0 values eq. (19) certifies whose run is unstable, whatever the criterion (the paper's
    /// condition refuted by the sampled loop; the counterexamples when the criterion is eq19).
    pub eq19_counterexamples_m_per_n: Vec<f64>,
    /// The actual stability boundary in H0 (simulation bisection and spectral radius), with
    /// the conservatism ratios certified H0 / boundary H0.
    pub boundary: Option<StabilityBoundary>,
    /// Why the boundary is missing, if it is.
    pub boundary_error: Option<String>,
    /// Whether every H0 the criterion certifies simulated stable.
    pub consistent: bool,
}

/// σ(S) at each sample of a simulated run.
pub fn actual_path(scenario: &Scenario, run: &SimRun) -> ActualPath {
    let n = scenario.chain().dof();
    let metrics = metrics_at(scenario.chain(), &scenario.problem(), run.series.len(), |k, q| {
        q.copy_from_slice(&run.series.q[k * n..(k + 1) * n])
    });
    let mut out = ActualPath {
        inf_sigma_min_s: f64::INFINITY,
        at_t_s: 0.0,
        sup_sigma_max_s: 0.0,
    };
    for (m, &t) in metrics.iter().zip(&run.series.t_s) {
        if m.sigma_min_s < out.inf_sigma_min_s {
            out.inf_sigma_min_s = m.sigma_min_s;
            out.at_t_s = t;
        }
        out.sup_sigma_max_s = out.sup_sigma_max_s.max(m.sigma_max_s);
    }
    out
}

/// Simulates every (H0, role) job in parallel (results in job order, identical for any thread
/// count), each marked with what `cert` certifies (eq. 19, and the sampled-data certificate
/// when it has that section). Force reductions are against the job with H0 = 0, so callers add
/// one if they want them.
fn run_jobs(
    scenario: &Scenario,
    setup: &SimSetup,
    jobs: &[(f64, RunRole)],
    cert: &Certificate,
    start: Start,
) -> (Vec<RunSummary>, Vec<SimRun>) {
    let k = setup.environment().stiffness_n_per_m;
    let runs: Vec<SimRun> = jobs
        .par_iter()
        .map(|&(h, _)| simulate_with(setup, k, h, start))
        .collect();
    let base = runs.iter().zip(jobs).find(|(_, (h, _))| *h == 0.0).map(|(r, _)| r);
    let summaries = runs
        .iter()
        .zip(jobs)
        .map(|(r, &(h, role))| RunSummary {
            h0_m_per_n: h,
            role,
            certified: h < cert.h0.max_certified,
            sampled_certified: cert.sampled.as_ref().map(|s| s.certifies(h)),
            verdict: r.report.verdict,
            explanation: r.report.explanation.clone(),
            metrics: r.report.metrics,
            force_reduction: base.and_then(|b| force_reduction(b, r)),
            actual_path: actual_path(scenario, r),
            warnings: r.warnings.clone(),
            start,
        })
        .collect();
    (summaries, runs)
}

/// Simulations of a study for a list of H0 (`gaincert simulate --h0 H…`).
#[derive(Debug, Clone, Serialize)]
pub struct H0Sweep {
    /// The requested runs in order, then an H0 = 0 `baseline` run if 0 was not requested.
    pub runs: Vec<RunSummary>,
    /// Largest H0 certified by eq. (19) on the commanded trajectory (m/N).
    pub max_certified_h0_m_per_n: f64,
    /// Largest sampled-data-certified H0 (m/N), when the certificate has that section.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_sampled_certified_h0_m_per_n: Option<f64>,
    /// The actual stability boundary, if requested.
    pub boundary: Option<StabilityBoundary>,
    /// Why the requested boundary is missing.
    pub boundary_error: Option<String>,
    /// How the runs started (shown only for a sliding start).
    #[serde(skip_serializing_if = "Start::is_impact")]
    pub start: Start,
}

/// Simulates `h0s_m_per_n` (each ≥ 0, finite) in parallel with an H0 = 0 baseline for the force
/// reductions, and the stability boundary if `with_boundary`, every run (and the boundary's
/// bisection) started as `start` says.
pub fn sweep_h0(
    scenario: &Scenario,
    cert: &Certificate,
    h0s_m_per_n: &[f64],
    with_boundary: bool,
    start: Start,
) -> Result<(H0Sweep, Vec<SimRun>), InputError> {
    let setup = sim_setup(scenario)?;
    let lb = cert.h0.max_certified;
    let mut jobs: Vec<(f64, RunRole)> = h0s_m_per_n.iter().map(|&h| (h, RunRole::Requested)).collect();
    if !jobs.iter().any(|(h, _)| *h == 0.0) {
        jobs.push((0.0, RunRole::Baseline));
    }
    let (summaries, runs) = run_jobs(scenario, &setup, &jobs, cert, start);
    let (boundary, boundary_error) = if with_boundary {
        let upper = h0s_m_per_n.iter().copied().fold(lb, f64::max).max(1e-6);
        let opts = BoundaryOptions {
            start,
            ..BoundaryOptions::with_upper(upper)
        };
        match stability_boundary(&setup, lb, &opts) {
            Ok(b) => (Some(b), None),
            Err(e) => (None, Some(e.to_string())),
        }
    } else {
        (None, None)
    };
    Ok((
        H0Sweep {
            runs: summaries,
            max_certified_h0_m_per_n: lb,
            max_sampled_certified_h0_m_per_n: cert.sampled.as_ref().and_then(|s| s.max_certified_h0_m_per_n()),
            boundary,
            boundary_error,
            start,
        },
        runs,
    ))
}

/// Runs the validation of a certificate; returns the section and the runs (for reports).
pub fn validate(scenario: &Scenario, cert: &Certificate) -> Result<(Validation, Vec<SimRun>), InputError> {
    let setup = sim_setup(scenario)?;
    let lb = cert.h0.max_certified;
    let mut jobs: Vec<(f64, RunRole)> = cert.h0.requested.iter().map(|r| (r.h0_m_per_n, r.role)).collect();
    if lb > 0.0 {
        // The supremum itself is not certified (strict inequality); run just below it.
        jobs.push((lb * (1.0 - 1e-6), RunRole::MaxCertified));
    }
    if let Some(h) = cert.sampled.as_ref().and_then(|s| s.max_certified_h0_m_per_n())
        && h > 0.0
        && !jobs.iter().any(|j| j.0 == h)
    {
        jobs.push((h, RunRole::MaxSampledCertified));
    }
    if !jobs.iter().any(|(h, _)| *h == 0.0) {
        jobs.push((0.0, RunRole::Baseline));
    }
    let (summaries, runs) = run_jobs(scenario, &setup, &jobs, cert, Start::Impact);
    let unstable = |by: &dyn Fn(&RunSummary) -> bool| -> Vec<f64> {
        (summaries.iter())
            .filter(|s| by(s) && s.verdict == RunVerdict::Unstable)
            .map(|s| s.h0_m_per_n)
            .collect()
    };
    let criterion = cert.verdict.criterion;
    let counterexamples = unstable(&|s| criterion.passes(s.certified, s.sampled_certified.unwrap_or(false)));
    let eq19_counterexamples = unstable(&|s| s.certified);
    let upper = jobs.iter().map(|(h, _)| *h).fold(lb, f64::max).max(1e-6);
    let (boundary, boundary_error) = match stability_boundary(&setup, lb, &BoundaryOptions::with_upper(upper)) {
        Ok(b) => (Some(b), None),
        Err(e) => (None, Some(e.to_string())),
    };
    Ok((
        Validation {
            consistent: counterexamples.is_empty(),
            runs: summaries,
            criterion,
            counterexamples_m_per_n: counterexamples,
            eq19_counterexamples_m_per_n: eq19_counterexamples,
            boundary,
            boundary_error,
        },
        runs,
    ))
}

//! The `gaincert optimize` pipeline on a study (issue 4): synthesise the gains over the
//! trajectory where the certificate samples it, rescale or keep Kv, re-certify the result with the
//! guaranteed bound over the whole path (not only at the optimiser's samples), and validate it by
//! the closed-loop simulation at the requested H0.
//!
//! - **Samples**: the refined samples of the certificate of the study's own gains (its uniform
//!   samples, the trajectory's knots and the bisections where the bound was loose).
//! - **Re-certification**: the synthesised gains go through the normal certificate path
//!   ([`certify_scenario`]) with H0_req as the proposed compensator gain: certified when
//!   H0_req < the guaranteed lower bound of inf σmin(S) over the trajectory (eq. 19). When it
//!   fails and the new certificate finds samples where σmin(S) < c = (1 + margin)·H0_req
//!   (between the optimiser's samples), they are added and the program is solved again, at most
//!   [`MAX_RESAMPLE_ROUNDS`] times. When every sample satisfies the constraint but the guaranteed
//!   bound is still ≤ H0_req, the margin is smaller than the certificate's gap between sampled
//!   minimum and bound (at most its refinement tolerance): only a larger margin helps, and the
//!   report says so.
//! - **Validation**: when the study has `environment` and `simulation` sections, the closed loop
//!   with the new gains is simulated at H0_req and at H0 = 0 (for the force reduction); it passes
//!   when the run at H0_req is stable.
//! - **Infeasible** requests report the largest H0 certifiable within the gain bounds: the
//!   solver's value over the samples and the guaranteed one, the certificate of the most compliant
//!   admissible gains Kp = Kp_min (S is Loewner-nondecreasing in the compliances, so no admissible
//!   gains do better).
//!
//! A full (coupled) Kp cannot be written as per-joint PD gains, and the certificate analyses
//! per-joint gains: with [`Structure::Full`] the solution is reported, sample-checked by the
//! optimiser, but not re-certified or validated.

use super::check::CHECK_TOLERANCE;
use super::{
    LAPACK_PROVIDER, MaxCertifiable, Objective, OptimizeError, Request, Solution, SolverOptions, Structure,
    TargetCompliance, optimize, rescale_kv, validate_request,
};
use crate::analysis::certify::certify_path;
use crate::input::InputError;
use crate::model::{Chain, Gains};
use crate::sim::{RunVerdict, force_reduction, simulate};
use crate::study::{H0Values, Scenario, Study};
use crate::validation::RunRole;
use crate::validation::certificate::{Certificate, certify_scenario};
use crate::validation::closed_loop::sim_setup;
use crate::validation::sampled::{SampledSection, sampled_section_of};
use serde::Serialize;
use std::fmt::{self, Write};
use thiserror::Error;

/// Schema name of the `optimize --json` report.
pub const SCHEMA: &str = "gaincert.optimize.v1";

/// Most times the samples of a failed re-certification are added and the program solved again.
pub const MAX_RESAMPLE_ROUNDS: usize = 3;

/// Per-joint values: one value for every joint, with overrides by joint name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JointValues {
    /// The value of every joint not named in `by_joint`.
    pub all: Option<f64>,
    /// `(joint name, value)` overrides.
    pub by_joint: Vec<(String, f64)>,
}

impl JointValues {
    /// The values in chain order. `source` names the input in messages (e.g. `--kp-min`).
    pub fn resolve(&self, chain: &Chain, source: &str) -> Result<Vec<f64>, InputError> {
        let names = chain.joint_names();
        for (i, (j, _)) in self.by_joint.iter().enumerate() {
            if chain.joint_index(j).is_none() {
                return Err(InputError::new(
                    source,
                    None,
                    format!("`{j}` is not a joint of the chain (joints: {})", names.join(", ")),
                ));
            }
            if self.by_joint[..i].iter().any(|(k, _)| k == j) {
                return Err(InputError::new(source, None, format!("joint `{j}` is given twice")));
            }
        }
        names
            .iter()
            .map(|n| {
                self.by_joint
                    .iter()
                    .find(|(j, _)| j == n)
                    .map(|(_, v)| *v)
                    .or(self.all)
                    .ok_or_else(|| {
                        InputError::new(
                            source,
                            None,
                            format!(
                                "no value for joint `{n}`: give one value for every joint or JOINT=VALUE for each (joints: {})",
                                names.join(", ")
                            ),
                        )
                    })
            })
            .collect()
    }
}

/// The requested Cartesian compliance C* from a flat list of m (the diagonal) or m² (the full
/// matrix, row by row) values in m/N, for an m-dimensional task space. `source` names the input.
pub fn target_from_values(values: &[f64], task_dim: usize, source: &str) -> Result<TargetCompliance, InputError> {
    let m = task_dim;
    if values.len() == m {
        Ok(TargetCompliance::Diagonal(values.to_vec()))
    } else if values.len() == m * m {
        Ok(TargetCompliance::Full(values.chunks(m).map(<[f64]>::to_vec).collect()))
    } else {
        Err(InputError::new(
            source,
            None,
            format!(
                "expected {m} values (the diagonal of C*, m/N) or {} (the full C*, row by row) for the {m}-dimensional task space, got {}",
                m * m,
                values.len()
            ),
        ))
    }
}

/// What happens to the damping gains Kv.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KvPolicy {
    /// Kv_i = Kv_i⁰·√(Kp_i/Kp_i⁰): each joint keeps its damping ratio ([`rescale_kv`]).
    Rescale,
    /// Kv is left as in the study.
    Keep,
}

/// What to synthesise for a study.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineOptions {
    /// The compensator gain to certify, H0_req (m/N), > 0.
    pub h0_req_m_per_n: f64,
    /// Relative margin ≥ 0 the optimiser enforces at the samples: σmin(S_k) ≥ (1 + margin)·H0_req.
    /// The re-certification needs it above the certificate's gap (its tolerance, 0.1 % by default).
    pub margin: f64,
    /// What to minimise.
    pub objective: Objective,
    /// Diagonal or full compliance.
    pub structure: Structure,
    /// C* for [`Objective::Target`].
    pub target: Option<TargetCompliance>,
    /// Lower gain bounds in chain order (N·m/rad or N/m).
    pub kp_min_nm_per_rad: Vec<f64>,
    /// Upper gain bounds in chain order (N·m/rad or N/m).
    pub kp_max_nm_per_rad: Vec<f64>,
    /// Rescale or keep Kv.
    pub kv: KvPolicy,
    /// Run the closed-loop validation (when the study has `environment` and `simulation`).
    pub validate: bool,
    /// Solver settings.
    pub solver: SolverOptions,
}

/// One joint's gains before and after.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointGains {
    /// Joint name.
    pub joint: String,
    /// The study's Kp (N·m/rad or N/m).
    pub kp0_nm_per_rad: f64,
    /// The synthesised Kp, clamped into the bounds (the solver meets them to ~1e-8 relative); for
    /// a full structure the diagonal of the coupled Kp.
    pub kp_nm_per_rad: f64,
    /// Lower bound given (N·m/rad).
    pub kp_min_nm_per_rad: f64,
    /// Upper bound given (N·m/rad).
    pub kp_max_nm_per_rad: f64,
    /// The study's Kv (N·m·s/rad or N·s/m).
    pub kv0_nm_s_per_rad: f64,
    /// The new Kv.
    pub kv_nm_s_per_rad: f64,
    /// The joint cannot influence S on the trajectory (or its bounds coincide): its compliance
    /// was fixed, not optimised.
    pub fixed: bool,
}

/// The re-certification of the synthesised gains through the normal certificate path.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recertification {
    /// The H0 certified (H0_req, m/N).
    pub h0_m_per_n: f64,
    /// Whether eq. (19) certifies it: H0 < the guaranteed lower bound.
    pub certified: bool,
    /// Smallest σmin(S) over the certificate's samples (m/N).
    pub inf_sigma_min_s: f64,
    /// Guaranteed lower bound of inf σmin(S) over the whole trajectory (m/N).
    pub inf_sigma_min_s_lower_bound: f64,
    /// Bound / H0 − 1: the margin that holds over the whole path.
    pub certified_margin_relative: f64,
    /// Guaranteed upper bound of sup σmax(S) (m/N).
    pub sup_sigma_max_s_upper_bound: f64,
    /// Samples of the certificate.
    pub samples: usize,
    /// Whether its refinement reached the tolerance.
    pub converged: bool,
    /// The certificate's verdict line.
    pub message: String,
}

/// The closed-loop check of the new gains.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimCheck {
    /// H0 simulated (H0_req, m/N).
    pub h0_m_per_n: f64,
    /// The simulation's verdict.
    pub verdict: RunVerdict,
    /// The classifier's explanation.
    pub explanation: String,
    /// Mean normal force in the steady window (N).
    pub mean_steady_normal_force_n: Option<f64>,
    /// Verdict of the same gains with H0 = 0.
    pub baseline_verdict: RunVerdict,
    /// 1 − mean steady force / the H0 = 0 run's.
    pub force_reduction: Option<f64>,
    /// Warnings of the run.
    pub warnings: Vec<String>,
    /// The sampled-data certificate of the new gains at H0_req (the gate of `certify` and
    /// `check` for such studies).
    pub sampled: SampledCheck,
}

/// The sampled-data verdict of the synthesised gains.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampledCheck {
    /// Whether H0_req is certified for the sampled loop (true without commanded contact).
    pub certified: bool,
    /// Why not.
    pub reason: Option<String>,
    /// The largest sampled-certified H0 of the new gains (m/N); `None` without contact or when
    /// none is.
    pub max_certified_h0_m_per_n: Option<f64>,
    /// The frozen-time predicted boundary (m/N; a prediction, not a certificate).
    pub predicted_boundary_m_per_n: Option<f64>,
}

impl SampledCheck {
    fn of(s: &SampledSection) -> Self {
        let proposed = s.requested.first();
        Self {
            certified: s.proposed_certified(),
            reason: proposed
                .and_then(|v| v.reason.as_ref())
                .map(|r| r.describe())
                .or_else(|| s.note.clone()),
            max_certified_h0_m_per_n: s.max_certified.as_ref().and_then(|m| m.certified_h0_m_per_n),
            predicted_boundary_m_per_n: s.predicted_boundary.and_then(|b| b.stable_h0_m_per_n),
        }
    }
}

/// Whether and how the validation ran.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum ValidationOutcome {
    /// Simulated.
    Run(SimCheck),
    /// Not simulated.
    Skipped {
        /// Why.
        reason: String,
    },
}

/// The outcome of a solved request (`optimize --json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OptimizeReport {
    /// Always [`SCHEMA`].
    pub schema: &'static str,
    /// gaincert version.
    pub tool_version: &'static str,
    /// Study name.
    pub study: String,
    /// SHA-256 over the study's input files.
    pub inputs_sha256: String,
    /// Task space name.
    pub task_space: &'static str,
    /// H0_req (m/N).
    pub h0_req_m_per_n: f64,
    /// Relative margin enforced at the samples.
    pub margin: f64,
    /// c = (1 + margin)·H0_req (m/N).
    pub sigma_required_m_per_n: f64,
    /// Objective.
    pub objective: Objective,
    /// Compliance structure.
    pub structure: Structure,
    /// C* (target objective).
    pub target: Option<TargetCompliance>,
    /// Kv rescaled or kept.
    pub kv_policy: KvPolicy,
    /// Samples of the certificate of the study's gains (the first program's samples).
    pub samples_initial: usize,
    /// Samples of the last program (with those added by re-solves).
    pub samples_final: usize,
    /// Re-solves after a failed re-certification.
    pub resample_rounds: usize,
    /// The optimiser's solution (last program).
    pub solution: Solution,
    /// Gains per joint, chain order.
    pub gains: Vec<JointGains>,
    /// The re-certification (absent for a full structure).
    pub recertification: Option<Recertification>,
    /// Why the re-certification is missing or failed, and what to do.
    pub recertification_note: Option<String>,
    /// The closed-loop validation.
    pub validation: ValidationOutcome,
    /// Optimised, re-certified and (if run) validated: stable in the simulation and certified
    /// for the sampled controller.
    pub passed: bool,
    /// One-line verdict.
    pub verdict: String,
}

/// An infeasible request and what is achievable.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Infeasible {
    /// H0_req (m/N).
    pub h0_req_m_per_n: f64,
    /// Relative margin requested.
    pub margin: f64,
    /// c = (1 + margin)·H0_req (m/N).
    pub sigma_required_m_per_n: f64,
    /// Samples of the program.
    pub samples: usize,
    /// The largest certifiable σmin over the samples, by the solver (and its closed form).
    pub max_over_samples: MaxCertifiable,
    /// Guaranteed lower bound of inf σmin(S) over the whole trajectory at Kp = Kp_min (m/N): the
    /// largest H0 certifiable by eq. (19) within the bounds, with no margin.
    pub guaranteed_sigma_min_m_per_n: f64,
    /// The largest H0 certifiable within the bounds with the margin: guaranteed σmin / (1 + margin).
    pub guaranteed_h0_max_m_per_n: f64,
    /// The gains attaining it, Kp_min, by joint (N·m/rad).
    pub kp_min_nm_per_rad: Vec<(String, f64)>,
}

impl fmt::Display for Infeasible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "infeasible: no gains within Kp_min ≤ Kp ≤ Kp_max certify H0 = {} m/N with margin {} (σmin(S) ≥ {:.6e} m/N \
             needed); the largest H0 certifiable within the gain bounds is {:.6e} m/N with that margin ({:.6e} m/N \
             with none), at the most compliant gains Kp = Kp_min (guaranteed over the trajectory; over the {} samples \
             the solver's largest σmin is {:.6e} m/N)",
            self.h0_req_m_per_n,
            self.margin,
            self.sigma_required_m_per_n,
            self.guaranteed_h0_max_m_per_n,
            self.guaranteed_sigma_min_m_per_n,
            self.samples,
            self.max_over_samples.sigma_min_m_per_n
        )
    }
}

/// Why no report was produced.
#[derive(Debug, Error)]
pub enum PipelineError {
    /// Bad input (files, values).
    #[error(transparent)]
    Input(#[from] InputError),
    /// The optimiser refused the request or failed (other than infeasibility).
    #[error(transparent)]
    Optimize(OptimizeError),
    /// No admissible gains certify the request.
    #[error("{0}")]
    Infeasible(Box<Infeasible>),
}

impl PipelineError {
    /// Whether the error is bad input (exit code 2) rather than an unmet request (exit code 1).
    pub fn is_input_error(&self) -> bool {
        match self {
            PipelineError::Input(_) => true,
            PipelineError::Optimize(e) => e.is_input_error(),
            PipelineError::Infeasible(_) => false,
        }
    }
}

/// Joint positions at the times `ts` of the study's trajectory.
fn configurations(study: &Study, ts: &[f64]) -> Vec<Vec<f64>> {
    let traj = &study.trajectory.trajectory;
    ts.iter()
        .map(|&t| {
            let mut q = vec![0.0; study.chain.dof()];
            traj.position(t, &mut q);
            q
        })
        .collect()
}

/// Sorted union of two time lists, duplicates (within 1e-12 of the duration) removed.
fn merge_times(a: &mut Vec<f64>, b: impl IntoIterator<Item = f64>, duration_s: f64) {
    a.extend(b);
    a.sort_by(f64::total_cmp);
    let tol = 1e-12 * duration_s.abs().max(1e-300);
    a.dedup_by(|x, y| (*x - *y).abs() <= tol);
}

/// What stays fixed across the pipeline's re-solves.
struct Pipeline<'a> {
    opts: &'a PipelineOptions,
    /// The study's own question with H0_req as the only H0: the re-certification certifies
    /// exactly H0_req.
    scenario: Scenario<'a>,
    names: Vec<String>,
    kp0: Vec<f64>,
    kv0: Vec<f64>,
    samples_initial: usize,
}

/// The parts of the report that a solve decides.
struct Decided {
    solution: Solution,
    gains: Vec<JointGains>,
    recertification: Option<Recertification>,
    note: Option<String>,
    validation: ValidationOutcome,
    passed: bool,
    verdict: String,
    samples_final: usize,
    resample_rounds: usize,
}

/// Runs the pipeline on a loaded study (its gains are the reference Kp⁰, Kv⁰).
pub fn run(study: &Study, opts: &PipelineOptions) -> Result<OptimizeReport, PipelineError> {
    let request = Request {
        h0_req_m_per_n: opts.h0_req_m_per_n,
        margin: opts.margin,
        objective: opts.objective,
        structure: opts.structure,
        kp_min_nm_per_rad: opts.kp_min_nm_per_rad.clone(),
        kp_max_nm_per_rad: opts.kp_max_nm_per_rad.clone(),
        w0_rad_per_nm: study.gains.compliance(),
        target: opts.target.clone(),
        options: opts.solver,
    };
    validate_request(&study.chain, &request).map_err(PipelineError::Optimize)?;
    let traj = &study.trajectory.trajectory;
    let duration_s = traj.t_end_s() - traj.t_start_s();
    let study_scenario = study.scenario();
    let pc0 = certify_path(&study.chain, &study_scenario.problem(), traj, &study.settings);
    let mut times: Vec<f64> = pc0.samples.iter().map(|s| s.t_s).collect();
    let p = Pipeline {
        opts,
        scenario: study_scenario.with_h0(H0Values {
            proposed_m_per_n: opts.h0_req_m_per_n,
            compare_m_per_n: Vec::new(),
        }),
        names: study.chain.joint_names().iter().map(|s| s.to_string()).collect(),
        kp0: study.gains.kp_nm_per_rad.clone(),
        kv0: study.gains.kv_nm_s_per_rad.clone(),
        samples_initial: times.len(),
    };
    let mut resample_rounds = 0;
    loop {
        let qs = configurations(study, &times);
        let sol = match optimize(&study.chain, &study.task, &qs, &request) {
            Ok(s) => s,
            Err(OptimizeError::Infeasible { max, .. }) => {
                return Err(infeasible(study, opts, *max, qs.len()));
            }
            Err(e) => return Err(PipelineError::Optimize(e)),
        };
        let (kp, kv) = p.written_gains(&sol);
        let gains = p.joint_gains(&sol, &kp, &kv);
        if opts.structure == Structure::Full {
            return Ok(p.report(p.full_structure(sol, gains, times.len(), resample_rounds)));
        }
        let scenario = p.scenario.clone().with_gains(Gains {
            kp_nm_per_rad: kp,
            kv_nm_s_per_rad: kv,
        });
        let (pc, cert) = certify_scenario(&scenario);
        let certified = cert.verdict.proposed_certified;
        let c = sol.sigma_required_m_per_n;
        let violated = pc.samples.iter().any(|s| s.m.sigma_min_s < c * (1.0 - CHECK_TOLERANCE));
        if !certified && violated && resample_rounds < MAX_RESAMPLE_ROUNDS {
            merge_times(&mut times, pc.samples.iter().map(|s| s.t_s), duration_s);
            resample_rounds += 1;
            continue;
        }
        let note = (!certified).then(|| p.not_recertified_note(&cert, c, violated, resample_rounds));
        let validation = p.validation(&scenario, certified)?;
        let lb = cert.sensitivity.inf_sigma_min_s_lower_bound;
        let (passed, verdict) = p.verdict(certified, &validation, lb);
        return Ok(p.report(Decided {
            solution: sol,
            gains,
            recertification: Some(p.recertification(&cert)),
            note,
            validation,
            passed,
            verdict,
            samples_final: times.len(),
            resample_rounds,
        }));
    }
}

impl Pipeline<'_> {
    /// The gains as written. The solver meets the bounds to its tolerance (~1e-8 relative);
    /// the written gains meet them exactly (diagonal structure; the re-certification uses
    /// these gains). Kv is rescaled or kept.
    fn written_gains(&self, sol: &Solution) -> (Vec<f64>, Vec<f64>) {
        let o = self.opts;
        let kp: Vec<f64> = match o.structure {
            Structure::Diagonal => (0..self.names.len())
                .map(|i| sol.kp_nm_per_rad[i].clamp(o.kp_min_nm_per_rad[i], o.kp_max_nm_per_rad[i]))
                .collect(),
            Structure::Full => sol.kp_nm_per_rad.clone(),
        };
        let kv = match o.kv {
            KvPolicy::Rescale => rescale_kv(&self.kv0, &self.kp0, &kp),
            KvPolicy::Keep => self.kv0.clone(),
        };
        (kp, kv)
    }

    /// The per-joint gains table of the report.
    fn joint_gains(&self, sol: &Solution, kp: &[f64], kv: &[f64]) -> Vec<JointGains> {
        let o = self.opts;
        (0..self.names.len())
            .map(|i| JointGains {
                joint: self.names[i].clone(),
                kp0_nm_per_rad: self.kp0[i],
                kp_nm_per_rad: kp[i],
                kp_min_nm_per_rad: o.kp_min_nm_per_rad[i],
                kp_max_nm_per_rad: o.kp_max_nm_per_rad[i],
                kv0_nm_s_per_rad: self.kv0[i],
                kv_nm_s_per_rad: kv[i],
                fixed: sol.fixed_joints.contains(&i),
            })
            .collect()
    }

    /// A full (coupled) Kp: reported, sample-checked by the optimiser, neither re-certified nor
    /// simulated.
    fn full_structure(&self, sol: Solution, gains: Vec<JointGains>, samples: usize, resample_rounds: usize) -> Decided {
        let note = "a coupled (full) Kp cannot be written as per-joint PD gains and the guaranteed certificate \
                    analyses per-joint gains: the solution is checked at the optimiser's samples only, not \
                    re-certified over the trajectory nor simulated"
            .to_string();
        let verdict = format!(
            "NOT RE-CERTIFIED: full Kp synthesised (objective {:.6e} {}), checked at {samples} samples only",
            sol.objective_value,
            self.opts.objective.unit(),
        );
        Decided {
            solution: sol,
            gains,
            recertification: None,
            note: Some(note),
            validation: ValidationOutcome::Skipped {
                reason: "the solution is a coupled Kp".into(),
            },
            passed: false,
            verdict,
            samples_final: samples,
            resample_rounds,
        }
    }

    /// The re-certification section from the certificate of the synthesised gains.
    fn recertification(&self, cert: &Certificate) -> Recertification {
        let h0 = self.opts.h0_req_m_per_n;
        let lb = cert.sensitivity.inf_sigma_min_s_lower_bound;
        Recertification {
            h0_m_per_n: h0,
            certified: cert.verdict.proposed_certified,
            inf_sigma_min_s: cert.sensitivity.inf_sigma_min_s,
            inf_sigma_min_s_lower_bound: lb,
            certified_margin_relative: lb / h0 - 1.0,
            sup_sigma_max_s_upper_bound: cert.sensitivity.sup_sigma_max_s_upper_bound,
            samples: cert.refinement.samples,
            converged: cert.refinement.converged,
            message: cert.verdict.message.clone(),
        }
    }

    /// Why the synthesised gains are not re-certified, and what to do.
    fn not_recertified_note(&self, cert: &Certificate, c: f64, violated: bool, resample_rounds: usize) -> String {
        let lb = cert.sensitivity.inf_sigma_min_s_lower_bound;
        if violated {
            format!(
                "σmin(S) < c = {c:.6e} m/N between the optimiser's samples after {resample_rounds} re-solves with the \
                 certificate's samples added"
            )
        } else {
            format!(
                "every certificate sample has σmin(S) ≥ c = {c:.6e} m/N, but the guaranteed bound {lb:.6e} m/N is within \
                 the certificate's gap ({:.3} %) of the sampled minimum: the margin {} is too small; use a margin \
                 above the study's certificate tolerance ({})",
                100.0 * cert.sensitivity.gap_relative,
                self.opts.margin,
                self.scenario.settings().tolerance
            )
        }
    }

    /// The closed-loop validation of re-certified gains: H0_req and H0 = 0 (for the force
    /// reduction), when requested and the study has the simulation sections.
    fn validation(&self, scenario: &Scenario, certified: bool) -> Result<ValidationOutcome, PipelineError> {
        let study = scenario.study();
        let skipped = |reason: &str| ValidationOutcome::Skipped { reason: reason.into() };
        if !certified {
            return Ok(skipped("the gains are not re-certified"));
        }
        if !self.opts.validate {
            return Ok(skipped("not requested"));
        }
        if study.environment.is_none() || study.simulation.is_none() {
            return Ok(skipped("the study has no `environment` and `simulation` sections"));
        }
        let setup = sim_setup(scenario)?;
        let h0 = self.opts.h0_req_m_per_n;
        let (run, base_run) = rayon::join(|| simulate(&setup, h0), || simulate(&setup, 0.0));
        let sampled = sampled_section_of(&setup, &study.wall_ranges, &[(h0, RunRole::Proposed)])
            .map_err(|e| InputError::new(&study.path, None, format!("sampled-data certificate: {e}")))?;
        Ok(ValidationOutcome::Run(SimCheck {
            h0_m_per_n: h0,
            verdict: run.report.verdict,
            explanation: run.report.explanation.clone(),
            mean_steady_normal_force_n: run.report.metrics.mean_steady_normal_force_n,
            baseline_verdict: base_run.report.verdict,
            force_reduction: force_reduction(&base_run, &run),
            warnings: run.warnings.clone(),
            sampled: SampledCheck::of(&sampled),
        }))
    }

    /// Whether the pipeline passed, and its one-line verdict.
    fn verdict(&self, certified: bool, validation: &ValidationOutcome, lb: f64) -> (bool, String) {
        let h0 = self.opts.h0_req_m_per_n;
        let stable = match validation {
            ValidationOutcome::Run(s) => Some(s.verdict == RunVerdict::Stable),
            ValidationOutcome::Skipped { .. } => None,
        };
        let sampled = match validation {
            ValidationOutcome::Run(s) => Some(&s.sampled),
            ValidationOutcome::Skipped { .. } => None,
        };
        let verdict = match (certified, validation) {
            (false, _) => format!(
                "NOT RE-CERTIFIED: H0 = {h0} m/N ≥ {lb:.6e} m/N, the guaranteed inf σmin(S) of the synthesised gains"
            ),
            (true, ValidationOutcome::Run(s)) if s.verdict != RunVerdict::Stable => format!(
                "RE-CERTIFIED, VALIDATION FAILED: H0 = {h0} m/N < {lb:.6e} m/N, but the closed-loop simulation at H0 is {:?}",
                s.verdict
            ),
            (true, ValidationOutcome::Run(s)) if !s.sampled.certified => format!(
                "RE-CERTIFIED BY EQ. (19) ONLY: H0 = {h0} m/N < {lb:.6e} m/N and the closed-loop simulation at H0 is stable, \
                 but H0 is not certified for the sampled controller ({}; {})",
                s.sampled.reason.as_deref().unwrap_or("not certified"),
                largest_sampled(&s.sampled)
            ),
            (true, ValidationOutcome::Run(s)) => format!(
                "OPTIMISED, RE-CERTIFIED AND VALIDATED: H0 = {h0} m/N < {lb:.6e} m/N (guaranteed inf σmin(S)), certified for \
                 the sampled controller ({}), and the closed-loop simulation at H0 is stable",
                largest_sampled(&s.sampled)
            ),
            (true, ValidationOutcome::Skipped { reason }) => format!(
                "OPTIMISED AND RE-CERTIFIED: H0 = {h0} m/N < {lb:.6e} m/N (guaranteed inf σmin(S)); validation not run: {reason}"
            ),
        };
        let sampled_ok = sampled.is_none_or(|s| s.certified);
        (certified && stable != Some(false) && sampled_ok, verdict)
    }

    /// The report.
    fn report(&self, d: Decided) -> OptimizeReport {
        let o = self.opts;
        let study = self.scenario.study();
        OptimizeReport {
            schema: SCHEMA,
            tool_version: env!("CARGO_PKG_VERSION"),
            study: study.name.clone(),
            inputs_sha256: study.inputs.combined_sha256(),
            task_space: study.task.name(),
            h0_req_m_per_n: o.h0_req_m_per_n,
            margin: o.margin,
            sigma_required_m_per_n: d.solution.sigma_required_m_per_n,
            objective: o.objective,
            structure: o.structure,
            target: o.target.clone(),
            kv_policy: o.kv,
            samples_initial: self.samples_initial,
            samples_final: d.samples_final,
            resample_rounds: d.resample_rounds,
            solution: d.solution,
            gains: d.gains,
            recertification: d.recertification,
            recertification_note: d.note,
            validation: d.validation,
            passed: d.passed,
            verdict: d.verdict,
        }
    }
}

/// The largest sampled-certified H0, in words.
fn largest_sampled(s: &SampledCheck) -> String {
    match (s.max_certified_h0_m_per_n, &s.reason) {
        (Some(h), _) => format!("the largest sampled-certified H0 of these gains is {h:.4e} m/N"),
        (None, Some(r)) if s.certified => r.clone(),
        (None, _) => "no H0 is certified for the sampled loop with these gains".into(),
    }
}

/// The infeasible outcome: the solver's largest σmin over the samples and the guaranteed one of
/// the most compliant admissible gains.
fn infeasible(study: &Study, opts: &PipelineOptions, max: MaxCertifiable, samples: usize) -> PipelineError {
    let most_compliant = study.scenario().with_gains(Gains {
        kp_nm_per_rad: opts.kp_min_nm_per_rad.clone(),
        kv_nm_s_per_rad: study.gains.kv_nm_s_per_rad.clone(),
    });
    let pc = certify_path(
        &study.chain,
        &most_compliant.problem(),
        &study.trajectory.trajectory,
        &study.settings,
    );
    let lb = pc.lower_bound_sigma_min_s();
    PipelineError::Infeasible(Box::new(Infeasible {
        h0_req_m_per_n: opts.h0_req_m_per_n,
        margin: opts.margin,
        sigma_required_m_per_n: (1.0 + opts.margin) * opts.h0_req_m_per_n,
        samples,
        max_over_samples: max,
        guaranteed_sigma_min_m_per_n: lb,
        guaranteed_h0_max_m_per_n: lb / (1.0 + opts.margin),
        kp_min_nm_per_rad: study
            .chain
            .joint_names()
            .iter()
            .map(|s| s.to_string())
            .zip(opts.kp_min_nm_per_rad.iter().copied())
            .collect(),
    }))
}

/// A JSON number (shortest representation that reads back to the same f64).
fn num(x: f64) -> String {
    serde_json::to_string(&x).unwrap_or_else(|_| format!("{x:?}"))
}

/// Provenance line for the written files.
fn provenance(r: &OptimizeReport) -> String {
    let kv = match r.kv_policy {
        KvPolicy::Rescale => "Kv rescaled to keep each joint's damping ratio (Kv = Kv0·sqrt(Kp/Kp0))",
        KvPolicy::Keep => "Kv kept as in the study",
    };
    let cert = r
        .recertification
        .as_ref()
        .map(|c| {
            format!(
                "re-certified: guaranteed inf sigma_min(S) >= {:e} m/N over the trajectory",
                c.inf_sigma_min_s_lower_bound
            )
        })
        .unwrap_or_else(|| "not re-certified".into());
    format!(
        "gaincert {} optimize, study `{}`: {} gains certifying H0 = {} m/N with margin {} ({}); {kv}; {cert}",
        r.tool_version,
        r.study,
        r.objective.name(),
        r.h0_req_m_per_n,
        r.margin,
        r.inputs_sha256.get(..12).unwrap_or(&r.inputs_sha256)
    )
}

/// The gains as a gaincert gains JSON file (`{"comment", "kp", "kv"}`, joints in chain order;
/// loads with [`crate::model::gains::load_json`]). `None` for a full structure, which per-joint
/// gains cannot represent.
pub fn gains_json(r: &OptimizeReport) -> Option<String> {
    if r.structure != Structure::Diagonal {
        return None;
    }
    let section = |f: &dyn Fn(&JointGains) -> f64| {
        let items: Vec<String> = r
            .gains
            .iter()
            .map(|g| format!("{}: {}", num_key(&g.joint), num(f(g))))
            .collect();
        format!("{{ {} }}", items.join(", "))
    };
    Some(format!(
        "{{\n  \"comment\": {},\n  \"kp\": {},\n  \"kv\": {}\n}}\n",
        serde_json::to_string(&provenance(r)).unwrap_or_else(|_| "\"\"".into()),
        section(&|g| g.kp_nm_per_rad),
        section(&|g| g.kv_nm_s_per_rad)
    ))
}

/// A JSON string literal for a key.
fn num_key(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| format!("\"{s}\""))
}

/// A YAML scalar for a name: bare when it is a plain identifier, else double-quoted (JSON
/// escapes are valid YAML double-quoted escapes).
fn yaml_key(s: &str) -> String {
    let plain = s.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if plain { s.to_string() } else { num_key(s) }
}

/// The gains as a ros2_control parameter file with one controller's `gains` block
/// (`<controller>.ros__parameters.gains.<joint>.{p, d}`, p = Kp and d = Kv of an effort-interface
/// PD loop), as `gaincert check --gains` reads it. `None` for a full structure.
pub fn ros2_yaml(r: &OptimizeReport, controller: &str) -> Option<String> {
    if r.structure != Structure::Diagonal {
        return None;
    }
    let mut s = String::new();
    let _ = writeln!(s, "# {}", provenance(r).replace('\n', " "));
    let _ = writeln!(
        s,
        "# p = Kp (N m/rad), d = Kv (N m s/rad) for an effort command interface; merge the gains block into the controller's parameters."
    );
    let _ = writeln!(s, "{}:\n  ros__parameters:\n    gains:", yaml_key(controller));
    for g in &r.gains {
        let _ = writeln!(
            s,
            "      {}: {{p: {}, d: {}}}",
            yaml_key(&g.joint),
            num(g.kp_nm_per_rad),
            num(g.kv_nm_s_per_rad)
        );
    }
    Some(s)
}

/// What the objective value means, for the summary.
fn objective_line(r: &OptimizeReport) -> String {
    let v = r.solution.objective_value;
    match r.objective {
        Objective::Stiffest => format!("stiffest: sup_k σmax(S_k) = {v:.6e} m/N (the worst-case Cartesian compliance)"),
        Objective::Nominal => format!(
            "nominal: Σ_i Kp0_i/Kp_i = {v:.6} ({} = the study's gains; the relative softening summed over joints)",
            r.gains.len()
        ),
        Objective::Target => format!(
            "target: Σ_k ‖S_k − C*‖_F = {v:.6e} m/N over {} samples",
            r.samples_final
        ),
    }
}

/// The human summary of a report.
pub fn summary_text(r: &OptimizeReport) -> String {
    let mut s = String::new();
    let sol = &r.solution;
    let _ = writeln!(
        s,
        "gaincert {} optimize — study `{}`, task {}",
        r.tool_version, r.study, r.task_space
    );
    let _ = writeln!(
        s,
        "request: certify H0 = {} m/N with margin {} % (σmin(S_k) ≥ c = {:.6e} m/N at every sample), objective {}, {} Kp",
        r.h0_req_m_per_n,
        100.0 * r.margin,
        r.sigma_required_m_per_n,
        r.objective.name(),
        match r.structure {
            Structure::Diagonal => "diagonal",
            Structure::Full => "full (coupled)",
        }
    );
    let added = if r.resample_rounds > 0 {
        format!(
            ", {} after {} re-solves with the re-certification's samples added",
            r.samples_final, r.resample_rounds
        )
    } else {
        String::new()
    };
    let _ = writeln!(
        s,
        "samples: {} (the certificate's refined samples for the study's gains){added}",
        r.samples_initial
    );
    let _ = writeln!(
        s,
        "solver: {:?}, {} iterations in {} programs (last over {} of {} samples), solve {:.3} s, total {:.3} s, relative duality gap {:.1e}, {}",
        sol.status,
        sol.iterations,
        sol.rounds,
        sol.working_samples,
        r.samples_final,
        sol.solve_time_s,
        sol.total_time_s,
        sol.duality_gap_relative,
        LAPACK_PROVIDER
    );
    let _ = writeln!(
        s,
        "  independent eigen re-check at every sample: min λmin(S_k)/c = {:.9}, max λmax = {:.6e} m/N",
        sol.min_eig_check.min_ratio, sol.min_eig_check.max_lambda_max_m_per_n
    );
    let _ = writeln!(s, "objective {}", objective_line(r));
    let _ = writeln!(
        s,
        "\n{:>16} {:>10} {:>10} {:>14} {:>14} {:>14} {:>14}",
        "joint", "Kp_min", "Kp_max", "Kp0 N·m/rad", "Kp N·m/rad", "Kv0 N·m·s/rad", "Kv N·m·s/rad"
    );
    for g in &r.gains {
        let _ = writeln!(
            s,
            "{:>16} {:>10} {:>10} {:>14.6} {:>14.6} {:>14.6} {:>14.6}{}",
            g.joint,
            g.kp_min_nm_per_rad,
            g.kp_max_nm_per_rad,
            g.kp0_nm_per_rad,
            g.kp_nm_per_rad,
            g.kv0_nm_s_per_rad,
            g.kv_nm_s_per_rad,
            if g.fixed { "  (fixed: no influence on S)" } else { "" }
        );
    }
    if let Some(kp) = &sol.kp_full_nm_per_rad {
        let _ = writeln!(s, "coupled Kp (N·m/rad), row by row:");
        for row in kp {
            let cells: Vec<String> = row.iter().map(|x| format!("{x:>14.6}")).collect();
            let _ = writeln!(s, "  {}", cells.join(" "));
        }
    }
    let _ = writeln!(
        s,
        "{}",
        match r.kv_policy {
            KvPolicy::Rescale =>
                "Kv rescaled to keep each joint's damping ratio: Kv = Kv0·√(Kp/Kp0) (--keep-kv keeps Kv0)",
            KvPolicy::Keep => "Kv kept as in the study (not rescaled: the damping ratios change with Kp)",
        }
    );
    match &r.recertification {
        Some(c) => {
            let _ = writeln!(
                s,
                "\nre-certification (guaranteed bound over the whole trajectory, {} samples{}): {}",
                c.samples,
                if c.converged { "" } else { ", tolerance not reached" },
                c.message
            );
            let _ = writeln!(
                s,
                "  inf σmin(S): sampled {:.6e}, guaranteed ≥ {:.6e} m/N; margin over H0 that holds on the whole path {:.3} %",
                c.inf_sigma_min_s,
                c.inf_sigma_min_s_lower_bound,
                100.0 * c.certified_margin_relative
            );
        }
        None => {
            let _ = writeln!(s, "\nre-certification: not run");
        }
    }
    if let Some(n) = &r.recertification_note {
        let _ = writeln!(s, "  note: {n}");
    }
    validation_text(&mut s, &r.validation);
    let _ = writeln!(s, "\n{}", r.verdict);
    s
}

/// The summary's validation lines: the closed-loop run and the sampled-data certificate.
fn validation_text(s: &mut String, validation: &ValidationOutcome) {
    match validation {
        ValidationOutcome::Run(v) => {
            let pct = v
                .force_reduction
                .map(|x| format!("{:.1} %", 100.0 * x))
                .unwrap_or_else(|| "—".into());
            let _ = writeln!(
                s,
                "validation (closed-loop simulation at H0 = {} m/N with the new gains): {:?} — {}",
                v.h0_m_per_n, v.verdict, v.explanation
            );
            let _ = writeln!(
                s,
                "  mean steady normal force {}, reduction against H0 = 0 with the same gains ({:?}): {pct}",
                v.mean_steady_normal_force_n
                    .map(|f| format!("{f:.2} N"))
                    .unwrap_or_else(|| "—".into()),
                v.baseline_verdict
            );
            let _ = writeln!(
                s,
                "  sampled-data certificate of the new gains at H0 = {} m/N: {}; {}",
                v.h0_m_per_n,
                if v.sampled.certified {
                    "certified"
                } else {
                    "NOT certified"
                },
                largest_sampled(&v.sampled)
            );
            for w in &v.warnings {
                let _ = writeln!(s, "  warning: {w}");
            }
        }
        ValidationOutcome::Skipped { reason } => {
            let _ = writeln!(s, "validation not run: {reason}");
        }
    }
}

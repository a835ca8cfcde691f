//! The certificate document (`"schema": "gaincert.certificate.v1"`): what `certify` concludes
//! for a study, with every number in SI units (m/N for S and H0, N/m for V, rad for joint
//! distances) and the SHA-256 of every input.

use super::RunRole;
use crate::analysis::certify::{PathCertificate, Protected, certify_path};
use crate::input::InputFile;
use crate::study::Scenario;
use crate::trajectory::BuiltTrajectory;
use serde::Serialize;
use std::collections::BTreeMap;

/// Schema name of the certificate JSON.
pub const SCHEMA: &str = "gaincert.certificate.v1";

/// The certificate.
#[derive(Debug, Clone, Serialize)]
pub struct Certificate {
    /// Always [`SCHEMA`].
    pub schema: &'static str,
    /// gaincert version that produced it.
    pub tool_version: &'static str,
    /// SHA-256 over the input files' hashes and paths, in reading order.
    pub inputs_sha256: String,
    /// Each input file and its SHA-256.
    pub inputs: Vec<InputFile>,
    /// Study name.
    pub study: String,
    /// The robot analysed.
    pub robot: RobotInfo,
    /// Task space name (`planar_xy`, `translation`, `full`).
    pub task_space: &'static str,
    /// The commanded trajectory.
    pub trajectory: TrajectoryInfo,
    /// σ(S) over the trajectory.
    pub sensitivity: Sensitivity,
    /// σmax(V), V = S⁻¹.
    pub v: StiffnessV,
    /// Structured small-gain bound along the compensator directions (gaincert's extension).
    pub structured: Structured,
    /// Certified H0 values.
    pub h0: H0Section,
    /// Singular-region margins.
    pub singularity: Singularity,
    /// The refinement.
    pub refinement: Refinement,
    /// One-line verdict for the proposed H0.
    pub verdict: CertificateVerdict,
    /// The sampled-data certificate (criterion `sampled` or `both`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sampled: Option<super::sampled::SampledSection>,
    /// Closed-loop validation (`certify --validate`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validation: Option<super::closed_loop::Validation>,
}

/// Robot summary.
#[derive(Debug, Clone, Serialize)]
pub struct RobotInfo {
    /// Name.
    pub name: String,
    /// Joints in chain order.
    pub joints: Vec<String>,
    /// Base link.
    pub base_link: String,
    /// Tip link.
    pub tip_link: String,
}

/// Trajectory summary.
#[derive(Debug, Clone, Serialize)]
pub struct TrajectoryInfo {
    /// Interpolation scheme.
    pub scheme: String,
    /// Start time (s).
    pub t_start_s: f64,
    /// End time (s).
    pub t_end_s: f64,
    /// Tip path length for Cartesian primitives (m).
    pub cartesian_length_m: Option<f64>,
    /// Largest deviation of the joint spline's tip from the Cartesian primitive (m).
    pub cartesian_max_tip_deviation_m: Option<f64>,
}

/// A point on the trajectory.
#[derive(Debug, Clone, Serialize)]
pub struct PathPoint {
    /// Time (s).
    pub t: f64,
    /// Joint positions by name (rad or m).
    pub q: BTreeMap<String, f64>,
    /// Tip position in the world frame (m).
    pub world_tip_m: [f64; 3],
}

/// σ(S) results (m/N).
#[derive(Debug, Clone, Serialize)]
pub struct Sensitivity {
    /// Smallest σmin(S) over the samples.
    pub inf_sigma_min_s: f64,
    /// Certified lower bound of inf σmin(S) over the whole trajectory.
    pub inf_sigma_min_s_lower_bound: f64,
    /// (sample min − bound)/sample min.
    pub gap_relative: f64,
    /// Where the sample minimum is.
    pub argmin: PathPoint,
    /// Largest σmax(S) over the samples.
    pub sup_sigma_max_s: f64,
    /// Certified upper bound of sup σmax(S).
    pub sup_sigma_max_s_upper_bound: f64,
}

/// σmax(V) (N/m). V = S⁻¹ = J⁻ᵀ Kp J⁻¹; the paper's eqs. (16)–(17) misprint it as Jᵀ Kp J⁻¹.
#[derive(Debug, Clone, Serialize)]
pub struct StiffnessV {
    /// Largest σmax(V) over the samples = 1 / inf σmin(S).
    pub sup_sigma_max_v: f64,
    /// Certified upper bound (null when S may be singular on the path).
    pub sup_sigma_max_v_upper_bound: Option<f64>,
}

/// Structured bound: H0 · sup‖S⁻¹N‖ < 1.
#[derive(Debug, Clone, Serialize)]
pub struct Structured {
    /// Compensator directions (task coordinates, orthonormal).
    pub directions: Vec<Vec<f64>>,
    /// Largest ‖S⁻¹N‖ over the samples (N/m).
    pub sup_gain_n_per_m: f64,
    /// Certified upper bound (null when unbounded).
    pub sup_gain_n_per_m_upper_bound: Option<f64>,
}

/// One requested H0.
#[derive(Debug, Clone, Serialize)]
pub struct RequestedH0 {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// [`RunRole::Proposed`] or [`RunRole::Compare`].
    pub role: RunRole,
    /// Certified by eq. (19): H0 < certified inf σmin(S).
    pub certified: bool,
    /// Certified lower bound of inf σmin(S) minus H0 (m/N).
    pub margin_m_per_n: f64,
    /// Certified by the structured bound: H0 · sup‖S⁻¹N‖ < 1.
    pub certified_structured: bool,
    /// Largest structured-certified H0 minus H0 (m/N).
    pub margin_structured_m_per_n: f64,
    /// Guaranteed joint-space radius (ℓ∞, rad) around the whole trajectory within which eq. (19)
    /// still certifies this H0: margin / Σ_k c_k. Zero when not certified.
    pub radius_rad: f64,
}

/// Certified H0 values (m/N).
#[derive(Debug, Clone, Serialize)]
pub struct H0Section {
    /// Largest certified H0 by eq. (19): every H0 below this value is certified.
    pub max_certified: f64,
    /// Largest certified H0 by the structured bound (≥ `max_certified`).
    pub max_certified_structured: f64,
    /// The proposed H0.
    pub proposed: f64,
    /// Each requested H0 (proposed first).
    pub requested: Vec<RequestedH0>,
}

/// Singular-region margins.
#[derive(Debug, Clone, Serialize)]
pub struct Singularity {
    /// Smallest sampled σmin(J) (m/rad).
    pub min_sigma_min_j: f64,
    /// Certified lower bound of σmin(J) over the trajectory.
    pub min_sigma_min_j_lower_bound: f64,
    /// Where the smallest σmin(J) is.
    pub min_sigma_min_j_at: PathPoint,
    /// Smallest sampled manipulability √det(J Jᵀ).
    pub min_manipulability: f64,
    /// Where it is.
    pub min_manipulability_at: PathPoint,
    /// Guaranteed joint-space distance (ℓ∞, rad) from the trajectory to the nearest singular
    /// configuration: certified min σmin(J) / Σ_k e_k.
    pub margin_rad: f64,
    /// Flag threshold on `margin_rad`.
    pub threshold_rad: f64,
    /// Whether the trajectory comes closer to a singularity than the threshold.
    pub near_singular: bool,
}

/// How the bound was reached.
#[derive(Debug, Clone, Serialize)]
pub struct Refinement {
    /// Samples evaluated.
    pub samples: usize,
    /// Rounds of bisection.
    pub rounds: usize,
    /// Requested relative tolerance.
    pub tolerance: f64,
    /// Whether the tolerance was reached within the budget.
    pub converged: bool,
    /// Lipschitz constants c_k of σmin(S) per joint (m/N per rad).
    pub lipschitz_sigma_s: BTreeMap<String, f64>,
}

impl Certificate {
    /// Whether the certificate's criterion certifies `h0_m_per_n`: eq. (19) (H0 below its
    /// bound), the sampled-data certificate ([`super::sampled::SampledSection::certifies`]; not
    /// certified when the section is missing), or both.
    pub fn certifies(&self, h0_m_per_n: f64) -> bool {
        let eq19 = h0_m_per_n < self.h0.max_certified;
        let sampled = self.sampled.as_ref().is_some_and(|s| s.certifies(h0_m_per_n));
        self.verdict.criterion.passes(eq19, sampled)
    }
}

/// Verdict on the proposed H0.
#[derive(Debug, Clone, Serialize)]
pub struct CertificateVerdict {
    /// The criterion of `proposed_certified`.
    pub criterion: super::sampled::Criterion,
    /// Whether the proposed H0 is certified by the criterion.
    pub proposed_certified: bool,
    /// Whether eq. (19) certifies it.
    pub eq19_certified: bool,
    /// Whether the sampled-data certificate does (when computed).
    pub sampled_certified: Option<bool>,
    /// Explanation.
    pub message: String,
}

fn fin(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// Builds the certificate of a scenario's trajectory `traj` from its path certificate.
pub fn build(scenario: &Scenario, traj: &BuiltTrajectory, pc: &PathCertificate) -> Certificate {
    let chain = scenario.chain();
    let study = scenario.study();
    let names: Vec<String> = chain.joints.iter().map(|j| j.name.clone()).collect();
    let point = |idx: usize| -> PathPoint {
        let s = &pc.samples[idx];
        let mut q = vec![0.0; chain.dof()];
        traj.trajectory.position(s.t_s, &mut q);
        PathPoint {
            t: s.t_s,
            q: names.iter().cloned().zip(q).collect(),
            world_tip_m: s.m.world_tip_m,
        }
    };
    let (imin, smin) = pc.argmin_sigma_min_s();
    let lb = pc.lower_bound_sigma_min_s();
    let (_, smax) = pc.argmax_sigma_max_s();
    let (_, gmax) = pc.argmax_structured();
    let gub = pc.upper_bound_structured();
    let max_struct = if gub.is_finite() && gub > 0.0 { 1.0 / gub } else { 0.0 };
    let l_inf = pc.lipschitz.s_inf_norm();
    let problem = scenario.problem();
    let mut requested = Vec::new();
    let h0 = scenario.h0();
    for (h, role) in std::iter::once((h0.proposed_m_per_n, RunRole::Proposed))
        .chain(h0.compare_m_per_n.iter().map(|&h| (h, RunRole::Compare)))
    {
        let certified = h < lb;
        requested.push(RequestedH0 {
            h0_m_per_n: h,
            role,
            certified,
            margin_m_per_n: lb - h,
            certified_structured: h * gub < 1.0,
            margin_structured_m_per_n: max_struct - h,
            radius_rad: if certified && l_inf > 0.0 {
                pc.radius_rad(
                    chain,
                    &problem,
                    &traj.trajectory,
                    Protected::SigmaMinS { h0_m_per_n: h },
                )
            } else {
                0.0
            },
        });
    }
    let (ij, jmin) = pc.argmin_sigma_min_j();
    let (im, mmin) = pc.argmin_manipulability();
    let lbj = pc.lower_bound_sigma_min_j();
    let margin_rad = pc.radius_rad(chain, &problem, &traj.trajectory, Protected::SigmaMinJ);
    let proposed = h0.proposed_m_per_n;
    let proposed_certified = proposed < lb;
    let message = if lb <= 0.0 {
        format!(
            "NOT CERTIFIED: S = J Kp⁻¹ Jᵀ is (or may be) singular on the trajectory (σmin(S) = {smin:.3e} m/N at t = {:.4} s, \
             kinematic singularity margin {margin_rad:.3e} rad); no compensator gain H0 is certified by eq. (19)",
            pc.samples[imin].t_s
        )
    } else if proposed_certified {
        format!("eq. (19) CERTIFIED: H0 = {proposed} m/N < {lb:.6e} m/N (certified inf σmin(S), eq. 19)")
    } else {
        format!("eq. (19) NOT CERTIFIED: H0 = {proposed} m/N ≥ {lb:.6e} m/N (certified inf σmin(S), eq. 19)")
    };
    let cart = traj.cartesian.as_ref();
    let tr = &traj.trajectory;
    Certificate {
        schema: SCHEMA,
        tool_version: env!("CARGO_PKG_VERSION"),
        inputs_sha256: scenario.inputs().combined_sha256(),
        inputs: scenario.inputs().files.clone(),
        study: study.name.clone(),
        robot: RobotInfo {
            name: chain.name.clone(),
            joints: names.clone(),
            base_link: chain.base_link.clone(),
            tip_link: chain.tip_link.clone(),
        },
        task_space: scenario.task().name(),
        trajectory: TrajectoryInfo {
            scheme: tr.scheme().to_owned(),
            t_start_s: tr.t_start_s(),
            t_end_s: tr.t_end_s(),
            cartesian_length_m: cart.map(|c| c.length_m),
            cartesian_max_tip_deviation_m: cart.map(|c| c.max_tip_deviation_m),
        },
        sensitivity: Sensitivity {
            inf_sigma_min_s: smin,
            inf_sigma_min_s_lower_bound: lb,
            gap_relative: pc.gap_relative(),
            argmin: point(imin),
            sup_sigma_max_s: smax,
            sup_sigma_max_s_upper_bound: pc.upper_bound_sigma_max_s(),
        },
        v: StiffnessV {
            sup_sigma_max_v: if smin > 0.0 { 1.0 / smin } else { f64::MAX },
            sup_sigma_max_v_upper_bound: (lb > 0.0).then(|| 1.0 / lb),
        },
        structured: Structured {
            directions: scenario.compensator().directions_task.clone(),
            sup_gain_n_per_m: if gmax.is_finite() { gmax } else { f64::MAX },
            sup_gain_n_per_m_upper_bound: fin(gub),
        },
        h0: H0Section {
            max_certified: lb,
            max_certified_structured: max_struct,
            proposed,
            requested,
        },
        singularity: Singularity {
            min_sigma_min_j: jmin,
            min_sigma_min_j_lower_bound: lbj,
            min_sigma_min_j_at: point(ij),
            min_manipulability: mmin,
            min_manipulability_at: point(im),
            margin_rad: if margin_rad.is_finite() { margin_rad } else { f64::MAX },
            threshold_rad: study.singular_distance_rad,
            near_singular: margin_rad < study.singular_distance_rad,
        },
        refinement: Refinement {
            samples: pc.samples.len(),
            rounds: pc.rounds,
            tolerance: scenario.settings().tolerance,
            converged: pc.converged,
            lipschitz_sigma_s: names
                .iter()
                .cloned()
                .zip(pc.lipschitz.s[..chain.dof()].iter().copied())
                .collect(),
        },
        verdict: CertificateVerdict {
            criterion: super::sampled::Criterion::Eq19,
            proposed_certified,
            eq19_certified: proposed_certified,
            sampled_certified: None,
            message,
        },
        sampled: None,
        validation: None,
    }
}

/// Certifies a scenario: refinement over its study's main trajectory, then the certificate
/// document.
pub fn certify_scenario(scenario: &Scenario) -> (PathCertificate, Certificate) {
    certify_trajectory(scenario, &scenario.study().trajectory)
}

/// Certifies one of a study's trajectories with the scenario's robot, gains and compensator.
pub fn certify_trajectory(scenario: &Scenario, traj: &BuiltTrajectory) -> (PathCertificate, Certificate) {
    let pc = certify_path(
        scenario.chain(),
        &scenario.problem(),
        &traj.trajectory,
        scenario.settings(),
    );
    let cert = build(scenario, traj, &pc);
    (pc, cert)
}

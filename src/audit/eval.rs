//! Per-trajectory evaluation: load or generate the trajectory, run the guaranteed certificate
//! ([`certify_path`]) and, for the criteria `sampled` and `both`, the sampled-data certificate of
//! its commanded contact ([`sampled_section_of`]), and reduce them to one [`Row`].
//!
//! Most audited trajectories never enter the wall: finding that takes one pass over the
//! commanded path, so they cost little more than eq. (19); trajectories with contact get the
//! full sampled-data certificate.

use super::generate::Generator;
use super::row::{AuditVerdict, Row};
use super::source::{Item, ItemKind, relative_error};
use crate::analysis::certify::Protected;
use crate::analysis::{CertifySettings, PathCertificate, SensitivityProblem, certify_path};
use crate::input::InputError;
use crate::input::InputLog;
use crate::kinematics::TaskSpace;
use crate::model::{Chain, Gains};
use crate::sim::SimSetup;
use crate::study::{Scenario, Study};
use crate::trajectory::{self, BuiltTrajectory, load_file};
use crate::validation::RunRole;
use crate::validation::sampled::{Criterion, SampledSection, sampled_section_of};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Everything a worker needs to audit one input (shared read-only by all workers).
#[derive(Debug)]
pub struct Auditor<'a> {
    chain: &'a Chain,
    task: TaskSpace,
    prob: SensitivityProblem,
    settings: CertifySettings,
    h0_m_per_n: f64,
    generator: Option<Generator<'a>>,
    criterion: Criterion,
    /// The study (environment, controller, compensator) and gains, for the sampled criterion.
    study: &'a Study,
    gains: Gains,
}

impl<'a> Auditor<'a> {
    /// An auditor with the scenario's robot, gains, task, compensator directions and proposed
    /// H0, and the audit's refinement settings and criterion; `seed` enables generated inputs.
    /// The sampled criteria need the study's `environment` and `simulation` sections.
    pub fn new(
        scenario: &Scenario<'a>,
        settings: CertifySettings,
        seed: Option<u64>,
        criterion: Criterion,
    ) -> Result<Self, InputError> {
        let study = scenario.study();
        if criterion.needs_sampled() && (study.environment.is_none() || study.simulation.is_none()) {
            return Err(InputError::new(
                "--criterion",
                None,
                format!(
                    "`{}` needs the study's `environment` and `simulation` sections ({} has none); use --criterion eq19",
                    criterion.name(),
                    study.path.display()
                ),
            ));
        }
        Ok(Self {
            chain: scenario.chain(),
            task: scenario.task(),
            prob: scenario.problem(),
            settings,
            h0_m_per_n: scenario.h0().proposed_m_per_n,
            generator: seed.map(|s| Generator::new(scenario.chain(), scenario.task(), s)),
            criterion,
            study,
            gains: scenario.gains().clone(),
        })
    }

    /// Audits one input. Never panics on input: a bad input gives an error row, and a panic
    /// (a bug) is caught and reported in the row so one trajectory cannot stop an audit.
    pub fn audit(&self, item: &Item) -> Row {
        match catch_unwind(AssertUnwindSafe(|| self.audit_inner(item))) {
            Ok(row) => row,
            Err(p) => {
                let msg = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                Row::bad(
                    item.id.clone(),
                    &format!("internal error while auditing this trajectory (a gaincert bug): {msg}"),
                )
            }
        }
    }

    fn load(&self, item: &Item) -> Result<BuiltTrajectory, String> {
        let mut log = InputLog::default();
        match &item.kind {
            ItemKind::File { path, base } => load_file(path, self.chain, &mut log)
                .map(|trajectory| BuiltTrajectory {
                    trajectory,
                    cartesian: None,
                })
                .map_err(|e| relative_error(e, base)),
            ItemKind::Spec { spec, base, origin } => trajectory::build(spec, base, self.chain, &self.task, &mut log)
                .map_err(|e| {
                    if e.file.as_os_str().is_empty() {
                        InputError {
                            file: origin.into(),
                            ..e
                        }
                        .to_string()
                    } else {
                        relative_error(e, base.dir())
                    }
                }),
            ItemKind::Generated { index } => match &self.generator {
                Some(g) => Ok(g.generate(*index).trajectory),
                None => Err("generated input without a generator seed".into()),
            },
            ItemKind::Bad(msg) => Err(msg.clone()),
        }
    }

    fn audit_inner(&self, item: &Item) -> Row {
        match self.load(item) {
            Ok(t) => {
                let pc = certify_path(self.chain, &self.prob, &t.trajectory, &self.settings);
                let row = row_of(item.id.clone(), self.chain, &self.prob, &t, &pc, self.h0_m_per_n);
                if !self.criterion.needs_sampled() {
                    return row;
                }
                match self.sampled(&t) {
                    Ok(section) => with_sampled(row, &section, self.criterion),
                    Err(msg) => Row::bad(item.id.clone(), &msg),
                }
            }
            Err(msg) => Row::bad(item.id.clone(), &msg),
        }
    }

    /// The sampled-data certificate of the trajectory's commanded contact at the requested H0.
    fn sampled(&self, t: &BuiltTrajectory) -> Result<SampledSection, String> {
        let (Some(env), Some(opts)) = (self.study.environment, self.study.simulation) else {
            return Err("the sampled criterion needs the study's environment and simulation".into());
        };
        let setup = SimSetup::new(
            self.chain,
            &self.gains,
            self.task,
            &t.trajectory,
            env,
            self.study.compensator.clone(),
            opts,
        )
        .map_err(|e| format!("cannot set up the sampled loop: {e}"))?;
        sampled_section_of(&setup, &self.study.wall_ranges, &[(self.h0_m_per_n, RunRole::Proposed)])
            .map_err(|e| format!("sampled-data certificate: {e}"))
    }
}

/// The row with the sampled-data certificate's columns, its verdict by `criterion`.
fn with_sampled(row: Row, s: &SampledSection, criterion: Criterion) -> Row {
    let sampled = s.proposed_certified();
    let eq19 = row.verdict == AuditVerdict::Pass;
    Row {
        verdict: if criterion.passes(eq19, sampled) {
            AuditVerdict::Pass
        } else {
            AuditVerdict::Fail
        },
        contact: Some(!s.contact_intervals_s.is_empty()),
        sampled_certified: Some(sampled),
        max_h0_sampled_m_per_n: s
            .max_certified
            .as_ref()
            .and_then(|m| m.certified_h0_m_per_n)
            .and_then(fin),
        predicted_boundary_m_per_n: s.predicted_boundary.and_then(|b| b.stable_h0_m_per_n).and_then(fin),
        ..row
    }
}

fn fin(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// Tip path length (m): the primitive's exact length, else the polyline through the samples.
pub fn path_length_m(t: &BuiltTrajectory, pc: &PathCertificate) -> f64 {
    match &t.cartesian {
        Some(c) => c.length_m,
        None => pc
            .samples
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0].m.world_tip_m, w[1].m.world_tip_m);
                ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt()
            })
            .sum(),
    }
}

/// The row of a certified trajectory for the requested H0 (m/N), as the certificate document
/// states them: eq. (19) certifies H0 < certified inf σmin(S); the structured bound certifies
/// H0 · sup‖S⁻¹N‖ < 1.
pub fn row_of(
    id: String,
    chain: &Chain,
    prob: &SensitivityProblem,
    t: &BuiltTrajectory,
    pc: &PathCertificate,
    h0_m_per_n: f64,
) -> Row {
    let lb = pc.lower_bound_sigma_min_s();
    let (imin, _) = pc.argmin_sigma_min_s();
    let gub = pc.upper_bound_structured();
    let max_structured = if gub.is_finite() && gub > 0.0 { 1.0 / gub } else { 0.0 };
    let margin = pc.radius_rad(chain, prob, &t.trajectory, Protected::SigmaMinJ);
    let tr = &t.trajectory;
    Row {
        id,
        verdict: if h0_m_per_n < lb {
            AuditVerdict::Pass
        } else {
            AuditVerdict::Fail
        },
        length_m: fin(path_length_m(t, pc)),
        duration_s: fin(tr.t_end_s() - tr.t_start_s()),
        inf_sigma_min_s_lower_bound_m_per_n: fin(lb),
        argmin_t_s: pc.samples.get(imin).map(|s| s.t_s),
        max_h0_m_per_n: fin(lb),
        max_h0_structured_m_per_n: fin(max_structured),
        pass_structured: Some(h0_m_per_n * gub < 1.0),
        singular_margin_rad: fin(margin),
        min_sigma_min_j_m_per_rad: fin(pc.argmin_sigma_min_j().1),
        samples: Some(pc.samples.len() as u64),
        converged: Some(pc.converged),
        contact: None,
        sampled_certified: None,
        max_h0_sampled_m_per_n: None,
        predicted_boundary_m_per_n: None,
        error: String::new(),
    }
}

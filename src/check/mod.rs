//! The CI gate on proposed gain files (`gaincert check`).
//!
//! A proposed gain file (gaincert JSON or ros2_control YAML, [`gainfile`]) replaces a study's
//! gains; every trajectory of the study is certified with it (in parallel, reported in study
//! order) and these checks run per trajectory:
//! - `h0_certified`: the proposed H0, enlarged by the relative margin M, is certified:
//!   H0·(1+M) < certified inf σmin(S) (eq. 19), or < the structured bound with `structured`;
//! - `singular_margin`: the guaranteed joint-space distance to a singular configuration is at
//!   least R rad;
//! - `baseline_h0`, `baseline_singular_margin` (with a [`baseline`]): the certified H0 bound and
//!   the singular margin fell by at most P % against the baseline.
//!
//! A failed H0 check names the joint to look at: the one whose gain change (against the study's
//! own gains) lowers σmin(S) most at the configuration where the minimum is, or, when no change
//! explains it, the one with the largest share of σmin(S) there (see [`attribute`]).
//! Output formats are in [`format`].

pub mod baseline;
pub mod format;
pub mod gainfile;
pub mod ros2;

use crate::analysis::metrics::sensitivity;
use crate::input::InputError;
use crate::kinematics::{Jacobian, TaskSpace, jacobian};
use crate::linalg::sym_extremes;
use crate::model::{Chain, JointKind};
use crate::study::Study;
use crate::validation::certificate::{Certificate, certify_trajectory};
use crate::validation::sampled::{Criterion, SampledSection, sampled_section};
use baseline::Baseline;
use gainfile::{GainFile, GainFormat, Note, Severity};
use nalgebra::SymmetricEigen;
use rayon::prelude::*;
use ros2::Pos;
use serde::Serialize;
use std::collections::BTreeMap;

/// Schema name of the check report JSON.
pub const SCHEMA: &str = "gaincert.check.v1";

/// Check id: the proposed H0 is certified.
pub const H0_CERTIFIED: &str = "h0_certified";
/// Check id: the singular margin is above the threshold.
pub const SINGULAR_MARGIN: &str = "singular_margin";
/// Check id: the certified H0 bound did not fall too far against the baseline.
pub const BASELINE_H0: &str = "baseline_h0";
/// Check id: the singular margin did not fall too far against the baseline.
pub const BASELINE_SINGULAR_MARGIN: &str = "baseline_singular_margin";
/// Check id: the sampled-data certificate holds at the requested H0 (criterion `sampled` or
/// `both`; the study's main trajectory, the one its `environment` and `simulation` describe).
pub const SAMPLED_CERTIFIED: &str = "sampled_certified";
/// Check id: the closed-loop simulation at the requested H0 is stable (`--validate`; the study's
/// main trajectory, which is the one the simulation runs).
pub const CLOSED_LOOP: &str = "closed_loop";

/// What to check.
#[derive(Debug, Clone, Default)]
pub struct CheckOptions {
    /// H0 to certify (m/N); the study's proposed H0 when `None`.
    pub h0_m_per_n: Option<f64>,
    /// Relative margin M ≥ 0: H0·(1+M) must be certified.
    pub margin_relative: f64,
    /// Use the structured bound along the compensator directions instead of eq. (19).
    pub structured: bool,
    /// Singular-margin threshold (rad); the study's `certificate.singular_distance_rad` when `None`.
    pub min_singular_margin_rad: Option<f64>,
    /// Closed-loop validation by simulation of the main trajectory at the requested H0.
    pub validate: bool,
    /// A baseline to compare against.
    pub baseline: Option<Baseline>,
    /// Largest allowed fall (percent, ≥ 0) of the baseline quantities.
    pub max_regression_percent: f64,
    /// The gate's criterion; `None`: [`Criterion::default_for`] the study.
    pub criterion: Option<Criterion>,
}

impl CheckOptions {
    /// Rejects values that make no sense (NaN, negative margins, …), naming the option.
    pub fn validate_values(&self) -> Result<(), InputError> {
        let check = |name: &str, v: f64, ok: bool, expected: &str| {
            if ok {
                Ok(())
            } else {
                Err(InputError::new(name, None, format!("expected {expected}, got {v}")))
            }
        };
        if let Some(h) = self.h0_m_per_n {
            check("--h0", h, h.is_finite() && h >= 0.0, "a compensator gain H0 ≥ 0 in m/N")?;
        }
        let m = self.margin_relative;
        check(
            "--margin",
            m,
            m.is_finite() && m >= 0.0,
            "a relative margin ≥ 0 (0.1 = 10 %)",
        )?;
        if let Some(r) = self.min_singular_margin_rad {
            check(
                "--min-singular-margin",
                r,
                r.is_finite() && r >= 0.0,
                "a joint-space distance ≥ 0 in rad",
            )?;
        }
        let p = self.max_regression_percent;
        check(
            "--max-regression",
            p,
            p.is_finite() && (0.0..=100.0).contains(&p),
            "a percentage in [0, 100]",
        )?;
        Ok(())
    }
}

/// The outcome of one check on one trajectory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckResult {
    /// Check id ([`H0_CERTIFIED`], …).
    pub id: &'static str,
    /// Whether it passed.
    pub passed: bool,
    /// The measured quantity (in `unit`).
    pub value: f64,
    /// The threshold it is compared with (in `unit`); see `message` for the direction.
    pub threshold: f64,
    /// Unit of `value` and `threshold`.
    pub unit: &'static str,
    /// The baseline's value (baseline checks).
    pub baseline: Option<f64>,
    /// Relative change against the baseline, percent (None when the baseline value is 0).
    pub change_percent: Option<f64>,
    /// One line with the numbers.
    pub message: String,
    /// The joint whose gain entry the result is attributed to (failed H0 checks).
    pub joint: Option<String>,
    /// Where that gain entry is in the gain file.
    pub pos: Option<Pos>,
}

/// One trajectory's checks and certificate.
#[derive(Debug, Clone, Serialize)]
pub struct TrajectoryReport {
    /// Trajectory name (`trajectory` for the study's main one).
    pub name: String,
    /// The checks, in a fixed order.
    pub checks: Vec<CheckResult>,
    /// The certificate with the proposed gains.
    pub certificate: Certificate,
}

/// The proposed gain file, as reported.
#[derive(Debug, Clone, Serialize)]
pub struct GainsInfo {
    /// Path as given.
    pub file: String,
    /// SHA-256 of its bytes.
    pub sha256: String,
    /// Format (and controller).
    #[serde(flatten)]
    pub format: GainFormat,
    /// Kp by joint (N·m/rad, or N/m for prismatic joints).
    pub kp: BTreeMap<String, f64>,
    /// Kv by joint (N·m·s/rad, or N·s/m).
    pub kv: BTreeMap<String, f64>,
    /// Position of each joint's gain entry.
    pub entries: BTreeMap<String, Pos>,
    /// Joint kinds (for units).
    pub kinds: BTreeMap<String, JointKind>,
}

/// The settings the checks ran with.
#[derive(Debug, Clone, Serialize)]
pub struct SettingsInfo {
    /// H0 certified (m/N).
    pub h0_m_per_n: f64,
    /// Relative margin M.
    pub margin_relative: f64,
    /// `eq19` or `structured`.
    pub bound: &'static str,
    /// The criterion of the main trajectory's H0 check: `eq19`, `sampled` or `both`.
    pub criterion: Criterion,
    /// Singular-margin threshold (rad).
    pub min_singular_margin_rad: f64,
    /// Baseline file.
    pub baseline: Option<String>,
    /// Allowed fall against the baseline (percent).
    pub max_regression_percent: Option<f64>,
}

/// The whole check.
#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    /// Always [`SCHEMA`].
    pub schema: &'static str,
    /// gaincert version.
    pub tool_version: &'static str,
    /// Study name.
    pub study: String,
    /// Study file.
    pub study_file: String,
    /// The proposed gains.
    pub gains: GainsInfo,
    /// Settings.
    pub settings: SettingsInfo,
    /// Remarks (ignored gain-file keys, trajectories without baseline).
    pub notes: Vec<Note>,
    /// Per trajectory, in study order.
    pub trajectories: Vec<TrajectoryReport>,
    /// Number of checks run.
    pub checks: usize,
    /// Number that failed.
    pub failures: usize,
    /// Whether all passed.
    pub passed: bool,
}

/// Runs the checks of a proposed gain file against a study (eq. 19 per trajectory, singular
/// margin, baseline). The gain file must have been loaded for this study's chain.
pub fn run(study: &Study, gf: &GainFile, opts: &CheckOptions) -> Result<CheckReport, InputError> {
    opts.validate_values()?;
    check_consistency(study, gf, opts)?;
    // The certificate's input hash covers the gains it analysed, not the study's file.
    let mut scenario = study.scenario().with_gains_file(gf.gains.clone(), &gf.path, &gf.bytes);
    if let Some(h) = opts.h0_m_per_n {
        scenario = scenario.with_proposed_h0(h);
    }
    let h0 = scenario.h0().proposed_m_per_n;
    let threshold_rad = opts.min_singular_margin_rad.unwrap_or(study.singular_distance_rad);
    let trajectories = study.trajectories();
    let mut certs: Vec<Certificate> = trajectories
        .par_iter()
        .map(|(_, t)| certify_trajectory(&scenario, t).1)
        .collect();
    let criterion = opts.criterion.unwrap_or_else(|| Criterion::default_for(&scenario));
    let sampled = if criterion.needs_sampled() {
        let required = h0 * (1.0 + opts.margin_relative);
        let section = sampled_section(&scenario.clone().with_h0_list(&[required])?)?;
        let c = sampled_check(&section, required);
        certs[0].verdict.sampled_certified = Some(c.passed);
        certs[0].sampled = Some(section);
        Some(c)
    } else {
        None
    };
    // The simulation runs the study's main trajectory (the first) with the proposed gains.
    let closed_loop = if opts.validate {
        let (sweep, _) =
            crate::validation::closed_loop::sweep_h0(&scenario, &certs[0], &[h0], false, crate::sim::Start::Impact)?;
        Some(closed_loop_check(&sweep.runs[0]))
    } else {
        None
    };
    let proposed = scenario.gains().compliance();
    let reference = study.gains.compliance();
    let ctx = Ctx {
        chain: &study.chain,
        task: &study.task,
        proposed: &proposed,
        reference: &reference,
        gf,
    };
    let names: Vec<&str> = trajectories.iter().map(|(n, _)| *n).collect();
    let mut notes = gf.notes.clone();
    if let Some(b) = &opts.baseline {
        notes.extend(baseline_notes(b, &names));
    }
    let main = MainChecks {
        closed_loop,
        sampled,
        criterion,
    };
    let reports = trajectory_reports(&ctx, opts, &names, certs, main, h0, threshold_rad);
    let checks: usize = reports.iter().map(|r| r.checks.len()).sum();
    let failures = reports.iter().flat_map(|r| &r.checks).filter(|c| !c.passed).count();
    Ok(CheckReport {
        schema: SCHEMA,
        tool_version: env!("CARGO_PKG_VERSION"),
        study: study.name.clone(),
        study_file: study.path.display().to_string(),
        gains: gains_info(study, gf),
        settings: SettingsInfo {
            h0_m_per_n: h0,
            margin_relative: opts.margin_relative,
            bound: if opts.structured { "structured" } else { "eq19" },
            criterion,
            min_singular_margin_rad: threshold_rad,
            baseline: opts.baseline.as_ref().map(|b| b.path.display().to_string()),
            max_regression_percent: opts.baseline.as_ref().map(|_| opts.max_regression_percent),
        },
        notes,
        trajectories: reports,
        checks,
        failures,
        passed: failures == 0,
    })
}

/// The gain file and the baseline must be for the study's robot.
fn check_consistency(study: &Study, gf: &GainFile, opts: &CheckOptions) -> Result<(), InputError> {
    if gf.gains.kp_nm_per_rad.len() != study.chain.dof() {
        return Err(InputError::new(
            &gf.path,
            None,
            "the gain file was loaded for another robot",
        ));
    }
    if let Some(b) = &opts.baseline {
        let joints = study.chain.joint_names();
        for (i, t) in b.trajectories.iter().enumerate() {
            if t.joints != joints {
                return Err(InputError::new(
                    &b.path,
                    Some(&format!("trajectories[{i}].robot.joints")),
                    format!(
                        "the baseline is for joints {:?}, the study's robot has {joints:?}",
                        t.joints
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Notices for trajectories the baseline lacks, and baseline trajectories the study lacks.
fn baseline_notes(b: &Baseline, names: &[&str]) -> Vec<Note> {
    let note = |message: String| Note {
        severity: Severity::Notice,
        file: b.path.display().to_string(),
        joint: None,
        pos: None,
        message,
    };
    let missing = names.iter().filter(|name| b.get(name).is_none()).map(|name| {
        note(format!(
            "the baseline has no trajectory `{name}`: its baseline checks are not run"
        ))
    });
    let extra = b
        .trajectories
        .iter()
        .filter(|t| !names.contains(&t.name.as_str()))
        .map(|t| note(format!("the baseline's trajectory `{}` is not in the study", t.name)));
    missing.chain(extra).collect()
}

/// Every trajectory's checks in a fixed order: the closed loop (main trajectory only), H0, the
/// singular margin, then the baseline checks.
fn trajectory_reports(
    ctx: &Ctx,
    opts: &CheckOptions,
    names: &[&str],
    certs: Vec<Certificate>,
    mut main: MainChecks,
    h0: f64,
    threshold_rad: f64,
) -> Vec<TrajectoryReport> {
    let mut reports = Vec::with_capacity(certs.len());
    for (i, (name, cert)) in names.iter().zip(certs).enumerate() {
        let mut checks = Vec::new();
        checks.extend(main.closed_loop.take());
        let bound = if opts.structured {
            cert.h0.max_certified_structured
        } else {
            cert.h0.max_certified
        };
        // On the main trajectory the criterion decides; the others have no simulation model
        // of their own and keep eq. (19).
        let sampled = main.sampled.take();
        if i > 0 || main.criterion != Criterion::Sampled {
            checks.push(h0_check(ctx, &cert, h0, opts, bound));
        }
        checks.extend(sampled);
        checks.push(singular_check(&cert, threshold_rad));
        if let Some(b) = opts.baseline.as_ref().and_then(|b| b.get(name)) {
            checks.extend(baseline_checks(ctx, &cert, b, opts, bound));
        }
        reports.push(TrajectoryReport {
            name: (*name).to_owned(),
            checks,
            certificate: cert,
        });
    }
    reports
}

/// The checks that belong to the study's main trajectory only.
struct MainChecks {
    closed_loop: Option<CheckResult>,
    sampled: Option<CheckResult>,
    criterion: Criterion,
}

/// The sampled-data certificate at the required H0 = H0·(1+M).
fn sampled_check(section: &SampledSection, required: f64) -> CheckResult {
    let passed = section.proposed_certified();
    let max = section
        .max_certified
        .as_ref()
        .and_then(|m| m.certified_h0_m_per_n)
        .unwrap_or(0.0);
    let message = match section.requested.first() {
        None => format!(
            "sampled-data certificate: {}",
            section.note.as_deref().unwrap_or("nothing to certify")
        ),
        Some(v) if v.certified => format!(
            "H0 = {} m/N is certified for the sampled controller (Lyapunov decrease γ = {:.4}; largest sampled-certified H0 {} m/N)",
            sci(required),
            v.gamma.unwrap_or(f64::NAN),
            sci(max)
        ),
        Some(v) => format!(
            "NOT certified for the sampled controller: H0 = {} m/N: {}; largest sampled-certified H0 {} m/N",
            sci(required),
            v.reason.as_ref().map_or(String::new(), |r| r.describe()),
            sci(max)
        ),
    };
    CheckResult {
        id: SAMPLED_CERTIFIED,
        passed,
        value: max,
        threshold: required,
        unit: "m/N",
        baseline: None,
        change_percent: None,
        message,
        joint: None,
        pos: None,
    }
}

/// The two baseline checks of one trajectory.
fn baseline_checks(
    ctx: &Ctx,
    cert: &Certificate,
    b: &baseline::BaselineEntry,
    opts: &CheckOptions,
    bound: f64,
) -> [CheckResult; 2] {
    let base_h0 = if opts.structured {
        b.max_certified_structured_m_per_n
    } else {
        b.max_certified_m_per_n
    };
    let mut c = regression(
        BASELINE_H0,
        "certified H0 bound",
        "m/N",
        base_h0,
        bound,
        opts.max_regression_percent,
    );
    if !c.passed {
        attach(ctx, cert, &mut c);
    }
    let margin = regression(
        BASELINE_SINGULAR_MARGIN,
        "singular margin",
        "rad",
        b.singular_margin_rad,
        cert.singularity.margin_rad,
        opts.max_regression_percent,
    );
    [c, margin]
}

/// The proposed gains as reported, by joint name.
fn gains_info(study: &Study, gf: &GainFile) -> GainsInfo {
    let names = study.chain.joint_names();
    let by_name =
        |v: &[f64]| -> BTreeMap<String, f64> { names.iter().map(|n| n.to_string()).zip(v.iter().copied()).collect() };
    GainsInfo {
        file: gf.path.display().to_string(),
        sha256: gf.sha256(),
        format: gf.format.clone(),
        kp: by_name(&gf.gains.kp_nm_per_rad),
        kv: by_name(&gf.gains.kv_nm_s_per_rad),
        entries: gf.entries.clone(),
        kinds: study.chain.joints.iter().map(|j| (j.name.clone(), j.kind)).collect(),
    }
}

struct Ctx<'a> {
    chain: &'a Chain,
    task: &'a TaskSpace,
    proposed: &'a [f64],
    reference: &'a [f64],
    gf: &'a GainFile,
}

fn sci(x: f64) -> String {
    if x == f64::MAX {
        "unbounded".into()
    } else {
        format!("{x:.4e}")
    }
}

fn h0_check(ctx: &Ctx, cert: &Certificate, h0: f64, opts: &CheckOptions, bound: f64) -> CheckResult {
    let required = h0 * (1.0 + opts.margin_relative);
    let passed = required < bound;
    let what = if opts.structured {
        "the structured bound 1/sup‖S⁻¹N‖"
    } else {
        "the certified inf σmin(S) (eq. 19)"
    };
    let lhs = if opts.margin_relative > 0.0 {
        format!("H0·(1+{}) = {} m/N", opts.margin_relative, sci(required))
    } else {
        format!("H0 = {} m/N", sci(required))
    };
    let mut message = if passed {
        let headroom = if h0 > 0.0 {
            format!(" (H0 could grow by {:.2} %)", (bound / h0 - 1.0) * 100.0)
        } else {
            String::new()
        };
        format!("{lhs} < {} m/N, {what}{headroom}", sci(bound))
    } else if bound <= 0.0 {
        format!(
            "NOT certified: S = J Kp⁻¹ Jᵀ is (or may be) singular on the trajectory, so no H0 is certified ({lhs}; \
             sampled inf σmin(S) = {} m/N)",
            sci(cert.sensitivity.inf_sigma_min_s)
        )
    } else {
        format!("NOT certified: {lhs} ≥ {} m/N, {what}", sci(bound))
    };
    if !passed && opts.structured {
        message.push_str(" [structured]");
    }
    let mut c = CheckResult {
        id: H0_CERTIFIED,
        passed,
        value: bound,
        threshold: required,
        unit: "m/N",
        baseline: None,
        change_percent: None,
        message,
        joint: None,
        pos: None,
    };
    if !passed {
        attach(ctx, cert, &mut c);
    }
    c
}

/// `--validate`: the simulated run at the requested H0 must be stable; value = contact losses
/// after the impact transient (threshold 0 is the classifier's default).
fn closed_loop_check(run: &crate::validation::closed_loop::RunSummary) -> CheckResult {
    let passed = run.verdict == crate::sim::RunVerdict::Stable;
    CheckResult {
        id: CLOSED_LOOP,
        passed,
        value: run.metrics.contact_losses_after_transient as f64,
        threshold: 0.0,
        unit: "contact losses",
        baseline: None,
        change_percent: None,
        message: format!(
            "{}closed-loop simulation at H0 = {} m/N (rigid-body dynamics, sampled controller of eq. 8, spring wall): {} — {}",
            if passed { "" } else { "NOT met: " },
            run.h0_m_per_n,
            format!("{:?}", run.verdict).to_lowercase(),
            run.explanation
        ),
        joint: None,
        pos: None,
    }
}

fn singular_check(cert: &Certificate, threshold_rad: f64) -> CheckResult {
    let m = cert.singularity.margin_rad;
    let passed = m >= threshold_rad;
    let rel = if passed { "≥" } else { "<" };
    let head = if passed { "" } else { "NOT met: " };
    CheckResult {
        id: SINGULAR_MARGIN,
        passed,
        value: m,
        threshold: threshold_rad,
        unit: "rad",
        baseline: None,
        change_percent: None,
        message: format!(
            "{head}guaranteed joint-space distance to a singular configuration {} rad {rel} {threshold_rad} rad",
            if m == f64::MAX {
                "unbounded".into()
            } else {
                format!("{m:.4}")
            }
        ),
        joint: None,
        pos: None,
    }
}

/// A baseline comparison: passes when `new ≥ base·(1 − P/100)`.
fn regression(id: &'static str, what: &str, unit: &'static str, base: f64, new: f64, max_percent: f64) -> CheckResult {
    let threshold = base * (1.0 - max_percent / 100.0);
    let passed = new >= threshold;
    let change = (base > 0.0 && base < f64::MAX).then(|| (new - base) / base * 100.0);
    let change_text = match change {
        Some(c) => format!("{c:+.2} %"),
        None => "relative change undefined".into(),
    };
    let show = |x: f64| {
        if unit == "rad" && x != f64::MAX {
            format!("{x:.4}")
        } else {
            sci(x)
        }
    };
    let head = if passed { "" } else { "REGRESSION: " };
    CheckResult {
        id,
        passed,
        value: new,
        threshold,
        unit,
        baseline: Some(base),
        change_percent: change,
        message: format!(
            "{head}{what} {} → {} {unit} ({change_text}; allowed fall {max_percent} %)",
            show(base),
            show(new)
        ),
        joint: None,
        pos: None,
    }
}

/// Adds the joint to blame (and its gain entry position) to a failed H0 check.
fn attach(ctx: &Ctx, cert: &Certificate, c: &mut CheckResult) {
    let q: Option<Vec<f64>> = ctx
        .chain
        .joints
        .iter()
        .map(|j| cert.sensitivity.argmin.q.get(&j.name).copied())
        .collect();
    let Some(q) = q else { return };
    let a = attribute(ctx.chain, ctx.task, ctx.proposed, ctx.reference, &q);
    let j = &ctx.chain.joints[a.joint];
    let unit = match j.kind {
        JointKind::Revolute => "N·m/rad",
        JointKind::Prismatic => "N/m",
    };
    let t = cert.sensitivity.argmin.t;
    let why = match a.reason {
        Reason::Changed { sigma_reverted } => format!(
            "; joint `{}`: Kp {} → {} {unit} lowers σmin(S) at t = {t:.4} s from {} to {} m/N",
            j.name,
            1.0 / ctx.reference[a.joint],
            1.0 / ctx.proposed[a.joint],
            sci(sigma_reverted),
            sci(a.sigma_min_s)
        ),
        Reason::Share { share } => format!(
            "; joint `{}` carries {:.0} % of σmin(S) = {} m/N at t = {t:.4} s: lowering its Kp raises the bound most",
            j.name,
            share * 100.0,
            sci(a.sigma_min_s)
        ),
    };
    c.message.push_str(&why);
    c.joint = Some(j.name.clone());
    c.pos = ctx.gf.entries.get(&j.name).copied();
}

/// Why a joint is blamed for a low σmin(S).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reason {
    /// Reverting this joint's Kp to the study's value raises σmin(S) to `sigma_reverted`, the
    /// most of any single joint.
    Changed {
        /// σmin(S) with this joint's Kp reverted (m/N).
        sigma_reverted: f64,
    },
    /// No reverted change raises σmin(S); this joint's share w_i (uᵀc_i)²/σmin of σmin(S) is
    /// the largest (u the eigenvector of σmin, c_i the task column of joint i; the shares sum to
    /// 1 and are −∂ln σmin/∂ln Kp_i).
    Share {
        /// The share in [0, 1].
        share: f64,
    },
}

/// The joint blamed for σmin(S) at one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attribution {
    /// Chain index of the joint.
    pub joint: usize,
    /// σmin(S) at q with the proposed gains (m/N).
    pub sigma_min_s: f64,
    /// Why.
    pub reason: Reason,
}

/// σmin(S) = λmin(J diag(w) Jᵀ) at q (eq. 14).
pub fn sigma_min_s(chain: &Chain, task: &TaskSpace, w: &[f64], q: &[f64]) -> f64 {
    let mut jac = Jacobian::default();
    jacobian(chain, q, &mut jac);
    crate::with_task_dim!(task, M => {
        let s = sensitivity::<M>(task, w, &jac);
        sym_extremes(&s).0.max(0.0)
    })
}

/// Which joint's gain to look at when σmin(S) at `q` is too low, with proposed compliances
/// `proposed` (1/Kp) and the study's `reference`: the joint whose revert to the reference raises
/// σmin(S) most, or, when none does, the joint with the largest share of σmin(S).
pub fn attribute(chain: &Chain, task: &TaskSpace, proposed: &[f64], reference: &[f64], q: &[f64]) -> Attribution {
    let now = sigma_min_s(chain, task, proposed, q);
    let mut best: Option<(usize, f64)> = None;
    let mut w = proposed.to_vec();
    for i in 0..proposed.len() {
        if proposed[i] == reference[i] {
            continue;
        }
        w[i] = reference[i];
        let s = sigma_min_s(chain, task, &w, q);
        w[i] = proposed[i];
        // Relative threshold: a revert that changes σmin by rounding only explains nothing.
        if s > now * (1.0 + 1e-9) && best.is_none_or(|(_, b)| s > b) {
            best = Some((i, s));
        }
    }
    if let Some((joint, sigma_reverted)) = best {
        return Attribution {
            joint,
            sigma_min_s: now,
            reason: Reason::Changed { sigma_reverted },
        };
    }
    let shares = sigma_min_shares(chain, task, proposed, q);
    let (joint, share) =
        shares.iter().copied().enumerate().fold(
            (0, f64::NEG_INFINITY),
            |acc, (i, s)| if s > acc.1 { (i, s) } else { acc },
        );
    Attribution {
        joint,
        sigma_min_s: now,
        reason: Reason::Share { share: share.max(0.0) },
    }
}

/// Shares w_i (uᵀc_i)² / σmin(S) of each joint in σmin(S) at q (u: unit eigenvector of the
/// smallest eigenvalue of S = Σ w_i c_i c_iᵀ, eq. 14). They sum to 1; zero when S is singular.
pub fn sigma_min_shares(chain: &Chain, task: &TaskSpace, w: &[f64], q: &[f64]) -> Vec<f64> {
    let mut jac = Jacobian::default();
    jacobian(chain, q, &mut jac);
    crate::with_task_dim!(task, M => {
        let s = sensitivity::<M>(task, w, &jac);
        let e = SymmetricEigen::new(s);
        let k = e.eigenvalues.imin();
        let lmin = e.eigenvalues[k];
        let u = e.eigenvectors.column(k).into_owned();
        (0..jac.n)
            .map(|i| {
                let c = task.column::<M>(&jac.lin[i], &jac.ang[i]);
                let d = u.dot(&c);
                if lmin > 0.0 { w[i] * d * d / lmin } else { 0.0 }
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::robot_json;

    fn umn() -> Chain {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/umn/robot.json");
        robot_json::load(&p, &std::fs::read_to_string(&p).unwrap()).unwrap()
    }

    /// Closed form for the planar two-link arm: S = w1 c1 c1ᵀ + w3 c3 c3ᵀ, with c1, c3 the
    /// columns of J at q1 = 0 (σ(S) does not depend on q1: rotating the arm rotates S).
    fn closed_form(kp1: f64, kp3: f64, q3: f64) -> (f64, [f64; 2]) {
        let (l1, l2) = (0.388, 0.398);
        let c1 = [-l2 * q3.sin(), l1 + l2 * q3.cos()];
        let c3 = [-l2 * q3.sin(), l2 * q3.cos()];
        let (w1, w3) = (1.0 / kp1, 1.0 / kp3);
        let (a, b, c) = (
            w1 * c1[0] * c1[0] + w3 * c3[0] * c3[0],
            w1 * c1[0] * c1[1] + w3 * c3[0] * c3[1],
            w1 * c1[1] * c1[1] + w3 * c3[1] * c3[1],
        );
        let m = (a + c) / 2.0;
        let r = (((a - c) / 2.0).powi(2) + b * b).sqrt();
        let lmin = m - r;
        // Eigenvector of lmin: (b, lmin − a) (or (lmin − c, b)).
        let (ux, uy) = if b.abs() > 1e-300 {
            (b, lmin - a)
        } else if a <= c {
            (1.0, 0.0)
        } else {
            (0.0, 1.0)
        };
        let n = (ux * ux + uy * uy).sqrt();
        let (ux, uy) = (ux / n, uy / n);
        let d1 = ux * c1[0] + uy * c1[1];
        let d3 = ux * c3[0] + uy * c3[1];
        (lmin, [w1 * d1 * d1 / lmin, w3 * d3 * d3 / lmin])
    }

    #[test]
    fn sigma_min_and_shares_match_the_two_link_closed_form() {
        let chain = umn();
        for (kp1, kp3, q1, q3) in [
            (315.0, 111.0, 0.3, -1.5375),
            (380.0, 111.0, -0.7, -1.0),
            (100.0, 900.0, 2.0, 0.6),
        ] {
            let w = [1.0 / kp1, 1.0 / kp3];
            let (lmin, shares) = closed_form(kp1, kp3, q3);
            let s = sigma_min_s(&chain, &TaskSpace::PlanarXy, &w, &[q1, q3]);
            assert!((s - lmin).abs() <= 1e-12 * lmin.max(1e-6), "{s} vs {lmin}");
            let sh = sigma_min_shares(&chain, &TaskSpace::PlanarXy, &w, &[q1, q3]);
            for k in 0..2 {
                assert!((sh[k] - shares[k]).abs() < 1e-9, "{sh:?} vs {shares:?}");
            }
            assert!((sh[0] + sh[1] - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn attribution_blames_the_changed_joint_then_the_largest_share() {
        let chain = umn();
        let q = [0.5, -1.5375];
        let reference = [1.0 / 315.0, 1.0 / 111.0];
        // Raising Kp1 lowers σmin: joint1 is blamed, and the reverted value is the reference σmin.
        let a = attribute(
            &chain,
            &TaskSpace::PlanarXy,
            &[1.0 / 380.0, 1.0 / 111.0],
            &reference,
            &q,
        );
        assert_eq!(a.joint, 0);
        match a.reason {
            Reason::Changed { sigma_reverted } => {
                assert!((sigma_reverted - closed_form(315.0, 111.0, q[1]).0).abs() < 1e-12);
            }
            r => panic!("{r:?}"),
        }
        // Raising Kp3 instead: joint3.
        let a = attribute(
            &chain,
            &TaskSpace::PlanarXy,
            &[1.0 / 315.0, 1.0 / 200.0],
            &reference,
            &q,
        );
        assert_eq!(a.joint, 1);
        // Lowering Kp1 raises σmin: the change explains nothing, so the largest share decides.
        let a = attribute(
            &chain,
            &TaskSpace::PlanarXy,
            &[1.0 / 300.0, 1.0 / 111.0],
            &reference,
            &q,
        );
        let (_, shares) = closed_form(300.0, 111.0, q[1]);
        let expect = if shares[0] > shares[1] { 0 } else { 1 };
        assert_eq!(a.joint, expect);
        assert!(matches!(a.reason, Reason::Share { share } if (share - shares[expect]).abs() < 1e-9));
    }

    #[test]
    fn options_reject_nonsense() {
        let mut o = CheckOptions {
            margin_relative: -0.1,
            ..Default::default()
        };
        assert!(o.validate_values().unwrap_err().to_string().contains("--margin"));
        o.margin_relative = 0.0;
        o.h0_m_per_n = Some(f64::NAN);
        assert!(o.validate_values().unwrap_err().to_string().contains("--h0"));
        o.h0_m_per_n = None;
        o.max_regression_percent = 120.0;
        assert!(
            o.validate_values()
                .unwrap_err()
                .to_string()
                .contains("--max-regression")
        );
        o.max_regression_percent = 5.0;
        assert!(o.validate_values().is_ok());
    }

    #[test]
    fn regression_threshold_and_change() {
        let c = regression(BASELINE_H0, "x", "m/N", 4e-4, 3.9e-4, 5.0);
        assert!(c.passed);
        assert!((c.change_percent.unwrap() + 2.5).abs() < 1e-9);
        let c = regression(BASELINE_H0, "x", "m/N", 4e-4, 3.7e-4, 5.0);
        assert!(!c.passed);
        assert!((c.threshold - 3.8e-4).abs() < 1e-15);
        let c = regression(BASELINE_H0, "x", "m/N", 0.0, 0.0, 0.0);
        assert!(c.passed && c.change_percent.is_none());
    }
}

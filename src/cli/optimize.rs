//! `gaincert optimize`: maps the arguments to [`crate::optimize::pipeline`], prints its report
//! and writes the gains files.

use super::Outcome;
use crate::input::InputError;
use crate::optimize::pipeline::{self, JointValues, KvPolicy, OptimizeReport, PipelineError, PipelineOptions};
use crate::optimize::{Objective, SolverOptions, Structure};
use crate::output;
use crate::study::Study;
use anyhow::Context;
use std::path::PathBuf;

/// `gaincert optimize STUDY.json --certify-h0 H --kp-min KP --kp-max KP [options]`.
#[derive(Debug, clap::Args)]
pub struct OptimizeArgs {
    /// The study file: robot, current gains (the reference Kp0, Kv0), trajectory, compensator;
    /// `environment` and `simulation` for the closed-loop validation.
    pub study: PathBuf,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub load: super::StudyLoadArgs,
    /// The compensator gain H0 to certify (m/N), > 0.
    #[arg(long = "certify-h0", value_name = "H", allow_hyphen_values = true)]
    pub certify_h0: f64,
    /// Relative margin enforced at the samples: σmin(S) ≥ (1 + M)·H0. It must exceed the study's
    /// certificate tolerance (default 0.001) for the guaranteed re-certification to pass.
    #[arg(long, value_name = "M", default_value_t = 0.01, allow_hyphen_values = true)]
    pub margin: f64,
    /// What to minimise.
    #[arg(long, value_enum, default_value_t = ObjectiveArg::Stiffest)]
    pub objective: ObjectiveArg,
    /// C* for `--objective target` (m/N, task frame): m values (the diagonal) or m² (row by row).
    #[arg(long, value_name = "C,…", value_delimiter = ',', allow_hyphen_values = true)]
    pub target_compliance: Vec<f64>,
    /// Joint compliance structure.
    #[arg(long, value_enum, default_value_t = StructureArg::Diagonal)]
    pub structure: StructureArg,
    /// Lower gain bounds (N·m/rad; N/m for prismatic joints): one value for every joint and/or
    /// JOINT=VALUE, comma-separated or repeated (`--kp-min 50,joint1=80`).
    #[arg(
        long,
        value_name = "KP|JOINT=KP",
        value_delimiter = ',',
        required = true,
        allow_hyphen_values = true
    )]
    pub kp_min: Vec<String>,
    /// Upper gain bounds (N·m/rad; N/m for prismatic joints), as --kp-min.
    #[arg(
        long,
        value_name = "KP|JOINT=KP",
        value_delimiter = ',',
        required = true,
        allow_hyphen_values = true
    )]
    pub kp_max: Vec<String>,
    /// Keep the study's Kv instead of rescaling it to keep each joint's damping ratio.
    #[arg(long)]
    pub keep_kv: bool,
    /// Skip the closed-loop validation.
    #[arg(long)]
    pub no_validate: bool,
    /// The gains file to write (gaincert JSON; default out/<study name>/optimized_gains.json).
    /// Written only when the gains are re-certified.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Also write the gains as a ros2_control parameter file (`gains:` block).
    #[arg(long = "ros2-yaml", value_name = "FILE")]
    pub ros2_yaml: Option<PathBuf>,
    /// Controller name in the ros2_control file (default <study name>_controller).
    #[arg(long, value_name = "NAME", requires = "ros2_yaml")]
    pub ros2_controller: Option<String>,
    /// Print the report JSON on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// `--objective`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ObjectiveArg {
    /// Smallest worst-case Cartesian compliance sup σmax(S).
    Stiffest,
    /// Closest to the study's gains: minimise Σ Kp0_i/Kp_i.
    Nominal,
    /// Closest to a requested Cartesian compliance C* (--target-compliance).
    Target,
}

/// `--structure`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StructureArg {
    /// Independent joint gains.
    Diagonal,
    /// A coupled (full symmetric) Kp: reported, not written nor re-certified.
    Full,
}

/// `KP` or `JOINT=KP` values of a bound flag.
fn joint_values(flag: &str, items: &[String]) -> Result<JointValues, InputError> {
    let mut v = JointValues::default();
    // Kp_min = 0 would leave the compliance, and the certifiable H0, unbounded.
    let number = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x > 0.0)
            .ok_or_else(|| {
                InputError::new(
                    flag,
                    None,
                    format!(
                        "expected a finite gain > 0 in N·m/rad (N/m for prismatic joints) or JOINT=GAIN, got `{s}`"
                    ),
                )
            })
    };
    for item in items {
        match item.split_once('=') {
            Some((j, x)) => v.by_joint.push((j.trim().to_string(), number(x)?)),
            None => {
                if v.all.is_some() {
                    return Err(InputError::new(
                        flag,
                        None,
                        "one value for every joint is given twice; use JOINT=GAIN for single joints",
                    ));
                }
                v.all = Some(number(item)?);
            }
        }
    }
    Ok(v)
}

/// The checks of `--certify-h0`, `--margin`, `--objective` with `--target-compliance`, and
/// `--structure` with the gain files, before the study is loaded.
fn objective_and_structure(a: &OptimizeArgs) -> Result<(Objective, Structure), InputError> {
    if !(a.certify_h0.is_finite() && a.certify_h0 > 0.0) {
        return Err(InputError::new(
            "--certify-h0",
            None,
            format!(
                "expected a compensator gain H0 > 0 in m/N, got {} (H0 = 0 needs no synthesis: every gain certifies it)",
                a.certify_h0
            ),
        ));
    }
    if !(a.margin.is_finite() && a.margin >= 0.0) {
        return Err(InputError::new(
            "--margin",
            None,
            format!("expected a finite relative margin ≥ 0 (0.1 = 10 %), got {}", a.margin),
        ));
    }
    let objective = match a.objective {
        ObjectiveArg::Stiffest => Objective::Stiffest,
        ObjectiveArg::Nominal => Objective::Nominal,
        ObjectiveArg::Target => Objective::Target,
    };
    match (objective, a.target_compliance.is_empty()) {
        (Objective::Target, true) => {
            return Err(InputError::new(
                "--objective",
                None,
                "`target` needs --target-compliance C,… (m/N)",
            ));
        }
        (Objective::Stiffest | Objective::Nominal, false) => {
            return Err(InputError::new(
                "--target-compliance",
                None,
                format!("only for --objective target (the objective is `{}`)", objective.name()),
            ));
        }
        _ => {}
    }
    let structure = match a.structure {
        StructureArg::Diagonal => Structure::Diagonal,
        StructureArg::Full => Structure::Full,
    };
    if structure == Structure::Full
        && let Some(flag) = [(a.out.is_some(), "--out"), (a.ros2_yaml.is_some(), "--ros2-yaml")]
            .into_iter()
            .find_map(|(given, f)| given.then_some(f))
    {
        return Err(InputError::new(
            flag,
            None,
            "--structure full synthesises a coupled Kp matrix, which per-joint gain files cannot hold; the matrix is in the \
             summary and in --json",
        ));
    }
    Ok((objective, structure))
}

/// The pipeline's options from the arguments, their checked parts and the loaded study.
fn pipeline_options(
    a: &OptimizeArgs,
    study: &Study,
    (objective, structure): (Objective, Structure),
    (kp_min, kp_max): (JointValues, JointValues),
) -> Result<PipelineOptions, InputError> {
    let target = if a.target_compliance.is_empty() {
        None
    } else {
        Some(pipeline::target_from_values(
            &a.target_compliance,
            study.task.dim(),
            "--target-compliance",
        )?)
    };
    Ok(PipelineOptions {
        h0_req_m_per_n: a.certify_h0,
        margin: a.margin,
        objective,
        structure,
        target,
        kp_min_nm_per_rad: kp_min.resolve(&study.chain, "--kp-min")?,
        kp_max_nm_per_rad: kp_max.resolve(&study.chain, "--kp-max")?,
        kv: if a.keep_kv { KvPolicy::Keep } else { KvPolicy::Rescale },
        validate: !a.no_validate,
        solver: SolverOptions::default(),
    })
}

/// Writes the gains file and the ros2_control file of re-certified diagonal gains; returns the
/// files written. Re-certified gains are written even when the simulation fails (exit 1 either
/// way): the guaranteed certificate holds for them, and the summary states the simulation's
/// verdict.
fn write_gains(a: &OptimizeArgs, report: &OptimizeReport, name: &str) -> anyhow::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let recertified = report.recertification.as_ref().is_some_and(|c| c.certified);
    if !(recertified && report.structure == Structure::Diagonal) {
        return Ok(written);
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(name).join("optimized_gains.json"));
    let text = pipeline::gains_json(report).context("gains file for a diagonal Kp")?;
    output::write_file(&out, text.as_bytes())?;
    written.push(out);
    if let Some(y) = &a.ros2_yaml {
        let controller = a
            .ros2_controller
            .clone()
            .unwrap_or_else(|| format!("{name}_controller"));
        let text = pipeline::ros2_yaml(report, &controller).context("ros2_control file for a diagonal Kp")?;
        output::write_file(y, text.as_bytes())?;
        written.push(y.clone());
    }
    Ok(written)
}

/// What `optimize` gave: the report and the gain files written, or why there is no report.
#[derive(Debug)]
pub enum Optimized {
    /// The synthesised gains, re-certified or not, and the files written.
    Report(Box<OptimizeReport>, Vec<PathBuf>),
    /// No gains in the bounds certify the requested H0.
    Infeasible(Box<pipeline::Infeasible>),
    /// The solver or a later stage failed.
    Failed(String),
}

impl Optimized {
    /// The document `--json` prints.
    pub fn json(&self) -> anyhow::Result<serde_json::Value> {
        Ok(match self {
            Optimized::Report(report, written) => {
                let mut v = serde_json::to_value(report)?;
                v["written"] = serde_json::json!(written);
                v
            }
            Optimized::Infeasible(inf) => serde_json::json!({
                "schema": pipeline::SCHEMA,
                "tool_version": env!("CARGO_PKG_VERSION"),
                "status": "infeasible",
                "message": inf.to_string(),
                "infeasible": inf,
            }),
            Optimized::Failed(why) => serde_json::json!({
                "schema": pipeline::SCHEMA,
                "tool_version": env!("CARGO_PKG_VERSION"),
                "status": "failed",
                "message": why,
            }),
        })
    }

    /// Pass only for re-certified gains that passed every check.
    pub fn outcome(&self) -> Outcome {
        match self {
            Optimized::Report(r, _) if r.passed => Outcome::Pass,
            _ => Outcome::Fail,
        }
    }
}

/// Runs the optimisation as the command does (gain files written), without printing.
pub fn optimized(a: &OptimizeArgs) -> anyhow::Result<Optimized> {
    let checked = objective_and_structure(a)?;
    let kp = (
        joint_values("--kp-min", &a.kp_min)?,
        joint_values("--kp-max", &a.kp_max)?,
    );
    let study = a.load.load(&a.study)?;
    let opts = pipeline_options(a, &study, checked, kp)?;
    match pipeline::run(&study, &opts) {
        Ok(r) => {
            let written = write_gains(a, &r, &study.name)?;
            Ok(Optimized::Report(Box::new(r), written))
        }
        Err(PipelineError::Infeasible(inf)) => Ok(Optimized::Infeasible(inf)),
        Err(e) if e.is_input_error() => Err(anyhow::Error::new(e).context(
            "invalid optimisation request (--certify-h0, --margin, --kp-min/--kp-max, --objective, --target-compliance)",
        )),
        Err(e) => Ok(Optimized::Failed(e.to_string())),
    }
}

pub(super) fn run(a: OptimizeArgs) -> anyhow::Result<Outcome> {
    let done = optimized(&a)?;
    if a.json {
        output::print_json(&done.json()?)?;
        return Ok(done.outcome());
    }
    match &done {
        Optimized::Report(report, written) => {
            output::print_text(&pipeline::summary_text(report));
            if written.is_empty() {
                if report.structure == Structure::Diagonal {
                    println!("no gains file written: the gains are not re-certified");
                }
            } else {
                let list: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
                println!("wrote {}", list.join(", "));
            }
        }
        Optimized::Infeasible(inf) => println!("{inf}"),
        Optimized::Failed(why) => println!("optimisation failed: {why}"),
    }
    Ok(done.outcome())
}

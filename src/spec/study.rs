//! The study file (`"schema": "gaincert.study.v1"`): which robot, gains, task space,
//! trajectory, compensator and certificate settings to analyse. Paths inside it are relative to
//! the study file.
//!
//! ```json
//! { "schema": "gaincert.study.v1", "name": "umn",
//!   "robot": { "file": "robot.json" },
//!   "gains": "gains.json",
//!   "task_space": { "kind": "planar_xy" },
//!   "trajectory": { "kind": "arc", … },
//!   "compensator": { "proposed_h0_m_per_n": 0.0003, "compare_h0_m_per_n": [0, 0.0005],
//!                    "tau_h_s": 0.05, "directions": [[1, 0]] },
//!   "certificate": { "tolerance": 0.001 } }
//! ```

use super::input::{InputError, InputLog, finite, non_negative, parse_json, positive};
use crate::analysis::{CertifySettings, SensitivityProblem};
use crate::kinematics::TaskSpace;
use crate::model::{Chain, Gains, gains, robot_json, urdf};
use crate::trajectory::{self, BuiltTrajectory, TrajectorySpec};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The study file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyDto {
    /// Must be `gaincert.study.v1`.
    pub schema: String,
    /// Study name (names output folders).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// The robot model.
    pub robot: RobotRefDto,
    /// Path of the gains file.
    pub gains: String,
    /// Task space.
    pub task_space: TaskSpaceDto,
    /// The commanded trajectory.
    pub trajectory: TrajectorySpec,
    /// Further trajectories to certify with the same robot and gains (checked in parallel by
    /// `check`; `certify` reports the main `trajectory`).
    #[serde(default)]
    pub additional_trajectories: Vec<NamedTrajectoryDto>,
    /// The force compensator.
    pub compensator: CompensatorDto,
    /// Certificate settings.
    #[serde(default)]
    pub certificate: Option<CertificateDto>,
    /// Contact environment (needed by `simulate` and `--validate`).
    #[serde(default)]
    pub environment: Option<crate::sim::spec::EnvironmentDto>,
    /// Simulation and controller options (needed by `simulate` and `--validate`).
    #[serde(default)]
    pub simulation: Option<crate::sim::spec::SimulationDto>,
    /// Published or experimental outcomes to compare the simulation with (`simulate` tables).
    #[serde(default)]
    pub reference: Option<ReferenceDto>,
}

/// The `reference` object: outcomes reported elsewhere (a paper, an experiment) for some H0.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceDto {
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// Where the outcomes come from (citation).
    pub source: String,
    /// One entry per H0.
    pub runs: Vec<ReferenceRunDto>,
}

/// One reference outcome.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceRunDto {
    /// Free text (e.g. the figure it is read from).
    #[serde(default)]
    pub comment: Option<String>,
    /// The compensator gain (m/N), ≥ 0.
    pub h0_m_per_n: f64,
    /// `stable` or `unstable`.
    pub outcome: ReferenceOutcome,
    /// Reduction of the mean normal force against H0 = 0 (%), if reported.
    #[serde(default)]
    pub force_reduction_percent: Option<f64>,
}

/// A reference run's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceOutcome {
    /// Steady contact.
    Stable,
    /// Contact lost / growing oscillation.
    Unstable,
}

/// Validated reference outcomes.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Reference {
    /// Citation.
    pub source: String,
    /// (H0 m/N, outcome, force reduction % if reported), in file order.
    pub runs: Vec<ReferenceRun>,
}

/// One validated reference outcome.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct ReferenceRun {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// Outcome.
    pub outcome: ReferenceOutcome,
    /// Force reduction against H0 = 0 (%), if reported.
    pub force_reduction_percent: Option<f64>,
}

impl Reference {
    /// The reference run for `h0_m_per_n` (exact match: the values are copied between files).
    pub fn run_for(&self, h0_m_per_n: f64) -> Option<&ReferenceRun> {
        self.runs.iter().find(|r| r.h0_m_per_n == h0_m_per_n)
    }
}

fn reference_from_dto(path: &Path, dto: &ReferenceDto) -> Result<Reference, InputError> {
    if dto.runs.is_empty() {
        return Err(InputError::new(
            path,
            Some("reference.runs"),
            "expected at least one run",
        ));
    }
    let mut runs = Vec::with_capacity(dto.runs.len());
    for (i, r) in dto.runs.iter().enumerate() {
        let field = format!("reference.runs[{i}]");
        non_negative(path, &format!("{field}.h0_m_per_n"), r.h0_m_per_n)?;
        if let Some(p) = r.force_reduction_percent {
            finite(path, &format!("{field}.force_reduction_percent"), p)?;
        }
        if dto.runs[..i].iter().any(|o| o.h0_m_per_n == r.h0_m_per_n) {
            return Err(InputError::new(
                path,
                Some(&format!("{field}.h0_m_per_n")),
                format!("H0 = {} m/N appears twice", r.h0_m_per_n),
            ));
        }
        runs.push(ReferenceRun {
            h0_m_per_n: r.h0_m_per_n,
            outcome: r.outcome,
            force_reduction_percent: r.force_reduction_percent,
        });
    }
    Ok(Reference {
        source: dto.source.clone(),
        runs,
    })
}

/// A named trajectory.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NamedTrajectoryDto {
    /// Name (unique within the study; `trajectory` is the main one's).
    pub name: String,
    /// The trajectory.
    pub trajectory: TrajectorySpec,
}

/// Where the robot model comes from.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotRefDto {
    /// A gaincert robot JSON (`.json`) or a URDF (`.urdf`/`.xml`).
    pub file: String,
    /// URDF only: the base link (world frame).
    #[serde(default)]
    pub base_link: Option<String>,
    /// URDF only: the link carrying the tip point.
    #[serde(default)]
    pub tip_link: Option<String>,
    /// URDF only: the tip point in the tip link frame (m).
    #[serde(default)]
    pub tip_offset_m: Option<[f64; 3]>,
}

/// Task space as written.
#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum TaskSpaceDto {
    /// World x, y.
    PlanarXy,
    /// World translation.
    Translation,
    /// Translation and rotation with a characteristic length.
    Full {
        /// Characteristic length L (m), > 0.
        characteristic_length_m: f64,
    },
}

/// The compensator H = H0/(τ_h s + 1) along given directions.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct CompensatorDto {
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// The proposed compensator gain H0 (m/N): decides the exit code.
    pub proposed_h0_m_per_n: f64,
    /// Further H0 values to compare (m/N).
    #[serde(default)]
    pub compare_h0_m_per_n: Vec<f64>,
    /// Filter time constant τ_h (s), > 0.
    pub tau_h_s: f64,
    /// Unit directions (task coordinates) along which the compensator acts.
    pub directions: Vec<Vec<f64>>,
}

/// Certificate settings as written (all optional; defaults documented in [`CertifySettings`]).
#[derive(Debug, Deserialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields)]
pub struct CertificateDto {
    /// Relative tolerance of the refinement (default 0.001).
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// Sample budget (default 1048576).
    #[serde(default)]
    pub max_samples: Option<usize>,
    /// Initial uniform samples (default 256).
    #[serde(default)]
    pub initial_samples: Option<usize>,
    /// Flag the path when its guaranteed joint-space distance to a singularity is below this
    /// (rad, ℓ∞ norm; default 0.01). The distance is a guaranteed lower bound from global Lipschitz
    /// constants, so it is conservative: the flag means "not guaranteed this far from a singularity".
    #[serde(default)]
    pub singular_distance_rad: Option<f64>,
}

/// Validated compensator.
#[derive(Debug, Clone, PartialEq)]
pub struct Compensator {
    /// Proposed H0 (m/N).
    pub proposed_h0_m_per_n: f64,
    /// Values to compare (m/N).
    pub compare_h0_m_per_n: Vec<f64>,
    /// τ_h (s).
    pub tau_h_s: f64,
    /// Orthonormal directions in task coordinates.
    pub directions: Vec<Vec<f64>>,
}

/// A loaded, validated study.
#[derive(Debug)]
pub struct Study {
    /// The study file.
    pub path: PathBuf,
    /// Study name.
    pub name: String,
    /// The robot.
    pub chain: Chain,
    /// The gains.
    pub gains: Gains,
    /// The gains file the gains were read from (as recorded in `inputs`).
    pub gains_path: PathBuf,
    /// Task space.
    pub task: TaskSpace,
    /// The commanded trajectory.
    pub trajectory: BuiltTrajectory,
    /// Further named trajectories.
    pub additional_trajectories: Vec<(String, BuiltTrajectory)>,
    /// The compensator.
    pub compensator: Compensator,
    /// Refinement settings.
    pub settings: CertifySettings,
    /// Singular-distance flag threshold (rad).
    pub singular_distance_rad: f64,
    /// Validated contact environment, if the study has one.
    pub environment: Option<crate::sim::Environment>,
    /// Validated simulation options, if the study has them.
    pub simulation: Option<crate::sim::SimOptions>,
    /// Reference outcomes, if the study has them.
    pub reference: Option<Reference>,
    /// Every file read, with its SHA-256.
    pub inputs: InputLog,
}

impl Study {
    /// The sensitivity problem of this study (task, compliances, directions).
    pub fn problem(&self) -> SensitivityProblem {
        SensitivityProblem {
            task: self.task,
            compliance: self.gains.compliance(),
            directions: self.compensator.directions.clone(),
        }
    }

    /// Loads and validates a study file and everything it names.
    pub fn load(path: &Path) -> Result<Self, InputError> {
        let mut log = InputLog::default();
        let text = log.read(path)?;
        let dto: StudyDto = parse_json(path, &text)?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        if dto.schema != "gaincert.study.v1" {
            return Err(InputError::new(
                path,
                Some("schema"),
                format!("expected \"gaincert.study.v1\", got {:?}", dto.schema),
            ));
        }
        let chain = load_robot(path, &dir, &dto.robot, &mut log)?;
        let gains_path = dir.join(&dto.gains);
        let gains = load_gains(&gains_path, &chain, &mut log)?;
        let task = task_space(path, dto.task_space)?;
        let compensator = compensator(path, &dto.compensator, task.dim())?;
        let c = dto.certificate.unwrap_or_default();
        let d = CertifySettings::default();
        let tolerance = match c.tolerance {
            Some(t) if !(t.is_finite() && t > 0.0 && t < 1.0) => {
                return Err(InputError::new(
                    path,
                    Some("certificate.tolerance"),
                    format!("expected a number in (0, 1), got {t}"),
                ));
            }
            Some(t) => t,
            None => d.tolerance,
        };
        let max_samples = c.max_samples.unwrap_or(d.max_samples);
        if max_samples < 2 {
            return Err(InputError::new(
                path,
                Some("certificate.max_samples"),
                "expected at least 2",
            ));
        }
        let initial_samples = c.initial_samples.unwrap_or(d.initial_samples).max(1);
        let singular_distance_rad = positive(
            path,
            "certificate.singular_distance_rad",
            c.singular_distance_rad.unwrap_or(0.01),
        )?;
        let trajectory = trajectory::build(&dto.trajectory, &dir, &chain, &task, &mut log).map_err(|e| {
            if e.file.as_os_str().is_empty() {
                InputError {
                    file: path.to_path_buf(),
                    ..e
                }
            } else {
                e
            }
        })?;
        let mut additional_trajectories = Vec::with_capacity(dto.additional_trajectories.len());
        for (i, t) in dto.additional_trajectories.iter().enumerate() {
            if t.name == "trajectory" || dto.additional_trajectories[..i].iter().any(|o| o.name == t.name) {
                return Err(InputError::new(
                    path,
                    Some(&format!("additional_trajectories[{i}].name")),
                    format!("trajectory name {:?} is used twice", t.name),
                ));
            }
            let built = trajectory::build(&t.trajectory, &dir, &chain, &task, &mut log).map_err(|e| {
                let e = if e.file.as_os_str().is_empty() {
                    InputError {
                        file: path.to_path_buf(),
                        ..e
                    }
                } else {
                    e
                };
                if e.file == path {
                    rename_trajectory_field(e, &format!("additional_trajectories[{i}].trajectory"))
                } else {
                    e
                }
            })?;
            additional_trajectories.push((t.name.clone(), built));
        }
        Ok(Self {
            path: path.to_path_buf(),
            name: dto.name,
            chain,
            gains,
            gains_path,
            task,
            trajectory,
            additional_trajectories,
            compensator,
            settings: CertifySettings {
                tolerance,
                max_samples,
                initial_samples,
            },
            singular_distance_rad,
            environment: dto
                .environment
                .as_ref()
                .map(|e| crate::sim::spec::environment_from_dto(path, "environment", e))
                .transpose()?,
            simulation: dto
                .simulation
                .as_ref()
                .map(|o| crate::sim::spec::options_from_dto(path, "simulation", o))
                .transpose()?,
            reference: dto
                .reference
                .as_ref()
                .map(|r| reference_from_dto(path, r))
                .transpose()?,
            inputs: log,
        })
    }
}

/// The trajectory builder names fields `trajectory.…`; for an additional trajectory the field
/// lives elsewhere in the study.
fn rename_trajectory_field(mut e: InputError, prefix: &str) -> InputError {
    if let Some(f) = e.field.take() {
        e.field = Some(match f.strip_prefix("trajectory") {
            Some(rest) => format!("{prefix}{rest}"),
            None => format!("{prefix}.{f}"),
        });
    }
    e
}

impl Study {
    /// Replaces the compensator's H0 values with command-line ones (`--h0`): the first is the
    /// proposed one, the rest are compared; an empty list keeps the study's. Each must be a
    /// finite H0 ≥ 0 (m/N).
    pub fn override_h0(&mut self, h0_m_per_n: &[f64]) -> Result<(), InputError> {
        let Some((first, rest)) = h0_m_per_n.split_first() else {
            return Ok(());
        };
        if let Some(h) = h0_m_per_n.iter().find(|h| !(h.is_finite() && **h >= 0.0)) {
            return Err(InputError::new(
                "--h0",
                None,
                format!("expected a compensator gain H0 ≥ 0 in m/N, got {h}"),
            ));
        }
        self.compensator.proposed_h0_m_per_n = *first;
        self.compensator.compare_h0_m_per_n = rest.to_vec();
        Ok(())
    }
}

impl Study {
    /// All trajectories with their names: the main one (named `trajectory`) first.
    pub fn trajectories(&self) -> Vec<(&str, &BuiltTrajectory)> {
        std::iter::once(("trajectory", &self.trajectory))
            .chain(self.additional_trajectories.iter().map(|(n, t)| (n.as_str(), t)))
            .collect()
    }
}

/// Loads the robot a study (or the `scan` command) names.
pub fn load_robot(study: &Path, dir: &Path, r: &RobotRefDto, log: &mut InputLog) -> Result<Chain, InputError> {
    let file = dir.join(&r.file);
    let ext = file
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "json" => {
            for (name, given) in [
                ("base_link", r.base_link.is_some()),
                ("tip_link", r.tip_link.is_some()),
                ("tip_offset_m", r.tip_offset_m.is_some()),
            ] {
                if given {
                    return Err(InputError::new(
                        study,
                        Some(&format!("robot.{name}")),
                        "only for URDF robots: a robot JSON names its base and tip itself",
                    ));
                }
            }
            let text = log.read(&file)?;
            robot_json::load(&file, &text)
        }
        "urdf" | "xml" => {
            let base = r
                .base_link
                .as_deref()
                .ok_or_else(|| InputError::new(study, Some("robot.base_link"), "required for a URDF robot"))?;
            let tip = r
                .tip_link
                .as_deref()
                .ok_or_else(|| InputError::new(study, Some("robot.tip_link"), "required for a URDF robot"))?;
            let text = log.read(&file)?;
            urdf::load(&file, &text, base, tip, r.tip_offset_m.unwrap_or([0.0; 3]))
        }
        _ => Err(InputError::new(
            study,
            Some("robot.file"),
            format!("expected a .json robot file or a .urdf, got {:?}", r.file),
        )),
    }
}

/// Loads a gains file (gaincert JSON).
pub fn load_gains(path: &Path, chain: &Chain, log: &mut InputLog) -> Result<Gains, InputError> {
    let text = log.read(path)?;
    gains::load_json(path, &text, chain)
}

/// Validates a task space.
pub fn task_space(path: &Path, t: TaskSpaceDto) -> Result<TaskSpace, InputError> {
    Ok(match t {
        TaskSpaceDto::PlanarXy => TaskSpace::PlanarXy,
        TaskSpaceDto::Translation => TaskSpace::Translation,
        TaskSpaceDto::Full {
            characteristic_length_m,
        } => TaskSpace::Full {
            characteristic_length_m: positive(path, "task_space.characteristic_length_m", characteristic_length_m)?,
        },
    })
}

/// Validates the compensator: H0 values finite and ≥ 0, τ_h > 0, directions of the task's
/// dimension, non-zero and linearly independent (orthonormalised by Gram–Schmidt).
pub fn compensator(path: &Path, c: &CompensatorDto, dim: usize) -> Result<Compensator, InputError> {
    let h0 = |field: &str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(InputError::new(
                path,
                Some(field),
                format!("expected a compensator gain H0 ≥ 0 in m/N, got {v}"),
            ))
        }
    };
    let proposed = h0("compensator.proposed_h0_m_per_n", c.proposed_h0_m_per_n)?;
    let compare = c
        .compare_h0_m_per_n
        .iter()
        .enumerate()
        .map(|(i, &v)| h0(&format!("compensator.compare_h0_m_per_n[{i}]"), v))
        .collect::<Result<Vec<_>, _>>()?;
    let tau = positive(path, "compensator.tau_h_s", c.tau_h_s)?;
    if c.directions.is_empty() {
        return Err(InputError::new(
            path,
            Some("compensator.directions"),
            "give at least one direction (e.g. the wall normal)",
        ));
    }
    let mut basis: Vec<Vec<f64>> = Vec::new();
    for (i, d) in c.directions.iter().enumerate() {
        let f = format!("compensator.directions[{i}]");
        if d.len() != dim {
            return Err(InputError::new(
                path,
                Some(&f),
                format!(
                    "expected {dim} components (the task space's dimension), got {}",
                    d.len()
                ),
            ));
        }
        if d.iter().any(|x| !x.is_finite()) {
            return Err(InputError::new(path, Some(&f), "expected finite numbers"));
        }
        let norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut v: Vec<f64> = d.iter().map(|x| x / norm.max(f64::MIN_POSITIVE)).collect();
        for b in &basis {
            let dot: f64 = v.iter().zip(b).map(|(x, y)| x * y).sum();
            v.iter_mut().zip(b).for_each(|(x, y)| *x -= dot * y);
        }
        let rest = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm < 1e-12 || rest < 1e-9 {
            return Err(InputError::new(
                path,
                Some(&f),
                "direction is zero or linearly dependent on the previous ones",
            ));
        }
        v.iter_mut().for_each(|x| *x /= rest);
        basis.push(v);
    }
    Ok(Compensator {
        proposed_h0_m_per_n: proposed,
        compare_h0_m_per_n: compare,
        tau_h_s: tau,
        directions: basis,
    })
}

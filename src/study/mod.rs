//! The study file (`"schema": "gaincert.study.v1"`): which robot, gains, task space,
//! trajectory, compensator and certificate settings to analyse, and optionally the contact
//! environment, the simulation options and reference outcomes. Paths inside it are relative to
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
//!
//! [`Study::load`] parses the file ([`dto`]), validates everything it names, and records every
//! file read with its SHA-256. Commands do not change a study: they ask questions of it through
//! an immutable [`Scenario`] (the study's gains or a proposed gain file, the study's H0 values or
//! others).

pub mod dto;
mod load;
mod overrides;
mod reference;
mod scenario;
pub mod simulation;
pub mod sweep_grid;

pub use load::{load_gains, load_robot, task_space};
pub use overrides::Override;
pub use reference::{Reference, ReferenceNotes, ReferenceOutcome, ReferenceRun};
pub use scenario::Scenario;

use crate::analysis::CertifySettings;
use crate::input::{Folder, InputError, InputLog, checks, h0_m_per_n};
use crate::kinematics::TaskSpace;
use crate::model::{Chain, Compensator, Gains};
use crate::settings::MAX_H0_VALUES;
use crate::sim::{Environment, SimOptions, WallRanges};
use crate::trajectory::BuiltTrajectory;
use dto::{CompensatorDto, StudyDto};
use std::path::{Path, PathBuf};

/// The compensator gains H0 a study asks about (m/N), each finite and ≥ 0.
#[derive(Debug, Clone, PartialEq)]
pub struct H0Values {
    /// The proposed H0: decides the exit code.
    pub proposed_m_per_n: f64,
    /// Further values to compare.
    pub compare_m_per_n: Vec<f64>,
}

/// The message for a list of more than [`MAX_H0_VALUES`] values.
fn too_many_h0(n: usize) -> String {
    format!(
        "{n} H0 values (the proposed one included): at most {MAX_H0_VALUES} are compared, so that every run gets a line of its own in the tables and figures"
    )
}

impl H0Values {
    /// The study's `compensator.proposed_h0_m_per_n` and `compare_h0_m_per_n`.
    fn from_dto(path: &Path, c: &CompensatorDto) -> Result<Self, InputError> {
        if c.compare_h0_m_per_n.len() >= MAX_H0_VALUES {
            return Err(InputError::new(
                path,
                Some("compensator.compare_h0_m_per_n"),
                too_many_h0(1 + c.compare_h0_m_per_n.len()),
            ));
        }
        let proposed_m_per_n = h0_m_per_n(path, "compensator.proposed_h0_m_per_n", c.proposed_h0_m_per_n)?;
        let compare_m_per_n = c
            .compare_h0_m_per_n
            .iter()
            .enumerate()
            .map(|(i, &v)| h0_m_per_n(path, &format!("compensator.compare_h0_m_per_n[{i}]"), v))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            proposed_m_per_n,
            compare_m_per_n,
        })
    }

    /// A command-line list (`--h0 H…`): the first value is the proposed one, the rest are
    /// compared; `None` for an empty list.
    pub fn from_list(h0_m_per_n: &[f64]) -> Result<Option<Self>, InputError> {
        let Some((first, rest)) = h0_m_per_n.split_first() else {
            return Ok(None);
        };
        if h0_m_per_n.len() > MAX_H0_VALUES {
            return Err(InputError::new("--h0", None, too_many_h0(h0_m_per_n.len())));
        }
        for (i, &h) in h0_m_per_n.iter().enumerate() {
            checks::h0_m_per_n("--h0", h)
                .map_err(|e| InputError::new("--h0", None, format!("value {}: {}", i + 1, e.message)))?;
        }
        Ok(Some(Self {
            proposed_m_per_n: *first,
            compare_m_per_n: rest.to_vec(),
        }))
    }

    /// Every value, the proposed one first.
    pub fn all(&self) -> impl Iterator<Item = f64> + '_ {
        std::iter::once(self.proposed_m_per_n).chain(self.compare_m_per_n.iter().copied())
    }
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
    /// The study's gains.
    pub gains: Gains,
    /// The gains file the gains were read from (as recorded in `inputs`).
    pub gains_path: PathBuf,
    /// Task space.
    pub task: TaskSpace,
    /// The commanded trajectory.
    pub trajectory: BuiltTrajectory,
    /// Further named trajectories.
    pub additional_trajectories: Vec<(String, BuiltTrajectory)>,
    /// The compensator's filter and directions.
    pub compensator: Compensator,
    /// The study's H0 values.
    pub h0: H0Values,
    /// Refinement settings.
    pub settings: CertifySettings,
    /// Singular-distance flag threshold (rad).
    pub singular_distance_rad: f64,
    /// Validated contact environment, if the study has one.
    pub environment: Option<Environment>,
    /// The wall stiffness and friction ranges the sampled-data certificate covers (each `None`:
    /// the environment's single value).
    pub wall_ranges: WallRanges,
    /// Validated simulation options, if the study has them.
    pub simulation: Option<SimOptions>,
    /// Reference outcomes, if the study has them.
    pub reference: Option<Reference>,
    /// The stability chart's grid the report shows (and `gaincert sweep` uses without range
    /// flags), if the study asks for one.
    pub sweep: Option<sweep_grid::Grid>,
    /// Every file read, with its SHA-256.
    pub inputs: InputLog,
}

/// How a study is loaded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadOptions {
    /// Follow file references that leave the study's folder (an absolute path or `..`); by
    /// default they are refused, naming the field.
    pub allow_outside_paths: bool,
    /// `--set KEY=VALUE` changes applied to the study's JSON before it is parsed, in order.
    pub overrides: Vec<Override>,
}

impl Study {
    /// Loads and validates a study file and everything it names, with the default
    /// [`LoadOptions`].
    pub fn load(path: &Path) -> Result<Self, InputError> {
        Self::load_with(path, &LoadOptions::default())
    }

    /// Loads and validates a study file and everything it names. An error in a value an
    /// override changed names the override (`--set KEY=VALUE`) instead of the file.
    pub fn load_with(path: &Path, options: &LoadOptions) -> Result<Self, InputError> {
        Self::load_inner(path, options).map_err(|e| overrides::blame(path, &options.overrides, e))
    }

    fn load_inner(path: &Path, options: &LoadOptions) -> Result<Self, InputError> {
        let mut log = InputLog::default();
        let text = log.read(path)?;
        overrides::record(&mut log, &options.overrides);
        let dto: StudyDto = overrides::parse_with(path, &text, &options.overrides)?;
        let folder = Folder::of(path, "study", options.allow_outside_paths);
        if dto.schema != "gaincert.study.v1" {
            return Err(InputError::new(
                path,
                Some("schema"),
                format!("expected \"gaincert.study.v1\", got {:?}", dto.schema),
            ));
        }
        let chain = load_robot(path, &folder, &dto.robot, &mut log)?;
        let gains_path = folder
            .resolve(&dto.gains)
            .map_err(|why| InputError::new(path, Some("gains"), why))?;
        let gains = load_gains(&gains_path, &chain, &mut log)?;
        let task = task_space(path, dto.task_space)?;
        let h0 = H0Values::from_dto(path, &dto.compensator)?;
        let compensator = Compensator::new(dto.compensator.tau_h_s, &dto.compensator.directions, task.dim())
            .map_err(|e| e.in_object(path, "compensator"))?;
        let (settings, singular_distance_rad) = load::certificate_settings(path, dto.certificate)?;
        let trajectory = load::build_trajectory(path, &folder, &dto.trajectory, &chain, &task, &mut log)?;
        let additional_trajectories =
            load::additional_trajectories(path, &folder, &dto.additional_trajectories, &chain, &task, &mut log)?;
        let environment = dto
            .environment
            .as_ref()
            .map(|e| simulation::environment_from_dto(path, "environment", e))
            .transpose()?;
        let wall_ranges = match &dto.environment {
            Some(e) => simulation::wall_ranges_from_dto(path, "environment", e)?,
            None => WallRanges::default(),
        };
        let simulation = dto
            .simulation
            .as_ref()
            .map(|o| simulation::options_from_dto(path, "simulation", o))
            .transpose()?;
        // Both or neither: half an implementation would fall back to eq. (19) unnoticed.
        match (&environment, &simulation) {
            (Some(_), None) => return Err(half_implementation(path, "simulation", "environment")),
            (None, Some(_)) => return Err(half_implementation(path, "environment", "simulation")),
            _ => {}
        }
        let reference = dto
            .reference
            .as_ref()
            .map(|r| reference::reference_from_dto(path, r))
            .transpose()?;
        let sweep = dto.sweep.as_ref().map(|d| sweep_grid::from_dto(path, d)).transpose()?;
        if sweep.is_some() && simulation.is_none() {
            return Err(InputError::new(
                path,
                Some("sweep"),
                "a stability chart simulates the loop: the study needs `environment` and `simulation` sections for it",
            ));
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
            h0,
            settings,
            singular_distance_rad,
            environment,
            wall_ranges,
            simulation,
            reference,
            sweep,
            inputs: log,
        })
    }

    /// The question the study itself asks: its gains, its H0 values.
    pub fn scenario(&self) -> Scenario<'_> {
        Scenario::new(self)
    }

    /// All trajectories with their names: the main one (named `trajectory`) first.
    pub fn trajectories(&self) -> Vec<(&str, &BuiltTrajectory)> {
        std::iter::once(("trajectory", &self.trajectory))
            .chain(self.additional_trajectories.iter().map(|(n, t)| (n.as_str(), t)))
            .collect()
    }
}

/// A study that gives `present` but not `missing`: `environment` and `simulation` together
/// describe the loop as implemented (the sampled-data certificate and the closed-loop
/// validation need both).
fn half_implementation(path: &Path, missing: &str, present: &str) -> InputError {
    InputError::new(
        path,
        Some(missing),
        format!(
            "missing: the study gives `{present}` but not `{missing}`; the two together describe the loop as implemented (the sampled-data certificate and the closed-loop validation need both): give both, or neither for the eq. (19) analysis alone"
        ),
    )
}

//! The study file as written (`"schema": "gaincert.study.v1"`): serde DTOs with
//! `deny_unknown_fields`, turned into validated types by [`super::Study::load`].

use super::reference::ReferenceOutcome;
use super::simulation::{EnvironmentDto, SimulationDto};
use crate::trajectory::TrajectoryDto;
use serde::Deserialize;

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
    pub trajectory: TrajectoryDto,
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
    pub environment: Option<EnvironmentDto>,
    /// Simulation and controller options (needed by `simulate` and `--validate`).
    #[serde(default)]
    pub simulation: Option<SimulationDto>,
    /// Published or experimental outcomes to compare the simulation with (`simulate` tables).
    #[serde(default)]
    pub reference: Option<ReferenceDto>,
    /// A stability chart for the report (the ranges of `gaincert sweep`; needs `environment`
    /// and `simulation`).
    #[serde(default)]
    pub sweep: Option<SweepDto>,
}

/// The `sweep` object: one or two parameter ranges, each `"A:B:N"` (N values from A to B) as
/// on `gaincert sweep`'s command line.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepDto {
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// H0 range (m/N).
    #[serde(default)]
    pub h0_m_per_n: Option<String>,
    /// Wall stiffness range (N/m).
    #[serde(default)]
    pub stiffness_n_per_m: Option<String>,
    /// Friction coefficient range.
    #[serde(default)]
    pub friction_coefficient: Option<String>,
    /// Controller period range (s).
    #[serde(default)]
    pub controller_period_s: Option<String>,
    /// Range of the factor on Kp and Kv.
    #[serde(default)]
    pub gain_scale: Option<String>,
    /// Space the ranges logarithmically.
    #[serde(default)]
    pub log: bool,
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
    /// The published band of the singular values of S along the path (m/N), if given.
    #[serde(default)]
    pub sigma_s_band_m_per_n: Option<[f64; 2]>,
    /// Why each comparison may differ, shown under the report's table.
    #[serde(default)]
    pub notes: Option<ReferenceNotesDto>,
}

/// Why the model and the reference may differ, per comparison.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ReferenceNotesDto {
    /// About the σ(S) band.
    #[serde(default)]
    pub sigma: Option<String>,
    /// About the force reductions.
    #[serde(default)]
    pub force: Option<String>,
    /// About the outcomes.
    #[serde(default)]
    pub outcome: Option<String>,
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

/// A named trajectory.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NamedTrajectoryDto {
    /// Name (unique within the study; `trajectory` is the main one's).
    pub name: String,
    /// The trajectory.
    pub trajectory: TrajectoryDto,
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
    /// Relative tolerance of the refinement (default [`crate::settings::CERTIFY_TOLERANCE`]).
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// Sample budget (default [`crate::settings::CERTIFY_MAX_SAMPLES`]).
    #[serde(default)]
    pub max_samples: Option<usize>,
    /// Initial uniform samples (default [`crate::settings::CERTIFY_INITIAL_SAMPLES`]).
    #[serde(default)]
    pub initial_samples: Option<usize>,
    /// Flag the path when its guaranteed joint-space distance to a singularity is below this
    /// (rad, ℓ∞ norm; default [`crate::settings::SINGULAR_DISTANCE_RAD`]). The distance is a guaranteed lower bound from global Lipschitz
    /// constants, so it is conservative: the flag means "not guaranteed this far from a singularity".
    #[serde(default)]
    pub singular_distance_rad: Option<f64>,
}

//! Loading what a study names: the robot (gaincert JSON or URDF), the gains file, the task
//! space, the certificate settings and the trajectories, each validated with errors naming the
//! study's field.

use super::dto::{CertificateDto, NamedTrajectoryDto, RobotRefDto, TaskSpaceDto};
use crate::analysis::CertifySettings;
use crate::input::{Folder, InputError, InputLog, positive};
use crate::kinematics::TaskSpace;
use crate::model::{Chain, Gains, gains, robot_json, urdf};
use crate::trajectory::{self, BuiltTrajectory, TrajectoryDto};
use std::path::Path;

/// Loads the robot a study (or the `scan` command) names.
pub fn load_robot(study: &Path, folder: &Folder, r: &RobotRefDto, log: &mut InputLog) -> Result<Chain, InputError> {
    let file = folder
        .resolve(&r.file)
        .map_err(|why| InputError::new(study, Some("robot.file"), why))?;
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

/// The certificate settings and the singular-distance threshold (rad), each absent one at its
/// default ([`crate::settings`]).
pub(super) fn certificate_settings(
    path: &Path,
    c: Option<CertificateDto>,
) -> Result<(CertifySettings, f64), InputError> {
    let c = c.unwrap_or_default();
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
        c.singular_distance_rad
            .unwrap_or(crate::settings::SINGULAR_DISTANCE_RAD),
    )?;
    let settings = CertifySettings {
        tolerance,
        max_samples,
        initial_samples,
    };
    Ok((settings, singular_distance_rad))
}

/// Builds a study trajectory; an error without a file is the study's own.
pub(super) fn build_trajectory(
    path: &Path,
    folder: &Folder,
    spec: &TrajectoryDto,
    chain: &Chain,
    task: &TaskSpace,
    log: &mut InputLog,
) -> Result<BuiltTrajectory, InputError> {
    trajectory::build(spec, folder, chain, task, log).map_err(|e| {
        if e.file.as_os_str().is_empty() {
            InputError {
                file: path.to_path_buf(),
                ..e
            }
        } else {
            e
        }
    })
}

/// The further named trajectories; names must be unique and not `trajectory`.
pub(super) fn additional_trajectories(
    path: &Path,
    folder: &Folder,
    named: &[NamedTrajectoryDto],
    chain: &Chain,
    task: &TaskSpace,
    log: &mut InputLog,
) -> Result<Vec<(String, BuiltTrajectory)>, InputError> {
    let mut out = Vec::with_capacity(named.len());
    for (i, t) in named.iter().enumerate() {
        if t.name == "trajectory" || named[..i].iter().any(|o| o.name == t.name) {
            return Err(InputError::new(
                path,
                Some(&format!("additional_trajectories[{i}].name")),
                format!("trajectory name {:?} is used twice", t.name),
            ));
        }
        let built = build_trajectory(path, folder, &t.trajectory, chain, task, log).map_err(|e| {
            if e.file == path {
                rename_trajectory_field(e, &format!("additional_trajectories[{i}].trajectory"))
            } else {
                e
            }
        })?;
        out.push((t.name.clone(), built));
    }
    Ok(out)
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

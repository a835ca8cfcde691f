//! Baselines: the numbers of a previous certificate that a proposed gain file must not lose.
//!
//! Accepted files: a certificate (`gaincert certify --json`, schema `gaincert.certificate.v1`),
//! which is the study's main trajectory (named `trajectory`), or a previous `gaincert check
//! --format json` report (schema `gaincert.check.v1`), which holds every trajectory by name.

use crate::input::InputError;
use crate::input::{parse_json, read_text};
use crate::validation::certificate::SCHEMA as CERTIFICATE_SCHEMA;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The numbers of one trajectory in the baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineEntry {
    /// Trajectory name.
    pub name: String,
    /// Robot joints of the baseline, chain order.
    pub joints: Vec<String>,
    /// Certified H0 by eq. (19) (m/N).
    pub max_certified_m_per_n: f64,
    /// Certified H0 by the structured bound (m/N).
    pub max_certified_structured_m_per_n: f64,
    /// Guaranteed joint-space distance to a singularity (rad).
    pub singular_margin_rad: f64,
}

/// A loaded baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct Baseline {
    /// The file.
    pub path: PathBuf,
    /// Per trajectory.
    pub trajectories: Vec<BaselineEntry>,
}

impl Baseline {
    /// The entry of a trajectory.
    pub fn get(&self, name: &str) -> Option<&BaselineEntry> {
        self.trajectories.iter().find(|t| t.name == name)
    }
}

#[derive(Deserialize)]
struct SchemaDto {
    schema: String,
}

/// The fields of a certificate a baseline uses (the certificate has many more; they are not
/// needed, so unknown fields are accepted here).
#[derive(Deserialize)]
struct CertDto {
    robot: RobotDto,
    h0: H0Dto,
    singularity: SingularityDto,
}

#[derive(Deserialize)]
struct RobotDto {
    joints: Vec<String>,
}

#[derive(Deserialize)]
struct H0Dto {
    max_certified: f64,
    max_certified_structured: f64,
}

#[derive(Deserialize)]
struct SingularityDto {
    margin_rad: f64,
}

#[derive(Deserialize)]
struct ReportDto {
    trajectories: Vec<ReportTrajectoryDto>,
}

#[derive(Deserialize)]
struct ReportTrajectoryDto {
    name: String,
    certificate: CertDto,
}

fn entry(path: &Path, field: &str, name: String, c: CertDto) -> Result<BaselineEntry, InputError> {
    let finite = |f: &str, v: f64| {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(InputError::new(
                path,
                Some(&format!("{field}{f}")),
                format!("expected a finite number, got {v}"),
            ))
        }
    };
    Ok(BaselineEntry {
        name,
        joints: c.robot.joints,
        max_certified_m_per_n: finite("h0.max_certified", c.h0.max_certified)?,
        max_certified_structured_m_per_n: finite("h0.max_certified_structured", c.h0.max_certified_structured)?,
        singular_margin_rad: finite("singularity.margin_rad", c.singularity.margin_rad)?,
    })
}

/// Loads a baseline certificate or check report.
pub fn load(path: &Path) -> Result<Baseline, InputError> {
    let text = read_text(path)?;
    let schema = parse_json::<SchemaDto>(path, &text)?.schema;
    let trajectories = if schema == CERTIFICATE_SCHEMA {
        vec![entry(
            path,
            "",
            "trajectory".into(),
            parse_json::<CertDto>(path, &text)?,
        )?]
    } else if schema == super::SCHEMA {
        let r: ReportDto = parse_json(path, &text)?;
        let mut v = Vec::with_capacity(r.trajectories.len());
        for (i, t) in r.trajectories.into_iter().enumerate() {
            v.push(entry(
                path,
                &format!("trajectories[{i}].certificate."),
                t.name,
                t.certificate,
            )?);
        }
        v
    } else {
        return Err(InputError::new(
            path,
            Some("schema"),
            format!(
                "expected a certificate ({CERTIFICATE_SCHEMA:?}) or a check report ({:?}), got {schema:?}",
                super::SCHEMA
            ),
        ));
    };
    if trajectories.is_empty() {
        return Err(InputError::new(
            path,
            Some("trajectories"),
            "the baseline holds no trajectory",
        ));
    }
    Ok(Baseline {
        path: path.to_path_buf(),
        trajectories,
    })
}

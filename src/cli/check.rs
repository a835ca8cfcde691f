//! `gaincert check`: the CI gate on a proposed gain file.

use super::Outcome;
use crate::check::format::{self, Format};
use crate::check::{self as gate, CheckOptions, baseline, gainfile};
use crate::input::InputError;
use std::path::PathBuf;

/// `gaincert check --study STUDY.json --gains FILE [options]`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The study file (robot, trajectories, compensator).
    #[arg(long, value_name = "STUDY.json")]
    pub study: PathBuf,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub load: super::StudyLoadArgs,
    /// The proposed gain file: gaincert JSON (.json) or ros2_control YAML (.yaml, .yml).
    #[arg(long, value_name = "FILE")]
    pub gains: PathBuf,
    /// ros2_control: the controller whose gains to read, when the file holds several.
    #[arg(long, value_name = "NAME")]
    pub controller: Option<String>,
    /// H0 to certify (m/N); default: the study's proposed H0.
    #[arg(long = "h0", value_name = "H", allow_hyphen_values = true)]
    pub h0: Option<f64>,
    /// Relative margin: H0·(1+M) must be certified (0.1 = 10 %).
    #[arg(long, value_name = "M", default_value_t = 0.0, allow_hyphen_values = true)]
    pub margin: f64,
    /// Certify with the structured bound along the compensator directions instead of eq. (19).
    #[arg(long)]
    pub structured: bool,
    /// Smallest guaranteed joint-space distance to a singular configuration (rad); default: the
    /// study's certificate.singular_distance_rad.
    #[arg(long, value_name = "R", allow_hyphen_values = true)]
    pub min_singular_margin: Option<f64>,
    /// Also run the closed-loop simulation at the requested H0 (needs the study's
    /// `environment` and `simulation`); an unstable run fails the check.
    #[arg(long)]
    pub validate: bool,
    /// Baseline: a certificate (`certify --json`) or a previous `check --format json` report.
    #[arg(long, value_name = "CERT.json")]
    pub baseline: Option<PathBuf>,
    /// Largest allowed fall (%) of the certified H0 bound and of the singular margin against the
    /// baseline.
    #[arg(
        long,
        value_name = "P",
        default_value_t = 0.0,
        requires = "baseline",
        allow_hyphen_values = true
    )]
    pub max_regression: f64,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Human)]
    pub format: Format,
    /// The H0 check's criterion on the main trajectory: `sampled` (default for studies with
    /// `environment` and `simulation`), `eq19` (default otherwise) or `both`.
    #[arg(long, value_enum)]
    pub criterion: Option<crate::validation::sampled::Criterion>,
}

pub(super) fn run(a: CheckArgs) -> anyhow::Result<Outcome> {
    let f = a.format;
    match check(a) {
        Ok((text, passed)) => {
            print!("{text}");
            Ok(if passed { Outcome::Pass } else { Outcome::Fail })
        }
        Err(e) => {
            // Machine formats also report bad input on stdout, where CI reads them.
            if let Some(text) = format::render_input_error(&e, f) {
                print!("{text}");
            }
            Err(e.into())
        }
    }
}

fn check(a: CheckArgs) -> Result<(String, bool), InputError> {
    let f = a.format;
    let r = report(a)?;
    Ok((format::render(&r, f), r.passed))
}

/// The check's report, computed as the command computes it but not printed (for programs
/// embedding gaincert).
pub fn report(a: CheckArgs) -> Result<gate::CheckReport, InputError> {
    let opts = CheckOptions {
        h0_m_per_n: a.h0,
        margin_relative: a.margin,
        structured: a.structured,
        min_singular_margin_rad: a.min_singular_margin,
        validate: a.validate,
        baseline: None,
        max_regression_percent: a.max_regression,
        criterion: a.criterion,
    };
    opts.validate_values()?;
    let study = a.load.load(&a.study)?;
    let gf = gainfile::load(&a.gains, &study.chain, a.controller.as_deref())?;
    let baseline = a.baseline.as_deref().map(baseline::load).transpose()?;
    gate::run(&study, &gf, &CheckOptions { baseline, ..opts })
}

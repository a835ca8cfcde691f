//! `gaincert report` and the `--report DIR` of `certify`: argument handling only; the work is
//! [`crate::report::generate`].

use super::Outcome;
use crate::analysis::certify::PathCertificate;
use crate::report::document::PaperComparison;
use crate::report::generate::{GeneratedReport, ReportOptions, ValidationMode, generate_report, report_certificate};
use crate::sim::SimRun;
use crate::study::Scenario;
use crate::validation::certificate::Certificate;
use anyhow::Context;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// `gaincert report STUDY.json [--out DIR] [--h0 H ...] [--paper] [--no-validate] [--criterion C]`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The study file.
    pub study: PathBuf,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub load: super::StudyLoadArgs,
    /// Output folder for index.html, report.md, certificate.json and the figures (SVG and PNG)
    /// (default: out/<study name>/report).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// H0 values (m/N) replacing the study's: the first is the proposed one, the others are
    /// compared.
    #[arg(long = "h0", num_args = 1.., value_name = "H", allow_negative_numbers = true)]
    pub h0: Vec<f64>,
    /// Set the study's `reference` (published σ band, force reductions and outcomes) beside
    /// gaincert's figures (table 7); the study must have one.
    #[arg(long)]
    pub paper: bool,
    /// Do not run the closed-loop validation even if the study has `environment` and
    /// `simulation` sections (the report then says validation was not run).
    #[arg(long)]
    pub no_validate: bool,
    /// The certificate's criterion, as for `certify`: `sampled` (default for studies with
    /// `environment` and `simulation`), `eq19` (default otherwise) or `both`.
    #[arg(long, value_enum)]
    pub criterion: Option<crate::validation::sampled::Criterion>,
}

/// Whether to show progress bars: on a terminal, and not when `CI` is set.
pub(super) fn progress_wanted() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("CI").is_none()
}

/// The command line as typed (program name `gaincert`), shell-quoted, for the report's
/// "regenerate with" line. It depends only on the arguments, so reports stay reproducible.
pub(super) fn command_line() -> String {
    let quote = |s: String| {
        let plain = !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "_-./=:,+@%".contains(c));
        if plain {
            s
        } else {
            format!("'{}'", s.replace('\'', "'\\''"))
        }
    };
    std::iter::once("gaincert".to_string())
        .chain(
            std::env::args_os()
                .skip(1)
                .map(|a| quote(a.to_string_lossy().into_owned())),
        )
        .collect::<Vec<_>>()
        .join(" ")
}

fn print_written(g: &GeneratedReport) {
    println!("{}", g.certificate.verdict.message);
    match (&g.certificate.validation, &g.validation_skipped) {
        (Some(v), _) if !v.consistent => println!(
            "validation: COUNTEREXAMPLE — certified H0 {:?} m/N simulated unstable (shown in the report)",
            v.counterexamples_m_per_n
        ),
        (Some(v), _) if v.eq19_counterexamples_m_per_n.is_empty() => {
            println!("validation: every certified H0 simulated stable")
        }
        (Some(v), _) => println!(
            "validation: every H0 certified by the {} criterion simulated stable; eq. (19) certifies H0 {:?} m/N, which simulated unstable (shown in the report)",
            v.criterion.name(),
            v.eq19_counterexamples_m_per_n
        ),
        (None, Some(why)) => println!("validation not run: {why}"),
        (None, None) => println!("validation not run"),
    }
    println!(
        "wrote {} ({} and {} figures as SVG and PNG beside it, certificate.json)",
        g.files.index_html.display(),
        g.files
            .report_md
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        g.files.figures.len()
    );
}

pub(super) fn run(a: ReportArgs) -> anyhow::Result<Outcome> {
    let study = a.load.load(&a.study)?;
    let scenario = study.scenario().with_h0_list(&a.h0)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&study.name).join("report"));
    let opts = ReportOptions {
        validation: if a.no_validate {
            ValidationMode::Skip
        } else {
            ValidationMode::IfConfigured
        },
        paper: paper(&a, &study)?,
        command: Some(command_line()),
        progress: progress_wanted(),
        criterion: a.criterion,
        ..Default::default()
    };
    let g = generate_report(&scenario, &opts, &out).with_context(|| format!("report into {}", out.display()))?;
    print_written(&g);
    // The report is the product: written means success, whatever it concludes (`certify` and
    // `check` are the gates).
    Ok(Outcome::Pass)
}

/// `certify --report DIR`: the report of the certificate `certify` computed.
pub(super) fn write_for_certify(
    scenario: &Scenario,
    pc: &PathCertificate,
    cert: &Certificate,
    runs: Option<Vec<SimRun>>,
    dir: &Path,
) -> anyhow::Result<()> {
    let opts = ReportOptions {
        command: Some(command_line()),
        progress: progress_wanted(),
        ..Default::default()
    };
    let g = report_certificate(scenario, pc, cert.clone(), runs, &opts, dir)
        .with_context(|| format!("report into {}", dir.display()))?;
    // stderr: `certify --json` keeps stdout for the certificate.
    eprintln!("wrote report {}", g.files.index_html.display());
    Ok(())
}

/// `--paper`: the comparison with the study's reference outcomes.
fn paper(a: &ReportArgs, study: &crate::study::Study) -> Result<Option<PaperComparison>, crate::input::InputError> {
    if !a.paper {
        return Ok(None);
    }
    let r = study.reference.as_ref().ok_or_else(|| {
        crate::input::InputError::new(
            "--paper",
            None,
            format!(
                "the study {} has no `reference` section: nothing published to compare with",
                study.path.display()
            ),
        )
    })?;
    Ok(Some(PaperComparison::from_reference(r)))
}

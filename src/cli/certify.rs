//! `gaincert certify`.

use super::{CertifyArgs, Outcome};
use crate::analysis::PathCertificate;
use crate::analysis::samples::samples_table;
use crate::output;
use crate::report::summary;
use crate::sim::SimRun;
use crate::study::Study;
use crate::validation::certificate::Certificate;
use crate::validation::certificate::certify_scenario;
use crate::validation::closed_loop;
use crate::validation::sampled::{Criterion, apply_criterion};
use std::path::PathBuf;

/// What `certify` computes for a study: the sampled trajectory, the certificate (with the
/// criterion applied and, if asked, the closed-loop validation) and the validation's runs.
#[derive(Debug)]
pub struct Certified {
    /// The samples along the trajectory.
    pub path: PathCertificate,
    /// The certificate, as `certificate.json` holds it.
    pub certificate: Certificate,
    /// The validation's runs (for the report's figures), when validated.
    pub runs: Option<Vec<SimRun>>,
}

impl Certified {
    /// Pass when the proposed H0 is certified and the validation (if run) agrees.
    pub fn outcome(&self) -> Outcome {
        let consistent = self.certificate.validation.as_ref().is_none_or(|v| v.consistent);
        if self.certificate.verdict.proposed_certified && consistent {
            Outcome::Pass
        } else {
            Outcome::Fail
        }
    }
}

/// Certifies `study` as the command does (`h0` replacing the study's H0 values when not
/// empty; the criterion's default for the study when `None`), without writing or printing.
pub fn certified(study: &Study, h0: &[f64], criterion: Option<Criterion>, validate: bool) -> anyhow::Result<Certified> {
    let scenario = study.scenario().with_h0_list(h0)?;
    let (path, mut certificate) = certify_scenario(&scenario);
    let criterion = criterion.unwrap_or_else(|| Criterion::default_for(&scenario));
    apply_criterion(&mut certificate, &scenario, criterion)?;
    let mut runs = None;
    if validate {
        let (v, r) = closed_loop::validate(&scenario, &certificate)?;
        certificate.validation = Some(v);
        runs = Some(r);
    }
    Ok(Certified {
        path,
        certificate,
        runs,
    })
}

pub(super) fn run(a: CertifyArgs) -> anyhow::Result<Outcome> {
    let study = a.load.load(&a.study)?;
    let done = certified(&study, &a.h0, a.criterion, a.validate)?;
    let outcome = done.outcome();
    let out = a.out.unwrap_or_else(|| PathBuf::from("out").join(&study.name));
    let json = output::write_json(&out.join("certificate.json"), &done.certificate)?;
    samples_table(&study.chain, &study.trajectory.trajectory, &done.path).write_to(&out.join("samples.csv"))?;
    if let Some(dir) = &a.report {
        let scenario = study.scenario().with_h0_list(&a.h0)?;
        super::report::write_for_certify(&scenario, &done.path, &done.certificate, done.runs, dir)?;
    }
    if a.json {
        output::print_text(&json);
    } else {
        output::print_text(&summary::certificate_text(&done.certificate));
        println!("\nwrote {}", out.join("certificate.json").display());
    }
    Ok(outcome)
}

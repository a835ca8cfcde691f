//! `gaincert certify`.

use super::{CertifyArgs, Outcome};
use crate::analysis::samples::samples_table;
use crate::output;
use crate::report::summary;
use crate::validation::certificate::certify_scenario;
use crate::validation::closed_loop::validate;
use crate::validation::sampled::{Criterion, apply_criterion};
use std::path::PathBuf;

pub(super) fn run(a: CertifyArgs) -> anyhow::Result<Outcome> {
    let study = a.load.load(&a.study)?;
    let scenario = study.scenario().with_h0_list(&a.h0)?;
    let (pc, mut cert) = certify_scenario(&scenario);
    let criterion = a.criterion.unwrap_or_else(|| Criterion::default_for(&scenario));
    apply_criterion(&mut cert, &scenario, criterion)?;
    // The runs are kept for --report, whose figures need their time series.
    let mut runs = None;
    if a.validate {
        let (v, r) = validate(&scenario, &cert)?;
        cert.validation = Some(v);
        runs = Some(r);
    }
    let out = a.out.unwrap_or_else(|| PathBuf::from("out").join(&study.name));
    let json = output::write_json(&out.join("certificate.json"), &cert)?;
    samples_table(&study.chain, &study.trajectory.trajectory, &pc).write_to(&out.join("samples.csv"))?;
    if let Some(dir) = &a.report {
        super::report::write_for_certify(&scenario, &pc, &cert, runs, dir)?;
    }
    if a.json {
        output::print_text(&json);
    } else {
        output::print_text(&summary::certificate_text(&cert));
        println!("\nwrote {}", out.join("certificate.json").display());
    }
    let consistent = cert.validation.as_ref().is_none_or(|v| v.consistent);
    Ok(if cert.verdict.proposed_certified && consistent {
        Outcome::Pass
    } else {
        Outcome::Fail
    })
}

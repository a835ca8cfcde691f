//! `gaincert certify`.

use super::{CertifyArgs, Outcome};
use crate::validation::certificate::certify_scenario;
use crate::validation::closed_loop::validate;
use crate::report::{atomic_write, summary};
use crate::study::Study;
use anyhow::Context;
use std::fmt::Write;
use std::path::PathBuf;

pub(super) fn run(a: CertifyArgs) -> anyhow::Result<Outcome> {
    let study = Study::load(&a.study)?;
    let scenario = study.scenario().with_h0_list(&a.h0)?;
    let (pc, mut cert) = certify_scenario(&scenario);
    // The runs are kept for --report, whose figures need their time series.
    let mut runs = None;
    if a.validate {
        let (v, r) = validate(&scenario, &cert)?;
        cert.validation = Some(v);
        runs = Some(r);
    }
    let out = a.out.unwrap_or_else(|| PathBuf::from("out").join(&study.name));
    let json = serde_json::to_string_pretty(&cert)? + "\n";
    atomic_write(&out.join("certificate.json"), json.as_bytes())
        .with_context(|| format!("cannot write {}", out.join("certificate.json").display()))?;
    let mut csv = String::from("t_s");
    for j in &study.chain.joints {
        let _ = write!(csv, ",{}", j.name);
    }
    csv.push_str(",x_m,y_m,z_m,sigma_min_s,sigma_max_s,sigma_min_j,manipulability,structured_gain_n_per_m\n");
    let mut q = vec![0.0; study.chain.dof()];
    for s in &pc.samples {
        study.trajectory.trajectory.position(s.t_s, &mut q);
        let _ = write!(csv, "{}", s.t_s);
        for v in &q {
            let _ = write!(csv, ",{v}");
        }
        let m = &s.m;
        let _ = writeln!(
            csv,
            ",{},{},{},{},{},{},{},{}",
            m.world_tip_m[0],
            m.world_tip_m[1],
            m.world_tip_m[2],
            m.sigma_min_s,
            m.sigma_max_s,
            m.sigma_min_j,
            m.manipulability,
            m.structured_gain_n_per_m
        );
    }
    atomic_write(&out.join("samples.csv"), csv.as_bytes())
        .with_context(|| format!("cannot write {}", out.join("samples.csv").display()))?;
    if let Some(dir) = &a.report {
        super::report::write_for_certify(&scenario, &pc, &cert, runs, dir)?;
    }
    if a.json {
        print!("{json}");
    } else {
        print!("{}", summary::certificate_text(&cert));
        println!("\nwrote {}", out.join("certificate.json").display());
    }
    let consistent = cert.validation.as_ref().is_none_or(|v| v.consistent);
    Ok(if cert.verdict.proposed_certified && consistent {
        Outcome::Pass
    } else {
        Outcome::Fail
    })
}

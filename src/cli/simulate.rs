//! `gaincert simulate`: one or more closed-loop runs of a study, their time series and summaries,
//! and (for several H0) the table against the study's reference outcomes.

use super::{Outcome, SimulateArgs};
use crate::validation::certificate::certify_scenario;
use crate::validation::closed_loop::{RunSummary, sweep_h0};
use crate::report::atomic_write;
use crate::report::summary::sweep_table;
use crate::sim::{SimRun, Verdict};
use crate::input::InputError;
use crate::study::Study;
use crate::validation::RunRole;
use anyhow::Context;
use std::fmt::Write;
use std::path::{Path, PathBuf};

pub(super) fn run(a: SimulateArgs) -> anyhow::Result<Outcome> {
    for (i, &h) in a.h0.iter().enumerate() {
        if !(h.is_finite() && h >= 0.0) {
            return Err(InputError::new(
                "--h0",
                None,
                format!("value {}: expected a compensator gain H0 ≥ 0 in m/N, got {h}", i + 1),
            )
            .into());
        }
    }
    let study = Study::load(&a.study)?;
    let scenario = study.scenario();
    let (_, cert) = certify_scenario(&scenario);
    let (sweep, runs) = sweep_h0(&scenario, &cert, &a.h0, a.boundary)?;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&study.name));
    let mut summaries = Vec::new();
    for (s, r) in sweep.runs.iter().zip(&runs).filter(|(s, _)| s.role != RunRole::Baseline) {
        let dir = out.join(format!("sim_h0_{}", s.h0_m_per_n));
        summaries.push(write_run(&study, s, r, &dir)?);
    }
    let single = a.h0.len() == 1 && !a.boundary && !a.markdown;
    if a.json {
        if single {
            print!("{}", serde_json::to_string_pretty(&summaries[0])? + "\n");
        } else {
            let v = serde_json::json!({
                "schema": "gaincert.simulation-sweep.v1",
                "tool_version": env!("CARGO_PKG_VERSION"),
                "inputs_sha256": study.inputs.combined_sha256(),
                "sweep": sweep,
                "reference": study.reference,
            });
            print!("{}", serde_json::to_string_pretty(&v)? + "\n");
        }
    } else if single {
        let r = &sweep.runs[0];
        let mt = &r.metrics;
        println!("H0 = {} m/N: {:?} — {}", r.h0_m_per_n, r.verdict, r.explanation);
        let f = |v: Option<f64>| v.map(|x| format!("{x:.2} N")).unwrap_or_else(|| "—".into());
        println!(
            "  impact peak {}, mean steady normal force {}, reduction vs H0 = 0 {}, contact losses after the transient {}",
            f(mt.impact_peak_force_n),
            f(mt.mean_steady_normal_force_n),
            r.force_reduction
                .map(|x| format!("{:.1} %", 100.0 * x))
                .unwrap_or_else(|| "—".into()),
            mt.contact_losses_after_transient
        );
        for w in &r.warnings {
            println!("  warning: {w}");
        }
        let dir = out.join(format!("sim_h0_{}", r.h0_m_per_n));
        println!(
            "wrote {} and {}",
            dir.join("timeseries.csv").display(),
            dir.join("summary.json").display()
        );
    } else {
        print!("{}", sweep_table(&sweep, study.reference.as_ref(), a.markdown));
    }
    let unstable = sweep
        .runs
        .iter()
        .any(|r| r.role != RunRole::Baseline && r.verdict == Verdict::Unstable);
    Ok(if unstable { Outcome::Fail } else { Outcome::Pass })
}

/// Writes one run's timeseries.csv and summary.json into `dir`; returns the summary.
fn write_run(study: &Study, s: &RunSummary, run: &SimRun, dir: &Path) -> anyhow::Result<serde_json::Value> {
    let series = &run.series;
    let (n, m) = (series.dof, series.task_dim);
    let names: Vec<&str> = study.chain.joint_names();
    let mut csv = String::from("t_s");
    for j in &names {
        let _ = write!(csv, ",q_{j}_rad");
    }
    for j in &names {
        let _ = write!(csv, ",qd_{j}_rad_per_s");
    }
    csv.push_str(",world_tip_x_m,world_tip_y_m,world_tip_z_m,normal_force_n,tangential_force_n");
    for i in 0..m {
        let _ = write!(csv, ",delta_x{i}_m");
    }
    for j in &names {
        let _ = write!(csv, ",tau_{j}_nm");
    }
    csv.push('\n');
    for k in 0..series.t_s.len() {
        let _ = write!(csv, "{}", series.t_s[k]);
        for v in series.q[k * n..(k + 1) * n]
            .iter()
            .chain(&series.qd[k * n..(k + 1) * n])
            .chain(&series.tip_world_m[k * 3..k * 3 + 3])
        {
            let _ = write!(csv, ",{v}");
        }
        let _ = write!(csv, ",{},{}", series.normal_force_n[k], series.tangential_force_n[k]);
        for v in series.delta_x_task_m[k * m..(k + 1) * m]
            .iter()
            .chain(&series.tau[k * n..(k + 1) * n])
        {
            let _ = write!(csv, ",{v}");
        }
        csv.push('\n');
    }
    let summary = serde_json::json!({
        "schema": "gaincert.simulation.v1",
        "tool_version": env!("CARGO_PKG_VERSION"),
        "inputs_sha256": study.inputs.combined_sha256(),
        "inputs": study.inputs.files,
        "h0_m_per_n": s.h0_m_per_n,
        "certified_eq19": s.certified,
        "verdict": run.report.verdict,
        "reason": run.report.reason,
        "explanation": run.report.explanation,
        "metrics": run.report.metrics,
        "force_reduction": s.force_reduction,
        "actual_path": s.actual_path,
        "environment": run.environment,
        "options": run.options,
        "warnings": run.warnings,
    });
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    atomic_write(&dir.join("timeseries.csv"), csv.as_bytes())
        .with_context(|| format!("cannot write {}", dir.join("timeseries.csv").display()))?;
    atomic_write(&dir.join("summary.json"), json.as_bytes())
        .with_context(|| format!("cannot write {}", dir.join("summary.json").display()))?;
    Ok(summary)
}

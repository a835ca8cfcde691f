//! `gaincert simulate`.

use super::{Outcome, SimulateArgs};
use crate::analysis::validation::{actual_path, sim_setup};
use crate::report::atomic_write;
use crate::sim::{Verdict, simulate};
use crate::spec::{InputError, Study};
use anyhow::Context;
use std::fmt::Write;
use std::path::PathBuf;

pub(super) fn run(a: SimulateArgs) -> anyhow::Result<Outcome> {
    if !(a.h0.is_finite() && a.h0 >= 0.0) {
        return Err(InputError::new(
            "--h0",
            None,
            format!("expected a compensator gain H0 ≥ 0 in m/N, got {}", a.h0),
        )
        .into());
    }
    let study = Study::load(&a.study)?;
    let setup = sim_setup(&study)?;
    let run = simulate(&setup, a.h0);
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from("out").join(&study.name).join(format!("sim_h0_{}", a.h0)));
    let s = &run.series;
    let (n, m) = (s.dof, s.task_dim);
    let names: Vec<&str> = study.chain.joint_names();
    let mut csv = String::from("t_s");
    for j in &names {
        let _ = write!(csv, ",q_{j}");
    }
    for j in &names {
        let _ = write!(csv, ",qd_{j}");
    }
    csv.push_str(",tip_x_m,tip_y_m,tip_z_m,normal_force_n,tangential_force_n");
    for i in 0..m {
        let _ = write!(csv, ",delta_x{i}_m");
    }
    for j in &names {
        let _ = write!(csv, ",tau_{j}");
    }
    csv.push('\n');
    for k in 0..s.t_s.len() {
        let _ = write!(csv, "{}", s.t_s[k]);
        for v in s.q[k * n..(k + 1) * n]
            .iter()
            .chain(&s.qd[k * n..(k + 1) * n])
            .chain(&s.tip_world_m[k * 3..k * 3 + 3])
        {
            let _ = write!(csv, ",{v}");
        }
        let _ = write!(csv, ",{},{}", s.normal_force_n[k], s.tangential_force_n[k]);
        for v in s.delta_x_task_m[k * m..(k + 1) * m]
            .iter()
            .chain(&s.tau[k * n..(k + 1) * n])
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
        "h0_m_per_n": a.h0,
        "verdict": run.report.verdict,
        "reason": run.report.reason,
        "explanation": run.report.explanation,
        "metrics": run.report.metrics,
        "actual_path": actual_path(&study, &run),
        "environment": run.environment,
        "options": run.options,
        "warnings": run.warnings,
    });
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    atomic_write(&out.join("timeseries.csv"), csv.as_bytes())
        .with_context(|| format!("cannot write {}", out.display()))?;
    atomic_write(&out.join("summary.json"), json.as_bytes())
        .with_context(|| format!("cannot write {}", out.display()))?;
    if a.json {
        print!("{json}");
    } else {
        let mt = &run.report.metrics;
        println!(
            "H0 = {} m/N: {:?} — {}",
            a.h0, run.report.verdict, run.report.explanation
        );
        let f = |v: Option<f64>| v.map(|x| format!("{x:.2} N")).unwrap_or_else(|| "—".into());
        println!(
            "  impact peak {}, mean steady normal force {}, contact losses after the transient {}",
            f(mt.impact_peak_force_n),
            f(mt.mean_steady_normal_force_n),
            mt.contact_losses_after_transient
        );
        for w in &run.warnings {
            println!("  warning: {w}");
        }
        println!(
            "wrote {} and {}",
            out.join("timeseries.csv").display(),
            out.join("summary.json").display()
        );
    }
    Ok(if run.report.verdict == Verdict::Unstable {
        Outcome::Fail
    } else {
        Outcome::Pass
    })
}

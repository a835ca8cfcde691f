//! The files and summaries of `gaincert simulate`: each run's `timeseries.csv` and
//! `summary.json` in `sim_h0_<H>/`, the sweep document of `--json`, and the one-run text.
//! They are documents of the closed-loop validation ([`crate::analysis::validation`]).

use crate::output::{self, OutputError};
use crate::sim::SimRun;
use crate::study::Study;
use crate::validation::closed_loop::{H0Sweep, RunSummary};
use std::path::{Path, PathBuf};

/// The folder of the run at `h0_m_per_n` inside `out`: `sim_h0_0.0003` in plain decimals, or
/// `sim_h0_1e-300` in exponent form where plain decimals would make a name too long for the
/// file system. Both forms round-trip, so distinct H0 never share a folder.
pub fn run_dir(out: &Path, h0_m_per_n: f64) -> PathBuf {
    let plain = format!("{h0_m_per_n}");
    let name = if plain.len() <= 12 {
        plain
    } else {
        format!("{h0_m_per_n:e}")
    };
    out.join(format!("sim_h0_{name}"))
}

/// The `summary.json` of one run (schema `gaincert.simulation.v1`).
pub fn run_summary_json(study: &Study, s: &RunSummary, run: &SimRun) -> serde_json::Value {
    let mut v = serde_json::json!({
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
        "record": run.options.record,
        "timeseries_rows": run.recorded().len(),
        "warnings": run.warnings,
    });
    // Impact runs keep the document they always had.
    if !s.start.is_impact() {
        v["start"] = serde_json::json!(s.start);
    }
    v
}

/// The `--json` document of a sweep of several H0 (schema `gaincert.simulation-sweep.v1`).
pub fn sweep_json(study: &Study, sweep: &H0Sweep) -> serde_json::Value {
    serde_json::json!({
        "schema": "gaincert.simulation-sweep.v1",
        "tool_version": env!("CARGO_PKG_VERSION"),
        "inputs_sha256": study.inputs.combined_sha256(),
        "sweep": sweep,
        "reference": study.reference,
    })
}

/// Writes one run's `timeseries.csv` and `summary.json` into `dir`; returns the summary.
pub fn write_run(study: &Study, s: &RunSummary, run: &SimRun, dir: &Path) -> Result<serde_json::Value, OutputError> {
    let summary = run_summary_json(study, s, run);
    run.recorded()
        .csv_table(&study.chain.joint_names())
        .write_to(&dir.join("timeseries.csv"))?;
    output::write_json(&dir.join("summary.json"), &summary)?;
    Ok(summary)
}

/// The text of a single run: verdict, forces, warnings and the files written into `dir`.
pub fn single_run_text(r: &RunSummary, dir: &Path) -> String {
    let mt = &r.metrics;
    let f = |v: Option<f64>| v.map(|x| format!("{x:.2} N")).unwrap_or_else(|| "—".into());
    let mut t = format!("H0 = {} m/N: {:?} — {}\n", r.h0_m_per_n, r.verdict, r.explanation);
    t += &format!(
        "  impact peak {}, mean steady normal force {}, reduction vs H0 = 0 {}, contact losses after the transient {}\n",
        f(mt.impact_peak_force_n),
        f(mt.mean_steady_normal_force_n),
        r.force_reduction
            .map(|x| format!("{:.1} %", 100.0 * x))
            .unwrap_or_else(|| "—".into()),
        mt.contact_losses_after_transient
    );
    for w in &r.warnings {
        t += &format!("  warning: {w}\n");
    }
    t += &format!(
        "wrote {} and {}\n",
        dir.join("timeseries.csv").display(),
        dir.join("summary.json").display()
    );
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_folders_stay_short_and_distinct() {
        let name = |h: f64| {
            run_dir(Path::new("o"), h)
                .file_name()
                .unwrap()
                .to_str()
                .unwrap()
                .to_owned()
        };
        assert_eq!(name(0.0003), "sim_h0_0.0003");
        assert_eq!(name(0.0), "sim_h0_0");
        assert_eq!(name(1e-300), "sim_h0_1e-300");
        for h in [
            1e-300,
            1.2345678901234567e-300,
            f64::MIN_POSITIVE,
            1e300,
            0.000123456789012345,
        ] {
            let n = name(h);
            assert!(n.len() <= 40, "{n}");
            // The name round-trips to the same H0, so two values never share a folder.
            assert_eq!(n["sim_h0_".len()..].parse::<f64>().unwrap(), h, "{n}");
        }
    }
}

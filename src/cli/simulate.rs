//! `gaincert simulate`: one or more closed-loop runs of a study, their time series and summaries
//! ([`crate::validation::run_files`]), and (for several H0) the table against the study's
//! reference outcomes.

use super::{Outcome, SimulateArgs, StartArg};
use crate::input::InputError;
use crate::output;
use crate::report::summary::sweep_table;
use crate::sim::{RunVerdict, SimSetup, Start};
use crate::study::H0Values;
use crate::validation::RunRole;
use crate::validation::certificate::certify_scenario;
use crate::validation::closed_loop::{sim_setup, sweep_h0};
use crate::validation::run_files::{self, run_dir, write_run};
use crate::validation::sampled::{Criterion, apply_criterion};
use std::path::PathBuf;

pub(super) fn run(a: SimulateArgs) -> anyhow::Result<Outcome> {
    // The checks every `--h0` list gets (each value, and how many).
    H0Values::from_list(&a.h0)?;
    let mut study = a.load.load(&a.study)?;
    record(&a, &mut study)?;
    let scenario = study.scenario();
    let start = start(&a, &sim_setup(&scenario)?)?;
    let (_, mut cert) = certify_scenario(&scenario);
    if let Some(c) = a.criterion.filter(Criterion::needs_sampled) {
        // The sampled-data verdicts of exactly the simulated H0.
        apply_criterion(&mut cert, &study.scenario().with_h0_list(&a.h0)?, c)?;
    }
    let (sweep, runs) = sweep_h0(&scenario, &cert, &a.h0, a.boundary, start)?;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&study.name));
    let mut summaries = Vec::new();
    for (s, r) in sweep
        .runs
        .iter()
        .zip(&runs)
        .filter(|(s, _)| s.role != RunRole::Baseline)
    {
        summaries.push(write_run(&study, s, r, &run_dir(&out, s.h0_m_per_n))?);
    }
    let single = a.h0.len() == 1 && !a.boundary && !a.markdown;
    match (a.json, single) {
        (true, true) => output::print_json(&summaries[0])?,
        (true, false) => output::print_json(&run_files::sweep_json(&study, &sweep))?,
        (false, true) => {
            let r = &sweep.runs[0];
            output::print_text(&run_files::single_run_text(r, &run_dir(&out, r.h0_m_per_n)));
        }
        (false, false) => output::print_text(&sweep_table(&sweep, study.reference.as_ref(), a.markdown)),
    }
    let unstable = sweep
        .runs
        .iter()
        .any(|r| r.role != RunRole::Baseline && r.verdict == RunVerdict::Unstable);
    Ok(if unstable { Outcome::Fail } else { Outcome::Pass })
}

/// `--record` into the study's simulation options, checked against its step and duration
/// (a study without simulation options is refused by the setup, naming the section).
fn record(a: &SimulateArgs, study: &mut crate::study::Study) -> Result<(), InputError> {
    let (Some(r), Some(o)) = (a.record, study.simulation.as_mut()) else {
        return Ok(());
    };
    let t = &study.trajectory.trajectory;
    r.every_steps(o.integration_step_s, t.t_end_s() - t.t_start_s())
        .map_err(|why| InputError::new("--record", None, why))?;
    o.record = r;
    Ok(())
}

/// The runs' start from `--start` and `--sliding-at-s`.
fn start(a: &SimulateArgs, setup: &SimSetup) -> Result<Start, InputError> {
    let cmd = setup.commanded();
    match (a.start, a.sliding_at_s) {
        (StartArg::Impact, None) => Ok(Start::Impact),
        (StartArg::Impact, Some(_)) => Err(InputError::new(
            "--sliding-at-s",
            None,
            "needs --start sliding (an impact run starts at the commanded start)",
        )),
        (StartArg::Sliding, None) => Ok(Start::sliding_after_impact(setup)),
        (StartArg::Sliding, Some(t)) if t.is_finite() && t >= cmd.t_start_s() && t <= cmd.t_end_s() => {
            Ok(Start::sliding_at(t))
        }
        (StartArg::Sliding, Some(t)) => Err(InputError::new(
            "--sliding-at-s",
            None,
            format!(
                "expected an instant inside the commanded trajectory [{}, {}] s, got {t}",
                cmd.t_start_s(),
                cmd.t_end_s()
            ),
        )),
    }
}

//! `gaincert sweep STUDY.json --h0 A:B:N --stiffness A:B:N …`: parses the arguments, runs
//! [`crate::sweep::run`], writes sweep.csv, sweep.json and the chart, prints the summary.

use super::{Outcome, StudyLoadArgs};
use crate::report::plots::chart::write_chart;
use crate::sweep::{self, Grid, Param, SampledPolicy, SweepRequest, parse_range};
use std::io::IsTerminal;
use std::path::PathBuf;

/// `gaincert sweep STUDY.json (--h0|--stiffness|--friction|--period|--gain-scale A:B:N){1,2}`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The study file (needs `environment` and `simulation`).
    pub study: PathBuf,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub load: StudyLoadArgs,
    /// Compensator gain H0 (m/N): N values from A to B inclusive.
    #[arg(long = "h0", value_name = "A:B:N", allow_hyphen_values = true)]
    pub h0: Option<String>,
    /// Wall stiffness k_e (N/m): N values from A to B inclusive.
    #[arg(long, value_name = "A:B:N", allow_hyphen_values = true)]
    pub stiffness: Option<String>,
    /// Friction coefficient μ: N values from A to B inclusive.
    #[arg(long, value_name = "A:B:N", allow_hyphen_values = true)]
    pub friction: Option<String>,
    /// Controller period T (s), each an integer multiple of the study's integration step.
    #[arg(long, value_name = "A:B:N", allow_hyphen_values = true)]
    pub period: Option<String>,
    /// Factor on Kp and Kv of every joint: N values from A to B inclusive.
    #[arg(long = "gain-scale", value_name = "A:B:N", allow_hyphen_values = true)]
    pub gain_scale: Option<String>,
    /// Space every range logarithmically (A, B > 0).
    #[arg(long)]
    pub log: bool,
    /// Where to compute the sampled-data certificate's H0 boundary: `auto` (per value of the
    /// non-H0 axis when it has at most 5 values, else at the study's point), `own` or `off`.
    #[arg(long, value_enum, default_value_t = SampledPolicy::Auto)]
    pub sampled: SampledPolicy,
    /// Freeze instant of the spectral radius (s; default: the middle of the first commanded
    /// contact, rounded to a controller sample).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub freeze_time_s: Option<f64>,
    /// Output folder (default: out/<study name>/sweep).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

impl SweepArgs {
    /// The grid of the range flags given; without any, the study's `sweep` section.
    fn grid(&self, study: &crate::study::Study) -> Result<Grid, crate::input::InputError> {
        let given = [
            (Param::H0, &self.h0),
            (Param::Stiffness, &self.stiffness),
            (Param::Friction, &self.friction),
            (Param::Period, &self.period),
            (Param::GainScale, &self.gain_scale),
        ];
        let axes = (given.iter())
            .filter_map(|(p, t)| t.as_ref().map(|t| parse_range(*p, t, self.log)))
            .collect::<Result<Vec<_>, _>>()?;
        match (&study.sweep, axes.is_empty()) {
            (Some(g), true) => Ok(g.clone()),
            _ => Grid::new(axes),
        }
    }
}

pub(super) fn run(a: SweepArgs) -> anyhow::Result<Outcome> {
    let study = a.load.load(&a.study)?;
    let grid = a.grid(&study)?;
    let request = SweepRequest {
        grid,
        sampled: a.sampled,
        freeze_time_s: a.freeze_time_s,
        progress: std::io::stderr().is_terminal() && std::env::var_os("CI").is_none(),
    };
    let result = sweep::run(&study.scenario(), &request)?;
    let dir = a
        .out
        .unwrap_or_else(|| PathBuf::from("out").join(&study.name).join("sweep"));
    let mut files = sweep::output::write(&result, &study.inputs, &dir)?;
    files.extend(write_chart(&result, &dir).map_err(anyhow::Error::msg)?);
    crate::output::print_text(&sweep::output::summary(&result, &files));
    Ok(Outcome::Pass)
}

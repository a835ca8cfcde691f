//! Command-line interface: argument types (clap) and the commands, which call the library and
//! report an [`Outcome`]. `main.rs` maps it to the exit code: 0 pass, 1 certificate or check
//! failed, 2 bad input or error.

pub mod audit;
pub mod certify;
pub mod check;
mod corpus;
pub mod optimize;
mod report;
mod scan;
mod simulate;
mod sweep;

use crate::input::InputError;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// Result of a command that ran to completion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything certified / every check passed (exit 0).
    Pass,
    /// A certificate or check failed (exit 1).
    Fail,
}

/// gaincert: certify the stability of robot compliant-motion gains (Kazerouni & Kim, Part II).
#[derive(Debug, Parser)]
#[command(name = "gaincert", version, about, long_about = None)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// Commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Certify a study's gains over its trajectory (eq. 19 and the structured bound).
    Certify(CertifyArgs),
    /// Run the closed-loop contact simulation of a study for one H0 (exit 1 if unstable).
    Simulate(SimulateArgs),
    /// Sensitivity metrics over configurations, a joint box grid or random sample, or a
    /// branch-and-bound lower bound over a box.
    Scan(ScanArgs),
    /// Synthesise joint stiffness gains that certify a requested H0 (convex, clarabel), then
    /// re-certify them over the trajectory and validate them in closed-loop simulation.
    Optimize(optimize::OptimizeArgs),
    /// CI gate: check a proposed gain file against a study (exit 0 pass, 1 fail, 2 bad input).
    Check(check::CheckArgs),
    /// Audit many trajectories against a study's gains (parallel, resumable, shardable).
    Audit(audit::AuditArgs),
    /// Merge audit shard outputs into the file a single run would produce.
    Merge(audit::MergeArgs),
    /// Write the certificate report: self-contained index.html, report.md with the figures as
    /// SVG and PNG beside it, and certificate.json (with the closed-loop validation when the
    /// study has `environment` and `simulation` sections).
    Report(report::ReportArgs),
    /// Validate the sampled-data certificate against the simulator on a seeded corpus of random
    /// studies (planar 2R/3R arms, random gains, periods, walls, friction and options): exit 1
    /// if a certified H0 is unstable in simulation from steady sliding.
    Corpus(corpus::CorpusArgs),
    /// Stability chart over a grid of one or two study parameters (H0, wall stiffness,
    /// friction, controller period, gain scale): simulated verdict, ρ of the sampled loop and
    /// eq. (19) per cell; writes sweep.csv, sweep.json, chart.svg and chart.png.
    Sweep(sweep::SweepArgs),
}

/// How a command loads its study: flattened into every command that reads one.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct StudyLoadArgs {
    /// Follow file references in the study (and an audit manifest) that leave its folder: an
    /// absolute path or one climbing out with `..`.
    #[arg(long)]
    pub allow_outside_paths: bool,
    /// Change one value of the study before it is read: a dotted key and a JSON value (or a
    /// plain string), e.g. `--set environment.stiffness_n_per_m=40000`; repeatable. Validated as
    /// the file would be, and recorded in the inputs and their SHA-256.
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub set: Vec<String>,
}

impl StudyLoadArgs {
    /// Loads the study at `path` as the flags ask.
    pub fn load(&self, path: &std::path::Path) -> Result<crate::study::Study, crate::input::InputError> {
        let options = crate::study::LoadOptions {
            allow_outside_paths: self.allow_outside_paths,
            overrides: self
                .set
                .iter()
                .map(|s| crate::study::Override::parse(s))
                .collect::<Result<_, _>>()?,
        };
        crate::study::Study::load_with(path, &options)
    }
}

/// `gaincert certify STUDY.json [--h0 H ...] [--json] [--out DIR]`.
#[derive(Debug, clap::Args)]
pub struct CertifyArgs {
    /// The study file.
    pub study: PathBuf,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub load: StudyLoadArgs,
    /// H0 values (m/N) replacing the study's: the first is the proposed one (decides the exit
    /// code), the others are compared.
    #[arg(long = "h0", num_args = 1.., value_name = "H", allow_negative_numbers = true)]
    pub h0: Vec<f64>,
    /// Print the certificate JSON on stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Output folder for certificate.json and samples.csv (default: out/<study name>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Validate with the closed-loop simulation: every requested H0 and the largest certified
    /// one; exit 1 if a certified H0 is unstable in simulation.
    #[arg(long)]
    pub validate: bool,
    /// Also write the certificate report (index.html, report.md, figures, certificate.json)
    /// into DIR; it includes the closed-loop validation when the study has `environment` and
    /// `simulation` sections.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// The condition that decides the verdict: `sampled` (the sampled-data certificate of the
    /// loop as implemented; default for studies with `environment` and `simulation`), `eq19`
    /// (the paper's continuous-time condition; default otherwise) or `both`.
    #[arg(long, value_enum)]
    pub criterion: Option<crate::validation::sampled::Criterion>,
}

/// `gaincert simulate STUDY.json --h0 H… [--out DIR] [--json] [--boundary] [--markdown]`.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// The study file (needs `environment` and `simulation`).
    pub study: PathBuf,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub load: StudyLoadArgs,
    /// Compensator gains H0 (m/N); several run in parallel and print a table.
    #[arg(long = "h0", value_name = "H", num_args = 1.., required = true, allow_negative_numbers = true)]
    pub h0: Vec<f64>,
    /// Output folder (default: out/<study name>); each H0 writes sim_h0_<H>/timeseries.csv and
    /// summary.json in it.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary JSON on stdout (one H0: the run's summary; several: the sweep).
    #[arg(long)]
    pub json: bool,
    /// Also compute the actual stability boundary in H0 (bisection and spectral radius).
    #[arg(long)]
    pub boundary: bool,
    /// Print the table as Markdown (with the study's `reference` outcomes beside it).
    #[arg(long)]
    pub markdown: bool,
    /// How each run (and `--boundary`'s bisection) meets the wall: `impact` from the commanded
    /// start, or `sliding` in steady sliding at H0, pushed 10 % into the wall, from the instant
    /// the impact run's verdict starts judging (or `--sliding-at-s`).
    #[arg(long, value_enum, default_value_t = StartArg::Impact)]
    pub start: StartArg,
    /// With `--start sliding`: the start instant (s, inside the commanded trajectory).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub sliding_at_s: Option<f64>,
    /// What timeseries.csv records: `period` (the controller samples), `step` (every RK4
    /// step) or an interval in s, a multiple of the integration step (default 0.001: the impact
    /// transient between samples shows). The verdict always reads the controller samples.
    #[arg(long, value_name = "period|step|DT", value_parser = parse_record, allow_hyphen_values = true)]
    pub record: Option<crate::sim::Record>,
    /// Which certificate the runs are marked with: `eq19` (default) or, computing the
    /// sampled-data certificate for these H0 as `certify` does, `sampled` or `both` (the tables
    /// then get a `sampled` column).
    #[arg(long, value_enum)]
    pub criterion: Option<crate::validation::sampled::Criterion>,
}

/// How a simulation starts, on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StartArg {
    /// From the commanded start: the approach and the impact at H0.
    Impact,
    /// In steady sliding at H0.
    Sliding,
}

/// `gaincert scan`.
#[derive(Debug, clap::Args)]
pub struct ScanArgs {
    /// Robot file: gaincert robot JSON or URDF.
    #[arg(long, value_name = "FILE")]
    pub robot: PathBuf,
    /// URDF base link.
    #[arg(long, value_name = "LINK")]
    pub base: Option<String>,
    /// URDF tip link.
    #[arg(long, value_name = "LINK")]
    pub tip: Option<String>,
    /// URDF tip point in the tip link frame, m: `x,y,z`.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_xyz_m, allow_hyphen_values = true)]
    pub tip_offset_m: Option<[f64; 3]>,
    /// Gains file (gaincert JSON).
    #[arg(long, value_name = "FILE")]
    pub gains: PathBuf,
    /// Task space.
    #[arg(long, value_enum, default_value_t = TaskArg::Translation)]
    pub task: TaskArg,
    /// Characteristic length for `--task full` (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub characteristic_length_m: Option<f64>,
    /// Configurations to evaluate: CSV with a header of joint names.
    #[arg(long, value_name = "FILE.csv", conflicts_with = "joint_box")]
    pub configs: Option<PathBuf>,
    /// Sample the box of the joint limits (with --grid, --random or --bound).
    #[arg(long = "box")]
    pub joint_box: bool,
    /// Grid with N points per joint.
    #[arg(long, value_name = "N", requires = "joint_box", allow_hyphen_values = true)]
    pub grid: Option<u64>,
    /// N uniform random configurations (with --seed).
    #[arg(
        long,
        value_name = "N",
        requires = "joint_box",
        requires = "seed",
        allow_hyphen_values = true
    )]
    pub random: Option<u64>,
    /// Seed of --random.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// Branch and bound: a guaranteed lower bound of σmin(S) over the box.
    #[arg(long, requires = "joint_box")]
    pub bound: bool,
    /// Relative tolerance of --bound.
    #[arg(long, default_value_t = 1e-3, allow_hyphen_values = true)]
    pub tolerance: f64,
    /// Box budget of --bound.
    #[arg(long, default_value_t = 2_000_000, allow_hyphen_values = true)]
    pub max_boxes: usize,
    /// Per-configuration rows: `.csv` or `.jsonl`.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Most configurations evaluated (and rows written), checked before the scan starts
    /// (default 10 000 000).
    #[arg(long, value_name = "N", default_value_t = crate::settings::MAX_SCAN_ROWS, allow_hyphen_values = true)]
    pub max_rows: u64,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Task space on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TaskArg {
    /// World x, y.
    #[value(name = "planar_xy")]
    PlanarXy,
    /// World translation.
    Translation,
    /// Translation and rotation (needs --characteristic-length-m).
    Full,
}

/// Runs a parsed command line.
/// The command line with every negative number written in plain decimals (`-1e-4` becomes
/// `-0.0001`, the same `f64`): clap takes `-1e-4` for a cluster of short flags, since its
/// negative-number test admits no sign in the exponent, so a multi-value flag such as `--h0`
/// could not be given one and the value's own check would never name it.
pub fn plain_negative_numbers(args: impl IntoIterator<Item = std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    args.into_iter()
        .map(|a| {
            match a
                .to_str()
                .and_then(|s| Some((s, s.strip_prefix('-')?.parse::<f64>().ok()?)))
            {
                Some((s, v)) if v.is_finite() && s.contains(['e', 'E']) => format!("{}", -v).into(),
                _ => a,
            }
        })
        .collect()
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<Outcome> {
    match cli.command {
        Command::Certify(a) => certify::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Scan(a) => scan::run(a),
        Command::Optimize(a) => optimize::run(a),
        Command::Check(a) => check::run(a),
        Command::Audit(a) => audit::run(a),
        Command::Merge(a) => audit::merge(a),
        Command::Report(a) => report::run(a),
        Command::Corpus(a) => corpus::run(a),
        Command::Sweep(a) => sweep::run(a),
    }
}

/// The JSON document and outcome of `check`, `optimize` or `audit` run from `args` (the words
/// after `gaincert`), computed as the command computes them (its files written) but not
/// printed: for programs that embed gaincert, such as the Python package. The document is what
/// `--json` (`check`: `--format json`) prints; `audit`'s holds the summary, the rows and the
/// files written. Bad arguments are an [`InputError`] naming the flag, as bad files are.
pub fn document<I, T>(args: I) -> anyhow::Result<(serde_json::Value, Outcome)>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString>,
{
    let words = std::iter::once(std::ffi::OsString::from("gaincert")).chain(args.into_iter().map(Into::into));
    let cli = Cli::try_parse_from(plain_negative_numbers(words)).map_err(argument_error)?;
    match cli.command {
        Command::Check(a) => {
            let r = check::report(a)?;
            let outcome = if r.passed { Outcome::Pass } else { Outcome::Fail };
            Ok((serde_json::to_value(&r)?, outcome))
        }
        Command::Optimize(a) => {
            let done = optimize::optimized(&a)?;
            Ok((done.json()?, done.outcome()))
        }
        Command::Audit(a) => {
            let done = audit::audited(a)?;
            let outcome = done.outcome()?;
            let doc = serde_json::json!({
                "summary": done.summary,
                "rows": done.report.rows,
                "out": done.out,
                "histogram": done.histogram,
                "audited": done.report.audited,
                "resumed": done.report.resumed,
            });
            Ok((doc, outcome))
        }
        _ => Err(InputError::new("arguments", None, "expected the command `check`, `optimize` or `audit`").into()),
    }
}

/// A command-line parse error as bad input naming the argument at fault.
fn argument_error(e: clap::Error) -> InputError {
    use clap::error::{ContextKind, ContextValue};
    let arg = match e.get(ContextKind::InvalidArg) {
        Some(ContextValue::String(s)) => s.split_whitespace().next().unwrap_or("arguments").to_owned(),
        _ => "arguments".to_owned(),
    };
    let text = e.render().to_string();
    let first = text
        .lines()
        .next()
        .unwrap_or("")
        .trim_start_matches("error: ")
        .to_owned();
    InputError::new(arg, None, first)
}

/// Whether an error is bad input (exit 2 either way; kept for messages).
pub fn is_input_error(e: &anyhow::Error) -> bool {
    e.downcast_ref::<crate::input::InputError>().is_some()
}

/// `period`, `step` or an interval in s (finite, > 0).
fn parse_record(s: &str) -> Result<crate::sim::Record, String> {
    use crate::sim::Record;
    match s {
        "period" => Ok(Record::Period),
        "step" => Ok(Record::Step),
        _ => s
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x > 0.0)
            .map(|interval_s| Record::Interval { interval_s })
            .ok_or_else(|| format!("expected `period`, `step` or an interval in s > 0, got `{s}`")),
    }
}

/// `x,y,z`: three finite numbers (m), separated by commas.
fn parse_xyz_m(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("expected three finite numbers x,y,z in m, got `{s}`"))?;
    <[f64; 3]>::try_from(v).map_err(|v| format!("expected three numbers x,y,z in m, got {} in `{s}`", v.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_numbers_with_exponents_become_plain_decimals_of_the_same_value() {
        let args = [
            "gaincert", "certify", "-1e-4", "--h0", "-2.5E-3", "-1e4", "-x", "--json", "-0.5", "1e-4",
        ];
        let out: Vec<String> = plain_negative_numbers(args.iter().map(std::ffi::OsString::from))
            .into_iter()
            .map(|a| a.into_string().unwrap())
            .collect();
        assert_eq!(
            out,
            [
                "gaincert", "certify", "-0.0001", "--h0", "-0.0025", "-10000", "-x", "--json", "-0.5", "1e-4"
            ]
        );
        assert_eq!("-0.0025".parse::<f64>().unwrap(), -2.5e-3);
        // clap now reads each as a value of the flag, so the flag's own check names it.
        let cli = Cli::try_parse_from(plain_negative_numbers(
            ["gaincert", "certify", "s.json", "--h0", "0.0003", "-1e-4"].map(std::ffi::OsString::from),
        ))
        .unwrap();
        let Command::Certify(c) = cli.command else {
            panic!("expected certify")
        };
        assert_eq!(c.h0, [0.0003, -1e-4]);
    }
}

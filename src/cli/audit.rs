//! `gaincert audit` and `gaincert merge`.

use super::Outcome;
use crate::audit::{self, AuditConfig, Shard, Source, Summary, summary};
use crate::input::InputError;
use crate::output::atomic_write;
use crate::settings;
use crate::validation::sampled::Criterion;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// `gaincert audit --study STUDY.json (--trajectories DIR | --manifest FILE.jsonl | --generate N
/// --seed S) [--h0 H] [--out FILE] [--resume] [--shard K/N] [--jobs J]`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["trajectories", "manifest", "generate"])))]
pub struct AuditArgs {
    /// The study: robot, gains, task space and compensator (its own trajectory is not audited).
    #[arg(long, value_name = "STUDY.json")]
    pub study: PathBuf,
    /// A folder of trajectory files (.csv joint samples; ROS JointTrajectory .yaml/.yml/.json),
    /// searched recursively; hidden files are skipped, any other file is a bad input.
    #[arg(long, value_name = "DIR")]
    pub trajectories: Option<PathBuf>,
    /// A JSON Lines manifest: {"id": …, "trajectory": {…}} or {"id": …, "file": "…"} per line.
    #[arg(long, value_name = "FILE.jsonl")]
    pub manifest: Option<PathBuf>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub load: super::StudyLoadArgs,
    /// N random reachable trajectories (lines, arcs, joint segments) from --seed.
    #[arg(long, value_name = "N", requires = "seed", allow_hyphen_values = true)]
    pub generate: Option<u64>,
    /// Seed of --generate.
    #[arg(long, value_name = "S", requires = "generate", allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// The compensator gain H0 to certify (m/N); default: the study's proposed H0.
    #[arg(long, value_name = "H", allow_hyphen_values = true)]
    pub h0: Option<f64>,
    /// Output rows: `.csv` or `.jsonl` (default: out/<study name>/audit.csv).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Continue the audit in --out (skips finished rows; starts afresh if the file is absent).
    #[arg(long)]
    pub resume: bool,
    /// Largest audit file --resume reads back, in MiB (default 256).
    #[arg(long, value_name = "MIB", allow_hyphen_values = true)]
    pub max_input_mb: Option<u64>,
    /// Audit only shard K of N (1 ≤ K ≤ N), chosen by a hash of each input's id.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Worker threads (default: one per core).
    #[arg(long, value_name = "J", allow_hyphen_values = true)]
    pub jobs: Option<usize>,
    /// Relative tolerance of each certificate's refinement.
    #[arg(long, default_value_t = settings::AUDIT_TOLERANCE, allow_hyphen_values = true)]
    pub tolerance: f64,
    /// Uniform samples per trajectory before refinement.
    #[arg(long, default_value_t = settings::AUDIT_INITIAL_SAMPLES, allow_hyphen_values = true)]
    pub initial_samples: usize,
    /// Sample budget per trajectory (the bound holds when it is reached; only its tightness is
    /// then short of the tolerance).
    #[arg(long, default_value_t = settings::AUDIT_MAX_SAMPLES, allow_hyphen_values = true)]
    pub max_samples: usize,
    /// Histogram of the certified H0 (default: next to --out, `<name>.h0.svg`).
    #[arg(long, value_name = "FILE.svg")]
    pub histogram: Option<PathBuf>,
    /// Worst trajectories listed in the summary.
    #[arg(long, value_name = "N", default_value_t = 10, allow_hyphen_values = true)]
    pub worst: usize,
    /// What decides pass/fail: `sampled` (default for studies with `environment` and
    /// `simulation`: the sampled-data certificate of each trajectory's commanded contact),
    /// `eq19` (default otherwise) or `both`.
    #[arg(long, value_enum)]
    pub criterion: Option<Criterion>,
}

/// `gaincert merge FILE… --out FILE`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Audit files to merge (the shards of one audit, in any order).
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// The merged file (same format as the inputs).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Largest audit file read, in MiB (default 256).
    #[arg(long, value_name = "MIB", allow_hyphen_values = true)]
    pub max_input_mb: Option<u64>,
    /// Histogram of the certified H0 (default: next to --out, `<name>.h0.svg`).
    #[arg(long, value_name = "FILE.svg")]
    pub histogram: Option<PathBuf>,
    /// Worst trajectories listed in the summary.
    #[arg(long, value_name = "N", default_value_t = 10, allow_hyphen_values = true)]
    pub worst: usize,
}

/// Summarises the rows and writes the histogram to `svg`.
fn summarize(
    rows: &[audit::Row],
    h0: f64,
    criterion: &str,
    title: &str,
    svg: &Path,
    worst: usize,
) -> Result<Summary, InputError> {
    let s = summary::summarize(rows, h0, criterion, worst);
    let doc = summary::histogram_svg(rows, h0, title)
        .map_err(|e| InputError::new(svg, None, format!("cannot draw the histogram: {e}")))?;
    atomic_write(svg, doc.as_bytes()).map_err(|e| InputError::new(svg, None, format!("cannot write: {e}")))?;
    Ok(s)
}

/// The outcome of a summary: error if any input was bad (exit 2), fail if any trajectory
/// failed (exit 1), else pass.
fn outcome(s: &Summary, out: &Path) -> Result<Outcome, InputError> {
    if s.error > 0 {
        return Err(InputError::new(
            out,
            None,
            format!(
                "{} of {} inputs are bad (listed on stderr, and in their rows' `error` column)",
                s.error, s.rows
            ),
        ));
    }
    Ok(if s.fail > 0 { Outcome::Fail } else { Outcome::Pass })
}

/// Prints the summary (the bad inputs on stderr); the outcome as [`outcome`].
fn report(s: &Summary, svg: &Path, out: &Path) -> anyhow::Result<Outcome> {
    print!("{}", s.text());
    eprint!("{}", s.errors_text());
    println!("wrote {} and {}", out.display(), svg.display());
    Ok(outcome(s, out)?)
}

/// The audit-file size limit of `--max-input-mb` (at least 1 MiB, at most 1 TiB).
fn max_audit_file_bytes(mib: Option<u64>) -> Result<u64, InputError> {
    match mib {
        None => Ok(settings::MAX_AUDIT_FILE_BYTES),
        Some(m) if (1..=1 << 20).contains(&m) => Ok(m << 20),
        Some(m) => Err(InputError::new(
            "--max-input-mb",
            None,
            format!("expected a size in MiB from 1 to 1048576, got {m}"),
        )),
    }
}

/// The audit's configuration from the arguments (`h0` is the checked H0, `out` the rows file).
fn config(a: &AuditArgs, h0: f64, criterion: Criterion, out: PathBuf) -> Result<AuditConfig, InputError> {
    let settings = audit::validate_settings(a.tolerance, a.initial_samples, a.max_samples)?;
    let source = match (&a.trajectories, &a.manifest, a.generate, a.seed) {
        (Some(d), None, None, None) => Source::Directory(d.clone()),
        (None, Some(m), None, None) => Source::Manifest {
            path: m.clone(),
            allow_outside_paths: a.load.allow_outside_paths,
        },
        (None, None, Some(count), Some(seed)) => Source::Generate { count, seed },
        // clap's group and `requires` admit only the three forms above.
        _ => {
            return Err(InputError::new(
                "audit",
                None,
                "give one of --trajectories, --manifest or --generate with --seed",
            ));
        }
    };
    let shard = match &a.shard {
        Some(s) => Shard::parse("--shard", s)?,
        None => Shard::ALL,
    };
    if a.jobs == Some(0) {
        return Err(InputError::new("--jobs", None, "expected at least 1 worker thread"));
    }
    Ok(AuditConfig {
        source,
        h0_m_per_n: h0,
        settings,
        criterion,
        out,
        resume: a.resume,
        max_audit_file_bytes: max_audit_file_bytes(a.max_input_mb)?,
        shard,
        jobs: a.jobs,
        progress: std::io::stderr().is_terminal() && std::env::var_os("CI").is_none(),
    })
}

/// The run's throughput, resumed rows and shard.
fn print_progress(r: &audit::AuditReport, shard: Shard) {
    let rate = if r.compute_s > 0.0 {
        r.audited as f64 / r.compute_s
    } else {
        0.0
    };
    println!(
        "audited {} trajectories in {:.2} s ({rate:.0} rows/s){}{}",
        r.audited,
        r.compute_s,
        if r.resumed > 0 {
            format!("; {} finished rows resumed from the file", r.resumed)
        } else {
            String::new()
        },
        if r.dropped_torn_line {
            "; dropped the torn last line of the interrupted run"
        } else {
            ""
        },
    );
    if !shard.is_all() {
        println!(
            "shard {shard}: {} of the audit's {} inputs",
            r.rows.len(),
            r.meta.inputs
        );
    }
}

/// An audit as the command runs it: the rows file and the histogram written.
#[derive(Debug)]
pub struct Audited {
    /// The run: metadata, rows, timing.
    pub report: audit::AuditReport,
    /// Counts and extremes of the rows.
    pub summary: Summary,
    /// The rows file.
    pub out: PathBuf,
    /// The histogram.
    pub histogram: PathBuf,
    /// The shard audited.
    pub shard: Shard,
}

impl Audited {
    /// The outcome: error if any input was bad, fail if any trajectory failed, else pass.
    pub fn outcome(&self) -> Result<Outcome, InputError> {
        outcome(&self.summary, &self.out)
    }
}

/// Runs the audit as the command does (rows file and histogram written), without printing.
pub fn audited(a: AuditArgs) -> anyhow::Result<Audited> {
    let study = a.load.load(&a.study)?;
    let h0 = crate::input::checks::h0_m_per_n("--h0", a.h0.unwrap_or(study.h0.proposed_m_per_n))
        .map_err(|e| InputError::new("--h0", None, e.message))?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&study.name).join("audit.csv"));
    let criterion = a.criterion.unwrap_or_else(|| Criterion::default_for(&study.scenario()));
    let cfg = config(&a, h0, criterion, out.clone())?;
    let report = audit::run(&study, &cfg)?;
    let histogram = a.histogram.unwrap_or_else(|| audit::histogram_path(&out));
    let title = format!("{}: certified H0 of {} trajectories", study.name, report.rows.len());
    let summary = summarize(&report.rows, h0, criterion.name(), &title, &histogram, a.worst)?;
    Ok(Audited {
        report,
        summary,
        out,
        histogram,
        shard: cfg.shard,
    })
}

pub(super) fn run(a: AuditArgs) -> anyhow::Result<Outcome> {
    let done = audited(a)?;
    print_progress(&done.report, done.shard);
    report(&done.summary, &done.histogram, &done.out)
}

pub(super) fn merge(a: MergeArgs) -> anyhow::Result<Outcome> {
    let m = audit::merge(&a.files, &a.out, max_audit_file_bytes(a.max_input_mb)?)?;
    println!("merged {} files: {} rows", a.files.len(), m.rows.len());
    let svg = a.histogram.unwrap_or_else(|| audit::histogram_path(&a.out));
    let title = format!("{}: certified H0 of {} trajectories", m.meta.study, m.rows.len());
    let s = summarize(&m.rows, m.meta.h0_m_per_n, &m.meta.criterion, &title, &svg, a.worst)?;
    report(&s, &svg, &a.out)
}

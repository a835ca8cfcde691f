//! Batch trajectory audits (`gaincert audit`, `gaincert merge`): every trajectory of a folder,
//! a manifest or a seeded generator certified against one study's robot and gains, in parallel,
//! resumable after a kill, and shardable over machines with no coordinator.
//!
//! **Nothing is lost.** The output file starts with a metadata line naming the audit (study
//! digest, input set digest, requested H0, certificate settings, shard). Each finished row is
//! appended as one `write` of a whole line to the file opened with `O_APPEND`, and the file is
//! `fsync`ed every [`SYNC_EVERY`](crate::audit::SYNC_EVERY) rows. A killed audit leaves
//! complete rows and at most one torn last line. `--resume` reads the file, drops a torn last
//! line, refuses a file of a different audit, skips every finished id, and appends the rest. At
//! the end the file is rewritten atomically (temporary file, `fsync`, rename) sorted by id, so a
//! resumed run is byte for byte the file of an uninterrupted one.
//!
//! **Beyond one machine.** `--shard K/N` audits the inputs whose id hashes to K
//! ([`shard_of`](crate::audit::shard::shard_of)); [`merge`](crate::audit::merge) checks that the
//! shard files belong to one audit, that every row sits in its shard, and that no input is
//! missing, and writes the single-run file.
//!
//! **Determinism.** A row depends only on its input (generated trajectory i on (seed, i) only)
//! and the certificate is bit-identical for any thread count, so the file does not depend on
//! `--jobs`, sharding or interruptions.

pub mod eval;
pub mod generate;
pub mod row;
pub mod shard;
pub mod source;
pub mod summary;

pub use eval::Auditor;
pub use row::{AuditMeta, AuditVerdict, Format, Row};
pub use shard::Shard;
pub use source::{Inputs, Item, ItemKind, Source};
pub use summary::Summary;

use crate::analysis::CertifySettings;
use crate::input::InputError;
use crate::input::sha256_hex;
use crate::output::atomic_write;
use crate::study::Study;
use crate::validation::sampled::Criterion;
use rayon::prelude::*;
use std::collections::{BTreeMap, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Rows between two `fsync`s of the output file (and at most [`SYNC_INTERVAL`] apart).
pub const SYNC_EVERY: usize = 256;
/// Longest time between two `fsync`s while rows arrive.
pub const SYNC_INTERVAL: Duration = Duration::from_secs(2);

/// What to audit and where to write it.
#[derive(Debug, Clone)]
pub struct AuditConfig {
    /// The inputs.
    pub source: Source,
    /// The requested compensator gain H0 (m/N), decides pass/fail.
    pub h0_m_per_n: f64,
    /// Refinement settings of every certificate.
    pub settings: CertifySettings,
    /// Which condition decides pass/fail.
    pub criterion: Criterion,
    /// Output file (`.csv` or `.jsonl`).
    pub out: PathBuf,
    /// Continue an interrupted audit in `out` instead of refusing an existing file.
    pub resume: bool,
    /// Largest audit file read back by `resume` (bytes).
    pub max_audit_file_bytes: u64,
    /// This process's part of the inputs.
    pub shard: Shard,
    /// Worker threads (`None`: one per core).
    pub jobs: Option<usize>,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct AuditReport {
    /// The file's metadata.
    pub meta: AuditMeta,
    /// Every row of this shard, sorted by id (as in the final file).
    pub rows: Vec<Row>,
    /// Rows found finished in the file (`--resume`).
    pub resumed: usize,
    /// Rows computed by this run.
    pub audited: usize,
    /// Whether a torn last line of an interrupted run was dropped.
    pub dropped_torn_line: bool,
    /// Wall time of the computation (s).
    pub compute_s: f64,
}

/// SHA-256 over the SHA-256 of every file the study read (paths excluded).
pub fn study_digest(study: &Study) -> String {
    let mut s = String::new();
    for f in &study.inputs.files {
        s.push_str(&f.sha256);
        s.push('\n');
    }
    sha256_hex(s.as_bytes())
}

/// Validates refinement settings given on the command line.
pub fn validate_settings(
    tolerance: f64,
    initial_samples: usize,
    max_samples: usize,
) -> Result<CertifySettings, InputError> {
    if !(tolerance.is_finite() && tolerance > 0.0 && tolerance < 1.0) {
        return Err(InputError::new(
            "--tolerance",
            None,
            format!("expected a relative tolerance in (0, 1), got {tolerance}"),
        ));
    }
    if initial_samples < 1 {
        return Err(InputError::new("--initial-samples", None, "expected at least 1"));
    }
    if max_samples < initial_samples + 1 {
        return Err(InputError::new(
            "--max-samples",
            None,
            format!("expected more than --initial-samples ({initial_samples}), got {max_samples}"),
        ));
    }
    Ok(CertifySettings {
        tolerance,
        max_samples,
        initial_samples,
    })
}

fn io_err(path: &Path, what: &str, e: std::io::Error) -> InputError {
    InputError::new(path, None, format!("cannot {what}: {e}"))
}

/// The fields in which two metadata lines differ, for a message.
fn meta_differences(file: &AuditMeta, now: &AuditMeta) -> String {
    let (a, b) = (
        serde_json::to_value(file).unwrap_or_default(),
        serde_json::to_value(now).unwrap_or_default(),
    );
    let (Some(a), Some(b)) = (a.as_object(), b.as_object()) else {
        return String::new();
    };
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    let null = serde_json::Value::Null;
    keys.into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| {
            format!(
                "`{k}` is {} in the file, {} now",
                a.get(k).unwrap_or(&null),
                b.get(k).unwrap_or(&null)
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Where an audit's inputs come from, for messages.
fn source_label(source: &Source) -> String {
    match source {
        Source::Directory(dir) => dir.display().to_string(),
        Source::Manifest { path, .. } => path.display().to_string(),
        Source::Generate { .. } => "--generate".into(),
    }
}

/// Refuses an audit that would hold more rows than [`crate::settings::MAX_AUDIT_ROWS`] in memory.
fn check_row_count(culprit: String, rows: u64, remedy: &str) -> Result<(), InputError> {
    let max = crate::settings::MAX_AUDIT_ROWS;
    if rows <= max {
        return Ok(());
    }
    Err(InputError::new(
        culprit,
        None,
        format!(
            "the audit would hold {rows} rows, at most {max} per run (each row is kept in memory until the summary): {remedy}"
        ),
    ))
}

/// Runs (or resumes) an audit of `study`'s gains; returns this shard's rows. Errors are about
/// the audit itself (its output file, its source); bad trajectories are rows.
pub fn run(study: &Study, cfg: &AuditConfig) -> Result<AuditReport, InputError> {
    let out = &cfg.out;
    let format = Format::of("--out", out)?;
    if let Source::Directory(dir) = &cfg.source
        && inside(out, dir)
    {
        return Err(InputError::new(
            "--out",
            None,
            format!(
                "{} is inside the --trajectories folder {}: it would become an input; write it elsewhere",
                out.display(),
                dir.display()
            ),
        ));
    }
    // Before any file is written: a criterion the study cannot serve is refused first.
    let auditor = Auditor::new(
        &study.scenario().with_proposed_h0(cfg.h0_m_per_n),
        cfg.settings,
        match cfg.source {
            Source::Generate { seed, .. } => Some(seed),
            _ => None,
        },
        cfg.criterion,
    )?;
    let inputs = source::discover(&cfg.source)?;
    let mine: Vec<&Item> = inputs.items.iter().filter(|i| cfg.shard.contains(&i.id)).collect();
    check_row_count(
        source_label(&cfg.source),
        mine.len() as u64,
        "split it with --shard K/N",
    )?;
    let meta = AuditMeta {
        schema: row::SCHEMA.into(),
        tool_version: env!("CARGO_PKG_VERSION").into(),
        study: study.name.clone(),
        study_sha256: study_digest(study),
        source: inputs.source.into(),
        seed: match cfg.source {
            Source::Generate { seed, .. } => Some(seed),
            _ => None,
        },
        inputs: inputs.items.len() as u64,
        inputs_sha256: inputs.digest.clone(),
        h0_m_per_n: cfg.h0_m_per_n,
        tolerance: cfg.settings.tolerance,
        initial_samples: cfg.settings.initial_samples,
        max_samples: cfg.settings.max_samples,
        criterion: cfg.criterion.name().into(),
        shard: (!cfg.shard.is_all()).then(|| cfg.shard.to_string()),
        shard_inputs: (!cfg.shard.is_all()).then_some(mine.len() as u64),
    };

    let meta_text = row::meta_line(format, &meta);
    // Finished rows of an interrupted run, with their lines as written.
    let mut done: Vec<(Row, String)> = Vec::new();
    let mut dropped_torn_line = false;
    if out.exists() {
        if !cfg.resume {
            return Err(InputError::new(
                out,
                None,
                "the output file exists: pass --resume to continue that audit, or remove the file to start over",
            ));
        }
        let bytes = crate::input::read_bytes(out, cfg.max_audit_file_bytes)?;
        let parsed = row::parse_file(out, format, &bytes)?;
        if parsed.meta_line != meta_text.trim_end() {
            return Err(InputError::new(
                out,
                None,
                format!(
                    "the file holds a different audit, so it cannot be resumed ({}); use the same study, inputs and options, or another --out",
                    meta_differences(&parsed.meta, &meta)
                ),
            )
            .at(1, 1));
        }
        let wanted: HashSet<&str> = mine.iter().map(|i| i.id.as_str()).collect();
        let mut seen: BTreeMap<String, (Row, String)> = BTreeMap::new();
        for (r, line) in parsed.rows {
            if !wanted.contains(r.id.as_str()) {
                return Err(InputError::new(
                    out,
                    None,
                    format!("row {:?} is not an input of this audit: the file was edited", r.id),
                ));
            }
            match seen.get(&r.id) {
                Some((_, prev)) if *prev != line => {
                    return Err(InputError::new(
                        out,
                        None,
                        format!(
                            "row {:?} appears twice with different values: the file was edited",
                            r.id
                        ),
                    ));
                }
                Some(_) => {}
                None => {
                    seen.insert(r.id.clone(), (r, line));
                }
            }
        }
        dropped_torn_line = parsed.dropped_torn_line;
        done = seen.into_values().collect();
        // Rewrite without the torn tail, so appends start on a fresh line.
        atomic_write(
            out,
            row::file_text(format, &meta_text, done.iter().map(|(_, l)| l.as_str())).as_bytes(),
        )
        .map_err(|e| io_err(out, "rewrite the audit file", e))?;
    } else {
        atomic_write(out, (meta_text.clone() + &row::header_line(format)).as_bytes())
            .map_err(|e| io_err(out, "create the audit file", e))?;
    }
    let done_ids: HashSet<&str> = done.iter().map(|(r, _)| r.id.as_str()).collect();
    let todo: Vec<&Item> = mine
        .iter()
        .copied()
        .filter(|i| !done_ids.contains(i.id.as_str()))
        .collect();

    let t0 = Instant::now();
    let new_rows = compute(&auditor, &todo, out, format, cfg)?;
    let compute_s = t0.elapsed().as_secs_f64();
    let audited = new_rows.len();
    let resumed = done.len();
    let mut rows = done;
    rows.extend(new_rows);
    rows.sort_by(|a, b| a.0.id.cmp(&b.0.id));
    atomic_write(
        out,
        row::file_text(format, &meta_text, rows.iter().map(|(_, l)| l.as_str())).as_bytes(),
    )
    .map_err(|e| io_err(out, "write the audit file", e))?;
    Ok(AuditReport {
        meta,
        rows: rows.into_iter().map(|(r, _)| r).collect(),
        resumed,
        audited,
        dropped_torn_line,
        compute_s,
    })
}

/// Audits `todo` on a pool of `cfg.jobs` threads; this thread appends each row as it arrives.
fn compute(
    auditor: &Auditor<'_>,
    todo: &[&Item],
    out: &Path,
    format: Format,
    cfg: &AuditConfig,
) -> Result<Vec<(Row, String)>, InputError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.jobs.unwrap_or(0))
        .build()
        .map_err(|e| InputError::new("--jobs", None, format!("cannot start the worker threads: {e}")))?;
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(out)
        .map_err(|e| io_err(out, "open the audit file for appending", e))?;
    let bar = if cfg.progress {
        let b = indicatif::ProgressBar::new(todo.len() as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} trajectories  {per_sec}  ETA {eta}",
        ) {
            b.set_style(style);
        }
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let stop = AtomicBool::new(false);
    let (tx, rx) = std::sync::mpsc::sync_channel::<Row>(4 * SYNC_EVERY);
    let mut rows = Vec::with_capacity(todo.len());
    let mut failure: Option<InputError> = None;
    std::thread::scope(|sc| {
        let stop = &stop;
        sc.spawn(move || {
            pool.install(|| {
                todo.par_iter().for_each_with(tx, |tx, item| {
                    if !stop.load(Ordering::Relaxed) {
                        // A closed channel means the writer stopped; the flag ends the rest.
                        let _ = tx.send(auditor.audit(item));
                    }
                });
            })
        });
        let mut unsynced = 0;
        let mut last_sync = Instant::now();
        for row in rx {
            if failure.is_none() {
                // One write of the whole line: a kill leaves whole rows and at most a torn last one.
                let mut line = row::row_line(format, &row);
                if let Err(e) = file.write_all(line.as_bytes()) {
                    failure = Some(io_err(out, "append to the audit file", e));
                    stop.store(true, Ordering::Relaxed);
                    continue;
                }
                unsynced += 1;
                if unsynced >= SYNC_EVERY || last_sync.elapsed() >= SYNC_INTERVAL {
                    if let Err(e) = file.sync_data() {
                        failure = Some(io_err(out, "sync the audit file", e));
                        stop.store(true, Ordering::Relaxed);
                    }
                    unsynced = 0;
                    last_sync = Instant::now();
                }
                bar.inc(1);
                line.pop();
                rows.push((row, line));
            }
        }
    });
    bar.finish_and_clear();
    if let Some(e) = failure {
        return Err(e);
    }
    file.sync_data().map_err(|e| io_err(out, "sync the audit file", e))?;
    Ok(rows)
}

/// What a merge produced.
#[derive(Debug, Clone)]
pub struct MergeReport {
    /// Metadata of the whole audit.
    pub meta: AuditMeta,
    /// All rows, sorted by id.
    pub rows: Vec<Row>,
}

/// Merges audit files (shards of one audit, in any order, or whole copies) into `out`: the file
/// a single unsharded run writes. Refuses files of different audits, rows outside their shard,
/// conflicting duplicates and incomplete sets, saying which shard is missing or unfinished.
pub fn merge(files: &[PathBuf], out: &Path, max_audit_file_bytes: u64) -> Result<MergeReport, InputError> {
    let format = Format::of("--out", out)?;
    if files.is_empty() {
        return Err(InputError::new("merge", None, "give at least one audit file"));
    }
    // As `audit` does: never overwrite a file, least of all one of the inputs.
    if out.exists() {
        return Err(InputError::new(
            out,
            None,
            "the output file exists (it may be one of the inputs): give a new --out, or remove the file",
        ));
    }
    let mut base: Option<(PathBuf, AuditMeta, String)> = None;
    let mut rows: BTreeMap<String, (Row, String, PathBuf)> = BTreeMap::new();
    let mut shards_seen: Vec<Shard> = Vec::new();
    let mut count: Option<u32> = None;
    for f in files {
        if Format::of("merge", f)? != format {
            return Err(InputError::new(
                f,
                None,
                format!(
                    "merge keeps rows as written: give files of the output's format ({})",
                    out.display()
                ),
            ));
        }
        let bytes = crate::input::read_bytes(f, max_audit_file_bytes)?;
        let parsed = row::parse_file(f, format, &bytes)?;
        check_row_count(
            f.display().to_string(),
            parsed.meta.inputs,
            "summarise its shards separately",
        )?;
        let whole = parsed.meta.unsharded();
        let whole_line = row::unsharded_meta_line(&parsed.meta_line);
        match &base {
            None => base = Some((f.clone(), whole, whole_line)),
            Some((bf, bm, bl)) if *bl != whole_line => {
                return Err(InputError::new(
                    f,
                    None,
                    format!(
                        "belongs to a different audit than {} ({})",
                        bf.display(),
                        meta_differences(bm, &whole)
                    ),
                )
                .at(1, 1));
            }
            Some(_) => {}
        }
        let shard = match &parsed.meta.shard {
            Some(s) => Shard::parse(&f.display().to_string(), s)?,
            None => Shard::ALL,
        };
        if !shard.is_all() {
            match count {
                Some(n) if n != shard.count => {
                    return Err(InputError::new(
                        f,
                        None,
                        format!("is shard {shard}, but other files are shards of {n}"),
                    ));
                }
                _ => count = Some(shard.count),
            }
            shards_seen.push(shard);
        }
        let expected = parsed.meta.shard_inputs.unwrap_or(parsed.meta.inputs);
        if parsed.dropped_torn_line || (parsed.rows.len() as u64) < expected {
            return Err(InputError::new(
                f,
                None,
                format!(
                    "is unfinished: {} of {expected} rows{}; finish it with the same command and --resume",
                    parsed.rows.len(),
                    if shard.is_all() {
                        String::new()
                    } else {
                        format!(" of shard {shard}")
                    }
                ),
            ));
        }
        for (r, line) in parsed.rows {
            if !shard.contains(&r.id) {
                return Err(InputError::new(
                    f,
                    None,
                    format!(
                        "row {:?} does not belong to shard {shard}: the file was edited or mislabelled",
                        r.id
                    ),
                ));
            }
            match rows.get(&r.id) {
                Some((_, prev, pf)) if *prev != line => {
                    return Err(InputError::new(
                        f,
                        None,
                        format!("row {:?} differs from the same row in {}", r.id, pf.display()),
                    ));
                }
                Some(_) => {}
                None => {
                    rows.insert(r.id.clone(), (r, line, f.clone()));
                }
            }
        }
    }
    // Invariant: the loop ran at least once (files is not empty) and set `base`.
    let (_, meta, meta_line) = base.expect("at least one file");
    if (rows.len() as u64) < meta.inputs {
        let missing = match count {
            Some(n) => {
                let have: HashSet<u32> = shards_seen.iter().map(|s| s.index).collect();
                let miss: Vec<String> = (1..=n)
                    .filter(|k| !have.contains(k))
                    .map(|k| format!("{k}/{n}"))
                    .collect();
                if miss.is_empty() {
                    String::new()
                } else {
                    format!(": missing shard {}", miss.join(", "))
                }
            }
            None => String::new(),
        };
        return Err(InputError::new(
            out,
            None,
            format!(
                "the files hold {} of the audit's {} rows{missing}",
                rows.len(),
                meta.inputs
            ),
        ));
    }
    let text = row::file_text(format, &meta_line, rows.values().map(|(_, l, _)| l.as_str()));
    atomic_write(out, text.as_bytes()).map_err(|e| io_err(out, "write the merged file", e))?;
    Ok(MergeReport {
        meta,
        rows: rows.into_values().map(|(r, _, _)| r).collect(),
    })
}

/// Whether `path` (which may not exist yet) lies under the folder `dir`, symbolic links resolved
/// where the paths exist.
fn inside(path: &Path, dir: &Path) -> bool {
    let Ok(dir) = dir.canonicalize() else { return false };
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut base = parent.to_path_buf();
    let mut rest = Vec::new();
    // The nearest existing ancestor, canonicalised, then the missing components.
    let canon = loop {
        if let Ok(c) = base.canonicalize() {
            break c;
        }
        match (base.file_name().map(|n| n.to_owned()), base.parent()) {
            (Some(n), Some(p)) => {
                rest.push(n);
                base = if p.as_os_str().is_empty() {
                    PathBuf::from(".")
                } else {
                    p.to_path_buf()
                };
            }
            _ => return false,
        }
    };
    let full = rest.iter().rev().fold(canon, |acc, n| acc.join(n));
    full.starts_with(&dir)
}

/// Default histogram path next to an audit file: `audit.csv` → `audit.h0.svg`.
pub fn histogram_path(out: &Path) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "audit".into());
    out.with_file_name(format!("{stem}.h0.svg"))
}

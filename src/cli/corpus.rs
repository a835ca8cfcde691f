//! `gaincert corpus`: the sampled-data certificate against the simulator on a seeded corpus of
//! random studies ([`crate::corpus`]); exit 1 if a certificate is refuted.

use super::Outcome;
use crate::corpus::{self, Summary};
use crate::input::InputError;
use crate::output;
use std::path::PathBuf;

/// Largest corpus accepted (each study costs seconds to minutes).
pub const MAX_STUDIES: usize = 10_000;

/// `gaincert corpus [--count N] [--seed S] --out DIR`.
#[derive(Debug, clap::Args)]
pub struct CorpusArgs {
    /// Studies to generate and evaluate (1 to 10 000).
    #[arg(long, default_value_t = 200, allow_hyphen_values = true)]
    pub count: usize,
    /// The generator's seed.
    #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
    pub seed: u64,
    /// Only these studies of the corpus (0-based indices, comma-separated; study i is the same
    /// whatever --count), e.g. to re-run one a full corpus refuted; replaces --count.
    #[arg(long, value_name = "I,J,…", value_delimiter = ',', allow_hyphen_values = true)]
    pub only: Vec<u64>,
    /// Output folder: studies/ (the generated study files), corpus.json (every row and the
    /// summary), corpus.md (the acceptance table, also printed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

pub(super) fn run(a: CorpusArgs) -> anyhow::Result<Outcome> {
    if !(1..=MAX_STUDIES).contains(&a.count) {
        return Err(InputError::new(
            "--count",
            None,
            format!("expected 1 to {MAX_STUDIES} studies, got {}", a.count),
        )
        .into());
    }
    if let Some(i) = a.only.iter().find(|&&i| i >= MAX_STUDIES as u64) {
        return Err(InputError::new(
            "--only",
            None,
            format!("expected study indices 0 to {}, got {i}", MAX_STUDIES - 1),
        )
        .into());
    }
    let indices: Vec<u64> = if a.only.is_empty() {
        (0..a.count as u64).collect()
    } else {
        a.only.clone()
    };
    let rows = corpus::run(a.seed, &indices, &a.out)?;
    let summary = Summary::of(&rows);
    corpus::write(&a.out, a.seed, &rows, &summary)?;
    for r in &rows {
        if let Err(e) = &r.result {
            eprintln!("{}: not evaluated: {e}", r.name);
        }
    }
    output::print_text(&summary.markdown(a.seed));
    Ok(if summary.passes() { Outcome::Pass } else { Outcome::Fail })
}

//! Validation of the sampled-data certificate against the simulator on a corpus of random
//! studies it is not tuned to ([`generate`]), each judged by [`evaluate`], summarised by
//! [`Summary`] against the acceptance of issue 16:
//! - **0 refutations**: no sliding-start run at a sampled-certified H0 is unstable;
//! - a study unstable at H0 = 0 gets no certificate;
//! - **tight**: median(certified / simulated sliding boundary) ≥ 0.8 (reported);
//! - **not vacuous**: at 1.1 × the predicted boundary the sliding run is unstable in ≥ 90 % of
//!   the studies (reported);
//! - eq. (19)'s refutations and ratio on the same corpus beside them.

pub mod evaluate;
pub mod generate;

use crate::input::InputError;
use crate::output::{OutputError, write_file, write_json};
pub use evaluate::{StudyResult, evaluate};
pub use generate::{GeneratedStudy, StudySummary};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Problems running a corpus.
#[derive(Debug, Error)]
pub enum CorpusError {
    /// A generated study did not load or evaluate (a generator bug: it names the study).
    #[error(transparent)]
    Input(#[from] InputError),
    /// Writing a file failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// One row: what was drawn and what was found (or why the study could not be evaluated).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// `study-NNN`.
    pub name: String,
    /// The drawn parameters.
    pub drawn: StudySummary,
    /// The results, or the error of a study that could not be evaluated.
    pub result: Result<StudyResult, String>,
}

/// The corpus `seed`'s studies `indices`, written under `dir/studies/` and evaluated in
/// parallel (rows in the order given, the same for any thread count).
pub fn run(seed: u64, indices: &[u64], dir: &Path) -> Result<Vec<Row>, CorpusError> {
    let studies: Vec<(GeneratedStudy, PathBuf)> = indices
        .iter()
        .map(|&i| {
            let g = generate::generate(seed, i);
            let folder = dir.join("studies").join(&g.name);
            write_json(&folder.join("robot.json"), &g.robot)?;
            write_json(&folder.join("gains.json"), &g.gains)?;
            write_json(&folder.join("study.json"), &g.study)?;
            Ok((g, folder.join("study.json")))
        })
        .collect::<Result<_, OutputError>>()?;
    Ok(studies
        .par_iter()
        .map(|(g, path)| Row {
            name: g.name.clone(),
            drawn: g.summary.clone(),
            result: evaluate(path).map_err(|e| e.to_string()),
        })
        .collect())
}

/// The acceptance figures of a corpus.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Studies generated.
    pub studies: usize,
    /// Studies that could not be evaluated.
    pub errors: usize,
    /// Studies with a sampled-certified H0 (H0 = 0 at least).
    pub certified: usize,
    /// Sliding-start runs unstable at a sampled-certified H0 (must be 0).
    pub refutations: usize,
    /// Sliding-start runs at a sampled-certified H0 that could not judge (no steady sliding
    /// state found, or no steady window): not counted as refutations, reported.
    pub sliding_inconclusive_at_certified: usize,
    /// Certified studies whose sliding start at the certified H0 was pushed less than the
    /// default to lie inside the certified region.
    pub sliding_push_scaled: usize,
    /// The median push fraction of the sliding runs at the certified H0.
    pub median_sliding_push: Option<f64>,
    /// Impact-start runs unstable at a sampled-certified H0 (outside the local scope).
    pub impact_unstable_at_certified: usize,
    /// Of those, the runs whose post-impact state is not outside the certified region.
    pub impact_unstable_unflagged: usize,
    /// Studies unstable at H0 = 0.
    pub unstable_at_zero: usize,
    /// Of those, certified nevertheless (must be 0).
    pub certified_though_unstable_at_zero: usize,
    /// Median of certified / simulated sliding boundary.
    pub median_tightness: Option<f64>,
    /// Studies with a predicted boundary, and of those unstable at 1.1 × it (sliding start).
    pub above_predicted: [usize; 2],
    /// Eq. (19): sliding-start runs unstable at its largest certified H0.
    pub eq19_refutations_sliding: usize,
    /// Eq. (19): impact-start runs unstable at its largest certified H0.
    pub eq19_refutations_impact: usize,
    /// Median of eq. (19)'s bound / simulated sliding boundary.
    pub eq19_median_ratio: Option<f64>,
}

impl Summary {
    /// The figures of `rows`.
    pub fn of(rows: &[Row]) -> Self {
        let ok: Vec<&StudyResult> = rows.iter().filter_map(|r| r.result.as_ref().ok()).collect();
        let count = |f: &dyn Fn(&StudyResult) -> bool| ok.iter().filter(|r| f(r)).count();
        let above: Vec<bool> = ok
            .iter()
            .filter_map(|r| r.sliding_above_predicted.map(evaluate::any_unstable))
            .collect();
        Self {
            studies: rows.len(),
            errors: rows.len() - ok.len(),
            certified: count(&|r| r.sampled_h0_m_per_n.is_some()),
            refutations: count(&StudyResult::refuted),
            sliding_inconclusive_at_certified: count(&|r| {
                r.sliding_at_certified
                    .is_some_and(|v| v.contains(&crate::sim::RunVerdict::Inconclusive))
            }),
            sliding_push_scaled: count(&|r| {
                r.sliding_push_at_certified
                    .is_some_and(|p| p.iter().any(|&p| p < crate::settings::SLIDING_START_PUSH_FRACTION))
            }),
            median_sliding_push: median(
                ok.iter()
                    .filter_map(|r| r.sliding_push_at_certified)
                    .flat_map(|p| p.into_iter())
                    .collect(),
            ),
            impact_unstable_at_certified: count(&StudyResult::impact_unstable_at_certified),
            impact_unstable_unflagged: count(&StudyResult::impact_unstable_unflagged),
            unstable_at_zero: count(&|r| evaluate::any_unstable(r.at_zero)),
            certified_though_unstable_at_zero: count(&StudyResult::certified_though_unstable_at_zero),
            median_tightness: median(ok.iter().filter_map(|r| r.tightness()).collect()),
            above_predicted: [above.len(), above.iter().filter(|u| **u).count()],
            eq19_refutations_sliding: count(&|r| evaluate::any_unstable(r.sliding_at_eq19)),
            eq19_refutations_impact: count(&|r| evaluate::any_unstable(r.impact_at_eq19)),
            eq19_median_ratio: median(ok.iter().filter_map(|r| r.eq19_ratio()).collect()),
        }
    }

    /// The gate of the corpus: no refutation, no certificate for a loop unstable at H0 = 0,
    /// every study evaluated.
    pub fn passes(&self) -> bool {
        self.refutations == 0
            && self.impact_unstable_unflagged == 0
            && self.certified_though_unstable_at_zero == 0
            && self.errors == 0
    }

    /// The acceptance table (Markdown).
    pub fn markdown(&self, seed: u64) -> String {
        let pct = |a: usize, b: usize| {
            if b == 0 {
                "–".to_owned()
            } else {
                format!("{a} / {b} ({:.0} %)", 100.0 * a as f64 / b as f64)
            }
        };
        let ratio = |m: Option<f64>| m.map_or("–".to_owned(), |m| format!("{m:.3}"));
        let n = self.studies - self.errors;
        [
            format!(
                "| corpus seed {seed}, {} studies | sampled-data certificate | eq. (19) |",
                self.studies
            ),
            "|---|---|---|".to_owned(),
            format!(
                "| studies certified (some H0 ≥ 0) | {} | {} |",
                pct(self.certified, n),
                pct(n, n)
            ),
            format!(
                "| refuted: sliding start unstable at the certified H0 | {} | {} |",
                self.refutations, self.eq19_refutations_sliding
            ),
            format!(
                "| sliding start inconclusive at the certified H0 | {} | – |",
                self.sliding_inconclusive_at_certified
            ),
            format!(
                "| sliding start pushed less than {:.0} % to lie at V/c ≤ {} (median push) | {} ({}) | – |",
                100.0 * crate::settings::SLIDING_START_PUSH_FRACTION,
                evaluate::SLIDING_START_LEVEL,
                self.sliding_push_scaled,
                self.median_sliding_push
                    .map_or("–".to_owned(), |m| format!("{:.1} %", 100.0 * m))
            ),
            format!(
                "| impact start unstable at the certified H0 | {} | {} |",
                self.impact_unstable_at_certified, self.eq19_refutations_impact
            ),
            format!(
                "| … of which not flagged (post-impact state not outside the certified region) | {} | – |",
                self.impact_unstable_unflagged
            ),
            format!(
                "| unstable at H0 = 0, yet certified | {} of {} | – |",
                self.certified_though_unstable_at_zero, self.unstable_at_zero
            ),
            format!(
                "| median certified / simulated sliding boundary | {} | {} |",
                ratio(self.median_tightness),
                ratio(self.eq19_median_ratio)
            ),
            format!(
                "| unstable at 1.1 × the predicted boundary | {} | – |",
                pct(self.above_predicted[1], self.above_predicted[0])
            ),
            format!("| studies not evaluated (errors) | {} | |", self.errors),
        ]
        .join("\n")
            + "\n"
    }
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    })
}

/// Writes `corpus.json` (every row and the summary) and `corpus.md` (the table) into `dir`.
pub fn write(dir: &Path, seed: u64, rows: &[Row], summary: &Summary) -> Result<(), OutputError> {
    #[derive(Serialize)]
    struct Doc<'a> {
        schema: &'static str,
        tool_version: &'static str,
        seed: u64,
        summary: &'a Summary,
        rows: &'a [Row],
    }
    write_json(
        &dir.join("corpus.json"),
        &Doc {
            schema: "gaincert.corpus.v1",
            tool_version: env!("CARGO_PKG_VERSION"),
            seed,
            summary,
            rows,
        },
    )?;
    write_file(&dir.join("corpus.md"), summary.markdown(seed).as_bytes())
}

//! Outcomes reported elsewhere (a paper, an experiment) for some H0: the study's `reference`
//! section, compared with the simulation by `simulate` and `report`.

use super::dto::ReferenceDto;
use crate::input::{InputError, finite, non_negative};
use serde::Deserialize;
use std::path::Path;

/// A reference run's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceOutcome {
    /// Steady contact.
    Stable,
    /// Contact lost / growing oscillation.
    Unstable,
}

/// Validated reference outcomes: the one source of a study's published figures, for
/// `simulate`'s table and the report's comparison (`report --paper`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Reference {
    /// Citation.
    pub source: String,
    /// (H0 m/N, outcome, force reduction % if reported), in file order.
    pub runs: Vec<ReferenceRun>,
    /// The published σ(S) band along the path (m/N), low ≤ high, if given.
    pub sigma_s_band_m_per_n: Option<[f64; 2]>,
    /// Why the σ band, the force reductions and the outcomes may differ from the model.
    pub notes: ReferenceNotes,
}

/// Why the model and a reference may differ, per comparison (each optional).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ReferenceNotes {
    /// About the σ(S) band.
    pub sigma: Option<String>,
    /// About the force reductions.
    pub force: Option<String>,
    /// About the outcomes.
    pub outcome: Option<String>,
}

/// One validated reference outcome.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct ReferenceRun {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// Outcome.
    pub outcome: ReferenceOutcome,
    /// Force reduction against H0 = 0 (%), if reported.
    pub force_reduction_percent: Option<f64>,
}

impl Reference {
    /// The reference run for `h0_m_per_n` (exact match: the values are copied between files).
    pub fn run_for(&self, h0_m_per_n: f64) -> Option<&ReferenceRun> {
        self.runs.iter().find(|r| r.h0_m_per_n == h0_m_per_n)
    }
}

pub(super) fn reference_from_dto(path: &Path, dto: &ReferenceDto) -> Result<Reference, InputError> {
    if dto.runs.is_empty() {
        return Err(InputError::new(
            path,
            Some("reference.runs"),
            "expected at least one run",
        ));
    }
    let mut runs = Vec::with_capacity(dto.runs.len());
    for (i, r) in dto.runs.iter().enumerate() {
        let field = format!("reference.runs[{i}]");
        non_negative(path, &format!("{field}.h0_m_per_n"), r.h0_m_per_n)?;
        if let Some(p) = r.force_reduction_percent {
            finite(path, &format!("{field}.force_reduction_percent"), p)?;
        }
        if dto.runs[..i].iter().any(|o| o.h0_m_per_n == r.h0_m_per_n) {
            return Err(InputError::new(
                path,
                Some(&format!("{field}.h0_m_per_n")),
                format!("H0 = {} m/N appears twice", r.h0_m_per_n),
            ));
        }
        runs.push(ReferenceRun {
            h0_m_per_n: r.h0_m_per_n,
            outcome: r.outcome,
            force_reduction_percent: r.force_reduction_percent,
        });
    }
    let band = dto
        .sigma_s_band_m_per_n
        .map(|[lo, hi]| {
            let field = "reference.sigma_s_band_m_per_n";
            if lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi {
                Ok([lo, hi])
            } else {
                Err(InputError::new(
                    path,
                    Some(field),
                    format!("expected [low, high] with 0 < low ≤ high (m/N), got [{lo}, {hi}]"),
                ))
            }
        })
        .transpose()?;
    let notes = dto
        .notes
        .as_ref()
        .map_or_else(ReferenceNotes::default, |n| ReferenceNotes {
            sigma: n.sigma.clone(),
            force: n.force.clone(),
            outcome: n.outcome.clone(),
        });
    Ok(Reference {
        source: dto.source.clone(),
        runs,
        sigma_s_band_m_per_n: band,
        notes,
    })
}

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

/// Validated reference outcomes.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Reference {
    /// Citation.
    pub source: String,
    /// (H0 m/N, outcome, force reduction % if reported), in file order.
    pub runs: Vec<ReferenceRun>,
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
    Ok(Reference {
        source: dto.source.clone(),
        runs,
    })
}

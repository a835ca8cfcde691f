//! The certificate of a scenario ([`certificate`]: eq. (19) and the structured bound over its
//! trajectory, as the `gaincert.certificate.v1` document) and its closed-loop validation
//! ([`closed_loop`]: the simulator run at the requested H0 values, the actual path's σ(S), the
//! stability boundary) and the sampled-data certificate of the loop as implemented ([`sampled`]:
//! the gate's default criterion for studies that describe it). This layer orchestrates `analysis` and `sim` for a study; nothing below
//! it knows about studies.

pub mod certificate;
pub mod closed_loop;
pub mod run_files;
pub mod sampled;

use serde::Serialize;
use std::fmt;

/// Why an H0 value is certified or simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunRole {
    /// The proposed H0: decides the exit code.
    Proposed,
    /// A value the study compares.
    Compare,
    /// A value given to `simulate --h0`.
    Requested,
    /// Just below the largest certified H0 (the supremum itself is not certified).
    MaxCertified,
    /// The largest sampled-certified H0 (the bisection's certified end).
    MaxSampledCertified,
    /// H0 = 0, added as the reference of the force reductions.
    Baseline,
}

impl RunRole {
    /// The name used in every output (`proposed`, `max_certified`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::Proposed => "proposed",
            Self::Compare => "compare",
            Self::Requested => "requested",
            Self::MaxCertified => "max_certified",
            Self::MaxSampledCertified => "max_sampled_certified",
            Self::Baseline => "baseline",
        }
    }
}

impl fmt::Display for RunRole {
    /// The name, padded and aligned as the format asks (`{:>8}` in the summary tables).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

impl AsRef<str> for RunRole {
    fn as_ref(&self) -> &str {
        self.name()
    }
}

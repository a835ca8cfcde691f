//! The sampled-data certificate's H0 boundary in a sweep (the largest H0 it certifies, from
//! `validation::sampled`). Each evaluation costs seconds, so it is computed once per value of
//! the non-H0 axis when that axis is short, else at the study's own point only.

use super::eval::Base;
use super::grid::{Grid, Param};
use super::{Point, Progress};
use crate::settings::SWEEP_MAX_SAMPLED_VALUES;
use crate::sim::WallRanges;
use crate::validation::RunRole;
use crate::validation::sampled::sampled_section_of;
use rayon::prelude::*;
use serde::Serialize;

/// Where a sweep computes the sampled-data certificate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SampledPolicy {
    /// Per value of the non-H0 axis when the grid is H0 × another parameter with at most
    /// [`SWEEP_MAX_SAMPLED_VALUES`] values, else at the study's own point.
    Auto,
    /// At the study's own point only.
    Own,
    /// Not at all.
    Off,
}

/// The sampled-data certificate at one point of the non-H0 parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampledBoundary {
    /// The point (its H0 is the study's proposed one, the H0 the section's verdict is about).
    pub point: Point,
    /// The largest sampled-certified H0 (m/N); `None` when none is certified or it failed.
    pub certified_h0_m_per_n: Option<f64>,
    /// Why the certificate could not be computed.
    pub error: Option<String>,
}

/// The points where `policy` computes the certificate on `grid`.
pub(super) fn points(grid: &Grid, own: &Point, policy: SampledPolicy) -> Vec<Point> {
    let per_value = match (grid.x().parameter, grid.y()) {
        (Param::H0, Some(y)) => (policy == SampledPolicy::Auto && y.values.len() <= SWEEP_MAX_SAMPLED_VALUES)
            .then(|| y.values.iter().map(|&v| own.with(y.parameter, v)).collect()),
        _ => None,
    };
    match policy {
        SampledPolicy::Off => Vec::new(),
        _ => per_value.unwrap_or_else(|| vec![own.clone()]),
    }
}

/// The certificate at each point (in parallel, in order). At the study's own point it is
/// exactly `certify`'s (the study's wall ranges); elsewhere a swept stiffness or friction
/// replaces its range by the point's single value.
pub(super) fn boundaries(base: &Base, own: &Point, points: &[Point], progress: &Progress) -> Vec<SampledBoundary> {
    points
        .par_iter()
        .map(|p| {
            let r = at(base, own, p);
            progress.inc();
            SampledBoundary {
                point: p.clone(),
                certified_h0_m_per_n: r.as_ref().ok().copied().flatten(),
                error: r.err(),
            }
        })
        .collect()
}

fn at(base: &Base, own: &Point, p: &Point) -> Result<Option<f64>, String> {
    let gains = base.gains(p.gain_scale);
    let setup = base
        .setup(
            &gains,
            p.controller_period_s,
            (p.stiffness_n_per_m, p.friction_coefficient),
            "sweep",
        )
        .map_err(|e| e.message)?;
    let study = &base.study().wall_ranges;
    let ranges = WallRanges {
        stiffness_n_per_m: study
            .stiffness_n_per_m
            .filter(|_| p.stiffness_n_per_m == own.stiffness_n_per_m),
        friction_coefficient: study
            .friction_coefficient
            .filter(|_| p.friction_coefficient == own.friction_coefficient),
    };
    let section =
        sampled_section_of(&setup, &ranges, &[(own.h0_m_per_n, RunRole::Proposed)]).map_err(|e| e.to_string())?;
    Ok(section.max_certified_h0_m_per_n())
}

/// Whether the sampled-data certificate at `b` covers the cell at `p` (same non-H0 values
/// within 1e-9 relative, and H0 ≤ the largest certified H0, the rule of
/// `SampledSection::certifies`); `None` when no boundary was computed there.
pub(super) fn covers(boundaries: &[SampledBoundary], p: &Point) -> Option<bool> {
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
    let b = boundaries.iter().find(|b| {
        let q = &b.point;
        same(q.stiffness_n_per_m, p.stiffness_n_per_m)
            && same(q.friction_coefficient, p.friction_coefficient)
            && same(q.controller_period_s, p.controller_period_s)
            && same(q.gain_scale, p.gain_scale)
    })?;
    if b.error.is_some() {
        return None;
    }
    Some(b.certified_h0_m_per_n.is_some_and(|c| p.h0_m_per_n <= c))
}

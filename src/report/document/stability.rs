//! Figure 4: what is known about stability as a function of H0 (certified intervals, simulated
//! verdicts and brackets, the spectral radius of the sampled loop).

use super::evidence::figure;
use super::quote::{at, fix, sci};
use super::runs::{Boundary, boundary, h0_text, sim_verdicts};
use super::verdict::has_sim;
use super::{Ctx, FigureDoc, Inline, ReportError, t};
use crate::report::plots::{Band, BandRow, StabilityPlot, colour};
use crate::sim::RunVerdict;
use crate::sim::monodromy::Bracket;

/// Figure 4 with its caption.
pub(super) fn stability_figure(cx: &Ctx) -> Result<FigureDoc, ReportError> {
    let c = &cx.c;
    let mut caption = vec![
        t("What is known about stability as a function of H0. Eq. (19) certifies every H0 below "),
        sci(at!(c, h0.max_certified)),
        t(" m/N and the structured bound every H0 below "),
        sci(at!(c, h0.max_certified_structured)),
        t(" m/N; both are sufficient conditions, so beyond them nothing is concluded (grey). "),
    ];
    match boundary(cx) {
        Some(bd) => caption.extend(boundary_caption(&bd)),
        None if has_sim(cx) => caption.push(t("No stability boundary search was supplied. ")),
        None => caption.push(t("Validation not run: no simulated boundary or spectral radius. ")),
    }
    if let Some(sd) = &cx.cert.sampled
        && sd.predicted_boundary.is_some()
    {
        caption.push(t(
            "The sampled-data certificate (a Lyapunov function of the sampled loop along the whole commanded contact) \
             certifies the green interval of its row; the frozen-time row is where the one-period maps along the \
             path all have ρ < 1, a prediction, not a certificate. The panel against time: ρ of those maps along the \
             path for each requested H0 (the largest over the grid's walls at each instant). ",
        ));
    }
    if cx.val.is_some_and(|v| !v.rho_against_stiffness.is_empty()) {
        caption.push(t(
            "Last panel: the largest ρ of those maps along the path against the wall stiffness k_e, for each \
             requested H0 (a frozen-time prediction over a span wider than the certificate's k_e range, which is \
             marked in green). ",
        ));
    }
    if cx.val.is_some_and(|v| !v.spectral_radius.is_empty()) {
        caption.push(t(
            "Lower panel: spectral radius ρ of the monodromy matrix of the sampled loop; ρ < 1 is local asymptotic stability.",
        ));
    }
    figure(cx, (4, "stability", "Stability in H0"), caption, &stability_plot(cx))
}

/// The caption's brackets and the conservatism ratio.
fn boundary_caption(bd: &Boundary) -> Vec<Inline> {
    let mut out = bd.simulation_inlines("Simulation");
    out.extend(bd.spectral_inlines(&format!(
        "The spectral radius of the one-period map, linearised at a frozen sliding state (t* = {:.3} s),",
        bd.value.freeze_time_s
    )));
    if let Some(c) = bd.value.conservatism_simulation {
        out.push(t("Ratio certified H0 / simulated boundary: "));
        out.push(match &bd.quoted {
            Some(q) => fix(at!(q, conservatism_simulation), 3),
            None => t(format!("{c:.3}")),
        });
        out.push(t(if c > 1.0 {
            " (above 1: in this model the certificate claims more than the sampled loop delivers). "
        } else {
            " (below 1: the certificate is conservative by this factor). "
        }));
    }
    out
}

/// The bands of a bracket: stable below it, unknown inside, unstable above.
fn bracket_bands(b: &Bracket) -> Vec<(f64, f64, Band)> {
    match (b.stable_h0_m_per_n, b.unstable_h0_m_per_n) {
        (Some(s), Some(u)) => vec![
            (0.0, s, Band::Good),
            (s, u, Band::Bracket),
            (u, f64::INFINITY, Band::Bad),
        ],
        (None, Some(u)) => vec![(u, f64::INFINITY, Band::Bad)],
        (Some(s), None) => vec![(0.0, s, Band::Good), (s, f64::INFINITY, Band::Unknown)],
        (None, None) => vec![],
    }
}

/// A certified interval [0, h) and the unknown beyond it.
fn certified_row(label: &str, h: f64) -> BandRow {
    BandRow {
        label: label.into(),
        bands: vec![(0.0, h, Band::Good), (h, f64::INFINITY, Band::Unknown)],
        points: vec![],
        mark: Some((h, format!("{h:.3e}"))),
    }
}

/// The boundary mark of a bracket.
fn boundary_mark(b: &Bracket) -> Option<(f64, String)> {
    b.estimate_m_per_n().map(|e| (e, format!("boundary ≈ {e:.3e}")))
}

/// Figure 4 data.
fn stability_plot(cx: &Ctx) -> StabilityPlot {
    let cert = cx.cert;
    let eq19 = cert.h0.max_certified;
    let st = cert.h0.max_certified_structured;
    let requested = cert.h0.requested.iter().map(|r| r.h0_m_per_n);
    let mut x_max = requested.chain([eq19, st]).fold(0.0, f64::max);
    let mut rows = vec![
        certified_row("eq. (19): H0 < inf σmin(S)", eq19),
        certified_row("structured: H0·sup‖S⁻¹N‖ < 1", st),
    ];
    let verdicts = sim_verdicts(cert, cx.val);
    let bd = boundary(cx).map(|b| b.value);
    if !verdicts.is_empty() || bd.is_some() {
        let points = verdicts.iter().map(|&(h, v, _)| {
            let stable = match v {
                RunVerdict::Stable => Some(true),
                RunVerdict::Unstable => Some(false),
                RunVerdict::Inconclusive => None,
            };
            (h, stable)
        });
        rows.push(BandRow {
            label: "simulation verdicts".into(),
            bands: bd.map(|b| bracket_bands(&b.simulation)).unwrap_or_default(),
            points: points.collect(),
            mark: bd.and_then(|b| boundary_mark(&b.simulation)),
        });
        x_max = verdicts.iter().map(|v| v.0).fold(x_max, f64::max);
    }
    if let Some(sd) = &cert.sampled
        && let Some(p) = &sd.predicted_boundary
    {
        let certified = sd.max_certified.as_ref().and_then(|m| m.certified_h0_m_per_n);
        rows.push(match certified {
            Some(h) => certified_row("sampled-data certificate", h),
            None => BandRow {
                label: "sampled-data certificate".into(),
                bands: vec![(0.0, f64::INFINITY, Band::Unknown)],
                points: vec![],
                mark: Some((0.0, "no H0 certified".into())),
            },
        });
        rows.push(BandRow {
            label: "frozen-time: max ρ along path < 1".into(),
            bands: bracket_bands(p),
            points: vec![],
            mark: boundary_mark(p),
        });
        x_max = [p.stable_h0_m_per_n, p.unstable_h0_m_per_n, certified]
            .into_iter()
            .flatten()
            .fold(x_max, f64::max);
    }
    if let Some(b) = bd {
        rows.push(BandRow {
            label: "linearised: ρ(monodromy) < 1".into(),
            bands: bracket_bands(&b.spectral),
            points: vec![],
            mark: boundary_mark(&b.spectral),
        });
        let ends = [&b.simulation, &b.spectral].map(|k| [k.stable_h0_m_per_n, k.unstable_h0_m_per_n]);
        x_max = ends.into_iter().flatten().flatten().fold(x_max, f64::max);
    }
    let mut rho: Vec<(f64, f64)> = cx
        .val
        .map(|v| {
            (v.spectral_radius.iter())
                .filter(|p| p.spectral_radius.is_finite())
                .map(|p| (p.h0_m_per_n, p.spectral_radius))
                .collect()
        })
        .unwrap_or_default();
    rho.sort_by(|a, b| a.0.total_cmp(&b.0));
    x_max = rho.iter().map(|p| p.0).fold(x_max, f64::max);
    StabilityPlot {
        rows,
        requested: (cert.h0.requested.iter().enumerate())
            .map(|(i, r)| {
                let label = format!("H0 = {} ({})", h0_text(r.h0_m_per_n), r.role);
                (r.h0_m_per_n, label, colour::h0(i))
            })
            .collect(),
        rho,
        x_max: if x_max > 0.0 { x_max * 1.12 } else { 1e-3 },
        along_path: along_path(cert),
        against_stiffness: (cx.val.iter())
            .flat_map(|v| v.rho_against_stiffness.iter())
            .filter(|c| !c.points.is_empty())
            .map(|c| {
                let i = (cert.h0.requested.iter())
                    .position(|r| r.h0_m_per_n == c.h0_m_per_n)
                    .unwrap_or(0);
                (colour::h0(i), c.points.clone())
            })
            .collect(),
        stiffness_range_n_per_m: cert.sampled.as_ref().map_or([0.0; 2], |sd| sd.stiffness_range_n_per_m),
    }
}

/// ρ along the commanded contact for each requested H0 (the max over the stiffness nodes at
/// each instant), coloured as the requested H0.
fn along_path(cert: &crate::validation::certificate::Certificate) -> Vec<(plotters::style::RGBColor, Vec<(f64, f64)>)> {
    let Some(sd) = &cert.sampled else {
        return Vec::new();
    };
    (sd.spectral_radius.iter())
        .map(|radii| {
            let i = (cert.h0.requested.iter())
                .position(|r| r.h0_m_per_n == radii.h0_m_per_n)
                .unwrap_or(0);
            let mut pts: Vec<(f64, f64)> = Vec::new();
            for c in radii.cells.iter() {
                let Some(r) = c.spectral_radius.filter(|r| r.is_finite()) else {
                    continue;
                };
                match pts.last_mut() {
                    Some(last) if last.0 == c.freeze_time_s => last.1 = last.1.max(r),
                    _ => pts.push((c.freeze_time_s, r)),
                }
            }
            (colour::h0(i), pts)
        })
        .filter(|(_, p)| !p.is_empty())
        .collect()
}

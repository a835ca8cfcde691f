//! The report's first section: the verdict box, the key facts and the table of requested H0.

use super::quote::{GOOD_IF_TRUE, at, fix, pct, sci, string, yes_no};
use super::runs::{
    boundary, counterexample_h0, h0_text, same_h0, sim_cell, sim_verdicts, verdict_badge, verdict_inline,
};
use super::{Block, Ctx, Inline, Tone, t};
use crate::sim::RunVerdict;
use crate::validation::sampled::Criterion;

/// The verdict section.
pub(super) fn verdict_section(cx: &Ctx) -> Vec<Block> {
    vec![
        Block::Heading(2, "verdict".into(), "Verdict".into()),
        headline(cx),
        Block::Facts(
            [
                bound_facts(cx),
                margin_facts(cx),
                vec![("Validation".to_string(), validation_summary(cx))],
            ]
            .concat(),
        ),
        requested_table(cx),
    ]
}

/// Whether the proposed H0 is certified and no certified H0 simulated unstable.
pub(super) fn all_good(cx: &Ctx) -> bool {
    cx.cert.verdict.proposed_certified && counterexample_h0(cx.cert, cx.val).is_empty()
}

/// The verdict box. A certified H0 that simulated unstable makes it red too: the certificate
/// holds for the continuous-time model, but the validation contradicts it.
fn headline(cx: &Ctx) -> Block {
    let c = &cx.c;
    let lines = vec![
        vec![string(at!(c, verdict.message))],
        vec![
            t("Largest certified H0: "),
            sci(at!(c, h0.max_certified)),
            t(" m/N by eq. (19), "),
            sci(at!(c, h0.max_certified_structured)),
            t(" m/N by the structured bound. Guaranteed distance to a singularity ≥ "),
            sci(at!(c, singularity.margin_rad)),
            t(" rad."),
        ],
        validation_headline(cx),
    ];
    Block::Callout(if all_good(cx) { Tone::Good } else { Tone::Bad }, lines)
}

/// Facts on the proposed H0 and the largest certified ones.
fn bound_facts(cx: &Ctx) -> Vec<(String, Vec<Inline>)> {
    let c = &cx.c;
    let comp_dirs: Vec<String> = cx
        .cert
        .structured
        .directions
        .iter()
        .map(|d| format!("[{}]", d.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(", ")))
        .collect();
    let mut proposed = vec![
        t("H0 = "),
        sci(at!(c, h0.proposed)),
        t(" m/N: eq. (19) "),
        yes_no(
            at!(c, h0.requested[0].certified),
            "certified",
            "NOT certified",
            GOOD_IF_TRUE,
        ),
        t(", structured bound "),
        yes_no(
            at!(c, h0.requested[0].certified_structured),
            "certified",
            "NOT certified",
            GOOD_IF_TRUE,
        ),
    ];
    if let Some(sd) = at!(c, sampled).some()
        && cx.cert.sampled.as_ref().is_some_and(|s| !s.requested.is_empty())
    {
        proposed.push(t(", sampled-data certificate "));
        proposed.push(yes_no(
            at!(sd, requested[0].certified),
            "certified",
            "NOT certified",
            GOOD_IF_TRUE,
        ));
        if let Some(m) = at!(sd, max_certified).some()
            && cx
                .cert
                .sampled
                .as_ref()
                .and_then(|s| s.max_certified_h0_m_per_n())
                .is_some()
        {
            proposed.push(t(" (largest sampled-certified H0 "));
            proposed.push(sci(at!(m, certified_h0_m_per_n)));
            proposed.push(t(" m/N)"));
        }
    }
    vec![
        ("Proposed compensator gain".to_string(), proposed),
        (
            "Largest certified H0, eq. (19)".to_string(),
            vec![
                sci(at!(c, h0.max_certified)),
                t(
                    " m/N: the certified lower bound of inf σmin(S) over the whole trajectory; every H0 below it is certified",
                ),
            ],
        ),
        (
            "Largest certified H0, structured bound".to_string(),
            vec![
                sci(at!(c, h0.max_certified_structured)),
                t(format!(
                    " m/N: H0·sup‖S⁻¹N‖ < 1 for a compensator acting only along N = {} (task coordinates; gaincert's extension, sup ‖S⁻¹N‖ ≤ ",
                    comp_dirs.join(", ")
                )),
                sci(at!(c, structured.sup_gain_n_per_m_upper_bound)),
                t(" N/m)"),
            ],
        ),
    ]
}

/// Facts on σ(S), the guaranteed radius and the singular margins.
fn margin_facts(cx: &Ctx) -> Vec<(String, Vec<Inline>)> {
    let c = &cx.c;
    vec![
        (
            "σ(S) along the trajectory".to_string(),
            vec![
                t("inf σmin(S) = "),
                sci(at!(c, sensitivity.inf_sigma_min_s)),
                t(" m/N at the samples (t = "),
                fix(at!(c, sensitivity.argmin.t), 4),
                t(" s), certified ≥ "),
                sci(at!(c, sensitivity.inf_sigma_min_s_lower_bound)),
                t(" m/N (gap "),
                pct(at!(c, sensitivity.gap_relative), 3),
                t("); sup σmax(S) = "),
                sci(at!(c, sensitivity.sup_sigma_max_s)),
                t(" m/N, certified ≤ "),
                sci(at!(c, sensitivity.sup_sigma_max_s_upper_bound)),
                t(" m/N"),
            ],
        ),
        (
            "Guaranteed joint-space radius".to_string(),
            vec![
                sci(at!(c, h0.requested[0].radius_rad)),
                t(
                    " rad (ℓ∞): every configuration this close to the trajectory still satisfies eq. (19) for the proposed H0",
                ),
            ],
        ),
        (
            "Singular margins".to_string(),
            vec![
                t("min σmin(J) = "),
                sci(at!(c, singularity.min_sigma_min_j)),
                t(" m/rad at t = "),
                fix(at!(c, singularity.min_sigma_min_j_at.t), 4),
                t(" s (certified ≥ "),
                sci(at!(c, singularity.min_sigma_min_j_lower_bound)),
                t("); min manipulability "),
                sci(at!(c, singularity.min_manipulability)),
                t("; guaranteed distance to a singular configuration ≥ "),
                sci(at!(c, singularity.margin_rad)),
                t(" rad: "),
                yes_no(
                    at!(c, singularity.near_singular),
                    "NEAR SINGULAR (below the flag threshold)",
                    "above the flag threshold",
                    [Tone::Bad, Tone::Good],
                ),
                t(" of "),
                sci(at!(c, singularity.threshold_rad)),
                t(" rad"),
            ],
        ),
    ]
}

/// Whether the report has simulation results (supplied or in the certificate).
pub(super) fn has_sim(cx: &Ctx) -> bool {
    cx.val.is_some() || cx.cert.validation.is_some()
}

/// The table of requested H0: certificate columns, then the simulation and ρ when known.
fn requested_table(cx: &Ctx) -> Block {
    let c = &cx.c;
    let mut header: Vec<String> = [
        "H0 (m/N)",
        "role",
        "eq. (19)",
        "margin (m/N)",
        "structured",
        "margin (m/N)",
        "radius (rad)",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    // The sampled-data verdict of each requested H0, quoted from the certificate's section.
    let sampled = at!(c, sampled).some();
    let sampled_at = |h: f64| {
        let sd = cx.cert.sampled.as_ref()?;
        let k = sd.requested.iter().position(|v| same_h0(v.h0_m_per_n, h))?;
        Some(yes_no(
            at!(sampled.as_ref()?, requested[k].certified),
            "certified",
            "not certified",
            GOOD_IF_TRUE,
        ))
    };
    let any_sampled = cx.cert.h0.requested.iter().any(|r| sampled_at(r.h0_m_per_n).is_some());
    if any_sampled {
        header.push("sampled-data".into());
    }
    let has_sim = has_sim(cx);
    if has_sim {
        header.push("simulation".into());
    }
    let rho_at = |h: f64| {
        cx.val
            .and_then(|v| v.spectral_radius.iter().find(|p| same_h0(p.h0_m_per_n, h)))
    };
    let any_rho = cx.cert.h0.requested.iter().any(|r| rho_at(r.h0_m_per_n).is_some());
    if any_rho {
        header.push("ρ (monodromy)".into());
    }
    let mut rows = Vec::new();
    for (i, r) in cx.cert.h0.requested.iter().enumerate() {
        let mut row = vec![
            vec![sci(at!(c, h0.requested[i].h0_m_per_n))],
            vec![string(at!(c, h0.requested[i].role))],
            vec![yes_no(
                at!(c, h0.requested[i].certified),
                "certified",
                "not certified",
                GOOD_IF_TRUE,
            )],
            vec![sci(at!(c, h0.requested[i].margin_m_per_n))],
            vec![yes_no(
                at!(c, h0.requested[i].certified_structured),
                "certified",
                "not certified",
                GOOD_IF_TRUE,
            )],
            vec![sci(at!(c, h0.requested[i].margin_structured_m_per_n))],
            vec![sci(at!(c, h0.requested[i].radius_rad))],
        ];
        if any_sampled {
            row.push(vec![sampled_at(r.h0_m_per_n).unwrap_or_else(|| t("—"))]);
        }
        if has_sim {
            row.push(sim_cell(cx, r.h0_m_per_n).unwrap_or_else(|| vec![t("not simulated")]));
        }
        if any_rho {
            row.push(match rho_at(r.h0_m_per_n) {
                Some(s) => vec![t(format!("{:.4}", s.spectral_radius))],
                None => vec![t("—")],
            });
        }
        rows.push(row);
    }
    Block::Table("requested".into(), header, rows)
}

/// One line on validation for the verdict box.
fn validation_headline(cx: &Ctx) -> Vec<Inline> {
    let cert = cx.cert;
    let runs = sim_verdicts(cert, cx.val);
    if runs.is_empty() {
        return vec![
            Inline::Badge(Tone::Warn, "Validation not run".into()),
            t(": the verdict rests on the certificate alone."),
        ];
    }
    let proposed = runs.iter().find(|r| same_h0(r.0, cert.h0.proposed)).map(|r| r.1);
    let bad: Vec<String> = counterexample_h0(cert, cx.val).into_iter().map(h0_text).collect();
    let mut out = vec![t("Validation: ")];
    match proposed {
        Some(v) => {
            out.push(t("the simulated closed loop at the proposed H0 is "));
            out.push(verdict_badge(v));
            out.push(t(". "));
        }
        None => out.push(t("the proposed H0 was not simulated. ")),
    }
    let eq19_gate = cert.verdict.criterion == Criterion::Eq19;
    if bad.is_empty() {
        out.push(t("No certified H0 simulated unstable."));
    } else {
        out.push(Inline::Badge(Tone::Bad, "counterexample".into()));
        out.push(t(format!(
            ": the certified H0 = {} m/N simulated unstable: {}; see figure 4.",
            bad.join(", "),
            if eq19_gate {
                "eq. (19) is derived in continuous time and does not cover this sampled-data model"
            } else {
                "the sampled-data certificate is local and frozen-time, and this run lies outside what it covers"
            }
        )));
    }
    let eq19_bad: Vec<String> = (runs.iter())
        .filter(|r| r.0 < cert.h0.max_certified && r.1 == RunVerdict::Unstable)
        .map(|r| h0_text(r.0))
        .collect();
    if !eq19_gate && !eq19_bad.is_empty() {
        out.push(t(format!(
            " Eq. (19), not the gate here, certifies H0 = {} m/N, which simulated unstable: the continuous-time condition does not cover the sampled loop.",
            eq19_bad.join(", ")
        )));
    }
    out
}

/// The validation line of the facts: the runs and their verdicts, what they say about the
/// certificate, and the boundary brackets.
fn validation_summary(cx: &Ctx) -> Vec<Inline> {
    let runs = sim_verdicts(cx.cert, cx.val);
    let bd = boundary(cx);
    if runs.is_empty() && bd.is_none() {
        return validation_not_run(cx);
    }
    let mut out = vec![t(format!(
        "{} simulated run(s){}: ",
        runs.len(),
        cx.env
            .map(|e| format!(
                " against a wall of k_e = {} N/m, μ = {}",
                e.stiffness_n_per_m, e.friction_coefficient
            ))
            .unwrap_or_default()
    ))];
    for (i, &r) in runs.iter().enumerate() {
        if i > 0 {
            out.push(t(", "));
        }
        out.push(t(format!("H0 = {} ", h0_text(r.0))));
        out.push(verdict_inline(cx, r));
    }
    out.push(t(". "));
    if let Some(&(_, v, _)) = runs.iter().find(|r| same_h0(r.0, cx.cert.h0.proposed)) {
        out.push(t(format!(
            "For the proposed H0 {}. ",
            agreement(cx.cert.verdict.proposed_certified, v)
        )));
    }
    if let Some(val) = at!(cx.c, validation).some() {
        out.push(yes_no(
            at!(val, consistent),
            "every certified H0 simulated stable",
            "a certified H0 simulated UNSTABLE",
            GOOD_IF_TRUE,
        ));
        out.push(t(". "));
    }
    if let Some(b) = bd {
        out.extend(b.simulation_inlines("Simulation"));
        out.extend(b.spectral_inlines("The spectral radius"));
    }
    for n in cx.input.validation.map(|v| v.notes.as_slice()).unwrap_or_default() {
        out.push(t(format!("{n} ")));
    }
    out
}

/// The validation line when nothing was simulated: why (the notes), and what is missing.
fn validation_not_run(cx: &Ctx) -> Vec<Inline> {
    let mut out = vec![Inline::Badge(Tone::Warn, "not run".into())];
    match cx.input.validation.filter(|v| !v.notes.is_empty()) {
        Some(v) => out.extend(v.notes.iter().map(|n| t(format!(" {n}")))),
        None => out.push(t(": no closed-loop simulation was supplied to this report.")),
    }
    out.push(t(
        " Figures 1 and 2 show the commanded path only; there is no force record, and figure 4 shows the certified bounds only.",
    ));
    out
}

/// What the simulated verdict at the proposed H0 says about its certificate.
fn agreement(certified: bool, v: RunVerdict) -> &'static str {
    match (certified, v) {
        (true, RunVerdict::Stable) => "the simulation agrees with the certificate",
        (true, RunVerdict::Unstable) => {
            "the simulation CONTRADICTS the certificate (a counterexample: check the model options and the integration step)"
        }
        (false, RunVerdict::Stable) => {
            "stable in simulation although not certified: eq. (19) is sufficient, not necessary"
        }
        (false, RunVerdict::Unstable) => "unstable in simulation, as the missing certificate allows",
        (_, RunVerdict::Inconclusive) => "the simulation is inconclusive",
    }
}

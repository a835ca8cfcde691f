//! Table 7: a paper's published figures beside gaincert's.

use super::quote::{GOOD_IF_TRUE, at, pct, sci, yes_no};
use super::runs::{
    boundary, cert_run, h0_text, run_at, same_h0, sim_cell, sim_verdict_at, sim_verdicts, verdict_badge, verdict_word,
};
use super::{Block, Ctx, Inline, PaperComparison, b, t};
use crate::sim::{RunVerdict, force_reduction};

/// A table row: quantity, paper, gaincert, difference.
type Row = Vec<Vec<Inline>>;

/// Table 7 with its source and notes.
pub(super) fn paper_table(cx: &Ctx, p: &PaperComparison) -> Vec<Block> {
    let mut rows: Vec<Row> = p
        .sigma_band_m_per_n
        .map(|band| sigma_row(cx, band))
        .into_iter()
        .collect();
    rows.extend(p.force_reductions.iter().map(|&(h0, red)| force_row(cx, h0, red)));
    rows.extend(p.outcomes.iter().map(|&(h0, v)| outcome_row(cx, h0, v)));
    vec![
        Block::Para(vec![t(format!("Source: {}.", p.source))]),
        Block::Table(
            "paper".into(),
            vec![
                "quantity".into(),
                "paper".into(),
                "gaincert".into(),
                "difference".into(),
            ],
            rows,
        ),
        Block::List(notes(cx, p)),
    ]
}

fn rel_pct(a: f64, b: f64) -> String {
    format!("{:+.1} %", 100.0 * (a - b) / b)
}

/// The σ(S) band.
fn sigma_row(cx: &Ctx, [lo, hi]: [f64; 2]) -> Row {
    let c = &cx.c;
    let s = &cx.cert.sensitivity;
    vec![
        vec![t("σ(S) band along the path (m/N)")],
        vec![t(format!("{lo} – {hi}"))],
        vec![
            sci(at!(c, sensitivity.inf_sigma_min_s)),
            t(" – "),
            sci(at!(c, sensitivity.sup_sigma_max_s)),
            t(" (certified: ≥ "),
            sci(at!(c, sensitivity.inf_sigma_min_s_lower_bound)),
            t(", ≤ "),
            sci(at!(c, sensitivity.sup_sigma_max_s_upper_bound)),
            t(")"),
        ],
        vec![t(format!(
            "inf σmin {}, sup σmax {} against the paper.",
            rel_pct(s.inf_sigma_min_s, lo),
            rel_pct(s.sup_sigma_max_s, hi)
        ))],
    ]
}

/// gaincert's force reduction at `h0` against H0 = 0 and how it is shown: quoted from the
/// certificate's validation section when it has the value, else computed from the runs.
fn our_force_reduction(cx: &Ctx, h0: f64) -> Option<(f64, Inline)> {
    let quoted = cert_run(cx.cert, h0).and_then(|i| {
        let val = at!(cx.c, validation).some()?;
        let red = at!(val, runs[i].force_reduction);
        Some(((*red.value)?, pct(red, 1)))
    });
    quoted.or_else(|| match (run_at(cx.val, 0.0), run_at(cx.val, h0)) {
        (Some(b0), Some(r)) => force_reduction(b0, r).map(|x| (x, t(format!("{:.1} %", 100.0 * x)))),
        _ => None,
    })
}

/// A published force reduction `red` at `h0`.
fn force_row(cx: &Ctx, h0: f64, red: f64) -> Row {
    let unstable = (sim_verdicts(cx.cert, cx.val).iter()).any(|r| same_h0(r.0, h0) && r.1 == RunVerdict::Unstable);
    let (cell, diff) = match our_force_reduction(cx, h0) {
        Some((x, shown)) => (
            vec![shown, t(" (simulated)")],
            format!(
                "{:+.1} percentage points.{}",
                100.0 * (x - red),
                if unstable {
                    " The simulated run is unstable (it loses contact): this is the time average of the force over its impacts, not a steady force."
                } else {
                    ""
                }
            ),
        ),
        None => (
            vec![t("not simulated")],
            "Needs simulation runs at H0 = 0 and at this H0 (validation not run or incomplete).".to_string(),
        ),
    };
    vec![
        vec![t(format!("contact-force reduction, H0 = {} vs H0 = 0", h0_text(h0)))],
        vec![t(format!("about {:.0} %", 100.0 * red))],
        cell,
        vec![t(diff)],
    ]
}

/// A published outcome `paper_v` at `h0`.
fn outcome_row(cx: &Ctx, h0: f64, paper_v: RunVerdict) -> Row {
    let cert = cx.cert;
    let idx = cert.h0.requested.iter().position(|r| same_h0(r.h0_m_per_n, h0));
    let certified = idx
        .map(|i| cert.h0.requested[i].certified)
        .unwrap_or(h0 < cert.h0.max_certified);
    let mut ours = vec![t("eq. (19): ")];
    ours.push(match idx {
        Some(i) => yes_no(
            at!(cx.c, h0.requested[i].certified),
            "certified",
            "not certified",
            GOOD_IF_TRUE,
        ),
        None => t(if certified { "certified" } else { "not certified" }),
    });
    ours.push(t("; simulation: "));
    ours.extend(sim_cell(cx, h0).unwrap_or_else(|| vec![t("not run")]));
    let mut diff = vec![
        match (certified, paper_v) {
            (true, RunVerdict::Stable) => "Certificate vs experiment: consistent (certified, stable).",
            (true, RunVerdict::Unstable) => {
                "Certificate vs experiment: CONTRADICTED (certified, yet unstable on the arm)."
            }
            (false, RunVerdict::Stable) => {
                "Certificate vs experiment: conservative (not certified, yet stable: eq. 19 is sufficient only)."
            }
            (false, RunVerdict::Unstable) => "Certificate vs experiment: consistent (not certified, unstable).",
            (_, RunVerdict::Inconclusive) => "Certificate vs experiment: no published conclusion.",
        }
        .to_string(),
    ];
    match sim_verdict_at(cert, cx.val, h0) {
        Some(v) if v == paper_v => diff.push("Simulation vs experiment: agree.".to_string()),
        Some(v) => diff.push(format!(
            "Simulation vs experiment: differ ({} in the model, {} on the arm).",
            verdict_word(v),
            verdict_word(paper_v)
        )),
        None => {}
    }
    vec![
        vec![t(format!("outcome at H0 = {} m/N", h0_text(h0)))],
        vec![verdict_badge(paper_v)],
        ours,
        vec![t(diff.join(" "))],
    ]
}

/// The notes under the table: why each comparison may differ, and where model and experiment do.
fn notes(cx: &Ctx, p: &PaperComparison) -> Vec<Vec<Inline>> {
    let mut notes: Vec<Vec<Inline>> = [
        ("σ band: ", &p.sigma_note),
        ("Force reductions: ", &p.force_note),
        ("Outcomes: ", &p.outcome_note),
    ]
    .into_iter()
    .filter_map(|(label, note)| Some(vec![b(label), t(note.clone()?)]))
    .collect();
    let verdicts = sim_verdicts(cx.cert, cx.val);
    let model_vs_paper: Vec<String> = (p.outcomes.iter())
        .filter_map(|&(h0, pv)| {
            let v = verdicts.iter().find(|r| same_h0(r.0, h0))?.1;
            (v != pv).then(|| {
                format!(
                    "H0 = {} ({} simulated, {} published)",
                    h0_text(h0),
                    verdict_word(v),
                    verdict_word(pv)
                )
            })
        })
        .collect();
    if !model_vs_paper.is_empty() {
        let mut n = vec![
            b("Where the model and the experiment differ: "),
            t(format!(
                "{}. The simulation uses the study's model and the paper's controller as written; nothing is tuned to the published outcomes. ",
                model_vs_paper.join("; ")
            )),
        ];
        if let Some(bd) = boundary(cx) {
            n.extend(bd.simulation_inlines("In the model, simulation"));
            n.extend(bd.spectral_inlines("The spectral radius"));
        }
        notes.push(n);
    }
    notes
}

//! The simulated runs and the stability boundary as the report sees them: from the
//! certificate's `validation` section (quoted) or from the supplied [`ValidationData`].

use super::quote::{At, at, sci, verdict};
use super::{Ctx, Inline, Tone, ValidationData, t};
use crate::report::plots::colour;
use crate::sim::monodromy::{Bracket, StabilityBoundary};
use crate::sim::{RunVerdict, SimRun, VerdictReason};
use crate::validation::certificate::Certificate;

/// Compact H0 text: the value as written in the study (shortest round-trip form), or 4
/// significant digits for computed values such as the largest certified H0.
pub(super) fn h0_text(h: f64) -> String {
    let s = format!("{h}");
    if s.len() <= 8 { s } else { format!("{h:.3e}") }
}

/// Whether two H0 values are the same (to 1e-12 relative).
pub(super) fn same_h0(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
}

/// Index of the certificate's validation run at `h0`.
pub(super) fn cert_run(cert: &Certificate, h0: f64) -> Option<usize> {
    cert.validation
        .as_ref()?
        .runs
        .iter()
        .position(|r| same_h0(r.h0_m_per_n, h0))
}

/// The verdict as a word (the certificate's serialised form).
pub(super) fn verdict_word(v: RunVerdict) -> &'static str {
    match v {
        RunVerdict::Stable => "stable",
        RunVerdict::Unstable => "unstable",
        RunVerdict::Inconclusive => "inconclusive",
    }
}

/// The tone of a verdict.
pub(super) fn verdict_tone(v: RunVerdict) -> Tone {
    match v {
        RunVerdict::Stable => Tone::Good,
        RunVerdict::Unstable => Tone::Bad,
        RunVerdict::Inconclusive => Tone::Warn,
    }
}

/// The colour of a verdict in the figures.
pub(super) fn verdict_rgb(v: RunVerdict) -> plotters::style::RGBColor {
    match v {
        RunVerdict::Stable => colour::GOOD,
        RunVerdict::Unstable => colour::BAD,
        RunVerdict::Inconclusive => colour::AMBER,
    }
}

/// A verdict not quoted from the certificate, as a badge.
pub(super) fn verdict_badge(v: RunVerdict) -> Inline {
    Inline::Badge(verdict_tone(v), verdict_word(v).into())
}

/// Why the classifier decided, in words.
pub(super) fn reason_text(r: VerdictReason) -> &'static str {
    use VerdictReason as R;
    match r {
        R::SteadyContact => "steady contact",
        R::DecayingOscillation => "decaying oscillation",
        R::ContactLoss => "contact loss",
        R::GrowingOscillation => "growing oscillation",
        R::Divergent => "divergent",
        R::NoContact => "no contact",
        R::NoSteadyWindow => "no steady window",
    }
}

/// The run with H0 equal to `h0`.
pub(super) fn run_at(v: Option<&ValidationData>, h0: f64) -> Option<&SimRun> {
    v?.runs.iter().find(|r| same_h0(r.h0_m_per_n, h0))
}

/// The supplied runs in increasing H0.
pub(super) fn sorted_runs(v: &ValidationData) -> Vec<&SimRun> {
    let mut runs: Vec<&SimRun> = v.runs.iter().collect();
    runs.sort_by(|a, b| a.h0_m_per_n.total_cmp(&b.h0_m_per_n));
    runs
}

/// Colour index of an H0: its position in the study's list (proposed first), then the other
/// simulated H0 values in increasing order.
pub(super) fn h0_index(cert: &Certificate, val: Option<&ValidationData>, h0: f64) -> usize {
    if let Some(i) = cert.h0.requested.iter().position(|r| same_h0(r.h0_m_per_n, h0)) {
        return i;
    }
    let mut extra: Vec<f64> = val
        .map(|v| v.runs.iter().map(|r| r.h0_m_per_n).collect())
        .unwrap_or_default();
    extra.retain(|h| !cert.h0.requested.iter().any(|r| same_h0(r.h0_m_per_n, *h)));
    extra.sort_by(f64::total_cmp);
    cert.h0.requested.len() + extra.iter().position(|h| same_h0(*h, h0)).unwrap_or(0)
}

/// A simulated verdict: H0, verdict, and its index in the certificate's validation runs.
pub(super) type SimVerdict = (f64, RunVerdict, Option<usize>);

/// Simulated verdicts from the certificate's section and the supplied runs, in increasing H0.
pub(super) fn sim_verdicts(cert: &Certificate, val: Option<&ValidationData>) -> Vec<SimVerdict> {
    let mut out: Vec<SimVerdict> = cert
        .validation
        .iter()
        .flat_map(|v| {
            v.runs
                .iter()
                .enumerate()
                .map(|(i, r)| (r.h0_m_per_n, r.verdict, Some(i)))
        })
        .collect();
    for r in val.map(|v| v.runs.as_slice()).unwrap_or_default() {
        if !out.iter().any(|o| same_h0(o.0, r.h0_m_per_n)) {
            out.push((r.h0_m_per_n, r.verdict(), None));
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// The simulated verdict at `h0`, if it was simulated.
pub(super) fn sim_verdict_at(cert: &Certificate, val: Option<&ValidationData>, h0: f64) -> Option<RunVerdict> {
    sim_verdicts(cert, val)
        .into_iter()
        .find(|r| same_h0(r.0, h0))
        .map(|r| r.1)
}

/// H0 values the certificate's criterion certifies ([`Certificate::certifies`]) that simulated
/// unstable.
pub(super) fn counterexample_h0(cert: &Certificate, val: Option<&ValidationData>) -> Vec<f64> {
    sim_verdicts(cert, val)
        .into_iter()
        .filter(|r| cert.certifies(r.0) && r.1 == RunVerdict::Unstable)
        .map(|r| r.0)
        .collect()
}

/// The verdict of the certificate's validation run `k`, quoted.
fn quoted_verdict(cx: &Ctx, k: usize) -> Option<Inline> {
    let val = at!(cx.c, validation).some()?;
    Some(verdict(at!(val, runs[k].verdict)))
}

/// A simulated verdict as a quoted badge when it is the certificate's, else a plain one.
pub(super) fn verdict_inline(cx: &Ctx, (_, v, ci): SimVerdict) -> Inline {
    ci.and_then(|k| quoted_verdict(cx, k))
        .unwrap_or_else(|| verdict_badge(v))
}

/// The simulation verdict at `h0`: quoted from the certificate's validation section when it has
/// the run, else from the supplied runs.
pub(super) fn sim_cell(cx: &Ctx, h0: f64) -> Option<Vec<Inline>> {
    if let Some(i) = cert_run(cx.cert, h0) {
        return quoted_verdict(cx, i).map(|v| vec![v]);
    }
    let r = run_at(cx.val, h0)?;
    Some(vec![verdict_badge(r.verdict())])
}

/// The stability boundary: the supplied one, else the certificate's (then also quoted).
pub(super) struct Boundary<'a> {
    /// The boundary.
    pub value: &'a StabilityBoundary,
    /// Its place in the certificate, when it is the certificate's.
    pub quoted: Option<At<'a, StabilityBoundary>>,
}

/// The boundary, supplied or the certificate's.
pub(super) fn boundary<'a>(cx: &Ctx<'a>) -> Option<Boundary<'a>> {
    if let Some(value) = cx.val.and_then(|v| v.boundary.as_ref()) {
        return Some(Boundary { value, quoted: None });
    }
    let quoted = at!(at!(cx.c, validation).some()?, boundary).some()?;
    Some(Boundary {
        value: quoted.value,
        quoted: Some(quoted),
    })
}

impl Boundary<'_> {
    /// The simulation bracket as text, introduced by `what`.
    pub fn simulation_inlines(&self, what: &str) -> Vec<Inline> {
        let q = self.quoted.as_ref().map(|q| at!(q, simulation));
        bracket_inlines(what, &self.value.simulation, q.as_ref())
    }

    /// The spectral bracket as text, introduced by `what`.
    pub fn spectral_inlines(&self, what: &str) -> Vec<Inline> {
        let q = self.quoted.as_ref().map(|q| at!(q, spectral));
        bracket_inlines(what, &self.value.spectral, q.as_ref())
    }
}

/// A bracket as text, with numbers quoted from the certificate when it is the certificate's.
fn bracket_inlines(what: &str, b: &Bracket, quoted: Option<&At<Bracket>>) -> Vec<Inline> {
    let stable = |v: f64| match quoted {
        Some(q) => sci(at!(q, stable_h0_m_per_n)),
        None => t(format!("{v:.3e}")),
    };
    let unstable = |v: f64| match quoted {
        Some(q) => sci(at!(q, unstable_h0_m_per_n)),
        None => t(format!("{v:.3e}")),
    };
    match (b.stable_h0_m_per_n, b.unstable_h0_m_per_n) {
        (Some(s), Some(u)) => vec![
            t(format!("{what} puts the boundary between ")),
            stable(s),
            t(" and "),
            unstable(u),
            t(" m/N. "),
        ],
        (None, Some(_)) => vec![t(format!("{what} finds H0 = 0 already unstable. "))],
        (Some(s), None) => vec![t(format!("{what} finds no instability up to ")), stable(s), t(" m/N. ")],
        (None, None) => vec![t(format!("{what} gives no bracket. "))],
    }
}

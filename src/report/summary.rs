//! The readable summary `certify` prints.

use crate::sim::RunVerdict;
use crate::sim::monodromy::{Bracket, StabilityBoundary};
use crate::study::{Reference, ReferenceOutcome};
use crate::validation::RunRole;
use crate::validation::certificate::Certificate;
use crate::validation::closed_loop::H0Sweep;
use std::fmt::Write;

/// Formats a certificate for a terminal.
pub fn certificate_text(c: &Certificate) -> String {
    let mut s = String::new();
    let s_ = &c.sensitivity;
    let _ = writeln!(
        s,
        "gaincert {} — study `{}` (robot `{}`, task {})",
        c.tool_version, c.study, c.robot.name, c.task_space
    );
    let _ = writeln!(s, "inputs sha256 {}", c.inputs_sha256);
    for f in c.inputs.iter().filter(|f| f.path.starts_with("--set ")) {
        let _ = writeln!(s, "  with {}", f.path);
    }
    let _ = writeln!(
        s,
        "trajectory: {} over [{:.4}, {:.4}] s",
        c.trajectory.scheme, c.trajectory.t_start_s, c.trajectory.t_end_s
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "{}", c.verdict.message);
    let _ = writeln!(s, "criterion: {}", c.verdict.criterion.name());
    if let Some(sd) = &c.sampled {
        sampled_text(&mut s, sd);
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "S = J Kp⁻¹ Jᵀ along the trajectory (eq. 14), m/N:");
    let _ = writeln!(
        s,
        "  inf σmin(S)  sample {:.6e}   certified lower bound {:.6e}   (gap {:.3} %, {} samples{})",
        s_.inf_sigma_min_s,
        s_.inf_sigma_min_s_lower_bound,
        100.0 * s_.gap_relative,
        c.refinement.samples,
        if c.refinement.converged {
            ""
        } else {
            ", tolerance NOT reached within the sample budget"
        }
    );
    let q: Vec<String> = s_.argmin.q.iter().map(|(k, v)| format!("{k} = {v:.5}")).collect();
    let _ = writeln!(s, "    at t = {:.5} s, q = [{}]", s_.argmin.t, q.join(", "));
    let _ = writeln!(
        s,
        "  sup σmax(S)  sample {:.6e}   certified upper bound {:.6e}",
        s_.sup_sigma_max_s, s_.sup_sigma_max_s_upper_bound
    );
    let _ = writeln!(
        s,
        "  sup σmax(V), V = S⁻¹ = J⁻ᵀ Kp J⁻¹ (eq. 18): {:.6e} N/m{}",
        c.v.sup_sigma_max_v,
        c.v.sup_sigma_max_v_upper_bound
            .map(|u| format!(" (certified ≤ {u:.6e})"))
            .unwrap_or_default()
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "Largest certified H0 (m/N):");
    let _ = writeln!(
        s,
        "  eq. (19), H0 < inf σmin(S):                       {:.6e}",
        c.h0.max_certified
    );
    let _ = writeln!(
        s,
        "  structured (gaincert), H0·sup‖S⁻¹n‖ < 1:          {:.6e}",
        c.h0.max_certified_structured
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "  {:>12}  {:>8}  {:>10}  {:>13}  {:>10}  {:>13}  {:>11}",
        "H0 m/N", "role", "eq. 19", "margin m/N", "structured", "margin m/N", "radius rad"
    );
    for r in &c.h0.requested {
        let yn = |b: bool| if b { "certified" } else { "NOT" };
        let _ = writeln!(
            s,
            "  {:>12}  {:>8}  {:>10}  {:>13.4e}  {:>10}  {:>13.4e}  {:>11.4e}",
            r.h0_m_per_n,
            r.role,
            yn(r.certified),
            r.margin_m_per_n,
            yn(r.certified_structured),
            r.margin_structured_m_per_n,
            r.radius_rad
        );
    }
    let g = &c.singularity;
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Singular-region margins: min σmin(J) {:.4e} m/rad (certified ≥ {:.4e}) at t = {:.4} s; min manipulability {:.4e} at t = {:.4} s",
        g.min_sigma_min_j,
        g.min_sigma_min_j_lower_bound,
        g.min_sigma_min_j_at.t,
        g.min_manipulability,
        g.min_manipulability_at.t
    );
    let _ = writeln!(
        s,
        "  guaranteed joint-space distance to a singularity ≥ {:.4e} rad{}",
        g.margin_rad,
        if g.near_singular {
            format!("  WARNING: below the {} rad threshold", g.threshold_rad)
        } else {
            String::new()
        }
    );
    if let Some(v) = &c.validation {
        validation_text(&mut s, v);
    }
    s
}

/// The validation section's lines: one row per run, the boundary, and the outcome.
fn validation_text(s: &mut String, v: &crate::validation::closed_loop::Validation) {
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Closed-loop validation (rigid-body dynamics, sampled controller of eq. 8, spring wall, RK4):"
    );
    let sampled = v.runs.iter().any(|r| r.sampled_certified.is_some());
    let _ = writeln!(
        s,
        "  {:>12}  {:>21}  {:>9}  {}{:>12}  {:>10}  {:>13}  explanation",
        "H0 m/N",
        "role",
        "eq. 19",
        if sampled {
            format!("{:>9}  ", "sampled")
        } else {
            String::new()
        },
        "mean f_n N",
        "reduction",
        "verdict"
    );
    let word = |c: bool| if c { "certified" } else { "NOT" };
    for r in &v.runs {
        let _ = writeln!(
            s,
            "  {:>12.6e}  {:>21}  {:>9}  {}{:>12}  {:>10}  {:>13}  {}",
            r.h0_m_per_n,
            r.role,
            word(r.certified),
            r.sampled_certified
                .map_or(String::new(), |c| format!("{:>9}  ", word(c))),
            r.metrics
                .mean_steady_normal_force_n
                .map(|f| format!("{f:.2}"))
                .unwrap_or_else(|| "—".into()),
            r.force_reduction
                .map(|f| format!("{:.1} %", 100.0 * f))
                .unwrap_or_else(|| "—".into()),
            format!("{:?}", r.verdict).to_lowercase(),
            r.explanation
        );
    }
    if let Some(b) = &v.boundary {
        boundary_lines(s, b);
    } else if let Some(e) = &v.boundary_error {
        let _ = writeln!(s, "  stability boundary not computed: {e}");
    }
    validation_outcome(s, v);
}

/// Whether the criterion's certified H0 simulated stable, and eq. (19)'s refutations when it
/// is not the criterion.
fn validation_outcome(s: &mut String, v: &crate::validation::closed_loop::Validation) {
    use crate::validation::sampled::Criterion;
    let by = match v.criterion {
        Criterion::Eq19 => "eq. (19)",
        Criterion::Sampled => "the sampled-data certificate",
        Criterion::Both => "eq. (19) and the sampled-data certificate",
    };
    if v.consistent {
        let _ = writeln!(s, "  every H0 certified by {by} simulated stable");
    } else if v.criterion == Criterion::Eq19 {
        let _ = writeln!(
            s,
            "  COUNTEREXAMPLE: certified H0 {:?} m/N simulated UNSTABLE — the continuous-time sufficient condition does not hold for this sampled implementation",
            v.counterexamples_m_per_n
        );
    } else {
        let _ = writeln!(
            s,
            "  COUNTEREXAMPLE: H0 {:?} m/N, certified by {by}, simulated UNSTABLE — outside the certificate's scope (local, frozen-time; see the region checks)",
            v.counterexamples_m_per_n
        );
    }
    if v.criterion != Criterion::Eq19 && !v.eq19_counterexamples_m_per_n.is_empty() {
        let _ = writeln!(
            s,
            "  eq. (19), not the gate here, certifies H0 {:?} m/N, which simulated UNSTABLE: the continuous-time condition does not cover the sampled loop",
            v.eq19_counterexamples_m_per_n
        );
    }
}

fn bracket_estimate(br: &Bracket) -> String {
    br.estimate_m_per_n()
        .map(|e| format!("{e:.4e} m/N"))
        .unwrap_or_else(|| "not bracketed".into())
}

fn boundary_lines(s: &mut String, b: &StabilityBoundary) {
    let _ = writeln!(
        s,
        "  actual stability boundary in H0: simulation bisection {}, spectral radius of the sampled map {}",
        bracket_estimate(&b.simulation),
        bracket_estimate(&b.spectral)
    );
    let r = |x: Option<f64>| x.map(|x| format!("{x:.3}")).unwrap_or_else(|| "—".into());
    let _ = writeln!(
        s,
        "  conservatism (certified H0 / boundary H0): {} (simulation), {} (spectral)",
        r(b.conservatism_simulation),
        r(b.conservatism_spectral)
    );
}

fn verdict_word(v: RunVerdict) -> String {
    format!("{v:?}").to_lowercase()
}

fn reference_word(o: ReferenceOutcome) -> &'static str {
    match o {
        ReferenceOutcome::Stable => "stable",
        ReferenceOutcome::Unstable => "unstable",
    }
}

/// Whether a simulated verdict agrees with a reference outcome (`None`: inconclusive run).
fn agrees(v: RunVerdict, o: ReferenceOutcome) -> Option<bool> {
    match v {
        RunVerdict::Stable => Some(o == ReferenceOutcome::Stable),
        RunVerdict::Unstable => Some(o == ReferenceOutcome::Unstable),
        RunVerdict::Inconclusive => None,
    }
}

/// The table of a multi-H0 `simulate`: one row per requested H0 (mean steady normal force,
/// reduction against H0 = 0, verdict) beside the study's reference outcomes, then the
/// stability boundary. `markdown` gives a GitHub-flavoured Markdown table (README use).
pub fn sweep_table(sweep: &H0Sweep, reference: Option<&Reference>, markdown: bool) -> String {
    let mut s = String::new();
    let f = |v: Option<f64>, d: usize| v.map(|x| format!("{x:.d$}")).unwrap_or_else(|| "—".into());
    let word = |c: bool| if c { "certified" } else { "not certified" }.to_string();
    let sampled = sweep.runs.iter().any(|r| r.sampled_certified.is_some());
    let rows: Vec<Vec<String>> = sweep
        .runs
        .iter()
        .filter(|r| r.role != RunRole::Baseline)
        .map(|r| {
            let rf = reference.and_then(|x| x.run_for(r.h0_m_per_n));
            let mut row = vec![
                format!("{}", r.h0_m_per_n),
                word(r.certified),
                f(r.metrics.mean_steady_normal_force_n, 2),
                r.force_reduction
                    .map(|x| format!("{:.1} %", 100.0 * x))
                    .unwrap_or_else(|| "—".into()),
                verdict_word(r.verdict),
                rf.map(|x| match x.force_reduction_percent {
                    Some(p) => format!("{} (≈{p} %)", reference_word(x.outcome)),
                    None => reference_word(x.outcome).to_string(),
                })
                .unwrap_or_else(|| "—".into()),
                match rf.and_then(|x| agrees(r.verdict, x.outcome)) {
                    Some(true) => "yes".into(),
                    Some(false) => "**differs**".into(),
                    None => "—".into(),
                },
            ];
            if sampled {
                row.insert(2, r.sampled_certified.map_or("—".into(), word));
            }
            row
        })
        .collect();
    let mut head = vec![
        "H0 (m/N)",
        "eq. 19",
        "mean steady f_n (N)",
        "reduction vs H0 = 0",
        "gaincert verdict",
        "reference",
        "agrees",
    ];
    if sampled {
        head.insert(2, "sampled");
    }
    let sampled_max = sweep
        .max_sampled_certified_h0_m_per_n
        .map_or(String::new(), |h| format!("; largest sampled-certified H0 {h:.4e} m/N"));
    if markdown {
        let _ = writeln!(s, "| {} |", head.join(" | "));
        let _ = writeln!(s, "|{}", "---|".repeat(head.len()));
        for r in &rows {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        if let Some(b) = &sweep.boundary {
            let _ = writeln!(s);
            let r = |x: Option<f64>| x.map(|x| format!("{x:.3}")).unwrap_or_else(|| "—".into());
            let _ = writeln!(
                s,
                "Stability boundary in H0: {} (bisection on simulation verdicts), {} (spectral radius of the sampled map); largest certified H0 {:.4e} m/N, conservatism (certified / boundary) {} / {}{sampled_max}.",
                bracket_estimate(&b.simulation),
                bracket_estimate(&b.spectral),
                sweep.max_certified_h0_m_per_n,
                r(b.conservatism_simulation),
                r(b.conservatism_spectral)
            );
        }
    } else {
        // Right-aligned columns, the last ("agrees") left as it is.
        let mut widths = vec![10, 13, 19, 19, 16, 22, 0];
        if sampled {
            widths.insert(2, 13);
        }
        let line = |cells: Vec<&str>| {
            let mut l = String::new();
            for (c, &w) in cells.iter().zip(&widths) {
                let _ = write!(l, "  {c:>w$}");
            }
            l
        };
        let _ = writeln!(s, "{}", line(head.clone()));
        for r in &rows {
            let _ = writeln!(s, "{}", line(r.iter().map(|c| c.trim_matches('*')).collect()));
        }
        if !sampled_max.is_empty() {
            let _ = writeln!(s, "  {}", sampled_max.trim_start_matches("; "));
        }
        if let Some(b) = &sweep.boundary {
            boundary_lines(&mut s, b);
        }
    }
    if let Some(e) = &sweep.boundary_error {
        let _ = writeln!(s, "stability boundary not computed: {e}");
    }
    if let Some(x) = reference {
        let _ = writeln!(s);
        let _ = writeln!(s, "Reference: {}", x.source);
    }
    s
}

/// V/c at the two ends of the stiffness range (one value without a range), each with whether
/// the state is inside the certified region.
fn region_words(ratio: [Option<f64>; 2], range_n_per_m: [f64; 2]) -> String {
    let one = |r: Option<f64>| match r {
        Some(r) if r <= 1.0 => format!("{r:.3e} (inside the certified region)"),
        Some(r) => format!("{r:.3e} (outside the certified region: not covered)"),
        None => "not computed (no steady sliding state)".to_owned(),
    };
    if range_n_per_m[0] == range_n_per_m[1] {
        one(ratio[0])
    } else {
        format!(
            "{} at k_e = {} N/m, {} at {} N/m",
            one(ratio[0]),
            range_n_per_m[0],
            one(ratio[1]),
            range_n_per_m[1]
        )
    }
}

/// The sampled-data certificate's lines.
fn sampled_text(s: &mut String, sd: &crate::validation::sampled::SampledSection) {
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "sampled loop (one-period maps along the commanded contact, {} path points × {} stiffness nodes{}):",
        sd.grid.as_ref().map_or(0, |g| g.freeze_times_s.len()),
        sd.grid.as_ref().map_or(0, |g| g.stiffnesses_n_per_m.len()),
        match sd.grid.as_ref().map_or(1, |g| g.friction_coefficients.len()) {
            1 => String::new(),
            n => format!(" × {n} friction nodes"),
        }
    );
    for v in &sd.requested {
        let _ = writeln!(
            s,
            "  H0 = {:<10} max ρ {:.4}   {}",
            v.h0_m_per_n,
            v.max_spectral_radius,
            if v.certified {
                format!("certified (γ = {:.4})", v.gamma.unwrap_or(f64::NAN))
            } else {
                format!(
                    "not certified: {}",
                    v.reason.as_ref().map_or(String::new(), |r| r.describe())
                )
            }
        );
    }
    if let Some(m) = &sd.max_certified {
        match (m.certified_h0_m_per_n, &m.at_certified) {
            (Some(h), Some(a)) => {
                let _ = writeln!(
                    s,
                    "  largest sampled-certified H0 {h:.4e} m/N (γ = {:.4}, {} refinements, {} midpoint checks, region V ≤ {:.3e})",
                    a.gamma, a.refinements, a.midpoint_checks, a.region_level
                );
            }
            _ => {
                let _ = writeln!(s, "  no H0 is certified for the sampled loop");
            }
        }
    }
    let push = format!(
        "the sliding start (pushed {:.0} % of its compression)",
        100.0 * crate::settings::SLIDING_START_PUSH_FRACTION
    );
    for (what, check) in [
        ("the impact run after its transient", &sd.post_impact),
        (push.as_str(), &sd.sliding_start),
    ] {
        if let Some(c) = check {
            let _ = writeln!(
                s,
                "    at t = {:.4} s, {what}: V/c {}",
                c.at_s,
                region_words(c.region_ratio, sd.stiffness_range_n_per_m)
            );
        }
    }
    if let Some(b) = sd.predicted_boundary {
        let _ = writeln!(
            s,
            "  frozen-time predicted boundary (prediction, not a certificate): H0 in [{}, {}] m/N",
            b.stable_h0_m_per_n.map_or("-".into(), |h| format!("{h:.4e}")),
            b.unstable_h0_m_per_n.map_or("-".into(), |h| format!("{h:.4e}"))
        );
    }
    if let Some(n) = &sd.note {
        let _ = writeln!(s, "  {n}");
    }
    let _ = writeln!(s, "  ({:.2} s)", sd.time_s);
}

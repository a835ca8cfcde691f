//! The report's "Evidence" section: figures 1–6 (data and captions), table 7 and, when the
//! study has a `sweep` section, figure 8.

use super::quote::{at, sci};
use super::runs::{h0_index, h0_text, reason_text, run_at, sorted_runs, verdict_rgb, verdict_word};
use super::{Block, Ctx, FigureDoc, Inline, ReportError, Tone, b, t};
use crate::analysis::certify::{PathCertificate, Protected, Sample, sample_radius_rad, samples_at};
use crate::report::plots::chart::SweepChart;
use crate::report::plots::{
    self, ForcePanel, ForcePlot, Level, MapPlot, MarginPlot, PathPlot, Plot, SigmaPlot, Trace, WallLine, colour,
};
use crate::report::workspace::{MapKind, WorkspaceMap, workspace_map};
use crate::sim::{Environment, SimRun};
use crate::study::Scenario;
use crate::sweep::SweepResult;

/// Cells along each axis of the workspace map (figure 5).
pub const MAP_CELLS: usize = 220;

/// The blocks and figures of the evidence section, in order.
pub(super) struct Evidence {
    /// Blocks.
    pub blocks: Vec<Block>,
    /// Figures (the blocks refer to them by index).
    pub figures: Vec<FigureDoc>,
}

impl Evidence {
    /// The heading of figure or table `n`.
    fn heading(&mut self, id: &str, n: usize, title: &str) {
        self.blocks
            .push(Block::Heading(3, format!("{id}-{n}"), format!("{n}. {title}")));
    }

    /// Adds a figure to the document, shown here.
    fn figure(&mut self, f: FigureDoc) {
        self.figures.push(f);
        self.blocks.push(Block::Figure(self.figures.len() - 1));
    }
}

/// The evidence section.
pub(super) fn evidence_section(cx: &Ctx) -> Result<Evidence, ReportError> {
    let mut e = Evidence {
        blocks: vec![Block::Heading(2, "evidence".into(), "Evidence".into())],
        figures: Vec::new(),
    };
    let fig1 = path_figure(cx)?;
    e.heading("fig", 1, "End-point path and the wall");
    e.figure(fig1);
    let fig2 = sigma_figure(cx)?;
    e.heading("fig", 2, "σmin(S) and σmax(S) along the path");
    e.figure(fig2);
    e.heading("fig", 3, "Normal contact force for each H0");
    match force_figure(cx)? {
        Some(f) => e.figure(f),
        None => e.blocks.push(Block::Callout(
            Tone::Warn,
            vec![vec![
                b("Validation not run. "),
                t("No closed-loop simulation was supplied to this report, so there is no contact-force record. The certificate does not depend on simulation."),
            ]],
        )),
    }
    let fig4 = super::stability::stability_figure(cx)?;
    e.heading("fig", 4, "The stability picture in H0");
    e.figure(fig4);
    let fig5 = map_figure(cx)?;
    e.heading("fig", 5, "Workspace map of σmin(S)");
    e.figure(fig5);
    let fig6 = margin_figure(cx)?;
    e.heading(
        "fig",
        6,
        "Certificate margin and joint-space radius along the trajectory",
    );
    e.figure(fig6);
    e.heading("table", 7, "The paper's figures beside gaincert's");
    match cx.input.paper {
        Some(p) => e.blocks.extend(super::paper::paper_table(cx, p)),
        None => e.blocks.push(Block::Para(vec![t(
            "No published figures are on record for this study: nothing to compare.",
        )])),
    }
    if let Some(sweep) = cx.val.and_then(|v| v.sweep.as_ref()) {
        e.heading("fig", 8, "Stability chart of the study's sweep");
        e.figure(chart_figure(cx, sweep)?);
    }
    Ok(e)
}

/// Figure 8: the stability chart of the study's `sweep` section (as `gaincert sweep` draws it).
fn chart_figure(cx: &Ctx, s: &SweepResult) -> Result<FigureDoc, ReportError> {
    let axes: Vec<String> = (s.grid.axes.iter())
        .map(|a| {
            let (lo, hi) = (a.values[0], a.values[a.values.len() - 1]);
            let spacing = if a.log { ", log-spaced" } else { "" };
            format!(
                "{} from {lo} to {hi} ({} values{spacing})",
                a.parameter.label(),
                a.values.len()
            )
        })
        .collect();
    let c = &s.counts;
    let caption = vec![t(format!(
        "The study's `sweep` section: {} ({} cells). Each cell is a closed-loop run from the commanded start at the cell's values, every other parameter at the study's own: {} stable, {} unstable, {} inconclusive. The spectral radius ρ of the sampled loop's one-period map at a frozen sliding state is below 1 in {} cells; eq. (19) certifies {} cells. The legend names the lines and the study's point; `gaincert sweep` with the same study writes the cells as sweep.csv and sweep.json.",
        axes.join(" × "),
        s.cells.len(),
        c.stable,
        c.unstable,
        c.inconclusive,
        c.spectral_radius_below_one,
        c.eq19_certified
    ))];
    figure(cx, (8, "sweep", "Stability chart"), caption, &SweepChart { result: s })
}

/// Renders figure `number` (file stem `fig<number>-<name>`).
pub(super) fn figure<P: Plot>(
    cx: &Ctx,
    (number, name, title): (usize, &str, &str),
    caption: Vec<Inline>,
    plot: &P,
) -> Result<FigureDoc, ReportError> {
    let stem = format!("fig{number}-{name}");
    let r = plots::render(plot, cx.tmp_dir, &stem).map_err(|message| ReportError::Plot {
        figure: number,
        message,
    })?;
    Ok(FigureDoc {
        number,
        id: format!("fig-{number}"),
        stem,
        title: title.to_string(),
        caption,
        svg: r.svg,
        png: r.png,
    })
}

const AXIS: [&str; 3] = ["x", "y", "z"];

/// Figure 1: the commanded and the simulated tip paths and the wall.
fn path_figure(cx: &Ctx) -> Result<FigureDoc, ReportError> {
    let (ah, av) = path_axes(cx);
    let pick = |p: &[f64]| (p[ah], p[av]);
    let path = cx.input.path;
    let actual = cx.val.map_or_else(Vec::new, |v| {
        sorted_runs(v)
            .into_iter()
            .map(|r| Trace {
                label: format!("actual, H0 = {} m/N", h0_text(r.h0_m_per_n)),
                colour: colour::h0(h0_index(cx.cert, cx.val, r.h0_m_per_n)),
                points: r.series.tip_world_m.chunks_exact(3).map(pick).collect(),
            })
            .collect()
    });
    let plot = PathPlot {
        h_label: format!("world {} (m)", AXIS[ah]),
        v_label: format!("world {} (m)", AXIS[av]),
        commanded: path.samples.iter().map(|s| pick(&s.m.world_tip_m)).collect(),
        actual,
        wall: cx.env.as_ref().and_then(|e| wall_line(e, ah, av, path)),
        note: cx
            .val
            .is_none()
            .then(|| "validation not run: commanded path only".to_string()),
    };
    let mut caption = vec![t(format!(
        "The tip's commanded path in the world {}{} plane",
        AXIS[ah], AXIS[av]
    ))];
    caption.push(t(match &cx.env {
        Some(e) => format!(
            ", the wall (k_e = {} N/m, μ = {}; shaded: inside the wall, where the commanded path penetrates it and the contact force builds up)",
            e.stiffness_n_per_m, e.friction_coefficient
        ),
        None => " (the study gives no contact environment: no wall drawn)".to_string(),
    }));
    caption.push(t(if cx.val.is_some() {
        ", and the actual simulated paths, one per H0 (the paper's Fig. 3). Axes are not to the same scale."
    } else {
        ". Validation not run: no actual path. Axes are not to the same scale."
    }));
    figure(cx, (1, "path", "End-point path and the wall"), caption, &plot)
}

/// Plot axes for tip paths: (horizontal, vertical) world axes.
fn path_axes(cx: &Ctx) -> (usize, usize) {
    let ext = extents(cx.input.path);
    if cx.input.scenario.task() == crate::kinematics::TaskSpace::PlanarXy {
        // Horizontal: the axis along which the path extends most.
        return if ext[1] > ext[0] { (1, 0) } else { (0, 1) };
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|a, b| ext[*b].total_cmp(&ext[*a]));
    let h = order[0];
    let v = match &cx.env {
        Some(e) => {
            let n = [e.normal_world.x, e.normal_world.y, e.normal_world.z];
            (0..3)
                .filter(|&k| k != h)
                .max_by(|a, b| n[*a].abs().total_cmp(&n[*b].abs()))
                .unwrap_or(order[1])
        }
        None => order[1],
    };
    (h, v)
}

/// The extent of the tip path along each world axis (m).
fn extents(pc: &PathCertificate) -> [f64; 3] {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for s in &pc.samples {
        for k in 0..3 {
            lo[k] = lo[k].min(s.m.world_tip_m[k]);
            hi[k] = hi[k].max(s.m.world_tip_m[k]);
        }
    }
    [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]]
}

/// The wall as a line in the plot plane spanned by world axes h, v (the third coordinate at the
/// path's mean): the tip is inside where n·p < n·p0 + contact radius.
fn wall_line(env: &Environment, h: usize, v: usize, pc: &PathCertificate) -> Option<WallLine> {
    let n = [env.normal_world.x, env.normal_world.y, env.normal_world.z];
    let p0 = [env.point_world_m.x, env.point_world_m.y, env.point_world_m.z];
    let o = 3 - h - v;
    let mean_o = pc.samples.iter().map(|s| s.m.world_tip_m[o]).sum::<f64>() / pc.samples.len().max(1) as f64;
    let a = (n[h], n[v]);
    if a.0.hypot(a.1) < 1e-9 {
        return None;
    }
    let c = n[0] * p0[0] + n[1] * p0[1] + n[2] * p0[2] + env.contact_radius_m - n[o] * mean_o;
    let label = if n[o].abs() < 1e-12 && (a.0.abs() < 1e-12 || a.1.abs() < 1e-12) {
        let (k, s) = if a.0.abs() > a.1.abs() { (h, a.0) } else { (v, a.1) };
        format!("wall surface ({} = {} m)", AXIS[k], c / s)
    } else {
        "wall surface".to_string()
    };
    Some(WallLine { a, c, label })
}

/// σ(S) at the simulated configurations of a run (parallel, order kept).
pub fn actual_path_samples(scenario: &Scenario, run: &SimRun) -> Vec<Sample> {
    let chain = scenario.chain();
    if run.series.dof != chain.dof() {
        return Vec::new();
    }
    samples_at(chain, &scenario.problem(), &run.series.t_s, |k, q| {
        q.copy_from_slice(run.series.q_at(k))
    })
}

/// The actual path of figure 2: its label and σ(S) samples, supplied or evaluated along the run
/// of the proposed H0 (or the first run).
fn actual_sigma(cx: &Ctx) -> Option<(String, Vec<Sample>)> {
    let run = cx
        .val
        .and_then(|v| run_at(cx.val, cx.cert.h0.proposed).or(v.runs.first()));
    let label = |r: &SimRun| format!("H0 = {} m/N", h0_text(r.h0_m_per_n));
    match (cx.val.and_then(|v| v.actual_path.as_ref()), run) {
        (Some(pc), r) => Some((r.map(label).unwrap_or_else(|| "simulated".into()), pc.samples.clone())),
        (None, Some(r)) => Some((label(r), actual_path_samples(cx.input.scenario, r))),
        (None, None) => None,
    }
}

/// Figure 2: σmin(S) and σmax(S) along the commanded (and the actual) path, with the H0 levels.
fn sigma_figure(cx: &Ctx) -> Result<FigureDoc, ReportError> {
    let path = cx.input.path;
    let sigma = |s: &Sample| (s.t_s, s.m.sigma_min_s, s.m.sigma_max_s);
    let actual = actual_sigma(cx);
    let levels = (cx.cert.h0.requested.iter().enumerate())
        .map(|(i, r)| Level {
            value: r.h0_m_per_n,
            label: format!("H0 = {} m/N ({})", h0_text(r.h0_m_per_n), r.role),
            colour: colour::h0(i),
            strong: i == 0,
        })
        .collect();
    let (imin, smin) = path.argmin_sigma_min_s();
    let plot = SigmaPlot {
        commanded: path.samples.iter().map(sigma).collect(),
        actual: (actual.as_ref())
            .filter(|(_, s)| !s.is_empty())
            .map(|(l, s)| (l.clone(), s.iter().map(sigma).collect())),
        lower_bound: cx.cert.sensitivity.inf_sigma_min_s_lower_bound,
        upper_bound: cx.cert.sensitivity.sup_sigma_max_s_upper_bound,
        argmin: (path.samples[imin].t_s, smin),
        levels,
    };
    let c = &cx.c;
    let caption = vec![
        t(
            "The singular values of the Cartesian sensitivity S = J Kp⁻¹ Jᵀ (eq. 14) along the commanded path (the paper's Fig. 4), with the H0 levels: eq. (19) certifies an H0 when the σmin(S) curve stays above its level everywhere. Certified bounds over the whole trajectory: inf σmin(S) ≥ ",
        ),
        sci(at!(c, sensitivity.inf_sigma_min_s_lower_bound)),
        t(" m/N, sup σmax(S) ≤ "),
        sci(at!(c, sensitivity.sup_sigma_max_s_upper_bound)),
        t(" m/N. "),
        t(match &actual {
            Some((l, _)) => format!(
                "The cyan curves are σ(S) at the simulated configurations of the run with {l}: the contact deflects the arm from the commanded path."
            ),
            None => "Validation not run: no actual path.".into(),
        }),
    ];
    figure(cx, (2, "sigma", "σ(S) along the path"), caption, &plot)
}

/// Figure 3: the normal contact force of each run, when runs were supplied.
fn force_figure(cx: &Ctx) -> Result<Option<FigureDoc>, ReportError> {
    let Some(v) = cx.val.filter(|v| !v.runs.is_empty()) else {
        return Ok(None);
    };
    let runs = sorted_runs(v);
    let panels = runs.iter().map(|r| force_panel(cx, r)).collect();
    let o = &runs[0].options;
    let mut caption = vec![t(format!(
        "Normal contact force f_n at the controller samples (T = {} s, RK4 step {} s), one panel per H0, with the automatic verdict (the paper's Figs. 5–8). ",
        o.controller_period_s, o.integration_step_s
    ))];
    for r in &runs {
        caption.push(b(format!("H0 = {}: ", h0_text(r.h0_m_per_n))));
        caption.push(t(format!("{}. ", r.report.explanation)));
    }
    let plot = ForcePlot { panels };
    figure(cx, (3, "force", "Normal contact force for each H0"), caption, &plot).map(Some)
}

/// One run's panel of figure 3.
fn force_panel(cx: &Ctx, r: &SimRun) -> ForcePanel {
    let m = r.metrics();
    let mean = m
        .mean_steady_normal_force_n
        .map(|f| format!(", mean {f:.1} N"))
        .unwrap_or_default();
    ForcePanel {
        title: format!(
            "H0 = {} m/N: {} ({}{})",
            h0_text(r.h0_m_per_n),
            verdict_word(r.verdict()).to_uppercase(),
            reason_text(r.report.reason),
            mean
        ),
        title_colour: verdict_rgb(r.verdict()),
        colour: colour::h0(h0_index(cx.cert, cx.val, r.h0_m_per_n)),
        points: r
            .recorded()
            .t_s
            .iter()
            .copied()
            .zip(r.recorded().normal_force_n.iter().copied())
            .collect(),
        steady_s: m.steady_window_s,
        mean_n: m.mean_steady_normal_force_n,
    }
}

/// Figure 5: σmin(S) over the workspace (or a joint-space slice) at the proposed H0.
fn map_figure(cx: &Ctx) -> Result<FigureDoc, ReportError> {
    let proposed = cx.cert.h0.proposed;
    let map = workspace_map(cx.input.scenario, cx.input.path, MAP_CELLS);
    let wall = match (&map.kind, cx.env.as_ref()) {
        (MapKind::PlanarDisc { .. }, Some(e)) => wall_line(e, 0, 1, cx.input.path),
        _ => None,
    };
    let plot = MapPlot::new(&map, proposed, wall);
    figure(
        cx,
        (5, "workspace", "Workspace map of σmin(S)"),
        map_caption(&map, proposed),
        &plot,
    )
}

fn map_caption(map: &WorkspaceMap, h0: f64) -> Vec<Inline> {
    let frac = map.uncertified_fraction(h0);
    match &map.kind {
        MapKind::PlanarDisc {
            elbow,
            r_min_m,
            r_max_m,
            ..
        } => vec![t(format!(
            "σmin(S) over the reachable disc ({r_min_m:.3} m < r < {r_max_m:.3} m from joint 1), {n}×{n} grid, closed-form IK on the study's elbow branch ({}), with the commanded trajectory (white) and the wall. Washed out (pale red), bounded by the red contour: σmin(S) ≤ H0 = {} m/N, where eq. (19) cannot certify the proposed gain even at a single configuration ({:.1} % of the reachable cells). σmin(S) vanishes at the outstretched and folded boundaries, where J is singular.",
            elbow.name(),
            h0_text(h0),
            100.0 * frac,
            n = map.nx
        ))],
        MapKind::JointSlice { joints, fixed } => {
            let f: Vec<String> = fixed.iter().map(|(n, v)| format!("{n} = {v:.3}")).collect();
            vec![t(format!(
                "σmin(S) on a slice of joint space through the trajectory's argmin configuration: {} and {} varied (the two joints σmin(S) is most sensitive to there), the others held at {} ({n}×{n} grid). The curve is the commanded trajectory projected on these two joints (the other joints move along it too). Washed out (pale red), bounded by the red contour: σmin(S) ≤ H0 = {} m/N ({:.1} % of the slice).",
                joints[0],
                joints[1],
                if f.is_empty() { "—".to_string() } else { f.join(", ") },
                h0_text(h0),
                100.0 * frac,
                n = map.nx
            ))]
        }
    }
}

/// Figure 6: the certificate margin at the proposed H0 and the local joint-space radius.
fn margin_figure(cx: &Ctx) -> Result<FigureDoc, ReportError> {
    let proposed = cx.cert.h0.proposed;
    let pc = cx.input.path;
    let l_inf = pc.lipschitz.s_inf_norm();
    let (chain, prob) = (cx.input.scenario.chain(), cx.input.scenario.problem());
    let traj = &cx.input.scenario.study().trajectory.trajectory;
    let radius = |s: &Sample| sample_radius_rad(chain, &prob, traj, s, Protected::SigmaMinS { h0_m_per_n: proposed });
    let plot = MarginPlot {
        h0: proposed,
        margin: pc.samples.iter().map(|s| (s.t_s, s.m.sigma_min_s - proposed)).collect(),
        segments: (pc.segments.iter().zip(pc.samples.windows(2)))
            .map(|(g, w)| (w[0].t_s, w[1].t_s, g.lb_sigma_min_s - proposed))
            .collect(),
        radius: pc.samples.iter().map(|s| (s.t_s, radius(s))).collect(),
        certified_radius: cx.cert.h0.requested[0].radius_rad,
    };
    let c = &cx.c;
    let caption = vec![
        t(format!(
            "Top: the margin σmin(S(t)) − H0 for the proposed H0 = {} m/N at the {} samples of the adaptive refinement, and the certified lower bound on each segment between samples (Weyl's inequality with Lipschitz constants of σmin(S) valid over the joint box each segment sweeps, at most the global Σ_k c_k = {:.4e} m/N per rad); the smallest segment bound is the certified margin ",
            h0_text(proposed),
            pc.samples.len(),
            l_inf
        )),
        sci(at!(c, h0.requested[0].margin_m_per_n)),
        t(
            " m/N. Bottom: the local joint-space radius (ℓ∞, rad) within which eq. (19) still holds around the configuration at t — the largest ρ with C(ρ)·ρ ≤ σmin(S(t)) − H0, C(ρ) the Lipschitz constant over the box of half-width ρ, at most Σ_k c_k — and the guaranteed radius around the whole trajectory, ",
        ),
        sci(at!(c, h0.requested[0].radius_rad)),
        t(" rad."),
    ];
    figure(
        cx,
        (6, "margin", "Certificate margin and joint-space radius"),
        caption,
        &plot,
    )
}

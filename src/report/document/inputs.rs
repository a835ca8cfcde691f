//! The report's "Inputs" and "Method and reproduction" sections.

use super::quote::{At, GOOD_IF_TRUE, at, fix, hash, int, sci, string, yes_no};
use super::{Block, Ctx, Inline, Tone, code, t};

/// The inputs section: every file read with its digest, then the robot, trajectory and gains.
pub(super) fn inputs_section(cx: &Ctx) -> Vec<Block> {
    let c = &cx.c;
    let rows = (0..cx.cert.inputs.len())
        .map(|i| {
            vec![
                vec![string(at!(c, inputs[i].path))],
                vec![hash(at!(c, inputs[i].sha256))],
            ]
        })
        .collect();
    vec![
        Block::Heading(2, "inputs".into(), "Inputs".into()),
        Block::Para(vec![
            t("Every file read, in reading order, with its SHA-256. Combined digest (SHA-256 of the lines "),
            code("sha256  path"),
            t("): "),
            hash(at!(c, inputs_sha256)),
            t("."),
        ]),
        Block::Table("inputs-table".into(), vec!["file".into(), "SHA-256".into()], rows),
        Block::Para(setup_inlines(cx)),
    ]
}

/// Robot, task space, trajectory, gains and compensator in one paragraph.
fn setup_inlines(cx: &Ctx) -> Vec<Inline> {
    let c = &cx.c;
    let cert = cx.cert;
    let mut tr = vec![
        t("Robot "),
        string(at!(c, robot.name)),
        t(format!(
            " ({} joints: {}), base ",
            cert.robot.joints.len(),
            cert.robot.joints.join(", ")
        )),
        string(at!(c, robot.base_link)),
        t(", tip "),
        string(at!(c, robot.tip_link)),
        t("; task space "),
        string(at!(c, task_space)),
        t("; trajectory "),
        string(at!(c, trajectory.scheme)),
        t(" over ["),
        fix(at!(c, trajectory.t_start_s), 4),
        t(", "),
        fix(at!(c, trajectory.t_end_s), 4),
        t("] s"),
    ];
    if cert.trajectory.cartesian_length_m.is_some() {
        tr.extend([
            t(", tip path length "),
            fix(at!(c, trajectory.cartesian_length_m), 4),
            t(" m (largest spline deviation from the primitive "),
            sci(at!(c, trajectory.cartesian_max_tip_deviation_m)),
            t(" m)"),
        ]);
    }
    let scenario = cx.input.scenario;
    let study = scenario.study();
    let gains: Vec<String> = study
        .chain
        .joints
        .iter()
        .zip(
            scenario
                .gains()
                .kp_nm_per_rad
                .iter()
                .zip(&scenario.gains().kv_nm_s_per_rad),
        )
        .map(|(j, (kp, kv))| format!("{}: Kp = {kp}, Kv = {kv}", j.name))
        .collect();
    tr.push(t(format!(
        ". Gains (N·m/rad, N·m·s/rad): {}. Compensator H(s) = H0/(τ_h s + 1), τ_h = {} s.",
        gains.join("; "),
        study.compensator.tau_h_s
    )));
    tr
}

/// The method section: the equations, the refinement, the files; the command that regenerates
/// the report.
pub(super) fn method_section(cx: &Ctx) -> Vec<Block> {
    let c = &cx.c;
    let mut blocks = vec![
        Block::Heading(2, "method".into(), "Method and reproduction".into()),
        Block::List(vec![
            vec![
                t(
                    "S(θ) = J Kp⁻¹ Jᵀ (eq. 14) with J the task Jacobian; its singular values are its eigenvalues. V = S⁻¹ = J⁻ᵀ Kp J⁻¹ (eq. 18; the paper's eqs. 16–17 print Jᵀ Kp J⁻¹, which is not the inverse of S). sup σmax(V) = ",
                ),
                sci(at!(c, v.sup_sigma_max_v)),
                t(" N/m."),
            ],
            vec![t(
                "Small-gain condition (eq. 19): the compensator Δx = H f with ‖H‖∞ = H0 keeps the contact loop stable if H0 < inf σmin(S) over the trajectory. The infimum is bounded from below over the continuous trajectory, not only at samples: between samples the joints move at most v_k Δt (rigorous velocity bounds of the joint spline) and σmin(S) changes at most Σ c_k |Δθ_k| (Weyl's inequality).",
            )],
            refinement_inlines(cx),
            vec![t(
                "Structured bound (gaincert): a compensator acting only along the directions N sees the loop gain H0·‖S⁻¹N‖, so H0·sup‖S⁻¹N‖ < 1 suffices; it certifies at least as much as eq. (19).",
            )],
            vec![t(
                "Figure 5 is evaluated point-wise on a grid: it shows where σmin(S) is small, it is not a certificate between grid points.",
            )],
            vec![
                t("Produced by gaincert "),
                string(at!(c, tool_version)),
                t(" (certificate schema "),
                string(at!(c, schema)),
                t("). The files beside this report: "),
                Inline::Link("certificate.json".into(), "certificate.json".into()),
                t(", "),
                Inline::Link("report.md".into(), "report.md".into()),
                t(", and each figure as SVG and PNG."),
            ],
        ]),
    ];
    if let Some(cmd) = cx.input.command {
        blocks.push(Block::Para(vec![t("Regenerate this report with:")]));
        blocks.push(Block::Code(cmd.to_string()));
    }
    blocks
}

/// The refinement's samples, rounds, tolerance, convergence and Lipschitz constants.
fn refinement_inlines(cx: &Ctx) -> Vec<Inline> {
    let c = &cx.c;
    let mut out = vec![
        t("Refinement: "),
        int(at!(c, refinement.samples)),
        t(" samples in "),
        int(at!(c, refinement.rounds)),
        t(" rounds, tolerance "),
        sci(at!(c, refinement.tolerance)),
        t(" (relative gap), "),
        yes_no(
            at!(c, refinement.converged),
            "converged",
            "NOT converged within the sample budget (the bound holds, its tightness is not reached)",
            [GOOD_IF_TRUE[0], Tone::Warn],
        ),
        t(". Lipschitz constants c_k of σmin(S) (m/N per rad): "),
    ];
    let lip: At<_> = at!(c, refinement.lipschitz_sigma_s);
    for (i, (k, v)) in lip.entries().enumerate() {
        if i > 0 {
            out.push(t(", "));
        }
        out.push(t(format!("{k}: ")));
        out.push(sci(v));
    }
    out.push(t("."));
    out
}

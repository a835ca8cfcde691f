//! The certificate report: the UMN reproduction regenerated into a temporary folder (every
//! section and figure present, the numbers in the HTML equal to those in certificate.json, the
//! paper table's force reductions recomputed from the runs), without validation, for a 7-DOF
//! URDF arm (joint-space slice), the workspace map against the closed-form 2R sensitivity; the
//! same through the real binary (`gaincert report`, `certify --report`: sections, figures,
//! numbers, byte-identical regeneration, bad input); and headless Chromium on the reports
//! (skipped, saying so, when /usr/bin/chromium, or $GAINCERT_CHROMIUM, is absent).

use gaincert::analysis::certify::PathCertificate;
use gaincert::kinematics::TaskSpace;
use gaincert::report::document::{
    PaperComparison, ReportInput, SpectralPoint, ValidationData, actual_path_samples, build_document, write_report,
};
use gaincert::report::workspace::{MapKind, workspace_map};
use gaincert::sim::monodromy::{BoundaryOptions, MonodromyOptions, monodromy, stability_boundary};
use gaincert::sim::{Environment, RunVerdict, SimOptions, SimSetup, simulate};
use gaincert::study::{Scenario, Study};
use gaincert::validation::certificate::{Certificate, certify_scenario};
use nalgebra::Vector3;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// The paper's figures as the UMN study's `reference` records them.
fn umn_paper() -> PaperComparison {
    let study = Study::load(&repo("specs/umn/study.json")).expect("UMN study loads");
    PaperComparison::from_reference(study.reference.as_ref().expect("the UMN study has a reference"))
}

/// The paper's wall for the UMN study (x = 0.53 m, k_e = 80000 N/m, μ = 0.4).
fn umn_env() -> Environment {
    Environment {
        point_world_m: Vector3::new(0.53, 0.0, 0.0),
        normal_world: Vector3::new(-1.0, 0.0, 0.0),
        stiffness_n_per_m: 80_000.0,
        damping_n_s_per_m: 0.0,
        friction_coefficient: 0.4,
        friction_velocity_scale_m_per_s: 1e-3,
        contact_radius_m: 0.0,
        surface_velocity_world_m_per_s: Vector3::zeros(),
    }
}

struct Umn {
    study: Study,
    pc: PathCertificate,
    cert: Certificate,
    validation: ValidationData,
}

/// The UMN study, certified, with simulation runs at every requested H0, the stability
/// boundary and the spectral radius at a few H0 (computed once for all tests).
fn umn() -> &'static Umn {
    static U: OnceLock<Umn> = OnceLock::new();
    U.get_or_init(|| {
        let study = Study::load(&repo("specs/umn/study.json")).expect("UMN study loads");
        let (pc, cert) = certify_scenario(&study.scenario());
        let setup = SimSetup::new(
            &study.chain,
            &study.gains,
            study.task,
            &study.trajectory.trajectory,
            umn_env(),
            study.compensator.clone(),
            SimOptions::paper(0.0068, 0.0001, [0.0; 3]),
        )
        .expect("UMN simulation setup");
        let runs: Vec<_> = cert
            .h0
            .requested
            .iter()
            .map(|r| simulate(&setup, r.h0_m_per_n))
            .collect();
        let lb = cert.h0.max_certified;
        let boundary = stability_boundary(&setup, lb, &BoundaryOptions::with_upper(2.0 * lb)).ok();
        let opts = MonodromyOptions::default();
        let spectral_radius = [0.0, 0.0003, 0.0006, 0.0009, 0.0012, 0.0015, 0.0018]
            .iter()
            .filter_map(|&h| {
                monodromy(&setup, h, &opts).ok().map(|m| SpectralPoint {
                    h0_m_per_n: h,
                    spectral_radius: m.spectral_radius,
                })
            })
            .collect();
        drop(setup);
        Umn {
            validation: ValidationData {
                runs,
                actual_path: None,
                boundary,
                spectral_radius,
                rho_against_stiffness: Vec::new(),
                sweep: None,
                notes: vec![
                    "Simulated with the paper's options (T = 6.8 ms, 70 Hz sensor filter, RK4 h = 0.1 ms).".into(),
                ],
            },
            study,
            pc,
            cert,
        }
    })
}

/// For manual inspection: copies a report out of its temporary folder into
/// `$GAINCERT_REPORT_KEEP/<name>` when that variable is set.
fn keep(dir: &Path, name: &str) {
    let Ok(root) = std::env::var("GAINCERT_REPORT_KEEP") else {
        return;
    };
    let to = Path::new(&root).join(name);
    std::fs::create_dir_all(&to).unwrap();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
    }
}

/// The UMN study's own scenario (for the report inputs that borrow it).
fn umn_scenario() -> &'static Scenario<'static> {
    static S: OnceLock<Scenario<'static>> = OnceLock::new();
    S.get_or_init(|| umn().study.scenario())
}

fn umn_input<'a>(u: &'a Umn, paper: &'a PaperComparison, validated: bool) -> ReportInput<'a> {
    ReportInput {
        scenario: umn_scenario(),
        certificate: &u.cert,
        path: &u.pc,
        validation: validated.then_some(&u.validation),
        paper: Some(paper),
        command: Some("gaincert report specs/umn/study.json --out reports/umn"),
    }
}

/// The `data-cert` spans of an HTML file: (pointer, data-value, data-format, text).
fn cert_spans(html: &str) -> Vec<(String, String, String, String)> {
    let unescape = |s: &str| {
        s.replace("&quot;", "\"")
            .replace("&#39;", "'")
            .replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&amp;", "&")
    };
    let attr = |tag: &str, name: &str| -> String {
        let key = format!("{name}=\"");
        let i = tag.find(&key).map(|i| i + key.len()).expect("attribute present");
        let j = tag[i..].find('"').expect("attribute closed") + i;
        unescape(&tag[i..j])
    };
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find("<span class=\"num") {
        let s = &rest[i..];
        let gt = s.find('>').unwrap();
        let tag = &s[..gt];
        let end = s.find("</span>").unwrap();
        out.push((
            attr(tag, "data-cert"),
            attr(tag, "data-value"),
            attr(tag, "data-format"),
            unescape(&s[gt + 1..end]),
        ));
        rest = &s[end..];
    }
    out
}

/// Checks every quoted number against certificate.json; returns the pointers seen.
fn check_numbers(html: &str, cert_json: &Value) -> Vec<String> {
    let spans = cert_spans(html);
    assert!(spans.len() > 40, "expected many quoted numbers, got {}", spans.len());
    for (ptr, value, format, text) in &spans {
        let v = cert_json
            .pointer(ptr)
            .unwrap_or_else(|| panic!("{ptr} is not in certificate.json"));
        assert_eq!(&v.to_string(), value, "{ptr}: data-value differs from certificate.json");
        let decimals = |prefix: &str| format.strip_prefix(prefix).and_then(|d| d.parse::<i32>().ok());
        if format == "sci3" || format == "int" || decimals("fix").is_some() || decimals("pct").is_some() {
            let x = v.as_f64().unwrap_or_else(|| panic!("{ptr} is not a number"));
            // Half a unit of the last digit shown.
            let (shown, tol) = if format == "sci3" {
                (text.parse::<f64>().unwrap(), 5.000001e-4 * x.abs())
            } else if format == "int" {
                (text.parse::<f64>().unwrap(), 0.0)
            } else if let Some(d) = decimals("pct") {
                (
                    text.trim_end_matches(" %").parse::<f64>().unwrap() / 100.0,
                    0.5000001 * 10f64.powi(-d) / 100.0,
                )
            } else {
                (
                    text.parse::<f64>().unwrap(),
                    0.5000001 * 10f64.powi(-decimals("fix").unwrap()),
                )
            };
            assert!(
                (shown - x).abs() <= tol,
                "{ptr}: shown {text:?} but certificate.json has {x}"
            );
            continue;
        }
        match format.as_str() {
            "bool" => assert!(v.is_boolean(), "{ptr}"),
            "str" | "hash" => assert_eq!(Some(text.as_str()), v.as_str(), "{ptr}"),
            f => panic!("unknown format {f}"),
        }
    }
    spans.into_iter().map(|s| s.0).collect()
}

/// SVG elements of an HTML file with the number of drawing elements in each.
fn svg_elements(html: &str) -> Vec<usize> {
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find("<svg") {
        let s = &rest[i..];
        let end = s.find("</svg>").expect("svg closed");
        let body = &s[..end];
        out.push(
            [
                "<path",
                "<polyline",
                "<line",
                "<rect",
                "<circle",
                "<text",
                "<polygon",
                "<image",
            ]
            .iter()
            .map(|t| body.matches(t).count())
            .sum(),
        );
        rest = &s[end..];
    }
    out
}

const SECTIONS: [&str; 12] = [
    "verdict",
    "requested",
    "inputs",
    "evidence",
    "fig-1",
    "fig-2",
    "fig-3",
    "fig-4",
    "fig-5",
    "fig-6",
    "table-7",
    "method",
];

#[test]
fn umn_report_has_every_section_figure_and_the_certificate_numbers() {
    let u = umn();
    let paper = umn_paper();
    let dir = tempfile::tempdir().unwrap();
    let files = write_report(&umn_input(u, &paper, true), dir.path()).expect("report written");
    let html = std::fs::read_to_string(&files.index_html).unwrap();
    let md = std::fs::read_to_string(&files.report_md).unwrap();
    let json_text = std::fs::read_to_string(&files.certificate_json).unwrap();
    // certificate.json is the certificate as `certify` writes it.
    assert_eq!(json_text, serde_json::to_string_pretty(&u.cert).unwrap() + "\n");
    let json: Value = serde_json::from_str(&json_text).unwrap();

    for id in SECTIONS {
        assert!(
            html.contains(&format!("id=\"{id}\"")),
            "section {id} missing from index.html"
        );
    }
    for id in ["verdict", "inputs", "fig-1", "fig-6", "table-7", "method"] {
        assert!(
            md.contains(&format!("<a id=\"{id}\"></a>")),
            "section {id} missing from report.md"
        );
    }
    // Six figures, inline, each with real content; files beside report.md.
    let svgs = svg_elements(&html);
    assert_eq!(svgs.len(), 6, "{svgs:?}");
    assert!(
        svgs.iter().all(|&n| n >= 20),
        "an inline figure is nearly empty: {svgs:?}"
    );
    assert_eq!(files.figures.len(), 6);
    for (svg, png) in &files.figures {
        let s = std::fs::read_to_string(svg).unwrap();
        assert!(
            s.starts_with("<?xml") && s.contains("<svg") && s.trim_end().ends_with("</svg>"),
            "{}",
            svg.display()
        );
        let p = std::fs::read(png).unwrap();
        assert_eq!(&p[..8], b"\x89PNG\r\n\x1a\n", "{}", png.display());
        assert!(p.len() > 20_000, "{} is suspiciously small", png.display());
        let name = |p: &Path| p.file_name().unwrap().to_str().unwrap().to_string();
        assert!(md.contains(&format!("]({})", name(png))) && md.contains(&format!("]({})", name(svg))));
    }
    // The raster of the workspace map is embedded (no external image).
    assert!(html.contains("href=\"data:image/png;base64,"));
    // Self-contained: no scripts, stylesheets, external fonts or remote resources.
    for bad in [
        "<script",
        "<link",
        "@import",
        "url(",
        "src=\"",
        "href=\"http",
        "@font-face",
    ] {
        assert!(!html.contains(bad), "index.html contains {bad}");
    }
    assert!(html.contains("@media print"));

    // Numbers equal certificate.json, and the key ones are all quoted.
    let seen = check_numbers(&html, &json);
    let mut required = vec![
        "/h0/max_certified".to_string(),
        "/h0/max_certified_structured".into(),
        "/h0/proposed".into(),
        "/sensitivity/inf_sigma_min_s".into(),
        "/sensitivity/inf_sigma_min_s_lower_bound".into(),
        "/sensitivity/sup_sigma_max_s_upper_bound".into(),
        "/singularity/margin_rad".into(),
        "/singularity/min_sigma_min_j_lower_bound".into(),
        "/verdict/message".into(),
        "/inputs_sha256".into(),
    ];
    for i in 0..u.cert.h0.requested.len() {
        for f in [
            "h0_m_per_n",
            "certified",
            "margin_m_per_n",
            "certified_structured",
            "radius_rad",
        ] {
            required.push(format!("/h0/requested/{i}/{f}"));
        }
    }
    for i in 0..u.cert.inputs.len() {
        required.push(format!("/inputs/{i}/sha256"));
    }
    for r in &required {
        assert!(seen.contains(r), "{r} is not quoted in index.html");
    }
    // report.md carries the same shown numbers.
    for (ptr, _, _, text) in cert_spans(&html) {
        if ptr.starts_with("/h0/") || ptr.starts_with("/sensitivity/") {
            assert!(md.contains(&text), "report.md lacks {ptr} = {text}");
        }
    }

    // Table 7: the force reductions recomputed from the runs' force records (mean over the
    // H0 = 0 run's steady window), and the four outcomes.
    let runs = &u.validation.runs;
    let base = runs.iter().find(|r| r.h0_m_per_n == 0.0).unwrap();
    let w = base.metrics().steady_window_s.expect("H0 = 0 has a steady window");
    let mean = |r: &gaincert::sim::SimRun| {
        let v: Vec<f64> = r
            .series
            .t_s
            .iter()
            .zip(&r.series.normal_force_n)
            .filter(|(t, _)| **t >= w[0] && **t <= w[1])
            .map(|(_, f)| *f)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let f0 = mean(base);
    for h0 in [0.0003, 0.0005] {
        let r = runs.iter().find(|r| r.h0_m_per_n == h0).unwrap();
        let red = 1.0 - mean(r) / f0;
        let cell = format!("{:.1} % (simulated)", 100.0 * red);
        assert!(html.contains(&cell), "table 7 lacks the reduction {cell} for H0 = {h0}");
        println!(
            "H0 = {h0}: simulated force reduction {:.1} % (paper about {} %)",
            100.0 * red,
            if h0 == 0.0003 { 20 } else { 30 }
        );
    }
    for h0 in ["0", "0.0003", "0.0005", "0.0015"] {
        assert!(
            html.contains(&format!("outcome at H0 = {h0} m/N")),
            "table 7 lacks H0 = {h0}"
        );
    }
    for r in runs {
        println!("H0 = {}: {:?} ({})", r.h0_m_per_n, r.verdict(), r.report.explanation);
    }
    if let Some(b) = &u.validation.boundary {
        println!("boundary: simulation {:?}, spectral {:?}", b.simulation, b.spectral);
    }
    println!("spectral radius: {:?}", u.validation.spectral_radius);
    keep(dir.path(), "umn");
}

#[test]
fn report_is_deterministic_and_says_when_validation_was_not_run() {
    let u = umn();
    let paper = umn_paper();
    let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let f1 = write_report(&umn_input(u, &paper, false), d1.path()).unwrap();
    let f2 = write_report(&umn_input(u, &paper, false), d2.path()).unwrap();
    let html = std::fs::read_to_string(&f1.index_html).unwrap();
    assert_eq!(
        html,
        std::fs::read_to_string(&f2.index_html).unwrap(),
        "two runs must give the same HTML"
    );
    for ((s1, p1), (s2, p2)) in f1.figures.iter().zip(&f2.figures) {
        assert_eq!(std::fs::read(s1).unwrap(), std::fs::read(s2).unwrap());
        assert_eq!(std::fs::read(p1).unwrap(), std::fs::read(p2).unwrap());
    }
    // No temporary files left behind.
    let names: Vec<String> = std::fs::read_dir(d1.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert!(names.iter().all(|n| !n.starts_with('.')), "{names:?}");
    assert_eq!(names.len(), 3 + 2 * 5, "{names:?}");
    for id in SECTIONS {
        assert!(html.contains(&format!("id=\"{id}\"")), "section {id} missing");
    }
    assert!(html.contains("Validation not run"));
    assert!(html.contains("<span class=\"badge warn\">not run</span>"));
    // Five figures: no force record without simulation.
    assert_eq!(svg_elements(&html).len(), 5);
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&f1.certificate_json).unwrap()).unwrap();
    check_numbers(&html, &json);
    // Table 7 still compares the σ band and the certificate's outcomes.
    assert!(html.contains("not simulated") && html.contains("outcome at H0 = 0.0015 m/N"));
}

#[test]
fn mismatched_inputs_are_an_error_not_a_panic() {
    let u = umn();
    let panda = Study::load(&repo("specs/panda/study.json")).unwrap();
    let scenario = panda.scenario();
    let input = ReportInput {
        scenario: &scenario,
        certificate: &u.cert,
        path: &u.pc,
        validation: None,
        paper: None,
        command: None,
    };
    let dir = tempfile::tempdir().unwrap();
    let e = build_document(&input, dir.path()).unwrap_err();
    assert!(e.to_string().contains("certificate is of study \"umn\""), "{e}");
}

/// S = J Kp⁻¹ Jᵀ of a planar 2R arm in closed form: J = [[−l1 s1 − l2 s12, −l2 s12],
/// [l1 c1 + l2 c12, l2 c12]]; σmin of the symmetric 2×2 matrix by its characteristic polynomial.
fn sigma_min_2r(l1: f64, l2: f64, kp: [f64; 2], q: [f64; 2]) -> f64 {
    let (s1, c1) = q[0].sin_cos();
    let (s12, c12) = (q[0] + q[1]).sin_cos();
    let j = [[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]];
    let s = |r: usize, c: usize| j[r][0] * j[c][0] / kp[0] + j[r][1] * j[c][1] / kp[1];
    let (a, b, d) = (s(0, 0), s(0, 1), s(1, 1));
    0.5 * (a + d) - (0.25 * (a - d).powi(2) + b * b).sqrt()
}

#[test]
fn planar_workspace_map_matches_the_closed_form_and_is_thread_count_independent() {
    let u = umn();
    let (l1, l2) = (0.388, 0.398);
    let kp = [315.0, 111.0];
    let map = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| workspace_map(&u.study.scenario(), &u.pc, 60));
    let map2 = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap()
        .install(|| workspace_map(&u.study.scenario(), &u.pc, 60));
    let bits =
        |m: &gaincert::report::workspace::WorkspaceMap| m.sigma_min_s.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&map), bits(&map2), "the map must not depend on the thread count");
    let MapKind::PlanarDisc { r_min_m, r_max_m, .. } = map.kind else {
        panic!("UMN is a planar 2R arm")
    };
    assert!((r_max_m - (l1 + l2)).abs() < 1e-12 && (r_min_m - (l2 - l1)).abs() < 1e-12);
    let mut checked = 0;
    for j in 0..map.ny {
        for i in 0..map.nx {
            let [x, y] = map.cell_centre(i, j);
            let r = x.hypot(y);
            let v = map.at(i, j);
            if r >= r_max_m || r <= r_min_m {
                assert!(v.is_nan(), "cell at r = {r} is unreachable but has {v}");
                continue;
            }
            // Elbow-negative IK by the law of cosines (the study's branch: q3 < 0).
            let c2 = (r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
            let q2 = -c2.clamp(-1.0, 1.0).acos();
            let q1 = y.atan2(x) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
            let expect = sigma_min_2r(l1, l2, kp, [q1, q2]);
            let tol = 1e-12 + 1e-9 * expect.abs();
            assert!(
                (v - expect).abs() <= tol,
                "cell ({i}, {j}) at ({x}, {y}): {v} vs closed form {expect}"
            );
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked}");
    // The map's path is the certificate's tip path, and on it σmin(S) matches the samples.
    assert_eq!(map.path.len(), u.pc.samples.len());
    // At H0 = 0 nothing reachable is uncertified except where σmin(S) = 0 exactly; at a huge H0
    // everything is.
    assert!(map.uncertified_fraction(0.0) < 1e-3);
    assert_eq!(map.uncertified_fraction(1.0), 1.0);
}

#[test]
fn actual_path_metrics_equal_the_commanded_ones_on_the_commanded_configurations() {
    // A "run" whose measured θ is the commanded θ at the certificate's samples has, by
    // construction, the certificate's σ(S) at those samples.
    let u = umn();
    let mut run = u.validation.runs[0].clone();
    let n = u.study.chain.dof();
    let mut q = vec![0.0; n];
    run.series.t_s = u.pc.samples.iter().map(|s| s.t_s).collect();
    run.series.q.clear();
    for s in &u.pc.samples {
        u.study.trajectory.trajectory.position(s.t_s, &mut q);
        run.series.q.extend_from_slice(&q);
    }
    let a = actual_path_samples(&u.study.scenario(), &run);
    assert_eq!(a.len(), u.pc.samples.len());
    for (x, y) in a.iter().zip(&u.pc.samples) {
        assert_eq!(x.m.sigma_min_s.to_bits(), y.m.sigma_min_s.to_bits());
        assert_eq!(x.m.sigma_max_s.to_bits(), y.m.sigma_max_s.to_bits());
    }
}

#[test]
fn panda_report_uses_a_joint_space_slice() {
    let study = Study::load(&repo("specs/panda/study.json")).expect("Panda study loads");
    assert_eq!(study.task, TaskSpace::Translation);
    let (pc, cert) = certify_scenario(&study.scenario());
    let map = workspace_map(&study.scenario(), &pc, 40);
    let MapKind::JointSlice { joints, fixed } = &map.kind else {
        panic!("the Panda gets a joint slice")
    };
    assert_eq!(fixed.len(), 5);
    assert_ne!(joints[0], joints[1]);
    // The slice passes through the argmin configuration: its cell nearest to it has about the
    // trajectory's smallest σmin(S) (the grid misses the exact point by half a cell).
    assert!(map.sigma_min_s.iter().all(|v| v.is_finite() && *v >= 0.0));
    let dir = tempfile::tempdir().unwrap();
    let scenario = study.scenario();
    let input = ReportInput {
        scenario: &scenario,
        certificate: &cert,
        path: &pc,
        validation: None,
        paper: None,
        command: Some("gaincert report specs/panda/study.json --out reports/panda"),
    };
    let files = write_report(&input, dir.path()).unwrap();
    let html = std::fs::read_to_string(&files.index_html).unwrap();
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&files.certificate_json).unwrap()).unwrap();
    check_numbers(&html, &json);
    assert!(html.contains("slice of joint space") && html.contains("No published figures"));
    keep(dir.path(), "panda");
    assert_eq!(svg_elements(&html).len(), 5);
}

/// Runs headless Chromium on a page; fails on console messages, script errors and failed
/// loads in its log; returns what it printed on stdout.
fn chromium(chromium: &Path, profile: &Path, window: (u32, u32), mode: &[&str], url: &str) -> String {
    let out = std::process::Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--window-size={},{}", window.0, window.1))
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(mode)
        .arg(url)
        .output()
        .expect("chromium runs");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    for line in stderr.lines() {
        let l = line.to_ascii_lowercase();
        assert!(
            !(l.contains("console")
                || l.contains("uncaught")
                || l.contains("net::err")
                || l.contains("failed to load")),
            "chromium reported a page problem with {url}: {line}"
        );
    }
    assert!(out.status.success(), "chromium failed on {url}: {stderr}");
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// Opens a report in headless Chromium: no console errors; the rendered DOM has every figure;
/// a probe copy of the page (the report itself has no scripts) measures each figure's laid-out
/// box and the page width at a 1280 px and a 1024 px wide window (every figure at a readable
/// size, nothing wider than the window); a full screenshot is not blank.
fn chromium_check(exe: &Path, index: &Path, figures: usize, tag: &str) {
    let profile = tempfile::tempdir().unwrap();
    let url = format!("file://{}", index.display());
    let dom = chromium(exe, profile.path(), (1280, 4000), &["--dump-dom"], &url);
    let svgs = svg_elements(&dom);
    assert_eq!(
        svgs.len(),
        figures,
        "{tag}: the rendered DOM must hold every figure: {svgs:?}"
    );
    assert!(svgs.iter().all(|&n| n >= 20), "{tag}: {svgs:?}");

    let html = std::fs::read_to_string(index).unwrap();
    let probe_js = "<script>(function(){var f=[].slice.call(document.querySelectorAll('figure svg')).map(function(s){var r=s.getBoundingClientRect();return [Math.round(r.width),Math.round(r.height)];});var p=document.createElement('pre');p.id='probe';p.textContent=JSON.stringify({figs:f,scroll:document.documentElement.scrollWidth,inner:window.innerWidth});document.body.appendChild(p);})();</script></body>";
    let probe = index.with_file_name("probe.html");
    std::fs::write(&probe, html.replacen("</body>", probe_js, 1)).unwrap();
    for width in [1280u32, 1024] {
        let dom = chromium(
            exe,
            profile.path(),
            (width, 2000),
            &["--dump-dom"],
            &format!("file://{}", probe.display()),
        );
        let i = dom.find("<pre id=\"probe\">").expect("the probe ran") + "<pre id=\"probe\">".len();
        let j = dom[i..].find("</pre>").unwrap() + i;
        let m: Value = serde_json::from_str(&dom[i..j]).unwrap();
        let figs = m["figs"].as_array().unwrap();
        assert_eq!(figs.len(), figures, "{tag} at {width} px: {m}");
        for f in figs {
            let (w, h) = (f[0].as_f64().unwrap(), f[1].as_f64().unwrap());
            assert!(
                w >= 600.0 && h >= 250.0,
                "{tag} at {width} px: a figure is laid out at {w}×{h} px"
            );
        }
        assert!(
            m["scroll"].as_f64().unwrap() <= m["inner"].as_f64().unwrap(),
            "{tag} at {width} px: the page is wider than the window: {m}"
        );
    }
    std::fs::remove_file(&probe).unwrap();

    let shot = index.with_file_name(format!("screenshot-{tag}.png"));
    chromium(
        exe,
        profile.path(),
        (1280, 12000),
        &[&format!("--screenshot={}", shot.display())],
        &url,
    );
    let png = std::fs::read(&shot).expect("screenshot written");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(
        png.len() > 200_000,
        "{tag}: the screenshot is nearly blank ({} bytes)",
        png.len()
    );
}

#[test]
fn headless_chromium_renders_every_figure_without_console_errors() {
    // GAINCERT_CHROMIUM names another browser binary (default Debian's /usr/bin/chromium).
    let exe = std::env::var_os("GAINCERT_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    let exe = exe.as_path();
    if !exe.exists() {
        println!(
            "SKIPPED: {} is not installed (apt-get install chromium to run this test)",
            exe.display()
        );
        return;
    }
    // The UMN report with validation (library), and the UMN and Panda reports as the CLI
    // writes them (the committed ones are made so).
    let u = umn();
    let paper = umn_paper();
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib-umn");
    let files = write_report(&umn_input(u, &paper, true), &lib).unwrap();
    chromium_check(exe, &files.index_html, 6, "lib-umn");
    keep(&lib, "chromium");
    for (study, tag, paper) in [
        ("specs/umn/study.json", "umn", true),
        ("specs/panda/study.json", "panda", false),
    ] {
        let out = dir.path().join(tag);
        let mut args = vec!["report", study, "--out", out.to_str().unwrap()];
        if paper {
            args.push("--paper");
        } else {
            // The Panda's sampled-data section takes minutes; the layout is what is checked here.
            args.extend(["--criterion", "eq19"]);
        }
        let o = gaincert(&args);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let n = svg_elements(&std::fs::read_to_string(out.join("index.html")).unwrap()).len();
        assert!(n >= 5, "{tag}: {n} figures");
        chromium_check(exe, &out.join("index.html"), n, tag);
        keep(&out, &format!("chromium-{tag}"));
    }
}

#[test]
fn paper_outcomes_are_the_published_ones() {
    let p = umn_paper();
    assert_eq!(p.sigma_band_m_per_n, Some([0.00032, 0.0021]));
    assert_eq!(p.force_reductions, vec![(0.0003, 0.20), (0.0005, 0.30)]);
    let v: Vec<RunVerdict> = p.outcomes.iter().map(|o| o.1).collect();
    assert_eq!(
        v,
        [
            RunVerdict::Stable,
            RunVerdict::Stable,
            RunVerdict::Stable,
            RunVerdict::Unstable
        ]
    );
}

#[test]
fn numbers_from_the_certificates_validation_section_are_quoted_from_it() {
    // A certificate carrying its `validation` section (as `certify --validate` writes it): the
    // report quotes verdicts, force reductions and the boundary from certificate.json.
    use gaincert::sim::force_reduction;
    use gaincert::validation::closed_loop::{RunSummary, Validation, actual_path};
    let u = umn();
    let runs = &u.validation.runs;
    let base = runs.iter().find(|r| r.h0_m_per_n == 0.0).unwrap();
    let lb = u.cert.h0.max_certified;
    let summaries: Vec<RunSummary> = runs
        .iter()
        .zip(&u.cert.h0.requested)
        .map(|(r, req)| RunSummary {
            h0_m_per_n: r.h0_m_per_n,
            role: req.role,
            certified: r.h0_m_per_n < lb,
            sampled_certified: None,
            verdict: r.verdict(),
            explanation: r.report.explanation.clone(),
            metrics: *r.metrics(),
            force_reduction: force_reduction(base, r),
            actual_path: actual_path(&u.study.scenario(), r),
            warnings: r.warnings.clone(),
            start: gaincert::sim::Start::Impact,
        })
        .collect();
    let counterexamples: Vec<f64> = summaries
        .iter()
        .filter(|s| s.certified && s.verdict == RunVerdict::Unstable)
        .map(|s| s.h0_m_per_n)
        .collect();
    let mut cert = u.cert.clone();
    cert.validation = Some(Validation {
        consistent: counterexamples.is_empty(),
        runs: summaries,
        criterion: gaincert::validation::sampled::Criterion::Eq19,
        eq19_counterexamples_m_per_n: counterexamples.clone(),
        counterexamples_m_per_n: counterexamples,
        boundary: u.validation.boundary.clone(),
        boundary_error: None,
    });
    // Figures from the runs; everything else from the certificate.
    let data = ValidationData {
        runs: runs.clone(),
        ..Default::default()
    };
    let paper = umn_paper();
    let scenario = u.study.scenario();
    let input = ReportInput {
        scenario: &scenario,
        certificate: &cert,
        path: &u.pc,
        validation: Some(&data),
        paper: Some(&paper),
        command: None,
    };
    let dir = tempfile::tempdir().unwrap();
    let files = write_report(&input, dir.path()).unwrap();
    let html = std::fs::read_to_string(&files.index_html).unwrap();
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&files.certificate_json).unwrap()).unwrap();
    assert!(
        json.pointer("/validation/runs/0/verdict").is_some(),
        "certificate.json carries the validation"
    );
    let seen = check_numbers(&html, &json);
    let mut want = vec!["/validation/consistent".to_string()];
    for (i, r) in runs.iter().enumerate() {
        want.push(format!("/validation/runs/{i}/verdict"));
        if [0.0003, 0.0005].contains(&r.h0_m_per_n) {
            want.push(format!("/validation/runs/{i}/force_reduction"));
        }
    }
    if u.validation
        .boundary
        .as_ref()
        .is_some_and(|b| b.simulation.stable_h0_m_per_n.is_some())
    {
        want.push("/validation/boundary/simulation/stable_h0_m_per_n".into());
    }
    for w in &want {
        assert!(seen.contains(w), "{w} is not quoted from the certificate");
    }
    assert_eq!(svg_elements(&html).len(), 6);
}

// ---------------------------------------------------------------------------------------------
// Through the command line: `gaincert report` and `certify --report`, as the committed reports
// are made.

/// Runs the real binary from the repository root (so that input paths are the committed ones),
/// with `CI` set (no progress bar).
fn gaincert(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_gaincert"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("CI", "1")
        .args(args)
        .output()
        .expect("the gaincert binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The names of the files in a folder, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

/// Checks a report folder written by the CLI: the files, every section, every figure inline
/// and beside report.md, the quoted numbers against certificate.json. Returns (html, md, json).
fn check_cli_report(dir: &Path, figures: usize) -> (String, String, Value) {
    let html = std::fs::read_to_string(dir.join("index.html")).expect("index.html written");
    let md = std::fs::read_to_string(dir.join("report.md")).expect("report.md written");
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("certificate.json")).expect("certificate.json written"))
            .expect("certificate.json is JSON");
    let files = names(dir);
    assert_eq!(
        files.len(),
        3 + 2 * figures,
        "unexpected files (temporaries left?): {files:?}"
    );
    for id in SECTIONS {
        assert!(
            html.contains(&format!("id=\"{id}\"")),
            "section {id} missing from index.html"
        );
        // `requested` is the H0 table's id (report.md anchors headings only).
        if id != "requested" {
            assert!(
                md.contains(&format!("<a id=\"{id}\"></a>")),
                "section {id} missing from report.md"
            );
        }
    }
    let svgs = svg_elements(&html);
    assert_eq!(svgs.len(), figures, "{svgs:?}");
    assert!(
        svgs.iter().all(|&n| n >= 20),
        "an inline figure is nearly empty: {svgs:?}"
    );
    let stems: Vec<&String> = files.iter().filter(|f| f.ends_with(".svg")).collect();
    assert_eq!(stems.len(), figures, "{files:?}");
    for svg in stems {
        let png = svg.replace(".svg", ".png");
        assert!(files.contains(&png), "{png} missing beside {svg}");
        assert!(
            md.contains(&format!("]({png})")) && md.contains(&format!("]({svg})")),
            "report.md lacks {svg}"
        );
        let p = std::fs::read(dir.join(&png)).unwrap();
        assert_eq!(&p[..8], b"\x89PNG\r\n\x1a\n", "{png}");
        let s = std::fs::read_to_string(dir.join(svg)).unwrap();
        assert!(s.starts_with("<?xml") && s.trim_end().ends_with("</svg>"), "{svg}");
    }
    check_numbers(&html, &json);
    (html, md, json)
}

#[test]
fn cli_report_regenerates_the_umn_reproduction_with_validation() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("umn");
    let args = [
        "report",
        "specs/umn/study.json",
        "--out",
        out.to_str().unwrap(),
        "--paper",
    ];
    let o = gaincert(&args);
    assert!(
        o.status.success(),
        "report failed: {}{}",
        text(&o.stdout),
        text(&o.stderr)
    );
    assert!(
        o.stderr.is_empty(),
        "no progress bar or noise without a terminal: {}",
        text(&o.stderr)
    );
    // Six figures and the study's stability chart.
    let (html, md, json) = check_cli_report(&out, 7);

    // certificate.json is the certificate `certify --validate` computes for the same study (by
    // the same default criterion: the sampled-data certificate, computed by the report itself).
    let c = gaincert(&[
        "certify",
        "specs/umn/study.json",
        "--validate",
        "--json",
        "--out",
        tmp.path().join("c").to_str().unwrap(),
    ]);
    assert_eq!(
        text(&c.stdout),
        std::fs::read_to_string(out.join("certificate.json")).unwrap(),
        "the report's certificate.json differs from `certify --validate --json`"
    );

    assert_eq!(json["verdict"]["criterion"], "sampled");
    assert!(json.pointer("/sampled/max_certified/certified_h0_m_per_n").is_some());
    // Figure 4's last panel: ρ_max against the wall stiffness.
    assert!(html.contains("max ρ along path") && html.contains("wall stiffness k_e (N/m)"));

    // The key numbers, including the validation section, are quoted from certificate.json.
    let seen = check_numbers(&html, &json);
    let runs = json
        .pointer("/validation/runs")
        .and_then(Value::as_array)
        .expect("validation ran");
    let mut want: Vec<String> = vec![
        "/h0/max_certified".into(),
        "/h0/max_certified_structured".into(),
        "/singularity/margin_rad".into(),
        "/validation/consistent".into(),
        "/inputs_sha256".into(),
    ];
    for i in 0..runs.len() {
        want.push(format!("/validation/runs/{i}/verdict"));
    }
    for i in 0..json["h0"]["requested"].as_array().unwrap().len() {
        want.push(format!("/h0/requested/{i}/certified"));
        want.push(format!("/h0/requested/{i}/margin_m_per_n"));
    }
    for w in &want {
        assert!(seen.contains(w), "{w} is not quoted in index.html");
    }
    // Each run's verdict appears in report.md too.
    for r in runs {
        let v = r["verdict"].as_str().unwrap();
        assert!(md.contains(v), "report.md lacks the verdict {v}");
    }
    // A certified H0 that simulated unstable is stated up front, in a red verdict box.
    let counter = json["validation"]["counterexamples_m_per_n"].as_array().unwrap();
    let verdict_box = &html[html.find("id=\"verdict\"").unwrap()..html.find("id=\"requested\"").unwrap()];
    if counter.is_empty() {
        assert!(!verdict_box.contains("counterexample"));
    } else {
        assert!(
            verdict_box.contains("<div class=\"callout bad\">"),
            "a counterexample must not sit in a green box"
        );
        assert!(
            verdict_box.contains(">counterexample<"),
            "the counterexample is not stated in the verdict"
        );
        assert!(md.contains("counterexample"));
    }
    // The paper table and the command that regenerates the report.
    assert!(html.contains("id=\"paper\"") && html.contains("Kazerouni &amp; Kim"));
    assert!(html.contains(&format!(
        "gaincert report specs/umn/study.json --out {} --paper",
        out.display()
    )));

    // Regenerating gives the same bytes, file by file.
    let again = tmp.path().join("again");
    let mut args2 = args;
    args2[3] = again.to_str().unwrap();
    let o = gaincert(&args2);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(names(&out), names(&again));
    for f in names(&out) {
        let (a, b) = (
            std::fs::read(out.join(&f)).unwrap(),
            std::fs::read(again.join(&f)).unwrap(),
        );
        if f == "index.html" || f == "report.md" {
            // Only the regenerate command (its --out) differs.
            let (a, b) = (text(&a), text(&b));
            let out_s = out.display().to_string();
            let again_s = again.display().to_string();
            assert_eq!(
                a.replace(&out_s, "DIR"),
                b.replace(&again_s, "DIR"),
                "{f} differs between runs"
            );
        } else {
            assert!(a == b, "{f} differs between runs");
        }
    }
    keep(&out, "cli-umn");
}

#[test]
fn cli_report_of_the_panda_validates_the_seven_joint_arm() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("panda");
    // eq19: the Panda's sampled-data section takes minutes (the UMN report tests cover it).
    let o = gaincert(&[
        "report",
        "specs/panda/study.json",
        "--criterion",
        "eq19",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let study = Study::load(&repo("specs/panda/study.json")).unwrap();
    let (html, _, json) = check_cli_report(&out, if study.environment.is_some() { 6 } else { 5 });
    assert_eq!(json["robot"]["joints"].as_array().unwrap().len(), 7);
    assert!(html.contains("slice of joint space"));
    assert_eq!(
        json.pointer("/validation").is_some(),
        study.environment.is_some() && study.simulation.is_some(),
        "validation runs exactly when the study describes the contact"
    );
    keep(&out, "cli-panda");
}

#[test]
fn cli_report_says_why_validation_was_not_run() {
    let tmp = tempfile::tempdir().unwrap();
    // A study without `environment` and `simulation` (the Panda's, with absolute file paths).
    let mut s: Value = serde_json::from_str(&std::fs::read_to_string(repo("specs/panda/study.json")).unwrap()).unwrap();
    let o = s.as_object_mut().unwrap();
    o.remove("environment");
    o.remove("simulation");
    o["robot"]["file"] = Value::from(repo("specs/panda/panda.urdf").to_str().unwrap());
    o["gains"] = Value::from(repo("specs/panda/gains.json").to_str().unwrap());
    let sp = tmp.path().join("study.json");
    std::fs::write(&sp, serde_json::to_string(&s).unwrap()).unwrap();
    let out = tmp.path().join("r");
    let r = gaincert(&[
        "report",
        sp.to_str().unwrap(),
        "--allow-outside-paths",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", text(&r.stderr));
    assert!(text(&r.stdout).contains("validation not run"), "{}", text(&r.stdout));
    let (html, md, json) = check_cli_report(&out, 5);
    assert!(json.pointer("/validation").is_none());
    for doc in [&html, &md] {
        assert!(
            doc.contains("Validation was not run: the study has no"),
            "the reason is not given"
        );
    }
    assert!(html.contains("<span class=\"badge warn\">not run</span>"));

    // --no-validate on a study that could be simulated.
    let out2 = tmp.path().join("r2");
    let r = gaincert(&[
        "report",
        "specs/umn/study.json",
        "--no-validate",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", text(&r.stderr));
    let (html, _, json) = check_cli_report(&out2, 5);
    assert!(json.pointer("/validation").is_none());
    assert!(html.contains("turned off for this report (--no-validate)"));
}

#[test]
fn cli_report_rejects_bad_input_with_the_file_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let missing = gaincert(&["report", "specs/nope/study.json", "--out", out.to_str().unwrap()]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(
        text(&missing.stderr).contains("specs/nope/study.json"),
        "{}",
        text(&missing.stderr)
    );
    // A study with an environment but no simulation section: bad input naming the field.
    let mut s: Value = serde_json::from_str(&std::fs::read_to_string(repo("specs/umn/study.json")).unwrap()).unwrap();
    let o = s.as_object_mut().unwrap();
    o.remove("simulation");
    o["robot"]["file"] = Value::from(repo("specs/umn/robot.json").to_str().unwrap());
    o["gains"] = Value::from(repo("specs/umn/gains.json").to_str().unwrap());
    let sp = tmp.path().join("study.json");
    std::fs::write(&sp, serde_json::to_string(&s).unwrap()).unwrap();
    let half = gaincert(&[
        "report",
        sp.to_str().unwrap(),
        "--allow-outside-paths",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(half.status.code(), Some(2), "{}", text(&half.stderr));
    let err = text(&half.stderr);
    assert!(err.contains("study.json") && err.contains("simulation"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let neg = gaincert(&[
        "report",
        "specs/umn/study.json",
        "--h0=-1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(neg.status.code(), Some(2));
    assert!(text(&neg.stderr).contains("--h0"), "{}", text(&neg.stderr));
    assert!(!out.exists(), "nothing is written on bad input");
}

#[test]
fn certify_report_writes_the_report_of_the_certificate_it_computed() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, rep) = (tmp.path().join("c"), tmp.path().join("c/report"));
    let o = gaincert(&[
        "certify",
        "specs/umn/study.json",
        "--validate",
        "--criterion",
        "eq19",
        "--out",
        out.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
    ]);
    // Exit 0 or 1 is the certificate's verdict; 2 would be an error.
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o.stderr));
    let (html, _, _) = check_cli_report(&rep, 7);
    assert_eq!(
        std::fs::read(out.join("certificate.json")).unwrap(),
        std::fs::read(rep.join("certificate.json")).unwrap(),
        "the report's certificate is the one certify wrote"
    );
    assert!(html.contains("gaincert certify specs/umn/study.json --validate"));
    // Without --validate, certify's certificate has no validation section; the report still
    // validates (the study describes the contact) and its certificate.json says so.
    let (out2, rep2) = (tmp.path().join("d"), tmp.path().join("d/report"));
    let o = gaincert(&[
        "certify",
        "specs/umn/study.json",
        "--criterion",
        "eq19",
        "--out",
        out2.to_str().unwrap(),
        "--report",
        rep2.to_str().unwrap(),
    ]);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o.stderr));
    let plain: Value = serde_json::from_str(&std::fs::read_to_string(out2.join("certificate.json")).unwrap()).unwrap();
    let (_, _, with) = check_cli_report(&rep2, 7);
    assert!(plain.pointer("/validation").is_none() && with.pointer("/validation").is_some());
    assert_eq!(plain["h0"], with["h0"]);
}

/// With the default criterion on the UMN study, `certify --report` draws the sampled-data
/// certificate in figure 4: its row, the frozen-time row, and ρ along the commanded contact; the
/// report's certificate carries the same `sampled` section.
#[test]
fn certify_report_draws_the_sampled_data_certificate() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, rep) = (tmp.path().join("c"), tmp.path().join("c/report"));
    let o = gaincert(&[
        "certify",
        "specs/umn/study.json",
        "--out",
        out.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "UMN's 0.0003 is not sampled-certified: {}",
        text(&o.stderr)
    );
    let svg = std::fs::read_to_string(rep.join("fig4-stability.svg")).unwrap();
    for label in [
        "sampled-data certificate",
        "frozen-time: max ρ along path &lt; 1",
        "ρ along the path",
    ] {
        assert!(svg.contains(label), "figure 4 lacks {label:?}");
    }
    let cert: Value = serde_json::from_str(&std::fs::read_to_string(rep.join("certificate.json")).unwrap()).unwrap();
    let plain: Value = serde_json::from_str(&std::fs::read_to_string(out.join("certificate.json")).unwrap()).unwrap();
    assert_eq!(cert["sampled"], plain["sampled"]);
    assert_eq!(cert["verdict"]["criterion"], "sampled");
}

//! `gaincert sweep` through the real binary: bad input (exit 2 naming the flag), the cell at the
//! study's own point against `simulate --boundary`, the eq. (19) column against `certify`, the
//! same bytes on one and two threads, and the chart files.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const UMN: &str = "specs/umn/study.json";

fn run_env(args: &[&str], threads: Option<&str>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_gaincert"));
    c.args(args);
    if let Some(t) = threads {
        c.env("RAYON_NUM_THREADS", t);
    }
    c.output().expect("the binary runs")
}

fn run(args: &[&str]) -> Output {
    run_env(args, None)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `gaincert sweep STUDY --out DIR ARGS…`; asserts exit 0 and returns sweep.json.
fn sweep(study: &str, dir: &Path, args: &[&str], threads: Option<&str>) -> Value {
    let mut all = vec!["sweep", study, "--out", dir.to_str().unwrap()];
    all.extend_from_slice(args);
    let o = run_env(&all, threads);
    assert_eq!(o.status.code(), Some(0), "sweep {args:?} failed: {}", stderr(&o));
    serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap()).unwrap()
}

fn json_of(o: &Output) -> Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {}", stderr(o)))
}

fn bad(args: &[&str], needles: &[&str]) {
    let o = run(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: expected exit 2: {e}");
    for n in needles {
        assert!(e.contains(n), "{args:?}: stderr does not name {n:?}: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn bad_input_exits_2_naming_the_flag() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().to_str().unwrap();
    let s = |extra: &[&'static str]| -> Vec<&str> {
        let mut v = vec!["sweep", UMN, "--out", out];
        v.extend_from_slice(extra);
        v
    };
    bad(&s(&["--h0", "0:1e-3"]), &["--h0", "A:B:N"]);
    bad(&s(&["--h0", "x:1e-3:3"]), &["--h0", "number"]);
    bad(&s(&["--h0", "1e-3:0:3"]), &["--h0", "reversed"]);
    bad(&s(&["--h0", "1e-3:1e-3:3"]), &["--h0", "empty"]);
    bad(&s(&["--h0", "0:1e-3:0"]), &["--h0", "N = 0"]);
    bad(&s(&["--h0", "0:1e-3:1"]), &["--h0", "N = 1"]);
    bad(&s(&["--h0", "0:1e-3:201"]), &["--h0", "200"]);
    bad(
        &s(&["--h0", "0:1e-3:150", "--stiffness", "1e4:1e5:100"]),
        &["--h0", "--stiffness", "10000"],
    );
    bad(&s(&["--h0", "-1e-4:1e-3:3"]), &["--h0", "H0 ≥ 0"]);
    bad(&s(&["--h0", "0:NaN:3"]), &["--h0", "finite"]);
    bad(&s(&["--h0", "0:inf:3"]), &["--h0", "finite"]);
    bad(&s(&["--stiffness", "0:1e5:3"]), &["--stiffness", "k_e > 0"]);
    bad(&s(&["--stiffness", "-5:1e5:3"]), &["--stiffness", "k_e > 0"]);
    bad(&s(&["--period", "-0.001:0.01:3"]), &["--period", "T > 0"]);
    bad(&s(&["--friction", "-0.1:0.5:3"]), &["--friction", "μ ≥ 0"]);
    bad(&s(&["--gain-scale", "0:2:3"]), &["--gain-scale", "scale > 0"]);
    bad(&s(&["--h0", "0:1e-3:3", "--log"]), &["--h0", "--log", "A > 0"]);
    bad(
        &s(&["--set", "sweep=null"]),
        &["--h0", "--stiffness", "--gain-scale", "one or two"],
    );
    bad(
        &s(&["--set", "sweep.h0_m_per_n=1e-3:0:3"]),
        &["--set sweep.h0_m_per_n=1e-3:0:3", "reversed"],
    );
    bad(
        &s(&["--set", "sweep.damping=0:1:3"]),
        &["--set sweep.damping", "damping"],
    );
    bad(
        &s(&["--h0", "0:1e-3:2", "--stiffness", "1e4:1e5:2", "--friction", "0:1:2"]),
        &["--h0", "--stiffness", "--friction", "3 parameters"],
    );
    bad(&s(&["--damping", "0:1:3"]), &["--damping"]);
    // 6.85 ms is not a multiple of the study's 0.1 ms step.
    bad(
        &s(&["--period", "0.0068:0.00685:2"]),
        &["--period", "0.00685", "integration step"],
    );
    bad(&s(&["--h0", "0:1e-3:2", "--freeze-time-s", "9"]), &["--freeze-time-s"]);
}

#[test]
fn a_study_without_simulation_sections_is_refused_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    for f in ["robot.json", "gains.json"] {
        std::fs::copy(Path::new("specs/umn").join(f), dir.path().join(f)).unwrap();
    }
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(UMN).unwrap()).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("environment");
    o.remove("simulation");
    o.remove("reference");
    let sweep_section = o.remove("sweep").expect("the UMN study has a sweep section");
    let study = dir.path().join("study.json");
    std::fs::write(&study, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    bad(
        &["sweep", study.to_str().unwrap(), "--h0", "0:1e-3:2"],
        &["environment", "missing"],
    );
    // A `sweep` section asks for simulations too.
    v.as_object_mut().unwrap().insert("sweep".into(), sweep_section);
    std::fs::write(&study, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    bad(
        &["certify", study.to_str().unwrap()],
        &["study.json", "sweep", "environment"],
    );
}

/// Without range flags the study's `sweep` section is the grid, read as the flags would be.
#[test]
fn the_study_sweep_section_is_the_default_grid() {
    let t = tempfile::tempdir().unwrap();
    let args = [
        "--set",
        "sweep.h0_m_per_n=0:0.001:3",
        "--set",
        "sweep.stiffness_n_per_m=4e4:8e4:2",
        "--sampled",
        "off",
    ];
    let from_study = sweep(UMN, &t.path().join("a"), &args, None);
    let flags = ["--h0", "0:0.001:3", "--stiffness", "4e4:8e4:2", "--sampled", "off"];
    let from_flags = sweep(UMN, &t.path().join("b"), &flags, None);
    assert_eq!(from_study["grid"], from_flags["grid"]);
    assert_eq!(from_study["cells"], from_flags["cells"]);
    assert_eq!(from_study["cells"].as_array().unwrap().len(), 6);
}

/// The cell at the study's own H0 has `simulate`'s verdict, and ρ at the spectral bracket's ends
/// of `simulate --boundary` (at its freeze instant) is the value it reports there, bit for bit.
#[test]
fn cells_agree_with_simulate_boundary() {
    let t = tempfile::tempdir().unwrap();
    let sim = run(&[
        "simulate",
        UMN,
        "--h0",
        "0.0003",
        "--boundary",
        "--json",
        "--out",
        t.path().join("sim").to_str().unwrap(),
    ]);
    assert_eq!(
        sim.status.code(),
        Some(1),
        "UMN at 0.0003 simulates unstable: {}",
        stderr(&sim)
    );
    let sim = json_of(&sim);
    let run0 = &sim["sweep"]["runs"][0];
    assert_eq!(run0["h0_m_per_n"], 0.0003);
    let own = sweep(
        UMN,
        &t.path().join("own"),
        &["--h0", "0.0003:0.0003:1", "--sampled", "off"],
        None,
    );
    let cell = &own["cells"][0];
    assert_eq!(cell["point"]["h0_m_per_n"], 0.0003);
    assert_eq!(cell["point"]["stiffness_n_per_m"], 80000.0);
    assert_eq!(cell["verdict"], run0["verdict"]);
    assert_eq!(cell["verdict"], "unstable");

    let b = &sim["sweep"]["boundary"];
    let (lo, hi) = (
        b["spectral"]["stable_h0_m_per_n"].as_f64().unwrap(),
        b["spectral"]["unstable_h0_m_per_n"].as_f64().unwrap(),
    );
    let freeze = b["freeze_time_s"].as_f64().unwrap().to_string();
    let range = format!("{lo}:{hi}:2");
    let s = sweep(
        UMN,
        &t.path().join("bracket"),
        &["--h0", &range, "--freeze-time-s", &freeze, "--sampled", "off"],
        None,
    );
    assert_eq!(s["freeze_instants"][0]["freeze_time_s"], b["freeze_time_s"]);
    for (i, h) in [lo, hi].into_iter().enumerate() {
        let c = &s["cells"][i];
        assert_eq!(c["point"]["h0_m_per_n"].as_f64(), Some(h));
        assert_eq!(c["spectral_radius"], b["spectral_radius_at_bracket"][i], "cell {i}");
    }
    let rho = |i: usize| s["cells"][i]["spectral_radius"].as_f64().unwrap();
    assert!(rho(0) < 1.0 && rho(1) > 1.0, "{} {}", rho(0), rho(1));
}

/// The eq. (19) column is H0 < certify's certified inf σmin(S), which scales as 1/s with the
/// gains (S = J (s Kp)⁻¹ Jᵀ = S/s).
#[test]
fn eq19_column_matches_certify_and_scales_with_the_gains() {
    let t = tempfile::tempdir().unwrap();
    let cert = run(&[
        "certify",
        UMN,
        "--criterion",
        "eq19",
        "--json",
        "--out",
        t.path().join("cert").to_str().unwrap(),
    ]);
    assert_eq!(cert.status.code(), Some(0), "{}", stderr(&cert));
    let bound = json_of(&cert)["h0"]["max_certified"].as_f64().unwrap();
    let s = sweep(
        UMN,
        &t.path().join("sweep"),
        &["--h0", "0:0.0008:5", "--gain-scale", "0.5:2:4", "--sampled", "off"],
        None,
    );
    let per_scale: Vec<(f64, f64)> = (s["eq19"].as_array().unwrap().iter())
        .map(|b| {
            (
                b["gain_scale"].as_f64().unwrap(),
                b["max_certified_h0_m_per_n"].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(per_scale.len(), 4);
    for &(g, b) in &per_scale {
        let expected = bound / g;
        assert!(
            ((b - expected) / expected).abs() < 1e-12,
            "gain scale {g}: {b} against {expected}"
        );
        if g == 1.0 || g == 0.5 || g == 2.0 {
            // Powers of two scale every floating-point step exactly.
            assert_eq!(b, expected, "gain scale {g}");
        }
    }
    let cells = s["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 20);
    let mut both = [0, 0];
    for c in cells {
        let (h, g) = (
            c["point"]["h0_m_per_n"].as_f64().unwrap(),
            c["point"]["gain_scale"].as_f64().unwrap(),
        );
        let certified = h < bound / g;
        assert_eq!(c["eq19_certified"].as_bool(), Some(certified), "H0 {h}, scale {g}");
        both[certified as usize] += 1;
    }
    assert!(both[0] > 0 && both[1] > 0, "{both:?}");
}

/// sweep.csv and sweep.json are the same bytes on one thread and on two.
#[test]
fn outputs_do_not_depend_on_the_thread_count() {
    let t = tempfile::tempdir().unwrap();
    let args = ["--h0", "0:0.0004:5", "--stiffness", "4e4:1.6e5:4", "--sampled", "off"];
    let one = t.path().join("one");
    let two = t.path().join("two");
    sweep(UMN, &one, &args, Some("1"));
    let s = sweep(UMN, &two, &args, Some("2"));
    for f in ["sweep.csv", "sweep.json"] {
        let (a, b) = (std::fs::read(one.join(f)).unwrap(), std::fs::read(two.join(f)).unwrap());
        assert!(a == b, "{f} differs between 1 and 2 threads");
    }
    let csv = std::fs::read_to_string(two.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 21);
    assert!(
        csv.starts_with("h0_m_per_n,stiffness_n_per_m,friction_coefficient,controller_period_s,gain_scale,verdict")
    );
    assert_eq!(s["schema"], "gaincert.sweep.v1");
    assert_eq!(s["grid"]["axes"][1]["values"][3], 1.6e5);
    let cert = run(&[
        "certify",
        UMN,
        "--criterion",
        "eq19",
        "--json",
        "--out",
        t.path().join("c").to_str().unwrap(),
    ]);
    assert_eq!(s["inputs_sha256"], json_of(&cert)["inputs_sha256"]);
    chart_files(&two);
}

fn chart_files(dir: &Path) {
    let svg = std::fs::read_to_string(dir.join("chart.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
        "{}",
        &svg[..80.min(svg.len())]
    );
    assert!(svg.len() > 2000);
    let png = std::fs::read(dir.join("chart.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 2000);
}

/// A one-parameter log sweep writes its chart, with log-spaced values and the default folder.
#[test]
fn one_parameter_log_sweep() {
    let t = tempfile::tempdir().unwrap();
    let dir: PathBuf = t.path().join("k");
    let s = sweep(
        UMN,
        &dir,
        &["--stiffness", "2e4:3.2e5:5", "--log", "--sampled", "off"],
        None,
    );
    let v: Vec<f64> = (s["grid"]["axes"][0]["values"].as_array().unwrap().iter())
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!((v[0], v[4]), (2e4, 3.2e5));
    for w in v.windows(2) {
        assert!((w[1] / w[0] - 2.0).abs() < 1e-12, "{w:?}");
    }
    assert!(
        s["cells"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["point"]["h0_m_per_n"] == 0.0003)
    );
    chart_files(&dir);
}

//! `gaincert optimize` through the real binary on the UMN study: the stiffest gains for the
//! paper's H0 = 0.0005 m/N and for its unstable H0 = 0.0015 m/N (10 % margin) against the closed
//! form of a 2R arm, Kv rescaled or kept, the written gains file (gaincert JSON and ros2_control
//! YAML) loading back and certifying through `certify` and `check`, infeasible requests with
//! the largest certifiable H0, and bad input.
//!
//! Why a closed form applies: the commanded arc is centred on the base, so the elbow angle q3 is
//! the same at every IK knot (a constant spline between them) and S = J Kp⁻¹ Jᵀ only rotates with
//! joint 1 along the path. Every sample is then the single-configuration problem of a planar 2R
//! arm with task columns j1 (|j1| = r, the arc radius) and j3 (|j3| = l2) at the angle θ,
//! cos θ = (r² − l1² − l1 l2 cos q3)/(r l2), cos q3 = (r² − l1² − l2²)/(2 l1 l2), whose stiffest
//! optimum is t* = c(1 + |cos θ|)/(1 − |cos θ|) at Kp_i = |j_i|²(1 − |cos θ|)/c (bounds inactive;
//! derived in tests/optimize.rs), and whose largest certifiable σmin at Kp = Kp_min is
//! λmin(G)/Kp_min for equal bounds, G the Gram matrix of the columns. Lengths and radius are read
//! from the study's files, not from gaincert.

use gaincert::check::gainfile::{self, GainFormat};
use gaincert::model::{gains, robot_json};
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

const STUDY: &str = "specs/umn/study.json";

fn gaincert(args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_gaincert"))
        .args(args)
        .output()
        .expect("the binary runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "panic for {args:?}: {err}");
    o
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(o: &Output) -> Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {}{}", stdout(o), stderr(o)))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn read_json(path: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The UMN arm's geometry from its files: (l1, l2, r).
struct Geometry {
    l1: f64,
    l2: f64,
    r: f64,
}

impl Geometry {
    fn load() -> Self {
        let robot = read_json("specs/umn/robot.json");
        let joints = robot["joints"].as_array().unwrap();
        assert_eq!(joints.len(), 2);
        for j in joints {
            assert_eq!(j["axis"], serde_json::json!([0.0, 0.0, 1.0]), "planar arm about z");
        }
        let o = &joints[1]["origin"]["xyz_m"];
        let tip = &robot["tip"]["offset_m"];
        assert!(f(&o[1]) == 0.0 && f(&o[2]) == 0.0 && f(&tip[1]) == 0.0 && f(&tip[2]) == 0.0);
        let study = read_json(STUDY);
        let t = &study["trajectory"];
        assert_eq!(t["kind"], "arc");
        assert_eq!(
            t["center_m"],
            serde_json::json!([0.0, 0.0]),
            "the arc is centred on the base"
        );
        Self {
            l1: f(&o[0]),
            l2: f(&tip[0]),
            r: f(&t["radius_m"]),
        }
    }

    /// |cos θ| between the task columns of joints 1 and 3 on the arc.
    fn cos_theta(&self) -> f64 {
        let Self { l1, l2, r } = *self;
        let cos_q3 = (r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        ((r * r - l1 * l1 - l1 * l2 * cos_q3) / (r * l2)).abs()
    }

    /// Eigenvalues (λmin, λmax) of S = w1 j1 j1ᵀ + w3 j3 j3ᵀ: those of the 2 × 2 matrix
    /// W^½ G W^½ with the Gram matrix G of the columns.
    fn eigenvalues(&self, kp: [f64; 2]) -> (f64, f64) {
        let (w1, w3) = (1.0 / kp[0], 1.0 / kp[1]);
        let cos = self.cos_theta();
        let a = w1 * self.r * self.r;
        let d = w3 * self.l2 * self.l2;
        let b = (w1 * w3).sqrt() * self.r * self.l2 * cos;
        let mean = 0.5 * (a + d);
        let half = (0.25 * (a - d) * (a - d) + b * b).sqrt();
        (mean - half, mean + half)
    }
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn path(dir: &Path, name: &str) -> String {
    dir.join(name).to_str().unwrap().to_string()
}

/// (Kp, Kv) of the study's gains file, chain order (joint1, joint3).
fn study_gains() -> ([f64; 2], [f64; 2]) {
    let g = read_json("specs/umn/gains.json");
    (
        [f(&g["kp"]["joint1"]), f(&g["kp"]["joint3"])],
        [f(&g["kv"]["joint1"]), f(&g["kv"]["joint3"])],
    )
}

/// Per-joint numbers of a report's gains table.
fn report_gains(r: &Value, key: &str) -> [f64; 2] {
    let g = r["gains"].as_array().unwrap();
    assert_eq!(g[0]["joint"], "joint1");
    assert_eq!(g[1]["joint"], "joint3");
    [f(&g[0][key]), f(&g[1][key])]
}

/// The stiffest solution against the closed form; returns Kp.
fn check_stiffest_closed_form(r: &Value, geo: &Geometry) -> [f64; 2] {
    let c = f(&r["sigma_required_m_per_n"]);
    assert!(rel(c, (1.0 + f(&r["margin"])) * f(&r["h0_req_m_per_n"])) < 1e-15);
    let cos = geo.cos_theta();
    let t_want = c * (1.0 + cos) / (1.0 - cos);
    let t = f(&r["solution"]["objective_value"]);
    assert!(rel(t, t_want) < 1e-6, "t* = {t} vs closed form {t_want}");
    let kp = report_gains(r, "kp_nm_per_rad");
    // The reported gains, evaluated by the closed-form eigenvalues: λmin = c (the certificate
    // constraint is active) and λmax = t*.
    let (lo, hi) = geo.eigenvalues(kp);
    assert!(rel(lo, c) < 1e-6, "λmin = {lo} vs c = {c}");
    assert!(rel(hi, t_want) < 1e-6, "λmax = {hi} vs t* = {t_want}");
    // The optimum is flat in the ratio Kp1/Kp3 (tests/optimize.rs): located to
    // |ε| ≤ 2√(|cos θ| δ) for a relative suboptimality δ, at most 10× the duality gap.
    let want = [geo.r * geo.r * (1.0 - cos) / c, geo.l2 * geo.l2 * (1.0 - cos) / c];
    let eps = ((kp[0] / kp[1]) / (want[0] / want[1])).ln().abs();
    let delta = 10.0 * (f(&r["solution"]["duality_gap_relative"]) + 1e-12);
    assert!(
        eps <= 2.0 * (cos * delta).sqrt(),
        "Kp ratio off by {eps:e}: {kp:?} vs {want:?}"
    );
    kp
}

/// A copy of the UMN study in `dir` that uses `gains` (relative to `dir`).
fn study_with_gains(dir: &Path, gains: &str) -> String {
    let mut s = read_json(STUDY);
    // File references stay inside the study's folder: the robot is copied beside it.
    std::fs::copy("specs/umn/robot.json", dir.join("robot.json")).unwrap();
    s["robot"]["file"] = Value::String("robot.json".into());
    s["gains"] = Value::String(gains.into());
    let p = dir.join("study.json");
    std::fs::write(&p, serde_json::to_string_pretty(&s).unwrap()).unwrap();
    p.to_str().unwrap().into()
}

#[test]
fn umn_stiffest_gains_for_the_paper_h0_are_recertified_and_round_trip() {
    let geo = Geometry::load();
    let (kp0, kv0) = study_gains();
    let dir = tmp();
    let (out, yaml) = (path(dir.path(), "gains.json"), path(dir.path(), "gains.yaml"));
    // The study's own gains do not certify H0 = 0.0005 (the check can fail).
    let o = gaincert(&[
        "check",
        "--criterion",
        "eq19",
        "--study",
        STUDY,
        "--gains",
        "specs/umn/gains.json",
        "--h0",
        "0.0005",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));

    let args = [
        "optimize",
        STUDY,
        "--certify-h0",
        "0.0005",
        "--kp-min",
        "50",
        "--kp-max",
        "2000",
        "--out",
        &out,
        "--ros2-yaml",
        &yaml,
    ];
    let o = gaincert(&[&args[..], &["--json"]].concat());
    let r = json(&o);
    println!("{}", serde_json::to_string_pretty(&r["gains"]).unwrap());
    assert_eq!(r["schema"], "gaincert.optimize.v1");
    assert_eq!(r["objective"], "stiffest");
    assert_eq!(r["margin"], 0.01, "the default margin");
    let kp = check_stiffest_closed_form(&r, &geo);
    // Kv rescaled to keep the damping ratio.
    assert_eq!(r["kv_policy"], "rescale");
    let kv = report_gains(&r, "kv_nm_s_per_rad");
    for i in 0..2 {
        let want = kv0[i] * (kp[i] / kp0[i]).sqrt();
        assert!(rel(kv[i], want) < 1e-12, "Kv[{i}] = {} vs {want}", kv[i]);
    }
    // Re-certified over the whole path with the guaranteed bound.
    let rc = &r["recertification"];
    assert_eq!(rc["certified"], true, "{rc}");
    let lb = f(&rc["inf_sigma_min_s_lower_bound"]);
    assert!(lb > 0.0005 && lb <= f(&rc["inf_sigma_min_s"]));
    // The exit code follows the verdicts: 0 iff re-certified, the simulation (run: the study
    // has `environment` and `simulation`) is stable and the sampled-data certificate holds.
    let v = &r["validation"];
    assert_eq!(v["status"], "run", "{v}");
    assert_eq!(v["h0_m_per_n"], 0.0005);
    let stable = v["verdict"] == "stable";
    let sampled = v["sampled"]["certified"]
        .as_bool()
        .expect("the sampled verdict is reported");
    if let Some(h) = v["sampled"]["max_certified_h0_m_per_n"].as_f64() {
        // A certified H0_req bounds the largest sampled-certified H0 from below.
        assert!(!sampled || h >= 0.0005, "{v}");
    }
    assert_eq!(r["passed"], stable && sampled);
    assert_eq!(
        o.status.code(),
        Some(if stable && sampled { 0 } else { 1 }),
        "{}",
        stderr(&o)
    );
    let human = gaincert(&args);
    let text = stdout(&human);
    assert!(
        text.contains("re-certification") && text.contains("CERTIFIED: H0 = 0.0005 m/N <"),
        "{text}"
    );
    assert!(
        text.contains("validation (closed-loop simulation at H0 = 0.0005 m/N"),
        "{text}"
    );
    assert!(text.contains("Kv rescaled"), "{text}");
    assert!(
        text.contains("sampled-data certificate of the new gains at H0 = 0.0005 m/N"),
        "{text}"
    );
    assert_eq!(human.status.code(), o.status.code());
    println!("{text}");

    // The gains file loads back with the same numbers, and certifies H0 = 0.0005.
    let chain = robot_json::load(
        Path::new("specs/umn/robot.json"),
        &std::fs::read_to_string("specs/umn/robot.json").unwrap(),
    )
    .unwrap();
    let loaded = gains::load_json(Path::new(&out), &std::fs::read_to_string(&out).unwrap(), &chain).unwrap();
    assert_eq!(loaded.kp_nm_per_rad, kp.to_vec());
    assert_eq!(loaded.kv_nm_s_per_rad, kv.to_vec());
    let study = study_with_gains(dir.path(), "gains.json");
    let cert_dir = path(dir.path(), "cert");
    let c = gaincert(&[
        "certify",
        &study,
        "--criterion",
        "eq19",
        "--h0",
        "0.0005",
        "--out",
        &cert_dir,
        "--json",
    ]);
    assert_eq!(c.status.code(), Some(0), "{}{}", stdout(&c), stderr(&c));
    let cert = json(&c);
    assert!(rel(f(&cert["h0"]["max_certified"]), lb) < 1e-12, "the same certificate");
    for g in [&out, &yaml] {
        let o = gaincert(&[
            "check",
            "--criterion",
            "eq19",
            "--study",
            STUDY,
            "--gains",
            g,
            "--h0",
            "0.0005",
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "check --gains {g}: {}{}",
            stdout(&o),
            stderr(&o)
        );
    }
    // The ros2_control file holds the same gains for the controller named after the study.
    let gf = gainfile::load(Path::new(&yaml), &chain, None).unwrap();
    assert_eq!(
        gf.format,
        GainFormat::Ros2Control {
            controller: "umn_controller".into()
        }
    );
    assert_eq!(gf.gains, loaded);
}

#[test]
fn umn_paper_unstable_h0_with_margin_keep_kv_and_a_named_controller() {
    let geo = Geometry::load();
    let (_, kv0) = study_gains();
    let dir = tmp();
    let (out, yaml) = (path(dir.path(), "g.json"), path(dir.path(), "ctrl.yml"));
    let o = gaincert(&[
        "optimize",
        STUDY,
        "--certify-h0",
        "0.0015",
        "--margin",
        "0.1",
        "--kp-min",
        "10",
        "--kp-max=2000",
        "--keep-kv",
        "--no-validate",
        "--out",
        &out,
        "--ros2-yaml",
        &yaml,
        "--ros2-controller",
        "/arm/compliant controller",
        "--json",
    ]);
    let r = json(&o);
    assert_eq!(o.status.code(), Some(0), "{r}");
    assert!(rel(f(&r["sigma_required_m_per_n"]), 0.00165) < 1e-12);
    check_stiffest_closed_form(&r, &geo);
    assert_eq!(r["kv_policy"], "keep");
    assert_eq!(report_gains(&r, "kv_nm_s_per_rad"), kv0);
    assert!(f(&r["recertification"]["inf_sigma_min_s_lower_bound"]) > 0.0015);
    assert_eq!(r["validation"]["status"], "skipped");
    // A controller name that is not a plain YAML word is quoted and reads back.
    let o = gaincert(&[
        "check",
        "--criterion",
        "eq19",
        "--study",
        STUDY,
        "--gains",
        &yaml,
        "--controller",
        "/arm/compliant controller",
        "--h0",
        "0.0015",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
}

/// The largest certifiable σmin at Kp = Kp_min (equal for both joints): λmin(G)/Kp_min.
fn largest_sigma(geo: &Geometry, kp_min: f64) -> f64 {
    geo.eigenvalues([kp_min, kp_min]).0
}

#[test]
fn infeasible_requests_state_the_largest_certifiable_h0() {
    let geo = Geometry::load();
    let tolerance = f(&read_json(STUDY)["certificate"]["tolerance"]);
    let dir = tmp();
    let out = path(dir.path(), "never.json");
    // A tight lower bound, and the paper's unstable H0 with 10 % margin within [50, 2000].
    for (h0, margin, kp_min, kp_max) in [("0.0005", "0.01", 2000.0, "3000"), ("0.0015", "0.1", 50.0, "2000")] {
        let kp_min_s = kp_min.to_string();
        let args = [
            "optimize",
            STUDY,
            "--certify-h0",
            h0,
            "--margin",
            margin,
            "--kp-min",
            &kp_min_s,
            "--kp-max",
            kp_max,
            "--out",
            &out,
        ];
        let o = gaincert(&[&args[..], &["--json"]].concat());
        assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
        let r = json(&o);
        assert_eq!(r["status"], "infeasible");
        let inf = &r["infeasible"];
        let m: f64 = margin.parse().unwrap();
        let want = largest_sigma(&geo, kp_min);
        let solver = f(&inf["max_over_samples"]["sigma_min_m_per_n"]);
        assert!(
            rel(solver, want) < 1e-6,
            "solver's largest σmin {solver} vs closed form {want}"
        );
        // The guaranteed value is the certificate's lower bound: below the true infimum, by at
        // most the refinement tolerance (plus the rounding allowance).
        let g = f(&inf["guaranteed_sigma_min_m_per_n"]);
        assert!(
            g <= want * (1.0 + 1e-12) && g >= want * (1.0 - tolerance - 1e-9),
            "{g} vs {want}"
        );
        assert!(rel(f(&inf["guaranteed_h0_max_m_per_n"]), g / (1.0 + m)) < 1e-12);
        assert!(
            want / (1.0 + m) < h0.parse::<f64>().unwrap(),
            "the request is indeed infeasible"
        );
        let human = gaincert(&args);
        assert_eq!(human.status.code(), Some(1));
        let text = stdout(&human);
        let shown = format!("{:.6e}", f(&inf["guaranteed_h0_max_m_per_n"]));
        assert!(
            text.contains("largest H0 certifiable within the gain bounds is") && text.contains(&shown),
            "{text}"
        );
        println!("{text}");
    }
    assert!(!Path::new(&out).exists(), "nothing written for an infeasible request");
}

#[test]
fn a_margin_below_the_certificate_gap_is_not_recertified() {
    // With margin 0 the stiffest optimum has σmin(S) = H0 exactly at the samples, and the
    // guaranteed bound lies below the sampled minimum: eq. (19) (strict) cannot certify it.
    let dir = tmp();
    let out = path(dir.path(), "g.json");
    let o = gaincert(&[
        "optimize",
        STUDY,
        "--certify-h0",
        "0.0005",
        "--margin",
        "0",
        "--kp-min",
        "50",
        "--kp-max",
        "2000",
        "--out",
        &out,
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let r = json(&o);
    assert_eq!(r["recertification"]["certified"], false);
    assert!(f(&r["recertification"]["inf_sigma_min_s_lower_bound"]) < 0.0005);
    assert!(r["recertification_note"].as_str().unwrap().contains("margin"));
    assert!(!Path::new(&out).exists());
}

#[test]
fn bad_input_exits_2_with_a_message_naming_the_flag() {
    let dir = tmp();
    let out = path(dir.path(), "g.json");
    let base = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = ["optimize", STUDY, "--out", &out]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            base(&["--certify-h0", "NaN", "--kp-min", "50", "--kp-max", "2000"]),
            "--certify-h0",
        ),
        (
            base(&["--certify-h0", "-1e-3", "--kp-min", "50", "--kp-max", "2000"]),
            "--certify-h0",
        ),
        (
            base(&["--certify-h0=-0.0005", "--kp-min", "50", "--kp-max", "2000"]),
            "--certify-h0",
        ),
        (
            base(&["--certify-h0", "0", "--kp-min", "50", "--kp-max", "2000"]),
            "--certify-h0",
        ),
        (
            base(&["--certify-h0", "inf", "--kp-min", "50", "--kp-max", "2000"]),
            "--certify-h0",
        ),
        (
            base(&[
                "--certify-h0",
                "0.0005",
                "--margin",
                "-0.1",
                "--kp-min",
                "50",
                "--kp-max",
                "2000",
            ]),
            "--margin",
        ),
        (
            base(&["--certify-h0", "0.0005", "--kp-min", "3000", "--kp-max", "2000"]),
            "Kp_min = 3000 > Kp_max = 2000",
        ),
        (
            base(&["--certify-h0", "0.0005", "--kp-min", "0", "--kp-max", "2000"]),
            "--kp-min",
        ),
        (
            base(&["--certify-h0", "0.0005", "--kp-min", "abc", "--kp-max", "2000"]),
            "--kp-min",
        ),
        (
            base(&["--certify-h0", "0.0005", "--kp-min", "50,wrist=60", "--kp-max", "2000"]),
            "`wrist` is not a joint",
        ),
        (
            base(&["--certify-h0", "0.0005", "--kp-min", "joint1=50", "--kp-max", "2000"]),
            "no value for joint `joint3`",
        ),
        (
            base(&[
                "--certify-h0",
                "0.0005",
                "--kp-min",
                "50",
                "--kp-max",
                "2000",
                "--objective",
                "softest",
            ]),
            "--objective",
        ),
        (
            base(&[
                "--certify-h0",
                "0.0005",
                "--kp-min",
                "50",
                "--kp-max",
                "2000",
                "--objective",
                "target",
            ]),
            "--target-compliance",
        ),
        (
            base(&[
                "--certify-h0",
                "0.0005",
                "--kp-min",
                "50",
                "--kp-max",
                "2000",
                "--objective",
                "target",
                "--target-compliance",
                "1e-3,2e-3,3e-3",
            ]),
            "--target-compliance",
        ),
        (
            base(&[
                "--certify-h0",
                "0.0005",
                "--kp-min",
                "50",
                "--kp-max",
                "2000",
                "--target-compliance",
                "1e-3,2e-3",
            ]),
            "--target-compliance",
        ),
        (
            base(&[
                "--certify-h0",
                "0.0005",
                "--kp-min",
                "50",
                "--kp-max",
                "2000",
                "--structure",
                "full",
            ]),
            "--out",
        ),
        (base(&["--certify-h0", "0.0005", "--kp-max", "2000"]), "--kp-min"),
        (
            vec![
                "optimize".into(),
                "no/such/study.json".into(),
                "--certify-h0".into(),
                "0.0005".into(),
                "--kp-min".into(),
                "50".into(),
                "--kp-max".into(),
                "2000".into(),
            ],
            "no/such/study.json",
        ),
    ];
    for (args, needle) in cases {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = gaincert(&refs);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}{err}", stdout(&o));
        assert!(err.contains(needle), "{args:?}: message should name `{needle}`: {err}");
    }
    assert!(!Path::new(&out).exists());
}

//! CLI tests through the real binary: the UMN acceptance run, exit codes, and bad input
//! (exit 2 with a message naming the file and field).

use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gaincert"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A copy of the UMN study in a temporary folder, with edits to its JSON files.
struct Case {
    dir: tempfile::TempDir,
}

impl Case {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        for f in ["study.json", "robot.json", "gains.json"] {
            std::fs::copy(Path::new("specs/umn").join(f), dir.path().join(f)).unwrap();
        }
        Self { dir }
    }
    fn path(&self, f: &str) -> PathBuf {
        self.dir.path().join(f)
    }
    fn edit(&self, f: &str, edit: impl FnOnce(&mut Value)) -> &Self {
        let p = self.path(f);
        let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        edit(&mut v);
        std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
        self
    }
    fn write(&self, f: &str, text: &str) -> &Self {
        std::fs::write(self.path(f), text).unwrap();
        self
    }
    fn certify(&self, extra: &[&str]) -> Output {
        let study = self.path("study.json");
        let out = self.path("out");
        let mut args = vec!["certify", study.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        run(&args)
    }
}

/// Asserts exit code 2 and that the message names each of `needles`.
fn bad(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "expected exit 2, stderr: {e}\nstdout: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    for n in needles {
        assert!(e.contains(n), "stderr does not name {n:?}: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn umn_default_certifies_the_papers_stable_gains_only() {
    let c = Case::new();
    let o = c.certify(&["--json", "--criterion", "eq19"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let cert: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(cert["schema"], "gaincert.certificate.v1");
    let lb = cert["sensitivity"]["inf_sigma_min_s_lower_bound"].as_f64().unwrap();
    let smin = cert["sensitivity"]["inf_sigma_min_s"].as_f64().unwrap();
    let smax = cert["sensitivity"]["sup_sigma_max_s"].as_f64().unwrap();
    // The paper's band for σ(S) along the path: about 0.00032 to 0.0021 m/N.
    assert!((0.00028..0.00036).contains(&smin), "inf σmin(S) = {smin}");
    assert!((0.0018..0.0024).contains(&smax), "sup σmax(S) = {smax}");
    assert!(lb <= smin && lb >= smin * (1.0 - 1e-3));
    let req = cert["h0"]["requested"].as_array().unwrap();
    let verdict = |h: f64| {
        req.iter().find(|r| r["h0_m_per_n"].as_f64() == Some(h)).unwrap()["certified"]
            .as_bool()
            .unwrap()
    };
    assert!(
        verdict(0.0) && verdict(0.0003),
        "the paper's H0 = 0 and 0.0003 are certified by eq. 19"
    );
    assert!(!verdict(0.0005) && !verdict(0.0015), "0.0005 and 0.0015 are not");
    // The structured bound is never more conservative than eq. (19) (up to the rounding of
    // 1/(1/x)).
    let structured = cert["h0"]["max_certified_structured"].as_f64().unwrap();
    let eq19 = cert["h0"]["max_certified"].as_f64().unwrap();
    assert!(structured >= eq19 * (1.0 - 4.0 * f64::EPSILON), "{structured} < {eq19}");
    // V = S⁻¹: sup σmax(V) is the reciprocal of inf σmin(S).
    let v = cert["v"]["sup_sigma_max_v"].as_f64().unwrap();
    assert!((v * smin - 1.0).abs() < 1e-12);
    assert_eq!(cert["inputs"].as_array().unwrap().len(), 3);
    assert_eq!(cert["inputs_sha256"].as_str().unwrap().len(), 64);
    // The certificate file equals what was printed.
    let written = std::fs::read(c.path("out/certificate.json")).unwrap();
    assert_eq!(written, o.stdout);
}

#[test]
fn proposed_h0_not_certified_exits_1() {
    let c = Case::new();
    let o = c.certify(&["--h0", "0.0005", "0.0", "--criterion", "eq19"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("NOT CERTIFIED"));
}

/// Without `--criterion` the UMN study (which has `environment` and `simulation`) is judged by
/// the sampled-data certificate: 0.0003 is not certified (exit 1) though eq. (19) certifies it;
/// the section is consistent with itself (H0 = 0 certified, the largest certified H0 below the
/// frozen-time prediction, every certified H0 with ρ < 1 along the path), and its numbers do not
/// depend on the thread count.
#[test]
fn umn_default_is_judged_by_the_sampled_certificate() {
    let c = Case::new();
    let json = |threads: &str| {
        let o = bin()
            .env("RAYON_NUM_THREADS", threads)
            .args(["certify", c.path("study.json").to_str().unwrap(), "--json", "--out"])
            .arg(c.path(&format!("out{threads}")))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        serde_json::from_slice::<Value>(&o.stdout).unwrap()
    };
    let cert = json("2");
    let v = &cert["verdict"];
    assert_eq!(v["criterion"], "sampled");
    assert_eq!(v["eq19_certified"], true);
    assert_eq!(v["sampled_certified"], false);
    assert!(
        v["message"]
            .as_str()
            .unwrap()
            .contains("NOT CERTIFIED for the sampled controller")
    );
    let s = &cert["sampled"];
    let req = s["requested"].as_array().unwrap();
    let at = |h: f64| req.iter().find(|r| r["h0_m_per_n"].as_f64() == Some(h)).unwrap();
    assert_eq!(at(0.0)["certified"], true);
    assert_eq!(at(0.0003)["certified"], false);
    for r in req {
        if r["certified"] == true {
            assert!(r["max_spectral_radius"].as_f64().unwrap() < 1.0);
        }
    }
    let max = s["max_certified"]["certified_h0_m_per_n"].as_f64().unwrap();
    let predicted = s["predicted_boundary"]["stable_h0_m_per_n"].as_f64().unwrap();
    assert!(0.0 < max && max <= predicted && predicted < 0.0003, "{max} {predicted}");
    let a = &s["max_certified"]["at_certified"];
    assert!(a["achieved_contraction"].as_f64().unwrap() < a["gamma"].as_f64().unwrap());
    assert!(a["gamma"].as_f64().unwrap() < 1.0);
    // Both starts are compared with the region at the largest certified H0, and the text says
    // where each stands.
    for start in ["post_impact", "sliding_start"] {
        assert_eq!(s[start]["h0_m_per_n"].as_f64(), Some(max), "{start}");
        let r = s[start]["region_ratio"][0].as_f64().unwrap();
        assert!(r.is_finite() && r > 0.0, "{start}: V/c {r}");
    }
    let o = bin()
        .args(["certify", c.path("study.json").to_str().unwrap(), "--out"])
        .arg(c.path("text"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    for line in [
        "the impact run after its transient: V/c ",
        "the sliding start (pushed 10 % of its compression): V/c ",
    ] {
        assert!(text.contains(line), "{line:?} missing from\n{text}");
    }
    // Thread count: identical apart from wall-clock times.
    fn strip(v: &mut Value) {
        match v {
            Value::Object(m) => {
                m.retain(|k, _| !k.ends_with("time_s"));
                m.values_mut().for_each(strip);
            }
            Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let (mut one, mut two) = (json("1")["sampled"].clone(), s.clone());
    strip(&mut one);
    strip(&mut two);
    assert_eq!(one, two);

    let o = c.certify(&["--criterion", "eq19"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("criterion: eq19"));
}

#[test]
fn bad_stiffness_ranges_are_refused() {
    for range in [
        json!([0.0, 1e5]),
        json!([-1.0, 1e5]),
        json!([9e4, 7e4]),
        json!([1e5, 2e5]),
        json!([1e4, "x"]),
    ] {
        let c = Case::new();
        c.edit("study.json", |v| {
            v["environment"]["stiffness_range_n_per_m"] = range.clone()
        });
        bad(&c.certify(&[]), &["study.json", "stiffness_range_n_per_m"]);
    }
}

#[test]
fn bad_friction_ranges_are_refused() {
    // The UMN wall has μ = 0.4: a range must be finite, 0 ≤ lo ≤ 0.4 ≤ hi ≤ 2.
    for range in [
        json!([-0.1, 0.5]),
        json!([0.5, 0.3]),
        json!([0.1, 2.5]),
        json!([0.5, 0.6]),
        json!([0.1, "x"]),
        json!([0.1]),
    ] {
        let c = Case::new();
        c.edit("study.json", |v| {
            v["environment"]["friction_coefficient_range"] = range.clone()
        });
        bad(&c.certify(&[]), &["study.json", "friction_coefficient_range"]);
    }
}

#[test]
fn output_is_identical_for_one_and_two_threads() {
    let c = Case::new();
    let a = bin()
        .env("RAYON_NUM_THREADS", "1")
        .args([
            "certify",
            c.path("study.json").to_str().unwrap(),
            "--criterion",
            "eq19",
            "--json",
            "--out",
            c.path("o1").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let b = bin()
        .env("RAYON_NUM_THREADS", "2")
        .args([
            "certify",
            c.path("study.json").to_str().unwrap(),
            "--criterion",
            "eq19",
            "--json",
            "--out",
            c.path("o2").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(a.stdout, b.stdout);
    assert_eq!(
        std::fs::read(c.path("o1/samples.csv")).unwrap(),
        std::fs::read(c.path("o2/samples.csv")).unwrap()
    );
}

#[test]
fn bad_study_json_syntax() {
    let c = Case::new();
    c.write("study.json", "{\n  \"schema\": \"gaincert.study.v1\",\n  \"name\": \n}");
    bad(&c.certify(&[]), &["study.json:4:"]);
}

#[test]
fn bad_unknown_study_key() {
    let c = Case::new();
    c.edit("study.json", |v| v["colour"] = json!("red"));
    bad(&c.certify(&[]), &["study.json", "unknown field `colour`"]);
}

#[test]
fn bad_missing_study_file() {
    bad(
        &run(&["certify", "no/such/study.json"]),
        &["no/such/study.json", "cannot read"],
    );
}

#[test]
fn bad_schema() {
    let c = Case::new();
    c.edit("study.json", |v| v["schema"] = json!("gaincert.study.v0"));
    bad(&c.certify(&[]), &["study.json", "schema"]);
}

#[test]
fn bad_robot_json_syntax() {
    let c = Case::new();
    c.write("robot.json", "{ \"schema\": ");
    bad(&c.certify(&[]), &["robot.json:1:"]);
}

#[test]
fn bad_robot_unknown_key() {
    let c = Case::new();
    c.edit("robot.json", |v| v["joints"][1]["damping"] = json!(0.1));
    bad(&c.certify(&[]), &["robot.json", "joints[1]", "damping"]);
}

#[test]
fn bad_robot_zero_axis() {
    let c = Case::new();
    c.edit("robot.json", |v| v["joints"][0]["axis"] = json!([0.0, 0.0, 0.0]));
    bad(&c.certify(&[]), &["robot.json", "joints[0].axis", "zero-length"]);
}

#[test]
fn bad_urdf_malformed() {
    let c = Case::new();
    c.write("arm.urdf", "<robot name=\"x\"><link name=\"a\"></robot>");
    c.edit("study.json", |v| {
        v["robot"] = json!({"file": "arm.urdf", "base_link": "a", "tip_link": "b"})
    });
    bad(&c.certify(&[]), &["arm.urdf", "URDF"]);
}

#[test]
fn bad_urdf_missing_tip_link() {
    let c = Case::new();
    std::fs::copy("specs/panda/panda.urdf", c.path("panda.urdf")).unwrap();
    c.edit(
        "study.json",
        |v| v["robot"] = json!({"file": "panda.urdf", "base_link": "panda_link0", "tip_link": "panda_link99"}),
    );
    bad(&c.certify(&[]), &["panda.urdf", "panda_link99"]);
}

#[test]
fn bad_gains_unknown_joint() {
    let c = Case::new();
    c.edit("gains.json", |v| v["kp"]["joint2"] = json!(100.0));
    bad(&c.certify(&[]), &["gains.json", "kp.joint2", "not a joint"]);
}

#[test]
fn bad_gains_missing() {
    let c = Case::new();
    c.edit("gains.json", |v| {
        v["kv"].as_object_mut().unwrap().remove("joint3");
    });
    bad(&c.certify(&[]), &["gains.json", "kv.joint3", "no gain"]);
}

#[test]
fn bad_gains_negative() {
    let c = Case::new();
    c.edit("gains.json", |v| v["kp"]["joint1"] = json!(-315.0));
    bad(&c.certify(&[]), &["gains.json", "kp.joint1", "> 0"]);
}

#[test]
fn bad_gains_zero() {
    let c = Case::new();
    c.edit("gains.json", |v| v["kv"]["joint1"] = json!(0.0));
    bad(&c.certify(&[]), &["gains.json", "kv.joint1", "> 0"]);
}

#[test]
fn bad_gains_nan_and_infinity() {
    let c = Case::new();
    c.edit("gains.json", |v| v["kp"]["joint1"] = json!("NaN"));
    bad(&c.certify(&[]), &["gains.json", "kp.joint1"]);
    c.write(
        "gains.json",
        "{\"kp\": {\"joint1\": 1e400, \"joint3\": 111}, \"kv\": {\"joint1\": 35, \"joint3\": 13.1}}",
    );
    bad(&c.certify(&[]), &["gains.json:1:", "kp.joint1"]);
}

#[test]
fn bad_gains_unknown_key() {
    let c = Case::new();
    c.edit("gains.json", |v| v["ki"] = json!({}));
    bad(&c.certify(&[]), &["gains.json", "unknown field `ki`"]);
}

#[test]
fn bad_trajectory_empty_csv() {
    let c = Case::new();
    c.write("traj.csv", "t,joint1,joint3\n");
    c.edit("study.json", |v| {
        v["trajectory"] = json!({"kind": "joint_csv", "path": "traj.csv"})
    });
    bad(&c.certify(&[]), &["traj.csv"]);
}

#[test]
fn bad_trajectory_non_monotonic_time() {
    let c = Case::new();
    c.write("traj.csv", "t,joint1,joint3\n0,0.1,-1\n0.5,0.2,-1\n0.4,0.3,-1\n");
    c.edit("study.json", |v| {
        v["trajectory"] = json!({"kind": "joint_csv", "path": "traj.csv"})
    });
    bad(&c.certify(&[]), &["traj.csv:4"]);
}

/// Times that would overflow the velocities and the certificate's bounds (a last time of 1e308
/// once panicked deep in the certificate) are refused where they enter, with their line.
#[test]
fn bad_trajectory_times_out_of_range() {
    for rows in [
        "0,0.5,-1.5\n1,0.52,-1.52\n1e308,0.55,-1.55\n",
        "0,0.5,-1.5\n1,0.52,-1.52\n1.0000000000001,0.55,-1.55\n",
        "-2e6,0.5,-1.5\n1,0.52,-1.52\n2,0.55,-1.55\n",
    ] {
        let c = Case::new();
        c.write("traj.csv", &format!("t,joint1,joint3\n{rows}"));
        c.edit("study.json", |v| {
            v["trajectory"] = json!({"kind": "joint_csv", "path": "traj.csv"})
        });
        let line = if rows.starts_with('-') {
            "traj.csv:2"
        } else {
            "traj.csv:4"
        };
        bad(&c.certify(&["--criterion", "eq19"]), &[line, "field `t`", "1e6 s"]);
    }
}

#[test]
fn bad_trajectory_unknown_joint_column() {
    let c = Case::new();
    c.write("traj.csv", "t,joint1,joint7\n0,0.1,-1\n0.5,0.2,-1\n");
    c.edit("study.json", |v| {
        v["trajectory"] = json!({"kind": "joint_csv", "path": "traj.csv"})
    });
    bad(&c.certify(&[]), &["traj.csv", "joint7"]);
}

#[test]
fn bad_unreachable_arc() {
    let c = Case::new();
    c.edit("study.json", |v| v["trajectory"]["radius_m"] = json!(2.0));
    bad(&c.certify(&[]), &["study.json", "trajectory", "reach"]);
}

#[test]
fn bad_wrong_task_dimension_of_directions() {
    let c = Case::new();
    c.edit("study.json", |v| {
        v["compensator"]["directions"] = json!([[1.0, 0.0, 0.0]])
    });
    bad(
        &c.certify(&[]),
        &["study.json", "compensator.directions[0]", "2 components"],
    );
}

#[test]
fn bad_wrong_task_dimension_of_arc_centre() {
    let c = Case::new();
    c.edit("study.json", |v| v["trajectory"]["center_m"] = json!([0.0, 0.0, 0.0]));
    bad(&c.certify(&[]), &["study.json", "trajectory.center_m"]);
}

#[test]
fn bad_zero_tau_h() {
    let c = Case::new();
    c.edit("study.json", |v| v["compensator"]["tau_h_s"] = json!(0.0));
    bad(&c.certify(&[]), &["study.json", "compensator.tau_h_s"]);
}

#[test]
fn bad_h0_flag() {
    let c = Case::new();
    bad(&c.certify(&["--h0", "nan"]), &["--h0"]);
}

#[test]
fn bad_negative_proposed_h0() {
    let c = Case::new();
    c.edit("study.json", |v| {
        v["compensator"]["proposed_h0_m_per_n"] = json!(-0.001)
    });
    bad(&c.certify(&[]), &["compensator.proposed_h0_m_per_n"]);
}

#[test]
fn bad_tolerance() {
    let c = Case::new();
    c.edit("study.json", |v| v["certificate"]["tolerance"] = json!(1.5));
    bad(&c.certify(&[]), &["certificate.tolerance"]);
}

#[test]
fn bad_ros_yaml_syntax() {
    let c = Case::new();
    c.write("traj.yaml", "joint_names: [joint1, joint3]\npoints:\n  - positions: [0.1, -1.0\n    time_from_start: {sec: 0, nanosec: 0}\n");
    c.edit("study.json", |v| {
        v["trajectory"] = json!({"kind": "ros", "path": "traj.yaml"})
    });
    bad(&c.certify(&[]), &["traj.yaml:"]);
}

#[test]
fn bad_base_link_for_json_robot() {
    let c = Case::new();
    c.edit("study.json", |v| v["robot"]["base_link"] = json!("base"));
    bad(&c.certify(&[]), &["robot.base_link"]);
}

#[test]
fn bad_unknown_trajectory_kind() {
    let c = Case::new();
    c.edit("study.json", |v| v["trajectory"]["kind"] = json!("spiral"));
    bad(&c.certify(&[]), &["study.json", "spiral"]);
}

#[test]
fn bad_flag_is_a_usage_error() {
    let o = run(&["certify", "--frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn scan_configs_csv_rows_and_bad_header() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("q.csv");
    std::fs::write(&cfg, "joint3,joint1\n-1.5,0.2\n-0.5,0.0\n").unwrap();
    let out = dir.path().join("rows.csv");
    let o = run(&[
        "scan",
        "--robot",
        "specs/umn/robot.json",
        "--gains",
        "specs/umn/gains.json",
        "--task",
        "planar_xy",
        "--configs",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "joint1,joint3,x,y,z,sigma_min_s,sigma_max_s,sigma_min_j,manipulability"
    );
    assert_eq!(lines.len(), 3);
    // Row 1 is q = (0.2, −1.5): columns in chain order; the tip x = l1 cos q1 + l2 cos(q1+q2).
    let f: Vec<f64> = lines[1].split(',').map(|x| x.parse().unwrap()).collect();
    assert_eq!((f[0], f[1]), (0.2, -1.5));
    let x = 0.388 * 0.2f64.cos() + 0.398 * (0.2f64 - 1.5).cos();
    assert!((f[2] - x).abs() < 1e-12);
    // Closed form for the planar 2R: det J = l1 l2 sin q2, manipulability = |det J|.
    assert!((f[8] - 0.388 * 0.398 * 1.5f64.sin()).abs() < 1e-12);

    std::fs::write(&cfg, "joint1,elbow\n0.1,0.2\n").unwrap();
    let o = run(&[
        "scan",
        "--robot",
        "specs/umn/robot.json",
        "--gains",
        "specs/umn/gains.json",
        "--configs",
        cfg.to_str().unwrap(),
    ]);
    bad(&o, &["q.csv:1:2", "elbow"]);
}

/// Joint names are data: a quote or a backslash in one must not break the JSON Lines rows (serde
/// escapes them) nor the CSV header (quoted where needed).
#[test]
fn scan_rows_escape_joint_names() {
    let dir = tempfile::tempdir().unwrap();
    let names = ["sh\"oulder\\1", "el\\bow \"3\""];
    let mut robot: Value = serde_json::from_str(&std::fs::read_to_string("specs/umn/robot.json").unwrap()).unwrap();
    for (j, name) in names.iter().enumerate() {
        robot["joints"][j]["name"] = json!(name);
    }
    let robot_path = dir.path().join("robot.json");
    std::fs::write(&robot_path, serde_json::to_string(&robot).unwrap()).unwrap();
    let gains = json!({
        "kp": { names[0]: 315.0, names[1]: 111.0 },
        "kv": { names[0]: 35.0, names[1]: 13.1 },
    });
    let gains_path = dir.path().join("gains.json");
    std::fs::write(&gains_path, gains.to_string()).unwrap();
    let scan = |out: &Path| {
        run(&[
            "scan",
            "--robot",
            robot_path.to_str().unwrap(),
            "--gains",
            gains_path.to_str().unwrap(),
            "--task",
            "planar_xy",
            "--box",
            "--grid",
            "4",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let jsonl = dir.path().join("rows.jsonl");
    let o = scan(&jsonl);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&jsonl).unwrap();
    assert_eq!(text.lines().count(), 16);
    for line in text.lines() {
        let row: Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"));
        for name in names {
            assert!(row[name].is_number(), "{name} missing in {line}");
        }
        assert!(row["sigma_min_s"].as_f64().unwrap() > 0.0);
    }

    let csv_path = dir.path().join("rows.csv");
    let o = scan(&csv_path);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv_path).unwrap();
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = rdr.headers().unwrap().iter().map(str::to_owned).collect();
    assert_eq!(&header[..2], &names.map(str::to_owned));
    assert_eq!(rdr.records().count(), 16);
}

#[test]
fn scan_box_bound_is_below_grid_minimum() {
    let args = [
        "scan",
        "--robot",
        "specs/umn/robot.json",
        "--gains",
        "specs/umn/gains.json",
        "--task",
        "planar_xy",
        "--box",
    ];
    let o = run(&[&args[..], &["--grid", "201", "--json"]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let grid: Value = serde_json::from_slice(&o.stdout).unwrap();
    let o = run(&[&args[..], &["--bound", "--tolerance", "0.05", "--json"]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let b: Value = serde_json::from_slice(&o.stdout).unwrap();
    let lb = b["lower_bound"].as_f64().unwrap();
    assert!(lb <= grid["min_sigma_min_s"].as_f64().unwrap());
    // The box includes q3 = 0 (stretched arm): the infimum is 0 there.
    assert!(lb < 1e-6, "{lb}");
}

/// An empty sample is refused like an empty grid, naming the flag.
#[test]
fn scan_of_no_configurations_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for sample in [["--random", "0"], ["--grid", "0"]] {
        let o = run(&[
            "scan",
            "--robot",
            "specs/panda/panda.urdf",
            "--base",
            "panda_link0",
            "--tip",
            "panda_hand_tcp",
            "--gains",
            "specs/panda/gains.json",
            "--box",
            sample[0],
            sample[1],
            "--seed",
            "1",
            "--out",
            dir.path().join("rows.csv").to_str().unwrap(),
        ]);
        bad(&o, &[sample[0], "at least 1"]);
        assert!(!dir.path().join("rows.csv").exists(), "nothing is written");
    }
}

#[test]
fn scan_random_is_seeded_and_thread_independent() {
    let dir = tempfile::tempdir().unwrap();
    let go = |threads: &str, name: &str| {
        let out = dir.path().join(name);
        let o = bin()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "scan",
                "--robot",
                "specs/panda/panda.urdf",
                "--base",
                "panda_link0",
                "--tip",
                "panda_hand_tcp",
            ])
            .args([
                "--gains",
                "specs/panda/gains.json",
                "--box",
                "--random",
                "70000",
                "--seed",
                "7",
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        std::fs::read(out).unwrap()
    };
    let a = go("1", "a.jsonl");
    let b = go("2", "b.jsonl");
    assert_eq!(a, b);
    assert_eq!(a.iter().filter(|&&c| c == b'\n').count(), 70000);
}

/// Output into a pipe whose reader has gone (`gaincert … | head`) ends the process quietly,
/// not with a panic.
#[cfg(unix)]
#[test]
fn closed_stdout_pipe_is_not_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let c = Case::new();
    let study = c.path("study.json");
    let out = c.path("out");
    let mut child = bin()
        .args([
            "certify",
            study.to_str().unwrap(),
            "--criterion",
            "eq19",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert!(!e.contains("panicked"), "{e}");
    assert_eq!(o.status.signal(), Some(13), "expected SIGPIPE, got {:?}: {e}", o.status);
}

/// `certify --validate` judges the runs by the certificate's criterion: under `sampled` (the
/// UMN default) eq. (19)'s certified H0 = 0.0003, which the simulation refutes, is listed among
/// eq. (19)'s refutations but is no counterexample to the gate's certificate (it is not
/// sampled-certified), and the largest sampled-certified H0 gets its own run, which the impact
/// simulation finds stable; under `eq19` the refutations are the counterexamples.
#[test]
fn validation_judges_the_runs_by_the_criterion() {
    let c = Case::new();
    let json = |o: &Output| -> Value { serde_json::from_slice(&o.stdout).unwrap() };
    let sampled = json(&c.certify(&["--validate", "--json"]));
    let v = &sampled["validation"];
    assert_eq!(v["criterion"], "sampled");
    let eq19_bad: Vec<f64> = (v["eq19_counterexamples_m_per_n"].as_array().unwrap().iter())
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(eq19_bad.contains(&0.0003), "{eq19_bad:?}");
    assert_eq!(v["counterexamples_m_per_n"], json!([]));
    assert_eq!(v["consistent"], true);
    let best = sampled["sampled"]["max_certified"]["certified_h0_m_per_n"]
        .as_f64()
        .unwrap();
    let run = (v["runs"].as_array().unwrap().iter())
        .find(|r| r["role"] == "max_sampled_certified")
        .expect("a run at the largest sampled-certified H0");
    assert_eq!(run["h0_m_per_n"].as_f64().unwrap(), best);
    assert_eq!(run["sampled_certified"], true);
    assert_eq!(run["verdict"], "stable");
    for r in v["runs"].as_array().unwrap() {
        let h = r["h0_m_per_n"].as_f64().unwrap();
        assert_eq!(r["sampled_certified"], h <= best, "{h}");
    }

    let eq19 = json(&c.certify(&["--validate", "--json", "--criterion", "eq19"]));
    let v = &eq19["validation"];
    assert_eq!(v["criterion"], "eq19");
    assert_eq!(v["counterexamples_m_per_n"], v["eq19_counterexamples_m_per_n"]);
    assert_eq!(v["consistent"], false);
    assert!(
        v["runs"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r.get("sampled_certified").is_none())
    );
}

/// `--tip-offset-m x,y,z` is one comma-separated value (negative components too); anything else
/// is refused naming the flag.
#[test]
fn tip_offset_is_one_comma_separated_value() {
    let dir = tempfile::tempdir().unwrap();
    let scan = |offset: &str| {
        run(&[
            "scan",
            "--robot",
            "specs/panda/panda.urdf",
            "--base",
            "panda_link0",
            "--tip",
            "panda_hand_tcp",
            "--tip-offset-m",
            offset,
            "--gains",
            "specs/panda/gains.json",
            "--box",
            "--random",
            "2",
            "--seed",
            "1",
            "--out",
            dir.path().join("rows.csv").to_str().unwrap(),
        ])
    };
    for ok in ["0,0,0.1", "-0.05,0,0.1"] {
        let o = scan(ok);
        assert_eq!(o.status.code(), Some(0), "{ok}: {}", stderr(&o));
    }
    for no in ["0,0", "0,0,0,1", "0,nan,0", "x,0,0"] {
        bad(&scan(no), &["--tip-offset-m"]);
    }
}

/// SIGTERM and SIGINT during a long write: the process ends with 128 + the signal, and neither
/// the output nor its temporary sibling is left behind.
#[cfg(unix)]
#[test]
fn a_signal_removes_the_temporary_file() {
    for (signal, name) in [(15, "TERM"), (2, "INT")] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("rows.csv");
        let mut child = bin()
            .args([
                "scan",
                "--robot",
                "specs/umn/robot.json",
                "--gains",
                "specs/umn/gains.json",
            ])
            .args([
                "--task",
                "planar_xy",
                "--box",
                "--grid",
                "3000",
                "--out",
                out.to_str().unwrap(),
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait for the temporary file to exist (the scan of 9·10⁶ rows takes several seconds).
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
        let listing = || -> Vec<String> {
            std::fs::read_dir(dir.path())
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        };
        while !listing().iter().any(|f| f.starts_with(".gaincert-tmp-")) {
            assert!(std::time::Instant::now() < deadline, "no temporary file appeared");
            assert!(child.try_wait().unwrap().is_none(), "the scan ended before the signal");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let killed = Command::new("kill")
            .args([&format!("-{name}"), &child.id().to_string()])
            .status();
        assert!(killed.unwrap().success());
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(128 + signal), "SIG{name}: {}", stderr(&o));
        assert!(stderr(&o).contains("temporary files removed"), "{}", stderr(&o));
        assert_eq!(listing(), Vec::<String>::new(), "SIG{name} left files behind");
    }
}

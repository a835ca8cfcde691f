//! `gaincert check` through the real binary: the UMN ros2_control sample that passes and the
//! proposed change that fails, baselines, bad input, in every output format; the JUnit structure;
//! annotation lines; many trajectories.

use serde_json::Value;
use sha2::Digest;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FORMATS: [&str; 4] = ["human", "json", "junit", "github"];
const STUDY: &str = "specs/umn/study.json";
const PASSING: &str = "specs/umn/controllers.yaml";
const PROPOSED: &str = "specs/umn/controllers_proposed.yaml";

/// `gaincert check ARGS`, with `--criterion eq19` unless ARGS choose one: these tests are
/// about the gate's mechanics, which every criterion shares; the sampled default has its own test.
fn check(args: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_gaincert"));
    cmd.arg("check").args(args);
    if !args.contains(&"--criterion") {
        cmd.args(["--criterion", "eq19"]);
    }
    cmd.output().expect("the binary runs")
}

/// Without `--criterion`, the UMN study (which describes the sampled implementation) is gated
/// by the sampled-data certificate on its main trajectory: the gain file eq. (19) passes fails,
/// with a `sampled_certified` check in place of eq. (19)'s `h0_certified` there; `both` has both.
#[test]
fn sampled_criterion_is_the_default_for_a_study_with_a_simulation() {
    let o = check(&[
        "--study",
        STUDY,
        "--gains",
        PASSING,
        "--format",
        "json",
        "--criterion",
        "sampled",
    ]);
    assert_eq!(code(&o), Some(1), "{}", stderr(&o));
    let r = json(&o);
    assert_eq!(r["settings"]["criterion"], "sampled");
    let main = &r["trajectories"][0]["checks"];
    let ids: Vec<&str> = main
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["id"].as_str().unwrap())
        .collect();
    assert!(
        ids.contains(&"sampled_certified") && !ids.contains(&"h0_certified"),
        "{ids:?}"
    );
    let sc = main
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == "sampled_certified")
        .unwrap();
    assert_eq!(sc["passed"], false);
    assert!(sc["value"].as_f64().unwrap() < sc["threshold"].as_f64().unwrap());
    let e = check(&["--study", STUDY, "--gains", PASSING, "--format", "json"]);
    assert_eq!(code(&e), Some(0), "eq19 (the helper's default) passes: {}", stdout(&e));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_gaincert"));
    let d = cmd
        .args(["check", "--study", STUDY, "--gains", PASSING, "--format", "json"])
        .output()
        .unwrap();
    assert_eq!(code(&d), Some(1), "the default is sampled");
    assert_eq!(json(&d)["settings"]["criterion"], "sampled");
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn code(o: &Output) -> Option<i32> {
    o.status.code()
}

fn json(o: &Output) -> Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

/// 1-based number of the first line of `path` containing `needle`.
fn line_of(path: &Path, needle: &str) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("{needle:?} not in {}", path.display()))
        + 1
}

/// 1-based line of the `<joint>:` key inside the `gains:` block of a ros2_control YAML, found by
/// scanning the text (independently of the YAML parser).
fn gains_entry_line(path: &Path, joint: &str) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let mut in_gains = None;
    for (i, l) in text.lines().enumerate() {
        let indent = l.len() - l.trim_start().len();
        let t = l.trim();
        if t.starts_with('#') || t.is_empty() {
            continue;
        }
        match in_gains {
            None if t == "gains:" || t.starts_with("gains: ") || t.starts_with("gains:#") => in_gains = Some(indent),
            Some(g) if indent <= g => in_gains = None,
            Some(g) if indent > g && t.starts_with(&format!("{joint}:")) => return i + 1,
            _ => {}
        }
    }
    panic!("no gains entry for {joint} in {}", path.display())
}

/// Attributes of an XML start tag body (`name a="…" b="…"`), checking that values hold only
/// entities and no markup.
fn attributes(tag: &str) -> (String, Vec<(String, String)>) {
    let mut it = tag.splitn(2, char::is_whitespace);
    let name = it.next().unwrap().to_owned();
    let mut rest = it.next().unwrap_or("").trim();
    let mut attrs = Vec::new();
    while !rest.is_empty() {
        let eq = rest
            .find("=\"")
            .unwrap_or_else(|| panic!("bad attribute syntax in <{tag}>"));
        let key = rest[..eq].trim().to_owned();
        let after = &rest[eq + 2..];
        let end = after
            .find('"')
            .unwrap_or_else(|| panic!("unterminated attribute in <{tag}>"));
        let value = after[..end].to_owned();
        check_text(&value);
        attrs.push((key, value));
        rest = after[end + 1..].trim();
    }
    (name, attrs)
}

/// Character data must not hold `<` and every `&` must start an entity.
fn check_text(t: &str) {
    assert!(!t.contains('<'), "raw '<' in {t:?}");
    for (i, _) in t.match_indices('&') {
        let rest = &t[i..];
        let ok = ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
            .iter()
            .any(|e| rest.starts_with(e))
            || (rest.starts_with("&#")
                && rest[2..]
                    .find(';')
                    .is_some_and(|j| rest[2..2 + j].chars().all(|c| c.is_ascii_digit())));
        assert!(ok, "bare '&' in {t:?}");
    }
}

/// What the JUnit structure check found.
#[derive(Debug)]
struct Junit {
    tests_attr: usize,
    failures_attr: usize,
    errors_attr: usize,
    testcases: usize,
    failures: usize,
    errors: usize,
    /// (classname, name) of each testcase, in order.
    cases: Vec<(String, String)>,
}

/// A minimal JUnit XML validation: well-formed nesting, one `testsuite` root, `testcase`
/// elements only in the suite (with `name` and `classname`), `failure`/`error` only in a testcase
/// (with `message`), and the counts.
fn junit(xml: &str) -> Junit {
    let body = xml
        .strip_prefix("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n")
        .expect("XML declaration");
    let mut stack: Vec<String> = Vec::new();
    let mut roots = 0;
    let mut j = Junit {
        tests_attr: 0,
        failures_attr: 0,
        errors_attr: 0,
        testcases: 0,
        failures: 0,
        errors: 0,
        cases: vec![],
    };
    let mut rest = body;
    while let Some(open) = rest.find('<') {
        check_text(&rest[..open]);
        let close = rest[open..].find('>').expect("unterminated tag") + open;
        let tag = &rest[open + 1..close];
        rest = &rest[close + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(stack.pop().as_deref(), Some(name), "mismatched </{name}>");
            continue;
        }
        let self_closing = tag.ends_with('/');
        let (name, attrs) = attributes(tag.trim_end_matches('/'));
        let get = |k: &str| attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone());
        let parent = stack.last().map(String::as_str);
        match name.as_str() {
            "testsuite" => {
                assert!(parent.is_none(), "nested testsuite");
                roots += 1;
                let num = |k: &str| {
                    get(k)
                        .unwrap_or_else(|| panic!("testsuite without {k}"))
                        .parse::<usize>()
                        .unwrap()
                };
                assert!(get("name").is_some());
                j.tests_attr = num("tests");
                j.failures_attr = num("failures");
                j.errors_attr = num("errors");
            }
            "properties" | "system-out" => assert_eq!(parent, Some("testsuite")),
            "property" => {
                assert_eq!(parent, Some("properties"));
                assert!(get("name").is_some() && get("value").is_some());
            }
            "testcase" => {
                assert_eq!(parent, Some("testsuite"));
                j.testcases += 1;
                j.cases
                    .push((get("classname").expect("classname"), get("name").expect("name")));
            }
            "failure" | "error" => {
                assert_eq!(parent, Some("testcase"), "<{name}> outside a testcase");
                assert!(
                    get("message").is_some_and(|m| !m.is_empty()),
                    "<{name}> without message"
                );
                if name == "failure" {
                    j.failures += 1
                } else {
                    j.errors += 1
                }
            }
            other => panic!("unexpected element <{other}>"),
        }
        if !self_closing {
            stack.push(name);
        }
    }
    assert!(rest.trim().is_empty(), "text after the root: {rest:?}");
    assert!(stack.is_empty(), "unclosed {stack:?}");
    assert_eq!(roots, 1, "expected one testsuite root");
    j
}

/// Asserts the format-specific shape of a completed check: `checks` checks, `failed` of them
/// failed, in the output of format `fmt`.
fn assert_summary(fmt: &str, o: &Output, checks: usize, failed: usize) {
    let s = stdout(o);
    match fmt {
        "human" => {
            let last = s.lines().last().unwrap_or("");
            let want = if failed == 0 {
                format!("PASS: {checks} of {checks} checks passed")
            } else {
                format!("FAIL: {failed} of {checks} checks failed")
            };
            assert_eq!(last, want, "{s}");
            assert_eq!(s.matches("  FAIL  ").count(), failed, "{s}");
            assert_eq!(s.matches("  PASS  ").count(), checks - failed, "{s}");
        }
        "json" => {
            let v = json(o);
            assert_eq!(v["schema"], "gaincert.check.v1");
            assert_eq!(v["checks"].as_u64(), Some(checks as u64));
            assert_eq!(v["failures"].as_u64(), Some(failed as u64));
            assert_eq!(v["passed"].as_bool(), Some(failed == 0));
            let listed: usize = v["trajectories"]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| t["checks"].as_array().unwrap().len())
                .sum();
            let failing: usize = v["trajectories"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|t| t["checks"].as_array().unwrap())
                .filter(|c| c["passed"] == false)
                .count();
            assert_eq!((listed, failing), (checks, failed));
        }
        "junit" => {
            let j = junit(&s);
            assert_eq!(
                (j.tests_attr, j.failures_attr, j.errors_attr),
                (checks, failed, 0),
                "{s}"
            );
            assert_eq!((j.testcases, j.failures, j.errors), (checks, failed, 0), "{s}");
        }
        "github" => {
            assert_eq!(s.lines().filter(|l| l.starts_with("::error ")).count(), failed, "{s}");
            assert_eq!(
                s.lines().filter(|l| l.starts_with("gaincert: PASS ")).count(),
                checks - failed,
                "{s}"
            );
        }
        _ => unreachable!(),
    }
}

/// The `line=` of the first `::error` workflow command naming `file`.
fn annotation(s: &str, file: &str) -> (usize, usize) {
    let l = s
        .lines()
        .find(|l| l.starts_with(&format!("::error file={file},line=")))
        .unwrap_or_else(|| panic!("no ::error for {file} in\n{s}"));
    // Property values escape ':' (as %3A), so the first "::" ends them.
    let rest = &l["::error ".len()..];
    let props = &rest[..rest.find("::").unwrap()];
    let get = |k: &str| {
        props
            .split(',')
            .find_map(|p| p.strip_prefix(&format!("{k}=")))
            .unwrap_or_else(|| panic!("no {k} in {l}"))
            .parse()
            .unwrap()
    };
    (get("line"), get("col"))
}

#[test]
fn umn_sample_passes_and_the_proposed_change_fails_in_every_format() {
    for fmt in FORMATS {
        let ok = check(&["--study", STUDY, "--gains", PASSING, "--format", fmt]);
        assert_eq!(code(&ok), Some(0), "{fmt}: {}{}", stdout(&ok), stderr(&ok));
        assert_summary(fmt, &ok, 2, 0);
        let bad = check(&["--study", STUDY, "--gains", PROPOSED, "--format", fmt]);
        assert_eq!(code(&bad), Some(1), "{fmt}: {}{}", stdout(&bad), stderr(&bad));
        assert_summary(fmt, &bad, 2, 1);
        let s = stdout(&bad);
        let entry = gains_entry_line(Path::new(PROPOSED), "joint1");
        match fmt {
            "human" => assert!(
                s.contains("FAIL  h0_certified") && s.contains(&format!("{PROPOSED}:{entry}:")),
                "{s}"
            ),
            "json" => {
                let c = &json(&bad)["trajectories"][0]["checks"][0];
                assert_eq!(
                    (c["id"].as_str(), c["passed"].as_bool()),
                    (Some("h0_certified"), Some(false))
                );
                assert_eq!(c["joint"], "joint1");
                assert_eq!(c["pos"]["line"].as_u64(), Some(entry as u64));
            }
            "junit" => {
                let j = junit(&s);
                assert_eq!(
                    j.cases[0],
                    ("gaincert.check.umn.trajectory".into(), "h0_certified".into())
                );
            }
            "github" => assert_eq!(annotation(&s, PROPOSED).0, entry, "{s}"),
            _ => unreachable!(),
        }
    }
}

/// Planar two-link arm on an arc of radius r about the base: the elbow angle is fixed by r, and
/// σ(S) does not depend on q1 (rotating the arm rotates S), so inf σmin(S) over the arc is the
/// closed-form λmin of the 2×2 S = Σ w_i c_i c_iᵀ.
fn closed_form_sigma_min(kp1: f64, kp3: f64) -> f64 {
    let robot: Value = serde_json::from_str(&std::fs::read_to_string("specs/umn/robot.json").unwrap()).unwrap();
    let study: Value = serde_json::from_str(&std::fs::read_to_string(STUDY).unwrap()).unwrap();
    let l1 = robot["joints"][1]["origin"]["xyz_m"][0].as_f64().unwrap();
    let l2 = robot["tip"]["offset_m"][0].as_f64().unwrap();
    let r = study["trajectory"]["radius_m"].as_f64().unwrap();
    let q3 = -((r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).acos();
    let c1 = [-l2 * q3.sin(), l1 + l2 * q3.cos()];
    let c3 = [-l2 * q3.sin(), l2 * q3.cos()];
    let (w1, w3) = (1.0 / kp1, 1.0 / kp3);
    let a = w1 * c1[0] * c1[0] + w3 * c3[0] * c3[0];
    let b = w1 * c1[0] * c1[1] + w3 * c3[0] * c3[1];
    let c = w1 * c1[1] * c1[1] + w3 * c3[1] * c3[1];
    (a + c) / 2.0 - (((a - c) / 2.0).powi(2) + b * b).sqrt()
}

#[test]
fn the_proposed_failure_is_the_closed_form_of_s() {
    let h0 = 0.0003;
    for (file, kp1, kp3, certified) in [(PASSING, 315.0, 111.0, true), (PROPOSED, 380.0, 111.0, false)] {
        let o = check(&["--study", STUDY, "--gains", file, "--format", "json"]);
        let v = json(&o);
        assert_eq!(v["gains"]["kp"]["joint1"].as_f64(), Some(kp1));
        assert_eq!(v["gains"]["kp"]["joint3"].as_f64(), Some(kp3));
        let cert = &v["trajectories"][0]["certificate"];
        let smin = cert["sensitivity"]["inf_sigma_min_s"].as_f64().unwrap();
        let lb = cert["h0"]["max_certified"].as_f64().unwrap();
        let exact = closed_form_sigma_min(kp1, kp3);
        // The joint spline follows the arc to within its tip deviation (≈1e-4 m of 0.565 m), which
        // moves the elbow angle and σmin by about 1e-3 relative.
        assert!(
            (smin - exact).abs() <= 3e-3 * exact,
            "{file}: sampled {smin} vs closed form {exact}"
        );
        assert!(lb <= smin && lb >= smin * (1.0 - 2e-3), "{file}: bound {lb} vs {smin}");
        // The file's claim: the passing gains have ≥5 % headroom, the proposed ones miss by ≥4 %.
        if certified {
            assert!(exact > h0 * 1.05 && lb > h0, "{exact}");
        } else {
            assert!(exact < h0 * 0.96 && lb < h0, "{exact}");
        }
        assert_eq!(code(&o), Some(if certified { 0 } else { 1 }));
        // The certificate's inputs are the gains analysed (this file), not the study's gains.json.
        let inputs: Vec<(&str, &str)> = cert["inputs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| (f["path"].as_str().unwrap(), f["sha256"].as_str().unwrap()))
            .collect();
        assert!(!inputs.iter().any(|(p, _)| p.ends_with("gains.json")), "{inputs:?}");
        let digest = sha2::Sha256::digest(std::fs::read(file).unwrap());
        let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
        assert!(inputs.contains(&(file, hex.as_str())), "{inputs:?}");
        assert_eq!(v["gains"]["sha256"].as_str(), Some(hex.as_str()));
    }
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn a_regression_against_the_baseline_fails_and_prints_the_change_in_every_format() {
    let dir = tmp();
    // Baseline 1: a certificate of the study's own gains (equal to controllers.yaml).
    let cert_path = dir.path().join("certificate.json");
    let out = dir.path().join("out");
    let c = Command::new(env!("CARGO_BIN_EXE_gaincert"))
        .args([
            "certify",
            STUDY,
            "--criterion",
            "eq19",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(code(&c), Some(0), "{}", stderr(&c));
    std::fs::write(&cert_path, &c.stdout).unwrap();
    // Baseline 2: a check report of controllers.yaml.
    let report_path = dir.path().join("report.json");
    let r = check(&["--study", STUDY, "--gains", PASSING, "--format", "json"]);
    std::fs::write(&report_path, &r.stdout).unwrap();
    let base: Value = serde_json::from_slice(&c.stdout).unwrap();
    let base_h0 = base["h0"]["max_certified"].as_f64().unwrap();
    // The proposed gains' bound, from an independent run without baseline.
    let p = json(&check(&["--study", STUDY, "--gains", PROPOSED, "--format", "json"]));
    let new_h0 = p["trajectories"][0]["certificate"]["h0"]["max_certified"]
        .as_f64()
        .unwrap();
    let change = (new_h0 - base_h0) / base_h0 * 100.0;
    assert!(change < -5.0 && change > -20.0, "{change}");
    let change_text = format!("{change:+.2} %");

    for baseline in [&cert_path, &report_path] {
        let b = baseline.to_str().unwrap();
        for fmt in FORMATS {
            // H0 = 0.0002 is still certified: only the regression fails.
            let args = [
                "--study",
                STUDY,
                "--gains",
                PROPOSED,
                "--h0",
                "0.0002",
                "--baseline",
                b,
                "--format",
                fmt,
            ];
            let o = check(&[&args[..], &["--max-regression", "5"]].concat());
            assert_eq!(code(&o), Some(1), "{fmt}: {}{}", stdout(&o), stderr(&o));
            assert_summary(fmt, &o, 4, 1);
            let s = stdout(&o);
            match fmt {
                "json" => {
                    let chk = &json(&o)["trajectories"][0]["checks"][2];
                    assert_eq!(chk["id"], "baseline_h0");
                    assert_eq!(chk["passed"], false);
                    assert!((chk["change_percent"].as_f64().unwrap() - change).abs() < 1e-9);
                    assert_eq!(chk["baseline"].as_f64(), Some(base_h0));
                }
                "junit" => assert!(junit(&s).cases.iter().any(|c| c.1 == "baseline_h0")),
                _ => assert!(
                    s.contains(&change_text),
                    "{fmt}: change {change_text} not printed:\n{s}"
                ),
            }
            if fmt == "github" {
                assert_eq!(
                    annotation(&s, PROPOSED).0,
                    gains_entry_line(Path::new(PROPOSED), "joint1")
                );
            }
            // A looser limit passes, and the change is still printed.
            let o = check(&[&args[..], &["--max-regression", "20"]].concat());
            assert_eq!(code(&o), Some(0), "{fmt}: {}{}", stdout(&o), stderr(&o));
            assert_summary(fmt, &o, 4, 0);
            if fmt == "human" || fmt == "github" {
                assert!(stdout(&o).contains(&change_text), "{}", stdout(&o));
            }
        }
        // The unchanged gains against their own baseline: no change at all, even with a 0 % limit.
        let o = check(&[
            "--study",
            STUDY,
            "--gains",
            PASSING,
            "--baseline",
            b,
            "--format",
            "json",
        ]);
        assert_eq!(code(&o), Some(0), "{}", stderr(&o));
        let v = json(&o);
        for k in [2, 3] {
            assert_eq!(v["trajectories"][0]["checks"][k]["change_percent"].as_f64(), Some(0.0));
        }
    }
}

#[test]
fn bad_input_exits_2_with_its_position_in_every_format() {
    let f = "tests/data/check/unknown_key.yaml";
    let line = line_of(Path::new(f), "# <- error");
    for fmt in FORMATS {
        let o = check(&["--study", STUDY, "--gains", f, "--format", fmt]);
        assert_eq!(code(&o), Some(2), "{fmt}: {}{}", stdout(&o), stderr(&o));
        let e = stderr(&o);
        assert!(e.contains(&format!("{f}:{line}:9:")), "{e}");
        assert!(!e.contains("panicked"), "{e}");
        let s = stdout(&o);
        match fmt {
            "human" => assert!(s.is_empty(), "{s}"),
            "json" => {
                let v = json(&o);
                assert_eq!(v["passed"], false);
                assert_eq!(v["error"]["line"].as_u64(), Some(line as u64));
                assert_eq!(v["error"]["column"].as_u64(), Some(9));
                assert!(v["error"]["message"].as_str().unwrap().contains("i_clamp_mx"));
            }
            "junit" => {
                let j = junit(&s);
                assert_eq!(
                    (j.tests_attr, j.failures_attr, j.errors_attr, j.testcases, j.errors),
                    (1, 0, 1, 1, 1),
                    "{s}"
                );
            }
            "github" => assert!(s.starts_with(&format!("::error file={f},line={line},col=9,")), "{s}"),
            _ => unreachable!(),
        }
    }
}

#[test]
fn bad_yaml_exits_2_with_file_line_column() {
    let cases = [
        ("syntax_error", "bracket"),
        ("wrong_type", "expected a number"),
        ("missing_joint", "no gains for joint `joint3`"),
        ("extra_joint", "`joint2` is not a joint"),
        ("duplicate_key", "duplicate mapping key: joint1"),
        ("unknown_key", "unknown field `i_clamp_mx`"),
        ("missing_p", "gains.joint3.p"),
        ("negative_gain", "got -315"),
        ("nan_gain", "got NaN"),
        ("velocity_interface", "`effort`"),
        ("not_in_joints", "not in the controller's `joints` list"),
    ];
    for (name, needle) in cases {
        let f = format!("tests/data/check/{name}.yaml");
        let line = line_of(Path::new(&f), "# <- error");
        let o = check(&["--study", STUDY, "--gains", &f]);
        let e = stderr(&o);
        assert_eq!(code(&o), Some(2), "{name}: {e}");
        let at = format!("{f}:{line}:");
        let i = e
            .find(&at)
            .unwrap_or_else(|| panic!("{name}: expected {at}<column>: in {e}"));
        let col: String = e[i + at.len()..].chars().take_while(char::is_ascii_digit).collect();
        assert!(
            !col.is_empty() && e[i + at.len() + col.len()..].starts_with(':'),
            "{name}: no column in {e}"
        );
        assert!(e.contains(needle), "{name}: {needle:?} not in {e}");
        assert!(!e.contains("panicked"), "{e}");
    }
    // The gaincert JSON format rejects a repeated joint too (serde_json would keep the last).
    let f = "tests/data/check/duplicate_key.json";
    let o = check(&["--study", STUDY, "--gains", f]);
    assert_eq!(code(&o), Some(2));
    assert!(
        stderr(&o).contains(&format!("{f}:3:")) && stderr(&o).contains("`joint1` appears twice"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn annotations_point_at_the_gain_entry_line() {
    let dir = tmp();
    let block = "# proposed
umn_controller:
  ros__parameters:
    joints: [joint1, joint3]

    gains:
      # the elbow first
      joint3:
        p: 111.0
        d: 13.1

      joint1:
        # stiffer shoulder
        d: 38.4
        p: 380.0
";
    let flow = "umn_controller:\n  ros__parameters:\n    gains:\n      joint1: {p: 315.0, d: 35.0}\n      joint3: {p: 150.0, d: 15.0}\n";
    let gains_json = "{\n  \"kv\": {\"joint1\": 38.4, \"joint3\": 13.1},\n  \"kp\": {\n    \"joint3\": 111.0,\n    \"joint1\": 380.0\n  }\n}\n";
    for (name, text, joint) in [
        ("block.yaml", block, "joint1"),
        ("flow.yaml", flow, "joint3"),
        ("gains.json", gains_json, "joint1"),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        let ps = p.to_str().unwrap();
        let o = check(&["--study", STUDY, "--gains", ps, "--format", "github"]);
        assert_eq!(code(&o), Some(1), "{name}: {}{}", stdout(&o), stderr(&o));
        let (line, col) = annotation(&stdout(&o), ps);
        let l = text.lines().nth(line - 1).unwrap();
        let key = if name.ends_with(".json") {
            format!("\"{joint}\"")
        } else {
            format!("{joint}:")
        };
        assert!(
            l.trim_start().starts_with(&key),
            "{name}: line {line} is {l:?}, expected the {joint} entry"
        );
        assert_eq!(col, l.len() - l.trim_start().len() + 1, "{name}: column");
        if !name.ends_with(".json") {
            assert_eq!(line, gains_entry_line(&p, joint));
        } else {
            // In the kp object, not the kv one.
            assert!(text.lines().take(line - 1).any(|l| l.contains("\"kp\"")));
        }
        let h = stdout(&check(&["--study", STUDY, "--gains", ps]));
        assert!(h.contains(&format!("{ps}:{line}:{col})")), "{h}");
    }
}

#[test]
fn many_trajectories_are_checked_in_parallel_and_reported_in_study_order() {
    let dir = tmp();
    for f in ["robot.json", "gains.json"] {
        std::fs::copy(Path::new("specs/umn").join(f), dir.path().join(f)).unwrap();
    }
    let mut study: Value = serde_json::from_str(&std::fs::read_to_string(STUDY).unwrap()).unwrap();
    let arc = |r: f64| {
        let mut t = study["trajectory"].clone();
        t["radius_m"] = r.into();
        t
    };
    let extra =
        serde_json::json!([{"name": "wide", "trajectory": arc(0.62)}, {"name": "near", "trajectory": arc(0.50)}]);
    let (wide, near) = (arc(0.62), arc(0.50));
    study["additional_trajectories"] = extra;
    let sp: PathBuf = dir.path().join("study.json");
    std::fs::write(&sp, serde_json::to_string_pretty(&study).unwrap()).unwrap();
    let s = sp.to_str().unwrap();
    let o = check(&["--study", s, "--gains", PASSING, "--format", "json"]);
    let v = json(&o);
    let names: Vec<&str> = v["trajectories"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["trajectory", "wide", "near"]);
    // Each trajectory's bound is the one `certify` gives for that trajectory alone.
    for (k, traj) in [(1, wide), (2, near)] {
        let mut single = study.clone();
        single["trajectory"] = traj;
        single["additional_trajectories"] = serde_json::json!([]);
        let one = dir.path().join(format!("single{k}.json"));
        std::fs::write(&one, serde_json::to_string_pretty(&single).unwrap()).unwrap();
        let c = Command::new(env!("CARGO_BIN_EXE_gaincert"))
            .args([
                "certify",
                "--criterion",
                "eq19",
                one.to_str().unwrap(),
                "--json",
                "--out",
                dir.path().join("out").to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let cert: Value = serde_json::from_slice(&c.stdout).unwrap();
        assert_eq!(
            v["trajectories"][k]["certificate"]["h0"]["max_certified"], cert["h0"]["max_certified"],
            "{k}"
        );
        let expect_pass = cert["h0"]["max_certified"].as_f64().unwrap() > 0.0003;
        assert_eq!(v["trajectories"][k]["checks"][0]["passed"].as_bool(), Some(expect_pass));
    }
    let failed = v["failures"].as_u64().unwrap() as usize;
    assert_eq!(code(&o), Some(if failed == 0 { 0 } else { 1 }));
    let j = check(&["--study", s, "--gains", PASSING, "--format", "junit"]);
    let jj = junit(&stdout(&j));
    assert_eq!((jj.tests_attr, jj.testcases, jj.failures), (6, 6, failed));
    let classes: Vec<&str> = jj.cases.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(classes[0], "gaincert.check.umn.trajectory");
    assert_eq!(classes[2], "gaincert.check.umn.wide");
    assert_eq!(classes[4], "gaincert.check.umn.near");
    // Deterministic output regardless of the thread count.
    for fmt in FORMATS {
        let run = |threads: &str| {
            Command::new(env!("CARGO_BIN_EXE_gaincert"))
                .env("RAYON_NUM_THREADS", threads)
                .args(["check", "--study", s, "--gains", PASSING, "--format", fmt])
                .output()
                .unwrap()
                .stdout
        };
        assert_eq!(run("1"), run("3"), "{fmt}");
    }
}

#[test]
fn margin_structured_bound_and_singular_threshold() {
    let v = json(&check(&["--study", STUDY, "--gains", PASSING, "--format", "json"]));
    let cert = &v["trajectories"][0]["certificate"];
    let bound = cert["h0"]["max_certified"].as_f64().unwrap();
    let h0 = v["settings"]["h0_m_per_n"].as_f64().unwrap();
    let m_crit = bound / h0 - 1.0;
    assert!(m_crit > 0.01, "{m_crit}");
    for (m, want) in [(m_crit * 0.9, 0), (m_crit * 1.1, 1)] {
        let o = check(&["--study", STUDY, "--gains", PASSING, "--margin", &m.to_string()]);
        assert_eq!(code(&o), Some(want), "--margin {m}: {}", stdout(&o));
    }
    let s = json(&check(&[
        "--study",
        STUDY,
        "--gains",
        PASSING,
        "--structured",
        "--format",
        "json",
    ]));
    assert_eq!(s["settings"]["bound"], "structured");
    assert_eq!(
        s["trajectories"][0]["checks"][0]["value"],
        cert["h0"]["max_certified_structured"]
    );
    let margin = cert["singularity"]["margin_rad"].as_f64().unwrap();
    let o = check(&[
        "--study",
        STUDY,
        "--gains",
        PASSING,
        "--min-singular-margin",
        &(margin * 1.01).to_string(),
        "--format",
        "github",
    ]);
    assert_eq!(code(&o), Some(1));
    // Not about a gain entry: the annotation names the study file.
    assert!(
        stdout(&o).contains(&format!(
            "::error file={STUDY},title=gaincert check failed%3A singular_margin"
        )),
        "{}",
        stdout(&o)
    );
    let o = check(&[
        "--study",
        STUDY,
        "--gains",
        PASSING,
        "--min-singular-margin",
        &(margin * 0.99).to_string(),
    ]);
    assert_eq!(code(&o), Some(0));
}

#[test]
fn ignored_gain_terms_are_reported_not_dropped() {
    let f = "tests/data/check/integral.yaml";
    let o = check(&["--study", STUDY, "--gains", f, "--format", "github"]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let s = stdout(&o);
    let l1 = gains_entry_line(Path::new(f), "joint1");
    let l3 = gains_entry_line(Path::new(f), "joint3");
    let w = s
        .lines()
        .find(|l| l.starts_with(&format!("::warning file={f},line={l1},")))
        .unwrap_or_else(|| panic!("{s}"));
    assert!(
        w.contains("i = 5") && w.contains("NOT covered") && w.contains("antiwindup = true"),
        "{w}"
    );
    // Notices are log lines, not annotations (every ros2_control file has `i: 0`-style keys).
    assert!(!s.contains("::notice"), "{s}");
    let n = s
        .lines()
        .find(|l| l.starts_with(&format!("gaincert: note: {f}:{l3}:")))
        .unwrap_or_else(|| panic!("{s}"));
    assert!(n.contains("ff_velocity_scale = 1"), "{n}");
    let v = json(&check(&["--study", STUDY, "--gains", f, "--format", "json"]));
    assert_eq!(v["notes"][0]["severity"], "warning");
    assert_eq!(v["notes"][1]["severity"], "notice");
    let h = stdout(&check(&["--study", STUDY, "--gains", f]));
    assert!(h.contains("warning: ") && h.contains("i = 5"), "{h}");
    let j = stdout(&check(&["--study", STUDY, "--gains", f, "--format", "junit"]));
    assert!(junit(&j).testcases == 2 && j.contains("i = 5"));
}

#[test]
fn the_controller_is_chosen_by_name() {
    let f = "tests/data/check/two_controllers.yaml";
    let o = check(&["--study", STUDY, "--gains", f]);
    assert_eq!(code(&o), Some(2));
    assert!(
        stderr(&o).contains("`umn_controller`, `/umn_stiff_controller`") && stderr(&o).contains("--controller"),
        "{}",
        stderr(&o)
    );
    let o = check(&[
        "--study",
        STUDY,
        "--gains",
        f,
        "--controller",
        "umn_controller",
        "--format",
        "json",
    ]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert_eq!(json(&o)["gains"]["controller"], "umn_controller");
    // Leading slash optional; this controller's stiffer shoulder fails.
    let o = check(&["--study", STUDY, "--gains", f, "--controller", "umn_stiff_controller"]);
    assert_eq!(code(&o), Some(1), "{}", stderr(&o));
    let o = check(&["--study", STUDY, "--gains", f, "--controller", "nope"]);
    assert_eq!(code(&o), Some(2));
    assert!(stderr(&o).contains("no controller `nope`") && stderr(&o).contains("`/umn_stiff_controller`"));
}

#[test]
fn command_line_values_are_bad_input() {
    for (args, needle) in [
        (vec!["--margin=-1"], "--margin"),
        (vec!["--h0", "NaN"], "--h0"),
        (vec!["--min-singular-margin=-0.1"], "--min-singular-margin"),
    ] {
        let o = check(&[&["--study", STUDY, "--gains", PASSING][..], &args[..]].concat());
        assert_eq!(code(&o), Some(2), "{args:?}");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    let o = check(&["--study", STUDY, "--gains", "specs/umn/gains.json", "--controller", "x"]);
    assert_eq!(code(&o), Some(2));
    assert!(stderr(&o).contains("--controller"));
    // --max-regression needs --baseline (a usage error: clap exits 2 as well).
    let o = check(&["--study", STUDY, "--gains", PASSING, "--max-regression", "5"]);
    assert_eq!(code(&o), Some(2));
    let o = check(&["--study", STUDY, "--gains", "specs/panda/panda.urdf"]);
    assert_eq!(code(&o), Some(2));
    // The study's own gaincert JSON passes like the equivalent YAML.
    let a = json(&check(&[
        "--study",
        STUDY,
        "--gains",
        "specs/umn/gains.json",
        "--format",
        "json",
    ]));
    let b = json(&check(&["--study", STUDY, "--gains", PASSING, "--format", "json"]));
    assert_eq!(
        a["trajectories"][0]["certificate"]["h0"],
        b["trajectories"][0]["certificate"]["h0"]
    );
    assert_eq!(a["gains"]["format"], "gaincert_json");
}

/// `--validate` adds the closed-loop check on the main trajectory. With the paper's gains the
/// certified H0 = 0.0003 m/N is unstable in the sampled-data simulation (the README's
/// reproduction table), so the check must fail there although eq. 19 passes; an H0 well below
/// the simulated boundary (about 1e-4 m/N) passes both.
#[test]
fn validation_adds_a_closed_loop_check_that_can_fail_a_certified_gain() {
    let o = check(&["--study", STUDY, "--gains", PASSING, "--validate", "--format", "json"]);
    assert_eq!(code(&o), Some(1), "{}", stderr(&o));
    let v = json(&o);
    let checks = v["trajectories"][0]["checks"].as_array().unwrap();
    let by_id = |id: &str| {
        checks
            .iter()
            .find(|c| c["id"] == id)
            .unwrap_or_else(|| panic!("no {id}"))
    };
    assert_eq!(by_id("h0_certified")["passed"], true);
    assert_eq!(by_id("closed_loop")["passed"], false);
    assert!(by_id("closed_loop")["message"].as_str().unwrap().contains("unstable"));
    assert!(by_id("closed_loop")["value"].as_f64().unwrap() > 0.0);
    let o = check(&["--study", STUDY, "--gains", PASSING, "--validate", "--h0", "0.00005"]);
    assert_eq!(code(&o), Some(0), "{}\n{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("PASS  closed_loop"), "{}", stdout(&o));
    // A study without a contact environment cannot be validated: bad input.
    let d = tmp();
    for f in ["robot.json", "gains.json", "controllers.yaml"] {
        std::fs::copy(Path::new("specs/umn").join(f), d.path().join(f)).unwrap();
    }
    let mut study: Value = serde_json::from_str(&std::fs::read_to_string(STUDY).unwrap()).unwrap();
    study.as_object_mut().unwrap().remove("environment");
    let sp = d.path().join("study.json");
    std::fs::write(&sp, serde_json::to_string(&study).unwrap()).unwrap();
    let g = d.path().join("controllers.yaml");
    let o = check(&[
        "--study",
        sp.to_str().unwrap(),
        "--gains",
        g.to_str().unwrap(),
        "--validate",
    ]);
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("environment"), "{}", stderr(&o));
}

/// A negative number after a numeric flag is that flag's value, refused by its own range check
/// (it was once taken for an unknown flag).
#[test]
fn negative_values_are_the_flags_values_and_refused_by_name() {
    for (flag, value) in [("--margin", "-2"), ("--h0", "-1e-4"), ("--min-singular-margin", "-0.1")] {
        let o = check(&["--study", STUDY, "--gains", "specs/umn/gains.json", flag, value]);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(&format!("{flag}: expected")), "{flag}: {e}");
    }
}

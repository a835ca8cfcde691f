//! `gaincert simulate` and `certify --validate` through the real binary: outputs, exit codes,
//! bad simulation input (exit 2 naming file and field), and the README's UMN reproduction
//! tables (each must equal what the binary prints now).

use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gaincert"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A copy of the UMN study in a temporary folder with an edit.
struct Case {
    dir: tempfile::TempDir,
}

impl Case {
    fn new(edit: impl FnOnce(&mut Value)) -> Self {
        let dir = tempfile::tempdir().unwrap();
        for f in ["robot.json", "gains.json"] {
            std::fs::copy(Path::new("specs/umn").join(f), dir.path().join(f)).unwrap();
        }
        let mut v: Value = serde_json::from_str(&std::fs::read_to_string("specs/umn/study.json").unwrap()).unwrap();
        edit(&mut v);
        std::fs::write(dir.path().join("study.json"), serde_json::to_string_pretty(&v).unwrap()).unwrap();
        Self { dir }
    }
    fn study(&self) -> PathBuf {
        self.dir.path().join("study.json")
    }
    fn out(&self) -> PathBuf {
        self.dir.path().join("out")
    }
    fn simulate(&self, extra: &[&str]) -> Output {
        let (s, o) = (self.study(), self.out());
        let mut args = vec!["simulate", s.to_str().unwrap(), "--out", o.to_str().unwrap()];
        args.extend_from_slice(extra);
        run(&args)
    }
}

fn bad(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "expected exit 2: {e}");
    for n in needles {
        assert!(e.contains(n), "stderr does not name {n:?}: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn negative_wall_stiffness_is_bad_input() {
    let c = Case::new(|v| v["environment"]["stiffness_n_per_m"] = json!(-80000.0));
    bad(
        &c.simulate(&["--h0", "0"]),
        &["study.json", "environment.stiffness_n_per_m"],
    );
}

#[test]
fn controller_period_not_a_multiple_of_the_step_is_bad_input() {
    let c = Case::new(|v| v["simulation"]["integration_step_s"] = json!(0.00015));
    bad(&c.simulate(&["--h0", "0"]), &["study.json", "simulation", "multiple"]);
}

#[test]
fn zero_filter_time_constant_is_bad_input() {
    let c = Case::new(|v| v["compensator"]["tau_h_s"] = json!(0.0));
    bad(&c.simulate(&["--h0", "0"]), &["study.json", "compensator.tau_h_s"]);
}

/// `environment` and `simulation` come together: half an implementation would silently fall
/// back to eq. (19); neither is the paper's analysis alone.
#[test]
fn half_an_implementation_is_bad_input_and_none_is_eq19() {
    let c = Case::new(|v| {
        v.as_object_mut().unwrap().remove("environment");
    });
    let (s, o) = (c.study(), c.out());
    for extra in [&[][..], &["--validate"][..]] {
        let mut args = vec!["certify", s.to_str().unwrap(), "--out", o.to_str().unwrap()];
        args.extend_from_slice(extra);
        bad(&run(&args), &["study.json", "environment", "missing"]);
    }
    let c = Case::new(|v| {
        let o = v.as_object_mut().unwrap();
        o.remove("environment");
        o.remove("simulation");
        o.remove("sweep");
    });
    let (s, o) = (c.study(), c.out());
    let r = run(&["certify", s.to_str().unwrap(), "--out", o.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
    let out = String::from_utf8_lossy(&r.stdout);
    assert!(out.contains("criterion: eq19"), "{out}");
    let r = run(&[
        "certify",
        s.to_str().unwrap(),
        "--validate",
        "--out",
        o.to_str().unwrap(),
    ]);
    bad(&r, &["study.json", "environment"]);
}

#[test]
fn unknown_simulation_key_and_bad_reference_are_bad_input() {
    let c = Case::new(|v| v["simulation"]["include_kv_dtheta"] = json!(false));
    bad(&c.simulate(&["--h0", "0"]), &["study.json", "include_kv_dtheta"]);
    let c = Case::new(|v| v["reference"]["runs"][1]["h0_m_per_n"] = json!(0.0));
    bad(
        &c.simulate(&["--h0", "0"]),
        &["study.json", "reference.runs[1].h0_m_per_n", "twice"],
    );
    let c = Case::new(|v| v["reference"]["runs"][0]["outcome"] = json!("bouncing"));
    bad(&c.simulate(&["--h0", "0"]), &["study.json", "outcome"]);
}

#[test]
fn negative_or_nan_h0_is_bad_input() {
    let c = Case::new(|_| {});
    bad(&c.simulate(&["--h0", "0", "-0.001"]), &["--h0", "value 2"]);
    bad(&c.simulate(&["--h0", "NaN"]), &["--h0"]);
}

#[test]
fn one_run_writes_its_time_series_and_summary() {
    let c = Case::new(|_| {});
    let o = c.simulate(&["--h0", "0", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let summary: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["verdict"], "stable");
    let dir = c.out().join("sim_h0_0");
    let on_disk: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(on_disk, summary);
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "t_s",
        "q_joint1_rad",
        "qd_joint3_rad_per_s",
        "world_tip_x_m",
        "normal_force_n",
        "tau_joint1_nm",
    ] {
        assert!(header.contains(&col), "missing column {col}: {header:?}");
    }
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.iter().all(|r| r.len() == header.len()));
    // Time runs over the commanded trajectory (1.4087 s, the arc length 0.5917 m at 0.42 m/s).
    let t_end = rows.last().unwrap()[0];
    assert!((t_end - 0.591_667 / 0.42).abs() < 0.0068 + 1e-9, "t_end {t_end}");
    // Independent physics check: the wall force is the spring law on the tip penetration,
    // f_n = k_e·max(0, x_tip − 0.53 m), at every sample.
    let (ix, i_f) = (
        header.iter().position(|h| *h == "world_tip_x_m").unwrap(),
        header.iter().position(|h| *h == "normal_force_n").unwrap(),
    );
    for r in &rows {
        let f = 80_000.0 * (r[ix] - 0.53).max(0.0);
        assert!((r[i_f] - f).abs() <= 1e-6 * f.max(1.0), "f_n {} vs k_e·δ {f}", r[i_f]);
    }
}

/// `--start sliding`: the run begins inside the contact at the requested sample (not at the
/// commanded start), its summary records the start, and the boundary's bisection from that start
/// finds H0 = 0.0003 unstable as the impact runs do; `--sliding-at-s` outside the trajectory or
/// without `--start sliding` is bad input.
#[test]
fn sliding_start_from_the_command_line() {
    let c = Case::new(|_| {});
    let o = c.simulate(&[
        "--h0",
        "0.0003",
        "--json",
        "--start",
        "sliding",
        "--sliding-at-s",
        "0.68",
    ]);
    assert_eq!(o.status.code(), Some(1), "unstable is a failed run: {}", stderr(&o));
    let summary: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["verdict"], "unstable");
    assert_eq!(
        summary["start"],
        json!({"kind": "sliding", "at_s": 0.68, "push_fraction": 0.1})
    );
    let csv = std::fs::read_to_string(c.out().join("sim_h0_0.0003").join("timeseries.csv")).unwrap();
    let t0: f64 = csv.lines().nth(1).unwrap().split(',').next().unwrap().parse().unwrap();
    assert!((t0 - 0.68).abs() < 0.0068 / 2.0 + 1e-9, "first sample at {t0}");
    let impact = c.simulate(&["--h0", "0", "--json"]);
    let impact: Value = serde_json::from_slice(&impact.stdout).unwrap();
    assert!(
        impact.get("start").is_none(),
        "impact runs keep their summary: {impact}"
    );
    bad(
        &c.simulate(&["--h0", "0", "--start", "sliding", "--sliding-at-s", "9"]),
        &["--sliding-at-s", "inside"],
    );
    bad(
        &c.simulate(&["--h0", "0", "--sliding-at-s", "0.68"]),
        &["--sliding-at-s", "--start sliding"],
    );
}

/// Each Markdown table the binary prints for the UMN study and its variants is in README.md
/// verbatim, under a heading naming the study file (scripts/umn_reproduction.sh makes them).
#[test]
fn readme_reproduction_tables_are_the_binarys_output() {
    let readme = std::fs::read_to_string("README.md").unwrap();
    let mut studies = vec![PathBuf::from("specs/umn/study.json")];
    let mut variants: Vec<PathBuf> = std::fs::read_dir("specs/umn")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("variant_"))
        })
        .collect();
    variants.sort();
    assert!(variants.len() >= 5, "expected the modelling-option variants");
    studies.extend(variants);
    let out = tempfile::tempdir().unwrap();
    for s in &studies {
        let o = run(&[
            "simulate",
            s.to_str().unwrap(),
            "--h0",
            "0",
            "0.0003",
            "0.0005",
            "0.0015",
            "--boundary",
            "--markdown",
            "--criterion",
            "sampled",
            "--out",
            out.path().to_str().unwrap(),
        ]);
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
        let table = String::from_utf8(o.stdout).unwrap();
        assert!(table.contains("| sampled |"), "{table}");
        let block = format!("#### `{}`\n\n{}", s.display(), table);
        assert!(
            readme.contains(&block),
            "README.md lacks the current table of {} (run scripts/umn_reproduction.sh):\n{block}",
            s.display()
        );
    }
}

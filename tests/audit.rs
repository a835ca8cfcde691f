//! `gaincert audit` and `gaincert merge` through the real binary: a SIGKILLed audit resumed
//! equals an uninterrupted one byte for byte; shards merged equal a single run; a folder with
//! corrupt files among good ones; thread-count determinism; closed-form values of one row.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gaincert"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).env("CI", "1").output().expect("the binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn show(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        text(&o.stdout),
        text(&o.stderr)
    )
}

fn s(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

const PANDA: &str = "specs/panda/study.json";
const UMN: &str = "specs/umn/study.json";
/// Cheap certificate settings for the debug-build binary (the bounds hold at any setting).
const FAST: [&str; 6] = [
    "--initial-samples",
    "64",
    "--tolerance",
    "0.05",
    "--max-samples",
    "4096",
];

fn generate_args<'a>(count: &'a str, out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "audit",
        "--study",
        PANDA,
        "--criterion",
        "eq19",
        "--generate",
        count,
        "--seed",
        "7",
        "--out",
        out,
    ];
    v.extend_from_slice(&FAST);
    v.extend_from_slice(extra);
    v
}

/// Rows of a CSV audit file: (id, cells) after the metadata line and the header.
fn rows(path: &Path) -> Vec<Vec<String>> {
    let t = std::fs::read_to_string(path).unwrap();
    let mut lines = t.lines();
    assert!(lines.next().unwrap().starts_with("# {\"schema\":\"gaincert.audit.v2\""));
    let header = lines.next().unwrap();
    let mut rd = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(t.as_bytes());
    let mut out: Vec<Vec<String>> = rd
        .records()
        .skip(2)
        .map(|r| r.unwrap().iter().map(str::to_owned).collect())
        .collect();
    for r in &mut out {
        assert_eq!(r.len(), header.split(',').count());
        r.shrink_to_fit();
    }
    out
}

fn col(name: &str) -> usize {
    gaincert::audit::row::COLUMNS.iter().position(|c| *c == name).unwrap()
}

/// A workload long enough that the kill lands mid-run: the Panda at the audit's default
/// settings in release builds (CI), the cheaper UMN arm at coarse settings in debug builds.
fn kill_workload() -> (&'static str, usize, Vec<&'static str>) {
    if cfg!(debug_assertions) {
        (UMN, 1000, FAST.to_vec())
    } else {
        (PANDA, 1500, Vec::new())
    }
}

#[test]
fn a_killed_audit_resumes_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("reference.csv");
    let killed = dir.path().join("killed.csv");
    let (study, n, settings) = kill_workload();
    let count = n.to_string();
    let args = |out: &Path, extra: &[&'static str]| -> Vec<String> {
        let mut v: Vec<String> = [
            "audit",
            "--study",
            study,
            "--criterion",
            "eq19",
            "--generate",
            &count,
            "--seed",
            "7",
            "--jobs",
            "2",
            "--out",
            s(out),
        ]
        .iter()
        .map(|x| x.to_string())
        .collect();
        v.extend(settings.iter().chain(extra).map(|x| x.to_string()));
        v
    };
    let o = bin().args(args(&reference, &[])).env("CI", "1").output().unwrap();
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", show(&o));

    // Start the same audit and SIGKILL it once some rows are on disk.
    let mut child = bin()
        .args(args(&killed, &[]))
        .env("CI", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        let lines = std::fs::read_to_string(&killed).map(|t| t.lines().count()).unwrap_or(0);
        if lines >= 2 + 12 {
            break;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the audit finished before it could be killed: raise the workload"
        );
        assert!(t0.elapsed() < Duration::from_secs(300), "no rows appeared");
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap(); // SIGKILL: no chance to flush or clean up
    let status = child.wait().unwrap();
    assert!(!status.success(), "killed, not finished");
    let partial = std::fs::read_to_string(&killed).unwrap();
    let done = partial.matches('\n').count() - 2; // whole rows

    assert!(done < n, "killed after {done} of {n} rows");
    // Simulate the worst a kill can leave: a torn last line.
    std::fs::OpenOptions::new()
        .append(true)
        .open(&killed)
        .unwrap()
        .write_all(b"gen-0000999,pass,0.1")
        .unwrap();

    let o = bin()
        .args(args(&killed, &["--resume"]))
        .env("CI", "1")
        .output()
        .unwrap();
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", show(&o));
    let out = text(&o.stdout);
    assert!(out.contains("dropped the torn last line"), "{out}");
    // The finished rows were kept, not recomputed.
    let resumed: usize = out
        .lines()
        .next()
        .and_then(|l| {
            l.split("; ")
                .find_map(|p| p.strip_suffix(" finished rows resumed from the file"))
        })
        .and_then(|x| x.parse().ok())
        .unwrap_or(0);
    assert!(
        resumed == done && resumed > 0,
        "resumed {resumed}, the file had {done} whole rows: {out}"
    );
    assert!(
        out.starts_with(&format!("audited {} trajectories", n - resumed)),
        "{out}"
    );
    assert_eq!(
        std::fs::read(&killed).unwrap(),
        std::fs::read(&reference).unwrap(),
        "resumed file differs from the uninterrupted run"
    );
    assert_eq!(
        std::fs::read(dir.path().join("killed.h0.svg")).unwrap(),
        std::fs::read(dir.path().join("reference.h0.svg")).unwrap()
    );

    // Resuming a finished audit computes nothing and changes nothing.
    let o = bin()
        .args(args(&killed, &["--resume"]))
        .env("CI", "1")
        .output()
        .unwrap();
    assert!(text(&o.stdout).starts_with("audited 0 trajectories"), "{}", show(&o));
    assert_eq!(std::fs::read(&killed).unwrap(), std::fs::read(&reference).unwrap());
}

#[test]
fn three_shards_merge_to_the_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    let single = p("single.csv");
    let o = run(&generate_args("30", s(&single), &[]));
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", show(&o));
    let single_code = o.status.code();
    let mut shard_rows = 0;
    for k in 1..=3 {
        let f = p(&format!("shard-{k}.csv"));
        let spec = format!("{k}/3");
        let o = run(&generate_args("30", s(&f), &["--shard", &spec, "--jobs", "1"]));
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", show(&o));
        let n = rows(&f).len();
        assert!(n > 0 && n < 30, "shard {k} has {n} rows");
        shard_rows += n;
    }
    assert_eq!(shard_rows, 30, "the shards partition the inputs");
    let merged = p("merged.csv");
    let o = run(&[
        "merge",
        s(&p("shard-3.csv")),
        s(&p("shard-1.csv")),
        s(&p("shard-2.csv")),
        "--out",
        s(&merged),
    ]);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", show(&o));
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        std::fs::read(&single).unwrap(),
        "merge differs from the single run"
    );
    assert_eq!(o.status.code(), single_code, "merge exits as the single run");
    // An existing output, here one of the inputs, is never overwritten.
    let before = std::fs::read(p("shard-1.csv")).unwrap();
    for out in [p("shard-1.csv"), merged.clone()] {
        let o = run(&[
            "merge",
            s(&p("shard-1.csv")),
            s(&p("shard-2.csv")),
            s(&p("shard-3.csv")),
            "--out",
            s(&out),
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", show(&o));
        assert!(text(&o.stderr).contains("the output file exists"), "{}", show(&o));
    }
    assert_eq!(std::fs::read(p("shard-1.csv")).unwrap(), before, "an input was changed");

    // A missing shard is named.
    let o = run(&[
        "merge",
        s(&p("shard-1.csv")),
        s(&p("shard-3.csv")),
        "--out",
        s(&p("m2.csv")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(text(&o.stderr).contains("missing shard 2/3"), "{}", show(&o));
    assert!(!p("m2.csv").exists());
    // An unfinished shard is refused.
    let t = std::fs::read_to_string(p("shard-2.csv")).unwrap();
    let cut: String = t
        .lines()
        .take(t.lines().count() - 1)
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(p("shard-2-cut.csv"), cut).unwrap();
    let o = run(&[
        "merge",
        s(&p("shard-1.csv")),
        s(&p("shard-2-cut.csv")),
        s(&p("shard-3.csv")),
        "--out",
        s(&p("m3.csv")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        text(&o.stderr).contains("is unfinished") && text(&o.stderr).contains("--resume"),
        "{}",
        show(&o)
    );
    // A shard of another audit (another seed) is refused, naming the field.
    let other = p("other.csv");
    let mut args = generate_args("30", s(&other), &["--shard", "2/3"]);
    let seed = args.iter().position(|a| *a == "--seed").unwrap() + 1;
    args[seed] = "8";
    run(&args);
    let o = run(&[
        "merge",
        s(&p("shard-1.csv")),
        s(&other),
        s(&p("shard-3.csv")),
        "--out",
        s(&p("m4.csv")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        text(&o.stderr).contains("different audit") && text(&o.stderr).contains("`seed`"),
        "{}",
        show(&o)
    );
}

#[test]
fn corrupt_files_among_good_ones_are_each_reported_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("folder.csv");
    let o = run(&[
        "audit",
        "--study",
        UMN,
        "--criterion",
        "eq19",
        "--trajectories",
        "tests/data/audit/folder",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let rows = rows(&out);
    let by_id = |id: &str| {
        rows.iter()
            .find(|r| r[0] == id)
            .unwrap_or_else(|| panic!("no row {id}"))
    };
    let good = [
        "joint1_sweep.csv",
        "ros_cubic.yaml",
        "sub/ros_quintic.json",
        "sub/umn_ok.csv",
    ];
    let bad = [
        (
            "bad/nan.csv",
            "bad/nan.csv:3:5: field `joint1`: NaN is not a finite number",
        ),
        ("bad/unknown_joint.csv", "unknown joint `joint2`"),
        ("bad/syntax_error.yaml", "bad/syntax_error.yaml:6:"),
        ("bad/non_monotonic.csv", "strictly increasing"),
        ("bad/empty.csv", "the header must start with the time column"),
        ("bad/no_time.csv", "got `joint1,joint3`"),
        ("bad/notes.txt", "unknown trajectory file type"),
    ];
    assert_eq!(
        rows.len(),
        good.len() + bad.len(),
        "one row per non-hidden file: {rows:?}"
    );
    for id in good {
        let r = by_id(id);
        assert!(r[1] == "pass" || r[1] == "fail", "{r:?}");
        let lb: f64 = r[col("inf_sigma_min_s_lower_bound_m_per_n")].parse().unwrap();
        assert!(lb > 0.0 && r[col("error")].is_empty(), "{r:?}");
    }
    let (stdout, stderr) = (text(&o.stdout), text(&o.stderr));
    for (id, reason) in bad {
        let r = by_id(id);
        assert_eq!(r[1], "error", "{r:?}");
        assert!(
            r[col("error")].contains(reason),
            "{id}: {:?} lacks {reason:?}",
            r[col("error")]
        );
        assert!(
            stderr.contains(&format!("  {id}: ")),
            "stderr does not list {id}: {stderr}"
        );
    }
    assert!(stdout.contains("7 bad input"), "{stdout}");
    assert!(text(&o.stderr).contains("7 of 11 inputs are bad"), "{}", show(&o));
}

#[test]
fn thread_count_does_not_change_a_byte() {
    let dir = tempfile::tempdir().unwrap();
    for ext in ["csv", "jsonl"] {
        let a = dir.path().join(format!("j1.{ext}"));
        let b = dir.path().join(format!("j2.{ext}"));
        let oa = run(&generate_args("20", s(&a), &["--jobs", "1"]));
        let ob = run(&generate_args("20", s(&b), &["--jobs", "2"]));
        assert!(matches!(oa.status.code(), Some(0 | 1)), "{}", show(&oa));
        assert_eq!(oa.status.code(), ob.status.code());
        assert_eq!(
            std::fs::read(&a).unwrap(),
            std::fs::read(&b).unwrap(),
            "{ext} differs between --jobs 1 and 2"
        );
    }
    // The two formats carry the same values.
    let csv = rows(&dir.path().join("j1.csv"));
    let jsonl = std::fs::read_to_string(dir.path().join("j1.jsonl")).unwrap();
    let objs: Vec<serde_json::Value> = jsonl
        .lines()
        .skip(1)
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(csv.len(), objs.len());
    for (r, o) in csv.iter().zip(&objs) {
        assert_eq!(o["id"], r[0].as_str());
        let lb: f64 = r[col("max_h0_m_per_n")].parse().unwrap();
        assert_eq!(o["max_h0_m_per_n"].as_f64().unwrap(), lb);
    }
}

/// The UMN arm with joint 1 sweeping −0.5 → 0.5 rad in 2 s and joint 3 fixed at −1.2 rad:
/// S(q1, q3) = R(q1) S(0, q3) R(q1)ᵀ, so σmin(S) and σmin(J) are constant along the path and
/// equal the 2×2 closed forms; the tip runs on a circle of radius |p| through 1 rad.
#[test]
fn one_row_matches_the_closed_form() {
    let (l1, l2, q3) = (0.388_f64, 0.398_f64, -1.2_f64);
    let (w1, w3) = (1.0 / 315.0, 1.0 / 111.0);
    // At q1 = 0: p = (l1 + l2 cos q3, l2 sin q3); columns z × (p − p_i).
    let p = [l1 + l2 * q3.cos(), l2 * q3.sin()];
    let c1 = [-p[1], p[0]];
    let c3 = [-l2 * q3.sin(), l2 * q3.cos()];
    let eig_min = |a: f64, b: f64, c: f64| 0.5 * (a + c) - (0.25 * (a - c).powi(2) + b * b).sqrt();
    let sm = [
        w1 * c1[0] * c1[0] + w3 * c3[0] * c3[0],
        w1 * c1[0] * c1[1] + w3 * c3[0] * c3[1],
        w1 * c1[1] * c1[1] + w3 * c3[1] * c3[1],
    ];
    let sigma_min_s = eig_min(sm[0], sm[1], sm[2]);
    let jjt = [
        c1[0] * c1[0] + c3[0] * c3[0],
        c1[0] * c1[1] + c3[0] * c3[1],
        c1[1] * c1[1] + c3[1] * c3[1],
    ];
    let sigma_min_j = eig_min(jjt[0], jjt[1], jjt[2]).sqrt();
    // Structured gain ‖S(q1)⁻¹ e_x‖ = ‖S0⁻¹ R(−q1) e_x‖, its sup over q1 ∈ [−0.5, 0.5] by dense sampling.
    let det = sm[0] * sm[2] - sm[1] * sm[1];
    let g_sup = (0..=100_000)
        .map(|i| {
            let a = -(-0.5 + i as f64 * 1e-5);
            let (x, y) = (a.cos(), a.sin());
            ((sm[2] * x - sm[1] * y).powi(2) + (-sm[1] * x + sm[0] * y).powi(2)).sqrt() / det
        })
        .fold(0.0, f64::max);

    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir(&input).unwrap();
    std::fs::copy("tests/data/audit/folder/joint1_sweep.csv", input.join("sweep.csv")).unwrap();
    let tol = 0.01;
    for (h0, verdict, code) in [(0.5 * sigma_min_s, "pass", 0), (1.5 * sigma_min_s, "fail", 1)] {
        let out = dir.path().join(format!("{verdict}.csv"));
        let h = format!("{h0:e}");
        let o = run(&[
            "audit",
            "--study",
            UMN,
            "--criterion",
            "eq19",
            "--trajectories",
            s(&input),
            "--out",
            s(&out),
            "--h0",
            &h,
            "--tolerance",
            "0.01",
        ]);
        assert_eq!(o.status.code(), Some(code), "{}", show(&o));
        let r = &rows(&out)[0];
        let f = |c: &str| -> f64 { r[col(c)].parse().unwrap() };
        assert_eq!(r[1], verdict);
        let lb = f("inf_sigma_min_s_lower_bound_m_per_n");
        // Certified: below the true infimum, and within the tolerance of it once converged.
        assert_eq!(r[col("converged")], "true");
        assert!(
            lb <= sigma_min_s * (1.0 + 1e-12) && lb >= (1.0 - tol) * sigma_min_s * (1.0 - 1e-12),
            "lb {lb} vs σmin {sigma_min_s}"
        );
        assert_eq!(f("max_h0_m_per_n"), lb, "eq. 19: the largest certified H0 is the bound");
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(
            rel(f("min_sigma_min_j_m_per_rad"), sigma_min_j) < 1e-9,
            "{} vs {sigma_min_j}",
            f("min_sigma_min_j_m_per_rad")
        );
        // The tip path is an arc of radius |p| through 1 rad; the polyline through ≥ 64 samples
        // of a 1 rad arc is short by at most (Δφ)²/24 ≈ 1e-5 relative.
        let len = (p[0] * p[0] + p[1] * p[1]).sqrt();
        assert!(rel(f("length_m"), len) < 2e-5, "{} vs {len}", f("length_m"));
        assert_eq!(f("duration_s"), 2.0);
        let hs = f("max_h0_structured_m_per_n");
        assert!(
            hs <= 1.0 / g_sup * (1.0 + 1e-9) && hs >= 1.0 / ((1.0 + tol) * g_sup) * (1.0 - 1e-6),
            "{hs} vs {}",
            1.0 / g_sup
        );
        // Singular margin: certified σmin(J) over Σ e_k, so positive and below σmin(J)/e-norm.
        assert!(f("singular_margin_rad") > 0.0);
    }
}

#[test]
fn manifest_lines_good_and_bad() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.csv");
    // The study's own settings, to compare with `certify` on the same arc.
    let o = run(&[
        "audit",
        "--study",
        UMN,
        "--criterion",
        "eq19",
        "--manifest",
        "tests/data/audit/manifest.jsonl",
        "--out",
        s(&out),
        "--tolerance",
        "0.001",
        "--initial-samples",
        "256",
        "--max-samples",
        "1048576",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let rows = rows(&out);
    let by_id = |id: &str| {
        rows.iter()
            .find(|r| r[0] == id)
            .unwrap_or_else(|| panic!("no row {id} in {rows:?}"))
    };
    for (id, reason) in [
        ("unreachable", "manifest.jsonl:6: field `trajectory`: IK fails"),
        ("typo", "manifest.jsonl:7:"),
        ("manifest.jsonl:8", "manifest.jsonl:8:"),
        ("arc-study~2", "manifest.jsonl:9: field `id`"),
        ("missing", "cannot read file"),
        ("bad-nan", "folder/bad/nan.csv:3:5"),
    ] {
        let r = by_id(id);
        assert_eq!(r[1], "error", "{r:?}");
        assert!(
            r[col("error")].contains(reason),
            "{id}: {:?} lacks {reason:?}",
            r[col("error")]
        );
    }
    assert!(by_id("typo")[col("error")].contains("unknown field `centre_m`"));
    // A file named directly and through a joint_csv spec give the same row values.
    assert_eq!(by_id("sweep-file")[1..], by_id("sweep-spec")[1..]);
    // The study's arc, audited from the manifest, gives certify's bound exactly.
    let cert_dir = dir.path().join("cert");
    let o = run(&["certify", UMN, "--criterion", "eq19", "--out", s(&cert_dir)]);
    assert!(o.status.success(), "{}", show(&o));
    let cert: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cert_dir.join("certificate.json")).unwrap()).unwrap();
    let arc = by_id("arc-study");
    let lb: f64 = arc[col("max_h0_m_per_n")].parse().unwrap();
    assert_eq!(lb, cert["h0"]["max_certified"].as_f64().unwrap());
    let hs: f64 = arc[col("max_h0_structured_m_per_n")].parse().unwrap();
    assert_eq!(hs, cert["h0"]["max_certified_structured"].as_f64().unwrap());
    assert_eq!(arc[1], "pass", "the paper's H0 = 0.0003 m/N is certified on its arc");
}

#[test]
fn existing_files_and_bad_options_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.csv");
    let o = run(&generate_args("3", s(&out), &[]));
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", show(&o));
    let before = std::fs::read(&out).unwrap();
    let o = run(&generate_args("3", s(&out), &[]));
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("pass --resume"), "{}", show(&o));
    let o = run(&generate_args("3", s(&out), &["--resume", "--h0", "0.001"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("different audit")
            && text(&o.stderr).contains("`h0_m_per_n` is 0.0002 in the file, 0.001 now"),
        "{}",
        show(&o)
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "a refused resume leaves the file alone"
    );
    let other = |extra: &[&str], needle: &str| {
        let f = dir.path().join("x.csv");
        let o = run(&generate_args("3", s(&f), extra));
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", show(&o));
        assert!(text(&o.stderr).contains(needle), "{extra:?}: {}", show(&o));
    };
    other(&["--shard", "4/3"], "--shard");
    other(&["--shard", "0/3"], "1 ≤ K ≤ N");
    other(&["--tolerance", "2"], "--tolerance");
    other(&["--h0=-1"], "--h0");
    other(&["--jobs", "0"], "--jobs");
    let o = run(&[
        "audit",
        "--study",
        PANDA,
        "--criterion",
        "eq19",
        "--generate",
        "3",
        "--seed",
        "1",
        "--out",
        s(&dir.path().join("a.txt")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains(".csv` or `.jsonl`"), "{}", show(&o));
    let o = run(&[
        "audit",
        "--study",
        UMN,
        "--criterion",
        "eq19",
        "--trajectories",
        "tests/data/audit/folder",
        "--out",
        "tests/data/audit/folder/new/a.csv",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("inside the --trajectories folder"),
        "{}",
        show(&o)
    );
    assert!(!Path::new("tests/data/audit/folder/new").exists());
    let o = run(&[
        "audit",
        "--study",
        PANDA,
        "--criterion",
        "eq19",
        "--trajectories",
        s(&dir.path().join("nope")),
        "--out",
        s(&dir.path().join("n.csv")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("cannot read folder"), "{}", show(&o));
}

/// The sampled criterion (the default for studies with `environment` and `simulation`): a
/// trajectory that enters the wall gets the sampled-data certificate, the same one `certify`
/// computes for the study's own arc; one that stays clear of it has no contact loop to certify
/// and passes; a study without the sections is refused before anything is written.
#[test]
fn sampled_criterion_certifies_contact_and_passes_free_motion() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = dir.path().join("m.jsonl");
    // The study's arc (radius 0.565 m, wall at 0.53 m) and one of radius 0.45 m that never
    // reaches the wall.
    std::fs::write(
        &manifest,
        "{\"id\": \"arc-study\", \"trajectory\": {\"kind\": \"arc\", \"center_m\": [0.0, 0.0], \"radius_m\": 0.565, \
         \"start_angle_deg\": -30.0, \"end_angle_deg\": 30.0, \"speed_m_per_s\": 0.42, \"elbow\": \"negative\"}}\n\
         {\"id\": \"arc-free\", \"trajectory\": {\"kind\": \"arc\", \"center_m\": [0.0, 0.0], \"radius_m\": 0.45, \
         \"start_angle_deg\": -30.0, \"end_angle_deg\": 30.0, \"speed_m_per_s\": 0.42, \"elbow\": \"negative\"}}\n",
    )
    .unwrap();
    let cert_dir = dir.path().join("cert");
    let o = run(&["certify", UMN, "--out", s(&cert_dir)]);
    assert_eq!(o.status.code(), Some(1), "{}", show(&o));
    let cert: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cert_dir.join("certificate.json")).unwrap()).unwrap();
    let max_sampled = cert["sampled"]["max_certified"]["certified_h0_m_per_n"]
        .as_f64()
        .unwrap();
    let predicted = cert["sampled"]["predicted_boundary"]["stable_h0_m_per_n"]
        .as_f64()
        .unwrap();
    let proposed = cert["h0"]["requested"][0]["h0_m_per_n"].as_f64().unwrap();
    assert!(max_sampled < proposed, "the UMN finding: {max_sampled} < {proposed}");

    let audit = |out: &Path, extra: &[&str]| {
        let mut a = vec!["audit", "--study", UMN, "--manifest", s(&manifest), "--out", s(out)];
        a.extend_from_slice(extra);
        run(&a)
    };
    let out = dir.path().join("default.csv");
    let o = audit(&out, &[]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "the proposed H0 fails on the arc: {}",
        show(&o)
    );
    let meta = std::fs::read_to_string(&out).unwrap();
    assert!(
        meta.lines().next().unwrap().contains("\"criterion\":\"sampled\""),
        "{meta}"
    );
    assert!(
        text(&o.stdout).contains("1 trajectories enter the wall, 0 of them certified"),
        "{}",
        show(&o)
    );
    let rs = rows(&out);
    let by_id = |id: &str| rs.iter().find(|r| r[0] == id).unwrap().clone();
    let arc = by_id("arc-study");
    assert_eq!((arc[1].as_str(), arc[col("contact")].as_str()), ("fail", "true"));
    assert_eq!(arc[col("sampled_certified")], "false");
    // The same set-up as certify's main trajectory. The bisections start from different
    // brackets (certify's also holds the compared H0 values), so they agree to their relative
    // tolerance: each end bracket is narrower than it.
    let tol = cert["sampled"]["options"]["relative_tolerance"].as_f64().unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= tol * (1.0 + tol) * a.max(b);
    let row_max: f64 = arc[col("max_h0_sampled_m_per_n")].parse().unwrap();
    assert!(close(row_max, max_sampled), "{row_max} vs certify's {max_sampled}");
    let row_pred: f64 = arc[col("predicted_boundary_m_per_n")].parse().unwrap();
    assert!(close(row_pred, predicted), "{row_pred} vs certify's {predicted}");
    // eq. (19) is still reported: it certifies the proposed H0 on this arc.
    assert!(arc[col("max_h0_m_per_n")].parse::<f64>().unwrap() > proposed);
    let free = by_id("arc-free");
    assert_eq!(
        (
            free[1].as_str(),
            free[col("contact")].as_str(),
            free[col("sampled_certified")].as_str()
        ),
        ("pass", "false", "true")
    );
    assert_eq!(free[col("max_h0_sampled_m_per_n")], "");

    // Below the largest sampled-certified H0 both pass; `both` then also needs eq. (19).
    let h = format!("{:e}", 0.5 * row_max.min(max_sampled));
    let out = dir.path().join("low.csv");
    let o = audit(&out, &["--h0", &h, "--criterion", "both"]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let rs = rows(&out);
    assert!(
        rs.iter()
            .all(|r| r[1] == "pass" && r[col("sampled_certified")] == "true"),
        "{rs:?}"
    );

    // A study without `environment` and `simulation` cannot serve the sampled criterion.
    let bare = dir.path().join("bare");
    std::fs::create_dir(&bare).unwrap();
    for f in ["robot.json", "gains.json"] {
        std::fs::copy(Path::new("specs/umn").join(f), bare.join(f)).unwrap();
    }
    let mut study: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("specs/umn/study.json").unwrap()).unwrap();
    let obj = study.as_object_mut().unwrap();
    for k in ["environment", "simulation", "reference", "sweep"] {
        obj.remove(k);
    }
    let bare_study = bare.join("study.json");
    std::fs::write(&bare_study, serde_json::to_string_pretty(&study).unwrap()).unwrap();
    let out = dir.path().join("bare.csv");
    let o = run(&[
        "audit",
        "--study",
        s(&bare_study),
        "--criterion",
        "sampled",
        "--manifest",
        s(&manifest),
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(text(&o.stderr).contains("--criterion"), "{}", show(&o));
    assert!(!out.exists(), "nothing is written for a refused audit");
}

/// Every entry under `--trajectories` that is not a folder is an input: links that dangle or
/// loop, a FIFO, a link to `/dev/zero` and a link to a folder each become a bad-input row saying
/// what they are (on stderr and in the row), never a silent skip and never a blocking read.
#[cfg(unix)]
#[test]
fn special_files_under_the_folder_are_bad_input_rows() {
    use std::os::unix::fs::symlink;
    let dir = tempfile::tempdir().unwrap();
    let tr = dir.path().join("tr");
    std::fs::create_dir_all(tr.join("sub")).unwrap();
    std::fs::copy("tests/data/trajectories/umn_ok.csv", tr.join("umn_ok.csv")).unwrap();
    symlink("nowhere.csv", tr.join("dangling.csv")).unwrap();
    symlink("loop_b.csv", tr.join("loop_a.csv")).unwrap();
    symlink("loop_a.csv", tr.join("loop_b.csv")).unwrap();
    symlink("/dev/zero", tr.join("zero.csv")).unwrap();
    symlink("..", tr.join("sub").join("up")).unwrap();
    let fifo = tr.join("fifo.csv");
    let made = Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
    let out = dir.path().join("audit.csv");
    let started = Instant::now();
    let o = run(&[
        "audit",
        "--study",
        UMN,
        "--criterion",
        "eq19",
        "--trajectories",
        s(&tr),
        "--out",
        s(&out),
    ]);
    assert!(
        started.elapsed() < Duration::from_secs(60),
        "the audit must not block on the FIFO"
    );
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let err = text(&o.stderr);
    let mut expected = vec![
        ("dangling.csv", "No such file"),
        ("loop_a.csv", "symbolic links"),
        ("loop_b.csv", "symbolic links"),
        ("zero.csv", "not a regular file"),
        ("sub/up", "unknown trajectory file type"),
    ];
    if made {
        expected.push(("fifo.csv", "not a regular file"));
    }
    let table = rows(&out);
    for (id, why) in &expected {
        assert!(
            err.lines().any(|l| l.contains(&format!("{id}: ")) && l.contains(why)),
            "stderr lacks {id}: {why}\n{err}"
        );
        let row = table
            .iter()
            .find(|r| r[0] == *id)
            .unwrap_or_else(|| panic!("no row for {id}"));
        assert_eq!(row[1], "error", "{row:?}");
        assert!(row.last().unwrap().contains(why), "{row:?}");
    }
    assert_eq!(
        table.len(),
        expected.len() + 1,
        "one row per entry, the good file included"
    );
    assert!(
        !text(&o.stdout).contains("bad inputs:"),
        "bad-input reasons go to stderr"
    );
}

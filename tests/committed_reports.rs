//! The committed example reports are what the binary writes today: each is regenerated with the
//! command it records (`reports/<name>/report.md`, "regenerate with"), in a scratch copy of the
//! specs so that the recorded paths are the same, and every file must equal the committed bytes.
//! A change that alters results must regenerate them (README, "The certificate report").
//!
//! The UMN report runs in the suite (about a minute). The Panda report's sampled-data section
//! takes tens of minutes on two cores, more than CI's budget, so its test is `#[ignore]`d:
//! `cargo test --release --test committed_reports -- --ignored` runs it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every file under `dir`, by path relative to it.
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        assert!(p.is_file(), "{} is not a file", p.display());
        out.insert(p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
    }
    out
}

/// The command a committed report records, as arguments after `gaincert`.
fn recorded_command(name: &str) -> Vec<String> {
    let md = std::fs::read_to_string(repo().join("reports").join(name).join("report.md")).unwrap();
    let line = md
        .lines()
        .find(|l| l.starts_with("gaincert report "))
        .unwrap_or_else(|| panic!("reports/{name}/report.md records no `gaincert report` command"));
    line.split_whitespace().skip(1).map(str::to_owned).collect()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let dest = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &dest);
        } else {
            std::fs::copy(&p, &dest).unwrap();
        }
    }
}

fn regenerates_byte_for_byte(name: &str) {
    let args = recorded_command(name);
    assert!(
        args.windows(2)
            .any(|w| w[0] == "--out" && w[1] == format!("reports/{name}")),
        "reports/{name} records {args:?}"
    );
    let scratch = tempfile::tempdir().unwrap();
    copy_dir(&repo().join("specs"), &scratch.path().join("specs"));
    let o = Command::new(env!("CARGO_BIN_EXE_gaincert"))
        .args(&args)
        .current_dir(scratch.path())
        .env("CI", "1")
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "gaincert {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&o.stderr)
    );
    let committed = files(&repo().join("reports").join(name));
    let fresh = files(&scratch.path().join("reports").join(name));
    assert_eq!(
        committed.keys().collect::<Vec<_>>(),
        fresh.keys().collect::<Vec<_>>(),
        "reports/{name}: the files differ"
    );
    let differ: Vec<_> = committed
        .iter()
        .filter(|(f, bytes)| fresh[*f] != **bytes)
        .map(|(f, _)| f.display().to_string())
        .collect();
    assert!(
        differ.is_empty(),
        "reports/{name}: {differ:?} differ from what `gaincert {}` writes now; regenerate the committed report",
        args.join(" ")
    );
}

#[test]
fn the_committed_umn_report_is_what_the_binary_writes() {
    regenerates_byte_for_byte("umn");
}

#[test]
#[ignore = "the Panda's sampled-data section takes tens of minutes on two cores"]
fn the_committed_panda_report_is_what_the_binary_writes() {
    regenerates_byte_for_byte("panda");
}

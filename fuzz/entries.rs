//! The fuzz entry points: one per input kind, each feeding arbitrary bytes to gaincert's real
//! public loader and accepting `Ok` or a typed error, never a panic.
//!
//! Shared, unchanged, by the libFuzzer targets of this crate (`fuzz_targets/*.rs`, through the
//! `gaincert_fuzz` library whose root is this file) and by the stable replay test
//! `tests/fuzz_corpus.rs` (`#[path = "../fuzz/entries.rs"] mod entries;`), so the corpus replayed
//! in `cargo test` goes through exactly the code that was fuzzed. Only gaincert's public API and
//! std are used.
//!
//! Text loaders get `std::str::from_utf8(data)` (invalid UTF-8 returns at once: the file readers
//! refuse it before any parser). Path-based loaders get the bytes written to a fresh file in a
//! per-process scratch folder ([`scratch_dir`]) that also holds copies of the UMN robot, gains and
//! trajectory files, so a study's `robot`, `gains` and trajectory `path` references resolve.

use gaincert::audit::Format;
use gaincert::input::{InputError, InputLog};
use gaincert::model::{Chain, gains, robot_json, urdf};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

/// A fuzz entry: consumes any bytes; returns normally unless gaincert panics.
pub type Entry = fn(&[u8]);

/// Every target: its name (the fuzz target `fuzz_targets/<name>.rs` and the seed folder
/// `fuzz/corpus/<name>/`) and its entry.
pub const TARGETS: &[(&str, Entry)] = &[
    ("study", study),
    ("robot_json", robot_json),
    ("urdf", urdf),
    ("gains_json", gains_json),
    ("ros2_yaml", ros2_yaml),
    ("joint_csv", joint_csv),
    ("ros_yaml", ros_yaml),
    ("ros_json", ros_json),
    ("manifest", manifest),
    ("merge_csv", merge_csv),
    ("merge_jsonl", merge_jsonl),
    ("baseline", baseline),
    ("scan_configs", scan_configs),
];

const UMN_ROBOT: &str = include_str!("../specs/umn/robot.json");
const UMN_GAINS: &str = include_str!("../specs/umn/gains.json");

/// Files copied into the scratch folder (name there, contents), for the study target.
const SCRATCH_FILES: &[(&str, &str)] = &[
    ("robot.json", UMN_ROBOT),
    ("gains.json", UMN_GAINS),
    ("traj.csv", include_str!("../tests/data/trajectories/umn_ok.csv")),
    ("traj.yaml", include_str!("../tests/data/trajectories/ros_cubic.yaml")),
    ("traj.json", include_str!("../tests/data/trajectories/ros_quintic.json")),
];

/// The UMN arm (specs/umn/robot.json), loaded once: the chain of the gains and trajectory targets.
pub fn umn_chain() -> &'static Chain {
    static CHAIN: OnceLock<Chain> = OnceLock::new();
    CHAIN.get_or_init(|| {
        robot_json::load(Path::new("specs/umn/robot.json"), UMN_ROBOT).expect("specs/umn/robot.json loads")
    })
}

/// The per-process scratch folder (`$TMPDIR/gaincert-fuzz-<pid>`), created once with the
/// [`SCRATCH_FILES`]. Left behind when a fuzzer is killed; the replay test removes it.
pub fn scratch_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("gaincert-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create the fuzz scratch folder");
        for (name, text) in SCRATCH_FILES {
            std::fs::write(dir.join(name), text).expect("write a fuzz scratch file");
        }
        dir
    })
}

/// Writes `data` to a new file `<stem>-<n>.<ext>` of the scratch folder, runs `f` on its path,
/// and removes it (unique names: the replay test runs targets on several threads).
fn with_file(stem: &str, ext: &str, data: &[u8], f: impl FnOnce(&Path)) {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let path = scratch_dir().join(format!("{stem}-{n}.{ext}"));
    std::fs::write(&path, data).expect("write a fuzz input file");
    f(&path);
    let _ = std::fs::remove_file(&path);
}

/// The loader's verdict: any `Ok` or a typed error, whose message must format without panicking.
fn judge<T>(r: Result<T, InputError>) {
    if let Err(e) = r {
        let _ = e.to_string();
    }
}

/// `gaincert::study::Study::load` on a study file next to the UMN robot, gains and trajectories.
pub fn study(data: &[u8]) {
    with_file("study", "json", data, |p| judge(gaincert::study::Study::load(p)));
}

/// `model::robot_json::load`.
pub fn robot_json(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    judge(robot_json::load(Path::new("robot.json"), text));
}

/// `model::urdf::load`, from the first to the last `<link name="…"` of the text (so the seeds'
/// chains resolve and mutations of the names reach the tree), tip offset 0.1 m along z.
pub fn urdf(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let names: Vec<&str> = text
        .split("<link name=\"")
        .skip(1)
        .filter_map(|s| s.split('"').next())
        .collect();
    let base = names.first().copied().unwrap_or("base");
    let tip = names.last().copied().unwrap_or("tip");
    judge(urdf::load(Path::new("robot.urdf"), text, base, tip, [0.0, 0.0, 0.1]));
}

/// `model::gains::load_json` with the UMN chain.
pub fn gains_json(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    judge(gains::load_json(Path::new("gains.json"), text, umn_chain()));
}

/// `check::ros2::parse` (ros2_control parameter YAML).
pub fn ros2_yaml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    judge(gaincert::check::ros2::parse(Path::new("controllers.yaml"), text));
}

/// `trajectory::parse_csv` with the UMN chain.
pub fn joint_csv(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    judge(gaincert::trajectory::parse_csv(
        Path::new("traj.csv"),
        text,
        umn_chain(),
    ));
}

/// `trajectory::parse_ros_yaml` with the UMN chain.
pub fn ros_yaml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    judge(gaincert::trajectory::parse_ros_yaml(
        Path::new("traj.yaml"),
        text,
        umn_chain(),
    ));
}

/// `trajectory::parse_ros_json` with the UMN chain.
pub fn ros_json(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    judge(gaincert::trajectory::parse_ros_json(
        Path::new("traj.json"),
        text,
        umn_chain(),
    ));
}

/// `audit::source::discover` of a JSON Lines manifest, paths outside its folder refused (the
/// default). Its lines are parsed; the files and trajectories they name are not loaded (the
/// workers do that).
pub fn manifest(data: &[u8]) {
    with_file("manifest", "jsonl", data, |p| {
        let source = gaincert::audit::Source::Manifest {
            path: p.to_path_buf(),
            allow_outside_paths: false,
        };
        judge(gaincert::audit::source::discover(&source))
    });
}

/// `audit::row::parse_file` of an audit CSV file (what `merge` and `audit --resume` read).
pub fn merge_csv(data: &[u8]) {
    judge(gaincert::audit::row::parse_file(
        Path::new("audit.csv"),
        Format::Csv,
        data,
    ));
}

/// `audit::row::parse_file` of an audit JSON Lines file.
pub fn merge_jsonl(data: &[u8]) {
    judge(gaincert::audit::row::parse_file(
        Path::new("audit.jsonl"),
        Format::Jsonl,
        data,
    ));
}

/// `check::baseline::load` of a certificate or check report.
pub fn baseline(data: &[u8]) {
    with_file("baseline", "json", data, |p| judge(gaincert::check::baseline::load(p)));
}

/// `analysis::scan_files::read_configs` (scan's `--configs` CSV) with the UMN chain.
pub fn scan_configs(data: &[u8]) {
    with_file("configs", "csv", data, |p| {
        judge(gaincert::analysis::scan_files::read_configs(
            p,
            umn_chain(),
            &mut InputLog::default(),
        ))
    });
}

//! Replays the committed fuzz corpus (`fuzz/corpus/<target>/`: seeds and every crash input found)
//! through the fuzz targets' own entry points (`fuzz/entries.rs`) on the stable toolchain, so CI
//! needs no nightly: every input must give `Ok` or a typed error, never a panic.

#[path = "../fuzz/entries.rs"]
mod entries;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz")
}

/// Sorted names of the entries of `dir` (files or folders as `want_dirs`).
fn names(dir: &Path, want_dirs: bool) -> Vec<String> {
    let rd = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let mut v: Vec<String> = rd
        .map(|e| e.unwrap_or_else(|e| panic!("{}: {e}", dir.display())))
        .filter(|e| e.file_type().map(|t| t.is_dir()).unwrap_or(false) == want_dirs)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

#[test]
fn every_target_has_a_fuzz_target_and_a_non_empty_corpus() {
    let mut targets: Vec<&str> = entries::TARGETS.iter().map(|(n, _)| *n).collect();
    targets.sort_unstable();
    let bins: Vec<String> = names(&fuzz_dir().join("fuzz_targets"), false)
        .into_iter()
        .filter_map(|f| f.strip_suffix(".rs").map(str::to_owned))
        .collect();
    assert_eq!(bins, targets, "fuzz/fuzz_targets/*.rs and entries::TARGETS differ");
    for t in &targets {
        let src = std::fs::read_to_string(fuzz_dir().join("fuzz_targets").join(format!("{t}.rs"))).unwrap();
        assert!(
            src.contains(&format!("gaincert_fuzz::{t}(data)")),
            "fuzz/fuzz_targets/{t}.rs does not call its entry gaincert_fuzz::{t}"
        );
    }
    let corpus = fuzz_dir().join("corpus");
    assert_eq!(
        names(&corpus, true),
        targets,
        "fuzz/corpus/ folders and entries::TARGETS differ"
    );
    for t in &targets {
        assert!(!names(&corpus.join(t), false).is_empty(), "fuzz/corpus/{t}/ is empty");
    }
}

#[test]
fn the_corpus_replays_without_a_panic() {
    let corpus = fuzz_dir().join("corpus");
    let mut failures = Vec::new();
    let mut replayed = 0;
    for (target, entry) in entries::TARGETS {
        for file in names(&corpus.join(target), false) {
            let path = corpus.join(target).join(&file);
            let data = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            if let Err(p) = catch_unwind(AssertUnwindSafe(|| entry(&data))) {
                failures.push(format!("fuzz/corpus/{target}/{file}: {}", panic_message(p.as_ref())));
            }
            replayed += 1;
        }
    }
    let _ = std::fs::remove_dir_all(entries::scratch_dir());
    assert!(replayed > 0, "no corpus files");
    assert!(
        failures.is_empty(),
        "{} of {replayed} corpus inputs panicked:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

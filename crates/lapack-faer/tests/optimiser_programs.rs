//! gaincert's optimiser programs solved again with the provider this build links, against the
//! objectives the other run reached: the cross-check of the two LAPACK providers on the programs
//! gaincert actually solves (Panda, 7 joints: PSD cones of size ≥ 4, where clarabel calls
//! `dpotrf_`, `dsyevr_` and `dgesdd_`).
//!
//! gaincert's `tests/optimize.rs` (`optimiser_programs_saved_for_the_provider_comparison`)
//! writes the programs in clarabel's JSON format, with the objectives of its provider, to
//! `CARGO_TARGET_TMPDIR/lapack_programs/`. `.ci/run` runs the suite with the faer-backed routines,
//! then this test with `--features system` and `GAINCERT_REQUIRE_OTHER_PROVIDER=1`, under which
//! missing programs, or programs written by this same provider, fail.

use clarabel::solver::{DefaultSolver, IPSolver, SolverJSONReadWrite, SolverStatus};
use std::path::Path;

/// Set by `.ci/run`: the other provider's programs must exist (the comparison cannot be skipped).
const REQUIRE_OTHER_PROVIDER: &str = "GAINCERT_REQUIRE_OTHER_PROVIDER";

#[test]
fn optimiser_objectives_agree_with_the_other_provider() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("lapack_programs");
    let required = std::env::var(REQUIRE_OTHER_PROVIDER).is_ok_and(|v| v == "1");
    let manifest = match std::fs::read_to_string(dir.join("manifest.json")) {
        Ok(text) => text,
        Err(e) => {
            assert!(
                !required,
                "{REQUIRE_OTHER_PROVIDER}=1 but {} cannot be read ({e}): run gaincert's tests first",
                dir.join("manifest.json").display()
            );
            println!("no saved programs yet: run `cargo test --release --test optimize` first");
            return;
        }
    };
    let manifest: serde_json::Value = serde_json::from_str(&manifest).expect("manifest.json is JSON");
    let theirs = manifest["provider"].as_str().unwrap_or("");
    if required {
        assert_ne!(
            theirs,
            lapack_faer::PROVIDER,
            "the programs were solved by this provider"
        );
    }
    let programs = manifest["programs"].as_array().expect("a list of programs");
    assert_eq!(programs.len(), 6, "three tasks and structures, two goals each");
    for p in programs {
        let file = p["file"].as_str().expect("a file name");
        let expected = p["objective"].as_f64().expect("an objective");
        let expected_dual = p["dual_objective"].as_f64().expect("a dual objective");
        let mut f = std::fs::File::open(dir.join(file)).expect("the saved program");
        let mut s = DefaultSolver::<f64>::load_from_file(&mut f, None).expect("clarabel's JSON");
        s.solve();
        assert!(
            matches!(s.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved),
            "{file}: {:?}",
            s.solution.status
        );
        let got = s.solution.obj_val;
        // Each run's objective lies within its own duality gap of the optimum (weak duality, to
        // the feasibility residuals); a run stopped at reduced accuracy has a wider gap, and the
        // allowance widens with it.
        let gaps = (got - s.solution.obj_val_dual).abs() + (expected - expected_dual).abs();
        let allowed = 1e-6 * expected.abs() + gaps;
        let rel = (got - expected).abs() / expected.abs().max(1e-300);
        println!(
            "{file}: {got:.12e} ({}, {:?}) vs {expected:.12e} ({theirs}, {}), relative difference {rel:.2e}, \
             duality gaps {gaps:.2e}",
            lapack_faer::PROVIDER,
            s.solution.status,
            p["status"].as_str().unwrap_or("?")
        );
        assert!(
            (got - expected).abs() <= allowed,
            "{file}: providers disagree: {got} vs {expected} (allowed {allowed:.3e})"
        );
    }
}

//! `gaincert corpus` through the real binary: the CI corpus (20 studies of seed 1) holds the
//! acceptance (no refutation: exit 0), its table is the README's, the files it writes agree with
//! it; bad counts are refused.

use std::path::Path;
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gaincert"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn show(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The text between `<!-- NAME:begin -->` and `<!-- NAME:end -->` in README.md.
fn readme_block(name: &str) -> String {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let begin = format!("<!-- {name}:begin -->\n");
    let a = readme.find(&begin).unwrap_or_else(|| panic!("README has no {begin}")) + begin.len();
    let b = readme[a..].find(&format!("<!-- {name}:end -->")).expect("block end") + a;
    readme[a..b].to_owned()
}

#[test]
fn ci_corpus_holds_the_acceptance_and_is_the_readme_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("corpus");
    let o = run(&["corpus", "--count", "20", "--seed", "1", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let table = String::from_utf8(o.stdout.clone()).unwrap();
    assert_eq!(
        table,
        readme_block("corpus-ci"),
        "regenerate the README's CI corpus table"
    );
    assert_eq!(std::fs::read_to_string(out.join("corpus.md")).unwrap(), table);
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("corpus.json")).unwrap()).unwrap();
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 20);
    // The summary counts what the rows say: every certified study's sliding runs at its
    // certified H0 are not unstable, and no study unstable at H0 = 0 is certified.
    for r in rows {
        let res = &r["result"]["Ok"];
        assert!(res.is_object(), "{r}");
        let certified = !res["sampled_h0_m_per_n"].is_null();
        if certified {
            for v in res["sliding_at_certified"].as_array().unwrap() {
                assert_ne!(v, "unstable", "{r}");
            }
        }
        let unstable_at_zero = res["at_zero"].as_array().unwrap().iter().any(|v| v == "unstable");
        assert!(!(certified && unstable_at_zero), "{r}");
        assert!(
            out.join("studies")
                .join(r["name"].as_str().unwrap())
                .join("study.json")
                .is_file()
        );
    }
    assert_eq!(doc["summary"]["refutations"], 0);

    // Study i depends on the seed and i only: --only re-runs two of them, in the order given,
    // to the same rows.
    let again = dir.path().join("only");
    let o = run(&["corpus", "--only", "3,0", "--out", again.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    let doc2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("corpus.json")).unwrap()).unwrap();
    assert_eq!(
        doc2["rows"].as_array().unwrap(),
        &vec![rows[3].clone(), rows[0].clone()]
    );
}

#[test]
fn corpus_refuses_a_count_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    for count in ["0", "10001"] {
        let o = run(&["corpus", "--count", count, "--out", dir.path().to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{}", show(&o));
        assert!(String::from_utf8_lossy(&o.stderr).contains("--count"), "{}", show(&o));
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "nothing written");
    let o = run(&["corpus", "--only", "2,10000", "--out", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--only"), "{}", show(&o));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "nothing written");
}

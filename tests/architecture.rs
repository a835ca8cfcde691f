//! The crate's layers point one way. Every `crate::<module>` path in the library's code (not in
//! comments or test modules) is an edge from the module it appears in to the named top-level
//! module; each edge must go to a lower layer or stay in the same module, so there are no
//! module-level cycles. The layers are the architecture the README describes.

use std::collections::BTreeMap;
use std::path::Path;

/// Top-level modules by layer, lowest first. A module may use only modules of lower layers.
const LAYERS: &[&[&str]] = &[
    &["settings"],
    &["input", "output"],
    &["model"],
    &["linalg"],
    &["kinematics"],
    &["trajectory"],
    &["analysis", "sim"],
    &["study"],
    &["validation"],
    &["optimize", "check", "audit", "corpus", "sweep"],
    &["report"],
    &["cli"],
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// The code of a file without `//` comments and without a trailing `#[cfg(test)]` module.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The top-level modules named by `crate::<name>` in `code`.
fn uses(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        if !name.is_empty() {
            out.push(name);
        }
    }
    out
}

fn visit(dir: &Path, src: &Path, edges: &mut BTreeMap<(String, String), String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            visit(&path, src, edges);
            continue;
        }
        if path.extension().and_then(|e| e.to_str()) != Some("rs") {
            continue;
        }
        let rel = path.strip_prefix(src).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .into_owned();
        let module = first.trim_end_matches(".rs").to_owned();
        if module == "lib" || module == "main" {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for used in uses(&code(&text)) {
            // Macros exported at the crate root (`crate::with_task_dim!`) are not modules.
            if used != module && layer_of(&used).is_some() {
                edges
                    .entry((module.clone(), used))
                    .or_insert_with(|| rel.display().to_string());
            }
        }
    }
}

#[test]
fn every_module_is_in_a_layer() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    for entry in std::fs::read_dir(&src).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if name == "lib" || name == "main" {
            continue;
        }
        assert!(
            layer_of(&name).is_some(),
            "src/{name} is in no layer of tests/architecture.rs"
        );
    }
}

#[test]
fn layers_point_one_way() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut edges = BTreeMap::new();
    visit(&src, &src, &mut edges);
    assert!(
        edges.len() > 20,
        "the scan found only {} edges: is it reading the code?",
        edges.len()
    );
    let upward: Vec<String> = edges
        .iter()
        .filter(|((from, to), _)| layer_of(from).is_some_and(|f| layer_of(to).is_some_and(|t| t >= f)))
        .map(|((from, to), file)| format!("{from} -> {to} (first in src/{file})"))
        .collect();
    assert!(
        upward.is_empty(),
        "edges that do not point down:\n{}",
        upward.join("\n")
    );
}

#[test]
fn the_scan_sees_code_and_skips_comments() {
    let text = "use crate::model::Chain;\n// crate::cli in a comment\nfn f() { crate::sim::run() }\n\
                #[cfg(test)]\nmod tests { use crate::report; }\n";
    assert_eq!(uses(&code(text)), vec!["model", "sim"]);
}

//! Input discovery: a folder of trajectory files, a JSON Lines manifest, or the seeded
//! generator. Each input gets a unique id (rows sort by it, shards hash it, resume skips it).
//! Nothing is loaded here beyond the manifest's lines: files are read by the workers, so a bad
//! file becomes a bad row, not a failed audit.

use crate::input::{Folder, InputError, parse_json, sha256_hex};
use crate::trajectory::TrajectoryDto;
use serde::Deserialize;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// Where the trajectories come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// Every non-hidden file under the folder (recursively): CSV or ROS JointTrajectory files.
    Directory(PathBuf),
    /// A JSON Lines manifest, one `{"id": …, "trajectory": {…}}` or `{"id": …, "file": …}` per line.
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// Follow `file` paths that leave the manifest's folder (absolute, or climbing out with
        /// `..`); refused by default, so that a manifest from elsewhere reads only its own tree.
        allow_outside_paths: bool,
    },
    /// `count` random reachable trajectories from `seed`.
    Generate {
        /// How many.
        count: u64,
        /// Seed.
        seed: u64,
    },
}

/// One input to audit.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// Unique id.
    pub id: String,
    /// Where it was named (`manifest.jsonl:3`, a file path), for messages.
    pub origin: String,
    /// What to load.
    pub kind: ItemKind,
}

/// What an input is.
#[derive(Debug, Clone, PartialEq)]
pub enum ItemKind {
    /// A trajectory file; errors name it relative to `base`.
    File {
        /// Path to read.
        path: PathBuf,
        /// Folder that error messages are relative to.
        base: PathBuf,
    },
    /// A trajectory spec of a manifest line; paths inside are relative to `base`.
    Spec {
        /// The spec.
        spec: Box<TrajectoryDto>,
        /// The manifest's folder, in which the spec's file references resolve.
        base: Folder,
        /// Name of the manifest and line, for error messages.
        origin: String,
    },
    /// Generated trajectory number `index`.
    Generated {
        /// Index (the generator draws it from (seed, index) only).
        index: u64,
    },
    /// An input known to be bad already (an unreadable manifest line, a duplicate id).
    Bad(String),
}

/// The inputs of an audit, sorted by id.
#[derive(Debug, Clone, PartialEq)]
pub struct Inputs {
    /// Items sorted by id (ids unique).
    pub items: Vec<Item>,
    /// `generate`, `trajectories` or `manifest`.
    pub source: &'static str,
    /// Digest of the input set (see [`super::AuditMeta::inputs_sha256`]).
    pub digest: String,
}

/// A manifest line.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestLineDto {
    id: String,
    #[serde(default)]
    trajectory: Option<TrajectoryDto>,
    #[serde(default)]
    file: Option<String>,
    #[serde(default)]
    #[allow(dead_code)]
    comment: Option<String>,
}

/// Width of generated ids: enough digits for `count − 1`, at least 7.
fn gen_width(count: u64) -> usize {
    count.saturating_sub(1).max(1).to_string().len().max(7)
}

/// Id of generated trajectory `index` of `count`.
pub fn generated_id(index: u64, count: u64) -> String {
    format!("gen-{index:0w$}", w = gen_width(count))
}

/// Discovers the inputs of a source.
pub fn discover(source: &Source) -> Result<Inputs, InputError> {
    let (mut items, source_name, digest) = match source {
        Source::Generate { count, seed } => {
            const MAX_GENERATED: u64 = crate::settings::MAX_GENERATED_TRAJECTORIES;
            if *count == 0 || *count > MAX_GENERATED {
                return Err(InputError::new(
                    "--generate",
                    None,
                    format!("expected 1 to {MAX_GENERATED} trajectories, got {count}"),
                ));
            }
            let items = (0..*count)
                .map(|i| Item {
                    id: generated_id(i, *count),
                    origin: String::new(),
                    kind: ItemKind::Generated { index: i },
                })
                .collect();
            let digest = sha256_hex(format!("generate v1 count={count} seed={seed}").as_bytes());
            (items, "generate", digest)
        }
        Source::Directory(dir) => {
            let mut files = Vec::new();
            walk(dir, Path::new(""), &mut files)?;
            let items: Vec<Item> = files
                .into_iter()
                .map(|rel| {
                    let id = rel.iter().map(|c| c.to_string_lossy()).collect::<Vec<_>>().join("/");
                    let origin = id.clone();
                    Item {
                        id: super::row::one_line(&id),
                        origin,
                        kind: ItemKind::File {
                            path: dir.join(&rel),
                            base: dir.clone(),
                        },
                    }
                })
                .collect();
            if items.is_empty() {
                return Err(InputError::new(
                    dir,
                    None,
                    "no trajectory files in the folder (expected .csv, .yaml, .yml or .json files)",
                ));
            }
            let mut ids: Vec<&str> = items.iter().map(|i| i.id.as_str()).collect();
            ids.sort_unstable();
            let digest = sha256_hex(ids.join("\n").as_bytes());
            (items, "trajectories", digest)
        }
        Source::Manifest {
            path,
            allow_outside_paths,
        } => {
            let text = crate::input::read_text(path)?;
            let items = manifest_items(path, &text, *allow_outside_paths);
            if items.is_empty() {
                return Err(InputError::new(
                    path,
                    None,
                    "the manifest has no lines: expected one JSON object per line, {\"id\": …, \"trajectory\": {…}} or {\"id\": …, \"file\": \"…\"}",
                ));
            }
            (items, "manifest", sha256_hex(text.as_bytes()))
        }
    };
    make_unique(&mut items);
    items.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(Inputs {
        items,
        source: source_name,
        digest,
    })
}

/// Duplicate ids (a manifest listing one id twice, file names that differ only in control
/// characters): the later ones become bad inputs with a suffixed, unique id.
fn make_unique(items: &mut [Item]) {
    let mut seen: HashSet<String> = items.iter().map(|i| i.id.clone()).collect();
    let mut first: HashSet<String> = HashSet::with_capacity(items.len());
    for it in items.iter_mut() {
        if first.insert(it.id.clone()) {
            continue;
        }
        let mut k = 2;
        let new = loop {
            let c = format!("{}~{k}", it.id);
            if !seen.contains(&c) {
                break c;
            }
            k += 1;
        };
        let msg = match &it.kind {
            ItemKind::Bad(m) => m.clone(),
            _ => format!(
                "{}: field `id`: {:?} is already the id of another input; ids must be unique",
                it.origin, it.id
            ),
        };
        seen.insert(new.clone());
        it.id = new;
        it.kind = ItemKind::Bad(msg);
    }
}

/// Collects every non-hidden entry under `dir/rel` but its folders, sorted by name, recursing
/// into the folders. Links are not followed into folders (no cycles): a link to a folder, a
/// dangling link, a link loop, a device or a FIFO is collected like a file, and reading it
/// makes it a bad-input row that says what it is, never a silent skip.
fn walk(root: &Path, rel: &Path, out: &mut Vec<PathBuf>) -> Result<(), InputError> {
    let dir = root.join(rel);
    let rd = std::fs::read_dir(&dir).map_err(|e| InputError::new(&dir, None, format!("cannot read folder: {e}")))?;
    let mut entries: Vec<_> = rd.filter_map(Result::ok).collect();
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let name = e.file_name();
        if name.to_string_lossy().starts_with('.') {
            continue;
        }
        let r = rel.join(&name);
        if e.file_type().is_ok_and(|ft| ft.is_dir()) {
            walk(root, &r, out)?;
        } else {
            out.push(r);
        }
    }
    Ok(())
}

/// The items of a manifest: one per non-blank line. A line that does not parse still becomes
/// an item (a bad one), with its `id` if that much could be read, else `<manifest>:<line>`.
fn manifest_items(path: &Path, text: &str, allow_outside_paths: bool) -> Vec<Item> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "manifest".into());
    let folder = Folder::of(path, "manifest", allow_outside_paths);
    let mut items = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let ln = i + 1;
        let origin = format!("{name}:{ln}");
        let shown = Path::new(&name);
        let relocate = |e: InputError| -> String {
            let e = match e.line_col {
                Some((1, c)) => InputError {
                    line_col: Some((ln, c)),
                    ..e
                },
                _ => e.at(ln, 1),
            };
            InputError {
                file: shown.to_path_buf(),
                ..e
            }
            .to_string()
        };
        let item = match parse_json::<ManifestLineDto>(shown, line) {
            Ok(dto) => {
                let id = super::row::one_line(dto.id.trim());
                let kind = if id.is_empty() {
                    ItemKind::Bad(relocate(InputError::new(shown, Some("id"), "expected a non-empty id")))
                } else {
                    match (dto.trajectory, dto.file) {
                        (Some(spec), None) => ItemKind::Spec {
                            spec: Box::new(spec),
                            base: folder.clone(),
                            origin: origin.clone(),
                        },
                        (None, Some(f)) => match folder.resolve(&f) {
                            Ok(path) => ItemKind::File {
                                path,
                                base: folder.dir().to_path_buf(),
                            },
                            Err(why) => ItemKind::Bad(relocate(InputError::new(shown, Some("file"), why))),
                        },
                        (Some(_), Some(_)) => ItemKind::Bad(relocate(InputError::new(
                            shown,
                            Some("file"),
                            "give either `trajectory` or `file`, not both",
                        ))),
                        (None, None) => ItemKind::Bad(relocate(InputError::new(
                            shown,
                            None,
                            "expected `trajectory` (a trajectory object as in a study) or `file` (a .csv, .yaml, .yml or .json path relative to the manifest)",
                        ))),
                    }
                };
                Item {
                    id: if id.is_empty() { origin.clone() } else { id },
                    origin,
                    kind,
                }
            }
            Err(e) => {
                // Keep the line's own id when it has one, so the row is where the user looks.
                let id = serde_json::from_str::<serde_json::Value>(line)
                    .ok()
                    .and_then(|v| {
                        v.get("id")
                            .and_then(|x| x.as_str())
                            .map(|s| super::row::one_line(s.trim()))
                    })
                    .filter(|s| !s.is_empty())
                    .unwrap_or_else(|| origin.clone());
                Item {
                    id,
                    origin,
                    kind: ItemKind::Bad(relocate(e)),
                }
            }
        };
        items.push(item);
    }
    items
}

/// Re-roots an error's file relative to `base`, so rows do not depend on where the inputs were
/// mounted (shards on different machines merge to the same bytes).
pub fn relative_error(e: InputError, base: &Path) -> String {
    let file = match e.file.strip_prefix(base) {
        Ok(r) if !base.as_os_str().is_empty() => r.to_path_buf(),
        _ => e.file.clone(),
    };
    InputError { file, ..e }.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_manifest_file_outside_its_folder_is_a_bad_input_unless_allowed() {
        let text = "{\"id\": \"x\", \"file\": \"../../../etc/passwd\"}\n";
        let items = manifest_items(Path::new("/some/where/m.jsonl"), text, false);
        let ItemKind::Bad(msg) = &items[0].kind else {
            panic!("expected a bad input")
        };
        assert!(
            msg.contains("m.jsonl:1") && msg.contains("`file`") && msg.contains("--allow-outside-paths"),
            "{msg}"
        );
        let items = manifest_items(Path::new("/some/where/m.jsonl"), text, true);
        assert!(matches!(&items[0].kind, ItemKind::File { path, .. } if path.ends_with("etc/passwd")));
    }

    #[test]
    fn generated_ids_sort_numerically() {
        assert_eq!(generated_id(42, 10_000), "gen-0000042");
        assert_eq!(generated_id(9, 100_000_000), "gen-00000009");
        assert_eq!(generated_id(9, 100), "gen-0000009");
        let ids: Vec<String> = (0..1000).map(|i| generated_id(i, 1000)).collect();
        let mut s = ids.clone();
        s.sort();
        assert_eq!(s, ids);
    }

    #[test]
    fn manifest_lines_become_items_good_or_bad() {
        let text = concat!(
            "{\"id\": \"a\", \"file\": \"x.csv\"}\n",
            "\n",
            "{\"id\": \"b\", \"trajectory\": {\"kind\": \"line\", \"start_m\": [0,0], \"end_m\": [1,0], \"speed_m_per_s\": 1, \"bogus\": 1}}\n",
            "not json\n",
            "{\"id\": \"a\", \"file\": \"y.csv\"}\n",
            "{\"id\": \"c\"}\n",
        );
        let mut items = manifest_items(Path::new("/some/where/m.jsonl"), text, false);
        make_unique(&mut items);
        let ids: Vec<&str> = items.iter().map(|i| i.id.as_str()).collect();
        assert_eq!(ids, ["a", "b", "m.jsonl:4", "a~2", "c"]);
        assert!(matches!(&items[0].kind, ItemKind::File { path, .. } if path == Path::new("/some/where/x.csv")));
        let msg = |i: usize| match &items[i].kind {
            ItemKind::Bad(m) => m.clone(),
            k => panic!("item {i} is not bad: {k:?}"),
        };
        assert!(
            msg(1).starts_with("m.jsonl:3:") && msg(1).contains("bogus"),
            "{}",
            msg(1)
        );
        assert!(msg(2).starts_with("m.jsonl:4:"), "{}", msg(2));
        assert!(
            msg(3).starts_with("m.jsonl:5: field `id`") && msg(3).contains("ids must be unique"),
            "{}",
            msg(3)
        );
        assert!(msg(4).contains("expected `trajectory`"), "{}", msg(4));
    }
}

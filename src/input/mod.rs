//! The input boundary: every problem with a user's file becomes one [`InputError`] naming the
//! file, the field (as a dotted path), and the line/column where the format has them.

pub mod checks;

pub use checks::{FieldError, is_h0};
use serde::de::{self, DeserializeOwned, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// A problem with user input. Its `Display` is the message the CLI prints.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    /// The file at fault (or a pseudo-name such as `--h0` for a command-line value).
    pub file: PathBuf,
    /// Dotted path of the field, when known (`kp.joint1`, `trajectory.radius_m`).
    pub field: Option<String>,
    /// 1-based line and column, when the format reports them.
    pub line_col: Option<(usize, usize)>,
    /// What is wrong and what is expected.
    pub message: String,
}

impl InputError {
    /// An error about a whole file or a field of it (an empty field: the whole file or flag).
    pub fn new(file: impl Into<PathBuf>, field: Option<&str>, message: impl Into<String>) -> Self {
        Self {
            file: file.into(),
            field: field.filter(|f| !f.is_empty()).map(str::to_owned),
            line_col: None,
            message: message.into(),
        }
    }

    /// Adds a line/column position.
    pub fn at(mut self, line: usize, column: usize) -> Self {
        self.line_col = Some((line, column));
        self
    }

    /// Prefixes the field path (used when a nested loader reports a relative field).
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = Some(match self.field.take() {
            Some(f) if !f.is_empty() => format!("{prefix}.{f}"),
            _ => prefix.to_owned(),
        });
        self
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((l, c)) = self.line_col {
            write!(f, ":{l}:{c}")?;
        }
        write!(f, ": ")?;
        if let Some(field) = &self.field {
            write!(f, "field `{field}`: ")?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for InputError {}

/// Reads a whole input file, refusing anything but a regular file (after links) and anything
/// larger than `max_bytes`, so a link to `/dev/zero` or a FIFO is refused at once instead of
/// growing the process or blocking. The limit is checked while reading as well, since a file can
/// grow after its size was read.
pub fn read_bytes(path: &Path, max_bytes: u64) -> Result<Vec<u8>, InputError> {
    use std::io::Read;
    let cannot = |e: std::io::Error| InputError::new(path, None, format!("cannot read file: {e}"));
    let too_large = || {
        InputError::new(
            path,
            None,
            format!(
                "the file is larger than the limit of {} bytes ({} MiB) for this kind of input",
                max_bytes,
                max_bytes >> 20
            ),
        )
    };
    let meta = std::fs::metadata(path).map_err(cannot)?;
    if !meta.is_file() {
        let kind = if meta.is_dir() {
            "a folder"
        } else {
            "a device, FIFO or socket"
        };
        return Err(InputError::new(
            path,
            None,
            format!("not a regular file ({kind}): expected a file"),
        ));
    }
    if meta.len() > max_bytes {
        return Err(too_large());
    }
    let file = std::fs::File::open(path).map_err(cannot)?;
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large());
    }
    Ok(bytes)
}

/// UTF-8 text from bytes read from `path`.
pub fn utf8(path: &Path, bytes: Vec<u8>) -> Result<String, InputError> {
    String::from_utf8(bytes).map_err(|_| InputError::new(path, None, "file is not valid UTF-8 text"))
}

/// Reads a specification file (at most [`MAX_INPUT_FILE_BYTES`](crate::settings::MAX_INPUT_FILE_BYTES))
/// as UTF-8 text, with an error naming it.
pub fn read_text(path: &Path) -> Result<String, InputError> {
    utf8(path, read_bytes(path, crate::settings::MAX_INPUT_FILE_BYTES)?)
}

/// Parses JSON into a DTO, reporting the field path and line/column of the first problem.
pub fn parse_json<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T, InputError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        let (line, col) = (inner.line(), inner.column());
        let msg = strip_position(&inner.to_string());
        let field = (field != "." && !field.is_empty()).then_some(field);
        InputError::new(path, field.as_deref(), msg).at(line, col)
    })
}

/// serde_json appends " at line L column C"; we print the position ourselves.
fn strip_position(msg: &str) -> String {
    match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_owned(),
        None => msg.to_owned(),
    }
}

/// Requires a finite number, naming the field otherwise.
pub fn finite(file: &Path, field: &str, v: f64) -> Result<f64, InputError> {
    checks::finite(field, v).map_err(|e| e.in_file(file))
}

/// Requires a finite, strictly positive number.
pub fn positive(file: &Path, field: &str, v: f64) -> Result<f64, InputError> {
    checks::positive(field, v).map_err(|e| e.in_file(file))
}

/// Requires a finite number ≥ 0.
pub fn non_negative(file: &Path, field: &str, v: f64) -> Result<f64, InputError> {
    checks::non_negative(field, v).map_err(|e| e.in_file(file))
}

/// Requires a compensator gain H0: a finite number ≥ 0 (m/N).
pub fn h0_m_per_n(file: &Path, field: &str, v: f64) -> Result<f64, InputError> {
    checks::h0_m_per_n(field, v).map_err(|e| e.in_file(file))
}

/// The folder a file's relative references (a study's robot, gains and trajectory files, a
/// manifest's entries) are resolved in. References that leave it (an absolute path, or one
/// climbing out with `..`) are refused unless allowed, so a study or manifest from elsewhere
/// cannot make gaincert read files outside its own folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Folder {
    dir: PathBuf,
    /// What the folder holds, for messages ("study", "manifest").
    of_what: &'static str,
    allow_outside: bool,
}

impl Folder {
    /// The folder of `file`, a `of_what` ("study", "manifest").
    pub fn of(file: &Path, of_what: &'static str, allow_outside: bool) -> Self {
        Self {
            dir: file.parent().map(Path::to_path_buf).unwrap_or_default(),
            of_what,
            allow_outside,
        }
    }

    /// The working directory, unrestricted: for paths typed on the command line or specs with
    /// no file of their own.
    pub fn working_directory() -> Self {
        Self {
            dir: PathBuf::new(),
            of_what: "command line",
            allow_outside: true,
        }
    }

    /// The folder itself.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `reference` resolved in the folder, or why it is refused (for the caller's field).
    pub fn resolve(&self, reference: &str) -> Result<PathBuf, String> {
        if !self.allow_outside && leaves_its_folder(Path::new(reference)) {
            return Err(format!(
                "{reference:?} leaves the {}'s folder (an absolute path or one climbing out with `..`): give a path inside it, or pass --allow-outside-paths",
                self.of_what
            ));
        }
        Ok(self.dir.join(reference))
    }
}

/// Whether a relative path names something outside its folder, judged from its components
/// alone: absolute, or with more `..` than folders before them at some point.
fn leaves_its_folder(p: &Path) -> bool {
    use std::path::Component;
    let mut depth: usize = 0;
    for c in p.components() {
        match c {
            Component::Prefix(_) | Component::RootDir => return true,
            Component::ParentDir => match depth.checked_sub(1) {
                Some(d) => depth = d,
                None => return true,
            },
            Component::Normal(_) => depth += 1,
            Component::CurDir => {}
        }
    }
    false
}

/// A JSON object whose keys must be unique: serde_json keeps the last of repeated keys
/// silently, so a gains file's second `"joint1"` would override the first unseen.
struct UniqueKeys<T>(BTreeMap<String, T>);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for UniqueKeys<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = UniqueKeys<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object of joint names to values")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Self::Value, A::Error> {
                let mut out = BTreeMap::new();
                while let Some(k) = m.next_key::<String>()? {
                    let v = m.next_value::<T>()?;
                    if out.contains_key(&k) {
                        return Err(de::Error::custom(format!("joint `{k}` appears twice")));
                    }
                    out.insert(k, v);
                }
                Ok(UniqueKeys(out))
            }
        }
        d.deserialize_map(V(std::marker::PhantomData))
    }
}

/// `deserialize_with` for a map by joint name that refuses a repeated key.
pub fn unique_keys<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<BTreeMap<String, T>, D::Error> {
    UniqueKeys::deserialize(d).map(|u| u.0)
}

/// [`unique_keys`] for an optional map (absent or `null`: `None`).
pub fn unique_keys_opt<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Option<BTreeMap<String, T>>, D::Error> {
    Option::<UniqueKeys<T>>::deserialize(d).map(|o| o.map(|u| u.0))
}

/// SHA-256 of bytes, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// One input file that went into a result, for traceability.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct InputFile {
    /// Path as given (relative to the study file where it was named there).
    pub path: String,
    /// SHA-256 of the file's bytes.
    pub sha256: String,
}

/// The files read while loading a study, in the order they were read.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct InputLog {
    /// Files and their hashes.
    pub files: Vec<InputFile>,
}

impl InputLog {
    /// Reads a file, records its hash, and returns its text.
    pub fn read(&mut self, path: &Path) -> Result<String, InputError> {
        let bytes = read_bytes(path, crate::settings::MAX_INPUT_FILE_BYTES)?;
        self.record(path, &bytes);
        utf8(path, bytes)
    }

    /// Records bytes that were read by other means.
    pub fn record(&mut self, path: &Path, bytes: &[u8]) {
        let p = path.display().to_string();
        if !self.files.iter().any(|f| f.path == p) {
            self.files.push(InputFile {
                path: p,
                sha256: sha256_hex(bytes),
            });
        }
    }

    /// One digest over all inputs: SHA-256 of the lines `sha256  path` in reading order.
    pub fn combined_sha256(&self) -> String {
        let mut s = String::new();
        for f in &self.files {
            s.push_str(&f.sha256);
            s.push_str("  ");
            s.push_str(&f.path);
            s.push('\n');
        }
        sha256_hex(s.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_field_names_the_whole_file_or_flag() {
        let e = InputError::new(
            "--characteristic-length-m",
            Some(""),
            "expected a finite number > 0, got -1",
        );
        assert_eq!(e.field, None);
        assert_eq!(
            e.to_string(),
            "--characteristic-length-m: expected a finite number > 0, got -1"
        );
    }

    #[test]
    fn repeated_keys_are_refused_by_name() {
        #[derive(Deserialize)]
        struct Named {
            #[serde(deserialize_with = "unique_keys")]
            kp: BTreeMap<String, f64>,
        }
        let ok: Named = parse_json(Path::new("g.json"), r#"{"kp": {"a": 1, "b": 2}}"#).unwrap();
        assert_eq!(ok.kp.len(), 2);
        let e = parse_json::<Named>(Path::new("g.json"), "{\"kp\": {\"a\": 1,\n \"a\": 2}}")
            .err()
            .unwrap();
        assert_eq!(
            (e.field.as_deref(), e.line_col.map(|p| p.0)),
            (Some("kp"), Some(2)),
            "{e}"
        );
        assert!(e.message.contains("`a` appears twice"), "{e}");
    }

    #[test]
    fn paths_leaving_the_folder_are_told_apart_from_those_inside() {
        for p in ["a.csv", "d/a.csv", "./d/../a.csv", "d/e/../../a.csv"] {
            assert!(!leaves_its_folder(Path::new(p)), "{p}");
        }
        for p in [
            "/etc/passwd",
            "../a.csv",
            "../../../etc/passwd",
            "d/../../a.csv",
            "d/e/../../../a.csv",
        ] {
            assert!(leaves_its_folder(Path::new(p)), "{p}");
        }
        let study = Folder::of(Path::new("/s/study.json"), "study", false);
        assert_eq!(study.resolve("d/a.csv"), Ok(PathBuf::from("/s/d/a.csv")));
        let why = study.resolve("../robot.json").unwrap_err();
        assert!(
            why.contains("study's folder") && why.contains("--allow-outside-paths"),
            "{why}"
        );
        let allowed = Folder::of(Path::new("/s/study.json"), "study", true);
        assert_eq!(allowed.resolve("../robot.json"), Ok(PathBuf::from("/s/../robot.json")));
    }

    #[test]
    fn reading_is_capped_and_refuses_what_is_not_a_regular_file() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("a.json");
        std::fs::write(&f, b"0123456789").unwrap();
        assert_eq!(read_bytes(&f, 10).unwrap(), b"0123456789");
        let e = read_bytes(&f, 9).unwrap_err();
        assert!(
            e.file == f && e.message.contains("larger than the limit of 9 bytes"),
            "{e}"
        );
        let e = read_bytes(dir.path(), 100).unwrap_err();
        assert!(e.message.contains("not a regular file (a folder)"), "{e}");
        #[cfg(unix)]
        {
            let zero = dir.path().join("zero.csv");
            std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
            let e = read_bytes(&zero, 1 << 30).unwrap_err();
            assert!(e.file == zero && e.message.contains("not a regular file"), "{e}");
        }
        let e = read_bytes(&dir.path().join("missing.json"), 100).unwrap_err();
        assert!(e.message.starts_with("cannot read file"), "{e}");
    }

    #[test]
    fn sha256_of_abc_is_the_fips_vector() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn json_errors_carry_field_and_position() {
        #[derive(serde::Deserialize, Debug)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct A {
            b: Inner,
        }
        #[derive(serde::Deserialize, Debug)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct Inner {
            x_m: f64,
        }
        let e = parse_json::<A>(Path::new("f.json"), "{\n \"b\": {\"x_m\": \"no\"}\n}").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("b.x_m"));
        assert_eq!(e.line_col.map(|p| p.0), Some(2));
        let e = parse_json::<A>(Path::new("f.json"), "{\"b\": {\"x_m\": 1, \"y\": 2}}").unwrap_err();
        assert!(e.message.contains("unknown field `y`"), "{e}");
    }
}

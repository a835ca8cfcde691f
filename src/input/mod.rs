//! The input boundary: every problem with a user's file becomes one [`InputError`] naming the
//! file, the field (as a dotted path), and the line/column where the format has them.

pub mod checks;

pub use checks::{FieldError, is_h0};
use serde::de::DeserializeOwned;
use sha2::{Digest, Sha256};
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
    /// An error about a whole file or a field of it.
    pub fn new(file: impl Into<PathBuf>, field: Option<&str>, message: impl Into<String>) -> Self {
        Self {
            file: file.into(),
            field: field.map(str::to_owned),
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

//! The output layer: every file the tool writes and every structured document it prints goes
//! through here. Files are written atomically (a temporary sibling, `fsync`, rename), CSV through
//! [`csv::Writer`], JSON and JSON Lines through serde; figures use the shipped font of [`fonts`]. It depends on nothing else in the crate.

mod atomic;
pub mod fonts;
mod table;
pub mod temporary;

pub use atomic::{AtomicFile, atomic_write};
pub use table::{CsvTable, json_line};

use serde::Serialize;
use std::path::{Path, PathBuf};

/// A file that could not be written, or a document that could not be encoded. Each cause is
/// part of the message rather than an error `source`, so that a chain printer shows it once.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// Creating, writing, syncing or renaming the file failed.
    #[error("cannot write {}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// Serde could not encode the document.
    #[error("cannot encode {what} as JSON: {cause}")]
    Json {
        /// What was encoded (a file name or `stdout`).
        what: String,
        /// The cause.
        cause: serde_json::Error,
    },
    /// The CSV writer failed.
    #[error("cannot encode {what} as CSV: {cause}")]
    Csv {
        /// What was encoded.
        what: String,
        /// The cause.
        cause: csv::Error,
    },
}

impl OutputError {
    /// An I/O failure on `path`.
    pub fn io(path: &Path, cause: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            cause,
        }
    }
}

/// Writes `bytes` to `path` atomically (see [`atomic_write`]), naming the file on failure.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    atomic_write(path, bytes).map_err(|e| OutputError::io(path, e))
}

/// A value as pretty-printed JSON with a final newline: the form of every JSON file and of
/// every `--json` document on stdout.
pub fn json_pretty<T: Serialize + ?Sized>(value: &T, what: &str) -> Result<String, OutputError> {
    serde_json::to_string_pretty(value)
        .map(|s| s + "\n")
        .map_err(|cause| OutputError::Json {
            what: what.to_string(),
            cause,
        })
}

/// Writes `value` as pretty JSON to `path` atomically; returns the text written.
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<String, OutputError> {
    let text = json_pretty(value, &path.display().to_string())?;
    write_file(path, text.as_bytes())?;
    Ok(text)
}

/// Prints `value` as pretty JSON on stdout.
pub fn print_json<T: Serialize + ?Sized>(value: &T) -> Result<(), OutputError> {
    print!("{}", json_pretty(value, "stdout")?);
    Ok(())
}

/// Prints text on stdout as it is (the human summaries, tables and reports).
pub fn print_text(text: &str) {
    print!("{text}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_error_names_the_file_and_its_cause_once() {
        let e = OutputError::io(Path::new("out/a.csv"), std::io::Error::from_raw_os_error(27));
        let chain = format!("{:#}", anyhow::Error::from(e));
        assert!(chain.starts_with("cannot write out/a.csv: "), "{chain}");
        assert_eq!(chain.matches("os error 27").count(), 1, "{chain}");
    }
}

//! The output layer: every file the tool writes and every structured document it prints goes
//! through here. Files are written atomically (a temporary sibling, `fsync`, rename), CSV through
//! [`csv::Writer`], JSON and JSON Lines through serde; figures use the shipped font of [`fonts`]. It depends on nothing else in the crate.

mod atomic;
pub mod fonts;
mod table;

pub use atomic::{AtomicFile, atomic_write};
pub use table::{CsvTable, json_line};

use serde::Serialize;
use std::path::{Path, PathBuf};

/// A file that could not be written, or a document that could not be encoded.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// Creating, writing, syncing or renaming the file failed.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Serde could not encode the document.
    #[error("cannot encode {what} as JSON: {source}")]
    Json {
        /// What was encoded (a file name or `stdout`).
        what: String,
        /// The cause.
        source: serde_json::Error,
    },
    /// The CSV writer failed.
    #[error("cannot encode {what} as CSV: {source}")]
    Csv {
        /// What was encoded.
        what: String,
        /// The cause.
        source: csv::Error,
    },
}

impl OutputError {
    /// An I/O failure on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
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
        .map_err(|source| OutputError::Json {
            what: what.to_string(),
            source,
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

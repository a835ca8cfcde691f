//! Outputs: the human summary of a certificate and atomic file writing.

pub mod summary;

pub mod document;
pub mod fonts;
pub mod generate;
pub mod html;
pub mod markdown;
pub mod plots;
pub mod workspace;

use std::io::Write;
use std::path::Path;

/// The temporary sibling `path` is written through (its folder created).
fn tmp_sibling(path: &Path) -> std::io::Result<std::path::PathBuf> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    Ok(dir.join(format!(".{name}.{}.tmp", std::process::id())))
}

/// Writes a file atomically: the bytes go to a temporary file in the same folder, which is
/// flushed to disk and then renamed over the target, so readers never see half a file.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = tmp_sibling(path)?;
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// A file written through a temporary sibling and renamed into place on [`AtomicFile::commit`];
/// dropped without commit, the temporary is removed and the target is untouched.
#[derive(Debug)]
pub struct AtomicFile {
    tmp: std::path::PathBuf,
    target: std::path::PathBuf,
    out: Option<std::io::BufWriter<std::fs::File>>,
}

impl AtomicFile {
    /// Starts writing `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let tmp = tmp_sibling(path)?;
        let f = std::fs::File::create(&tmp)?;
        Ok(Self {
            tmp,
            target: path.to_path_buf(),
            out: Some(std::io::BufWriter::with_capacity(1 << 20, f)),
        })
    }

    /// Appends bytes.
    pub fn write_all(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        match self.out.as_mut() {
            Some(w) => w.write_all(bytes),
            None => Err(std::io::Error::other("file already committed")),
        }
    }

    /// Flushes, syncs and renames the file into place.
    pub fn commit(mut self) -> std::io::Result<()> {
        if let Some(w) = self.out.take() {
            let f = w.into_inner().map_err(|e| e.into_error())?;
            f.sync_all()?;
            std::fs::rename(&self.tmp, &self.target)?;
        }
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.out.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

//! Atomic file writes: readers never see half a file.

use super::temporary::{Temporary, sibling_of};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes a file atomically: the bytes go to a temporary file in the same folder, which is
/// flushed to disk and then renamed over the target, so readers never see half a file.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = sibling_of(path)?;
    let mut f = std::fs::File::create(tmp.path())?;
    f.write_all(bytes)?;
    f.sync_all()?;
    std::fs::rename(tmp.path(), path)?;
    tmp.keep();
    Ok(())
}

/// A file written through a temporary sibling and renamed into place on [`AtomicFile::commit`];
/// dropped without commit (or stopped by a signal), the temporary is removed and the target is
/// untouched.
#[derive(Debug)]
pub struct AtomicFile {
    tmp: Temporary,
    target: PathBuf,
    out: Option<std::io::BufWriter<std::fs::File>>,
}

impl AtomicFile {
    /// Starts writing `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let tmp = sibling_of(path)?;
        let f = std::fs::File::create(tmp.path())?;
        Ok(Self {
            tmp,
            target: path.to_path_buf(),
            out: Some(std::io::BufWriter::with_capacity(1 << 20, f)),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.target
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
            std::fs::rename(self.tmp.path(), &self.target)?;
        }
        self.tmp.keep();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub").join("a.txt");
        atomic_write(&p, b"one").unwrap();
        atomic_write(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(p.parent().unwrap()).unwrap().count(), 1);
    }

    #[test]
    fn atomic_file_dropped_without_commit_leaves_the_target() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.txt");
        std::fs::write(&p, b"old").unwrap();
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"new").unwrap();
        drop(f);
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}

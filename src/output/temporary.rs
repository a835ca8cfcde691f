//! Temporary files that never outlive the process: each is registered while it exists, and
//! [`remove_temporaries_on_signals`] removes every registered one when SIGINT, SIGTERM or SIGHUP
//! ends the process. A run killed outright (SIGKILL, power loss) leaves its files behind under a
//! name that says whose they are, `.gaincert-tmp-<pid>.<name>` (the target's extension kept, for
//! writers that choose the format by it); the next write of the same target removes those whose
//! process is gone.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The temporary files of this process. A process-wide registry (not a cache): the signal
/// thread must find the files that the workers are writing.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// A registered temporary path; dropping it removes the file (if any) and the registration.
#[derive(Debug)]
pub struct Temporary {
    path: PathBuf,
}

impl Temporary {
    /// Registers `path` as this process's temporary file.
    pub fn register(path: PathBuf) -> Self {
        if let Ok(mut live) = LIVE.lock() {
            live.push(path.clone());
        }
        Self { path }
    }

    /// The path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Forgets the file without removing it (it was renamed into place).
    pub fn keep(self) {
        unregister(&self.path);
        std::mem::forget(self);
    }
}

impl Drop for Temporary {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        unregister(&self.path);
    }
}

fn unregister(path: &Path) {
    if let Ok(mut live) = LIVE.lock()
        && let Some(i) = live.iter().position(|p| p == path)
    {
        live.swap_remove(i);
    }
}

/// The temporary sibling of `path` for this process, in `path`'s folder (created if missing) so
/// that the final rename stays on one file system. Stale siblings of dead processes go first.
pub fn sibling_of(path: &Path) -> std::io::Result<Temporary> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    remove_stale(dir, name);
    Ok(Temporary::register(dir.join(temporary_name(name, std::process::id()))))
}

/// `.gaincert-tmp-<pid>.<name>`.
fn temporary_name(name: &str, pid: u32) -> String {
    format!("{PREFIX}{pid}.{name}")
}

const PREFIX: &str = ".gaincert-tmp-";

/// Removes `dir`'s temporaries of `name` left by processes that no longer exist.
fn remove_stale(dir: &Path, name: &str) {
    let suffix = format!(".{name}");
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let file = e.file_name();
        let Some(pid) = file
            .to_str()
            .and_then(|f| f.strip_prefix(PREFIX))
            .and_then(|f| f.strip_suffix(&suffix))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !process_exists(pid) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

#[cfg(unix)]
fn process_exists(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return true;
    };
    // SAFETY: signal 0 only checks that the process exists; no signal is sent.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

#[cfg(not(unix))]
fn process_exists(_pid: u32) -> bool {
    true
}

/// Removes every registered temporary file (for the signal thread).
fn remove_all() {
    if let Ok(live) = LIVE.lock() {
        for p in live.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Blocks SIGINT, SIGTERM and SIGHUP in this thread and every thread it starts later, and
/// starts a thread that waits for them: it removes the temporary files and ends the process
/// with 128 + the signal's number, as a shell reports a process the signal killed. Call it
/// first in `main`, before any other thread exists.
#[cfg(unix)]
pub fn remove_temporaries_on_signals() {
    // SAFETY: the set is initialised by sigemptyset before use; blocking signals and waiting
    // for them with sigwait is the documented way to handle them outside a signal handler.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut set, s);
        }
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
            return;
        }
        std::thread::spawn(move || {
            let mut sig: libc::c_int = 0;
            if libc::sigwait(&set, &mut sig) == 0 {
                remove_all();
                eprintln!("gaincert: stopped by signal {sig}; temporary files removed");
                std::process::exit(128 + sig);
            }
        });
    }
}

/// Without Unix signals there is nothing to install.
#[cfg(not(unix))]
pub fn remove_temporaries_on_signals() {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropped_temporary_is_removed_and_unregistered() {
        let dir = tempfile::tempdir().unwrap();
        let t = sibling_of(&dir.path().join("a.csv")).unwrap();
        std::fs::write(t.path(), b"x").unwrap();
        let p = t.path().to_path_buf();
        assert!(LIVE.lock().unwrap().contains(&p));
        drop(t);
        assert!(!p.exists());
        assert!(!LIVE.lock().unwrap().contains(&p));
    }

    #[cfg(unix)]
    #[test]
    fn stale_temporaries_of_dead_processes_are_removed_and_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        // pid_max on Linux is at most 2^22, so this pid cannot exist; the parent (init or the
        // test harness's parent) does.
        let dead = dir.path().join(temporary_name("a.csv", 4_194_304 + 17));
        let alive = dir
            .path()
            .join(temporary_name("a.csv", std::os::unix::process::parent_id()));
        let other = dir.path().join(temporary_name("b.csv", 4_194_304 + 17));
        for p in [&dead, &alive, &other] {
            std::fs::write(p, b"x").unwrap();
        }
        let t = sibling_of(&dir.path().join("a.csv")).unwrap();
        assert!(!dead.exists(), "a dead process's temporary is removed");
        assert!(alive.exists(), "a live process's temporary is kept");
        assert!(other.exists(), "another target's temporary is not touched");
        drop(t);
    }
}

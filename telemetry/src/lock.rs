//! One run per output directory: a lock file `.circum.lock`, created exclusively with the
//! holder's process id, removed when the [`DirLock`] is dropped. A second run into the same
//! directory is refused, naming the holder, so it cannot overwrite the first's files. A lock
//! left by a process that no longer runs (a crash, SIGKILL) is taken over. The same lock, on a
//! file named for what it guards ([`DirLock::acquire_named`]), keeps one executive per vehicle.

use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The lock file's name inside the directory.
pub const LOCK_FILE: &str = ".circum.lock";

/// Why the directory could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{dir} is in use by another circum run (process {pid}, lock file {lock}): choose another directory, or wait for it to end")]
    Held {
        dir: PathBuf,
        pid: u32,
        lock: PathBuf,
    },
    #[error("{what} is in use by another circum run (process {pid}, lock file {lock}): stop it first, or wait for it to end")]
    NamedHeld {
        what: String,
        pid: u32,
        lock: PathBuf,
    },
    #[error("cannot lock {dir} (lock file {lock}): {source}")]
    Io {
        dir: PathBuf,
        lock: PathBuf,
        source: std::io::Error,
    },
}

/// A held directory lock; dropping it removes the lock file.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
}

impl DirLock {
    /// Creates `dir` if missing and locks it for this process.
    pub fn acquire(dir: &Path) -> Result<DirLock, LockError> {
        Self::take(dir, &dir.join(LOCK_FILE), |pid, lock| LockError::Held {
            dir: dir.to_path_buf(),
            pid,
            lock,
        })
    }

    /// Locks `what` (a vehicle, say) for this process by the file `name` in `dir`.
    pub fn acquire_named(dir: &Path, name: &str, what: &str) -> Result<DirLock, LockError> {
        Self::take(dir, &dir.join(name), |pid, lock| LockError::NamedHeld {
            what: what.to_string(),
            pid,
            lock,
        })
    }

    fn take(
        dir: &Path,
        lock: &Path,
        held: impl FnOnce(u32, PathBuf) -> LockError,
    ) -> Result<DirLock, LockError> {
        let lock = lock.to_path_buf();
        let io = |source| LockError::Io {
            dir: dir.to_path_buf(),
            lock: lock.clone(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        // Twice at most: once more after removing a dead holder's lock.
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&lock)
            {
                Ok(mut f) => {
                    writeln!(f, "{}", std::process::id()).map_err(io)?;
                    return Ok(DirLock { path: lock });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&lock).unwrap_or_default();
                    let pid = text.trim().parse::<u32>().ok();
                    match pid {
                        Some(pid) if alive(pid) => return Err(held(pid, lock.clone())),
                        // A dead holder's (or an unreadable, half-written) lock: take it over.
                        _ => std::fs::remove_file(&lock).map_err(io)?,
                    }
                }
                Err(e) => return Err(io(e)),
            }
        }
        Err(io(std::io::Error::other("the lock file keeps reappearing")))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether process `pid` runs (on Linux, by `/proc`; elsewhere every holder counts as alive).
fn alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    let proc = Path::new("/proc");
    if proc.join("self").exists() {
        proc.join(pid.to_string()).exists()
    } else {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_and_a_dead_holders_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let first = DirLock::acquire(dir.path()).unwrap();
        let err = DirLock::acquire(dir.path()).unwrap_err();
        assert!(matches!(err, LockError::Held { pid, .. } if pid == std::process::id()));
        drop(first);
        assert!(!dir.path().join(LOCK_FILE).exists());
        // No process has id u32::MAX - 1 (Linux's pid_max is at most 2^22).
        std::fs::write(dir.path().join(LOCK_FILE), format!("{}\n", u32::MAX - 1)).unwrap();
        let again = DirLock::acquire(dir.path()).unwrap();
        assert!(again.path().exists());
    }

    #[test]
    fn a_named_lock_names_what_it_guards() {
        let dir = tempfile::tempdir().unwrap();
        let _first = DirLock::acquire_named(dir.path(), "v0.lock", "vehicle 0").unwrap();
        let err = DirLock::acquire_named(dir.path(), "v0.lock", "vehicle 0").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("vehicle 0 is in use by another circum run (process "),
            "{err}"
        );
        // Another name is another lock.
        assert!(DirLock::acquire_named(dir.path(), "v1.lock", "vehicle 1").is_ok());
    }
}

//! One run per output directory: a lock file `.circum.lock` holding the holder's process id,
//! under the kernel's advisory lock (`flock`), removed when the [`DirLock`] is dropped. A second
//! run into the same directory is refused, naming the holder, so it cannot overwrite the first's
//! files. The kernel drops the lock with its process, however it ends (a crash, SIGKILL), so a
//! lock file nobody holds is taken over, and no recycled process id can keep it. The same lock,
//! on a file named for what it guards ([`DirLock::acquire_named`]), keeps one executive per
//! vehicle.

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

/// A held directory lock; dropping it removes the lock file (and the kernel's lock with it).
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
    /// Open for as long as the lock is held: the kernel's lock lives with it.
    _file: std::fs::File,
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
        // A few times at most: a holder that removes the file as it ends leaves us a lock on a
        // file no longer at the path, so the path is checked after locking.
        for _ in 0..3 {
            let mut file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&lock)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let text = std::fs::read_to_string(&lock).unwrap_or_default();
                    return Err(held(text.trim().parse().unwrap_or(0), lock.clone()));
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
            }
            if !same_file(&file, &lock) {
                continue;
            }
            file.set_len(0).map_err(io)?;
            writeln!(file, "{}", std::process::id()).map_err(io)?;
            return Ok(DirLock {
                path: lock,
                _file: file,
            });
        }
        Err(io(std::io::Error::other(
            "the lock file keeps being replaced",
        )))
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

/// Whether `path` still names the file `file` is open on.
fn same_file(file: &std::fs::File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt as _;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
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
        // A lock file nobody holds (its process gone), even naming a live process (ours): the
        // kernel's lock is what counts, so it is taken over and rewritten with our id.
        std::fs::write(
            dir.path().join(LOCK_FILE),
            format!("{}\n", std::process::id()),
        )
        .unwrap();
        let again = DirLock::acquire(dir.path()).unwrap();
        assert!(again.path().exists());
        assert_eq!(
            std::fs::read_to_string(again.path()).unwrap().trim(),
            std::process::id().to_string()
        );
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

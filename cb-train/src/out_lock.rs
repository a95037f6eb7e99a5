//! One process per output folder: an advisory lock (`flock`) on a lock file,
//! held while a command writes there and released by the kernel when the
//! process ends, however it ends (a killed run leaves no stale lock).

use std::path::{Path, PathBuf};

use crate::error::TrainError;

/// A held lock; dropping it releases it.
#[derive(Debug)]
pub struct OutLock {
    _file: std::fs::File,
}

impl OutLock {
    /// Lock `lock_file` (created if missing) for the folder `folder`, or
    /// fail at once with [`TrainError::Locked`] if another process holds it.
    pub fn acquire(lock_file: &Path, folder: &Path) -> Result<Self, TrainError> {
        if let Some(parent) = lock_file.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| TrainError::io(parent, e))?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(lock_file)
            .map_err(|e| TrainError::io(lock_file, e))?;
        match file.try_lock() {
            Ok(()) => Ok(Self { _file: file }),
            Err(std::fs::TryLockError::WouldBlock) => Err(TrainError::Locked {
                path: folder.into(),
                lock: lock_file.into(),
            }),
            Err(std::fs::TryLockError::Error(e)) => Err(TrainError::io(lock_file, e)),
        }
    }

    /// The lock of an experiment's output folder: `<out>/.lock`.
    pub fn folder(out: &Path) -> Result<Self, TrainError> {
        Self::acquire(&out.join(".lock"), out)
    }

    /// The lock of a folder that is replaced whole: `<out>.lock` beside it.
    pub fn beside(out: &Path) -> Result<Self, TrainError> {
        let path: PathBuf = crate::atomic_dir::sibling(out, "lock")?;
        Self::acquire(&path, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_until_the_first_lets_go() {
        let dir = tempfile::tempdir().unwrap();
        let first = OutLock::folder(dir.path()).unwrap();
        let e = OutLock::folder(dir.path()).unwrap_err();
        assert!(matches!(e, TrainError::Locked { .. }), "{e}");
        drop(first);
        OutLock::folder(dir.path()).unwrap();
    }
}

//! Replacing a whole folder at once: build the new one beside it, then swap
//! the two with one `renameat2(RENAME_EXCHANGE)` (Linux), so any reader or
//! any kill sees the old folder or the new one under the name, never a mix
//! and never nothing. Elsewhere (or on a file system without the exchange)
//! it falls back to two renames, with [`recover`] restoring the old folder
//! if a kill fell between them.

use std::path::{Path, PathBuf};

use crate::error::TrainError;

/// The folder beside `dir` named `<name>.<suffix>`, built from `dir`'s
/// parent and last component (so `out/demo/` gives `out/demo.tmp`, not a
/// folder inside it). A path with no last component (`.`, `..`, `/`) cannot
/// be replaced whole and is an error.
pub fn sibling(dir: &Path, suffix: &str) -> Result<PathBuf, TrainError> {
    let name = dir
        .file_name()
        .filter(|n| *n != "." && *n != "..")
        .ok_or_else(|| TrainError::OutputFolder {
            path: dir.to_path_buf(),
            reason: "cannot be an output folder: name a folder (e.g. out/demo)".into(),
        })?;
    let mut n = name.to_owned();
    n.push(".");
    n.push(suffix);
    Ok(dir.parent().unwrap_or(Path::new("")).join(n))
}

/// A fresh, empty staging folder beside `dir` (`dir.tmp`).
pub fn staging(dir: &Path) -> Result<PathBuf, TrainError> {
    recover(dir)?;
    let tmp = sibling(dir, "tmp")?;
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| TrainError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| TrainError::io(&tmp, e))?;
    Ok(tmp)
}

/// If a fallback swap was killed between its two renames, `dir` is missing
/// and `dir.old` holds the previous folder: put it back.
pub fn recover(dir: &Path) -> Result<(), TrainError> {
    let old = sibling(dir, "old")?;
    if !dir.exists() && old.is_dir() {
        std::fs::rename(&old, dir).map_err(|e| TrainError::io(dir, e))?;
    }
    Ok(())
}

#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    let c = |p: &Path| {
        CString::new(p.as_os_str().as_bytes())
            .map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))
    };
    let (ca, cb) = (c(a)?, c(b)?);
    // SAFETY: two valid NUL-terminated paths; the call only renames.
    let r = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> std::io::Result<()> {
    Err(std::io::ErrorKind::Unsupported.into())
}

/// Put the finished staging folder `tmp` in place of `dir`, removing the old
/// one.
pub fn commit(tmp: &Path, dir: &Path) -> Result<(), TrainError> {
    if !dir.exists() {
        return std::fs::rename(tmp, dir).map_err(|e| TrainError::io(dir, e));
    }
    if exchange(tmp, dir).is_ok() {
        // `tmp` now holds the old folder
        return std::fs::remove_dir_all(tmp).map_err(|e| TrainError::io(tmp, e));
    }
    let old = sibling(dir, "old")?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| TrainError::io(&old, e))?;
    }
    std::fs::rename(dir, &old).map_err(|e| TrainError::io(dir, e))?;
    std::fs::rename(tmp, dir).map_err(|e| TrainError::io(dir, e))?;
    std::fs::remove_dir_all(&old).map_err(|e| TrainError::io(&old, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_commit_replaces_the_folder_whole() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        let t = staging(&dir).unwrap();
        std::fs::write(t.join("a"), "1").unwrap();
        commit(&t, &dir).unwrap();
        let t = staging(&dir).unwrap();
        std::fs::write(t.join("b"), "2").unwrap();
        commit(&t, &dir).unwrap();
        assert!(!dir.join("a").exists());
        assert_eq!(std::fs::read_to_string(dir.join("b")).unwrap(), "2");
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);
        // a fallback swap killed between its renames is recovered
        std::fs::rename(&dir, sibling(&dir, "old").unwrap()).unwrap();
        recover(&dir).unwrap();
        assert!(dir.join("b").exists());
        // a trailing slash names the same folder; `.` names none
        let slash = PathBuf::from(format!("{}/", dir.display()));
        assert_eq!(sibling(&slash, "tmp").unwrap(), root.path().join("out.tmp"));
        assert!(sibling(Path::new("."), "tmp").is_err());
        assert!(sibling(Path::new("/"), "tmp").is_err());
    }
}

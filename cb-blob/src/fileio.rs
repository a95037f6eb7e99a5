//! How the project's command-line tools (`cb-train`, `firmware-sim`) read
//! their input files and write what they produce: files atomically, then the
//! terminal.
//!
//! - [`read_bounded`]: a whole file, refused above a size limit before it is
//!   read (a blob is never more than [`MAX_BLOB_BYTES`]; `/dev/zero` or a
//!   wrong path to a huge file is an error, not an endless read).
//! - [`write_atomic`]: a temporary file in the same folder, flushed to disk,
//!   then renamed over the target, so a killed or failed run leaves the old
//!   file or the new one, never a mix or a half-written file.
//! - [`print`]: stdout with error handling. A closed stdout (`| head`) turns
//!   printing off and the command carries on, so it loses none of its files
//!   and exits 0 as command-line tools do; a full one (`> /dev/full`) is an
//!   error.

use std::io::{Read, Write};
use std::path::Path;

/// Largest blob file the tools read: 64 MiB (the paper's Atari compressor is
/// about 2 MB in f32).
pub const MAX_BLOB_BYTES: u64 = 64 << 20;

/// Read all of `path`, or fail with an error naming it if it holds more than
/// `limit` bytes (checked while reading, so devices and pipes are bounded
/// too).
pub fn read_bounded(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    let with_path =
        |e: std::io::Error| std::io::Error::new(e.kind(), format!("{}: {e}", path.display()));
    let f = std::fs::File::open(path).map_err(with_path)?;
    let mut bytes = Vec::new();
    f.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(with_path)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "{}: more than {limit} bytes, the most this tool reads",
                path.display()
            ),
        ));
    }
    Ok(bytes)
}

/// Write `bytes` to `path` atomically (see the module documentation). The
/// error names the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let with_path =
        |e: std::io::Error| std::io::Error::new(e.kind(), format!("{}: {e}", path.display()));
    let name = path
        .file_name()
        .ok_or_else(|| with_path(std::io::ErrorKind::InvalidInput.into()))?
        .to_string_lossy()
        .into_owned();
    // One temporary name per target: a run killed mid-write leaves at most
    // one, which the next write replaces (the tools lock their output
    // folders, so no two processes write one target).
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(with_path)
}

static STDOUT_CLOSED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Print `text` to stdout. Once the reader has gone (a closed pipe, `|
/// head`), this and every later print do nothing and succeed, so the command
/// finishes its work and writes its files, then exits 0 as command-line
/// tools do; any other failure (a full disk) is returned.
pub fn print(text: &str) -> std::io::Result<()> {
    use std::sync::atomic::Ordering;
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return Ok(());
    }
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
            STDOUT_CLOSED.store(true, Ordering::Relaxed);
            Ok(())
        }
        r => r,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("cb-blob-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.bin");
        write_atomic(&p, b"old").unwrap();
        write_atomic(&p, b"new").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        let e = write_atomic(&dir.join("missing/x.bin"), b"x").unwrap_err();
        assert!(e.to_string().contains("missing/x.bin"), "{e}");
        assert_eq!(read_bounded(&p, 3).unwrap(), b"new");
        assert!(read_bounded(&p, 2).is_err());
        let e = read_bounded(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(e.to_string().contains("/dev/zero"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

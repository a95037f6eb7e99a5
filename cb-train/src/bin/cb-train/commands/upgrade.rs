//! `cb-train upgrade`: a blob of an older format version rewritten as the
//! current one.

use std::path::PathBuf;

use anyhow::{Context, Result};
use cb_blob::fileio::{MAX_BLOB_BYTES, read_bounded, write_atomic};

/// Flags of `upgrade`.
#[derive(clap::Args)]
pub struct Args {
    /// The blob file to read (any format version cb-core reads).
    blob: PathBuf,
    /// Blob file to write (may be the input: it is replaced atomically).
    #[arg(long)]
    out: PathBuf,
}

/// Read, upgrade (`cb_blob::upgrade`), check, write atomically, then print
/// the versions.
pub fn run(a: Args) -> Result<()> {
    let bytes = read_bounded(&a.blob, MAX_BLOB_BYTES)?;
    let old = cb_core::blob::decode(&bytes)
        .with_context(|| format!("reading {}", a.blob.display()))?
        .version;
    let new = cb_blob::upgrade::upgrade(&bytes)
        .with_context(|| format!("upgrading {}", a.blob.display()))?;
    write_atomic(&a.out, &new)?;
    crate::output::say_raw(&format!(
        "{}: format version {old} -> {} ({} bytes)\n",
        a.out.display(),
        cb_core::blob::FORMAT_VERSION,
        new.len()
    ))
}

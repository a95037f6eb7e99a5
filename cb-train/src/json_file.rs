//! Results and settings written atomically (temporary file, fsync, rename:
//! `cb_blob::fileio::write_atomic`), so that a run stopped mid-write never
//! leaves a half file that a resume or a reader would trust.

use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::TrainError;

/// Write `bytes` to `path` atomically.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    cb_blob::fileio::write_atomic(path, bytes).map_err(TrainError::File)
}

/// Write `value` as pretty JSON to `path` atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<(), TrainError> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|_| TrainError::Internal("serialising a result"))?;
    write_file(path, (text + "\n").as_bytes())
}

/// A finished result written by [`write_json`], if `path` holds one that
/// parses: a missing or unreadable file is `None`, a result still to compute
/// (how every resumable store decides what to skip).
pub fn read_finished<T: DeserializeOwned>(path: &Path) -> Option<T> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// A CSV writer into memory, to be written with [`write_csv`].
pub fn csv_buffer() -> csv::Writer<Vec<u8>> {
    csv::Writer::from_writer(Vec::new())
}

/// Write a [`csv_buffer`]'s rows to `path` atomically.
pub fn write_csv(path: &Path, w: csv::Writer<Vec<u8>>) -> Result<(), TrainError> {
    let bytes = w
        .into_inner()
        .map_err(|_| TrainError::Internal("flushing a CSV buffer"))?;
    write_file(path, &bytes)
}

//! Results and settings written as pretty JSON, atomically, so that a run
//! stopped mid-write never leaves a half file that a resume would trust.

use std::path::Path;

use serde::Serialize;

use crate::error::TrainError;

/// Write `value` as pretty JSON to `path` (a temporary file, then a rename).
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<(), TrainError> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|_| TrainError::Internal("serialising a result"))?;
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).map_err(|e| TrainError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| TrainError::io(path, e))
}

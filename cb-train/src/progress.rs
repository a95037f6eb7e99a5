//! The progress bar every long job shows (training steps, cells, runs,
//! updates), in one style: `prefix [bar] pos/len unit message (elapsed, eta)`.

use indicatif::{ProgressBar, ProgressStyle};

use crate::error::TrainError;

/// A bar of `len` steps counted in `unit` (e.g. `cells`) with `prefix` in
/// front, or a hidden one when `show` is false (tests, inner runs).
pub fn bar(show: bool, len: u64, prefix: &str, unit: &str) -> Result<ProgressBar, TrainError> {
    if !show {
        return Ok(ProgressBar::hidden());
    }
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template(&format!(
            "{{prefix}} [{{bar:30}}] {{pos}}/{{len}} {unit} {{msg}} ({{elapsed}}, eta {{eta}})"
        ))
        .map_err(|_| TrainError::Internal("progress template"))?,
    );
    b.set_prefix(prefix.to_string());
    Ok(b)
}

//! `cb-train inspect`: a blob's layers, sizes and totals.

use std::path::PathBuf;

use anyhow::Result;
use cb_train::inspect;

/// Flags of `inspect`.
#[derive(clap::Args)]
pub struct Args {
    /// The blob file.
    blob: PathBuf,
    /// Print the summary as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// Load the blob in cb-core and print its summary.
pub fn run(a: Args) -> Result<()> {
    let summary = inspect::summarise(&a.blob)?;
    if a.json {
        crate::output::say_raw(&(serde_json::to_string_pretty(&summary)? + "\n"))
    } else {
        crate::output::say_raw(&inspect::table(&summary))
    }
}

//! `cb-train data`: data-set tools.

use std::path::PathBuf;

use anyhow::Result;
use cb_train::data::fetch;

/// The `data` subcommands.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Download the official IDX files and check their SHA-256.
    Fetch {
        /// mnist or fashion-mnist.
        #[arg(long)]
        dataset: String,
        /// Folder to write the four files to.
        #[arg(long)]
        dir: PathBuf,
    },
}

/// Run one `data` subcommand.
pub fn run(c: Command) -> Result<()> {
    match c {
        Command::Fetch { dataset, dir } => {
            let source: fetch::Source = dataset.parse()?;
            for path in fetch::fetch(source, &dir)? {
                say!("ok (SHA-256 verified): {}", path.display());
            }
        }
    }
    Ok(())
}

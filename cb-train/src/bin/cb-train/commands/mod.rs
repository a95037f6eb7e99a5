//! One module per subcommand: its flags (`Args`) and a `run` that turns them
//! into the library's settings, calls the library and prints the result.

pub mod bench;
pub mod data;
pub mod export;
pub mod inspect;
pub mod novelty;
pub mod novelty_demo;
pub mod novelty_probe;
pub mod treasure_hunt;
pub mod upgrade;

use anyhow::Result;

/// A missing data folder is a one-line error that names the command to fill it.
pub fn require_data(dir: &std::path::Path, dataset: &str) -> Result<()> {
    if dir.is_dir() {
        return Ok(());
    }
    anyhow::bail!(
        "no {dataset} data at {}: fetch it with `cargo run --release -p cb-train -- data fetch --dataset {dataset} --dir {}` (or pass --data-dir)",
        dir.display(),
        dir.display()
    )
}

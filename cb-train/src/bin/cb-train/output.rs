//! Printing results: a closed stdout ends the program quietly (what a
//! command produces is written before it prints), a full one is an error
//! (see `cb_blob::fileio`).

use anyhow::{Context, Result};

/// `println!` for results (see the module docs).
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::output::say_raw(&(format!($($arg)*) + "\n"))?
    };
}

/// Print `text` as it is (see [`say!`]).
pub fn say_raw(text: &str) -> Result<()> {
    cb_blob::fileio::print(text).context("writing to stdout")
}

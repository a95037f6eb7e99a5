//! Put `memory.x` where the linker finds it, and rebuild when the shipped
//! agent changes.
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    if let Err(e) = std::fs::copy("memory.x", out.join("memory.x")) {
        println!("cargo::error=copying memory.x: {e}");
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=../firmware-sim/agent");
    println!("cargo:rerun-if-changed=../firmware-sim/novelty-demo");
}

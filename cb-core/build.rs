//! Sets `cb_thumb` when building for a Thumb-2 target (`thumbv*`): the
//! `dsp` feature's assembly uses Thumb-2 encodings, and stable Rust has no
//! cfg for the instruction set.

fn main() {
    println!("cargo::rustc-check-cfg=cfg(cb_thumb)");
    println!("cargo::rerun-if-env-changed=TARGET");
    if std::env::var("TARGET").is_ok_and(|t| t.starts_with("thumb")) {
        println!("cargo::rustc-cfg=cb_thumb");
    }
}

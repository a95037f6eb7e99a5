//! # firmware-sim
//!
//! The onboard side of Curiosity-Bottleneck, on the host. The agent itself is
//! the no_std [`cb_onboard`] crate and the world the no_std [`treasure_hunt`]
//! crate: this crate gives them host implementations of the platform traits
//! ([`host`]), runs the closed loop ([`simulate`]), reads the telemetry
//! stream back ([`decode`]), turns it into a report ([`report`]), builds the
//! shipped agent's folder from a trained run ([`ship`]; the `firmware-sim`
//! binary embeds that folder), and runs the Cortex-M4 firmware under QEMU to
//! compare its stream with the host's ([`qemu`]), and the static novelty
//! demo's MNIST compressor alone on the same emulated core
//! ([`compressor_bench`]).
#![deny(missing_docs)]

pub mod compressor_bench;
pub mod decode;
pub mod host;
pub mod qemu;
pub mod report;
pub mod ship;
pub mod simulate;

pub use cb_blob::fileio::write_atomic;

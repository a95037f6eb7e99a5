//! # firmware-sim
//!
//! The onboard side of Curiosity-Bottleneck: frames from a simulated camera go
//! through cb-core's compressor and reward normaliser, as they would on a
//! drone. For now it holds the synthetic camera of the `cb-onboard demo`
//! command; the Treasure Hunt world and the Cortex-M4 firmware come later.
#![deny(missing_docs)]

pub mod camera;

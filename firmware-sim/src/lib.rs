//! # firmware-sim
//!
//! The onboard side of Curiosity-Bottleneck: frames from a simulated camera go
//! through cb-core's compressor and reward normaliser, as they would on a
//! drone. It holds the synthetic camera of the `cb-onboard demo` command and
//! the [`treasure_hunt`] grid world that the RL trainer and the onboard loop
//! share; the Cortex-M4 firmware comes later.
#![deny(missing_docs)]

pub mod camera;
pub mod onboard;
pub mod treasure_hunt;

//! # cb-core
//!
//! The inference core of Curiosity-Bottleneck (Kim et al., ICML 2019): it loads a
//! model blob exported by the trainer and computes the compressor's posterior
//! `p(Z|x) = N(mu(x), diag sigma(x)^2)` and the novelty bonus
//! `KL[p(Z|x) || N(0, I)]` (Eq. 7), plus the observation and intrinsic-reward
//! normalisers an agent needs around it.
//!
//! It is `#![no_std]` without `alloc`, so it runs onboard a microcontroller
//! (it builds for `thumbv7em-none-eabihf`). Loading borrows the blob bytes and
//! reads weights in place; the forward pass works in caller-provided scratch
//! ([`Model::scratch_len`]). No input, however malformed, makes it panic: every
//! failure is an [`Error`].
//!
//! - [`blob`]: the wire format (a documented postcard encoding with CRC-32) and
//!   the [`blob::Architecture`] type both the trainer and the core use.
//! - [`Model`]: load, validate, run.
//! - [`bonus`]: the numerically stable softplus and KL.
//! - [`normalise`]: observation and reward normalisers with serialisable state.
//! - [`kernels`]: convolution, dense and activation kernels over slices.
//!
//! ## Features
//!
//! - `std`: implements `std::error::Error` for [`Error`]. Nothing else.
//! - `micromath`: faster approximate `exp`/`ln`/`sqrt`; the bonus error bound is
//!   stated and tested in `tests/micromath_error.rs`.
//! - `portable`: the portable kernels only (f32, and the scalar int8 ones),
//!   whatever the CPU supports ([`simd`] otherwise picks AVX2 + FMA at run
//!   time where present).
#![no_std]
#![deny(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

mod arch_walk;
pub mod blob;
pub mod bonus;
mod crc32;
mod error;
pub mod kernels;
mod load;
mod math;
mod model;
pub mod normalise;
mod observation;
pub mod quant;
mod scratch;
pub mod simd;
mod slots;

pub use error::{Error, Owner, Result, TensorSlot};
pub use model::{Model, Outputs, Posterior, Stage};
pub use observation::Observation;
pub use slots::{SlotSpec, tensor_slots};

//! # cb-onboard
//!
//! The onboard half of Curiosity-Bottleneck: what a drone-style agent runs per
//! camera frame, written once for the host simulator and the Cortex-M4
//! firmware. `#![no_std]` without `alloc`; every buffer is the caller's.
//!
//! Per step the [`Agent`] runs the policy blob on the current frame for an
//! action (softmax sampling with a seeded generator, or argmax), and after the
//! world has moved it scores the new frame with the compressor blob (the KL
//! bonus of Eq. 7; for an int8 compressor, cb-core's Q16.16 fixed-point
//! bonus), normalises the bonus as RND and CB do (the intrinsic reward a
//! learner onboard would use), and asks the [`Trigger`] whether the frame is
//! novel enough to keep. [`run_closed_loop`] ties an
//! agent to a [`FrameSource`] (the world or a camera), a [`Clock`] and a
//! [`Link`], which frames telemetry records and kept frames as COBS-framed,
//! CRC-32-checked postcard [`Message`]s under a bandwidth budget.
//!
//! What differs between the host and a device is behind three small traits,
//! in the style of embedded-hal: [`FrameSource`], [`ByteSink`] and [`Clock`].
//! The agent does not know which platform it runs on.
#![no_std]
#![deny(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

#[cfg(feature = "std")]
extern crate std;

mod agent;
mod closed_loop;
mod error;
pub mod link;
mod net;
mod platform;
pub mod policy;
mod precision;
pub mod scenario;
mod trigger;

pub use agent::{Agent, AgentConfig, Score};
pub use closed_loop::{Buffers, LoopTotals, StepTiming, run_closed_loop};
pub use error::{AgentError, Role};
pub use link::{ByteSink, Link, LinkConfig, LinkStats, Message};
pub use net::Net;
pub use platform::{Clock, Feedback, FrameSource};
pub use policy::ActionMode;
pub use precision::Precision;
pub use scenario::Scenario;
pub use trigger::Trigger;

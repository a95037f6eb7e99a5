//! # treasure-hunt
//!
//! *Treasure Hunt*, the paper's grid world (Section 5.2), with the Random Box
//! distraction and its onset conditions.
//!
//! The agent moves on a `grid x grid` board rendered as one greyscale image of
//! `grid * cell_px` pixels a side (defaults: 6 x 6 cells of 4 x 4 pixels, a
//! 24 x 24 image; an 8 x 8 board did not learn within 150,000 steps even with
//! the item always visible, a 6 x 6 one did). It is drawn as a disc (value 1.0); the item as a triangle
//! (value 0.6) that is drawn only while the agent is within
//! [`WorldConfig::visibility`] cells of it. Taking the item gives +1 and a new
//! item appears on a random free cell; an episode lasts
//! [`WorldConfig::episode_steps`] steps (3,000).
//!
//! The distraction (boxes of `N(0, 0.3)` pixel noise, clamped to [0, 1]) is
//! drawn on a frame when its [`Onset`] condition holds: the agent has not
//! moved for `k` steps, or it is within `r` cells of a corner, or a per-step
//! coin comes up. The paper does not give its map size, visibility or onset
//! parameters; the values here are this project's, fixed for every method.
//!
//! [`World`] is one copy; [`VecWorld`] (feature `std`) steps many copies per
//! call, optionally on several threads. Both are seeded and deterministic.
//!
//! The crate is `#![no_std]` without `alloc`: a [`World`] is fixed-size state
//! (its frame is rendered on request into a caller's buffer), its generator is
//! `rand`'s `StdRng` (ChaCha12) and its Gaussian noise a Box-Muller transform
//! over `libm`, so the same seed gives bit-identical frames on the host and on
//! a Cortex-M4, and the whole closed loop (world + onboard agent) runs on both.
//!
//! ## Features
//! - `std`: [`VecWorld`], [`World::frame`] returning a `Vec`, and the
//!   untrained [`reference`] agents (random, scripted explorer).
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

mod config;
mod noise;
#[cfg(feature = "std")]
pub mod reference;
mod render;
#[cfg(feature = "std")]
mod vec_world;
mod world;

pub use config::{
    Action, BoxDistraction, ConfigError, Layout, MAX_CELL_PX, MAX_GRID, Onset, UnknownOnset,
    WALL_VALUE, WorldConfig, WorldError,
};
pub use noise::Gaussian;
#[cfg(feature = "std")]
pub use vec_world::VecWorld;
pub use world::{EpisodeStats, StepInfo, World};

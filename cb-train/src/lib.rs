//! # cb-train
//!
//! The std trainer of Curiosity-Bottleneck on burn 0.22 (flex CPU backend): the
//! CB network built from cb-core's [`cb_core::blob::Architecture`], the VIB
//! loss, running observation statistics, export to / import from cb-core
//! blobs, the static novelty experiment ([`novelty`]) and PPO on Treasure
//! Hunt ([`rl`]).
#![deny(missing_docs)]

pub mod activation;
pub mod atomic_dir;
pub mod bench;
pub mod checkpoint;
pub mod conv_gemm;
pub mod data;
pub mod error;
pub mod export;
pub mod inspect;
pub mod json_file;
pub mod loss;
pub mod marginal;
pub mod method;
pub mod model;
pub mod novelty;
pub mod novelty_demo;
pub mod obs_stats;
pub mod out_lock;
pub mod paired_order;
pub mod plot;
pub mod progress;
pub mod quant_export;
pub mod rl;
pub mod rnd;
pub mod stats;
pub mod train;
pub mod workers;

pub use error::TrainError;

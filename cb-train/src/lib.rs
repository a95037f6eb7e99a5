//! # cb-train
//!
//! The std trainer of Curiosity-Bottleneck on burn 0.22: the CB model and VIB
//! loss, PPO with two value heads, the baselines, the paper's experiments and
//! the exporter to cb-core blobs. This crate is a placeholder until the trainer
//! issue lands; blobs are written today through `cb-blob`.

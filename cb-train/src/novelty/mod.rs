//! The static novelty-detection experiment (paper Section 5.1): distractions,
//! the four novelty measures, the SDR metric and the Fig. 3 / Fig. 4 / Table 1
//! pipeline.

pub mod cells;
pub mod config;
pub mod data;
pub mod distraction;
pub mod experiment;
pub mod heldout;
pub mod probe;
pub mod probe_report;
pub mod report;
pub mod rnd;
pub mod scoring;
pub mod sdr;
pub mod simhash;
pub mod summary;

//! Data sets: MNIST and Fashion-MNIST in IDX format, and their download.

pub mod fetch;
pub mod idx;

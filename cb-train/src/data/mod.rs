//! Data sets: MNIST and Fashion-MNIST in IDX format.

pub mod idx;

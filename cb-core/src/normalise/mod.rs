//! Normalisers: the fixed observation normaliser a blob carries, and the running
//! statistics and intrinsic-reward normaliser an agent keeps (and persists).

mod observation;
mod reward;
mod running;

pub use observation::ObservationNormaliser;
pub use reward::RewardNormaliser;
pub use running::{RunningMeanStd, chan_merge};

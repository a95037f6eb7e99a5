//! The exploration bonuses PPO can use, behind one trait. Adding a method is
//! one file implementing [`Exploration`] and one arm in [`build`].

mod cb;
mod dynamics;
mod interface;
mod none;
mod reservoir;
mod rnd;
mod simhash;

use crate::error::TrainError;
use crate::rl::config::RlConfig;

pub use cb::CbBonus;
pub use dynamics::DynamicsBonus;
pub use none::NoBonus;
pub use rnd::RndBonus;
pub use simhash::SimHashBonus;

pub use crate::method::Method;
pub use interface::{Batch, Exploration};
pub(crate) use interface::{blob_bytes, write_blob};

/// `method`'s exploration model for `cfg`, seeded by `seed`.
pub fn build(
    method: Method,
    cfg: &RlConfig,
    seed: u64,
) -> Result<Box<dyn Exploration>, TrainError> {
    Ok(match method {
        Method::Cb | Method::CbStd | Method::CbSigma | Method::CbAgg | Method::CbNoKl => {
            Box::new(CbBonus::new(cfg, seed, method)?)
        }
        Method::Rnd => Box::new(RndBonus::new(cfg, seed)?),
        Method::Dynamics => Box::new(DynamicsBonus::new(cfg, seed)?),
        Method::SimHash => Box::new(SimHashBonus::new(cfg, seed)?),
        Method::None => Box::new(NoBonus),
        Method::CbMix => {
            return Err(TrainError::Config(format!(
                "{} is a reading of the static experiment, not a Treasure Hunt bonus",
                method.label()
            )));
        }
    })
}

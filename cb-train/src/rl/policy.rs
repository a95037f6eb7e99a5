//! The PPO policy: the shared trunk with a 5-way policy head and a value
//! head of two outputs (extrinsic, intrinsic), and action sampling.

use burn::prelude::*;
use cb_core::blob::Heads;
use treasure_hunt::Action;

use crate::error::TrainError;
use crate::model::CbNet;
use crate::rl::config::RlConfig;

/// Policy and values of a batch.
pub struct Outputs {
    /// Logits `[batch, actions]`.
    pub logits: Tensor<2>,
    /// Values `[batch, 2]`: extrinsic, intrinsic.
    pub values: Tensor<2>,
}

/// A fresh policy network for `cfg` on `device`, seeded by `seed`.
pub fn policy_net(cfg: &RlConfig, device: &Device, seed: u64) -> Result<CbNet, TrainError> {
    let arch = cfg.net.architecture(
        cfg.world.image_side(),
        Heads {
            latent: None,
            policy_actions: Some(Action::COUNT as u16),
            value_outputs: Some(2),
        },
    )?;
    Ok(CbNet::new_seeded(&arch, None, device, seed)?.with_conv_kernel(cfg.net.conv))
}

/// Logits and values of frames `x` `[batch, 1, side, side]` (pixels in [0, 1]).
pub fn forward(net: &CbNet, x: Tensor<4>) -> Result<Outputs, TrainError> {
    let f = net.features(x);
    let (Some(p), Some(v)) = (&net.policy, &net.value) else {
        return Err(TrainError::Internal("policy network without its heads"));
    };
    Ok(Outputs {
        logits: p.forward(f.clone()),
        values: v.forward(f),
    })
}

//! The PPO policy: the shared trunk with a 5-way policy head and a value
//! head of two outputs (extrinsic, intrinsic), and the separate critic that
//! can take the values off the policy's trunk (`ppo.critic`).

use burn::optim::ModuleOptimizer;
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
    trunk_net(cfg, device, seed, Some(Action::COUNT as u16))
}

/// A fresh critic for `cfg` on `device`: the policy's trunk with the value
/// head alone, on weights of its own (seeded from `seed`, apart from the
/// policy's).
pub fn critic_net(cfg: &RlConfig, device: &Device, seed: u64) -> Result<CbNet, TrainError> {
    trunk_net(cfg, device, seed ^ CRITIC_SEED, None)
}

/// The configured trunk with the two-output value head and, where
/// `policy_actions` asks for it, a policy head; weights from `seed`.
fn trunk_net(
    cfg: &RlConfig,
    device: &Device,
    seed: u64,
    policy_actions: Option<u16>,
) -> Result<CbNet, TrainError> {
    let arch = cfg.net.architecture(
        cfg.world.image_side(),
        Heads {
            latent: None,
            policy_actions,
            value_outputs: Some(2),
        },
    )?;
    Ok(CbNet::new_seeded(&arch, None, device, seed)?.with_conv_kernel(cfg.net.conv))
}

/// A separate critic and its optimiser (`ppo.critic`).
pub struct Critic {
    /// The network ([`critic_net`]).
    pub net: CbNet,
    /// Its Adam state.
    pub optim: ModuleOptimizer,
}

/// Mixed into the run's seed for the critic's weights.
const CRITIC_SEED: u64 = 0xC417_1C00;

/// Values `[batch, 2]` (extrinsic, intrinsic) of frames `x` from a critic
/// (or from any network with a value head).
pub fn values(net: &CbNet, x: Tensor<4>) -> Result<Tensor<2>, TrainError> {
    let v = net
        .value
        .as_ref()
        .ok_or(TrainError::Internal("critic without its value head"))?;
    Ok(v.forward(net.features(x)))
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

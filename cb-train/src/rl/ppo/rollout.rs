//! Collecting experience: the random-agent warm-up of the observation
//! statistics, and one rollout of `T` steps on every world with the current
//! policy.

use burn::prelude::*;
use cb_onboard::policy::sample_action;
use rand::{Rng, rngs::StdRng};
use treasure_hunt::{Action, StepInfo, VecWorld, WorldConfig};

use super::metrics::Episode;
use crate::error::TrainError;
use crate::export::values;
use crate::model::CbNet;
use crate::obs_stats::ObsStats;
use crate::rl::config::CriticKind;
use crate::rl::policy::forward;

/// Observation statistics of `steps` random-agent steps on `n` fresh worlds
/// (seeded apart from the training worlds), as the exploration models
/// normalise their inputs by. The actions come from `rng`.
pub fn warm_up_stats(
    world: WorldConfig,
    n: usize,
    seed: u64,
    steps: usize,
    rng: &mut StdRng,
) -> Result<ObsStats, TrainError> {
    let len = world.obs_len();
    let mut stats = ObsStats::new(len);
    let mut warm = VecWorld::new(world, n, seed.wrapping_mul(7_919) ^ 0xA5, 1)?;
    let mut frames = vec![0.0; n * len];
    let mut info = vec![StepInfo::default(); n];
    for _ in 0..steps {
        let actions: Vec<usize> = (0..n).map(|_| rng.random_range(0..Action::COUNT)).collect();
        warm.step(&actions, &mut frames, &mut info)?;
        stats.update(&frames);
    }
    Ok(stats)
}

/// One rollout: `T` steps of every world, time-major (index `t * n + e`).
pub struct Rollout {
    /// Frames `x_0 .. x_T` of every world, time-major: the rollout's `x_t`
    /// are the first `T * n`, its `x_{t+1}` the last `T * n` (a world's frame
    /// after an episode end is the next episode's first, in both roles).
    pub frames: Vec<f32>,
    /// Actions taken.
    pub actions: Vec<usize>,
    /// Their log-probabilities under the rollout policy.
    pub logp_old: Vec<f32>,
    /// Extrinsic value estimates of `x_t`.
    pub v_ext: Vec<f32>,
    /// Intrinsic value estimates of `x_t`.
    pub v_int: Vec<f32>,
    /// Extrinsic rewards.
    pub r_ext: Vec<f32>,
    /// Whether the step ended an episode.
    pub dones: Vec<bool>,
    /// Whether `x_{t+1}` was distracted.
    pub distracted: Vec<bool>,
    /// Whether `x_{t+1}` shows the item.
    pub item_visible: Vec<bool>,
    /// The agent's cell in `x_{t+1}`.
    pub cells: Vec<[u32; 2]>,
    /// The episodes that ended in this rollout.
    pub ended: Vec<Episode>,
    /// Extrinsic values of the frames after the rollout (the bootstrap).
    pub last_ext: Vec<f32>,
    /// Intrinsic values of the frames after the rollout.
    pub last_int: Vec<f32>,
}

/// What computes the rollout policy's logits and values.
pub enum Actor<'a> {
    /// cb-core on the policy's exported blob, one frame at a time (the
    /// onboard agent's forward pass; `tests/tests/core_vs_burn.rs` holds it
    /// to burn's outputs).
    Core {
        /// The policy blob, loaded (boxed: a loaded model is a large value).
        model: Box<cb_core::Model<'a>>,
        /// Its scratch.
        scratch: Vec<f32>,
    },
    /// burn, on the inference copy of the network, all worlds at once.
    Burn {
        /// The network.
        net: &'a CbNet,
        /// Its (non-autodiff) device.
        device: &'a Device,
    },
}

impl<'a> Actor<'a> {
    /// The cb-core actor of a policy blob.
    pub fn core(blob: &'a [u8]) -> Result<Self, TrainError> {
        let model = Box::new(cb_core::Model::from_bytes(blob)?);
        let scratch = vec![0.0; model.scratch_len()];
        Ok(Self::Core { model, scratch })
    }

    /// Logits (`n x actions`) and values (`n x 2`) of `n` frames of `side x
    /// side` pixels.
    fn eval(
        &mut self,
        obs: &[f32],
        n: usize,
        side: usize,
    ) -> Result<(Vec<f32>, Vec<f32>), TrainError> {
        match self {
            Actor::Burn { net, device } => {
                let x = Tensor::<4>::from_data(
                    TensorData::new(obs.to_vec(), [n, 1, side, side]),
                    *device,
                );
                let o = forward(net, x)?;
                Ok((values(o.logits)?, values(o.values)?))
            }
            Actor::Core { model, scratch } => {
                let (mut logits, mut vals) = (
                    Vec::with_capacity(n * Action::COUNT),
                    Vec::with_capacity(2 * n),
                );
                for frame in obs.chunks_exact(side * side).take(n) {
                    let o = model.infer(frame, scratch)?;
                    let (Some(l), Some(v)) = (o.policy_logits, o.values) else {
                        return Err(TrainError::Internal("policy blob without its heads"));
                    };
                    if l.len() != Action::COUNT || v.len() != 2 {
                        return Err(TrainError::Internal("policy blob of another shape"));
                    }
                    logits.extend_from_slice(l);
                    vals.extend_from_slice(v);
                }
                Ok((logits, vals))
            }
        }
    }
}

/// Run the policy (`actor`) for `t_len` steps of `envs` from the current
/// frames `obs`, which are left holding the frames after the rollout.
/// Actions are sampled with `rng`.
pub fn collect(
    actor: &mut Actor<'_>,
    envs: &mut VecWorld,
    obs: &mut Vec<f32>,
    t_len: usize,
    rng: &mut StdRng,
) -> Result<Rollout, TrainError> {
    let n = envs.len();
    let len = envs.obs_len();
    let side = envs.worlds().first().map_or(0, |w| w.config().image_side());
    let batch = n * t_len;
    let mut frames = Vec::with_capacity((batch + n) * len);
    frames.extend_from_slice(obs);
    let (mut actions, mut logp_old) = (Vec::with_capacity(batch), Vec::with_capacity(batch));
    let (mut v_ext, mut v_int) = (Vec::with_capacity(batch), Vec::with_capacity(batch));
    let (mut r_ext, mut dones, mut distracted) = (
        Vec::with_capacity(batch),
        Vec::with_capacity(batch),
        Vec::with_capacity(batch),
    );
    let (mut item_visible, mut cells) = (Vec::with_capacity(batch), Vec::with_capacity(batch));
    let mut ended = Vec::new();
    let mut next = vec![0.0; n * len];
    let mut info = vec![StepInfo::default(); n];
    for _ in 0..t_len {
        let (logits, vals) = actor.eval(obs, n, side)?;
        let mut step_actions = Vec::with_capacity(n);
        for e in 0..n {
            let (a, lp) = sample_action(&logits[e * Action::COUNT..(e + 1) * Action::COUNT], rng);
            step_actions.push(a);
            logp_old.push(lp);
            v_ext.push(vals[e * 2]);
            v_int.push(vals[e * 2 + 1]);
        }
        envs.step(&step_actions, &mut next, &mut info)?;
        for s in &info {
            r_ext.push(s.reward);
            dones.push(s.done);
            distracted.push(s.distracted);
            item_visible.push(s.item_visible);
            cells.push(s.agent);
            if let Some(ep) = s.episode {
                ended.push([ep.ret, ep.coverage, ep.distracted_share]);
            }
        }
        actions.extend_from_slice(&step_actions);
        frames.extend_from_slice(&next);
        std::mem::swap(obs, &mut next);
    }
    let (_, last) = actor.eval(obs, n, side)?;
    Ok(Rollout {
        frames,
        actions,
        logp_old,
        v_ext,
        v_int,
        r_ext,
        dones,
        distracted,
        item_visible,
        cells,
        ended,
        last_ext: last.iter().step_by(2).copied().collect(),
        last_int: last.iter().skip(1).step_by(2).copied().collect(),
    })
}

/// Frames per forward pass of [`revalue`].
const REVALUE_CHUNK: usize = 512;

/// Replace the values of `r` (the actor's) with `critic`'s, computed on the
/// rollout's frames after it: both, or the intrinsic ones alone, as `kind`
/// says (`ppo.critic`); `n` worlds, frames of `side x side` pixels, on
/// `device`.
pub fn revalue(
    r: &mut Rollout,
    critic: &CbNet,
    kind: CriticKind,
    device: &Device,
    n: usize,
    side: usize,
) -> Result<(), TrainError> {
    let len = side * side;
    let frames = r.frames.len() / len.max(1);
    let batch = r.v_ext.len();
    if len == 0 || frames != batch + n || r.frames.len() != frames * len {
        return Err(TrainError::Internal("rollout frames of another shape"));
    }
    let mut vals = Vec::with_capacity(2 * frames);
    for chunk in r.frames.chunks(REVALUE_CHUNK * len) {
        let b = chunk.len() / len;
        let x = Tensor::<4>::from_data(TensorData::new(chunk.to_vec(), [b, 1, side, side]), device);
        vals.extend(values(crate::rl::policy::values(critic, x)?)?);
    }
    if vals.len() != 2 * frames {
        return Err(TrainError::Internal("critic values of another shape"));
    }
    let (ext, int): (Vec<f32>, Vec<f32>) = vals.chunks_exact(2).map(|v| (v[0], v[1])).unzip();
    if kind.extrinsic_on_critic() {
        r.v_ext.copy_from_slice(&ext[..batch]);
        r.last_ext = ext[batch..].to_vec();
    }
    r.v_int.copy_from_slice(&int[..batch]);
    r.last_int = int[batch..].to_vec();
    Ok(())
}

//! Environment steps per second of PPO alone and PPO + each bonus, measured
//! in one process one after the other, so the ratios compare like with like.

use std::path::Path;

use serde::Serialize;
use treasure_hunt::Onset;

use crate::conv_gemm::ConvKernel;
use crate::error::TrainError;
use crate::rl::config::{ActorKind, RlConfig};
use crate::rl::exploration::Method;
use crate::rl::ppo::{self, RunSpec};
use crate::stats::median;

/// One method's measured speed.
#[derive(Debug, Clone, Serialize)]
pub struct Speed {
    /// Method name.
    pub method: String,
    /// What computed the rollout's actions.
    pub actor: ActorKind,
    /// What computed the convolutions in burn (training and burn's scoring).
    pub conv: ConvKernel,
    /// Whether the exploration model trained on its own thread.
    pub bonus_thread: bool,
    /// Updates timed per round (the first of each run, a warm-up, is left out).
    pub updates: usize,
    /// Median over rounds of each round's median steps per second.
    pub steps_per_sec: f64,
    /// Each round's median steps per second.
    pub rounds: Vec<f64>,
    /// Seconds per step relative to PPO alone with the same actor and
    /// convolution (1.0 for
    /// `none`), from the medians of separate runs: exposed to machine noise
    /// between runs.
    pub overhead: f64,
    /// Share of an update's time spent collecting the rollout (median).
    pub rollout_share: f64,
    /// Within the method's own updates, `update time / (update time - time
    /// the exploration model added)`: the same ratio measured inside each
    /// update, immune to noise between runs (median over rounds). With the
    /// model on its own thread the added time is its scoring and the wait
    /// for its thread, so a slowdown of the policy's thread by the second
    /// one is counted as PPO's time: compare `overhead` too.
    pub overhead_within: f64,
}

/// `update time / (update time - time the exploration model added)` of one
/// update of `steps` environment steps (`bonus_seconds` of its metrics row):
/// the bonus's cost inside the run.
pub fn within_overhead(steps: f64, steps_per_sec: f64, bonus_seconds: f64) -> f64 {
    let total = steps / steps_per_sec;
    total / (total - bonus_seconds)
}

/// What one bench variant runs with, beside its method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Setup {
    /// What computes the rollout's actions.
    pub actor: ActorKind,
    /// What computes the convolutions in burn.
    pub conv: ConvKernel,
    /// Whether the exploration model trains on its own thread.
    pub bonus_thread: bool,
}

/// Time `updates + 1` PPO updates of PPO alone and of every method in
/// `methods`, with each setup of `setups`, in `rounds` rounds whose order
/// rotates (so no variant always runs first, on a cold machine, or last), on
/// the location onset; run folders go under `scratch`.
pub fn bench(
    cfg: &RlConfig,
    methods: &[Method],
    setups: &[Setup],
    updates: usize,
    rounds: usize,
    scratch: &Path,
) -> Result<Vec<Speed>, TrainError> {
    if updates == 0 || rounds == 0 || setups.is_empty() {
        return Err(TrainError::Config(
            "bench needs at least one update, one round and one setup".into(),
        ));
    }
    if let Some(m) = methods
        .iter()
        .find(|m| !Method::TREASURE_HUNT_ACCEPTED.contains(m))
    {
        return Err(TrainError::Config(format!(
            "{m} is not a Treasure Hunt method; choose from {}",
            Method::TREASURE_HUNT_ACCEPTED.map(Method::key).join(", ")
        )));
    }
    cfg.validate()?;
    cfg.check_memory(crate::rl::config::DEFAULT_MAX_MEMORY_MIB, 1)?;
    let mut cfg = cfg.clone();
    cfg.ppo.total_steps = ((updates + 1) * cfg.ppo.envs * cfg.ppo.rollout) as u64;
    cfg.ppo.obs_norm_steps = cfg.ppo.obs_norm_steps.min(10);
    let mut methods_first = vec![Method::None];
    methods_first.extend(methods.iter().copied().filter(|&m| m != Method::None));
    let order: Vec<(Method, Setup)> = setups
        .iter()
        .flat_map(|&s| methods_first.iter().map(move |&m| (m, s)))
        .collect();
    let steps = (cfg.ppo.envs * cfg.ppo.rollout) as f64;
    let mut per_round: Vec<Vec<f64>> = vec![Vec::new(); order.len()];
    let mut within: Vec<Vec<f64>> = vec![Vec::new(); order.len()];
    let mut rollout: Vec<Vec<f64>> = vec![Vec::new(); order.len()];
    for round in 0..rounds {
        for k in 0..order.len() {
            let i = (k + round) % order.len();
            let (m, setup) = order[i];
            cfg.ppo.actor = setup.actor;
            cfg.net.conv = setup.conv;
            cfg.ppo.bonus_thread = setup.bonus_thread;
            let spec = RunSpec {
                method: m,
                onset: Onset::LOCATION,
                seed: 0,
                out: scratch.join(m.key()),
                progress: false,
            };
            let (_, rows) = ppo::run(&cfg, &spec)?;
            let timed = || rows.iter().skip(1);
            per_round[i].push(median(timed().map(|r| r.steps_per_sec).collect()));
            within[i].push(median(
                timed()
                    .map(|r| within_overhead(steps, r.steps_per_sec, r.bonus_seconds))
                    .collect(),
            ));
            rollout[i].push(median(
                timed()
                    .map(|r| r.rollout_seconds * r.steps_per_sec / steps)
                    .collect(),
            ));
        }
    }
    let base = |setup: Setup| {
        order
            .iter()
            .position(|&(m, s)| m == Method::None && s == setup)
            .map_or(f64::NAN, |i| median(per_round[i].clone()))
    };
    Ok(order
        .iter()
        .enumerate()
        .map(|(i, &(m, setup))| {
            let sps = median(per_round[i].clone());
            Speed {
                method: m.key().into(),
                actor: setup.actor,
                conv: setup.conv,
                bonus_thread: setup.bonus_thread,
                updates,
                steps_per_sec: sps,
                rounds: per_round[i].clone(),
                overhead: base(setup) / sps,
                rollout_share: median(rollout[i].clone()),
                overhead_within: median(within[i].clone()),
            }
        })
        .collect())
}

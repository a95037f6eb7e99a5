//! One PPO run on Treasure Hunt: rollouts on a [`VecWorld`], two-stream GAE,
//! the clipped surrogate with an entropy bonus and two value heads, and an
//! exploration model trained on the same minibatches.
//!
//! [`run`] is the loop; its parts live beside it: [`rollout`] (the
//! observation warm-up and one rollout), [`optimise`] (the epochs of
//! minibatches of one update), [`metrics`] (what is recorded) and
//! [`diagnostics`] (whether the bonus carries novelty).
//!
//! Outputs in the run folder: `config.toml` (the settings), `metrics.csv`
//! (one row per update), `summary.json`, `cells.csv` (visits and late bonus
//! per cell, [`diagnostics`]), `checkpoint/` (policy network and Adam
//! state at the end) and `checkpoint-early/` (the same after a tenth of the
//! updates, for the Grad-CAM of `rl::gradcam`), and cb-core blobs `policy.cbnb`
//! plus the exploration model's. A critic network (`ppo.critic`) serves
//! training only and is not saved.

pub mod diagnostics;
pub mod metrics;
pub mod optimise;
pub mod rollout;

use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::prelude::*;
use rand::{SeedableRng, rngs::StdRng};
use treasure_hunt::{Onset, VecWorld};

pub use metrics::{RunSummary, UpdateRow};

use self::metrics::{Episode, MetricsLog, episode_mean, split_mean};
use self::optimise::{Targets, Update, optimise};
use crate::error::TrainError;
use crate::json_file::write_json;
use crate::model::CbNet;
use crate::obs_stats::ObsStats;
use crate::rl::config::{ActorKind, RlConfig};
use crate::rl::exploration::{self, Batch, Exploration, Method, blob_bytes, write_blob};
use crate::rl::gae::{Stream, gae};
use crate::rl::policy;
use crate::rl::reward_scale::IntrinsicScaler;
use crate::stats::mean_f32;
use crate::train::training_device;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Exploration method.
    pub method: Method,
    /// Distraction onset of the world.
    pub onset: Onset,
    /// Seed of the worlds, networks and sampling.
    pub seed: u64,
    /// Run folder.
    pub out: PathBuf,
    /// Show a progress bar.
    pub progress: bool,
}

/// Run `spec.method` with `cfg`; returns the summary and the per-update rows
/// (also written to the run folder).
pub fn run(cfg: &RlConfig, spec: &RunSpec) -> Result<(RunSummary, Vec<UpdateRow>), TrainError> {
    cfg.validate()?;
    if !Method::TREASURE_HUNT_ACCEPTED.contains(&spec.method) {
        return Err(TrainError::Config(format!(
            "{} is not a Treasure Hunt method",
            spec.method.label()
        )));
    }
    let out = &spec.out;
    std::fs::create_dir_all(out).map_err(|e| TrainError::io(out, e))?;
    let mut cfg = cfg.clone();
    cfg.world.onset = spec.onset;
    crate::json_file::write_file(&out.join("config.toml"), cfg.to_toml()?.as_bytes())?;
    let p = cfg.ppo;
    let (n, t_len) = (p.envs, p.rollout);
    let side = cfg.world.image_side();
    let len = cfg.world.obs_len();
    let batch = n * t_len;
    let updates = (p.total_steps / batch as u64) as usize;

    let device = training_device();
    let infer = Device::flex();
    let mut net = policy::policy_net(&cfg, &device, spec.seed)?;
    let mut optim = AdamConfig::new().init();
    let mut critic = if p.critic.has_network() {
        Some(policy::Critic {
            net: policy::critic_net(&cfg, &device, spec.seed)?,
            optim: AdamConfig::new().init(),
        })
    } else {
        None
    };
    let mut explorer: Box<dyn Exploration> = exploration::build(spec.method, &cfg, spec.seed)?;
    let mut rng = StdRng::seed_from_u64(spec.seed ^ 0x9E37_79B9);
    let mut envs = VecWorld::new(cfg.world, n, spec.seed.wrapping_mul(1_000_003), 1)?;
    if p.stagger_resets {
        envs.stagger()?;
    }
    // Exploration statistics from a random agent on separate worlds, whose
    // actions come from a generator of their own: runs of one seed share
    // the worlds, the networks and the rollout's action stream whatever
    // the method.
    let mut stats = if explorer.uses_normalised() {
        let mut warm_rng = StdRng::seed_from_u64(spec.seed ^ 0x57A7_0001);
        rollout::warm_up_stats(cfg.world, n, spec.seed, p.obs_norm_steps, &mut warm_rng)?
    } else {
        ObsStats::new(len)
    };
    let probe = diagnostics::ProbeFrames::new(cfg.world, spec.seed)?;
    let mut cell_bonus = diagnostics::CellBonus::new(cfg.world.grid as usize);
    let late_from = updates.saturating_sub((updates / 10).max(1));
    let mut scaler = IntrinsicScaler::new(n, p.gamma_int);
    let mut obs = vec![0.0; n * len];
    envs.observe(&mut obs)?;
    let mut log = MetricsLog::create(out)?;
    let prefix = format!("{} {} s{}", spec.method.key(), spec.onset.name(), spec.seed);
    let bar = crate::progress::bar(spec.progress, updates as u64, &prefix, "updates")?;

    let start = Instant::now();
    let mut rows = Vec::with_capacity(updates);
    let mut episodes = 0usize;
    let mut last_episodes: Vec<Episode> = Vec::new();
    for update in 0..updates {
        let t0 = Instant::now();
        let valid = net.valid();
        let blob;
        let mut actor = match p.actor {
            ActorKind::CbCore => {
                // Raw [0, 1] frames (identity statistics), as `policy.cbnb`.
                blob = blob_bytes(&valid, &ObsStats::new(len), cfg.bonus.clip)?;
                rollout::Actor::core(&blob)?
            }
            ActorKind::Burn => rollout::Actor::Burn {
                net: &valid,
                device: &infer,
            },
        };
        let mut r = rollout::collect(&mut actor, &mut envs, &mut obs, t_len, &mut rng)?;
        if let Some(c) = &critic {
            rollout::revalue(&mut r, &c.net.valid(), p.critic, &infer, n, side)?;
        }
        let rollout_seconds = t0.elapsed().as_secs_f64();
        let ext = gae(
            Stream {
                rewards: &r.r_ext,
                values: &r.v_ext,
                last_values: &r.last_ext,
                dones: Some(&r.dones),
            },
            n,
            p.gamma_ext,
            p.lambda,
        );
        let (obs_buf, next_buf) = (&r.frames[..batch * len], &r.frames[n * len..]);
        let normalised = explorer
            .uses_normalised()
            .then(|| stats.normalise(&r.frames, cfg.bonus.clip));
        let (obs_norm, next_norm): (&[f32], &[f32]) = match &normalised {
            Some(v) => (&v[..batch * len], &v[n * len..]),
            None => (&[], &[]),
        };
        let rollout = Batch {
            obs: obs_buf,
            next_obs: next_buf,
            obs_norm,
            next_norm,
            actions: &r.actions,
            ext_returns: &ext.returns,
            side,
        };
        let tb = Instant::now();
        let raw_int = explorer.rewards(&rollout)?;
        let scoring_seconds = tb.elapsed().as_secs_f64();
        if raw_int.len() != batch {
            return Err(TrainError::Internal(
                "exploration bonus of the wrong length",
            ));
        }
        if let Some(i) = raw_int.iter().position(|r| !r.is_finite()) {
            return Err(TrainError::NonFinite {
                what: "intrinsic reward",
                at: format!("update {update}, transition {i}"),
            });
        }
        if explorer.uses_normalised() {
            stats.update(next_buf);
        }
        cell_bonus.record(&r.cells, &raw_int, update >= late_from);
        let mut r_int = raw_int.clone();
        let int_scale = scaler.scale(&mut r_int);
        let int = gae(
            Stream {
                rewards: &r_int,
                values: &r.v_int,
                last_values: &r.last_int,
                dones: None,
            },
            n,
            p.gamma_int,
            p.lambda,
        );
        let adv: Vec<f32> = ext
            .advantages
            .iter()
            .zip(&int.advantages)
            .map(|(e, i)| p.ext_coef * e + p.int_coef * i)
            .collect();
        let u = Update {
            batch: &rollout,
            targets: Targets {
                advantages: &adv,
                logp_old: &r.logp_old,
                ret_ext: &ext.returns,
                ret_int: &int.returns,
            },
            ppo: &p,
            bonus_proportion: cfg.bonus.proportion,
        };
        let losses;
        (net, losses) = optimise(
            net,
            &mut optim,
            &mut critic,
            explorer.as_mut(),
            &u,
            &mut rng,
            &device,
        )?;

        let probe_bonus = probe.mean_bonus(explorer.as_ref(), &stats, cfg.bonus.clip)?;
        episodes += r.ended.len();
        if !r.ended.is_empty() {
            last_episodes = r.ended.clone();
        }
        let dt = t0.elapsed().as_secs_f64();
        let coverage: Vec<f32> = envs.worlds().iter().map(|w| w.coverage()).collect();
        let row = UpdateRow {
            update,
            env_steps: ((update + 1) * batch) as u64,
            seconds: start.elapsed().as_secs_f64(),
            steps_per_sec: batch as f64 / dt,
            bonus_seconds: scoring_seconds + losses.bonus_seconds,
            rollout_seconds,
            episodes,
            episode_return: episode_mean(&r.ended, 0),
            episode_coverage: episode_mean(&r.ended, 1),
            episode_distracted: episode_mean(&r.ended, 2),
            items_per_1k: r.r_ext.iter().sum::<f32>() / batch as f32 * 1000.0,
            int_distracted: split_mean(&raw_int, &r.distracted, true),
            int_clean: split_mean(&raw_int, &r.distracted, false),
            distracted_share: r.distracted.iter().filter(|&&d| d).count() as f32 / batch as f32,
            int_item: split_mean(&raw_int, &r.item_visible, true),
            int_no_item: split_mean(&raw_int, &r.item_visible, false),
            probe_bonus,
            coverage: mean_f32(&coverage),
            policy_loss: losses.policy,
            value_loss: losses.value,
            entropy: losses.entropy,
            bonus_loss: losses.bonus,
            approx_kl: losses.approx_kl,
            clip_fraction: losses.clip_fraction,
            int_scale,
        };
        log.append(&row)?;
        rows.push(row);
        // After the update's timing, so the write is not counted in it.
        if update + 1 == early_updates(updates) {
            save_checkpoint(&out.join(EARLY_CHECKPOINT), &net, &optim, &cfg, update + 1)?;
        }
        bar.set_message(format!(
            "items/1k {:.1} ret {:.1}",
            row.items_per_1k,
            episode_mean(&last_episodes, 0)
        ));
        bar.inc(1);
    }
    log.flush()?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    let files = save_outputs(out, &net, &optim, explorer.as_ref(), &stats, &cfg, updates)?;
    // The last 10% of updates (at least one), as `cell_bonus` counted them.
    let late = rows.get(late_from..).unwrap_or_default();
    let late_mean = |f: fn(&UpdateRow) -> f32| {
        mean_f32(
            &late
                .iter()
                .map(f)
                .filter(|v| v.is_finite())
                .collect::<Vec<_>>(),
        )
    };
    diagnostics::write_cells(&out.join("cells.csv"), &cell_bonus)?;
    let summary = RunSummary {
        method: spec.method.key().into(),
        onset: spec.onset.name().into(),
        seed: spec.seed,
        env_steps: (updates * batch) as u64,
        seconds,
        steps_per_sec: (updates * batch) as f64 / seconds,
        final_return: episode_mean(&last_episodes, 0),
        final_coverage: episode_mean(&last_episodes, 1),
        final_distracted: episode_mean(&last_episodes, 2),
        final_items_per_1k: late_mean(|r| r.items_per_1k),
        bonus_visit_spearman: cell_bonus.spearman(),
        item_bonus_ratio: late_mean(|r| r.int_item) / late_mean(|r| r.int_no_item),
        probe_bonus_first: rows.first().map_or(f32::NAN, |r| r.probe_bonus),
        probe_bonus_last: late_mean(|r| r.probe_bonus),
        files,
    };
    write_json(&out.join("summary.json"), &summary)?;
    Ok((summary, rows))
}

/// Folder of a run's policy checkpoint after [`early_updates`] updates (the
/// "early" policy of the paper's Fig. 6; `checkpoint/` holds the last).
pub const EARLY_CHECKPOINT: &str = "checkpoint-early";

/// The update after which the early checkpoint is written: a tenth of the
/// run (at least one update).
pub fn early_updates(updates: usize) -> usize {
    (updates / 10).max(1)
}

/// The policy network and its optimiser after `updates` updates.
fn save_checkpoint(
    dir: &Path,
    net: &CbNet,
    optim: &ModuleOptimizer,
    cfg: &RlConfig,
    updates: usize,
) -> Result<(), TrainError> {
    crate::checkpoint::save(
        dir,
        net,
        optim,
        &crate::checkpoint::Meta {
            architecture: net.arch.clone(),
            decoder_out: None,
            obs_stats: ObsStats::new(cfg.world.obs_len()),
            step: updates as u64,
            beta: 0.0,
            clip: cfg.bonus.clip,
            epochs: 0,
            files: Default::default(),
        },
    )
}

/// The policy's checkpoint and blob, and the exploration model's blobs;
/// returns the blob files.
fn save_outputs(
    out: &Path,
    net: &CbNet,
    optim: &ModuleOptimizer,
    explorer: &dyn Exploration,
    stats: &ObsStats,
    cfg: &RlConfig,
    updates: usize,
) -> Result<Vec<PathBuf>, TrainError> {
    let identity = ObsStats::new(cfg.world.obs_len());
    save_checkpoint(&out.join("checkpoint"), net, optim, cfg, updates)?;
    let mut files = vec![write_blob(
        &net.valid(),
        &identity,
        cfg.bonus.clip,
        out.join("policy.cbnb"),
    )?];
    files.extend(explorer.export(stats, out)?);
    Ok(files)
}

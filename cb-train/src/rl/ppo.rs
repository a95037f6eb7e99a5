//! One PPO run on Treasure Hunt: rollouts on a [`VecWorld`], two-stream GAE,
//! the clipped surrogate with an entropy bonus and two value heads, and an
//! exploration model trained on the same minibatches.
//!
//! Outputs in the run folder: `config.toml` (the settings), `metrics.csv`
//! (one row per update), `summary.json`, `checkpoint/` (policy network and
//! Adam state), and cb-core blobs `policy.cbnb` plus the exploration model's.

use std::path::PathBuf;
use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use cb_onboard::policy::sample_action;
use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng, rngs::StdRng};
use serde::{Deserialize, Serialize};
use treasure_hunt::{Onset, StepInfo, VecWorld, WorldConfig};

use crate::error::TrainError;
use crate::json_file::write_json;
use crate::obs_stats::ObsStats;
use crate::rl::config::RlConfig;
use crate::rl::exploration::{Batch, Exploration, Method};
use crate::rl::gae::{Stream, gae};
use crate::rl::policy::{self, forward};
use crate::rl::reward_scale::IntrinsicScaler;
use crate::rl::surrogate::{Minibatch, normalise};
use crate::train::{scalar, training_device};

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

/// One row of `metrics.csv`. Episode columns are empty (NaN) in updates
/// where no episode ended; reward columns where no frame qualified.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UpdateRow {
    /// Update index, from 0.
    pub update: usize,
    /// Environment steps so far (all environments).
    pub env_steps: u64,
    /// Wall seconds since the run started (after observation
    /// initialisation).
    pub seconds: f64,
    /// Environment steps per second of this update (rollout + training).
    pub steps_per_sec: f64,
    /// Seconds of this update spent scoring and training the exploration
    /// model (the rest is the rollout and PPO itself).
    pub bonus_seconds: f64,
    /// Episodes finished so far.
    pub episodes: usize,
    /// Mean extrinsic return of the episodes that ended in this update.
    pub episode_return: f32,
    /// Their mean map coverage (share of cells visited).
    pub episode_coverage: f32,
    /// Their mean share of distracted frames.
    pub episode_distracted: f32,
    /// Items taken per 1,000 steps in this rollout.
    pub items_per_1k: f32,
    /// Mean raw intrinsic reward on distracted frames `x_{t+1}`.
    pub int_distracted: f32,
    /// Mean raw intrinsic reward on clean frames.
    pub int_clean: f32,
    /// Share of this rollout's frames that were distracted.
    pub distracted_share: f32,
    /// Mean coverage of the current episodes at the rollout's end.
    pub coverage: f32,
    /// Mean clipped-surrogate loss.
    pub policy_loss: f32,
    /// Mean value loss (both heads).
    pub value_loss: f32,
    /// Mean policy entropy, nats.
    pub entropy: f32,
    /// Mean exploration-model loss.
    pub bonus_loss: f32,
    /// Mean `(r - 1) - ln r` over all minibatch samples, `r` the probability
    /// ratio: an estimate of the KL between the rollout and updated policies.
    pub approx_kl: f64,
    /// Share of minibatch samples whose ratio was outside the clip range.
    pub clip_fraction: f64,
    /// Standard deviation the intrinsic rewards were divided by.
    pub int_scale: f64,
}

/// `summary.json`: the run's final numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Method name.
    pub method: String,
    /// Onset name.
    pub onset: String,
    /// Seed.
    pub seed: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Wall seconds of the run.
    pub seconds: f64,
    /// Mean environment steps per second over the run.
    pub steps_per_sec: f64,
    /// Mean extrinsic return of the last batch of finished episodes (NaN if
    /// none finished; written as `null`, read back as NaN).
    #[serde(deserialize_with = "null_as_nan")]
    pub final_return: f32,
    /// Their mean coverage.
    #[serde(deserialize_with = "null_as_nan")]
    pub final_coverage: f32,
    /// Their mean share of distracted frames.
    #[serde(deserialize_with = "null_as_nan")]
    pub final_distracted: f32,
    /// Items per 1,000 steps over the last 10% of updates.
    #[serde(deserialize_with = "null_as_nan")]
    pub final_items_per_1k: f32,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// serde_json writes a NaN as `null`; read it back as NaN.
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    Ok(Option::<f32>::deserialize(d)?.unwrap_or(f32::NAN))
}

fn mean(v: &[f32]) -> f32 {
    if v.is_empty() {
        f32::NAN
    } else {
        v.iter().sum::<f32>() / v.len() as f32
    }
}

/// Run `spec.method` with `cfg`; returns the summary and the per-update rows
/// (also written to the run folder).
pub fn run(cfg: &RlConfig, spec: &RunSpec) -> Result<(RunSummary, Vec<UpdateRow>), TrainError> {
    cfg.validate()?;
    let out = &spec.out;
    std::fs::create_dir_all(out).map_err(|e| TrainError::io(out, e))?;
    let mut cfg = cfg.clone();
    cfg.world.onset = spec.onset;
    crate::json_file::write_file(&out.join("config.toml"), cfg.to_toml()?.as_bytes())?;
    let p = cfg.ppo;
    let world: WorldConfig = cfg.world;
    let (n, t_len) = (p.envs, p.rollout);
    let side = world.image_side();
    let len = world.obs_len();
    let batch = n * t_len;
    let updates = (p.total_steps / batch as u64) as usize;

    let device = training_device();
    let infer = Device::flex();
    let mut net = policy::policy_net(&cfg, &device, spec.seed)?;
    let mut optim = AdamConfig::new().init();
    let mut explorer: Box<dyn Exploration> = spec.method.build(&cfg, spec.seed)?;
    let mut rng = StdRng::seed_from_u64(spec.seed ^ 0x9E37_79B9);
    let world_err = |e: treasure_hunt::WorldError| TrainError::Config(e.to_string());
    let mut envs =
        VecWorld::new(world, n, spec.seed.wrapping_mul(1_000_003), 1).map_err(world_err)?;

    // Exploration statistics from a random agent on separate worlds.
    let mut stats = ObsStats::new(len);
    if explorer.uses_normalised() {
        let mut warm =
            VecWorld::new(world, n, spec.seed.wrapping_mul(7_919) ^ 0xA5, 1).map_err(world_err)?;
        let mut frames = vec![0.0; n * len];
        let mut info = vec![StepInfo::default(); n];
        for _ in 0..p.obs_norm_steps {
            let actions: Vec<usize> = (0..n).map(|_| rng.random_range(0..5)).collect();
            warm.step(&actions, &mut frames, &mut info)
                .map_err(world_err)?;
            stats.update(&frames);
        }
    }

    let mut scaler = IntrinsicScaler::new(n, p.gamma_int);
    let mut obs = vec![0.0; n * len];
    envs.observe(&mut obs).map_err(world_err)?;
    let mut csv = csv::Writer::from_path(out.join("metrics.csv"))
        .map_err(|e| TrainError::io(out.join("metrics.csv"), e.into()))?;
    let bar = if spec.progress {
        ProgressBar::new(updates as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} {bar:30} {pos}/{len} updates {elapsed_precise} eta {eta} {msg}",
        )
        .map_err(|_| TrainError::Internal("progress template"))?,
    );
    bar.set_prefix(format!(
        "{} {} s{}",
        spec.method.name(),
        spec.onset.name(),
        spec.seed
    ));

    let start = Instant::now();
    let mut rows = Vec::with_capacity(updates);
    let mut episodes = 0usize;
    let mut last_episodes: Vec<[f32; 3]> = Vec::new();
    let mut info = vec![StepInfo::default(); n];
    for update in 0..updates {
        let t0 = Instant::now();
        let net_inf = net.valid();
        // Frames x_0 .. x_T of every world, time-major: the rollout's x_t are
        // the first T, its x_{t+1} the last T (a world's frame after an
        // episode end is the next episode's first, in both roles).
        let mut frames = Vec::with_capacity((batch + n) * len);
        frames.extend_from_slice(&obs);
        let (mut actions, mut logp_old) = (Vec::with_capacity(batch), Vec::with_capacity(batch));
        let (mut v_ext, mut v_int) = (Vec::with_capacity(batch), Vec::with_capacity(batch));
        let (mut r_ext, mut dones, mut distracted) = (
            Vec::with_capacity(batch),
            Vec::with_capacity(batch),
            Vec::with_capacity(batch),
        );
        let mut ended: Vec<[f32; 3]> = Vec::new();
        let mut next = vec![0.0; n * len];
        for _ in 0..t_len {
            let x =
                Tensor::<4>::from_data(TensorData::new(obs.clone(), [n, 1, side, side]), &infer);
            let o = forward(&net_inf, x)?;
            let logits = super::exploration::values(o.logits)?;
            let values = super::exploration::values(o.values)?;
            let mut step_actions = Vec::with_capacity(n);
            for e in 0..n {
                let (a, lp) = sample_action(&logits[e * 5..(e + 1) * 5], &mut rng);
                step_actions.push(a);
                logp_old.push(lp);
                v_ext.push(values[e * 2]);
                v_int.push(values[e * 2 + 1]);
            }
            envs.step(&step_actions, &mut next, &mut info)
                .map_err(world_err)?;
            for s in &info {
                r_ext.push(s.reward);
                dones.push(s.done);
                distracted.push(s.distracted);
                if let Some(ep) = s.episode {
                    ended.push([ep.ret, ep.coverage, ep.distracted_share]);
                }
            }
            actions.extend_from_slice(&step_actions);
            frames.extend_from_slice(&next);
            std::mem::swap(&mut obs, &mut next);
        }
        let x = Tensor::<4>::from_data(TensorData::new(obs.clone(), [n, 1, side, side]), &infer);
        let last = super::exploration::values(forward(&net_inf, x)?.values)?;
        let last_ext: Vec<f32> = last.iter().step_by(2).copied().collect();
        let last_int: Vec<f32> = last.iter().skip(1).step_by(2).copied().collect();

        let ext = gae(
            Stream {
                rewards: &r_ext,
                values: &v_ext,
                last_values: &last_ext,
                dones: Some(&dones),
            },
            n,
            p.gamma_ext,
            p.lambda,
        );
        let (obs_buf, next_buf) = (&frames[..batch * len], &frames[n * len..]);
        let normalised = explorer
            .uses_normalised()
            .then(|| stats.normalise(&frames, cfg.bonus.clip));
        let (obs_norm, next_norm): (&[f32], &[f32]) = match &normalised {
            Some(v) => (&v[..batch * len], &v[n * len..]),
            None => (&[], &[]),
        };
        let rollout = Batch {
            obs: obs_buf,
            next_obs: next_buf,
            obs_norm,
            next_norm,
            actions: &actions,
            ext_returns: &ext.returns,
            side,
        };
        let tb = Instant::now();
        let raw_int = explorer.rewards(&rollout)?;
        let mut bonus_seconds = tb.elapsed().as_secs_f64();
        if raw_int.len() != batch || raw_int.iter().any(|r| !r.is_finite()) {
            return Err(TrainError::Internal("exploration bonus is not finite"));
        }
        if explorer.uses_normalised() {
            stats.update(next_buf);
        }
        let mut r_int = raw_int.clone();
        let int_scale = scaler.scale(&mut r_int);
        let int = gae(
            Stream {
                rewards: &r_int,
                values: &v_int,
                last_values: &last_int,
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

        // Optimisation.
        let mut order: Vec<usize> = (0..batch).collect();
        let mb = batch.div_ceil(p.minibatches);
        let bonus_take = ((mb as f32 * cfg.bonus.proportion).ceil() as usize).max(1);
        let (mut pl, mut vl, mut ent, mut bl, mut count) = (0.0, 0.0, 0.0, 0.0, 0.0f32);
        let (mut kl_sum, mut clipped, mut samples) = (0.0f64, 0usize, 0usize);
        for _ in 0..p.epochs {
            order.shuffle(&mut rng);
            for idx in order.chunks(mb) {
                let pick = |v: &[f32]| idx.iter().map(|&i| v[i]).collect::<Vec<f32>>();
                let mut a = pick(&adv);
                if p.normalise_advantage {
                    normalise(&mut a);
                }
                let mb_data = Minibatch {
                    frames: rollout.frames(obs_buf, idx),
                    side,
                    actions: idx.iter().map(|&i| actions[i]).collect(),
                    logp_old: pick(&logp_old),
                    advantages: a,
                    ret_ext: pick(&ext.returns),
                    ret_int: pick(&int.returns),
                };
                let l = super::surrogate::losses(&net, &mb_data, &p, &device)?;
                for r in &l.ratios {
                    kl_sum += f64::from(r - 1.0 - r.ln());
                    clipped += usize::from((r - 1.0).abs() > p.clip);
                    samples += 1;
                }
                pl += scalar(l.policy.clone());
                vl += scalar(l.value.clone());
                ent += scalar(l.entropy.clone());
                let loss = l.total;
                let grads = GradientsParams::from_grads(loss.backward(), &net);
                net = optim.step(p.lr, net, grads);
                let tb = Instant::now();
                bl += explorer.train_step(&rollout, &idx[..bonus_take.min(idx.len())])?;
                bonus_seconds += tb.elapsed().as_secs_f64();
                count += 1.0;
            }
        }

        // Metrics.
        episodes += ended.len();
        if !ended.is_empty() {
            last_episodes = ended.clone();
        }
        let col = |k: usize| mean(&ended.iter().map(|e| e[k]).collect::<Vec<_>>());
        let split = |want: bool| {
            let v: Vec<f32> = raw_int
                .iter()
                .zip(&distracted)
                .filter(|(_, d)| **d == want)
                .map(|(r, _)| *r)
                .collect();
            mean(&v)
        };
        let dt = t0.elapsed().as_secs_f64();
        let row = UpdateRow {
            update,
            env_steps: ((update + 1) * batch) as u64,
            seconds: start.elapsed().as_secs_f64(),
            steps_per_sec: batch as f64 / dt,
            bonus_seconds,
            episodes,
            episode_return: col(0),
            episode_coverage: col(1),
            episode_distracted: col(2),
            items_per_1k: r_ext.iter().sum::<f32>() / batch as f32 * 1000.0,
            int_distracted: split(true),
            int_clean: split(false),
            distracted_share: distracted.iter().filter(|&&d| d).count() as f32 / batch as f32,
            coverage: mean(
                &envs
                    .worlds()
                    .iter()
                    .map(|w| w.coverage())
                    .collect::<Vec<_>>(),
            ),
            policy_loss: pl / count,
            value_loss: vl / count,
            entropy: ent / count,
            bonus_loss: bl / count,
            approx_kl: kl_sum / samples.max(1) as f64,
            clip_fraction: clipped as f64 / samples.max(1) as f64,
            int_scale,
        };
        csv.serialize(row)
            .map_err(|e| TrainError::io(out.join("metrics.csv"), e.into()))?;
        // Flushed every update so a running experiment can be watched.
        csv.flush()
            .map_err(|e| TrainError::io(out.join("metrics.csv"), e))?;
        rows.push(row);
        bar.set_message(format!(
            "items/1k {:.1} ret {:.1}",
            row.items_per_1k,
            mean(&last_episodes.iter().map(|e| e[0]).collect::<Vec<_>>())
        ));
        bar.inc(1);
    }
    csv.flush()
        .map_err(|e| TrainError::io(out.join("metrics.csv"), e))?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();

    // Checkpoint and blobs.
    let identity = ObsStats::new(len);
    crate::checkpoint::save(
        &out.join("checkpoint"),
        &net,
        &optim,
        &crate::checkpoint::Meta {
            architecture: net.arch.clone(),
            decoder_out: None,
            obs_stats: identity.clone(),
            step: updates as u64,
            beta: 0.0,
            clip: cfg.bonus.clip,
            epochs: 0,
            files: Default::default(),
        },
    )?;
    let mut files = vec![super::exploration::write_blob(
        &net.valid(),
        &identity,
        cfg.bonus.clip,
        out.join("policy.cbnb"),
    )?];
    files.extend(explorer.export(&stats, out)?);
    let tail = (rows.len() / 10).max(1);
    let k = |i: usize| mean(&last_episodes.iter().map(|e| e[i]).collect::<Vec<_>>());
    let summary = RunSummary {
        method: spec.method.name().into(),
        onset: spec.onset.name().into(),
        seed: spec.seed,
        env_steps: (updates * batch) as u64,
        seconds,
        steps_per_sec: (updates * batch) as f64 / seconds,
        final_return: k(0),
        final_coverage: k(1),
        final_distracted: k(2),
        final_items_per_1k: mean(
            &rows[rows.len().saturating_sub(tail)..]
                .iter()
                .map(|r| r.items_per_1k)
                .collect::<Vec<_>>(),
        ),
        files,
    };
    write_json(&out.join("summary.json"), &summary)?;
    Ok((summary, rows))
}

//! Settings of a Treasure Hunt PPO run, read from TOML.
//!
//! Every field has a default, so a config file names only what it changes.
//! The defaults are the CB authors' PPO settings (from their published
//! implementation, which the paper's text leaves out) scaled to a 2-core
//! machine:
//! 16 environments instead of 64 to 128, a larger learning rate for the
//! smaller batches, and small networks on the 24 x 24 frames of the default
//! world.

use std::path::Path;

use cb_core::blob::{Activation, Architecture, Heads, InputShape, Layer};
use serde::{Deserialize, Serialize};
use treasure_hunt::WorldConfig;

use crate::conv_gemm::ConvKernel;
use crate::error::TrainError;
use crate::novelty::simhash::SimHashConfig;

/// PPO's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Environments stepped together (authors: 64 to 128).
    pub envs: usize,
    /// Steps per environment per rollout (authors: 128).
    pub rollout: usize,
    /// Passes over each rollout (authors: 4).
    pub epochs: usize,
    /// Minibatches per pass (authors: 4).
    pub minibatches: usize,
    /// Adam learning rate of the policy (authors: 1e-4 with 8x more data per
    /// update; here 1e-3: 3e-4 learnt nothing in 300,000 steps, 1e-3 and 2e-3
    /// both learnt on the default board, 1e-3 with less clipping).
    pub lr: f64,
    /// Surrogate clip range (authors: 0.1).
    pub clip: f32,
    /// Entropy bonus weight (authors: 0.001).
    pub entropy: f32,
    /// Value loss weight (authors: 1).
    pub value_coef: f32,
    /// Extrinsic discount (authors: 0.999).
    pub gamma_ext: f32,
    /// Intrinsic discount (authors: 0.99).
    pub gamma_int: f32,
    /// GAE lambda (authors: 0.95).
    pub lambda: f32,
    /// Weight of the extrinsic advantage (authors: 2).
    pub ext_coef: f32,
    /// Weight of the intrinsic advantage (authors: 1).
    pub int_coef: f32,
    /// Environment steps of the whole run (all environments together).
    pub total_steps: u64,
    /// Random-agent steps per environment that initialise the exploration
    /// model's observation statistics (OpenAI's RND code: 128 x 50 =
    /// 6,400); not counted in `total_steps`.
    pub obs_norm_steps: usize,
    /// Start the environments' first episodes at evenly spread step counts,
    /// so their time-limit ends (which the agent cannot see coming) fall on
    /// different steps instead of all on one.
    pub stagger_resets: bool,
    /// Normalise the combined advantage in each minibatch.
    pub normalise_advantage: bool,
    /// Where the values come from: the policy's own value head (`shared`),
    /// a critic of their own for both (`separate`), or the policy's head
    /// for the extrinsic value and a critic for the intrinsic one
    /// (`intrinsic`). The critic is the policy's trunk with the value head
    /// alone, on separate weights, trained on the value loss in the same
    /// minibatch steps, so that fitting its values does not move the
    /// policy's features. OpenAI's RND policy splits policy and value into
    /// branches above a shared trunk; here the split is the whole network.
    pub critic: CriticKind,
    /// What computes the rollout policy's actions: `cb-core` (the exported
    /// blob, one frame at a time, as onboard) or `burn`.
    pub actor: ActorKind,
    /// Train the exploration model on a second thread while the policy
    /// trains on the same minibatches. The two share no state and take the
    /// same minibatches in the same order, so the result is identical to
    /// training them one after the other; only the wall time changes (a run
    /// uses up to two cores instead of one).
    pub bonus_thread: bool,
}

/// Which values a separate critic network computes (`ppo.critic`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CriticKind {
    /// None: both values come from the policy's value head.
    #[default]
    Shared,
    /// Both values.
    Separate,
    /// The intrinsic value; the extrinsic one stays on the policy's head.
    Intrinsic,
}

impl CriticKind {
    /// Whether the run has a critic network.
    pub fn has_network(self) -> bool {
        self != CriticKind::Shared
    }

    /// Whether the extrinsic value comes from the critic.
    pub fn extrinsic_on_critic(self) -> bool {
        self == CriticKind::Separate
    }
}

/// What computes the rollout policy's actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActorKind {
    /// cb-core on the policy blob exported before each rollout.
    CbCore,
    /// burn on the inference copy of the network.
    Burn,
}

impl ActorKind {
    /// Name in settings files and flags.
    pub fn key(self) -> &'static str {
        match self {
            ActorKind::CbCore => "cb-core",
            ActorKind::Burn => "burn",
        }
    }
}

impl std::str::FromStr for ActorKind {
    type Err = TrainError;

    fn from_str(s: &str) -> Result<Self, TrainError> {
        [ActorKind::CbCore, ActorKind::Burn]
            .into_iter()
            .find(|a| a.key() == s)
            .ok_or_else(|| TrainError::UnknownName {
                kind: "actor",
                name: s.into(),
                expected: "cb-core, burn".into(),
            })
    }
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            envs: 16,
            rollout: 128,
            epochs: 4,
            minibatches: 4,
            lr: 1e-3,
            clip: 0.1,
            entropy: 0.001,
            value_coef: 1.0,
            gamma_ext: 0.999,
            gamma_int: 0.99,
            lambda: 0.95,
            ext_coef: 2.0,
            int_coef: 1.0,
            total_steps: 1_000_000,
            obs_norm_steps: 6400,
            stagger_resets: true,
            normalise_advantage: true,
            critic: CriticKind::Shared,
            actor: ActorKind::CbCore,
            bonus_thread: true,
        }
    }
}

/// The exploration model's settings (those that do not apply to the chosen
/// method are ignored).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BonusConfig {
    /// Adam learning rate of the exploration model (the policy's, as the
    /// authors train both with one optimiser).
    pub lr: f64,
    /// Share of each PPO minibatch the exploration model trains on (RND's
    /// 0.25: over 4 epochs, each rollout is seen about once).
    pub proportion: f32,
    /// CB's KL weight beta (authors: 1e-3).
    pub beta: f64,
    /// CB's latent size K (authors: 64).
    pub latent: u16,
    /// Output size of RND's and Dynamics' feature networks.
    pub features: u16,
    /// Observation clip after normalisation (authors: 5).
    pub clip: f32,
    /// SimHash's code and features.
    pub simhash: SimHashConfig,
    /// Train CB (and CB-noKL) on `(R - mean) / std` of the extrinsic
    /// returns seen so far instead of the raw return `R`, as the `cb-std`
    /// method always does (the authors use the raw return; with returns of
    /// ~100 the squared error dwarfs `beta * KL`).
    pub normalise_target: bool,
    /// Frames CB-agg keeps, a uniform sample of every frame it has scored,
    /// whose current posteriors make its marginal `r(Z)` (each scored frame
    /// costs this many K-dimensional KLs; at most
    /// [`crate::marginal::AggregateFit::MAX_CODES`]).
    pub aggregate_frames: u16,
    /// Dense layers RND's predictor has beyond the target's network (each
    /// `rnd_predictor_width` units with a ReLU, before the feature head):
    /// OpenAI's RND adds 2 of 512; 0 gives both networks the policy's trunk.
    pub rnd_predictor_extra: u8,
    /// Width of each of those layers.
    pub rnd_predictor_width: u16,
    /// Train the encoder of `x_t` that Dynamics' forward model reads (a
    /// network of the random target's shape, trained with the model); the
    /// default keeps both features random (Burda et al.'s random features).
    pub dynamics_trained_encoder: bool,
}

impl Default for BonusConfig {
    fn default() -> Self {
        Self {
            lr: 1e-3,
            proportion: 0.25,
            beta: crate::loss::DEFAULT_BETA,
            latent: 64,
            features: 32,
            clip: 5.0,
            simhash: SimHashConfig {
                bits: 64,
                cell: 4,
                bins: 8,
                beta: 1.0,
            },
            normalise_target: false,
            aggregate_frames: 256,
            rnd_predictor_extra: 0,
            rnd_predictor_width: 512,
            dynamics_trained_encoder: false,
        }
    }
}

/// Trunk shape shared by the policy and every learnt exploration model:
/// convolutions (3x3, stride 2, padding 1, ReLU) then one dense layer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetConfig {
    /// Output channels of each convolution.
    pub convs: Vec<u16>,
    /// Width of the dense layer.
    pub dense: u16,
    /// What computes the convolutions in burn: `gemm` (im2col and one
    /// matrix product, whose weight gradient is a GEMM) or `burn` (burn's
    /// own convolution). The same function; `gemm` is the faster to train.
    pub conv: ConvKernel,
}

impl Default for NetConfig {
    /// Convs 8 and 16, dense 64: the fast size (about 22,000
    /// training samples per second at batch 512 here).
    fn default() -> Self {
        Self {
            convs: vec![8, 16],
            dense: 64,
            conv: ConvKernel::default(),
        }
    }
}

impl NetConfig {
    /// The trunk on a `side x side` single-channel frame with `heads`.
    pub fn architecture(&self, side: usize, heads: Heads) -> Result<Architecture, TrainError> {
        let side = u16::try_from(side)
            .map_err(|_| TrainError::Architecture(format!("frame side {side} is too large")))?;
        let mut layers = heapless::Vec::new();
        let mut push = |l: Layer| {
            layers
                .push(l)
                .map_err(|_| TrainError::Architecture("too many layers for cb-core".into()))
        };
        for &c in &self.convs {
            push(Layer::Conv2d {
                out_channels: c,
                kernel: [3, 3],
                stride: [2, 2],
                padding: [1, 1],
            })?;
            push(Layer::Activation(Activation::Relu))?;
        }
        push(Layer::Flatten)?;
        push(Layer::Dense {
            out: u32::from(self.dense),
        })?;
        push(Layer::Activation(Activation::Relu))?;
        let arch = Architecture {
            input: InputShape {
                channels: 1,
                height: side,
                width: side,
            },
            layers,
            heads,
        };
        cb_core::tensor_slots(&arch)?;
        Ok(arch)
    }
}

/// A whole run's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct RlConfig {
    /// The world (its `onset` is set per condition by the experiment).
    pub world: WorldConfig,
    /// PPO.
    pub ppo: PpoConfig,
    /// The exploration model.
    pub bonus: BonusConfig,
    /// Network trunk.
    pub net: NetConfig,
}

impl RlConfig {
    /// Read a TOML file; unknown keys are errors.
    pub fn from_toml_file(path: &Path) -> Result<Self, TrainError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
        Self::from_toml(&text).map_err(|e| match e {
            TrainError::Config(reason) => TrainError::SettingsFile {
                path: path.into(),
                reason,
            },
            TrainError::TomlRead(e) => TrainError::SettingsFile {
                path: path.into(),
                reason: e.to_string(),
            },
            other => other,
        })
    }

    /// Parse TOML text and validate it.
    pub fn from_toml(text: &str) -> Result<Self, TrainError> {
        let cfg: Self = toml::from_str(text)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// This configuration as TOML (what a run records next to its results).
    pub fn to_toml(&self) -> Result<String, TrainError> {
        Ok(toml::to_string_pretty(self)?)
    }

    /// Check ranges.
    pub fn validate(&self) -> Result<(), TrainError> {
        self.world.validate()?;
        let p = &self.ppo;
        let bad = |what: &str| Err(TrainError::Config(what.to_string()));
        if p.envs == 0 || p.rollout == 0 || p.epochs == 0 || p.minibatches == 0 {
            return bad("ppo envs, rollout, epochs and minibatches must be at least 1");
        }
        if p.envs.checked_mul(p.rollout).is_none() {
            return Err(TrainError::Config(format!(
                "ppo envs x rollout ({} x {}) overflows",
                p.envs, p.rollout
            )));
        }
        if p.minibatches > p.envs * p.rollout {
            return bad("ppo has more minibatches than samples in a rollout");
        }
        if p.total_steps < (p.envs * p.rollout) as u64 {
            return bad("ppo total_steps is less than one rollout");
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let unit = |v: f32| (0.0..=1.0).contains(&v);
        if !positive(p.lr) || !positive(self.bonus.lr) {
            return bad("learning rates must be positive");
        }
        if !(unit(p.gamma_ext) && p.gamma_ext < 1.0 && unit(p.gamma_int) && p.gamma_int < 1.0) {
            return bad("discounts must be in [0, 1)");
        }
        if !unit(p.lambda) || !positive(f64::from(p.clip)) {
            return bad("lambda must be in [0, 1] and clip positive");
        }
        for (name, v) in [
            ("entropy", p.entropy),
            ("value_coef", p.value_coef),
            ("ext_coef", p.ext_coef),
            ("int_coef", p.int_coef),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(TrainError::Config(format!("ppo {name} must be >= 0")));
            }
        }
        let b = &self.bonus;
        if !(b.proportion > 0.0 && b.proportion <= 1.0) {
            return bad("bonus proportion must be in (0, 1]");
        }
        if !(b.beta.is_finite() && b.beta >= 0.0) || b.latent == 0 || b.features == 0 {
            return bad("bonus beta must be >= 0 and latent, features >= 1");
        }
        if !positive(f64::from(b.clip)) {
            return bad("bonus clip must be positive");
        }
        if b.aggregate_frames == 0
            || usize::from(b.aggregate_frames) > crate::marginal::AggregateFit::MAX_CODES
        {
            return Err(TrainError::Config(format!(
                "bonus aggregate_frames must be in 1..={}",
                crate::marginal::AggregateFit::MAX_CODES
            )));
        }
        if b.rnd_predictor_extra > 4 || b.rnd_predictor_width == 0 {
            return bad("bonus rnd_predictor_extra must be at most 4 and rnd_predictor_width >= 1");
        }
        if self.net.convs.is_empty() || self.net.dense == 0 {
            return bad("net needs at least one convolution and a dense layer");
        }
        self.net.architecture(
            self.world.image_side(),
            Heads {
                latent: None,
                policy_actions: Some(5),
                value_outputs: Some(2),
            },
        )?;
        Ok(())
    }

    /// A rough upper estimate of the memory a run needs, in bytes, and what
    /// dominates it: three networks (the policy and up to two bonus
    /// networks) with weights, gradients and Adam's two moments and an
    /// autodiff copy; one minibatch's activations forward and backward for
    /// two of them; the rollout's frames (raw, normalised, next) and the
    /// worlds. It is
    /// checked against a limit before anything is allocated, so a config
    /// that asks for terabytes is refused instead of aborting the process.
    pub fn memory_estimate(&self) -> (u128, String) {
        let side = self.world.image_side() as u128;
        let b = &self.bonus;
        // The trunk with the widest heads any method puts on it (policy and
        // values, CB's mu and sigma), walked as `cb-train inspect` walks a
        // blob; then RND / Dynamics' feature head and the forward model.
        let arch = self.net.architecture(
            self.world.image_side(),
            Heads {
                latent: Some(b.latent),
                policy_actions: Some(5),
                value_outputs: Some(2),
            },
        );
        let rows = arch
            .ok()
            .and_then(|a| crate::inspect::rows(&a, false).ok())
            .unwrap_or_default();
        let (dense, features) = (u128::from(self.net.dense), u128::from(b.features));
        // RND's extra predictor layers (the widest first takes the trunk's
        // dense output)
        let (extra, width) = (
            u128::from(b.rnd_predictor_extra),
            u128::from(b.rnd_predictor_width),
        );
        let predictor_extra = if extra == 0 {
            0
        } else {
            dense * width + (extra - 1) * width * width + extra * width + width * features
        };
        let params = rows.iter().map(|r| r.params as u128).sum::<u128>()
            + dense * features
            + features
            + (features + 5) * 64
            + 64 * features
            + predictor_extra;
        let acts = rows
            .iter()
            .map(|r| r.activation_bytes as u128 / 4)
            .sum::<u128>()
            + features;
        let p = &self.ppo;
        let samples = p.envs as u128 * p.rollout as u128;
        let minibatch = samples / (p.minibatches.max(1) as u128);
        let nets = 3 * params * 4 * 6;
        let activations = 2 * minibatch * acts * 4 * 4;
        let frames = (p.envs as u128)
            * ((p.rollout as u128 + 1) * side * side * 4 * 3
                + std::mem::size_of::<treasure_hunt::World>() as u128);
        let simhash = b.simhash.bits as u128 * side * side * 4;
        // CB-agg's kept frames and its marginal's codes (f64, three numbers
        // per dimension)
        let aggregate =
            u128::from(b.aggregate_frames) * (side * side * 4 + u128::from(b.latent) * 3 * 8);
        let total = nets + activations + frames + simhash + aggregate;
        let what = [
            (nets, format!("networks of {params} parameters each")),
            (
                activations,
                format!("activations of {minibatch}-sample minibatches"),
            ),
            (
                frames,
                format!("{samples} rollout frames and {} worlds", p.envs),
            ),
        ]
        .into_iter()
        .max_by_key(|(b, _)| *b)
        .map(|(_, w)| w)
        .unwrap_or_default();
        (total, what)
    }

    /// [`RlConfig::memory_estimate`] of `concurrent` runs at once against
    /// `limit_mib`.
    pub fn check_memory(&self, limit_mib: u64, concurrent: u64) -> Result<(), TrainError> {
        let (bytes, what) = self.memory_estimate();
        let bytes = bytes.saturating_mul(u128::from(concurrent.max(1)));
        let needed_mib = u64::try_from(bytes >> 20).unwrap_or(u64::MAX);
        if needed_mib > limit_mib {
            return Err(TrainError::TooMuchMemory {
                needed_mib,
                limit_mib,
                what,
            });
        }
        Ok(())
    }
}

/// Default memory limit of a Treasure Hunt run, MiB (`--max-memory-mib`).
pub const DEFAULT_MAX_MEMORY_MIB: u64 = 8192;

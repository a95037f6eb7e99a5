//! The onboard agent: a policy and a compressor network, the intrinsic-reward
//! normaliser, the novelty trigger and a seeded generator, in fixed-size
//! state. Buffers are the caller's.

use cb_core::normalise::RewardNormaliser;
use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::error::{AgentError, Role};
use crate::net::Net;
use crate::policy::{self, ActionMode};
use crate::precision::Precision;
use crate::trigger::Trigger;

/// Most actions a policy may have (the logits of an int8 policy are
/// dequantised into a buffer of this size on the stack).
pub const MAX_ACTIONS: usize = 16;

/// The agent's settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentConfig {
    /// How logits become an action.
    pub action_mode: ActionMode,
    /// Seed of the action-sampling generator.
    pub seed: u64,
    /// Discount of the intrinsic-return filter of the reward normaliser
    /// (0.99, the paper's `gamma_int`).
    pub gamma: f32,
    /// Quantile of the bonus above which a frame is kept (0.9: about one
    /// frame in ten once warmed up).
    pub trigger_quantile: f32,
    /// Frames scored before the trigger keeps any (at least 5).
    pub trigger_warmup: u32,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            action_mode: ActionMode::Sample,
            seed: 0,
            gamma: 0.99,
            trigger_quantile: 0.9,
            trigger_warmup: 100,
        }
    }
}

/// The agent's verdict on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// `KL[p(Z|x) || N(0, I)]` in nats: f32 for an f32 compressor, the
    /// Q16.16 fixed-point bonus converted to f32 for an int8 one.
    pub bonus: f32,
    /// The bonus as Q16.16 raw bits (int8 compressor only): what a device
    /// without an FPU would use.
    pub bonus_q16: Option<i64>,
    /// The bonus divided by the running std of the discounted intrinsic
    /// return: the intrinsic reward PPO would see.
    pub normalised: f32,
    /// The trigger's decision: the frame's bonus is above the running
    /// quantile of the bonuses so far.
    pub keep: bool,
}

/// A drone-style agent scoring novelty onboard. It owns only fixed-size state
/// (no allocation, no buffers): see [`Agent::scratch_f32`] and
/// [`Agent::scratch_i8`] for the buffers its calls take.
#[derive(Debug, Clone)]
pub struct Agent<'a> {
    policy: Net<'a>,
    compressor: Net<'a>,
    config: AgentConfig,
    actions: usize,
    normaliser: RewardNormaliser<1>,
    trigger: Trigger,
    rng: StdRng,
}

impl<'a> Agent<'a> {
    /// An agent from a policy and a compressor network for frames of
    /// `frame_len` pixels and a world of `actions` actions. Checks each
    /// network's role (a policy head, a posterior head), input size and
    /// action count, and the settings.
    pub fn new(
        policy: Net<'a>,
        compressor: Net<'a>,
        frame_len: usize,
        actions: usize,
        config: AgentConfig,
    ) -> Result<Self, AgentError> {
        let found = policy.heads().policy_actions.map(usize::from);
        match found {
            None => return Err(AgentError::NoPolicyHead),
            Some(found) if found != actions => {
                return Err(AgentError::Actions {
                    expected: actions,
                    found,
                });
            }
            Some(_) => {}
        }
        if actions == 0 || actions > MAX_ACTIONS {
            return Err(AgentError::Setting {
                name: "actions",
                reason: "must be in 1..=16",
            });
        }
        if compressor.heads().latent.is_none() {
            return Err(AgentError::NoCompressorHead);
        }
        for (role, net) in [(Role::Policy, &policy), (Role::Compressor, &compressor)] {
            if net.input_len() != frame_len {
                return Err(AgentError::InputSize {
                    role,
                    expected: frame_len,
                    found: net.input_len(),
                });
            }
        }
        let normaliser = RewardNormaliser::new(config.gamma).map_err(|_| AgentError::Setting {
            name: "gamma",
            reason: "must be in [0, 1)",
        })?;
        let trigger = Trigger::new(config.trigger_quantile, config.trigger_warmup).ok_or(
            AgentError::Setting {
                name: "trigger",
                reason: "quantile must be in (0, 1) and warm-up at least 5",
            },
        )?;
        Ok(Self {
            policy,
            compressor,
            config,
            actions,
            normaliser,
            trigger,
            rng: StdRng::seed_from_u64(config.seed),
        })
    }

    /// Check that both networks have precision `want` (a firmware built for
    /// the int8 agent refuses f32 blobs, and the other way round).
    pub fn require_precision(&self, want: Precision) -> Result<(), AgentError> {
        for (role, net) in [
            (Role::Policy, &self.policy),
            (Role::Compressor, &self.compressor),
        ] {
            if net.precision() != want {
                return Err(AgentError::Precision {
                    role,
                    expected: want,
                    found: net.precision(),
                });
            }
        }
        Ok(())
    }

    /// The policy network.
    pub fn policy(&self) -> &Net<'a> {
        &self.policy
    }

    /// The compressor network.
    pub fn compressor(&self) -> &Net<'a> {
        &self.compressor
    }

    /// The settings.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// The trigger's state.
    pub fn trigger(&self) -> &Trigger {
        &self.trigger
    }

    /// f32 scratch elements the calls need (the larger network's).
    pub fn scratch_f32(&self) -> usize {
        self.policy.scratch_f32().max(self.compressor.scratch_f32())
    }

    /// i8 scratch elements the calls need (the larger network's).
    pub fn scratch_i8(&self) -> usize {
        self.policy.scratch_i8().max(self.compressor.scratch_i8())
    }

    fn check_scratch(&self, f: &[f32], q: &[i8]) -> Result<(), AgentError> {
        let (nf, nq) = (self.scratch_f32(), self.scratch_i8());
        if f.len() < nf {
            return Err(AgentError::Scratch {
                what: "f32",
                needed: nf,
                found: f.len(),
            });
        }
        if q.len() < nq {
            return Err(AgentError::Scratch {
                what: "i8",
                needed: nq,
                found: q.len(),
            });
        }
        Ok(())
    }

    /// Choose the action for `frame` (normalised with the policy blob's
    /// statistics inside cb-core).
    pub fn act(
        &mut self,
        frame: &[f32],
        scratch_f32: &mut [f32],
        scratch_i8: &mut [i8],
    ) -> Result<usize, AgentError> {
        self.check_scratch(scratch_f32, scratch_i8)?;
        let core = |error| AgentError::Core {
            role: Role::Policy,
            error,
        };
        let mut logits = [0.0f32; MAX_ACTIONS];
        let logits = logits
            .get_mut(..self.actions)
            .ok_or(AgentError::NoPolicyHead)?;
        match &self.policy {
            Net::F32(m) => {
                let out = m.infer(frame, scratch_f32).map_err(core)?;
                let l = out.policy_logits.ok_or(AgentError::NoPolicyHead)?;
                for (d, s) in logits.iter_mut().zip(l) {
                    *d = *s;
                }
            }
            Net::Int8(m) => {
                let out = m.infer(frame, scratch_i8).map_err(core)?;
                let l = out.policy_logits.ok_or(AgentError::NoPolicyHead)?;
                for (d, &s) in logits.iter_mut().zip(l.q) {
                    *d = l.params.dequantise(s);
                }
            }
        }
        Ok(match self.config.action_mode {
            ActionMode::Sample => policy::sample_action(logits, &mut self.rng).0,
            ActionMode::Argmax => policy::argmax(logits),
        })
    }

    /// Score `frame`: its bonus, the normalised intrinsic reward, and whether
    /// the trigger keeps it. Updates the normaliser and the trigger.
    pub fn score(
        &mut self,
        frame: &[f32],
        scratch_f32: &mut [f32],
        scratch_i8: &mut [i8],
    ) -> Result<Score, AgentError> {
        self.check_scratch(scratch_f32, scratch_i8)?;
        let core = |error| AgentError::Core {
            role: Role::Compressor,
            error,
        };
        let (bonus, bonus_q16) = match &self.compressor {
            Net::F32(m) => (m.posterior(frame, scratch_f32).map_err(core)?.bonus, None),
            Net::Int8(m) => {
                let q = m.bonus_fixed(frame, scratch_i8).map_err(core)?;
                (q.to_f32(), Some(q.0))
            }
        };
        if !bonus.is_finite() {
            // A KL that overflowed (a sigma underflowing to 0) scores nothing
            // and changes no statistic; the record still reports it.
            return Ok(Score {
                bonus,
                bonus_q16,
                normalised: 0.0,
                keep: false,
            });
        }
        self.normaliser.observe(&[bonus]).map_err(core)?;
        let normalised = self.normaliser.normalise(bonus);
        // The trigger ranks the raw bonus: a quantile is scale-free, and the
        // normaliser's scale drifts for hundreds of steps while the
        // discounted return fills up, which would push every later frame
        // below the quantile of the early ones.
        let keep = self.trigger.observe(bonus);
        Ok(Score {
            bonus,
            bonus_q16,
            normalised,
            keep,
        })
    }
}

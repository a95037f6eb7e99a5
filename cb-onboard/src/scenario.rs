//! The runs that the host simulator and the firmware must agree on, named
//! once so both build the same world and agent from the same seed.

use treasure_hunt::{Action, Onset, WorldConfig};

use crate::agent::{Agent, AgentConfig};
use crate::error::{AgentError, Role};
use crate::link::LinkConfig;
use crate::net::Net;
use crate::precision::Precision;

/// Salt between the world's seed and the agent's sampling seed, so the two
/// generators never share a stream.
pub const AGENT_SEED_SALT: u64 = 0x000B_0A4D;

/// One closed-loop run: world, agent, link, length and seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// The world (the trainer's defaults plus an onset).
    pub world: WorldConfig,
    /// The agent's settings; its seed is derived from `seed`.
    pub agent: AgentConfig,
    /// The link's budget.
    pub link: LinkConfig,
    /// Steps to run.
    pub steps: u32,
    /// Seed of the world (the agent's is `seed ^ AGENT_SEED_SALT`).
    pub seed: u64,
}

impl Scenario {
    /// The default world with `onset`, the default agent and link, seeded.
    pub fn new(onset: Onset, steps: u32, seed: u64) -> Self {
        Self {
            world: WorldConfig {
                onset,
                ..WorldConfig::default()
            },
            agent: AgentConfig {
                seed: seed ^ AGENT_SEED_SALT,
                ..AgentConfig::default()
            },
            link: LinkConfig::default(),
            steps,
            seed,
        }
    }

    /// The agent for this scenario's world from a policy and a compressor
    /// blob: each blob's role, input size and action count are checked, and
    /// both must have precision `precision` (or, for `None`, the policy's).
    // Inlined, the agent is built in its caller's frame: on a device this
    // saves a second copy of its ~4 KiB state on the stack.
    #[inline(always)]
    pub fn agent<'a>(
        &self,
        policy: &'a [u8],
        compressor: &'a [u8],
        precision: Option<Precision>,
    ) -> Result<Agent<'a>, AgentError> {
        let policy = Net::from_bytes(policy, Role::Policy)?;
        let compressor = Net::from_bytes(compressor, Role::Compressor)?;
        let want = precision.unwrap_or(policy.precision());
        let agent = Agent::new(
            policy,
            compressor,
            self.world.obs_len(),
            Action::COUNT,
            self.agent,
        )?;
        agent.require_precision(want)?;
        Ok(agent)
    }

    /// What the firmware runs and CI compares with the host: the shipped
    /// agent's location-onset world, 1,000 steps, seed 0.
    pub fn firmware() -> Self {
        Self::new(Onset::LOCATION, 1000, 0)
    }
}

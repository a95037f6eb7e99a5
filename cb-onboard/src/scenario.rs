//! The runs that the host simulator and the firmware must agree on, named
//! once so both build the same world and agent from the same seed.

use treasure_hunt::{Onset, WorldConfig};

use crate::agent::AgentConfig;
use crate::link::LinkConfig;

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

    /// What the firmware runs and CI compares with the host: the shipped
    /// agent's location-onset world, 1,000 steps, seed 0.
    pub fn firmware() -> Self {
        Self::new(Onset::LOCATION, 1000, 0)
    }
}

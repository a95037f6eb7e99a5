//! The Treasure Hunt experiment's settings: the grid of methods x onsets x
//! seeds, the run settings every cell shares, and the result format version.

use serde::{Deserialize, Serialize};
use treasure_hunt::Onset;

use crate::error::TrainError;
use crate::rl::config::RlConfig;
use crate::rl::exploration::Method;
use crate::rl::run_store::run_name;

/// The experiment's grid and the run settings shared by every cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentConfig {
    /// Settings of each run (the world's onset is replaced per condition).
    pub rl: RlConfig,
    /// Methods.
    pub methods: Vec<Method>,
    /// Onset conditions.
    pub onsets: Vec<Onset>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Refuse settings whose memory estimate is above this many MiB.
    #[serde(default = "default_max_memory")]
    pub max_memory_mib: u64,
    /// Version of what a run computes for given settings; a folder of runs
    /// from another version is refused, not mixed with new runs (2: the
    /// no_std world's noise and one seeding lock for every module).
    #[serde(default = "legacy_format")]
    pub format: u32,
}

/// The current [`ExperimentConfig::format`].
pub const FORMAT: u32 = 2;

fn legacy_format() -> u32 {
    1
}

fn default_max_memory() -> u64 {
    crate::rl::config::DEFAULT_MAX_MEMORY_MIB
}

impl ExperimentConfig {
    /// A pipeline check: every method and both onsets, one seed, 20,480
    /// steps per run, 500-step episodes so that episodes end.
    pub fn smoke(mut rl: RlConfig) -> Self {
        rl.ppo.total_steps = 20_480;
        rl.ppo.obs_norm_steps = 10;
        rl.world.episode_steps = 500;
        Self {
            rl,
            methods: Method::TREASURE_HUNT.to_vec(),
            onsets: vec![Onset::MOVEMENT, Onset::LOCATION],
            seeds: vec![0],
            max_memory_mib: default_max_memory(),
            format: FORMAT,
        }
    }

    /// The paper's comparison at this machine's scale: the paper's six
    /// methods and CB-std, both onsets, three seeds (42 runs) with the
    /// config's run length.
    pub fn standard(rl: RlConfig) -> Self {
        Self {
            rl,
            methods: Method::TREASURE_HUNT.to_vec(),
            onsets: vec![Onset::MOVEMENT, Onset::LOCATION],
            seeds: vec![0, 1, 2],
            max_memory_mib: default_max_memory(),
            format: FORMAT,
        }
    }

    /// The grid's runs, in grid order, each once (a method, onset or seed
    /// given twice would otherwise make two workers write one folder).
    pub fn runs(&self) -> Vec<(Onset, Method, u64)> {
        let mut seen = std::collections::HashSet::new();
        let mut v = Vec::new();
        for &o in &self.onsets {
            for &m in &self.methods {
                for &s in &self.seeds {
                    if seen.insert(run_name(o, m, s)) {
                        v.push((o, m, s));
                    }
                }
            }
        }
        v
    }

    /// Check the grid and every onset's world.
    pub fn validate(&self) -> Result<(), TrainError> {
        self.rl.validate()?;
        if self.methods.is_empty() || self.onsets.is_empty() || self.seeds.is_empty() {
            return Err(TrainError::Config(
                "the experiment needs at least one method, onset and seed".into(),
            ));
        }
        if let Some(m) = self
            .methods
            .iter()
            .find(|m| !Method::TREASURE_HUNT_ACCEPTED.contains(m))
        {
            return Err(TrainError::Config(format!(
                "{m} is not a Treasure Hunt method; choose from {}",
                Method::TREASURE_HUNT_ACCEPTED.map(Method::key).join(", ")
            )));
        }
        if self.rl.bonus.normalise_target
            && self.methods.contains(&Method::Cb)
            && self.methods.contains(&Method::CbStd)
        {
            return Err(TrainError::Config(
                "with bonus.normalise_target = true, cb is cb-std: list one of them".into(),
            ));
        }
        for o in &self.onsets {
            let mut w = self.rl.world;
            w.onset = *o;
            w.validate()?;
        }
        Ok(())
    }
}

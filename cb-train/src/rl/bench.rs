//! Environment steps per second of PPO alone and PPO + each bonus, measured
//! in one process one after the other, so the ratios compare like with like.

use std::path::Path;

use firmware_sim::treasure_hunt::Onset;
use serde::Serialize;

use crate::error::TrainError;
use crate::rl::config::RlConfig;
use crate::rl::exploration::Method;
use crate::rl::ppo::{self, RunSpec};

/// One method's measured speed.
#[derive(Debug, Clone, Serialize)]
pub struct Speed {
    /// Method name.
    pub method: String,
    /// Updates timed (the first, a warm-up, is left out).
    pub updates: usize,
    /// Median steps per second over the timed updates.
    pub steps_per_sec: f64,
    /// Seconds per step relative to PPO alone (1.0 for `none`).
    pub overhead: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Time `updates + 1` PPO updates of every method in `methods` (PPO alone
/// first) on the location onset; run folders go under `scratch`.
pub fn bench(
    cfg: &RlConfig,
    methods: &[Method],
    updates: usize,
    scratch: &Path,
) -> Result<Vec<Speed>, TrainError> {
    if updates == 0 {
        return Err(TrainError::Config("bench needs at least one update".into()));
    }
    let mut cfg = cfg.clone();
    cfg.ppo.total_steps = ((updates + 1) * cfg.ppo.envs * cfg.ppo.rollout) as u64;
    cfg.ppo.obs_norm_steps = cfg.ppo.obs_norm_steps.min(10);
    let mut order = vec![Method::None];
    order.extend(methods.iter().copied().filter(|&m| m != Method::None));
    let mut out = Vec::new();
    let mut base = f64::NAN;
    for m in order {
        let spec = RunSpec {
            method: m,
            onset: Onset::LOCATION,
            seed: 0,
            out: scratch.join(m.name()),
            progress: false,
        };
        let (_, rows) = ppo::run(&cfg, &spec)?;
        let sps = median(rows.iter().skip(1).map(|r| r.steps_per_sec).collect());
        if m == Method::None {
            base = sps;
        }
        out.push(Speed {
            method: m.name().into(),
            updates,
            steps_per_sec: sps,
            overhead: base / sps,
        });
    }
    Ok(out)
}

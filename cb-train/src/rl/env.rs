//! Treasure Hunt behind burn-rl's [`Environment`] trait, for code written
//! against burn's RL API. The trainer itself steps a [`VecWorld`] batch,
//! which is faster; both drive the same [`World`] rules.
//!
//! [`VecWorld`]: treasure_hunt::VecWorld

use burn_rl::{Environment, StepResult};
use treasure_hunt::{Action, World, WorldConfig, WorldError};

/// One Treasure Hunt world as a burn-rl environment. The state is the
/// rendered frame (`obs_len` pixels in [0, 1]).
#[derive(Debug, Clone)]
pub struct TreasureHuntEnv {
    world: World,
}

impl TreasureHuntEnv {
    /// An environment for `cfg`, seeded by `seed`.
    pub fn new(cfg: WorldConfig, seed: u64) -> Result<Self, WorldError> {
        Ok(Self {
            world: World::new(cfg, seed)?,
        })
    }

    /// The world inside.
    pub fn world(&self) -> &World {
        &self.world
    }
}

impl Environment for TreasureHuntEnv {
    type State = Vec<f32>;
    type Action = Action;

    /// The default episode length; a world built with another
    /// `episode_steps` ends its episodes there (reported as `truncated`).
    const MAX_STEPS: usize = 3000;

    fn state(&self) -> Vec<f32> {
        self.world.frame().to_vec()
    }

    /// One step. The world starts its next episode by itself, so at an
    /// episode end `next_state` is the new episode's first frame; episodes
    /// end only by the step limit, so they are `truncated`, never `done`.
    fn step(&mut self, action: Action) -> StepResult<Vec<f32>> {
        let info = self.world.step(action);
        StepResult {
            next_state: self.world.frame().to_vec(),
            reward: f64::from(info.reward),
            done: false,
            truncated: info.done,
        }
    }

    fn reset(&mut self) {
        self.world.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn burn_rl_view_matches_the_world() {
        let cfg = WorldConfig {
            episode_steps: 5,
            ..WorldConfig::default()
        };
        let mut env = TreasureHuntEnv::new(cfg, 3).unwrap();
        let mut world = World::new(cfg, 3).unwrap();
        assert_eq!(env.state(), world.frame());
        for i in 0..5 {
            let r = env.step(Action::Right);
            let w = world.step(Action::Right);
            assert_eq!(r.next_state, world.frame());
            assert_eq!(r.reward, f64::from(w.reward));
            assert_eq!(r.truncated, i == 4);
            assert!(!r.done);
        }
        env.reset();
        assert_eq!(env.world().steps(), 0);
    }
}

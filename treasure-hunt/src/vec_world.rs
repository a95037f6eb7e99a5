//! Many worlds stepped together: the batch interface PPO rolls out with.

use std::vec::Vec;

use crate::config::{Action, ConfigError, WorldConfig, WorldError};
use crate::world::{StepInfo, World};

/// `n` independent copies of one world, seeded `seed, seed + 1, ...`. Each
/// copy starts its next episode by itself when one ends.
#[derive(Clone, Debug)]
pub struct VecWorld {
    worlds: Vec<World>,
    threads: usize,
}

impl VecWorld {
    /// `n >= 1` copies of `cfg`, stepped on `threads >= 1` threads.
    pub fn new(cfg: WorldConfig, n: usize, seed: u64, threads: usize) -> Result<Self, WorldError> {
        if n == 0 || threads == 0 {
            return Err(WorldError::InvalidConfig(ConfigError::Batch {
                worlds: n,
                threads,
            }));
        }
        let worlds = (0..n as u64)
            .map(|i| World::new(cfg, seed.wrapping_add(i)))
            .collect::<Result<_, _>>()?;
        Ok(Self { worlds, threads })
    }

    /// Spread the copies' episode ends over time: copy `i` is set
    /// `i * episode_steps / len()` steps into its first episode, so the
    /// copies' episodes end one after another instead of on the same step
    /// (the first episode of each copy is shorter, none is longer).
    pub fn stagger(&mut self) -> Result<(), WorldError> {
        let n = self.worlds.len() as u64;
        for (i, w) in self.worlds.iter_mut().enumerate() {
            let len = u64::from(w.config().episode_steps);
            w.set_steps((i as u64 * len / n) as u32)?;
        }
        Ok(())
    }

    /// Number of copies.
    pub fn len(&self) -> usize {
        self.worlds.len()
    }

    /// Always false: a `VecWorld` has at least one copy.
    pub fn is_empty(&self) -> bool {
        self.worlds.is_empty()
    }

    /// Pixels per observation.
    pub fn obs_len(&self) -> usize {
        self.worlds.first().map_or(0, |w| w.config().obs_len())
    }

    /// The copies, for inspection.
    pub fn worlds(&self) -> &[World] {
        &self.worlds
    }

    /// Render every copy's current frame into `obs` (`len() * obs_len()`).
    pub fn observe(&self, obs: &mut [f32]) -> Result<(), WorldError> {
        let len = self.obs_len();
        self.check(obs.len(), len * self.len(), "observation batch")?;
        for (w, o) in self.worlds.iter().zip(obs.chunks_exact_mut(len)) {
            w.render_into(o)?;
        }
        Ok(())
    }

    /// Step copy `i` with action index `actions[i]`, write the next frames
    /// into `obs` and each step's outcome into `info`. All action indices are
    /// checked before any copy moves.
    pub fn step(
        &mut self,
        actions: &[usize],
        obs: &mut [f32],
        info: &mut [StepInfo],
    ) -> Result<(), WorldError> {
        let (n, len) = (self.len(), self.obs_len());
        self.check(actions.len(), n, "action batch")?;
        self.check(obs.len(), n * len, "observation batch")?;
        self.check(info.len(), n, "step-info batch")?;
        let actions: Vec<Action> = actions
            .iter()
            .map(|&a| Action::from_index(a))
            .collect::<Result<_, _>>()?;
        let per = n.div_ceil(self.threads.min(n));
        let run =
            |worlds: &mut [World], acts: &[Action], obs: &mut [f32], info: &mut [StepInfo]| {
                for (((w, &a), o), s) in worlds
                    .iter_mut()
                    .zip(acts)
                    .zip(obs.chunks_exact_mut(len))
                    .zip(info.iter_mut())
                {
                    *s = w.step(a);
                    w.render_into(o)?;
                }
                Ok::<(), WorldError>(())
            };
        if self.threads <= 1 || n == 1 {
            return run(&mut self.worlds, &actions, obs, info);
        }
        std::thread::scope(|scope| {
            let handles: Vec<_> = self
                .worlds
                .chunks_mut(per)
                .zip(actions.chunks(per))
                .zip(obs.chunks_mut(per * len))
                .zip(info.chunks_mut(per))
                .map(|(((w, a), o), s)| scope.spawn(move || run(w, a, o, s)))
                .collect();
            handles
                .into_iter()
                .try_for_each(|h| h.join().unwrap_or(Err(WorldError::ThreadPanicked)))
        })
    }

    fn check(&self, found: usize, expected: usize, what: &'static str) -> Result<(), WorldError> {
        if found == expected {
            Ok(())
        } else {
            Err(WorldError::WrongLength {
                what,
                expected,
                found,
            })
        }
    }
}

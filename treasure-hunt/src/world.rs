//! One copy of the world: rules, episode bookkeeping and rendering.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::config::{Action, Layout, MAX_GRID, Onset, WorldConfig, WorldError};
use crate::render;

/// Words of the visited bit set: one bit per cell of the largest board.
const VISITED_WORDS: usize = (MAX_GRID * MAX_GRID) as usize / 64;

/// Statistics of a finished episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeStats {
    /// Items taken (the extrinsic return).
    pub ret: f32,
    /// Steps taken.
    pub length: u32,
    /// Share of the board's cells the agent visited, in [0, 1].
    pub coverage: f32,
    /// Share of the episode's frames that carried the distraction.
    pub distracted_share: f32,
}

/// What one step produced.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct StepInfo {
    /// Extrinsic reward: 1 if the item was taken, else 0.
    pub reward: f32,
    /// The episode hit its step limit; the observation returned with this
    /// step is already the first one of the next episode.
    pub done: bool,
    /// The observation returned with this step carries the distraction.
    pub distracted: bool,
    /// The finished episode's statistics when `done`.
    pub episode: Option<EpisodeStats>,
    /// The agent's cell in the observation returned with this step.
    pub agent: [u32; 2],
    /// Whether that observation shows the item.
    pub item_visible: bool,
}

/// One Treasure Hunt board. Construction validates the configuration, so
/// stepping cannot fail on a built world. It holds no frame: a frame is
/// rendered on request from the state and a per-frame noise seed, so a
/// world is a few hundred bytes of fixed-size state and needs no allocator.
#[derive(Clone, Debug)]
pub struct World {
    cfg: WorldConfig,
    rng: StdRng,
    agent: [u32; 2],
    item: [u32; 2],
    /// Consecutive steps without changing cell.
    still: u32,
    /// Steps into the current episode.
    t: u32,
    visited: [u64; VISITED_WORDS],
    ret: f32,
    distracted_frames: u32,
    /// Whether the current frame carries the distraction.
    distracted: bool,
    /// Seed of the current frame's distraction boxes, drawn from `rng` at
    /// each distracted frame.
    noise_seed: u64,
}

impl World {
    /// A world for `cfg`, reproducible from `seed`, at the start of an
    /// episode (agent and item on random distinct cells).
    pub fn new(cfg: WorldConfig, seed: u64) -> Result<Self, WorldError> {
        cfg.validate()?;
        let mut w = Self {
            cfg,
            rng: StdRng::seed_from_u64(seed),
            agent: [0, 0],
            item: [0, 0],
            still: 0,
            t: 0,
            visited: [0; VISITED_WORDS],
            ret: 0.0,
            distracted_frames: 0,
            distracted: false,
            noise_seed: 0,
        };
        w.reset();
        Ok(w)
    }

    /// Start a new episode: agent and item on random distinct cells.
    pub fn reset(&mut self) {
        let g = self.cfg.grid;
        self.agent = [self.rng.random_range(0..g), self.rng.random_range(0..g)];
        while self.cfg.is_wall(self.agent) {
            self.agent = [self.rng.random_range(0..g), self.rng.random_range(0..g)];
        }
        self.item = self.free_cell();
        self.still = 0;
        self.t = 0;
        self.visited = [0; VISITED_WORDS];
        self.mark_visited();
        self.ret = 0.0;
        self.distracted_frames = 0;
        self.distracted = self.onset_holds();
        self.render();
    }

    /// Put the agent and the item on given cells (scripted scenarios and
    /// tests). The visited set restarts at the placed agent; the step counter
    /// and the stillness count are left alone.
    pub fn place(&mut self, agent: [u32; 2], item: [u32; 2]) -> Result<(), WorldError> {
        let grid = self.cfg.grid;
        for [row, col] in [agent, item] {
            if row >= grid || col >= grid {
                return Err(WorldError::OffBoard { row, col, grid });
            }
        }
        self.agent = agent;
        self.item = item;
        self.visited = [0; VISITED_WORDS];
        self.mark_visited();
        self.distracted = self.onset_holds();
        self.render();
        Ok(())
    }

    /// The configuration.
    pub fn config(&self) -> &WorldConfig {
        &self.cfg
    }

    /// The agent's cell `[row, col]`.
    pub fn agent(&self) -> [u32; 2] {
        self.agent
    }

    /// The item's cell `[row, col]`.
    pub fn item(&self) -> [u32; 2] {
        self.item
    }

    /// Steps taken in the current episode.
    pub fn steps(&self) -> u32 {
        self.t
    }

    /// Set the steps taken in the current episode to `t` (below the
    /// episode length), e.g. to spread the episode ends of parallel worlds
    /// over time; nothing else changes.
    pub fn set_steps(&mut self, t: u32) -> Result<(), WorldError> {
        if t >= self.cfg.episode_steps {
            return Err(WorldError::StepsBeyondEpisode {
                steps: t,
                episode: self.cfg.episode_steps,
            });
        }
        self.t = t;
        Ok(())
    }

    /// Whether the current frame carries the distraction.
    pub fn is_distracted(&self) -> bool {
        self.distracted
    }

    /// Whether the item is drawn on the current frame.
    pub fn item_visible(&self) -> bool {
        let [dr, dc] = [0, 1].map(|i| self.agent[i] as f32 - self.item[i] as f32);
        dr * dr + dc * dc <= self.cfg.visibility * self.cfg.visibility
    }

    /// Share of the board's free cells visited so far in this episode.
    pub fn coverage(&self) -> f32 {
        let seen: u32 = self.visited.iter().map(|w| w.count_ones()).sum();
        seen as f32 / self.cfg.free_cells() as f32
    }

    /// Take one step. At the step limit the episode's statistics are
    /// returned and a new episode starts.
    pub fn step(&mut self, action: Action) -> StepInfo {
        let g = i64::from(self.cfg.grid);
        let [dr, dc] = action.delta();
        let to = [
            (i64::from(self.agent[0]) + dr).clamp(0, g - 1) as u32,
            (i64::from(self.agent[1]) + dc).clamp(0, g - 1) as u32,
        ];
        if to == self.agent || self.cfg.is_wall(to) {
            self.still = self.still.saturating_add(1);
        } else {
            self.still = 0;
            self.agent = to;
        }
        self.mark_visited();
        let mut reward = 0.0;
        if self.agent == self.item {
            reward = 1.0;
            self.item = self.free_cell();
        }
        self.ret += reward;
        self.t += 1;
        self.distracted = self.onset_holds();
        self.distracted_frames += u32::from(self.distracted);
        if self.t < self.cfg.episode_steps {
            self.render();
            return StepInfo {
                reward,
                done: false,
                distracted: self.distracted,
                episode: None,
                agent: self.agent,
                item_visible: self.item_visible(),
            };
        }
        let stats = EpisodeStats {
            ret: self.ret,
            length: self.t,
            coverage: self.coverage(),
            distracted_share: self.distracted_frames as f32 / self.t as f32,
        };
        self.reset();
        StepInfo {
            reward,
            done: true,
            distracted: self.distracted,
            episode: Some(stats),
            agent: self.agent,
            item_visible: self.item_visible(),
        }
    }

    /// The current frame as a new vector (see [`World::render_into`]).
    #[cfg(feature = "std")]
    pub fn frame(&self) -> std::vec::Vec<f32> {
        let mut out = std::vec![0.0; self.cfg.obs_len()];
        // `out` has the frame's length, so rendering cannot fail.
        let _ = self.render_into(&mut out);
        out
    }

    /// Render the current frame into `out` (`config().obs_len()` values in
    /// [0, 1], row-major). Rendering is pure: the same state gives the same
    /// pixels, and a distracted frame carries boxes drawn afresh at each step.
    pub fn render_into(&self, out: &mut [f32]) -> Result<(), WorldError> {
        let expected = self.cfg.obs_len();
        if out.len() != expected {
            return Err(WorldError::WrongLength {
                what: "observation buffer",
                expected,
                found: out.len(),
            });
        }
        let item = self.item_visible().then_some(self.item);
        render::board(out, &self.cfg, self.agent, item);
        if self.distracted {
            render::boxes(out, self.cfg.image_side(), &self.cfg.boxes, self.noise_seed);
        }
        Ok(())
    }

    /// Mark in `out` (`config().obs_len()` values, row-major) the pixels the
    /// distraction covers on the current frame: all `false` on a clean frame.
    /// What an attribution map is measured against (how much of a policy's
    /// attention falls on the boxes).
    pub fn distraction_mask(&self, out: &mut [bool]) -> Result<(), WorldError> {
        let expected = self.cfg.obs_len();
        if out.len() != expected {
            return Err(WorldError::WrongLength {
                what: "mask buffer",
                expected,
                found: out.len(),
            });
        }
        out.fill(false);
        if self.distracted {
            render::box_mask(out, self.cfg.image_side(), &self.cfg.boxes, self.noise_seed);
        }
        Ok(())
    }

    /// Draw the next frame's noise seed (only distracted frames use one, so
    /// a clean run consumes the generator as before).
    fn render(&mut self) {
        if self.distracted {
            self.noise_seed = self.rng.random();
        }
    }

    fn mark_visited(&mut self) {
        let i = self.agent[0] as usize * self.cfg.grid as usize + self.agent[1] as usize;
        if let Some(w) = self.visited.get_mut(i / 64) {
            *w |= 1 << (i % 64);
        }
    }

    /// A uniformly random free cell other than the agent's, at least
    /// `item_min_distance` from it where there is one.
    fn free_cell(&mut self) -> [u32; 2] {
        if self.cfg.layout == Layout::Open && self.cfg.item_min_distance == 0 {
            return self.any_other_cell();
        }
        let g = self.cfg.grid;
        let [ar, ac] = self.agent;
        let eligible = |cell: [u32; 2], far: bool| {
            let d = cell[0].abs_diff(ar) + cell[1].abs_diff(ac);
            cell != [ar, ac] && !self.cfg.is_wall(cell) && (!far || d >= self.cfg.item_min_distance)
        };
        let cells = || (0..g).flat_map(move |r| (0..g).map(move |c| [r, c]));
        let far = cells().any(|c| eligible(c, true));
        let count = cells().filter(|&c| eligible(c, far)).count();
        if count == 0 {
            return self.any_other_cell();
        }
        let k = self.rng.random_range(0..count);
        cells()
            .filter(|&c| eligible(c, far))
            .nth(k)
            .unwrap_or(self.agent)
    }

    /// A uniformly random cell other than the agent's, walls ignored (the
    /// open board's rule).
    fn any_other_cell(&mut self) -> [u32; 2] {
        let g = self.cfg.grid;
        let n = g * g;
        let agent = self.agent[0] * g + self.agent[1];
        let mut k = self.rng.random_range(0..n - 1);
        if k >= agent {
            k += 1;
        }
        [k / g, k % g]
    }

    fn onset_holds(&mut self) -> bool {
        match self.cfg.onset {
            Onset::None => false,
            Onset::Movement { still_steps } => self.still >= still_steps,
            Onset::Location { radius } => {
                let far = self.cfg.grid - 1;
                let near = |v: u32| v <= radius || far - v <= radius;
                near(self.agent[0]) && near(self.agent[1])
            }
            Onset::Bernoulli { p } => self.rng.random::<f32>() < p,
        }
    }
}

//! Reference agents that need no training, to place a learnt agent between
//! a floor and a ceiling on one world: a uniformly random agent (what PPO
//! does before it has learnt anything: its policy starts near uniform) and a
//! scripted explorer (what a good explorer could do).
//!
//! The explorer knows the layout (the walls), remembers the cells it has
//! stood on in the current episode, walks to the item while it is drawn, and
//! otherwise walks a shortest path to the nearest cell it has not yet stood
//! on; once it has stood on every free cell it starts a new sweep. It sees
//! no more of the item than a learnt agent does (only while it is drawn).

use rand::{Rng, SeedableRng, rngs::StdRng};

use crate::{Action, World, WorldConfig, WorldError};

/// Which reference agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReferenceAgent {
    /// Each of the five actions with probability 1/5.
    Random,
    /// The scripted explorer of the module documentation.
    Explorer,
}

impl ReferenceAgent {
    /// Both, floor first.
    pub const ALL: [ReferenceAgent; 2] = [ReferenceAgent::Random, ReferenceAgent::Explorer];

    /// A short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            ReferenceAgent::Random => "random agent",
            ReferenceAgent::Explorer => "scripted explorer",
        }
    }
}

/// The scripted explorer's memory: the cells stood on this episode.
#[derive(Debug, Clone)]
pub struct Explorer {
    grid: u32,
    visited: Vec<bool>,
    /// Breadth-first search scratch: the predecessor of each reached cell.
    parent: Vec<u32>,
    queue: std::collections::VecDeque<u32>,
}

/// Marks an unreached cell in [`Explorer::parent`].
const UNREACHED: u32 = u32::MAX;

impl Explorer {
    /// An explorer for boards of `cfg` with nothing visited.
    pub fn new(cfg: &WorldConfig) -> Self {
        let cells = cfg.cells();
        Self {
            grid: cfg.grid,
            visited: vec![false; cells],
            parent: vec![UNREACHED; cells],
            queue: std::collections::VecDeque::with_capacity(cells),
        }
    }

    /// Forget the visited cells (at the start of an episode).
    pub fn reset(&mut self) {
        self.visited.fill(false);
    }

    fn index(&self, [r, c]: [u32; 2]) -> usize {
        (r * self.grid + c) as usize
    }

    /// The next action on `world`.
    pub fn act(&mut self, world: &World) -> Action {
        if world.steps() == 0 {
            self.reset();
        }
        let here = world.agent();
        let i = self.index(here);
        self.visited[i] = true;
        let item = world.item();
        let visible = world.item_visible();
        let goal = |e: &Self, cell: [u32; 2]| {
            if visible {
                cell == item
            } else {
                !e.visited[e.index(cell)]
            }
        };
        if let Some(a) = self.first_step(world.config(), here, goal) {
            return a;
        }
        // Every reachable cell stood on: start a new sweep.
        self.reset();
        self.visited[i] = true;
        self.first_step(world.config(), here, goal)
            .unwrap_or(Action::Stay)
    }

    /// The first move of a shortest path from `from` to the nearest cell
    /// where `goal` holds (`None` when no reachable cell other than `from`
    /// satisfies it).
    fn first_step(
        &mut self,
        cfg: &WorldConfig,
        from: [u32; 2],
        goal: impl Fn(&Self, [u32; 2]) -> bool,
    ) -> Option<Action> {
        let g = self.grid;
        self.parent.fill(UNREACHED);
        self.queue.clear();
        let start = self.index(from);
        self.parent[start] = start as u32;
        self.queue.push_back(start as u32);
        while let Some(cur) = self.queue.pop_front() {
            let cell = [cur / g, cur % g];
            if cur as usize != start && goal(self, cell) {
                // Walk back to the cell next to the start.
                let mut step = cur;
                while self.parent[step as usize] as usize != start {
                    step = self.parent[step as usize];
                }
                let to = [step / g, step % g];
                return Action::ALL.into_iter().find(|a| {
                    let [dr, dc] = a.delta();
                    i64::from(from[0]) + dr == i64::from(to[0])
                        && i64::from(from[1]) + dc == i64::from(to[1])
                });
            }
            for a in Action::ALL {
                let [dr, dc] = a.delta();
                let (r, c) = (i64::from(cell[0]) + dr, i64::from(cell[1]) + dc);
                if (dr, dc) == (0, 0) || r < 0 || c < 0 || r >= i64::from(g) || c >= i64::from(g) {
                    continue;
                }
                let next = [r as u32, c as u32];
                let n = self.index(next);
                if self.parent[n] == UNREACHED && !cfg.is_wall(next) {
                    self.parent[n] = cur;
                    self.queue.push_back(n as u32);
                }
            }
        }
        None
    }
}

/// What a reference agent achieved over whole episodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceStats {
    /// The agent.
    pub agent: ReferenceAgent,
    /// Episodes played.
    pub episodes: u32,
    /// Mean episode return (items taken per episode).
    pub mean_return: f32,
    /// Items per 1,000 steps.
    pub items_per_1k: f32,
    /// Mean share of the free cells visited per episode.
    pub coverage: f32,
}

/// Play `episodes` whole episodes of `agent` on a world of `cfg` seeded by
/// `seed`.
pub fn evaluate(
    cfg: &WorldConfig,
    agent: ReferenceAgent,
    episodes: u32,
    seed: u64,
) -> Result<ReferenceStats, WorldError> {
    let mut world = World::new(*cfg, seed)?;
    let mut rng = StdRng::seed_from_u64(seed ^ 0x5EF0_0001);
    let mut explorer = Explorer::new(cfg);
    let (mut ret, mut coverage, mut steps, mut done) = (0.0f64, 0.0f64, 0u64, 0u32);
    while done < episodes {
        let action = match agent {
            ReferenceAgent::Random => Action::ALL[rng.random_range(0..Action::ALL.len())],
            ReferenceAgent::Explorer => explorer.act(&world),
        };
        let info = world.step(action);
        steps += 1;
        if let Some(ep) = info.episode {
            ret += f64::from(ep.ret);
            coverage += f64::from(ep.coverage);
            done += 1;
        }
    }
    let n = f64::from(episodes.max(1));
    Ok(ReferenceStats {
        agent,
        episodes,
        mean_return: (ret / n) as f32,
        items_per_1k: (1000.0 * ret / steps.max(1) as f64) as f32,
        coverage: (coverage / n) as f32,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Layout;

    fn rooms() -> WorldConfig {
        WorldConfig {
            grid: 12,
            cell_px: 2,
            episode_steps: 1000,
            layout: Layout::FourRooms,
            item_min_distance: 8,
            ..WorldConfig::default()
        }
    }

    #[test]
    fn the_explorer_covers_the_board_and_beats_the_random_agent() {
        let cfg = rooms();
        let random = evaluate(&cfg, ReferenceAgent::Random, 20, 3).unwrap();
        let explorer = evaluate(&cfg, ReferenceAgent::Explorer, 20, 3).unwrap();
        assert!(explorer.coverage > 0.99, "{explorer:?}");
        assert!(random.coverage < 0.8, "{random:?}");
        assert!(
            explorer.items_per_1k > 2.0 * random.items_per_1k,
            "{explorer:?} vs {random:?}"
        );
        assert_eq!(random.episodes, 20);
    }

    #[test]
    fn the_explorer_walks_to_a_visible_item_and_never_into_a_wall() {
        let cfg = rooms();
        let mut world = World::new(cfg, 1).unwrap();
        world.place([1, 1], [1, 3]).unwrap();
        let mut e = Explorer::new(&cfg);
        assert_eq!(e.act(&world), Action::Right);
        let mut before = world.agent();
        for _ in 0..3000 {
            let a = e.act(&world);
            world.step(a);
            let after = world.agent();
            // a chosen move always changes cell (no walking into walls)
            assert_ne!(before, after, "{a:?} at {before:?}");
            before = after;
        }
    }

    #[test]
    fn an_open_board_is_swept_in_about_one_step_per_cell() {
        let cfg = WorldConfig {
            grid: 6,
            episode_steps: 36,
            visibility: 0.0,
            ..WorldConfig::default()
        };
        let s = evaluate(&cfg, ReferenceAgent::Explorer, 5, 0).unwrap();
        // 35 moves visit at most 36 cells; a sweep with BFS to the nearest
        // unvisited cell on an open board misses at most a few
        assert!(s.coverage > 0.85, "{s:?}");
    }
}

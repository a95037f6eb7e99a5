//! Whether a bonus carries novelty at all, not only whether it ignores the
//! distraction: a bonus that is flat everywhere is blind to the boxes too.
//! Two readings, beside the rollout's own splits (distracted vs clean,
//! item shown vs not, in [`super::metrics`]):
//!
//! - [`ProbeFrames`]: a fixed set of transitions from a random walk on a
//!   world of its own, scored after every update without changing the
//!   model ([`Exploration::score`]): a novelty bonus falls on them as the
//!   states they show become familiar.
//! - [`CellBonus`]: how often the agent has stood on each cell, and the mean
//!   bonus of the frames showing it there over the last tenth of the run;
//!   their Spearman correlation over the visited cells is negative for a
//!   count-like bonus.

use rand::{Rng, SeedableRng, rngs::StdRng};
use treasure_hunt::{Action, StepInfo, VecWorld, WorldConfig};

use crate::error::TrainError;
use crate::obs_stats::ObsStats;
use crate::rl::exploration::{Batch, Exploration};
use crate::stats::{mean_f32, spearman};

/// Transitions in the probe set.
pub const PROBE_TRANSITIONS: usize = 256;

/// A fixed set of transitions `(x_t, a_t, x_{t+1})` of one random walk.
pub struct ProbeFrames {
    obs: Vec<f32>,
    next: Vec<f32>,
    actions: Vec<usize>,
    side: usize,
}

impl ProbeFrames {
    /// [`PROBE_TRANSITIONS`] steps of a uniformly random agent on a world of
    /// `world`'s settings seeded apart from the training and warm-up worlds.
    pub fn new(world: WorldConfig, seed: u64) -> Result<Self, TrainError> {
        let mut env = VecWorld::new(world, 1, seed.wrapping_mul(31_337) ^ 0x9B0B, 1)?;
        let mut rng = StdRng::seed_from_u64(seed ^ 0x9B0B_0001);
        let len = world.obs_len();
        let mut frame = vec![0.0; len];
        env.observe(&mut frame)?;
        let (mut obs, mut next) = (Vec::new(), Vec::new());
        let mut actions = Vec::with_capacity(PROBE_TRANSITIONS);
        let mut info = [StepInfo::default()];
        for _ in 0..PROBE_TRANSITIONS {
            let a = rng.random_range(0..Action::COUNT);
            obs.extend_from_slice(&frame);
            env.step(&[a], &mut frame, &mut info)?;
            next.extend_from_slice(&frame);
            actions.push(a);
        }
        Ok(Self {
            obs,
            next,
            actions,
            side: world.image_side(),
        })
    }

    /// The mean bonus of the probe transitions under `explorer` as it stands,
    /// with the frames normalised by `stats` (as the rollout's are).
    pub fn mean_bonus(
        &self,
        explorer: &dyn Exploration,
        stats: &ObsStats,
        clip: f32,
    ) -> Result<f32, TrainError> {
        let normalised = explorer.uses_normalised();
        let (obs_norm, next_norm) = if normalised {
            (
                stats.normalise(&self.obs, clip),
                stats.normalise(&self.next, clip),
            )
        } else {
            (Vec::new(), Vec::new())
        };
        let zeros = vec![0.0; self.actions.len()];
        let batch = Batch {
            obs: &self.obs,
            next_obs: &self.next,
            obs_norm: &obs_norm,
            next_norm: &next_norm,
            actions: &self.actions,
            ext_returns: &zeros,
            side: self.side,
        };
        Ok(mean_f32(&explorer.score(&batch)?))
    }
}

/// Visits per cell over the run, and the bonus per cell late in it.
pub struct CellBonus {
    grid: usize,
    visits: Vec<u64>,
    late_sum: Vec<f64>,
    late_n: Vec<u64>,
}

impl CellBonus {
    /// Empty counts for a `grid x grid` board.
    pub fn new(grid: usize) -> Self {
        let n = grid * grid;
        Self {
            grid,
            visits: vec![0; n],
            late_sum: vec![0.0; n],
            late_n: vec![0; n],
        }
    }

    /// Count the agent cells of one rollout's frames `x_{t+1}` (`cells`),
    /// and when `late`, add their raw bonuses `bonus` to the late means.
    pub fn record(&mut self, cells: &[[u32; 2]], bonus: &[f32], late: bool) {
        for (&[r, c], &b) in cells.iter().zip(bonus) {
            let i = r as usize * self.grid + c as usize;
            if let Some(v) = self.visits.get_mut(i) {
                *v += 1;
                if late && b.is_finite() {
                    self.late_sum[i] += f64::from(b);
                    self.late_n[i] += 1;
                }
            }
        }
    }

    /// Spearman correlation, over the cells with a late bonus, of their
    /// visits so far with their mean late bonus (NaN with fewer than three
    /// such cells or no spread).
    pub fn spearman(&self) -> f64 {
        let (mut visits, mut bonus) = (Vec::new(), Vec::new());
        for ((&v, &s), &n) in self.visits.iter().zip(&self.late_sum).zip(&self.late_n) {
            if n > 0 {
                visits.push(v as f64);
                bonus.push(s / n as f64);
            }
        }
        if visits.len() < 3 {
            return f64::NAN;
        }
        spearman(&bonus, &visits)
    }

    /// One row per cell: `(row, col, visits, mean late bonus or NaN)`.
    pub fn rows(&self) -> Vec<(usize, usize, u64, f64)> {
        (0..self.visits.len())
            .map(|i| {
                let m = if self.late_n[i] > 0 {
                    self.late_sum[i] / self.late_n[i] as f64
                } else {
                    f64::NAN
                };
                (i / self.grid, i % self.grid, self.visits[i], m)
            })
            .collect()
    }
}

/// Write `cells.csv`: one row per cell with its visits and late bonus.
pub fn write_cells(path: &std::path::Path, cells: &CellBonus) -> Result<(), TrainError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let err = |e: csv::Error| TrainError::io(path, e.into());
    w.write_record(["row", "col", "visits", "late_bonus"])
        .map_err(err)?;
    for (r, c, v, b) in cells.rows() {
        w.write_record([r.to_string(), c.to_string(), v.to_string(), b.to_string()])
            .map_err(err)?;
    }
    crate::json_file::write_csv(path, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_count_like_bonus_correlates_negatively_with_visits() {
        let mut c = CellBonus::new(2);
        // Cell k visited k + 1 times early; late bonus 1 / visits.
        let cells = [[0, 0], [0, 1], [0, 1], [1, 0], [1, 0], [1, 0]];
        c.record(&cells, &[0.0; 6], false);
        let late = [[0, 0], [0, 1], [1, 0]];
        c.record(&late, &[1.0 / 2.0, 1.0 / 3.0, 1.0 / 4.0], true);
        assert!((c.spearman() + 1.0).abs() < 1e-9, "{}", c.spearman());
        let rows = c.rows();
        assert_eq!(rows[0], (0, 0, 2, 0.5));
        assert!(rows[3].3.is_nan() && rows[3].2 == 0);
        // Fewer than three cells with a late bonus: undefined.
        let mut d = CellBonus::new(2);
        d.record(&[[0, 0]], &[1.0], true);
        assert!(d.spearman().is_nan());
    }

    #[test]
    fn the_probe_set_is_fixed_by_the_seed() {
        let w = WorldConfig::default();
        let (a, b) = (
            ProbeFrames::new(w, 3).unwrap(),
            ProbeFrames::new(w, 3).unwrap(),
        );
        assert_eq!(
            (a.obs.len(), a.actions.len()),
            (PROBE_TRANSITIONS * w.obs_len(), PROBE_TRANSITIONS)
        );
        assert_eq!((&a.obs, &a.actions), (&b.obs, &b.actions));
        assert_ne!(a.actions, ProbeFrames::new(w, 4).unwrap().actions);
    }
}

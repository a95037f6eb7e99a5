//! The Signal-to-Distraction Ratio of a novelty heat map.
//!
//! The paper's SDR formula is in its unpublished supplement. This project uses
//! the following, scale-free definition. With `N[i][j]` the mean novelty of the
//! held-out target images at retention ratio `p_t[i]` (rows) and distraction
//! probability `p_d[j]` (columns):
//!
//! - signal `S` = standard deviation over rows `i` of the row means
//!   `mean_j N[i][j]` (how much novelty follows the target's rarity);
//! - distraction `D` = mean over rows `i` of the standard deviation over
//!   columns `j` of `N[i][j]` (how much it follows the distraction instead);
//! - `SDR = S / D`. Larger is better; an ideal detector has `D = 0`. A map
//!   with no signal (`S = 0`, e.g. a constant map) has SDR 0 whatever `D` is.
//!
//! Standard deviations are population ones (divide by the count). Multiplying
//! the whole map by a positive constant leaves the SDR unchanged, so bonuses
//! on different scales (nats, squared error, inverse square-root counts)
//! compare directly. A working detector also has row means that fall as `p_t`
//! grows: [`SdrReport::row_spearman`] must be negative, and the signed SDR
//! ([`SdrReport::signed`]) is the SDR with the sign of that direction, so a
//! map whose novelty rises with `p_t` scores below zero.
//!
//! Chance is not zero: a map of pure noise has an SDR of its own. The null
//! distribution ([`null_distribution`]) is the signed SDR of the same map's
//! cells shuffled at random (rows and columns mixed), so a score reads
//! against what the same values give with no structure at all.

use rand::seq::SliceRandom;
use rand::{SeedableRng, rngs::StdRng};
use serde::Serialize;

use crate::stats::{mean_or_nan, pearson, sd_population, spearman};

/// SDR of one heat map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SdrReport {
    /// Signal `S`.
    pub signal: f64,
    /// Distraction `D`.
    pub distraction: f64,
    /// `S / D` (infinite when `D = 0 < S`, 0 when `S = 0`).
    pub sdr: f64,
    /// Spearman correlation of the row means with the rows' `p_t`.
    pub row_spearman: f64,
    /// `sdr` signed by the direction of the row means along `p_t`: positive
    /// when they fall as the target becomes common (Pearson correlation
    /// below 0), negative when they rise, 0 when flat.
    pub signed: f64,
    /// Mean of the whole map. `signal / mean` tells how much of the bonus
    /// moves with rarity at all: a map that is nearly constant can still have
    /// a large SDR, because the SDR is scale-free.
    pub mean: f64,
}

/// SDR of `grid` (rows = `p_t`, ascending as given in `p_t`; columns = `p_d`).
/// `None` if the grid is empty, ragged, has fewer than two rows or columns, or
/// holds a non-finite value.
pub fn sdr(grid: &[Vec<f64>], p_t: &[f64]) -> Option<SdrReport> {
    let cols = grid.first()?.len();
    if grid.len() < 2 || cols < 2 || p_t.len() != grid.len() {
        return None;
    }
    if grid
        .iter()
        .any(|r| r.len() != cols || r.iter().any(|x| !x.is_finite()))
    {
        return None;
    }
    let row_means: Vec<f64> = grid.iter().map(|r| mean_or_nan(r)).collect();
    let signal = sd_population(&row_means);
    let distraction = mean_or_nan(&grid.iter().map(|r| sd_population(r)).collect::<Vec<_>>());
    let sdr = if signal == 0.0 {
        0.0
    } else {
        signal / distraction
    };
    let r = pearson(&row_means, p_t);
    let direction = if r < 0.0 {
        1.0
    } else if r > 0.0 {
        -1.0
    } else {
        0.0
    };
    Some(SdrReport {
        signal,
        distraction,
        sdr,
        row_spearman: spearman(&row_means, p_t),
        signed: direction * sdr,
        mean: mean_or_nan(&row_means),
    })
}

/// Where a map's signed SDR stands among those of its shuffled cells.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NullSdr {
    /// Shuffles drawn.
    pub shuffles: usize,
    /// Median signed SDR of the shuffled maps.
    pub median: f64,
    /// Their 95th percentile: a signed SDR above it is unlikely by chance.
    pub p95: f64,
    /// `(1 + shuffles scoring at least the map's signed SDR) / (1 +
    /// shuffles)`: the one-sided permutation p-value.
    pub p_value: f64,
}

/// The null distribution of `grid`'s signed SDR: `shuffles` random
/// permutations of all its cells (seeded by `seed`), each scored like the
/// map. `None` where [`sdr`] is (or `shuffles` is 0).
pub fn null_distribution(
    grid: &[Vec<f64>],
    p_t: &[f64],
    shuffles: usize,
    seed: u64,
) -> Option<NullSdr> {
    let observed = sdr(grid, p_t)?.signed;
    if shuffles == 0 {
        return None;
    }
    let cols = grid.first()?.len();
    let mut cells: Vec<f64> = grid.iter().flatten().copied().collect();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut null = Vec::with_capacity(shuffles);
    for _ in 0..shuffles {
        cells.shuffle(&mut rng);
        let shuffled: Vec<Vec<f64>> = cells.chunks(cols).map(<[f64]>::to_vec).collect();
        null.push(sdr(&shuffled, p_t)?.signed);
    }
    let at_least = null.iter().filter(|&&v| v >= observed).count();
    null.sort_by(f64::total_cmp);
    let p95 = null[((null.len() as f64 * 0.95).ceil() as usize).clamp(1, null.len()) - 1];
    Some(NullSdr {
        shuffles,
        median: crate::stats::median(null),
        p95,
        p_value: (1 + at_least) as f64 / (1 + shuffles) as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sdr_of_a_hand_made_grid() {
        // Rows 3, 2, 1 (+- 0.1 across columns): row means 3, 2, 1 -> S =
        // sqrt(2/3); each row's column sd = 0.1 -> D = 0.1.
        let grid = vec![
            vec![3.1, 2.9, 3.0, 3.0],
            vec![2.1, 1.9, 2.0, 2.0],
            vec![1.1, 0.9, 1.0, 1.0],
        ];
        let p_t = [0.1, 0.5, 0.9];
        let r = sdr(&grid, &p_t).unwrap();
        let s = (2.0f64 / 3.0).sqrt();
        let d = (0.02f64 / 4.0).sqrt();
        assert!((r.signal - s).abs() < 1e-12, "{r:?}");
        assert!((r.distraction - d).abs() < 1e-12, "{r:?}");
        assert!((r.sdr - s / d).abs() < 1e-9);
        assert!((r.row_spearman + 1.0).abs() < 1e-12);
        assert!((r.mean - 2.0).abs() < 1e-12);
        // Scale-free.
        let scaled: Vec<Vec<f64>> = grid
            .iter()
            .map(|row| row.iter().map(|x| 7.5 * x).collect())
            .collect();
        assert!((sdr(&scaled, &p_t).unwrap().sdr - r.sdr).abs() < 1e-9);
    }

    #[test]
    fn the_sign_follows_the_direction_and_the_null_places_the_score() {
        // falling rows (novelty drops as p_t grows): positive
        let falling = vec![
            vec![3.1, 2.9, 3.0, 3.0],
            vec![2.1, 1.9, 2.0, 2.0],
            vec![1.1, 0.9, 1.0, 1.0],
        ];
        let p_t = [0.1, 0.5, 0.9];
        let r = sdr(&falling, &p_t).unwrap();
        assert!(r.signed > 0.0 && (r.signed - r.sdr).abs() < 1e-12);
        // the same map upside down rises with p_t: negative, same size
        let rising: Vec<Vec<f64>> = falling.iter().rev().cloned().collect();
        let q = sdr(&rising, &p_t).unwrap();
        assert!((q.signed + r.sdr).abs() < 1e-9, "{q:?}");
        // a strong map is far above its shuffles; a shuffled one is not
        let n = null_distribution(&falling, &p_t, 999, 7).unwrap();
        assert!(r.signed > n.p95 && n.p_value < 0.01, "{n:?}");
        let noise = vec![
            vec![1.0, 3.0, 2.0, 2.9],
            vec![2.1, 1.1, 3.1, 1.9],
            vec![3.0, 2.0, 1.1, 2.0],
        ];
        let m = null_distribution(&noise, &p_t, 999, 7).unwrap();
        assert!(m.p_value > 0.05, "{m:?}");
        // seeded: the same seed gives the same null
        assert_eq!(null_distribution(&noise, &p_t, 999, 7), Some(m));
        assert!(null_distribution(&noise, &p_t, 0, 7).is_none());
    }

    #[test]
    fn a_map_that_follows_only_the_distraction_has_no_signal() {
        let grid = vec![vec![1.0, 2.0, 3.0], vec![1.0, 2.0, 3.0]];
        let r = sdr(&grid, &[0.1, 0.9]).unwrap();
        assert_eq!(r.signal, 0.0);
        assert!(r.distraction > 0.8);
        assert_eq!(r.sdr, 0.0);
        assert!(r.row_spearman.is_nan());
    }

    #[test]
    fn a_constant_map_has_sdr_zero() {
        let r = sdr(&[vec![1.0, 1.0], vec![1.0, 1.0]], &[0.1, 0.9]).unwrap();
        assert_eq!((r.signal, r.distraction, r.sdr), (0.0, 0.0, 0.0));
    }

    #[test]
    fn bad_grids_have_no_sdr() {
        assert!(sdr(&[], &[]).is_none());
        assert!(sdr(&[vec![1.0, 2.0]], &[0.1]).is_none());
        assert!(sdr(&[vec![1.0, 2.0], vec![1.0]], &[0.1, 0.2]).is_none());
        assert!(sdr(&[vec![1.0, f64::NAN], vec![1.0, 2.0]], &[0.1, 0.2]).is_none());
        assert!(sdr(&[vec![1.0, 2.0], vec![1.0, 2.0]], &[0.1]).is_none());
    }
}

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
//! grows: [`SdrReport::row_spearman`] must be negative.

use serde::Serialize;

use crate::stats::{mean_or_nan, sd_population, spearman};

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
    Some(SdrReport {
        signal,
        distraction,
        sdr: if signal == 0.0 {
            0.0
        } else {
            signal / distraction
        },
        row_spearman: spearman(&row_means, p_t),
        mean: mean_or_nan(&row_means),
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

//! The Signal-to-Distraction Ratio of a novelty heat map, and rank statistics.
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

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn std_pop(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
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
    let row_means: Vec<f64> = grid.iter().map(|r| mean(r)).collect();
    let signal = std_pop(&row_means);
    let distraction = mean(&grid.iter().map(|r| std_pop(r)).collect::<Vec<_>>());
    Some(SdrReport {
        signal,
        distraction,
        sdr: if signal == 0.0 {
            0.0
        } else {
            signal / distraction
        },
        row_spearman: spearman(&row_means, p_t),
        mean: mean(&row_means),
    })
}

/// Ranks with ties given their average rank (1-based).
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = avg;
        }
        i = j + 1;
    }
    r
}

/// Pearson correlation; NaN if either side is constant or lengths differ.
pub fn pearson(x: &[f64], y: &[f64]) -> f64 {
    if x.len() != y.len() || x.is_empty() {
        return f64::NAN;
    }
    let (mx, my) = (mean(x), mean(y));
    let mut sxy = 0.0;
    let mut sxx = 0.0;
    let mut syy = 0.0;
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    sxy / (sxx * syy).sqrt()
}

/// Spearman rank correlation (Pearson on average ranks, so ties are handled).
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    pearson(&ranks(x), &ranks(y))
}

/// Whether `v` never increases from one element to the next.
pub fn non_increasing(v: &[f64]) -> bool {
    v.windows(2).all(|w| w[1] <= w[0])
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

    #[test]
    fn spearman_handles_ties_and_monotone_maps() {
        assert!((spearman(&[1.0, 2.0, 3.0], &[10.0, 100.0, 1000.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&[3.0, 2.0, 1.0], &[0.0, 5.0, 6.0]) + 1.0).abs() < 1e-12);
        // x = [1, 2, 2, 3] ranks [1, 2.5, 2.5, 4]; y ranks [1, 2, 3, 4]:
        // Pearson of those = 0.9486832980505138.
        let r = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0]);
        assert!((r - 0.9486832980505138).abs() < 1e-12, "{r}");
        assert!(non_increasing(&[3.0, 2.0, 2.0, 1.0]));
        assert!(!non_increasing(&[3.0, 2.0, 2.5]));
    }
}

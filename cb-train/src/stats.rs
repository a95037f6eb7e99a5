//! Summary statistics shared by the experiments, their reports and the
//! benchmarks: means, standard deviations, medians, rank correlations and
//! Welch's t-test.

/// Mean and sample standard deviation (0 for one value; NaNs skipped).
pub fn mean_sd(v: &[f32]) -> (f64, f64, usize) {
    let v: Vec<f64> = v.iter().map(|&x| f64::from(x)).collect();
    mean_sd_f64(&v)
}

/// [`mean_sd`] of f64 values.
pub fn mean_sd_f64(v: &[f64]) -> (f64, f64, usize) {
    let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let m = v.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 {
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    (m, sd, n)
}

/// Welch's unequal-variance t-test of two samples.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Welch {
    /// `mean(a) - mean(b)`.
    pub difference: f64,
    /// The t statistic.
    pub t: f64,
    /// Welch-Satterthwaite degrees of freedom.
    pub df: f64,
    /// Two-sided p-value of "the means are equal".
    pub p: f64,
}

/// Welch's t-test of `a` against `b` (non-finite values skipped); `None`
/// unless each has at least two values and they are not both constant.
pub fn welch(a: &[f32], b: &[f32]) -> Option<Welch> {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    let (ma, sa, na) = mean_sd(a);
    let (mb, sb, nb) = mean_sd(b);
    if na < 2 || nb < 2 {
        return None;
    }
    let (va, vb) = (sa * sa / na as f64, sb * sb / nb as f64);
    let se2 = va + vb;
    if se2 <= 0.0 || !se2.is_finite() {
        return None;
    }
    let t = (ma - mb) / se2.sqrt();
    let df = se2 * se2 / (va * va / (na - 1) as f64 + vb * vb / (nb - 1) as f64);
    let dist = StudentsT::new(0.0, 1.0, df).ok()?;
    Some(Welch {
        difference: ma - mb,
        t,
        df,
        p: 2.0 * dist.sf(t.abs()),
    })
}

/// Mean of `v`; `None` when it is empty.
pub fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Mean of `v`; NaN when it is empty.
pub fn mean_or_nan(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Mean of `v` summed in f32; NaN when it is empty (a metric with nothing
/// to average, e.g. no episode ended).
pub fn mean_f32(v: &[f32]) -> f32 {
    if v.is_empty() {
        f32::NAN
    } else {
        v.iter().sum::<f32>() / v.len() as f32
    }
}

/// Population standard deviation (divide by the count); NaN when empty.
pub fn sd_population(v: &[f64]) -> f64 {
    let m = mean_or_nan(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

/// Median of `v` (the mean of the middle two for an even count; NaN when
/// empty).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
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
    let (mx, my) = (mean_or_nan(x), mean_or_nan(y));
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

/// Area under the ROC curve of a score for telling `positives` from
/// `negatives`: the probability that a random positive scores above a random
/// negative, ties counting one half (the Mann-Whitney U statistic over
/// `|positives| x |negatives|`, from average ranks). 0.5 is chance; NaN when
/// either side is empty.
pub fn auroc(positives: &[f64], negatives: &[f64]) -> f64 {
    let (np, nn) = (positives.len() as f64, negatives.len() as f64);
    if positives.is_empty() || negatives.is_empty() {
        return f64::NAN;
    }
    let all: Vec<f64> = positives.iter().chain(negatives).copied().collect();
    let r = ranks(&all);
    let rank_sum: f64 = r[..positives.len()].iter().sum();
    (rank_sum - np * (np + 1.0) / 2.0) / (np * nn)
}

/// How one class's scores stand out from the other classes'.
#[derive(Debug, Clone, PartialEq)]
pub struct Separation {
    /// Mean score of each class (NaN for a class with no scores).
    pub mean_by_class: Vec<f64>,
    /// Rank of the class by mean score (1 = highest).
    pub rank: usize,
    /// [`auroc`] of its scores against all the other classes' pooled.
    pub auroc: f64,
}

/// The [`Separation`] of class `class` given every class's scores
/// (`by_class[c]` the scores of class `c`; `None` if `class` is out of range).
pub fn separation(by_class: &[Vec<f64>], class: usize) -> Option<Separation> {
    let mean_by_class: Vec<f64> = by_class.iter().map(|v| mean_or_nan(v)).collect();
    let own = *mean_by_class.get(class)?;
    let others: Vec<f64> = by_class
        .iter()
        .enumerate()
        .filter(|(c, _)| *c != class)
        .flat_map(|(_, v)| v.iter().copied())
        .collect();
    Some(Separation {
        rank: 1 + mean_by_class.iter().filter(|&&m| m > own).count(),
        auroc: auroc(&by_class[class], &others),
        mean_by_class,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welch_matches_a_hand_computed_case() {
        // means 3 and 6, variances 2.5 and 10, n = 5 each: t = -3 / sqrt(2.5),
        // df = 6.25 / (0.0625 + 1); p by numerical integration of the t
        // density (0.10753)
        let w = welch(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 4.0, 6.0, 8.0, 10.0]).unwrap();
        assert!((w.difference + 3.0).abs() < 1e-12);
        assert!((w.t + 1.897_366_596).abs() < 1e-6, "{w:?}");
        assert!((w.df - 5.882_352_941).abs() < 1e-6, "{w:?}");
        assert!((w.p - 0.107_531).abs() < 1e-4, "{w:?}");
        assert!(welch(&[1.0], &[2.0, 3.0]).is_none());
        assert!(welch(&[1.0, 1.0], &[2.0, 2.0]).is_none());
        let far = welch(&[10.0, 10.1, 9.9], &[0.0, 0.1, -0.1]).unwrap();
        assert!(far.p < 1e-4, "{far:?}");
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

    #[test]
    fn auroc_counts_pairs_and_halves_ties() {
        assert_eq!(auroc(&[3.0, 4.0], &[1.0, 2.0]), 1.0);
        assert_eq!(auroc(&[1.0, 2.0], &[3.0, 4.0]), 0.0);
        // pairs (2 vs 1) win, (2 vs 3) lose, (3 vs 3) tie, (3 vs 1) win: 2.5 / 4
        assert_eq!(auroc(&[2.0, 3.0], &[1.0, 3.0]), 0.625);
        assert_eq!(auroc(&[5.0; 3], &[5.0; 4]), 0.5);
        assert!(auroc(&[], &[1.0]).is_nan());
    }

    #[test]
    fn separation_ranks_the_class_and_pools_the_others() {
        let by_class = vec![vec![1.0, 2.0], vec![5.0, 6.0], vec![3.0]];
        let s = separation(&by_class, 1).unwrap();
        assert_eq!((s.rank, s.auroc), (1, 1.0));
        assert_eq!(s.mean_by_class, vec![1.5, 5.5, 3.0]);
        let s = separation(&by_class, 0).unwrap();
        assert_eq!((s.rank, s.auroc), (3, 0.0));
        assert!(separation(&by_class, 3).is_none());
    }

    #[test]
    fn means_medians_and_deviations_of_small_samples() {
        assert_eq!(mean(&[]), None);
        assert_eq!(mean(&[1.0, 2.0, 6.0]), Some(3.0));
        assert!(mean_or_nan(&[]).is_nan());
        assert!(mean_f32(&[]).is_nan());
        assert_eq!(mean_f32(&[1.0, 2.0]), 1.5);
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(Vec::new()).is_nan());
        assert!((sd_population(&[1.0, 3.0]) - 1.0).abs() < 1e-12);
        let (m, sd, n) = mean_sd(&[1.0, f32::NAN, 3.0]);
        assert_eq!((m, n), (2.0, 2));
        assert!((sd - 2f64.sqrt()).abs() < 1e-12);
    }
}

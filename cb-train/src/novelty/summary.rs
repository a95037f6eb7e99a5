//! What the static experiment measured, computed from its finished cells:
//! the Fig. 3 curves, the Fig. 4 heat maps and the Table 1 entries (the
//! report writes them out).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::novelty::cells::CellResult;
use crate::novelty::config::{Method, NoveltyConfig};
use crate::novelty::distraction::Distraction;
use crate::novelty::sdr::{self, SdrReport};
use crate::stats::{self, mean};

/// One Fig. 3 curve: a method's mean test bonus (over seeds) per retention
/// ratio: CB's KL (the paper's figure) or CB-sigma's variance part of it,
/// both in nats.
#[derive(Debug, Clone, Serialize)]
pub struct Fig3Curve {
    /// CB or CB-sigma.
    pub method: Method,
    /// Target class.
    pub target: u8,
    /// Retention ratios with a result.
    pub p_t: Vec<f64>,
    /// Mean KL at each, over the seeds.
    pub mean_kl: Vec<f64>,
    /// Standard deviation of the KL over the seeds at each (population;
    /// 0 with one seed).
    pub sd_kl: Vec<f64>,
    /// Seeds with a result at each.
    pub seeds: Vec<usize>,
    /// Spearman correlation of the curve with `p_t` (-1 is a perfect detector).
    pub spearman: f64,
    /// Whether the curve never rises.
    pub non_increasing: bool,
}

/// One Table 1 entry.
#[derive(Debug, Clone, Serialize)]
pub struct Table1Entry {
    /// Method.
    pub method: Method,
    /// Distraction type.
    pub distraction: Distraction,
    /// SDR of the heat map (`None` if the map is incomplete).
    pub sdr: Option<SdrReport>,
    /// Where its signed SDR stands among the map's shuffled cells.
    pub null: Option<sdr::NullSdr>,
    /// The signed SDR of each seed's own heat map, in the order of
    /// [`NoveltyConfig::seeds`]: seeds whose map lacks a cell or a target
    /// class in a cell, or whose SDR is not finite (no spread over `p_d`
    /// at all), are left out.
    /// The SDR of the seed-averaged map (`sdr`) is not their mean: averaging
    /// maps first removes training noise from both `S` and `D`.
    pub per_seed: Vec<SeedSdr>,
    /// The paper's SDR for this cell, where it reports one.
    pub paper: Option<f64>,
}

/// One seed's SDR of a Table 1 heat map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SeedSdr {
    /// The seed.
    pub seed: u64,
    /// Its heat map's signed SDR.
    pub signed: f64,
}

impl Table1Entry {
    /// Mean and sample standard deviation (divided by `n - 1`; 0 for one
    /// seed) of the per-seed signed SDRs, or `None` without a seed.
    pub fn seed_mean_sd(&self) -> Option<(f64, f64)> {
        let v: Vec<f64> = self.per_seed.iter().map(|s| s.signed).collect();
        let (m, sd, n) = stats::mean_sd_f64(&v);
        (n > 0).then_some((m, sd))
    }
}

/// What a run measured, as written to `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Data set label.
    pub dataset: String,
    /// Units in the experiment.
    pub cells_total: usize,
    /// Units with a result on disk.
    pub cells_done: usize,
    /// Units computed by this invocation.
    pub cells_run_now: usize,
    /// Wall time of this invocation's computing, seconds.
    pub run_seconds: f64,
    /// Sum of the per-unit wall times of all finished units, seconds.
    pub compute_seconds: f64,
    /// Wall time of all computing invocations logged in `runs.csv`, seconds.
    pub logged_wall_seconds: f64,
    /// Fig. 3 curves.
    pub fig3: Vec<Fig3Curve>,
    /// Table 1.
    pub table1: Vec<Table1Entry>,
    /// Never-seen classes: AUROC per method over the held-out classes.
    pub heldout: Vec<crate::novelty::heldout::HeldoutSummary>,
}

/// The paper's Table 1 (SDR; box, noise, object).
pub fn paper_sdr(dataset: &str, method: Method, d: Distraction) -> Option<f64> {
    let row: [f64; 3] = match (dataset, method) {
        ("mnist", Method::Cb) => [2.57, 1.76, 2.82],
        ("mnist", Method::CbNoKl) => [1.11, 0.85, 0.80],
        ("mnist", Method::Rnd) => [2.29, 0.57, 2.18],
        ("mnist", Method::SimHash) => [0.06, 0.06, 0.05],
        ("fashion-mnist", Method::Cb) => [4.97, 1.78, 3.09],
        ("fashion-mnist", Method::CbNoKl) => [0.39, 0.26, 0.24],
        ("fashion-mnist", Method::Rnd) => [1.44, 0.53, 1.70],
        ("fashion-mnist", Method::SimHash) => [0.22, 0.07, 0.22],
        _ => return None,
    };
    Some(match d {
        Distraction::RandomBox => row[0],
        Distraction::PixelNoise => row[1],
        Distraction::Object => row[2],
    })
}

/// The Fig. 4 heat map of `method` under `d`: rows `p_t`, columns `p_d`, each
/// cell the mean over seeds and targets; `None` where no result exists.
pub fn heat_map(
    cfg: &NoveltyConfig,
    results: &BTreeMap<String, CellResult>,
    method: Method,
    d: Distraction,
) -> Vec<Vec<Option<f64>>> {
    heat_map_of(cfg, results, method, d, None)
}

/// [`heat_map`] over the cells of one seed only (`Some(seed)`), where a cell
/// must have every target class of Fig. 4 to count, or of all seeds.
fn heat_map_of(
    cfg: &NoveltyConfig,
    results: &BTreeMap<String, CellResult>,
    method: Method,
    d: Distraction,
    seed: Option<u64>,
) -> Vec<Vec<Option<f64>>> {
    let mut acc: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    for r in results.values() {
        if r.unit.distraction != Some(d) || seed.is_some_and(|s| s != r.unit.seed) {
            continue;
        }
        let i = cfg.p_t.iter().position(|&p| p == r.unit.p_t);
        let j = cfg.p_d.iter().position(|&p| p == r.unit.p_d);
        if let (Some(i), Some(j), Some(s)) = (i, j, r.score(method)) {
            acc.entry((i, j)).or_default().push(s);
        }
    }
    let whole = |v: &&Vec<f64>| seed.is_none() || v.len() == cfg.fig4_targets.len();
    (0..cfg.p_t.len())
        .map(|i| {
            (0..cfg.p_d.len())
                .map(|j| acc.get(&(i, j)).filter(whole).and_then(|v| mean(v)))
                .collect()
        })
        .collect()
}

/// The heat map with every cell present, or `None`.
pub fn complete(map: &[Vec<Option<f64>>]) -> Option<Vec<Vec<f64>>> {
    map.iter().map(|r| r.iter().copied().collect()).collect()
}

/// The Fig. 3 curve of each Fig. 3 target class, for each method of
/// [`NoveltyConfig::fig3_methods`] (CB first).
pub fn fig3_curves(cfg: &NoveltyConfig, results: &BTreeMap<String, CellResult>) -> Vec<Fig3Curve> {
    cfg.fig3_methods()
        .into_iter()
        .flat_map(|method| {
            cfg.fig3_targets
                .iter()
                .map(move |&target| fig3_curve(cfg, results, method, target))
        })
        .collect()
}

fn fig3_curve(
    cfg: &NoveltyConfig,
    results: &BTreeMap<String, CellResult>,
    method: Method,
    target: u8,
) -> Fig3Curve {
    let mut p_t = Vec::new();
    let mut mean_kl = Vec::new();
    let mut sd_kl = Vec::new();
    let mut seeds = Vec::new();
    for &p in &cfg.fig3_p_t {
        let v: Vec<f64> = results
            .values()
            .filter(|r| r.unit.distraction.is_none() && r.unit.target == target)
            .filter(|r| r.unit.p_t == p)
            .filter_map(|r| r.score(method))
            .collect();
        if let Some(m) = mean(&v) {
            p_t.push(p);
            mean_kl.push(m);
            sd_kl.push(stats::sd_population(&v));
            seeds.push(v.len());
        }
    }
    Fig3Curve {
        method,
        target,
        spearman: stats::spearman(&mean_kl, &p_t),
        non_increasing: stats::non_increasing(&mean_kl),
        p_t,
        mean_kl,
        sd_kl,
        seeds,
    }
}

/// Shuffles of each heat map's cells in its null distribution.
pub const NULL_SHUFFLES: usize = 1000;

/// Seed of those shuffles (the same for every map, so reruns agree).
const NULL_SEED: u64 = 0x5D12_0001;

/// The Table 1 entry of `method` under `d` (its SDR where the heat map is
/// complete).
pub fn table1_entry(
    cfg: &NoveltyConfig,
    results: &BTreeMap<String, CellResult>,
    method: Method,
    d: Distraction,
) -> Table1Entry {
    let full = complete(&heat_map(cfg, results, method, d));
    let per_seed = cfg
        .seeds
        .iter()
        .filter_map(|&seed| {
            let map = complete(&heat_map_of(cfg, results, method, d, Some(seed)))?;
            let r = sdr::sdr(&map, &cfg.p_t).filter(|r| r.signed.is_finite())?;
            Some(SeedSdr {
                seed,
                signed: r.signed,
            })
        })
        .collect();
    Table1Entry {
        per_seed,
        method,
        distraction: d,
        sdr: full.as_ref().and_then(|g| sdr::sdr(g, &cfg.p_t)),
        null: full
            .as_ref()
            .and_then(|g| sdr::null_distribution(g, &cfg.p_t, NULL_SHUFFLES, NULL_SEED)),
        paper: paper_sdr(&cfg.dataset, method, d),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::novelty::cells::MethodScore;
    use crate::novelty::config::Unit;

    /// Cells of one method under Random Box whose score is `f(seed, i, j)`.
    fn results(
        cfg: &NoveltyConfig,
        f: impl Fn(u64, usize, usize) -> f64,
    ) -> BTreeMap<String, CellResult> {
        let mut out = BTreeMap::new();
        for &seed in &cfg.seeds {
            for (i, &p_t) in cfg.p_t.iter().enumerate() {
                for (j, &p_d) in cfg.p_d.iter().enumerate() {
                    let unit = Unit {
                        distraction: Some(Distraction::RandomBox),
                        target: 7,
                        p_t,
                        p_d,
                        seed,
                    };
                    let r = CellResult {
                        unit,
                        train_images: 0,
                        target_train_images: 0,
                        distracted_train_images: 0,
                        test_images: 0,
                        scores: vec![MethodScore {
                            method: Method::Cb,
                            mean: f(seed, i, j),
                            std: 0.0,
                            seconds: 0.0,
                        }],
                        seconds: 0.0,
                    };
                    out.insert(unit.key(), r);
                }
            }
        }
        out
    }

    #[test]
    fn per_seed_sdr_is_each_seed_map_and_differs_from_the_averaged_map() {
        let mut cfg = NoveltyConfig::quick("mnist");
        cfg.seeds = vec![3, 5];
        // Seed 3 falls with p_t; seed 5 rises, with a distraction pattern of
        // its own, so the averaged map is not either seed's.
        let score = |seed: u64, i: usize, j: usize| match seed {
            3 => 10.0 - i as f64 + 0.5 * (j % 2) as f64,
            _ => 5.0 + 0.5 * i as f64 + 0.25 * j as f64,
        };
        let r = results(&cfg, score);
        let e = table1_entry(&cfg, &r, Method::Cb, Distraction::RandomBox);
        assert_eq!(e.per_seed.len(), 2);
        for s in &e.per_seed {
            let own = results(&cfg, score)
                .into_values()
                .filter(|c| c.unit.seed == s.seed)
                .map(|c| (c.unit.key(), c))
                .collect();
            let map = complete(&heat_map(&cfg, &own, Method::Cb, Distraction::RandomBox)).unwrap();
            assert_eq!(s.signed, sdr::sdr(&map, &cfg.p_t).unwrap().signed);
        }
        assert!(e.per_seed[0].signed > 0.0, "seed 3 falls with p_t");
        assert!(e.per_seed[1].signed < 0.0, "seed 5 rises with p_t");
        let (m, sd) = e.seed_mean_sd().unwrap();
        let (a, b) = (e.per_seed[0].signed, e.per_seed[1].signed);
        assert!((m - (a + b) / 2.0).abs() < 1e-12);
        // the sample sd of two values is |a - b| / sqrt(2)
        assert!((sd - (a - b).abs() / 2f64.sqrt()).abs() < 1e-12);
        assert_ne!(e.sdr.unwrap().signed, m);
    }

    #[test]
    fn a_seed_missing_a_target_in_a_cell_is_left_out() {
        let mut cfg = NoveltyConfig::quick("mnist");
        cfg.seeds = vec![0];
        cfg.fig4_targets = vec![7, 3];
        let r = results(&cfg, |_, i, j| (i * 7 + j) as f64);
        // `results` makes target 7 only: every cell lacks target 3
        let e = table1_entry(&cfg, &r, Method::Cb, Distraction::RandomBox);
        assert!(e.per_seed.is_empty());
        assert!(e.sdr.is_some(), "the averaged map takes what there is");
    }

    #[test]
    fn a_seed_with_a_missing_cell_is_left_out() {
        let mut cfg = NoveltyConfig::quick("mnist");
        cfg.seeds = vec![0, 1];
        let mut r = results(&cfg, |_, i, j| (i * 7 + j) as f64);
        let gone = r.keys().find(|k| k.ends_with("_s1")).cloned().unwrap();
        r.remove(&gone);
        let e = table1_entry(&cfg, &r, Method::Cb, Distraction::RandomBox);
        assert_eq!(e.per_seed.iter().map(|s| s.seed).collect::<Vec<_>>(), [0]);
    }
}

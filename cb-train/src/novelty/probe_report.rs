//! The probe's outputs: `runs.csv` (one row per run and reading) and
//! `summary.md` (one row per setting, seeds pooled).

use std::collections::BTreeMap;

use crate::error::TrainError;
use crate::json_file::{csv_buffer, write_csv, write_file};
use crate::novelty::probe::{ProbeConfig, ProbeRun, Reading, ReadingResult};
use crate::stats::mean_sd;

/// `runs.csv` (one row per run and reading) and `summary.md`.
pub fn write_outputs(cfg: &ProbeConfig, runs: &[ProbeRun]) -> Result<(), TrainError> {
    let path = cfg.out.join("runs.csv");
    let mut w = csv_buffer();
    let err = |e: csv::Error| TrainError::Data {
        path: path.clone(),
        reason: e.to_string(),
    };
    w.write_record([
        "beta",
        "epochs",
        "latent",
        "lr",
        "seed",
        "reading",
        "rare_rank",
        "auroc",
        "train_kl",
        "second_moment",
        "seconds",
    ])
    .map_err(err)?;
    for r in runs {
        let s = r.setting;
        for x in &r.readings {
            w.write_record([
                format!("{:e}", s.beta),
                s.epochs.to_string(),
                s.latent.to_string(),
                format!("{:e}", s.lr),
                s.seed.to_string(),
                x.reading.key().to_string(),
                x.rare_rank.to_string(),
                format!("{:.4}", x.auroc),
                format!("{:.3}", r.train_kl),
                format!("{:.3}", r.second_moment),
                format!("{:.1}", r.seconds),
            ])
            .map_err(err)?;
        }
    }
    write_csv(&path, w)?;
    write_file(
        &cfg.out.join("summary.md"),
        summary_markdown(cfg, runs).as_bytes(),
    )
}

/// One row per setting (seeds pooled): for each reading the AUROC mean +- sd
/// and the ranks over seeds.
pub fn summary_markdown(cfg: &ProbeConfig, runs: &[ProbeRun]) -> String {
    let mut groups: BTreeMap<String, Vec<&ProbeRun>> = BTreeMap::new();
    for r in runs {
        groups.entry(r.setting.group()).or_default().push(r);
    }
    let mut md = format!(
        "# Does the bonus track rarity? (digit {} kept at {:.0}%, first {} training images)\n\n\
         AUROC of each reading for \"test image is digit {}\" against all other test digits, \
         mean ± sd over seeds; in brackets the rare digit's rank among the ten by mean score, per seed. \
         `E[mu^2+sigma^2]` is the training codes' mean second moment per dimension (1 at the optimum).\n\n",
        cfg.rare,
        100.0 * cfg.retain,
        cfg.train_size,
        cfg.rare
    );
    md += "| beta | epochs | K | lr | seeds | train KL | E[mu^2+sigma^2] |";
    for r in Reading::ALL {
        md += &format!(" {} |", r.key());
    }
    md += "\n| ---: | ---: | ---: | ---: | ---: | ---: | ---: |";
    md += &" ---: |".repeat(Reading::ALL.len());
    md += "\n";
    for rs in groups.values() {
        let s = rs[0].setting;
        let kl: Vec<f32> = rs.iter().map(|r| r.train_kl as f32).collect();
        let sm: Vec<f32> = rs.iter().map(|r| r.second_moment as f32).collect();
        md += &format!(
            "| {:e} | {} | {} | {:e} | {} | {:.1} | {:.2} |",
            s.beta,
            s.epochs,
            s.latent,
            s.lr,
            rs.len(),
            mean_sd(&kl).0,
            mean_sd(&sm).0
        );
        for reading in Reading::ALL {
            let found: Vec<&ReadingResult> = rs
                .iter()
                .filter_map(|r| r.readings.iter().find(|x| x.reading == reading))
                .collect();
            let a: Vec<f32> = found.iter().map(|x| x.auroc as f32).collect();
            let (m, sd, _) = mean_sd(&a);
            let ranks: Vec<String> = found.iter().map(|x| x.rare_rank.to_string()).collect();
            md += &format!(" {m:.3} ± {sd:.3} [{}] |", ranks.join(","));
        }
        md += "\n";
    }
    md
}

//! Writing the static experiment's results: `cells.csv`, Fig. 3 and Fig. 4
//! (CSV and PNG), Table 1 (CSV and markdown), `report.md` and
//! `summary.json`. The numbers themselves come from [`super::summary`].

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::error::TrainError;
use crate::novelty::cells::CellResult;
use crate::novelty::config::{Method, NoveltyConfig};
use crate::novelty::heldout::{self, HeldoutCell};
use crate::novelty::summary::{Summary, complete, fig3_curves, heat_map, table1_entry};
use crate::plot::{self, HeatMap, Series};

pub use crate::novelty::summary::{Fig3Curve, Table1Entry};

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> TrainError + '_ {
    move |e| TrainError::Data {
        path: path.into(),
        reason: e.to_string(),
    }
}

fn labels(v: &[f64]) -> Vec<String> {
    v.iter().map(|p| format!("{p:.1}")).collect()
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        Some(x) => format!("{x}"),
        None => "-".into(),
    }
}

/// Write every output of the experiment under `out` and return the summary.
pub fn write_all(
    cfg: &NoveltyConfig,
    results: &BTreeMap<String, CellResult>,
    heldout: &[HeldoutCell],
    out: &Path,
    run_seconds: f64,
    cells_run_now: usize,
) -> Result<Summary, TrainError> {
    // Raw cells.
    let cells_csv = out.join("cells.csv");
    let mut w = crate::json_file::csv_buffer();
    w.write_record([
        "figure",
        "distraction",
        "target",
        "p_t",
        "p_d",
        "seed",
        "method",
        "mean",
        "std",
        "train_images",
        "target_train_images",
        "distracted_train_images",
        "seconds",
    ])
    .map_err(csv_err(&cells_csv))?;
    for r in results.values() {
        for s in &r.scores {
            let u = &r.unit;
            w.write_record([
                if u.distraction.is_some() {
                    "fig4"
                } else {
                    "fig3"
                }
                .to_string(),
                u.distraction
                    .map(|d| d.name())
                    .unwrap_or("none")
                    .to_string(),
                u.target.to_string(),
                format!("{:.2}", u.p_t),
                format!("{:.2}", u.p_d),
                u.seed.to_string(),
                s.method.label().to_string(),
                format!("{:.6}", s.mean),
                format!("{:.6}", s.std),
                r.train_images.to_string(),
                r.target_train_images.to_string(),
                r.distracted_train_images.to_string(),
                format!("{:.2}", s.seconds),
            ])
            .map_err(csv_err(&cells_csv))?;
        }
    }
    crate::json_file::write_csv(&cells_csv, w)?;

    // Fig. 3: one figure per method that reads CB's compressor.
    let fig3 = fig3_curves(cfg, results);
    for method in &cfg.fig3_methods() {
        let series: Vec<Series> = fig3
            .iter()
            .filter(|c| c.method == *method && !c.p_t.is_empty())
            .map(|c| Series {
                label: format!("class {}", c.target),
                points: c
                    .p_t
                    .iter()
                    .copied()
                    .zip(c.mean_kl.iter().copied())
                    .collect(),
                band: c
                    .p_t
                    .iter()
                    .zip(c.mean_kl.iter().zip(&c.sd_kl))
                    .map(|(&p, (&m, &sd))| (p, m - sd, m + sd))
                    .collect(),
            })
            .collect();
        if !series.is_empty() {
            plot::line_chart(
                &out.join(fig3_file(*method)),
                &format!(
                    "Fig. 3 ({}): {} test bonus of the target class, mean ± sd over {} seed(s)",
                    cfg.dataset,
                    method.label(),
                    cfg.fig3_seeds.len()
                ),
                "retention ratio p_t",
                "mean bonus (nats)",
                &series,
            )?;
        }
    }

    // Fig. 4 and Table 1.
    let fig4_csv = out.join("fig4.csv");
    let mut w = crate::json_file::csv_buffer();
    w.write_record(["distraction", "method", "p_t", "p_d", "mean_novelty"])
        .map_err(csv_err(&fig4_csv))?;
    let mut table1 = Vec::new();
    for &d in &cfg.distractions {
        let mut panels = Vec::new();
        for &m in &cfg.methods {
            let map = heat_map(cfg, results, m, d);
            for (i, row) in map.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    if let Some(v) = v {
                        w.write_record([
                            d.name().to_string(),
                            m.label().to_string(),
                            format!("{:.2}", cfg.p_t[i]),
                            format!("{:.2}", cfg.p_d[j]),
                            format!("{v:.6}"),
                        ])
                        .map_err(csv_err(&fig4_csv))?;
                    }
                }
            }
            table1.push(table1_entry(cfg, results, m, d));
            if let Some(values) = complete(&map) {
                panels.push(HeatMap {
                    title: m.label().into(),
                    rows: labels(&cfg.p_t),
                    cols: labels(&cfg.p_d),
                    values,
                });
            }
        }
        if !panels.is_empty() {
            plot::heat_maps(
                &out.join(format!("fig4_{}.png", d.name())),
                &format!(
                    "Fig. 4 ({}, {}): mean novelty of held-out target images (darker = higher)",
                    cfg.dataset,
                    d.name()
                ),
                "distraction probability p_d",
                "retention ratio p_t",
                &panels,
            )?;
        }
    }
    crate::json_file::write_csv(&fig4_csv, w)?;

    let table_csv = out.join("table1.csv");
    let mut w = crate::json_file::csv_buffer();
    w.write_record([
        "dataset",
        "method",
        "distraction",
        "signal",
        "distraction_sd",
        "sdr",
        "row_spearman",
        "signed_sdr",
        "null_median",
        "null_p95",
        "null_p_value",
        "map_mean",
        "signal_over_mean",
        "seeds",
        "seed_mean_signed_sdr",
        "seed_sd_signed_sdr",
        "paper_sdr",
    ])
    .map_err(csv_err(&table_csv))?;
    for e in &table1 {
        let s = e.sdr;
        w.write_record([
            cfg.dataset.clone(),
            e.method.label().to_string(),
            e.distraction.name().to_string(),
            fmt_opt(s.map(|s| s.signal), 6),
            fmt_opt(s.map(|s| s.distraction), 6),
            fmt_opt(s.map(|s| s.sdr), 4),
            fmt_opt(s.map(|s| s.row_spearman), 4),
            fmt_opt(s.map(|s| s.signed), 4),
            fmt_opt(e.null.map(|n| n.median), 4),
            fmt_opt(e.null.map(|n| n.p95), 4),
            fmt_opt(e.null.map(|n| n.p_value), 4),
            fmt_opt(s.map(|s| s.mean), 6),
            fmt_opt(s.map(|s| s.signal / s.mean), 4),
            e.per_seed.len().to_string(),
            fmt_opt(e.seed_mean_sd().map(|m| m.0), 4),
            fmt_opt(e.seed_mean_sd().map(|m| m.1), 4),
            fmt_opt(e.paper, 2),
        ])
        .map_err(csv_err(&table_csv))?;
    }
    crate::json_file::write_csv(&table_csv, w)?;

    let summary = Summary {
        dataset: cfg.dataset.clone(),
        cells_total: cfg.units().len(),
        cells_done: results.len(),
        cells_run_now,
        run_seconds,
        compute_seconds: results.values().map(|r| r.seconds).sum(),
        logged_wall_seconds: crate::novelty::cells::logged_runs(out).1,
        fig3,
        table1,
        heldout: heldout::summarise(cfg, heldout),
    };
    write_heldout_csv(&out.join("heldout.csv"), heldout)?;
    crate::json_file::write_file(&out.join("report.md"), markdown(cfg, &summary).as_bytes())?;
    crate::json_file::write_json(&out.join("summary.json"), &summary)?;
    Ok(summary)
}

/// `heldout.csv`: one row per held-out class, seed and method.
fn write_heldout_csv(path: &Path, cells: &[HeldoutCell]) -> Result<(), TrainError> {
    let mut w = crate::json_file::csv_buffer();
    w.write_record([
        "class",
        "seed",
        "method",
        "auroc",
        "mean_heldout",
        "mean_others",
        "seconds",
    ])
    .map_err(csv_err(path))?;
    for c in cells {
        for s in &c.scores {
            w.write_record([
                c.class.to_string(),
                c.seed.to_string(),
                s.method.label().to_string(),
                format!("{:.4}", s.auroc),
                format!("{:.6}", s.mean_heldout),
                format!("{:.6}", s.mean_others),
                format!("{:.2}", s.seconds),
            ])
            .map_err(csv_err(path))?;
        }
    }
    crate::json_file::write_csv(path, w)
}

/// The never-seen-class table: AUROC per method, mean +- sd over classes.
pub fn heldout_markdown(s: &Summary) -> String {
    let mut t = String::from(
        "| method | never-seen classes: AUROC (mean ± sd over classes) | classes |\n| --- | ---: | ---: |\n",
    );
    for h in &s.heldout {
        let _ = writeln!(
            t,
            "| {} | {:.3} ± {:.3} | {} |",
            h.method.label(),
            h.mean,
            h.sd,
            h.classes
        );
    }
    t
}

/// Table 1 as a markdown table: the signed SDR of the seed-averaged heat map
/// (with its shuffled-cells null) beside the paper's, and with more than one
/// seed the mean ± sd of the per-seed SDRs.
pub fn table1_markdown(cfg: &NoveltyConfig, s: &Summary) -> String {
    let seeds = cfg.seeds.len() > 1;
    let mut t = String::new();
    let _ = write!(t, "| {} | ", cfg.dataset);
    for d in &cfg.distractions {
        let _ = write!(t, "{} signed SDR (shuffled p95; p) | ", d.name());
        if seeds {
            let _ = write!(t, "per seed, mean ± sd | ");
        }
        t.push_str("paper | ");
    }
    t.push('\n');
    t.push_str("| --- |");
    for _ in &cfg.distractions {
        t.push_str(if seeds {
            " ---: | ---: | ---: |"
        } else {
            " ---: | ---: |"
        });
    }
    t.push('\n');
    for &m in &cfg.methods {
        let _ = write!(t, "| {} |", m.label());
        for &d in &cfg.distractions {
            let e = s
                .table1
                .iter()
                .find(|e| e.method == m && e.distraction == d);
            let measured = match (e.and_then(|e| e.sdr), e.and_then(|e| e.null)) {
                (Some(r), Some(n)) => {
                    format!("{:+.2} ({:.2}; {:.3})", r.signed, n.p95, n.p_value)
                }
                (Some(r), None) => format!("{:+.2}", r.signed),
                _ => "-".into(),
            };
            let _ = write!(t, " {measured} |");
            if seeds {
                let per_seed = match e.and_then(Table1Entry::seed_mean_sd) {
                    Some((mean, sd)) => {
                        let n = e.map_or(0, |e| e.per_seed.len());
                        format!(
                            "{mean:+.2} ± {sd:.2} ({n} seed{})",
                            if n == 1 { "" } else { "s" }
                        )
                    }
                    None => "-".into(),
                };
                let _ = write!(t, " {per_seed} |");
            }
            let _ = write!(t, " {} |", fmt_opt(e.and_then(|e| e.paper), 2));
        }
        t.push('\n');
    }
    t
}

fn markdown(cfg: &NoveltyConfig, s: &Summary) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Static novelty detection on {} (paper Section 5.1)\n",
        cfg.dataset
    );
    let _ = writeln!(
        md,
        "Cells finished: {} of {} ({} computed by the last invocation in {:.0} s wall time; \
         {:.0} s wall time over all computing invocations in `runs.csv`; {:.0} s of per-cell \
         wall time summed over all finished cells).\n",
        s.cells_done,
        s.cells_total,
        s.cells_run_now,
        s.run_seconds,
        s.logged_wall_seconds,
        s.compute_seconds
    );
    let _ = writeln!(
        md,
        "Settings: Fig. 3 p_t = {:?}, seeds {:?}, classes {:?}; Fig. 4 p_t = {:?}, p_d = {:?}, \
         seeds {:?} (also of the never-seen classes), classes {:?}; \
         {} training images per class (0 = all), {} epochs, batch {}, lr {}, beta {}, SimHash k = {} \
         bits on {}x{} BASS cells with {} bins.\n",
        cfg.fig3_p_t,
        cfg.fig3_seeds,
        cfg.fig3_targets,
        cfg.p_t,
        cfg.p_d,
        cfg.seeds,
        cfg.fig4_targets,
        cfg.per_class,
        cfg.epochs,
        cfg.batch_size,
        cfg.lr,
        cfg.beta,
        cfg.simhash.bits,
        cfg.simhash.cell,
        cfg.simhash.cell,
        cfg.simhash.bins
    );
    // Table 1 only where Fig. 4 ran (a Fig. 3-only run has no distraction).
    if !cfg.distractions.is_empty() {
        md.push_str("## Table 1: Signal-to-Distraction Ratio\n\n");
        md.push_str(
        "SDR = S / D with S the standard deviation over p_t of the row means and D the mean over \
         p_t of the standard deviation over p_d (see `cb-train/src/novelty/sdr.rs`), signed: \
         positive when the row means fall as the target becomes common, negative when they \
         rise. In brackets, the 95th percentile of the signed SDR of the same map with its \
         cells shuffled (1,000 shuffles: what the same values score with no structure) and the \
         permutation p-value; `table1.csv` also has the unsigned SDR and the row Spearman. The paper's formula is unpublished, so its numbers are a \
         reference for the ordering, not for the values. `table1.csv` gives S / mean of \
         the map: the SDR is scale-free, so a nearly constant map (S / mean near 0) can still \
         score high. With more than one seed the SDR is that of the seed-averaged maps, and \
         `per seed` is the mean ± sample sd of the signed SDRs of each seed's own maps.\n\n",
        );
        md.push_str(&table1_markdown(cfg, s));
    }
    md.push_str(&fig3_markdown(cfg, s));
    if !s.heldout.is_empty() {
        let _ = writeln!(
            md,
            "\n## Never-seen classes\n\nEach class of {:?} held out whole (retention 0), one at a time: every method trains on the other nine and scores the whole test set; AUROC of its bonus for the held-out class's test images against the other classes' (0.5 = chance), averaged over seeds per class, then mean ± sd over classes.\n",
            cfg.heldout_classes
        );
        md.push_str(&heldout_markdown(s));
    }
    md.push_str("\nFigures: `fig3.png` (CB), `fig3-<method>.png` (CB-sigma, CB-mix), `fig4_<distraction>.png`; data: `cells.csv`, `fig4.csv`, `table1.csv`, `heldout.csv`, `summary.json`.\n");
    md
}

/// The Fig. 3 figure of `method`: `fig3.png` for CB (the paper's), else
/// `fig3-<method>.png`.
pub fn fig3_file(method: Method) -> String {
    if method == Method::Cb {
        "fig3.png".into()
    } else {
        format!("fig3-{}.png", method.key())
    }
}

/// One Fig. 3 table per method: mean bonus by retention ratio per class.
fn fig3_markdown(cfg: &NoveltyConfig, s: &Summary) -> String {
    let mut md = String::new();
    for method in &cfg.fig3_methods() {
        let _ = write!(
            md,
            "\n## Fig. 3: {} test bonus by retention ratio\n\n",
            method.label()
        );
        if *method == Method::CbSigma {
            md.push_str(
                "CB-sigma reads the same compressors as CB: the variance part of the KL only.\n\n",
            );
        }
        if *method == Method::CbMix {
            md.push_str(
                "CB-mix reads the same compressors as CB: the KL to a mixture of one Gaussian per training label fitted to the training codes, weighted by the labels' shares (its upper bound `min_y KL[p || N_y] - ln pi_y`).\n\n",
            );
        }
        if *method == Method::CbAgg {
            md.push_str(
                "CB-agg reads the same compressors as CB: the KL to the aggregate posterior of up to 2,000 training codes, `(1/N) sum_i p(Z|x_i)` (its variational approximation).\n\n",
            );
        }
        md.push_str("| class | ");
        for p in &cfg.fig3_p_t {
            let _ = write!(md, "p_t {p:.1} | ");
        }
        md.push_str("Spearman | non-increasing |\n| --- |");
        for _ in &cfg.fig3_p_t {
            md.push_str(" ---: |");
        }
        md.push_str(" ---: | --- |\n");
        for c in s.fig3.iter().filter(|c| c.method == *method) {
            let _ = write!(md, "| {} |", c.target);
            for p in &cfg.fig3_p_t {
                let v = c.p_t.iter().position(|q| q == p).map(|i| c.mean_kl[i]);
                let _ = write!(md, " {} |", fmt_opt(v, 2));
            }
            let _ = writeln!(
                md,
                " {:.2} | {} |",
                c.spearman,
                if c.non_increasing { "yes" } else { "no" }
            );
        }
    }
    md
}

//! The Treasure Hunt experiment's outputs: `results.csv` (one row per run),
//! `report.md` (per onset and method: final return, coverage, time in
//! distraction, the bonus on distracted vs clean frames, speed) and a
//! learning-curve PNG per onset (mean over seeds, shaded min-max range).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::TrainError;
use crate::method::Method;
use crate::plot::{Series, line_chart};
use crate::rl::bench;
use crate::rl::experiment_config::ExperimentConfig;
use crate::rl::gradcam;
use crate::rl::ppo::RunSummary;
use crate::rl::run_store::{run_dir, run_name};
use crate::stats::mean_sd;

/// The columns of `metrics.csv` the report reads.
#[derive(Debug, Clone, Copy, Deserialize)]
struct MetricRow {
    env_steps: u64,
    steps_per_sec: f64,
    bonus_seconds: f64,
    episode_return: f32,
    int_distracted: f32,
    int_clean: f32,
}

fn read_metrics(path: &Path) -> Result<Vec<MetricRow>, TrainError> {
    let mut r = csv::Reader::from_path(path).map_err(|e| TrainError::io(path, e.into()))?;
    r.deserialize()
        .collect::<Result<Vec<MetricRow>, _>>()
        .map_err(|e| TrainError::Data {
            path: path.into(),
            reason: e.to_string(),
        })
}

/// Median over updates (the first, a warm-up, left out) of update time /
/// (update time - time the exploration model added to it, its metrics row's
/// `bonus_seconds`): the bonus's cost measured inside the run.
fn within_overhead(rows: &[MetricRow], steps_per_update: f64) -> f32 {
    let v: Vec<f64> = rows
        .iter()
        .skip(1)
        .map(|r| bench::within_overhead(steps_per_update, r.steps_per_sec, r.bonus_seconds))
        .filter(|v| v.is_finite())
        .collect();
    crate::stats::median(v) as f32
}

/// Mean over the last tenth of `rows` of `f` (finite values only).
fn tail_mean(rows: &[MetricRow], f: impl Fn(&MetricRow) -> f32) -> f32 {
    let k = (rows.len() / 10).max(1);
    let v: Vec<f32> = rows[rows.len().saturating_sub(k)..]
        .iter()
        .map(f)
        .filter(|v| v.is_finite())
        .collect();
    if v.is_empty() {
        f32::NAN
    } else {
        v.iter().sum::<f32>() / v.len() as f32
    }
}

fn pm((m, sd, n): (f64, f64, usize), digits: usize) -> String {
    if n == 0 {
        "-".into()
    } else {
        format!("{m:.digits$} ± {sd:.digits$}")
    }
}

/// Episodes each reference agent plays for [`reference_table`].
pub const REFERENCE_EPISODES: u32 = 50;

/// The floor and ceiling of this world: what a random agent and the
/// scripted explorer ([`treasure_hunt::reference`]) achieve on it, untrained
/// (the distraction does not change what either does).
fn reference_table(world: &treasure_hunt::WorldConfig) -> Result<String, TrainError> {
    use treasure_hunt::reference::{ReferenceAgent, evaluate};
    let mut md = format!(
        "Reference agents on this world (no learning; {REFERENCE_EPISODES} episodes each): the \
         floor and what a good explorer could reach.\n\n\
         | agent | return | items / 1k steps | coverage |\n| --- | ---: | ---: | ---: |\n"
    );
    for agent in ReferenceAgent::ALL {
        let s = evaluate(world, agent, REFERENCE_EPISODES, 0)?;
        md.push_str(&format!(
            "| {} | {:.1} | {:.2} | {:.3} |\n",
            agent.name(),
            s.mean_return,
            s.items_per_1k,
            s.coverage
        ));
    }
    md.push('\n');
    Ok(md)
}

/// Each CB variant's (CB, CB-std, CB-sigma) final return against each other
/// method's: Welch's t-test over seeds (empty without a CB variant or with
/// fewer than two seeds per method).
fn welch_table(returns: &[(Method, Vec<f32>)]) -> String {
    let mut rows = String::new();
    for (cb_method, cb) in returns.iter().filter(|(m, _)| m.is_cb_variant()) {
        for (m, r) in returns.iter().filter(|(m, _)| m != cb_method) {
            if let Some(w) = crate::stats::welch(cb, r) {
                rows.push_str(&format!(
                    "| {} | {} | {:+.1} | {:.2} | {:.1} | {:.3} |\n",
                    cb_method.key(),
                    m.key(),
                    w.difference,
                    w.t,
                    w.df,
                    w.p
                ));
            }
        }
    }
    if rows.is_empty() {
        return String::new();
    }
    format!(
        "Each CB variant's final return against each other method's (Welch's t-test over \
         seeds, two-sided):\n\n\
         | CB variant | method | CB variant - method | t | df | p |\n\
         | --- | --- | ---: | ---: | ---: | ---: |\n{rows}\n"
    )
}

/// Write the report files; returns the markdown table.
pub fn write_all(
    exp: &ExperimentConfig,
    out: &Path,
    summaries: &BTreeMap<String, RunSummary>,
) -> Result<String, TrainError> {
    let mut csv = crate::json_file::csv_buffer();
    csv.write_record([
        "onset",
        "method",
        "seed",
        "env_steps",
        "seconds",
        "steps_per_sec",
        "final_return",
        "final_coverage",
        "final_distracted",
        "final_items_per_1k",
        "int_distracted_over_clean",
        "bonus_visit_spearman",
        "int_item_over_no_item",
        "probe_bonus_first",
        "probe_bonus_last",
        "gradcam_mass_early",
        "gradcam_mass_late",
        "gradcam_box_area",
    ])
    .map_err(|e| TrainError::io(out.join("results.csv"), e.into()))?;
    let mut md = String::new();
    md.push_str(&format!(
        "Treasure Hunt: {} x {} cells ({} x {} px), {} steps per episode, {} steps per run, \
         {} environments; mean ± sd over seeds {:?}. Final = the last batch of finished \
         episodes; bonus ratio = mean raw bonus on distracted / clean frames over the last \
         10% of updates.\n\n",
        exp.rl.world.grid,
        exp.rl.world.grid,
        exp.rl.world.image_side(),
        exp.rl.world.image_side(),
        exp.rl.world.episode_steps,
        exp.rl.ppo.total_steps,
        exp.rl.ppo.envs,
        exp.seeds
    ));
    md.push_str(&reference_table(&exp.rl.world)?);
    let cam_frames = gradcam::distracted_frames(&exp.rl.world, gradcam::FRAMES, 0)?;
    for &onset in &exp.onsets {
        md.push_str(&format!("### Onset: {}\n\n", onset.name()));
        md.push_str(
            "| method | runs | final return | coverage | time in distraction | items / 1k steps | bonus distracted / clean | steps/s | update / (update - bonus) |\n\
             | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        );
        let mut series = Vec::new();
        let mut novelty_rows = String::new();
        let mut cam_rows = String::new();
        let mut cam_area = Vec::new();
        let mut returns: Vec<(Method, Vec<f32>)> = Vec::new();
        let mut cam_failures: Vec<String> = Vec::new();
        // runs whose checkpoints did not load (left out of the Fig. 6 panels)
        let mut cam_failed = std::collections::HashSet::new();
        for &method in &exp.methods {
            let (mut cam_early, mut cam_late) = (Vec::new(), Vec::new());
            let mut ret = Vec::new();
            let mut cov = Vec::new();
            let mut dis = Vec::new();
            let mut items = Vec::new();
            let mut ratio = Vec::new();
            let mut speed = Vec::new();
            let mut within = Vec::new();
            let (mut rho, mut item, mut probe) = (Vec::new(), Vec::new(), Vec::new());
            let mut curves: Vec<Vec<(u64, f32)>> = Vec::new();
            for &seed in &exp.seeds {
                let Some(s) = summaries.get(&run_name(onset, method, seed)) else {
                    continue;
                };
                let dir = run_dir(out, onset, method, seed);
                let rows = read_metrics(&dir.join("metrics.csv"))?;
                let [early, late] = gradcam::run_summaries(&dir, &cam_frames).map(|r| {
                    r.unwrap_or_else(|e| {
                        cam_failures.push(format!("{}: {e}", dir.display()));
                        cam_failed.insert(run_name(onset, method, seed));
                        None
                    })
                });
                let mass = |c: Option<gradcam::CamSummary>| c.map_or(f64::NAN, |c| c.mass);
                for (v, c) in [(&mut cam_early, early), (&mut cam_late, late)] {
                    if let Some(c) = c {
                        cam_area.push(c.area as f32);
                        if c.frames > 0 {
                            v.push(c.mass as f32);
                        }
                    }
                }
                let r = tail_mean(&rows, |r| r.int_distracted) / tail_mean(&rows, |r| r.int_clean);
                ret.push(s.final_return);
                cov.push(s.final_coverage);
                dis.push(s.final_distracted);
                items.push(s.final_items_per_1k);
                ratio.push(r);
                rho.push(s.bonus_visit_spearman as f32);
                item.push(s.item_bonus_ratio);
                probe.push(s.probe_bonus_last / s.probe_bonus_first);
                speed.push(s.steps_per_sec as f32);
                let per_update = (exp.rl.ppo.envs * exp.rl.ppo.rollout) as f64;
                within.push(within_overhead(&rows, per_update));
                curves.push(
                    rows.iter()
                        .filter(|r| r.episode_return.is_finite())
                        .map(|r| (r.env_steps, r.episode_return))
                        .collect(),
                );
                csv.write_record([
                    onset.name().to_string(),
                    method.key().to_string(),
                    seed.to_string(),
                    s.env_steps.to_string(),
                    format!("{:.1}", s.seconds),
                    format!("{:.0}", s.steps_per_sec),
                    format!("{:.3}", s.final_return),
                    format!("{:.4}", s.final_coverage),
                    format!("{:.4}", s.final_distracted),
                    format!("{:.3}", s.final_items_per_1k),
                    format!("{r:.4}"),
                    format!("{:.4}", s.bonus_visit_spearman),
                    format!("{:.4}", s.item_bonus_ratio),
                    format!("{:.6}", s.probe_bonus_first),
                    format!("{:.6}", s.probe_bonus_last),
                    format!("{:.4}", mass(early)),
                    format!("{:.4}", mass(late)),
                    format!("{:.4}", late.or(early).map_or(f64::NAN, |c| c.area)),
                ])
                .map_err(|e| TrainError::io(out.join("results.csv"), e.into()))?;
            }
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                method.key(),
                ret.len(),
                pm(mean_sd(&ret), 1),
                pm(mean_sd(&cov), 3),
                pm(mean_sd(&dis), 3),
                pm(mean_sd(&items), 2),
                pm(mean_sd(&ratio), 2),
                pm(mean_sd(&speed), 0),
                pm(mean_sd(&within), 2),
            ));
            returns.push((method, ret.clone()));
            if !cam_early.is_empty() || !cam_late.is_empty() {
                cam_rows.push_str(&format!(
                    "| {} | {} | {} |\n",
                    method.key(),
                    pm(mean_sd(&cam_early), 3),
                    pm(mean_sd(&cam_late), 3),
                ));
            }
            if method != Method::None {
                novelty_rows.push_str(&format!(
                    "| {} | {} | {} | {} | {} |\n",
                    method.key(),
                    pm(mean_sd(&ratio), 2),
                    pm(mean_sd(&rho), 2),
                    pm(mean_sd(&item), 2),
                    pm(mean_sd(&probe), 2),
                ));
            }
            // The seeds share the configuration, so their episodes end at the
            // same step counts; average the points all seeds reached.
            let points = curves.iter().map(Vec::len).min().unwrap_or(0);
            if points > 0 {
                let mut mean_pts = Vec::new();
                let mut band = Vec::new();
                for k in 0..points {
                    let x = curves[0][k].0 as f64;
                    let ys: Vec<f64> = curves.iter().map(|c| f64::from(c[k].1)).collect();
                    let m = ys.iter().sum::<f64>() / ys.len() as f64;
                    let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    mean_pts.push((x, m));
                    band.push((x, lo, hi));
                }
                series.push(Series {
                    label: format!("{} ({} seeds)", method.key(), curves.len()),
                    points: mean_pts,
                    band,
                });
            }
        }
        md.push('\n');
        md.push_str(&welch_table(&returns));
        if !novelty_rows.is_empty() {
            md.push_str(
                "Does the bonus carry novelty (raw bonus, mean ± sd over seeds): distracted / \
                 clean frames; Spearman over cells of visits with the bonus over the last 10% of \
                 updates (negative for a count-like bonus); frames showing the item / not; a \
                 fixed set of 256 random-walk transitions, bonus over the last 10% of updates / \
                 after the first (below 1 when familiar states lose their bonus).\n\n\
                 | method | distracted / clean | visits vs bonus (Spearman) | item / no item | \
                 probe last / first |\n| --- | ---: | ---: | ---: | ---: |\n",
            );
            md.push_str(&novelty_rows);
            md.push('\n');
        }
        if !cam_rows.is_empty() {
            md.push_str(&format!(
                "Where the policy looks (the paper's Fig. 6): Grad-CAM of the most probable \
                 action's logit on {} frames of a random walk with every frame distracted, share \
                 of the map on the boxes (mean ± sd over seeds), after a tenth of the updates \
                 (early) and at the end (late). The boxes cover {:.3} of a frame: what a map \
                 spread evenly would score.\n\n\
                 | method | distraction mass, early | distraction mass, late |\n\
                 | --- | ---: | ---: |\n",
                cam_frames.len(),
                mean_sd(&cam_area).0,
            ));
            md.push_str(&cam_rows);
            md.push('\n');
        }
        if let Some(&seed) = exp.seeds.first() {
            let mut rows = Vec::new();
            for &method in &exp.methods {
                let dir = run_dir(out, onset, method, seed);
                // finished runs only, and not those whose checkpoints
                // already failed above
                let name = run_name(onset, method, seed);
                if !summaries.contains_key(&name) || cam_failed.contains(&name) {
                    continue;
                }
                if method.is_cb_variant() {
                    rows.push(gradcam::FigureRow {
                        label: format!("{} early", method.label()),
                        checkpoint: dir.join(crate::rl::ppo::EARLY_CHECKPOINT),
                    });
                }
                rows.push(gradcam::FigureRow {
                    label: format!("{} late", method.label()),
                    checkpoint: dir.join("checkpoint"),
                });
            }
            let png = format!("gradcam-{}.png", onset.name());
            let path = out.join(&png);
            let (written, failed) = gradcam::write_figure(
                &path,
                &format!("Grad-CAM, {} onset, seed {seed}", onset.name()),
                &cam_frames,
                &rows,
            )?;
            cam_failures.extend(failed);
            if written {
                md.push_str(&format!(
                    "The paper's Fig. 6 for seed {seed}: the first distracted frames, then each \
                     policy's Grad-CAM over them, from grey (the map's minimum) to yellow (its \
                     maximum).\n\n![Grad-CAM, {} onset]({png})\n\n",
                    onset.name()
                ));
            }
        }
        for f in &cam_failures {
            md.push_str(&format!(
                "Grad-CAM skipped, a checkpoint did not load: {f}\n\n"
            ));
        }
        if !series.is_empty() {
            let png = format!("curves-{}.png", onset.name());
            line_chart(
                &out.join(&png),
                &format!("Treasure Hunt, {} onset", onset.name()),
                "environment steps",
                "episodic extrinsic return",
                &series,
            )?;
            md.push_str(&format!(
                "![learning curves, {} onset]({png})\n\n",
                onset.name()
            ));
        }
    }
    crate::json_file::write_csv(&out.join("results.csv"), csv)?;
    crate::json_file::write_file(&out.join("report.md"), md.as_bytes())?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_welch_table_compares_each_cb_variant_with_every_other_method() {
        let returns = vec![
            (Method::Cb, vec![10.0, 11.0, 12.0]),
            (Method::CbStd, vec![20.0, 21.0, 23.0]),
            (Method::None, vec![1.0, 2.0, 3.0]),
            (Method::Rnd, vec![5.0]),
        ];
        let t = welch_table(&returns);
        assert!(t.contains("| cb | none | +9.0 |"), "{t}");
        assert!(t.contains("| cb | cb-std | -10.3 |"), "{t}");
        assert!(t.contains("| cb-std | none | +19.3 |"), "{t}");
        assert!(t.contains("| cb-std | cb | +10.3 |"), "{t}");
        assert!(!t.contains("| rnd |"), "one seed has no test: {t}");
        assert!(welch_table(&returns[2..]).is_empty(), "no CB, no table");
    }
}

//! Crash consistency: the release-style commands killed with SIGKILL at
//! seeded random moments (`novelty-demo`, `export` f32 and int8, and a
//! Treasure Hunt experiment), then the invariants checked: every output is
//! the old complete result or the new complete one (never a mix, never a
//! half file), every checkpoint loads, and a rerun skips finished work,
//! finishes the rest and gives the same bytes as an uninterrupted run.
//!
//! 50 trials in all; it prints its counts (`--nocapture`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cb-train"));
    c.stdout(Stdio::null()).stderr(Stdio::null());
    c
}

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mnist-mini")
}

/// Every file under `dir` (skipping staging folders and lock files), with
/// its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if name.ends_with(".tmp") || name.ends_with(".lock") || name == ".lock" {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

/// Run to the end; returns the wall time.
fn finish(cmd: &mut Command) -> Duration {
    let t = Instant::now();
    let _ = cmd.status().unwrap();
    t.elapsed()
}

/// Start `cmd`, kill it after `after`, wait for it.
fn kill_after(cmd: &mut Command, after: Duration) {
    let mut child = cmd.spawn().unwrap();
    let t = Instant::now();
    while t.elapsed() < after {
        if child.try_wait().unwrap().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let _ = child.kill();
    let _ = child.wait();
}

#[derive(Default)]
struct Counts {
    trials: usize,
    checks: usize,
}

fn demo(out: &Path) -> Command {
    let mut c = bin();
    c.args([
        "novelty-demo",
        "--train-size",
        "300",
        "--epochs",
        "2",
        "--data-dir",
    ])
    .arg(fixtures())
    .arg("--out")
    .arg(out);
    c
}

/// A novelty-demo folder is complete: its blob loads, its checkpoint loads
/// (checksums verified), its result and log parse.
fn demo_complete(dir: &Path, counts: &mut Counts) {
    let blob = std::fs::read(dir.join("compressor.cbnb")).unwrap();
    cb_core::Model::from_bytes(&blob).unwrap();
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    assert!(result["rare_kl"].is_number());
    let log = std::fs::read_to_string(dir.join("train_log.csv")).unwrap();
    assert!(log.lines().count() > 1);
    // the checkpoint belongs to the blob: it exports to the same bytes
    let (net, _, meta) = cb_train::checkpoint::load(
        &dir.join("checkpoint"),
        burn::optim::AdamConfig::new().init(),
        &burn::prelude::Device::flex(),
    )
    .unwrap();
    let exported = cb_train::export::to_blob(
        &net,
        &meta.obs_stats,
        cb_core::blob::Preprocess {
            clip: meta.clip,
            ..cb_core::blob::Preprocess::default()
        },
    )
    .unwrap()
    .to_bytes()
    .unwrap();
    assert_eq!(exported, blob, "the checkpoint is another run's");
    counts.checks += 4;
}

#[test]
fn killed_commands_leave_old_or_new_complete_results() {
    let root = tempfile::tempdir().unwrap();
    let mut rng = StdRng::seed_from_u64(2026);
    let mut c = Counts::default();

    // novelty-demo: a reference run per seed, then 20 killed runs over one
    // folder, each with one of the seeds: a folder whose files came from two
    // runs would not match any one reference
    let seeds = [0u64, 1, 2, 3];
    // (burn's checkpoint files carry random parameter ids, so the
    // checkpoint is matched through the blob it exports, below)
    let files = ["compressor.cbnb", "train_log.csv"];
    let mut refs = Vec::new();
    let mut t_demo = Duration::ZERO;
    for s in seeds {
        let dir = root.path().join(format!("demo-ref-{s}"));
        t_demo = t_demo.max(finish(demo(&dir).arg("--seed").arg(s.to_string())));
        demo_complete(&dir, &mut c);
        let bytes: Vec<Vec<u8>> = files
            .iter()
            .map(|f| std::fs::read(dir.join(f)).unwrap())
            .collect();
        refs.push(bytes);
    }
    let reference = root.path().join("demo-ref-0");
    let out = root.path().join("demo");
    let mut outcomes = [0usize; 2]; // [old kept, new complete]
    for trial in 0..20 {
        let s = seeds[trial % seeds.len()];
        let before = snapshot(&out);
        let at = Duration::from_secs_f64(rng.random_range(0.0..1.2) * t_demo.as_secs_f64());
        kill_after(demo(&out).arg("--seed").arg(s.to_string()), at);
        c.trials += 1;
        let after = snapshot(&out);
        if after == before {
            outcomes[0] += 1;
        } else {
            assert!(!after.is_empty(), "a killed run removed the old result");
            demo_complete(&out, &mut c);
            for (f, want) in files.iter().zip(&refs[s as usize]) {
                let got = std::fs::read(out.join(f)).unwrap();
                assert_eq!(&got, want, "{f} is not seed {s}'s");
                c.checks += 1;
            }
            outcomes[1] += 1;
        }
        c.checks += 1;
    }

    // export, f32 and int8: the blob (and report) are the old or the new
    for (precision, trials) in [("f32", 7), ("int8", 8)] {
        let blob = root.path().join(format!("export-{precision}.cbnb"));
        let export = || {
            let mut cmd = bin();
            cmd.args([
                "export",
                "--precision",
                precision,
                "--heldout-count",
                "100",
                "--checkpoint",
            ])
            .arg(reference.join("checkpoint"))
            .arg("--out")
            .arg(&blob);
            if precision == "int8" {
                cmd.arg("--calibration").arg(fixtures());
            }
            cmd
        };
        let t = finish(&mut export());
        let good = std::fs::read(&blob).unwrap();
        std::fs::remove_file(&blob).unwrap();
        for _ in 0..trials {
            let at = Duration::from_secs_f64(rng.random_range(0.0..1.2) * t.as_secs_f64());
            kill_after(&mut export(), at);
            c.trials += 1;
            if let Ok(bytes) = std::fs::read(&blob) {
                assert_eq!(
                    bytes, good,
                    "{precision}: a blob that is not the finished one"
                );
                let report = blob.with_extension("report.json");
                if let Ok(text) = std::fs::read_to_string(&report) {
                    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
                    assert_eq!(r["int8_bytes"], good.len(), "the report is the blob's");
                    c.checks += 1;
                }
            }
            c.checks += 1;
        }
    }

    // Treasure Hunt: 15 kills of a 4-run experiment, each followed by a check
    // of the finished runs; then a rerun must train only what is missing and
    // give the reference bytes
    let cfg = root.path().join("tiny.toml");
    std::fs::write(
        &cfg,
        "[world]\ngrid = 4\ncell_px = 3\nepisode_steps = 16\n[world.boxes]\nsize_px = 3\n\
         [ppo]\nenvs = 2\nrollout = 8\nminibatches = 2\nepochs = 2\ntotal_steps = 64\nobs_norm_steps = 4\n\
         [bonus]\nlatent = 8\nfeatures = 8\n[net]\nconvs = [4]\ndense = 8\n",
    )
    .unwrap();
    let th = |out: &Path| {
        let mut cmd = bin();
        cmd.args([
            "treasure-hunt",
            "--mode",
            "standard",
            "--methods",
            "none,dynamics",
            "--onsets",
            "movement",
            "--seeds",
            "0,1",
            "--jobs",
            "1",
            "--config",
        ])
        .arg(&cfg)
        .arg("--out")
        .arg(out);
        cmd
    };
    let th_ref = root.path().join("th-ref");
    let t_th = finish(&mut th(&th_ref));
    let runs = [
        "movement-none-s0",
        "movement-none-s1",
        "movement-dynamics-s0",
        "movement-dynamics-s1",
    ];
    let policy = |d: &Path, r: &str| std::fs::read(d.join("runs").join(r).join("policy.cbnb"));
    let th_out = root.path().join("th");
    for trial in 0..15 {
        if trial % 5 == 0 {
            let _ = std::fs::remove_dir_all(&th_out);
        }
        let at = Duration::from_secs_f64(rng.random_range(0.0..1.0) * t_th.as_secs_f64());
        kill_after(&mut th(&th_out), at);
        c.trials += 1;
        for r in runs {
            let summary = th_out.join("runs").join(r).join("summary.json");
            if let Ok(text) = std::fs::read_to_string(&summary) {
                // a finished run is whole: readable summary, the reference blob
                serde_json::from_str::<serde_json::Value>(&text).unwrap();
                assert_eq!(
                    policy(&th_out, r).unwrap(),
                    policy(&th_ref, r).unwrap(),
                    "{r}"
                );
                c.checks += 2;
            }
        }
    }
    let missing = runs
        .iter()
        .filter(|r| !th_out.join("runs").join(r).join("summary.json").is_file())
        .count();
    let o = th(&th_out).stdout(Stdio::piped()).output().unwrap();
    assert!(o.status.success());
    // "4 of 4 runs done (K now, ...)": only the unfinished runs were trained
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains(&format!("4 of 4 runs done ({missing} now")),
        "{missing}: {text}"
    );
    c.checks += 1;
    for r in runs {
        assert_eq!(
            policy(&th_out, r).unwrap(),
            policy(&th_ref, r).unwrap(),
            "{r} after reruns"
        );
        c.checks += 1;
    }

    eprintln!(
        "uninterrupted: novelty-demo {:.2} s, treasure-hunt {:.2} s; novelty-demo kills left the old result {} times, a new complete one {} times",
        t_demo.as_secs_f64(),
        t_th.as_secs_f64(),
        outcomes[0],
        outcomes[1]
    );
    eprintln!(
        "crash consistency: {} trials (20 novelty-demo, 15 export, 15 treasure-hunt), {} invariant checks, 0 failures",
        c.trials, c.checks
    );
    assert_eq!(c.trials, 50);
}

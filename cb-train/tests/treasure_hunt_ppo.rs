//! PPO on Treasure Hunt: configuration, each exploration bonus on a tiny
//! case, a whole (tiny) run with its files, and the experiment's resume.
//!
//! (Over 400 lines: one test per PPO property sharing the tiny settings
//! and helpers at the top; split, each file would repeat them.)

use cb_train::rl::config::{ActorKind, RlConfig};
use cb_train::rl::experiment::{self, ExperimentConfig};
use cb_train::rl::exploration::{Batch, Method};
use cb_train::rl::gradcam;
use cb_train::rl::ppo::{self, RunSpec};
use treasure_hunt::{Onset, StepInfo, VecWorld};

/// A 4 x 4 board of 3-pixel cells (12 x 12 frames), tiny networks, short
/// rollouts: fast enough for a debug-profile test.
fn tiny() -> RlConfig {
    RlConfig::from_toml(
        r#"
        [world]
        grid = 4
        cell_px = 3
        episode_steps = 16
        [world.boxes]
        size_px = 3
        [ppo]
        envs = 2
        rollout = 8
        minibatches = 2
        epochs = 2
        total_steps = 32
        obs_norm_steps = 4
        [bonus]
        latent = 8
        features = 8
        proportion = 1.0
        lr = 3e-3
        [net]
        convs = [4]
        dense = 8
        "#,
    )
    .unwrap()
}

/// 16 transitions from a scripted walk.
struct Rollout {
    obs: Vec<f32>,
    next: Vec<f32>,
    actions: Vec<usize>,
    returns: Vec<f32>,
}

fn rollout(cfg: &RlConfig) -> Rollout {
    let mut w = VecWorld::new(cfg.world, 2, 5, 1).unwrap();
    let len = cfg.world.obs_len();
    let mut obs = vec![0.0; 2 * len];
    w.observe(&mut obs).unwrap();
    let mut info = vec![StepInfo::default(); 2];
    let mut r = Rollout {
        obs: Vec::new(),
        next: Vec::new(),
        actions: Vec::new(),
        returns: Vec::new(),
    };
    let mut next = vec![0.0; 2 * len];
    for t in 0..8 {
        let a = vec![t % 5, (t + 2) % 5];
        w.step(&a, &mut next, &mut info).unwrap();
        r.obs.extend_from_slice(&obs);
        r.next.extend_from_slice(&next);
        r.actions.extend_from_slice(&a);
        r.returns.extend([t as f32 * 0.5, 1.0]);
        obs.clone_from(&next);
    }
    r
}

/// Observation statistics of the rollout's frames, and its frames `x_t` and
/// `x_{t+1}` normalised by them (clip 5).
fn normalised(r: &Rollout, side: usize) -> (cb_train::obs_stats::ObsStats, Vec<f32>, Vec<f32>) {
    let mut stats = cb_train::obs_stats::ObsStats::new(side * side);
    stats.update(&r.obs);
    let (norm, next_norm) = (stats.normalise(&r.obs, 5.0), stats.normalise(&r.next, 5.0));
    (stats, norm, next_norm)
}

fn batch<'a>(r: &'a Rollout, norm: &'a [f32], next_norm: &'a [f32], side: usize) -> Batch<'a> {
    Batch {
        obs: &r.obs,
        next_obs: &r.next,
        obs_norm: norm,
        next_norm,
        actions: &r.actions,
        ext_returns: &r.returns,
        side,
    }
}

#[test]
fn config_reads_partial_toml_and_rejects_bad_values() {
    let cfg = tiny();
    assert_eq!(cfg.world.grid, 4);
    assert_eq!(cfg.ppo.gamma_ext, 0.999, "unset keys keep their defaults");
    let text = cfg.to_toml().unwrap();
    assert_eq!(RlConfig::from_toml(&text).unwrap(), cfg, "TOML round trip");
    for bad in [
        "[ppo]\nenvs = 0",
        "[ppo]\ngamma_ext = 1.0",
        "[ppo]\nlr = -1.0",
        "[bonus]\nproportion = 0.0",
        "[world]\ngrid = 1",
        "[net]\nconvs = []",
        "[ppo]\nunknown_key = 3",
        "[ppo]\nenvs = \"many\"",
        "not toml at all [",
    ] {
        assert!(RlConfig::from_toml(bad).is_err(), "{bad:?} was accepted");
    }
    // a settings table that names only some of its keys keeps the others
    let partial = RlConfig::from_toml("[bonus.simhash]\nbits = 32").unwrap();
    assert_eq!(partial.bonus.simhash.bits, 32);
    assert_eq!(
        partial.bonus.simhash.cell,
        RlConfig::default().bonus.simhash.cell
    );
    let missing = std::path::Path::new("/nonexistent/cb-config.toml");
    assert!(RlConfig::from_toml_file(missing).is_err());
}

#[test]
fn each_bonus_scores_a_tiny_rollout_and_the_learnt_ones_learn() {
    let cfg = tiny();
    let side = cfg.world.image_side();
    let r = rollout(&cfg);
    let (stats, norm, next_norm) = normalised(&r, side);
    let b = batch(&r, &norm, &next_norm, side);
    let all: Vec<usize> = (0..b.len()).collect();
    assert!(cb_train::rl::exploration::build(Method::CbMix, &cfg, 1).is_err());
    for method in Method::TREASURE_HUNT_ACCEPTED {
        let mut m = cb_train::rl::exploration::build(method, &cfg, 1).unwrap();
        assert_eq!(m.method(), method);
        let first = m.rewards(&b).unwrap();
        assert_eq!(first.len(), 16, "{method:?}");
        assert!(
            first.iter().all(|v| v.is_finite() && *v >= 0.0),
            "{method:?}: {first:?}"
        );
        match method {
            Method::None => assert!(first.iter().all(|&v| v == 0.0)),
            Method::SimHash => {
                // scoring counts the frames: the same rollout again scores lower
                let again = m.rewards(&b).unwrap();
                assert!(again.iter().zip(&first).all(|(a, f)| a < f), "{again:?}");
            }
            Method::Rnd
            | Method::Dynamics
            | Method::Cb
            | Method::CbStd
            | Method::CbNoKl
            | Method::CbSigma
            | Method::CbMix
            | Method::CbAgg => {
                let before = m.train_step(&b, &all).unwrap();
                let mut after = before;
                for _ in 0..60 {
                    m.rewards(&b).unwrap();
                    after = m.train_step(&b, &all).unwrap();
                }
                // CB-std's target is standardised (variance 1), so no part of
                // its loss is a mean the bias alone can fit: it falls slower.
                let (factor, start) = match method {
                    Method::CbStd => (0.9, 2.0),
                    _ => (0.5, f32::INFINITY),
                };
                assert!(
                    after < factor * before && before < start,
                    "{method:?}: loss {before} -> {after} on a fixed batch"
                );
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let files = m.export(&stats, dir.path()).unwrap();
        for f in &files {
            let bytes = std::fs::read(f).unwrap();
            cb_core::Model::from_bytes(&bytes).unwrap();
        }
        if matches!(method, Method::Cb | Method::CbSigma) {
            // cb-core's bonus (CB-sigma: its variance part) from the exported
            // blob equals the trainer's
            let bytes = std::fs::read(&files[0]).unwrap();
            let model = cb_core::Model::from_bytes(&bytes).unwrap();
            let mut scratch = vec![0.0; model.scratch_len()];
            let ours = m.rewards(&b).unwrap();
            for (i, frame) in r.next.chunks_exact(side * side).enumerate() {
                let posterior = model.posterior(frame, &mut scratch).unwrap();
                let core = if method == Method::Cb {
                    posterior.bonus
                } else {
                    posterior.kl_variance_part()
                };
                assert!(
                    (core - ours[i]).abs() <= 1e-3 * ours[i].abs().max(1.0),
                    "frame {i}: cb-core {core} vs trainer {}",
                    ours[i]
                );
            }
        }
    }
}

#[test]
fn a_tiny_run_writes_metrics_checkpoint_and_blobs() {
    let cfg = tiny();
    let dir = tempfile::tempdir().unwrap();
    let spec = RunSpec {
        method: Method::Cb,
        onset: Onset::LOCATION,
        seed: 3,
        out: dir.path().join("run"),
        progress: false,
    };
    let (summary, rows) = ppo::run(&cfg, &spec).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(summary.env_steps, 32);
    assert_eq!(rows[1].env_steps, 32);
    // 16-step episodes on 2 worlds, staggered by 8 steps: the second
    // world's first episode ends in the first 8-step rollout, the first
    // world's in the second
    assert_eq!((rows[0].episodes, rows[1].episodes), (1, 2));
    assert!(summary.final_return.is_finite());
    assert!((0.0..=1.0).contains(&summary.final_coverage));
    assert!(
        rows.iter()
            .all(|r| r.entropy > 0.0 && r.entropy <= 5f32.ln() + 1e-4)
    );
    let run = dir.path().join("run");
    for f in [
        "metrics.csv",
        "summary.json",
        "config.toml",
        "policy.cbnb",
        "compressor.cbnb",
    ] {
        assert!(run.join(f).exists(), "{f} missing");
    }
    assert!(run.join("checkpoint/meta.json").exists());
    // two updates: the early checkpoint is the first one's
    assert_eq!(ppo::early_updates(2), 1);
    assert!(run.join(ppo::EARLY_CHECKPOINT).join("meta.json").exists());
    let frames = gradcam::distracted_frames(&cfg.world, 16, 0).unwrap();
    let [early, late] = gradcam::run_summaries(&run, &frames);
    for c in [early.unwrap().unwrap(), late.unwrap().unwrap()] {
        assert!(c.frames <= 16 && c.area > 0.0 && c.area < 1.0, "{c:?}");
        assert!(c.frames == 0 || (0.0..=1.0).contains(&c.mass), "{c:?}");
    }
    let policy = std::fs::read(run.join("policy.cbnb")).unwrap();
    let model = cb_core::Model::from_bytes(&policy).unwrap();
    assert_eq!(model.input_len(), 144);
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "header and two updates");
    assert!(csv.starts_with("update,env_steps,"));
    // the recorded config reads back and carries the run's onset
    let recorded = RlConfig::from_toml_file(&run.join("config.toml")).unwrap();
    assert_eq!(recorded.world.onset, Onset::LOCATION);

    // deterministic: the same seed gives the same metrics
    let again = RunSpec {
        out: dir.path().join("again"),
        ..spec
    };
    let (_, rows2) = ppo::run(&cfg, &again).unwrap();
    let strip = |r: &ppo::UpdateRow| {
        [
            r.episode_return,
            r.items_per_1k,
            r.policy_loss,
            r.int_distracted,
            r.bonus_loss,
        ]
        .map(f32::to_bits)
    };
    assert_eq!(
        rows.iter().map(strip).collect::<Vec<_>>(),
        rows2.iter().map(strip).collect::<Vec<_>>()
    );
}

#[test]
fn the_experiment_resumes_and_refuses_other_settings() {
    let dir = tempfile::tempdir().unwrap();
    let exp = ExperimentConfig {
        rl: tiny(),
        methods: vec![Method::None, Method::SimHash],
        onsets: vec![Onset::MOVEMENT],
        seeds: vec![0, 1],
        max_memory_mib: 8192,
        format: experiment::FORMAT,
    };
    let first = experiment::run(&exp, dir.path(), 2, false).unwrap();
    assert_eq!((first.total, first.run_now), (4, 4));
    assert!(first.table.contains("| sim-hash | 2 |"), "{}", first.table);
    // every table row has as many cells as its table's header
    let mut tables: Vec<Vec<usize>> = Vec::new();
    let mut in_table = false;
    for l in first.table.lines() {
        if l.starts_with('|') {
            if !in_table {
                tables.push(Vec::new());
            }
            tables.last_mut().unwrap().push(l.matches('|').count());
        }
        in_table = l.starts_with('|');
    }
    assert_eq!(
        tables.len(),
        4,
        "reference, results, novelty and Grad-CAM tables: {tables:?}"
    );
    assert!(
        first.table.contains("distraction mass, early"),
        "{}",
        first.table
    );
    assert!(
        first.table.contains("| scripted explorer |"),
        "{}",
        first.table
    );
    assert!(
        tables
            .iter()
            .all(|t| t.len() >= 3 && t.iter().all(|&w| w == t[0])),
        "{tables:?}"
    );
    assert!(dir.path().join("report.md").exists());
    assert!(dir.path().join("results.csv").exists());
    assert!(dir.path().join("curves-movement.png").exists());
    let fig6 = std::fs::read(dir.path().join("gradcam-movement.png")).unwrap();
    assert_eq!(&fig6[1..4], b"PNG", "the Fig. 6 panels");
    assert!(first.table.contains("](gradcam-movement.png)"));
    let listed = experiment::report_only(&exp, dir.path()).unwrap();
    assert_eq!((listed.run_now, listed.summaries.len()), (0, 4));
    assert!(experiment::report_only(&exp, &dir.path().join("nothing")).is_err());
    let second = experiment::run(&exp, dir.path(), 2, false).unwrap();
    assert_eq!(second.run_now, 0, "finished runs are skipped");
    std::fs::remove_dir_all(dir.path().join("runs/movement-none-s1")).unwrap();
    let third = experiment::run(&exp, dir.path(), 1, false).unwrap();
    assert_eq!(third.run_now, 1);
    assert_eq!(
        third.summaries["movement-none-s1"].final_return,
        first.summaries["movement-none-s1"].final_return,
        "a rerun cell is identical"
    );
    let mut other = exp.clone();
    other.rl.ppo.lr = 5e-4;
    assert!(experiment::run(&other, dir.path(), 1, false).is_err());
    assert!(experiment::run(&exp, dir.path(), 0, false).is_err());
    // a damaged checkpoint costs its Grad-CAM, not the report
    std::fs::write(
        dir.path()
            .join("runs/movement-none-s0/checkpoint/model.bpk"),
        b"x",
    )
    .unwrap();
    let damaged = experiment::report_only(&exp, dir.path()).unwrap();
    assert!(
        damaged
            .table
            .contains("Grad-CAM skipped, a checkpoint did not load"),
        "{}",
        damaged.table
    );
    assert!(
        damaged.table.contains("](gradcam-movement.png)"),
        "the other runs' panels are still drawn"
    );
    let mut static_only = exp.clone();
    static_only.methods = vec![Method::CbMix];
    assert!(
        static_only.validate().is_err(),
        "a static reading is not a PPO method"
    );
}

#[test]
fn the_documented_config_file_is_the_default() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/treasure-hunt.toml");
    assert_eq!(
        RlConfig::from_toml_file(&path).unwrap(),
        RlConfig::default()
    );
}

/// The probe configs under `configs/` load (no misspelt key slips through as
/// a default) and each changes the defaults.
#[test]
fn every_probe_config_file_loads_and_changes_something() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mut probes = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !name.starts_with("treasure-hunt-") || !name.ends_with(".toml") {
            continue;
        }
        let cfg = RlConfig::from_toml_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_ne!(cfg, RlConfig::default(), "{name} changes nothing");
        probes += 1;
    }
    assert!(probes >= 2, "found {probes} probe configs");
}

/// The surrogate pushes probability towards actions with positive advantage,
/// the clip stops the push at `1 + clip`, and the value heads fit targets.
#[test]
fn the_ppo_objective_moves_the_policy_the_right_way() {
    use burn::optim::{AdamConfig, GradientsParams};
    use cb_train::rl::surrogate::{Minibatch, losses};
    use rand::{Rng, SeedableRng};
    let cfg = tiny();
    let device = cb_train::train::training_device();
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    let side = cfg.world.image_side();
    let b = 40;
    let frames: Vec<f32> = (0..b * side * side).map(|_| rng.random::<f32>()).collect();
    let actions: Vec<usize> = (0..b).map(|i| i % 5).collect();
    let advantages: Vec<f32> = actions
        .iter()
        .map(|&a| if a == 3 { 1.0 } else { -0.25 })
        .collect();
    let probe = |net: &cb_train::model::CbNet| {
        // mean probability of action 3 = ratio with logp_old = 0 on action-3 rows
        let mb = Minibatch {
            frames: frames.clone(),
            side,
            actions: vec![3; b],
            logp_old: vec![0.0; b],
            advantages: vec![0.0; b],
            ret_ext: vec![0.0; b],
            ret_int: vec![0.0; b],
        };
        let l = losses(net, None, &mb, &cfg.ppo, &device).unwrap();
        l.ratios.iter().sum::<f32>() / b as f32
    };
    let mut net = cb_train::rl::policy::policy_net(&cfg, &device, 4).unwrap();
    let logp_now: Vec<f32> = {
        let mb = Minibatch {
            frames: frames.clone(),
            side,
            actions: actions.clone(),
            logp_old: vec![0.0; b],
            advantages: vec![0.0; b],
            ret_ext: vec![0.0; b],
            ret_int: vec![0.0; b],
        };
        let l = losses(&net, None, &mb, &cfg.ppo, &device).unwrap();
        l.ratios.iter().map(|r| r.ln()).collect()
    };
    // The clip, exactly: ratio 1.5 on positive advantages counts as 1.1,
    // ratio 0.5 on negative ones as 0.9 (clip 0.1).
    let skewed = Minibatch {
        frames: frames.clone(),
        side,
        actions: actions.clone(),
        logp_old: logp_now
            .iter()
            .zip(&advantages)
            .map(|(l, &a)| {
                if a > 0.0 {
                    l - 1.5f32.ln()
                } else {
                    l - 0.5f32.ln()
                }
            })
            .collect(),
        advantages: advantages.clone(),
        ret_ext: vec![0.0; b],
        ret_int: vec![0.0; b],
    };
    let l = losses(&net, None, &skewed, &cfg.ppo, &device).unwrap();
    let want = -advantages
        .iter()
        .map(|&a| if a > 0.0 { 1.1 * a } else { 0.9 * a })
        .sum::<f32>()
        / b as f32;
    let got = cb_train::train::scalar(l.policy);
    assert!(
        (got - want).abs() < 1e-4,
        "clipped surrogate {got} vs {want}"
    );

    // Unclipped training raises the probability of the advantaged action and
    // fits the value heads.
    let start = probe(&net);
    let mb = Minibatch {
        frames: frames.clone(),
        side,
        actions: actions.clone(),
        logp_old: logp_now,
        advantages: advantages.clone(),
        ret_ext: vec![2.0; b],
        ret_int: vec![-1.0; b],
    };
    let mut p = cfg.ppo;
    p.clip = 10.0;
    p.entropy = 0.0;
    let mut optim = AdamConfig::new().init();
    let first = losses(&net, None, &mb, &p, &device).unwrap();
    let first_value = cb_train::train::scalar(first.value.clone());
    assert!(
        first.ratios.iter().all(|r| (r - 1.0).abs() < 1e-4),
        "ratio 1 at the start"
    );
    let mut last = first;
    for _ in 0..60 {
        let grads = GradientsParams::from_grads(last.total.backward(), &net);
        net = optim.step(3e-3, net, grads);
        last = losses(&net, None, &mb, &p, &device).unwrap();
    }
    let end = probe(&net);
    assert!(
        cb_train::train::scalar(last.value.clone()) < 0.2 * first_value,
        "value heads fit their targets"
    );
    assert!(end > start + 0.15, "P(right) {start} -> {end}");
}

#[test]
fn the_speed_bench_times_ppo_alone_first_and_each_bonus() {
    use cb_train::conv_gemm::ConvKernel;
    use cb_train::rl::bench::Setup;
    let dir = tempfile::tempdir().unwrap();
    let setups = [
        Setup {
            actor: ActorKind::CbCore,
            conv: ConvKernel::Gemm,
            bonus_thread: true,
        },
        Setup {
            actor: ActorKind::Burn,
            conv: ConvKernel::Burn,
            bonus_thread: false,
        },
    ];
    let speeds =
        cb_train::rl::bench::bench(&tiny(), &[Method::Cb], &setups, 1, 2, dir.path()).unwrap();
    let names: Vec<(&str, ActorKind, ConvKernel)> = speeds
        .iter()
        .map(|s| (s.method.as_str(), s.actor, s.conv))
        .collect();
    assert_eq!(
        names,
        [
            ("none", ActorKind::CbCore, ConvKernel::Gemm),
            ("cb", ActorKind::CbCore, ConvKernel::Gemm),
            ("none", ActorKind::Burn, ConvKernel::Burn),
            ("cb", ActorKind::Burn, ConvKernel::Burn)
        ]
    );
    // Each setup's PPO alone is its own baseline.
    assert_eq!((speeds[0].overhead, speeds[2].overhead), (1.0, 1.0));
    assert!(
        speeds
            .iter()
            .all(|s| s.rollout_share > 0.0 && s.rollout_share < 1.0)
    );
    assert!(
        speeds
            .iter()
            .all(|s| s.steps_per_sec > 0.0 && s.rounds.len() == 2)
    );
    assert!(
        speeds[1].overhead_within > 1.0,
        "CB spends time in its model"
    );
    assert!((speeds[0].overhead_within - 1.0).abs() < 0.05);
    assert!(cb_train::rl::bench::bench(&tiny(), &[Method::Cb], &setups, 0, 1, dir.path()).is_err());
    assert!(cb_train::rl::bench::bench(&tiny(), &[Method::Cb], &[], 1, 1, dir.path()).is_err());
    assert!(
        cb_train::rl::bench::bench(&tiny(), &[Method::CbMix], &setups, 1, 1, dir.path()).is_err(),
        "a static reading is refused before anything is timed"
    );
}

#[test]
fn settings_saved_before_a_key_existed_still_match_the_defaults() {
    // an experiment.json written before `bonus.normalise_target` existed must
    // still compare equal, so its finished runs are resumed, not refused
    let mut v = serde_json::to_value(RlConfig::default()).unwrap();
    v["bonus"]
        .as_object_mut()
        .unwrap()
        .remove("normalise_target");
    let old: RlConfig = serde_json::from_value(v).unwrap();
    assert_eq!(old, RlConfig::default());
}

#[test]
fn a_folder_from_before_the_conv_setting_resumes_only_with_burns_convolution() {
    let dir = tempfile::tempdir().unwrap();
    let exp = ExperimentConfig {
        rl: tiny(),
        methods: vec![Method::None],
        onsets: vec![Onset::MOVEMENT],
        seeds: vec![0],
        max_memory_mib: 8192,
        format: experiment::FORMAT,
    };
    // an experiment.json as written before `net.conv` existed
    let mut v = serde_json::to_value(&exp).unwrap();
    v["rl"]["net"].as_object_mut().unwrap().remove("conv");
    std::fs::write(dir.path().join("experiment.json"), v.to_string()).unwrap();
    let refused = experiment::run(&exp, dir.path(), 1, false);
    assert!(refused.is_err(), "gemm runs would mix with burn-conv ones");
    let mut burn = exp.clone();
    burn.rl.net.conv = cb_train::conv_gemm::ConvKernel::Burn;
    std::fs::write(dir.path().join("experiment.json"), v.to_string()).unwrap();
    assert!(experiment::run(&burn, dir.path(), 1, false).is_ok());
    let mut both = exp.clone();
    both.methods = vec![Method::Cb, Method::CbStd];
    both.rl.bonus.normalise_target = true;
    assert!(both.validate().is_err(), "cb would be cb-std");
}

#[test]
fn a_normalised_cb_target_makes_training_blind_to_the_return_scale() {
    let side = tiny().world.image_side();
    let r = rollout(&tiny());
    let (_, norm, next_norm) = normalised(&r, side);
    let scaled = Rollout {
        obs: r.obs.clone(),
        next: r.next.clone(),
        actions: r.actions.clone(),
        returns: r.returns.iter().map(|y| 100.0 * y + 7.0).collect(),
    };
    let all: Vec<usize> = (0..16).collect();
    let losses = |normalise: bool, ro: &Rollout| {
        let mut cfg = tiny();
        cfg.bonus.normalise_target = normalise;
        let b = batch(ro, &norm, &next_norm, side);
        let mut m = cb_train::rl::exploration::build(Method::Cb, &cfg, 1).unwrap();
        (0..5)
            .map(|_| {
                m.rewards(&b).unwrap();
                m.train_step(&b, &all).unwrap()
            })
            .collect::<Vec<f32>>()
    };
    let (a, b) = (losses(true, &r), losses(true, &scaled));
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() <= 1e-3 * x.abs().max(1.0), "{a:?} vs {b:?}");
    }
    let (raw_a, raw_b) = (losses(false, &r), losses(false, &scaled));
    assert!(
        raw_b[0] > 100.0 * raw_a[0],
        "raw targets: {raw_a:?} vs {raw_b:?}"
    );
}

#[test]
fn cb_agg_scores_the_frames_it_has_kept_lowest_and_starts_at_cbs_bonus() {
    let cfg = tiny();
    let side = cfg.world.image_side();
    let r = rollout(&cfg);
    let (_, norm, next_norm) = normalised(&r, side);
    // one rollout of 16 copies of the first frame, one of 16 copies of the last
    let len = side * side;
    let copies =
        |frames: &[f32], at: usize| -> Vec<f32> { frames[at * len..(at + 1) * len].repeat(16) };
    let (seen, unseen) = (copies(&next_norm, 0), copies(&next_norm, 15));
    assert_ne!(seen, unseen);
    let (seen_b, unseen_b) = (
        batch(&r, &norm, &seen, side),
        batch(&r, &norm, &unseen, side),
    );
    let cb = cb_train::rl::exploration::build(Method::Cb, &cfg, 3).unwrap();
    let mut agg = cb_train::rl::exploration::build(Method::CbAgg, &cfg, 3).unwrap();
    // nothing kept yet: the marginal is the prior, CB's own bonus
    assert_eq!(agg.score(&seen_b).unwrap(), cb.score(&seen_b).unwrap());
    // after the copies are kept, r(Z) is that one posterior: KL 0 to it, and
    // more for a frame whose posterior differs
    agg.rewards(&seen_b).unwrap();
    let (low, high) = (agg.score(&seen_b).unwrap(), agg.score(&unseen_b).unwrap());
    assert!(low.iter().all(|v| v.abs() < 1e-5), "{low:?}");
    assert!(high.iter().all(|&v| v > 1e-3), "{high:?}");
    // scoring keeps nothing; a second rollout of the other frame does
    assert_eq!(agg.score(&unseen_b).unwrap(), high);
    agg.rewards(&unseen_b).unwrap();
    let after = agg.score(&unseen_b).unwrap();
    assert!(
        after.iter().zip(&high).all(|(a, h)| a < h),
        "{after:?} vs {high:?}"
    );
}

#[test]
fn rnds_predictor_can_have_more_dense_layers_than_its_target() {
    let mut cfg = tiny();
    cfg.bonus.rnd_predictor_extra = 2;
    cfg.bonus.rnd_predictor_width = 16;
    let side = cfg.world.image_side();
    let r = rollout(&cfg);
    let (stats, norm, next_norm) = normalised(&r, side);
    let b = batch(&r, &norm, &next_norm, side);
    let all: Vec<usize> = (0..b.len()).collect();
    let mut m = cb_train::rl::exploration::build(Method::Rnd, &cfg, 1).unwrap();
    let before = m.train_step(&b, &all).unwrap();
    let mut after = before;
    for _ in 0..60 {
        after = m.train_step(&b, &all).unwrap();
    }
    assert!(after < 0.5 * before, "loss {before} -> {after}");
    let dir = tempfile::tempdir().unwrap();
    let files = m.export(&stats, dir.path()).unwrap();
    let layers = |i: usize| {
        let bytes = std::fs::read(&files[i]).unwrap();
        let model = cb_core::Model::from_bytes(&bytes).unwrap();
        let arch = model.architecture();
        (arch.layers.len(), arch.heads.value_outputs)
    };
    // predictor, then target: four more layers (two dense, two ReLU), one head
    let ((p, p_head), (t, t_head)) = (layers(0), layers(1));
    assert_eq!((p, p_head), (t + 4, t_head));
    // the setting is checked
    for bad in [
        "[bonus]\nrnd_predictor_extra = 9",
        "[bonus]\nrnd_predictor_width = 0",
        "[bonus]\naggregate_frames = 0",
        "[bonus]\naggregate_frames = 2001",
    ] {
        assert!(RlConfig::from_toml(bad).is_err(), "{bad}");
    }
}

#[test]
fn dynamics_can_train_the_encoder_of_x_t() {
    let side = tiny().world.image_side();
    let r = rollout(&tiny());
    let (stats, norm, next_norm) = normalised(&r, side);
    let b = batch(&r, &norm, &next_norm, side);
    let all: Vec<usize> = (0..b.len()).collect();
    let run = |trained: bool| {
        let mut cfg = tiny();
        cfg.bonus.dynamics_trained_encoder = trained;
        let mut m = cb_train::rl::exploration::build(Method::Dynamics, &cfg, 1).unwrap();
        let first = m.rewards(&b).unwrap();
        let mut losses = Vec::new();
        for _ in 0..40 {
            m.rewards(&b).unwrap();
            losses.push(m.train_step(&b, &all).unwrap());
        }
        let dir = tempfile::tempdir().unwrap();
        (first, losses, m.export(&stats, dir.path()).unwrap().len())
    };
    let (random, random_losses, random_files) = run(false);
    let (trained, trained_losses, trained_files) = run(true);
    // another network reads x_t, so the untrained bonus already differs
    assert_ne!(random, trained);
    // both learn; the trained encoder exports as a second blob
    for l in [&random_losses, &trained_losses] {
        assert!(l[39] < 0.5 * l[0], "{l:?}");
    }
    assert_eq!((random_files, trained_files), (1, 2));
}

#[test]
fn a_config_that_needs_too_much_memory_is_refused_before_allocating() {
    for (text, want) in [
        ("[net]\nconvs = [65535, 65535]", "parameters"),
        (
            "[ppo]\nenvs = 20000000\ntotal_steps = 100000000000",
            "minibatches",
        ),
    ] {
        let mut exp = ExperimentConfig::standard(RlConfig::from_toml(text).unwrap());
        exp.methods = vec![Method::None];
        let dir = tempfile::tempdir().unwrap();
        let e = experiment::run(&exp, dir.path(), 1, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("MiB") && e.contains(want), "{text}: {e}");
        // the limit is the user's to raise; the estimate is not the refusal
        assert!(
            RlConfig::from_toml(text)
                .unwrap()
                .check_memory(u64::MAX, 1)
                .is_ok()
        );
    }
    let e = RlConfig::from_toml(&format!("[ppo]\nenvs = {}\nrollout = 4", usize::MAX / 2))
        .unwrap_err()
        .to_string();
    assert!(e.contains("overflows"), "{e}");
}

#[test]
fn duplicates_in_the_grid_run_once_and_a_second_process_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let exp = ExperimentConfig {
        rl: tiny(),
        methods: vec![Method::None, Method::None],
        onsets: vec![Onset::MOVEMENT, Onset::MOVEMENT],
        seeds: vec![0, 0],
        max_memory_mib: 8192,
        format: experiment::FORMAT,
    };
    assert_eq!(exp.runs().len(), 1);
    let out = experiment::run(&exp, dir.path(), 2, false).unwrap();
    assert_eq!((out.total, out.run_now), (1, 1));
    // while another holder has the folder's lock, a run is refused at once
    let _held = cb_train::out_lock::OutLock::folder(dir.path()).unwrap();
    let e = experiment::run(&exp, dir.path(), 1, false).unwrap_err();
    assert!(e.to_string().contains("in use by another"), "{e}");
}

#[test]
fn a_run_in_which_no_episode_ends_reads_back_and_is_not_retrained() {
    let mut rl = tiny();
    rl.world.episode_steps = 1000; // 32 steps per run: no episode ends
    let exp = ExperimentConfig {
        rl,
        methods: vec![Method::None],
        onsets: vec![Onset::MOVEMENT],
        seeds: vec![0],
        max_memory_mib: 8192,
        format: experiment::FORMAT,
    };
    let dir = tempfile::tempdir().unwrap();
    let first = experiment::run(&exp, dir.path(), 1, false).unwrap();
    assert!(first.summaries["movement-none-s0"].final_return.is_nan());
    let again = experiment::run(&exp, dir.path(), 1, false).unwrap();
    assert_eq!(again.run_now, 0, "a NaN summary is a finished run");
}

#[test]
fn every_method_gives_the_same_blobs_with_one_or_two_workers() {
    let exp = ExperimentConfig {
        rl: tiny(),
        methods: vec![Method::Dynamics, Method::Cb, Method::Rnd],
        onsets: vec![Onset::MOVEMENT],
        seeds: vec![0],
        max_memory_mib: 8192,
        format: experiment::FORMAT,
    };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    experiment::run(&exp, a.path(), 1, false).unwrap();
    experiment::run(&exp, b.path(), 2, false).unwrap();
    for run in ["movement-dynamics-s0", "movement-cb-s0", "movement-rnd-s0"] {
        let read = |d: &std::path::Path| {
            std::fs::read(d.join("runs").join(run).join("policy.cbnb")).unwrap()
        };
        assert_eq!(read(a.path()), read(b.path()), "{run}");
    }
}

#[test]
fn training_the_bonus_on_its_own_thread_changes_nothing_but_the_time() {
    for method in [Method::Cb, Method::Rnd] {
        let dir = tempfile::tempdir().unwrap();
        let run = |thread: bool| {
            let mut cfg = tiny();
            cfg.ppo.bonus_thread = thread;
            let spec = RunSpec {
                method,
                onset: Onset::MOVEMENT,
                seed: 2,
                out: dir.path().join(format!("thread-{thread}")),
                progress: false,
            };
            let (_, rows) = ppo::run(&cfg, &spec).unwrap();
            let bits: Vec<[u32; 4]> = rows
                .iter()
                .map(|r| {
                    [r.policy_loss, r.bonus_loss, r.int_clean, r.probe_bonus].map(f32::to_bits)
                })
                .collect();
            let blob = |f: &str| std::fs::read(spec.out.join(f)).unwrap();
            let model = if method == Method::Cb {
                "compressor.cbnb"
            } else {
                "rnd-predictor.cbnb"
            };
            (bits, blob("policy.cbnb"), blob(model))
        };
        let (inline, threaded) = (run(false), run(true));
        assert!(
            inline.0.iter().any(|r| r[1] != 0),
            "{method}: the bonus model trained"
        );
        assert_eq!(inline, threaded, "{method}");
    }
}

#[test]
fn the_cb_core_actor_takes_the_burn_actors_actions() {
    use cb_train::rl::ppo::rollout::{Actor, collect};
    use rand::SeedableRng;
    let cfg = tiny();
    let net = cb_train::rl::policy::policy_net(&cfg, &burn::prelude::Device::flex(), 3).unwrap();
    let blob = cb_train::export::to_blob(
        &net,
        &cb_train::obs_stats::ObsStats::new(cfg.world.obs_len()),
        cb_core::blob::Preprocess::default(),
    )
    .unwrap()
    .to_bytes()
    .unwrap();
    let run = |mut actor: Actor<'_>| {
        let mut envs = VecWorld::new(cfg.world, 2, 11, 1).unwrap();
        let mut obs = vec![0.0; 2 * cfg.world.obs_len()];
        envs.observe(&mut obs).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        collect(&mut actor, &mut envs, &mut obs, 24, &mut rng).unwrap()
    };
    let device = burn::prelude::Device::flex();
    let core = run(Actor::core(&blob).unwrap());
    let burn = run(Actor::Burn {
        net: &net,
        device: &device,
    });
    assert_eq!(core.actions, burn.actions);
    assert_eq!(core.frames, burn.frames);
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
    assert!(close(&core.logp_old, &burn.logp_old));
    assert!(close(&core.v_ext, &burn.v_ext) && close(&core.v_int, &burn.v_int));
    assert!(close(&core.last_ext, &burn.last_ext));
    // The rollout records where the agent is and whether the item shows.
    assert_eq!(core.cells.len(), core.actions.len());
    assert_eq!(core.item_visible.len(), core.actions.len());
}

/// Grad-CAM's map: the trunk split at its Flatten computes the same
/// features, a policy head of zeros attributes nothing, and a random policy's
/// maps are non-negative and cover the frame.
#[test]
fn grad_cam_splits_the_trunk_exactly_and_attributes_only_what_the_logit_uses() {
    use burn::prelude::*;
    let cfg = tiny();
    let device = cb_train::train::training_device();
    let net = cb_train::rl::policy::policy_net(&cfg, &device, 5).unwrap();
    let frames = gradcam::distracted_frames(&cfg.world, 6, 1).unwrap();
    let side = frames.side;
    let x = Tensor::<4>::from_data(
        TensorData::new(frames.frames.clone(), [6, 1, side, side]),
        &device,
    );
    let whole: Vec<f32> = net
        .features(x.clone())
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    let split: Vec<f32> = net
        .features_from_maps(net.conv_maps(x))
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert_eq!(whole, split);

    let cams = gradcam::grad_cam(&net, &frames.frames, side).unwrap();
    assert_eq!(cams.len(), 6);
    assert!(cams.iter().all(|c| c.len() == side * side));
    assert!(cams.iter().flatten().all(|v| v.is_finite() && *v >= 0.0));
    assert!(
        cams.iter().flatten().any(|v| *v > 0.0),
        "a random policy attends somewhere"
    );

    let mut blind = net.clone();
    let head = blind.policy.take().unwrap();
    let zeros = head.weight.val().zeros_like();
    let mut head = head;
    head.weight = burn::module::Param::from_tensor(zeros);
    blind.policy = Some(head);
    let cams = gradcam::grad_cam(&blind, &frames.frames, side).unwrap();
    assert!(
        cams.iter().flatten().all(|v| *v == 0.0),
        "no weight, no attribution"
    );
    let s = gradcam::summarise(&blind, &frames).unwrap();
    assert_eq!(s.frames, 0);
    assert!(gradcam::grad_cam(&net, &frames.frames[1..], side).is_err());
}

#[test]
fn a_critic_takes_its_values_off_the_policys_weights() {
    use cb_train::rl::config::CriticKind;
    let dir = tempfile::tempdir().unwrap();
    let seed = 3;
    let run = |critic: CriticKind| {
        let mut cfg = tiny();
        cfg.ppo.critic = critic;
        let spec = RunSpec {
            method: Method::Cb,
            onset: Onset::MOVEMENT,
            seed,
            out: dir.path().join(format!("critic-{critic:?}")),
            progress: false,
        };
        let (_, rows) = ppo::run(&cfg, &spec).unwrap();
        assert!(
            rows.iter().all(|r| r.value_loss.is_finite())
                && rows.iter().any(|r| r.value_loss > 0.0),
            "{critic:?}: the values are fitted"
        );
        let bytes = std::fs::read(spec.out.join("policy.cbnb")).unwrap();
        let blob = cb_blob::OwnedBlob::from_bytes(&bytes).unwrap();
        let w = |name: &str| blob.tensor(name).unwrap().data.clone();
        // the value head's [features, 2] weights, column by column
        let v = w("value.weight");
        let column = |c: usize| v.iter().skip(c).step_by(2).copied().collect::<Vec<f32>>();
        (column(0), column(1), w("policy.weight"))
    };
    let fresh =
        cb_train::rl::policy::policy_net(&tiny(), &cb_train::train::training_device(), seed)
            .unwrap();
    let weights = |l: &Option<burn::nn::Linear>| {
        l.as_ref()
            .unwrap()
            .weight
            .val()
            .into_data()
            .try_into_vec::<f32>()
            .unwrap()
    };
    let fresh_value = weights(&fresh.value);
    let fresh_column = |c: usize| {
        fresh_value
            .iter()
            .skip(c)
            .step_by(2)
            .copied()
            .collect::<Vec<f32>>()
    };
    let (ext0, int0) = (fresh_column(0), fresh_column(1));
    let fresh_policy = weights(&fresh.policy);
    // every policy learns; the policy's value head moves only where it
    // computes a value
    let (ext, int, policy) = run(CriticKind::Shared);
    assert_ne!(policy, fresh_policy);
    assert_ne!(ext, ext0);
    assert_ne!(int, int0);
    let (ext, int, policy) = run(CriticKind::Separate);
    assert_ne!(policy, fresh_policy);
    assert_eq!((&ext, &int), (&ext0, &int0));
    let (ext, int, policy) = run(CriticKind::Intrinsic);
    assert_ne!(policy, fresh_policy);
    assert_ne!(ext, ext0);
    assert_eq!(int, int0);
}

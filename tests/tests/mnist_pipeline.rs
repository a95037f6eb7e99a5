//! End to end on real MNIST: load the IDX files, train CB with digit 7 made
//! rare, export, score held-out digits with cb-core (the rare digit must score
//! higher than the common one), and re-export the saved checkpoint to the same
//! bytes.
//!
//! Data from `CB_MNIST_DIR` (default `data/mnist` in the repository, which
//! `data fetch` fills). Without it the test says so and passes, unless `CB_REQUIRE_DATA=1`
//! (CI sets it), where a missing directory fails.

use std::path::PathBuf;

use burn::prelude::*;
use cb_core::blob::Preprocess;
use cb_train::data::idx;
use cb_train::novelty_demo::{DemoConfig, run};
use cb_train::train::TrainConfig;

fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("CB_MNIST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/mnist"));
    if dir.exists() {
        Some(dir)
    } else if std::env::var("CB_REQUIRE_DATA").as_deref() == Ok("1") {
        panic!("MNIST not found at {} (CB_REQUIRE_DATA=1)", dir.display());
    } else {
        eprintln!(
            "skipping: MNIST not found at {}; set CB_MNIST_DIR",
            dir.display()
        );
        None
    }
}

#[test]
fn mnist_loads_with_the_documented_first_labels() {
    let Some(dir) = data_dir() else { return };
    let d = idx::load_dir(&dir).unwrap();
    assert_eq!(d.train.images.count, 60_000);
    assert_eq!(d.test.images.count, 10_000);
    assert_eq!((d.train.images.rows, d.train.images.cols), (28, 28));
    assert_eq!(&d.train.labels[..10], &[5, 0, 4, 1, 9, 2, 1, 3, 1, 4]);
}

#[test]
fn rare_digit_scores_higher_and_the_checkpoint_reexports_identically() {
    let Some(dir) = data_dir() else { return };
    let out = tempfile::tempdir().unwrap();
    let cfg = DemoConfig {
        data_dir: dir,
        out: out.path().to_path_buf(),
        rare: 7,
        common: 1,
        retain: 0.02,
        train_size: 8000,
        train: TrainConfig {
            epochs: 2,
            progress: false,
            ..TrainConfig::default()
        },
        resume: None,
        // this test checks the pipeline; the demo's own pass mark is
        // checked by running the command
        min_auroc: 0.0,
    };
    let r = run(&cfg).unwrap();
    assert!(r.rare_kl > r.common_kl, "{r:?}");
    assert!(
        (1..=10).contains(&r.rare_rank) && (0.0..=1.0).contains(&r.auroc),
        "{r:?}"
    );
    println!("rare {:.2} vs common {:.2} nats", r.rare_kl, r.common_kl);

    let device = Device::flex();
    let (net, _, meta) = cb_train::checkpoint::load(
        &out.path().join("checkpoint"),
        burn::optim::AdamConfig::new().init(),
        &device,
    )
    .unwrap();
    let pre = Preprocess {
        pixel_scale: 1.0 / 255.0,
        clip: meta.clip,
    };
    let again = cb_train::export::to_blob(&net, &meta.obs_stats, pre)
        .unwrap()
        .to_bytes()
        .unwrap();
    let written = std::fs::read(out.path().join("compressor.cbnb")).unwrap();
    assert_eq!(again, written);

    // int8: calibrated on 500 training images, scored on 2,000 held-out test
    // images; the targets are a rank correlation >= 0.99, the
    // integer-only bonus within 1% of the dequantised one, and at most 30% of
    // the f32 blob's size.
    let f32_blob = cb_train::export::to_blob(&net, &meta.obs_stats, pre).unwrap();
    let (int8, report) =
        cb_train::quant_export::quantise_and_report(&f32_blob, &cfg.data_dir, 500, 2000).unwrap();
    println!("int8 report: {report:?}");
    assert!(report.spearman >= 0.99, "{report:?}");
    assert!(report.spearman_fixed >= 0.99, "{report:?}");
    assert!(report.fixed_max_rel_error < 0.01, "{report:?}");
    assert!(report.size_ratio <= 0.30, "{report:?}");
    assert_eq!(report.int8_bytes, int8.len());
    cb_core::quant::QuantModel::from_bytes(&int8).unwrap();
}

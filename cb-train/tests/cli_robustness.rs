//! The `cb-train` command on bad input: a clear one-line error (status 1)
//! before any work, never a panic, and nothing good lost; a closed stdout
//! loses no output; a resumed run continues its log.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cb-train"))
}

fn fails_with(o: &Output, want: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(want), "{want:?} not in {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

/// Run `cmd` with its stdout closed before it writes (as `| head -0`).
fn with_closed_stdout(cmd: &mut Command) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    child.wait_with_output().unwrap()
}

fn idx(path: &Path, dims: &[u32], data: &[u8]) {
    let mut v = vec![0, 0, 8, dims.len() as u8];
    for d in dims {
        v.extend_from_slice(&d.to_be_bytes());
    }
    v.extend_from_slice(data);
    std::fs::write(path, v).unwrap();
}

/// A data folder of `n` images of `side x side` per split with `labels`.
fn data(dir: &Path, train_side: u32, test_side: u32, labels: &[u8]) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let n = labels.len() as u32;
    for (stem, side) in [("train", train_side), ("t10k", test_side)] {
        let pixels: Vec<u8> = (0..n * side * side).map(|i| (i * 37 % 251) as u8).collect();
        idx(
            &dir.join(format!("{stem}-images-idx3-ubyte")),
            &[n, side, side],
            &pixels,
        );
        idx(&dir.join(format!("{stem}-labels-idx1-ubyte")), &[n], labels);
    }
    dir.to_path_buf()
}

fn blob(dir: &Path) -> PathBuf {
    let p = dir.join("tiny.cbnb");
    let b = cb_blob::random::random_blob(cb_blob::random::tiny_compressor(), 1).unwrap();
    std::fs::write(&p, b.to_bytes().unwrap()).unwrap();
    p
}

#[test]
fn bad_data_is_refused_before_training_and_the_old_result_stays() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("demo");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("result.json"), "{\"old\": true}").unwrap();
    let labels: Vec<u8> = (0..20).map(|i| i % 10).collect();
    let run = |d: &Path| {
        bin()
            .args(["novelty-demo", "--epochs", "1", "--data-dir"])
            .arg(d)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap()
    };
    let mut bad_labels = labels.clone();
    bad_labels[7] = 200;
    fails_with(
        &run(&data(&root.path().join("l"), 28, 28, &bad_labels)),
        "label 200 at index 7",
    );
    fails_with(
        &run(&data(&root.path().join("s"), 28, 14, &labels)),
        "the test images are 14x14, the model takes 28x28",
    );
    fails_with(
        &run(&root.path().join("none")),
        "data fetch --dataset mnist",
    );
    assert_eq!(
        std::fs::read_to_string(out.join("result.json")).unwrap(),
        "{\"old\": true}"
    );
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 1);
}

#[test]
fn inspect_bounds_its_read_and_survives_a_closed_or_full_stdout() {
    let root = tempfile::tempdir().unwrap();
    fails_with(
        &bin().args(["inspect", "/dev/zero"]).output().unwrap(),
        "more than",
    );
    let b = blob(root.path());
    let o = with_closed_stdout(bin().arg("inspect").arg(&b));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let full = std::fs::File::create("/dev/full").unwrap();
    let o = bin().arg("inspect").arg(&b).stdout(full).output().unwrap();
    fails_with(&o, "writing to stdout");
}

#[test]
fn upgrade_rewrites_a_version_2_blob_and_refuses_a_broken_one() {
    let root = tempfile::tempdir().unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let v2 = repo.join("cb-core/tests/fixtures/policy-int8-v2.cbnb");
    let out = root.path().join("policy.cbnb");
    let o = bin()
        .arg("upgrade")
        .arg(&v2)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("format version 2 -> 3"));
    // The version-2 shipped policy upgrades to the version-3 shipped file.
    let shipped = std::fs::read(repo.join("firmware-sim/agent/policy-int8.cbnb")).unwrap();
    assert_eq!(std::fs::read(&out).unwrap(), shipped);
    // A flipped byte: a one-line error, and the previous output stays.
    let mut bad = std::fs::read(&v2).unwrap();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x5a;
    let broken = root.path().join("broken.cbnb");
    std::fs::write(&broken, &bad).unwrap();
    fails_with(
        &bin()
            .arg("upgrade")
            .arg(&broken)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap(),
        "corrupt",
    );
    assert_eq!(std::fs::read(&out).unwrap(), shipped);
    fails_with(
        &bin()
            .args(["upgrade", "/dev/zero", "--out"])
            .arg(&out)
            .output()
            .unwrap(),
        "more than",
    );
}

#[test]
fn export_refuses_calibration_images_of_another_size() {
    let root = tempfile::tempdir().unwrap();
    // a checkpoint of the demo's 28x28 compressor, from a short real run
    let labels: Vec<u8> = (0..40).map(|i| i % 10).collect();
    let good = data(&root.path().join("g"), 28, 28, &labels);
    let out = root.path().join("demo");
    let _ = bin()
        .args(["novelty-demo", "--epochs", "1", "--data-dir"])
        .arg(&good)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(out.join("checkpoint/meta.json").is_file());
    let small = data(&root.path().join("s"), 28, 14, &labels);
    let o = bin()
        .args(["export", "--precision", "int8", "--checkpoint"])
        .arg(out.join("checkpoint"))
        .arg("--out")
        .arg(root.path().join("q.cbnb"))
        .arg("--calibration")
        .arg(&small)
        .output()
        .unwrap();
    fails_with(&o, "the test images are 14x14");
    assert!(!root.path().join("q.cbnb").exists());
    // a good int8 export with its stdout closed still writes blob and report
    let q = root.path().join("q.cbnb");
    let o = with_closed_stdout(
        bin()
            .args(["export", "--precision", "int8", "--checkpoint"])
            .arg(out.join("checkpoint"))
            .arg("--out")
            .arg(&q)
            .arg("--calibration")
            .arg(&good),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    cb_core::quant::QuantModel::from_bytes(&std::fs::read(&q).unwrap()).unwrap();
    assert!(q.with_extension("report.json").is_file());

    // an output that cannot be written: its path and the cause, once each
    let file = root.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let bad = file.join("sub/x.cbnb");
    let o = bin()
        .args(["export", "--checkpoint"])
        .arg(out.join("checkpoint"))
        .arg("--out")
        .arg(&bad)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(&bad.display().to_string()), "{err}");
    assert_eq!(err.matches("Not a directory").count(), 1, "{err}");
}

#[test]
fn a_resumed_demo_appends_to_its_log_and_continues_the_epochs() {
    let root = tempfile::tempdir().unwrap();
    let labels: Vec<u8> = (0..40).map(|i| i % 10).collect();
    let d = data(&root.path().join("g"), 28, 28, &labels);
    let out = root.path().join("demo");
    let demo = |extra: &[&std::ffi::OsStr]| {
        bin()
            .args(["novelty-demo", "--epochs", "2", "--data-dir"])
            .arg(&d)
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    let _ = demo(&[]);
    let first = std::fs::read_to_string(out.join("train_log.csv")).unwrap();
    let ck = out.join("checkpoint");
    let _ = demo(&["--resume".as_ref(), ck.as_os_str()]);
    let second = std::fs::read_to_string(out.join("train_log.csv")).unwrap();
    assert!(second.starts_with(&first), "the first run's rows are kept");
    let rows: Vec<&str> = second.lines().skip(1).collect();
    assert_eq!(rows.len(), 2 * (first.lines().count() - 1));
    // step,epoch,...: the last row is in epoch 3 (0-based) at the last step
    let last: Vec<&str> = rows.last().unwrap().split(',').collect();
    assert_eq!(last[1], "3");
    assert_eq!(last[0], (rows.len() - 1).to_string());
}

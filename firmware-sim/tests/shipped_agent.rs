//! The shipped agent: its blobs load as what they claim to be, reproduce the
//! figures recorded in agent.json, and the main command runs it end to end
//! with clear errors on bad input.

use std::path::PathBuf;
use std::process::{Command, Stdio};

use cb_onboard::{Net, Precision, Role, Scenario};
use firmware_sim::ship::{self, Manifest, Recorded};

fn dir() -> PathBuf {
    ship::shipped_dir()
}

fn blob(name: &str) -> Vec<u8> {
    std::fs::read(dir().join(name)).unwrap()
}

fn manifest() -> Manifest {
    serde_json::from_str(&std::fs::read_to_string(dir().join("agent.json")).unwrap()).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

fn check(got: Recorded, want: Recorded, what: &str) {
    assert_eq!(
        (got.steps, got.seed, got.items, got.kept, got.stream_bytes),
        (
            want.steps,
            want.seed,
            want.items,
            want.kept,
            want.stream_bytes
        ),
        "{what}"
    );
    assert!(close(got.mean_bonus_clean, want.mean_bonus_clean), "{what}");
    assert!(
        close(got.mean_bonus_distracted, want.mean_bonus_distracted),
        "{what}"
    );
}

#[test]
fn the_blobs_are_what_their_names_say() {
    for (name, role, precision) in [
        ("policy-f32.cbnb", Role::Policy, Precision::F32),
        ("compressor-f32.cbnb", Role::Compressor, Precision::F32),
        ("policy-int8.cbnb", Role::Policy, Precision::Int8),
        ("compressor-int8.cbnb", Role::Compressor, Precision::Int8),
    ] {
        let bytes = blob(name);
        let net = Net::from_bytes(&bytes, role).unwrap();
        assert_eq!(net.precision(), precision, "{name}");
        assert_eq!(net.input_len(), 576, "{name}");
        let heads = net.heads();
        match role {
            Role::Policy => assert_eq!(heads.policy_actions, Some(5), "{name}"),
            Role::Compressor => assert!(heads.latent.is_some(), "{name}"),
        }
    }
    // the int8 agent fits the firmware's goal of tens of KB per blob
    assert!(blob("policy-int8.cbnb").len() + blob("compressor-int8.cbnb").len() < 128 * 1024);
}

#[test]
fn the_blobs_reproduce_their_recorded_figures() {
    let m = manifest();
    let (pf, cf) = (blob("policy-f32.cbnb"), blob("compressor-f32.cbnb"));
    let (pq, cq) = (blob("policy-int8.cbnb"), blob("compressor-int8.cbnb"));
    let main = ship::main_scenario();
    let fw = Scenario::firmware();
    check(
        ship::record(&pf, &cf, &main).unwrap(),
        m.main_f32,
        "main f32",
    );
    check(
        ship::record(&pq, &cq, &main).unwrap(),
        m.main_int8,
        "main int8",
    );
    check(
        ship::record(&pf, &cf, &fw).unwrap(),
        m.firmware_f32,
        "firmware f32",
    );
    check(
        ship::record(&pq, &cq, &fw).unwrap(),
        m.firmware_int8,
        "firmware int8",
    );
    // a trained agent, not a random one: over 100 items in one 3,000-step episode
    assert!(m.main_int8.items > 100.0 && m.main_f32.items > 100.0);
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
}

#[test]
fn the_main_command_runs_the_shipped_agent_and_reports() {
    let out = tempdir("main");
    let o = bin()
        .args(["run", "--steps", "400", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    for want in [
        "int8 agent",
        "items",
        "trigger",
        "link:",
        "compute per step",
        "memory:",
    ] {
        assert!(text.contains(want), "{want} missing from:\n{text}");
    }
    assert!(out.join("telemetry.bin").is_file());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["steps"], 400);
    assert_eq!(report["decode"]["bad_crc"], 0);
    // the stream decodes with the decode command too
    let o = bin()
        .arg("decode")
        .arg(out.join("telemetry.bin"))
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8(o.stdout).unwrap().contains("400 steps"));
}

#[test]
fn bad_input_is_a_one_line_error() {
    let out = tempdir("bad");
    let p = dir().join("policy-f32.cbnb");
    let c = dir().join("compressor-f32.cbnb");
    let q = dir().join("compressor-int8.cbnb");
    let junk = out.join("junk.cbnb");
    std::fs::write(&junk, b"not a blob").unwrap();
    for (args, want) in [
        (
            vec![
                "--policy".into(),
                c.clone(),
                "--compressor".into(),
                p.clone(),
            ],
            "no policy head",
        ),
        (
            vec![
                "--policy".into(),
                p.clone(),
                "--compressor".into(),
                q.clone(),
            ],
            "int8",
        ),
        (
            vec![
                "--policy".into(),
                p.clone(),
                "--compressor".into(),
                junk.clone(),
            ],
            "compressor blob",
        ),
        (
            vec![
                "--policy".into(),
                p.clone(),
                "--compressor".into(),
                out.join("missing"),
            ],
            "missing",
        ),
    ] {
        let o = bin()
            .arg("run")
            .args(&args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8(o.stderr).unwrap();
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(want), "{want} not in {err}");
    }
    for bad in [["--onset", "sideways"], ["--steps", "0"]] {
        let o = bin()
            .arg("run")
            .args(bad)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{bad:?}");
    }
    let o = bin().arg("--frobnicate").output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = bin().arg("decode").arg(&junk).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    // an endless file is refused after the size limit, not read forever
    let o = bin().args(["decode", "/dev/zero"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("more than"));
}

#[test]
fn a_closed_stdout_loses_nothing() {
    let out = tempdir("closed");
    let mut child = bin()
        .args(["run", "--steps", "50", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("report.json").is_file());
}

fn tempdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("firmware-sim-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

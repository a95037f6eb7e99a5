//! Building the shipped agent from a trained Treasure Hunt run: copy its f32
//! policy and compressor blobs, quantise both to int8 (post-training
//! quantisation, activation ranges calibrated on frames the f32 agent sees
//! in the world), run the recorded scenarios with each, and write the blobs
//! and `agent.json` (provenance and the recorded figures the tests check).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use cb_onboard::{Agent, Scenario};
use serde::{Deserialize, Serialize};
use treasure_hunt::{Onset, World};

use crate::decode::decode_all;
use crate::report::Report;
use crate::simulate::{simulate_portable, with_portable};

/// Figures of one recorded scenario, as the tests compare them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Recorded {
    /// Steps.
    pub steps: u32,
    /// Seed.
    pub seed: u64,
    /// Items collected.
    pub items: f64,
    /// Frames kept by the trigger.
    pub kept: u32,
    /// Mean raw bonus on clean frames.
    pub mean_bonus_clean: f64,
    /// Mean raw bonus on distracted frames.
    pub mean_bonus_distracted: f64,
    /// Bytes of the telemetry stream.
    pub stream_bytes: u64,
}

impl Recorded {
    /// The figures of a report.
    pub fn of(r: &Report) -> Self {
        Self {
            steps: r.steps as u32,
            seed: r.hello.seed,
            items: r.items,
            kept: r.end.kept,
            mean_bonus_clean: r.mean_bonus_clean,
            mean_bonus_distracted: r.mean_bonus_distracted,
            stream_bytes: r.decode.bytes,
        }
    }
}

/// `agent.json`: where the shipped blobs come from and what they do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The command that trained the run.
    pub train_command: String,
    /// The command that built this folder from the run.
    pub ship_command: String,
    /// Calibration: frames from this many steps of the f32 agent ...
    pub calibration_steps: u32,
    /// ... in the location-onset world with this seed.
    pub calibration_seed: u64,
    /// Recorded figures per precision: the main job (3,000 steps, seed 0).
    pub main_f32: Recorded,
    /// As above, int8.
    pub main_int8: Recorded,
    /// The firmware scenario (1,000 steps, seed 0), f32.
    pub firmware_f32: Recorded,
    /// The firmware scenario, int8.
    pub firmware_int8: Recorded,
}

/// The main job's scenario: the location-onset world the agent was trained
/// in, one 3,000-step episode, seed 0.
pub fn main_scenario() -> Scenario {
    Scenario::new(Onset::LOCATION, 3000, 0)
}

/// File names of the four blobs in a shipped-agent folder.
pub const BLOBS: [&str; 4] = [
    "policy-f32.cbnb",
    "compressor-f32.cbnb",
    "policy-int8.cbnb",
    "compressor-int8.cbnb",
];

/// Frames the f32 agent sees in `steps` steps of `scenario`'s world with
/// `seed`: the int8 calibration set.
pub fn calibration_frames(
    agent: &mut Agent<'_>,
    scenario: &Scenario,
    steps: u32,
    seed: u64,
) -> Result<Vec<f32>> {
    let mut world = World::new(scenario.world, seed)?;
    let len = scenario.world.obs_len();
    let mut frame = vec![0.0f32; len];
    let mut sf = vec![0.0f32; agent.scratch_f32()];
    let mut si = vec![0i8; agent.scratch_i8()];
    let mut out = Vec::with_capacity(len * steps as usize);
    for _ in 0..steps {
        world.render_into(&mut frame)?;
        out.extend_from_slice(&frame);
        let a = agent.act(&frame, &mut sf, &mut si)?;
        world.step(treasure_hunt::Action::from_index(a)?);
    }
    Ok(out)
}

fn read(p: &Path) -> Result<Vec<u8>> {
    std::fs::read(p).with_context(|| format!("reading {}", p.display()))
}

/// Run `scenario` with two blobs and record its figures (with cb-core's
/// portable kernels, [`crate::simulate::simulate_portable`], so they
/// reproduce on every x86-64).
pub fn record(policy: &[u8], compressor: &[u8], scenario: &Scenario) -> Result<Recorded> {
    let run = simulate_portable(policy, compressor, scenario)?;
    let (msgs, stats) = decode_all(&run.stream);
    Ok(Recorded::of(&Report::from_stream(&msgs, stats)?))
}

/// Build a shipped-agent folder `out` from the trained run folder `run`
/// (which holds `policy.cbnb` and `compressor.cbnb`).
pub fn ship(
    run: &Path,
    out: &Path,
    train_command: &str,
    calibration_steps: u32,
) -> Result<Manifest> {
    let policy = read(&run.join("policy.cbnb"))?;
    let compressor = read(&run.join("compressor.cbnb"))?;
    if calibration_steps == 0 {
        bail!("--calibration-steps must be at least 1");
    }
    let main = main_scenario();
    let calibration_seed = 1000;
    let mut f32_agent = main
        .agent(&policy, &compressor, None)
        .with_context(|| format!("loading the blobs of {}", run.display()))?;
    // The calibration frames and activation ranges come from the portable
    // f32 kernels, as the recorded figures do: the SIMD ones differ in the
    // last bits of some sums, which moved a calibrated range (and so the int8
    // blob) from one machine to another.
    let (policy_q, compressor_q) = with_portable(|| -> Result<(Vec<u8>, Vec<u8>)> {
        let frames =
            calibration_frames(&mut f32_agent, &main, calibration_steps, calibration_seed)?;
        let quantise = |bytes: &[u8], what: &str| -> Result<Vec<u8>> {
            let owned = cb_blob::OwnedBlob::from_bytes(bytes)
                .with_context(|| format!("reading the {what} blob"))?;
            Ok(cb_blob::quantise::quantise(&owned, &frames)
                .with_context(|| format!("quantising the {what} blob"))?
                .to_bytes()?)
        };
        Ok((
            quantise(&policy, "policy")?,
            quantise(&compressor, "compressor")?,
        ))
    })?;
    let fw = Scenario::firmware();
    let manifest = Manifest {
        train_command: train_command.to_string(),
        ship_command: format!(
            "cargo run --release -p firmware-sim --bin ship-agent -- --run {} --out {} --calibration-steps {calibration_steps} --train-command {train_command:?}",
            run.display(),
            out.display()
        ),
        calibration_steps,
        calibration_seed,
        main_f32: record(&policy, &compressor, &main)?,
        main_int8: record(&policy_q, &compressor_q, &main)?,
        firmware_f32: record(&policy, &compressor, &fw)?,
        firmware_int8: record(&policy_q, &compressor_q, &fw)?,
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for (name, bytes) in BLOBS
        .iter()
        .zip([&policy, &compressor, &policy_q, &compressor_q])
    {
        crate::write_atomic(&out.join(name), bytes)?;
    }
    let json = serde_json::to_string_pretty(&manifest)? + "\n";
    // The manifest goes last: a folder with a manifest has all four blobs.
    crate::write_atomic(&out.join("agent.json"), json.as_bytes())?;
    Ok(manifest)
}

/// The folder of the shipped agent in the source tree (for tests and tools).
pub fn shipped_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("agent")
}

//! The emulated flight controller: run a firmware ELF under QEMU
//! (`mps2-an386`, Cortex-M4F, `-icount shift=0` so SysTick counts guest
//! instructions deterministically), collect the telemetry stream it writes
//! over semihosting and the measurements it prints, and compare the stream
//! with the host simulator's for the same scenario.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use cb_onboard::Precision;
use object::{Object, ObjectSection};
use serde::Serialize;

use crate::decode::{Decoded, decode_all};

/// Section sizes of a firmware ELF, bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Sections {
    /// Code (including the vector table).
    pub text: u64,
    /// Read-only data: the embedded blobs.
    pub rodata: u64,
    /// Initialised statics (in flash and in RAM).
    pub data: u64,
    /// Zeroed statics.
    pub bss: u64,
}

impl Sections {
    /// Flash: text + rodata + the initial values of data.
    pub fn flash(&self) -> u64 {
        self.text + self.rodata + self.data
    }
}

/// Read the section sizes of an ELF file.
pub fn sections(elf: &Path) -> Result<Sections> {
    let data = std::fs::read(elf).with_context(|| format!("reading {}", elf.display()))?;
    let file = object::File::parse(&*data).with_context(|| format!("parsing {}", elf.display()))?;
    let mut s = Sections::default();
    for sec in file.sections() {
        let name = sec.name().unwrap_or("");
        let size = sec.size();
        match name {
            ".vector_table" | ".text" => s.text += size,
            ".rodata" => s.rodata += size,
            ".data" => s.data += size,
            ".bss" | ".uninit" => s.bss += size,
            _ => {}
        }
    }
    Ok(s)
}

/// What a firmware run produced.
#[derive(Debug, Clone)]
pub struct FirmwareRun {
    /// The telemetry stream the firmware wrote.
    pub stream: Vec<u8>,
    /// What it printed, and its `key=value` measurements.
    pub printed: Printed,
}

/// What a firmware printed, and its `key=value` words with an integer value.
#[derive(Debug, Clone)]
pub struct Printed {
    /// The integer `key=value` words of its output.
    pub values: BTreeMap<String, u64>,
    /// Everything it printed.
    pub output: String,
}

impl Printed {
    /// The value of `key`, or an error that shows the output.
    pub fn get(&self, key: &str) -> Result<u64> {
        self.values
            .get(key)
            .copied()
            .with_context(|| format!("the firmware did not print {key}=...:\n{}", self.output))
    }

    /// Guest instructions per SysTick tick, from the calibration loop.
    pub fn instructions_per_tick(&self) -> Result<f64> {
        Ok(self.get("calibration_instructions")? as f64
            / self.get("calibration_ticks")?.max(1) as f64)
    }
}

/// Run `elf` under `qemu` (the `qemu-system-arm` binary) with `work` as its
/// working folder (created if missing) and collect what it printed; an error
/// if it does not exit with success.
pub fn run_elf(qemu: &str, elf: &Path, work: &Path) -> Result<Printed> {
    let elf = std::fs::canonicalize(elf).with_context(|| {
        format!(
            "firmware {} not found (build it in firmware/)",
            elf.display()
        )
    })?;
    std::fs::create_dir_all(work).with_context(|| format!("creating {}", work.display()))?;
    let out = Command::new(qemu)
        .current_dir(work)
        .args([
            "-cpu",
            "cortex-m4",
            "-machine",
            "mps2-an386",
            "-nographic",
            "-monitor",
            "none",
            "-serial",
            "none",
            "-icount",
            "shift=0",
            "-semihosting-config",
            "enable=on,target=native",
            "-kernel",
        ])
        .arg(&elf)
        .output()
        .with_context(|| format!("starting {qemu} (install qemu-system-arm)"))?;
    let output =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        bail!("the firmware failed ({}):\n{output}", out.status);
    }
    let mut values = BTreeMap::new();
    for word in output.split_whitespace() {
        if let Some((k, v)) = word.split_once('=')
            && let Ok(v) = v.parse::<u64>()
        {
            values.insert(k.to_string(), v);
        }
    }
    Ok(Printed { values, output })
}

/// Run `elf` under `qemu` with `work` as its working folder (an old
/// `telemetry.bin` there is removed first), and read back the
/// `telemetry.bin` it writes and the printed values.
pub fn run(qemu: &str, elf: &Path, work: &Path) -> Result<FirmwareRun> {
    std::fs::create_dir_all(work).with_context(|| format!("creating {}", work.display()))?;
    let telemetry = work.join("telemetry.bin");
    let _ = std::fs::remove_file(&telemetry);
    let printed = run_elf(qemu, elf, work)?;
    let stream = std::fs::read(&telemetry)
        .with_context(|| format!("the firmware wrote no {}", telemetry.display()))?;
    Ok(FirmwareRun { stream, printed })
}

/// How the firmware's stream compares with the host's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Comparison {
    /// The two streams are the same bytes.
    pub identical: bool,
    /// Steps whose action, reward, distraction flag or trigger decision
    /// differ (and steps missing from either stream).
    pub action_mismatches: usize,
    /// Largest relative difference of a bonus or normalised bonus.
    pub max_rel_diff: f64,
    /// Steps compared.
    pub steps: usize,
}

fn steps(bytes: &[u8]) -> Vec<cb_onboard::link::StepRecord> {
    decode_all(bytes)
        .0
        .into_iter()
        .filter_map(|m| match m {
            Decoded::Step(s) => Some(s),
            _ => None,
        })
        .collect()
}

/// Compare two telemetry streams byte for byte and record by record.
pub fn compare(host: &[u8], device: &[u8]) -> Comparison {
    let (h, d) = (steps(host), steps(device));
    let rel = |a: f32, b: f32| {
        let (a, b) = (f64::from(a), f64::from(b));
        if a.to_bits() == b.to_bits() {
            0.0
        } else if !(a.is_finite() && b.is_finite()) {
            f64::INFINITY
        } else {
            (a - b).abs() / a.abs().max(b.abs()).max(1e-12)
        }
    };
    let mut c = Comparison {
        identical: host == device,
        action_mismatches: h.len().abs_diff(d.len()),
        max_rel_diff: 0.0,
        steps: h.len().min(d.len()),
    };
    for (a, b) in h.iter().zip(&d) {
        // the f32 fallback accepts rounding in the bonus only: every
        // decision (action, reward, distraction, trigger) must agree
        c.action_mismatches += usize::from(
            a.action != b.action
                || a.reward.to_bits() != b.reward.to_bits()
                || a.distracted != b.distracted
                || a.keep != b.keep,
        );
        c.max_rel_diff = c
            .max_rel_diff
            .max(rel(a.bonus, b.bonus))
            .max(rel(a.normalised, b.normalised));
    }
    c
}

/// Whether a comparison passes: int8 streams must be byte-identical; f32
/// ones identical, or with identical actions and every bonus within 1e-5
/// relative.
pub fn passes(c: &Comparison, precision: Precision) -> bool {
    c.steps > 0
        && match precision {
            Precision::Int8 => c.identical,
            Precision::F32 => c.identical || (c.action_mismatches == 0 && c.max_rel_diff <= 1e-5),
        }
}

/// File name of the firmware image of the agent of `precision`.
pub fn elf_name(precision: Precision) -> &'static str {
    match precision {
        Precision::F32 => "agent-f32",
        Precision::Int8 => "agent-int8",
    }
}

/// Folder of the firmware images built in `firmware/`.
pub fn default_elf_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../firmware/target/thumbv7em-none-eabihf/release")
}

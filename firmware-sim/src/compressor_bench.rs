//! The static novelty demo's MNIST compressor on the Cortex-M4: the
//! `demo-compressor-{int8,f32}` firmware images score the first ten MNIST
//! test digits under QEMU, and the host scores the same digits with the
//! same blobs through cb-core; every bonus must have the same bits. The
//! blobs and digits are in `firmware-sim/novelty-demo/` (its README gives the
//! commands that made them).

use std::path::Path;

use anyhow::{Context, Result};
use cb_core::Model;
use cb_core::quant::QuantModel;
use cb_onboard::Precision;
use serde::Serialize;

use crate::qemu;

/// The demo compressor, f32.
pub const COMPRESSOR_F32: &[u8] = include_bytes!("../novelty-demo/compressor-f32.cbnb");
/// The demo compressor, int8 (calibrated on 1,000 MNIST training images).
pub const COMPRESSOR_INT8: &[u8] = include_bytes!("../novelty-demo/compressor-int8.cbnb");
/// The first ten MNIST test images (labels 7 2 1 0 4 1 4 9 5 9), 784 pixels
/// each, row-major.
pub const DIGITS: &[u8] = include_bytes!("../novelty-demo/mnist-t10k-first-10.u8");
/// Pixels of one digit.
pub const DIGIT_LEN: usize = 28 * 28;

/// The demo compressor blob of `precision`.
pub fn blob(precision: Precision) -> &'static [u8] {
    match precision {
        Precision::F32 => COMPRESSOR_F32,
        Precision::Int8 => COMPRESSOR_INT8,
    }
}

/// File name of the firmware image that runs the demo compressor of
/// `precision`.
pub fn elf_name(precision: Precision) -> &'static str {
    match precision {
        Precision::F32 => "demo-compressor-f32",
        Precision::Int8 => "demo-compressor-int8",
    }
}

/// The bonus of each `DIGIT_LEN`-pixel image of `images` as the firmware
/// prints it: the f32 bonus's bits (cb-core capped at its portable kernels,
/// the firmware's arithmetic), or the Q16.16 bonus's two's-complement bits.
pub fn host_bonus_bits(precision: Precision, blob: &[u8], images: &[u8]) -> Result<Vec<u64>> {
    let digits = images.chunks_exact(DIGIT_LEN);
    match precision {
        Precision::F32 => {
            let model = Model::from_bytes(blob).context("the f32 demo compressor")?;
            let mut scratch = vec![0.0f32; model.scratch_len()];
            let bits = crate::simulate::with_portable(|| {
                digits
                    .map(|d| Ok(u64::from(model.posterior(d, &mut scratch)?.bonus.to_bits())))
                    .collect::<Result<Vec<u64>, cb_core::Error>>()
            });
            Ok(bits?)
        }
        Precision::Int8 => {
            let model = QuantModel::from_bytes(blob).context("the int8 demo compressor")?;
            let mut scratch = vec![0i8; model.scratch_len()];
            Ok(digits
                .map(|d| Ok(model.bonus_fixed(d, &mut scratch)?.0 as u64))
                .collect::<Result<Vec<u64>, cb_core::Error>>()?)
        }
    }
}

/// The bonus in nats from the bits [`host_bonus_bits`] gives.
pub fn nats(precision: Precision, bits: u64) -> f64 {
    match precision {
        Precision::F32 => f64::from(f32::from_bits(bits as u32)),
        Precision::Int8 => bits as i64 as f64 / 65536.0,
    }
}

/// What the demo compressor costs on the emulated Cortex-M4.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    /// f32 or int8.
    pub precision: String,
    /// Firmware image.
    pub elf: String,
    /// Flash and RAM sections of the image.
    pub sections: qemu::Sections,
    /// Peak stack, bytes (scratch included).
    pub stack_peak_bytes: u64,
    /// Digits scored.
    pub frames: usize,
    /// Multiply-accumulates of one pass.
    pub macs: u64,
    /// Guest instructions of each digit's bonus (forward pass and KL).
    pub instructions_per_frame: Vec<f64>,
    /// Their mean per MAC.
    pub instructions_per_mac: f64,
    /// Each digit's bonus on the device, nats.
    pub bonus_nats: Vec<f64>,
    /// Every bonus has the host's bits.
    pub identical: bool,
}

/// Run the demo compressor firmware of `precision` (`elf`) under `qemu` in
/// `work` and compare its bonuses with the host's.
pub fn run(qemu_bin: &str, elf: &Path, work: &Path, precision: Precision) -> Result<BenchResult> {
    let printed = qemu::run_elf(qemu_bin, elf, work)?;
    let per_tick = printed.instructions_per_tick()?;
    let host = host_bonus_bits(precision, blob(precision), DIGITS)?;
    let frames = usize::try_from(printed.get("frames")?)?;
    if frames != host.len() {
        anyhow::bail!(
            "the firmware scored {frames} digits, the host {}",
            host.len()
        );
    }
    let mut instructions = Vec::with_capacity(frames);
    let mut device = Vec::with_capacity(frames);
    for i in 0..frames {
        instructions.push(printed.get(&format!("ticks_{i}"))? as f64 * per_tick);
        device.push(printed.get(&format!("bonus_bits_{i}"))?);
    }
    let macs = printed.get("macs")?;
    let mean = instructions.iter().sum::<f64>() / frames.max(1) as f64;
    Ok(BenchResult {
        precision: precision.to_string(),
        elf: elf
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        sections: qemu::sections(elf)?,
        stack_peak_bytes: printed.get("stack_peak")?,
        frames,
        macs,
        instructions_per_mac: mean / macs.max(1) as f64,
        instructions_per_frame: instructions,
        bonus_nats: device.iter().map(|&b| nats(precision, b)).collect(),
        identical: device == host,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_digits_and_blobs_fit_each_other() {
        assert_eq!(DIGITS.len(), 10 * DIGIT_LEN);
        for p in [Precision::F32, Precision::Int8] {
            let bits = host_bonus_bits(p, blob(p), DIGITS).unwrap();
            assert_eq!(bits.len(), 10);
            // every bonus a finite, positive number of nats
            assert!(
                bits.iter()
                    .all(|&b| nats(p, b) > 0.0 && nats(p, b).is_finite())
            );
        }
    }

    #[test]
    fn int8_and_f32_bonuses_agree_to_the_quantisation_error() {
        let f = host_bonus_bits(Precision::F32, COMPRESSOR_F32, DIGITS).unwrap();
        let q = host_bonus_bits(Precision::Int8, COMPRESSOR_INT8, DIGITS).unwrap();
        for (a, b) in f.iter().zip(&q) {
            let (a, b) = (nats(Precision::F32, *a), nats(Precision::Int8, *b));
            // the export's report: max |err| 1.65 nats over 10,000 test digits
            assert!((a - b).abs() < 2.0, "f32 {a} vs int8 {b}");
        }
    }

    #[test]
    fn a_partial_digit_is_left_out() {
        let bits = host_bonus_bits(Precision::Int8, COMPRESSOR_INT8, &DIGITS[..DIGIT_LEN + 5]);
        assert_eq!(bits.unwrap().len(), 1);
    }
}

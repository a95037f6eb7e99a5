//! The compressor alone on a fixed set of images: how many guest
//! instructions one novelty bonus costs on the Cortex-M4, for a network
//! other than the shipped agent's (the static novelty demo's MNIST
//! compressor, `firmware-sim/novelty-demo/`).
//!
//! Prints `key=value` words for `firmware-sim qemu`: the calibration, the
//! network's MACs, the ticks and the bonus bits of each image, and the peak
//! stack. The host recomputes every bonus with cb-core and compares the bits.
//! One entry point per precision, so that each image links only its own
//! kernels.

use cb_core::Model;
use cb_core::quant::QuantModel;
use cb_onboard::Clock;
use cortex_m_semihosting::{debug, hprintln};

use crate::{CALIBRATION_INSTRUCTIONS, SysTickClock, exit, stack_peak};

/// Score each `image_len`-pixel image of `images` with the f32 compressor
/// `blob` (its bonus's bits), with `SF` f32 of scratch, then exit QEMU.
pub fn run_f32<const SF: usize>(blob: &[u8], images: &[u8], image_len: usize) -> ! {
    let mut clock = start(images, image_len);
    let model = Model::from_bytes(blob).unwrap_or_else(|e| fail("f32 blob", e));
    let mut scratch = [0.0f32; SF];
    let total = score_all(&mut clock, images, image_len, |img| {
        Ok(u64::from(
            model.posterior(img, &mut scratch)?.bonus.to_bits(),
        ))
    });
    finish("f32", images.len() / image_len, model.macs(), total)
}

/// Score each `image_len`-pixel image of `images` with the int8 compressor
/// `blob` (its Q16.16 bonus's two's-complement bits), with `SI` bytes of
/// scratch, then exit QEMU.
pub fn run_int8<const SI: usize>(blob: &[u8], images: &[u8], image_len: usize) -> ! {
    let mut clock = start(images, image_len);
    let model = QuantModel::from_bytes(blob).unwrap_or_else(|e| fail("int8 blob", e));
    let mut scratch = [0i8; SI];
    let total = score_all(&mut clock, images, image_len, |img| {
        Ok(model.bonus_fixed(img, &mut scratch)?.0 as u64)
    });
    finish("int8", images.len() / image_len, model.macs(), total)
}

/// [`crate::start`], print the calibration, check the images.
fn start(images: &[u8], image_len: usize) -> SysTickClock {
    let (clock, ticks) = crate::start();
    hprintln!(
        "calibration_instructions={} calibration_ticks={}",
        CALIBRATION_INSTRUCTIONS,
        ticks
    );
    if image_len == 0 || !images.len().is_multiple_of(image_len) {
        hprintln!(
            "error: {} image bytes are not whole images of {}",
            images.len(),
            image_len
        );
        exit(debug::EXIT_FAILURE)
    }
    clock
}

/// Time `score` on each image, print its ticks and bits, return the total.
fn score_all(
    clock: &mut SysTickClock,
    images: &[u8],
    image_len: usize,
    mut score: impl FnMut(&[u8]) -> Result<u64, cb_core::Error>,
) -> u64 {
    let mut total = 0u64;
    for (i, img) in images.chunks_exact(image_len).enumerate() {
        let t0 = clock.now();
        let bits = score(img).unwrap_or_else(|e| fail("bonus", e));
        let ticks = clock.now() - t0;
        total += ticks;
        hprintln!("ticks_{}={} bonus_bits_{}={}", i, ticks, i, bits);
    }
    total
}

fn finish(precision: &str, frames: usize, macs: usize, total: u64) -> ! {
    hprintln!(
        "precision={} frames={} macs={} compressor_ticks={} stack_peak={}",
        precision,
        frames,
        macs,
        total,
        stack_peak()
    );
    exit(debug::EXIT_SUCCESS)
}

fn fail(what: &str, e: cb_core::Error) -> ! {
    hprintln!("error: {}: {}", what, e);
    exit(debug::EXIT_FAILURE)
}

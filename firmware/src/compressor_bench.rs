//! The compressor alone on a fixed set of images: how many guest
//! instructions one novelty bonus costs on the Cortex-M4, for a network
//! other than the shipped agent's (the static novelty demo's MNIST
//! compressor, `firmware-sim/novelty-demo/`).
//!
//! Prints `key=value` words for `firmware-sim qemu`: the calibration, the
//! network's MACs, the ticks and the bonus bits of each image, and the peak
//! stack. The host recomputes every bonus with cb-core and compares the bits.

use cb_core::Model;
use cb_core::quant::QuantModel;
use cb_onboard::Precision;
use cortex_m_semihosting::{debug, hprintln};

use crate::{CALIBRATION_INSTRUCTIONS, SysTickClock, calibrate, exit, paint_stack, stack_peak};
use cb_onboard::Clock;

/// Score each `image_len`-pixel image of `images` with `blob` (a compressor
/// of `precision`): the f32 bonus with `SF` f32 of scratch, or the Q16.16
/// bonus with `SI` bytes, then exit QEMU.
pub fn run<const SF: usize, const SI: usize>(
    precision: Precision,
    blob: &[u8],
    images: &[u8],
    image_len: usize,
) -> ! {
    paint_stack();
    let Some(peripherals) = cortex_m::Peripherals::take() else {
        hprintln!("error: peripherals taken");
        exit(debug::EXIT_FAILURE)
    };
    let mut clock = SysTickClock::start(peripherals.SYST);
    let calibration_ticks = calibrate(&mut clock);
    if image_len == 0 || !images.len().is_multiple_of(image_len) {
        hprintln!(
            "error: {} image bytes are not whole images of {}",
            images.len(),
            image_len
        );
        exit(debug::EXIT_FAILURE)
    }
    let mut total = 0u64;
    let frames = images.len() / image_len;
    let macs = match precision {
        Precision::F32 => {
            let model = Model::from_bytes(blob).unwrap_or_else(|e| fail("f32 blob", e));
            let mut scratch = [0.0f32; SF];
            for (i, img) in images.chunks_exact(image_len).enumerate() {
                let t0 = clock.now();
                let p = model
                    .posterior(img, &mut scratch)
                    .unwrap_or_else(|e| fail("f32 bonus", e));
                let ticks = clock.now() - t0;
                total += ticks;
                hprintln!(
                    "ticks_{}={} bonus_bits_{}={}",
                    i,
                    ticks,
                    i,
                    p.bonus.to_bits()
                );
            }
            model.macs()
        }
        Precision::Int8 => {
            let model = QuantModel::from_bytes(blob).unwrap_or_else(|e| fail("int8 blob", e));
            let mut scratch = [0i8; SI];
            for (i, img) in images.chunks_exact(image_len).enumerate() {
                let t0 = clock.now();
                let q = model
                    .bonus_fixed(img, &mut scratch)
                    .unwrap_or_else(|e| fail("int8 bonus", e));
                let ticks = clock.now() - t0;
                total += ticks;
                // The Q16.16 value's two's-complement bits.
                hprintln!("ticks_{}={} bonus_bits_{}={}", i, ticks, i, q.0 as u64);
            }
            model.macs()
        }
    };
    hprintln!(
        "precision={} frames={} macs={} compressor_ticks={} calibration_instructions={} calibration_ticks={} stack_peak={}",
        precision,
        frames,
        macs,
        total,
        CALIBRATION_INSTRUCTIONS,
        calibration_ticks,
        stack_peak()
    );
    exit(debug::EXIT_SUCCESS)
}

fn fail(what: &str, e: cb_core::Error) -> ! {
    hprintln!("error: {}: {}", what, e);
    exit(debug::EXIT_FAILURE)
}

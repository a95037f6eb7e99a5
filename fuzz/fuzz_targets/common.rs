//! Shared by both targets: load, and if the blob is valid, run a forward pass on
//! a fixed observation (both f32 and u8 paths); int8 blobs through the int8
//! loader and both int8 bonus paths.

use cb_core::Model;
use cb_core::quant::QuantModel;

/// Scratch larger than this (in f32) is skipped rather than allocated.
const MAX_SCRATCH: usize = 1 << 22;

pub fn exercise(bytes: &[u8]) {
    exercise_int8(bytes);
    let Ok(model) = Model::from_bytes(bytes) else {
        return;
    };
    let need = model.scratch_len();
    if need > MAX_SCRATCH || model.input_len() > MAX_SCRATCH || model.macs() > 50_000_000 {
        return;
    }
    let mut scratch = vec![0.0f32; need];
    let pixels: Vec<u8> = (0..model.input_len()).map(|i| (i * 37 % 256) as u8).collect();
    let _ = model.infer(&pixels[..], &mut scratch);
    let obs: Vec<f32> = pixels.iter().map(|&p| f32::from(p) / 255.0).collect();
    if let Ok(out) = model.infer(&obs[..], &mut scratch) {
        if let Some(p) = out.posterior {
            assert!(p.bonus.is_finite());
            assert_eq!(p.mu.len(), p.sigma.len());
        }
    }
    // A scratch one element short must be refused, not overrun.
    if need > 0 {
        assert!(model.infer(&obs[..], &mut scratch[..need - 1]).is_err());
    }
}

fn exercise_int8(bytes: &[u8]) {
    let Ok(model) = QuantModel::from_bytes(bytes) else {
        return;
    };
    let need = model.scratch_len();
    if need > MAX_SCRATCH || model.input_len() > MAX_SCRATCH || model.macs() > 50_000_000 {
        return;
    }
    let mut scratch = vec![0i8; need];
    let pixels: Vec<u8> = (0..model.input_len()).map(|i| (i * 37 % 256) as u8).collect();
    let _ = model.bonus_f32(&pixels[..], &mut scratch);
    let _ = model.bonus_fixed(&pixels[..], &mut scratch);
    let q: Vec<i8> = pixels.iter().map(|&p| p as i8).collect();
    let _ = model.infer_quantised(&q, &mut scratch);
    if need > 0 {
        assert!(model.infer(&pixels[..], &mut scratch[..need - 1]).is_err());
    }
}

//! Per-pixel observation normalisation with the statistics frozen in a blob.

use crate::blob::{F32Le, Preprocess, QParams};
use crate::error::{Error, Result};

/// `clip((x - mean) / std, -clip, clip)` per element, with the trainer's
/// running mean and std as exported in the blob (borrowed, never copied).
#[derive(Debug, Clone, Copy)]
pub struct ObservationNormaliser<'a> {
    mean: F32Le<'a>,
    std: F32Le<'a>,
    preprocess: Preprocess,
}

impl<'a> ObservationNormaliser<'a> {
    /// Build from validated statistics of equal length (see
    /// [`crate::Model::from_bytes`], which checks lengths, finiteness and
    /// `std > 0`).
    pub(crate) fn new(mean: F32Le<'a>, std: F32Le<'a>, preprocess: Preprocess) -> Self {
        Self {
            mean,
            std,
            preprocess,
        }
    }

    /// Number of elements of one observation.
    pub fn len(&self) -> usize {
        self.mean.len()
    }

    /// Whether the normaliser covers zero elements (never, for a loaded model).
    pub fn is_empty(&self) -> bool {
        self.mean.is_empty()
    }

    /// The clip range and pixel scale.
    pub fn preprocess(&self) -> Preprocess {
        self.preprocess
    }

    /// Normalise an f32 observation into `out`.
    ///
    /// Errors if `obs` or `out` has the wrong length, or `obs` holds a NaN or an
    /// infinity (the index of the first one is reported).
    pub fn normalise_f32(&self, obs: &[f32], out: &mut [f32]) -> Result<()> {
        self.check_len(obs.len(), out.len())?;
        if let Some(element) = obs.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFiniteInput { element });
        }
        self.apply(obs.iter().copied(), out);
        Ok(())
    }

    /// Normalise raw pixels into `out`: each pixel is first multiplied by the
    /// blob's pixel scale, as the trainer scaled its observations.
    pub fn normalise_u8(&self, pixels: &[u8], out: &mut [f32]) -> Result<()> {
        self.check_len(pixels.len(), out.len())?;
        let scale = self.preprocess.pixel_scale;
        self.apply(pixels.iter().map(|&p| f32::from(p) * scale), out);
        Ok(())
    }

    /// Normalise and quantise to int8 with the network input's `q` (for int8
    /// models): `clamp(round(x_norm / scale) + zero_point, -128, 127)`.
    pub(crate) fn quantise_f32(&self, obs: &[f32], q: QParams, out: &mut [i8]) -> Result<()> {
        self.check_len(obs.len(), out.len())?;
        if let Some(element) = obs.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFiniteInput { element });
        }
        self.quantise(obs.iter().copied(), q, out);
        Ok(())
    }

    /// [`Self::quantise_f32`] for raw pixels.
    pub(crate) fn quantise_u8(&self, pixels: &[u8], q: QParams, out: &mut [i8]) -> Result<()> {
        self.check_len(pixels.len(), out.len())?;
        let scale = self.preprocess.pixel_scale;
        self.quantise(pixels.iter().map(|&p| f32::from(p) * scale), q, out);
        Ok(())
    }

    fn quantise(&self, xs: impl Iterator<Item = f32>, q: QParams, out: &mut [i8]) {
        let clip = self.preprocess.clip;
        let inv = 1.0 / q.scale;
        let zp = q.zero_point as f32;
        for (((o, x), m), s) in out
            .iter_mut()
            .zip(xs)
            .zip(self.mean.iter())
            .zip(self.std.iter())
        {
            let n = ((x - m) / s).clamp(-clip, clip);
            *o = crate::math::round_to_i8(n * inv + zp);
        }
    }

    fn check_len(&self, input: usize, out: usize) -> Result<()> {
        let expected = self.len();
        if input != expected {
            return Err(Error::InputLength {
                expected,
                found: input,
            });
        }
        if out < expected {
            return Err(Error::ScratchTooSmall {
                needed: expected,
                found: out,
            });
        }
        Ok(())
    }

    fn apply(&self, xs: impl Iterator<Item = f32>, out: &mut [f32]) {
        let clip = self.preprocess.clip;
        for (((o, x), m), s) in out
            .iter_mut()
            .zip(xs)
            .zip(self.mean.iter())
            .zip(self.std.iter())
        {
            *o = ((x - m) / s).clamp(-clip, clip);
        }
    }
}

//! What a model takes as one observation: f32 values on the trainer's scale or
//! raw `u8` pixels, normalised (f32) or normalised and quantised (int8) by the
//! blob's frozen [`ObservationNormaliser`].

use crate::blob::QParams;
use crate::error::Result;
use crate::normalise::ObservationNormaliser;

/// Something a model can take as one observation.
///
/// Implemented for `[f32]` (observations on the trainer's scale, e.g. `[0, 1]`)
/// and `[u8]` (raw pixels, multiplied by the blob's pixel scale first). Sealed.
pub trait Observation: sealed::Sealed {
    /// Write the normalised network input into `out`.
    fn normalise_into(&self, n: &ObservationNormaliser<'_>, out: &mut [f32]) -> Result<()>;

    /// Write the normalised, int8-quantised network input into `out`.
    fn quantise_into(
        &self,
        n: &ObservationNormaliser<'_>,
        q: QParams,
        out: &mut [i8],
    ) -> Result<()>;
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for [f32] {}
    impl Sealed for [u8] {}
}

impl Observation for [f32] {
    fn normalise_into(&self, n: &ObservationNormaliser<'_>, out: &mut [f32]) -> Result<()> {
        n.normalise_f32(self, out)
    }

    fn quantise_into(
        &self,
        n: &ObservationNormaliser<'_>,
        q: QParams,
        out: &mut [i8],
    ) -> Result<()> {
        n.quantise_f32(self, q, out)
    }
}

impl Observation for [u8] {
    fn normalise_into(&self, n: &ObservationNormaliser<'_>, out: &mut [f32]) -> Result<()> {
        n.normalise_u8(self, out)
    }

    fn quantise_into(
        &self,
        n: &ObservationNormaliser<'_>,
        q: QParams,
        out: &mut [i8],
    ) -> Result<()> {
        n.quantise_u8(self, q, out)
    }
}

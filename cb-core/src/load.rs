//! Load-time checks both precisions share: the preprocessing constants, and
//! the blob's tensor list read in slot order, each tensor checked against the
//! name, shape and element size its slot needs.

use core::fmt::Write;

use crate::blob::{F32Le, Preprocess, TensorRef};
use crate::error::{Error, Result, TensorSlot};

/// [`Error::InvalidPreprocessing`] unless the pixel scale and the clip range
/// are positive and finite.
pub(crate) fn check_preprocess(pre: Preprocess) -> Result<()> {
    let positive = |x: f32| x.is_finite() && x > 0.0;
    if positive(pre.pixel_scale) && positive(pre.clip) {
        Ok(())
    } else {
        Err(Error::InvalidPreprocessing)
    }
}

/// A blob's tensors, taken one by one in slot order.
pub(crate) struct TensorList<'t, 'a> {
    list: core::slice::Iter<'t, TensorRef<'a>>,
    /// The error to report when the list runs out, or has tensors left over.
    count: Error,
}

impl<'t, 'a> TensorList<'t, 'a> {
    /// Read `tensors`, of which the architecture needs `expected`.
    pub fn new(tensors: &'t [TensorRef<'a>], expected: usize) -> Self {
        Self {
            list: tensors.iter(),
            count: Error::TensorCount {
                expected,
                found: tensors.len(),
            },
        }
    }

    /// The next tensor, checked to be slot `slot` with `shape` and
    /// `elem`-byte elements: its bytes.
    pub fn next(&mut self, slot: TensorSlot, shape: &[usize], elem: usize) -> Result<&'a [u8]> {
        let t = self.list.next().ok_or_else(|| self.count.clone())?;
        check_tensor(t, slot, shape, elem)
    }

    /// The next tensor as f32 elements, all finite
    /// ([`Error::NonFiniteWeight`] otherwise).
    pub fn f32s(&mut self, slot: TensorSlot, shape: &[usize]) -> Result<F32Le<'a>> {
        let view = F32Le::new(self.next(slot, shape, 4)?);
        if let Some(element) = view.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFiniteWeight { slot, element });
        }
        Ok(view)
    }

    /// The observation normaliser's mean and standard deviation (f32 in
    /// both precisions); [`Error::NonPositiveStd`] for a std that is not
    /// positive.
    pub fn statistics(&mut self, input: [usize; 3]) -> Result<(F32Le<'a>, F32Le<'a>)> {
        let mean = self.f32s(TensorSlot::InputMean, &input)?;
        let std = self.f32s(TensorSlot::InputStd, &input)?;
        if let Some(element) = std.iter().position(|s| s <= 0.0) {
            return Err(Error::NonPositiveStd { element });
        }
        Ok((mean, std))
    }

    /// After the last slot: the count error if tensors are left over.
    pub fn finish(self) -> Result<()> {
        if self.list.len() == 0 {
            Ok(())
        } else {
            Err(self.count)
        }
    }
}

/// Check that `t` is slot `slot` with `shape` and `elem`-byte elements, and
/// return its bytes.
fn check_tensor<'a>(
    t: &TensorRef<'a>,
    slot: TensorSlot,
    shape: &[usize],
    elem: usize,
) -> Result<&'a [u8]> {
    let mut name = heapless::String::<40>::new();
    write!(name, "{slot}").map_err(|_| Error::TensorName { slot })?;
    if t.name != name.as_str() {
        return Err(Error::TensorName { slot });
    }
    if t.shape.len() != shape.len()
        || t.shape
            .iter()
            .zip(shape)
            .any(|(&a, &b)| usize::try_from(a).ok() != Some(b))
    {
        return Err(Error::TensorShape { slot });
    }
    let mul = |a: usize, b: usize| a.checked_mul(b).ok_or(Error::SizeOverflow);
    let elements = shape.iter().try_fold(1usize, |acc, &d| mul(acc, d))?;
    let bytes = mul(elements, elem)?;
    if t.data.0.len() != bytes {
        return Err(Error::TensorLength {
            slot,
            expected: bytes,
            found: t.data.0.len(),
        });
    }
    Ok(t.data.0)
}

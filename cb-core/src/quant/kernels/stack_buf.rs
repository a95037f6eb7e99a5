//! Fixed-size stack buffers of which a call zeroes only the part it uses.
//!
//! The SIMD kernels keep their working buffers (an expanded patch, a padded
//! plane, an offset table) on the stack, sized for the largest layer they
//! take. Zeroing the whole of each, as `[0; N]` does, costs a small layer
//! that uses a fraction of them more than the work on the part it uses
//! (on a Cortex-M4, a store per word). [`StackBuf`] leaves the storage
//! uninitialised and hands out a zeroed prefix of the length a layer needs.

use core::mem::MaybeUninit;

/// Element types for which all-zero bytes are a valid value.
///
/// # Safety
///
/// Every implementor must be valid when all of its bytes are zero (plain
/// integers and arrays of them).
pub(super) unsafe trait Zeroable: Copy {}

// SAFETY: integers, and arrays of them, are valid at all-zero bytes.
unsafe impl Zeroable for u8 {}
// SAFETY: as above.
unsafe impl Zeroable for i16 {}
// SAFETY: as above.
unsafe impl Zeroable for i32 {}
// SAFETY: as above.
unsafe impl Zeroable for u32 {}
// SAFETY: as above.
unsafe impl<const M: usize> Zeroable for [u32; M] {}

/// Room for `N` elements of `T`, uninitialised until [`StackBuf::zeroed`]
/// hands out its first elements as zeros.
pub(super) struct StackBuf<T, const N: usize>(MaybeUninit<[T; N]>);

impl<T: Zeroable, const N: usize> StackBuf<T, N> {
    /// The uninitialised buffer (nothing is written).
    pub(super) const fn new() -> Self {
        Self(MaybeUninit::uninit())
    }

    /// The first `len` elements, each zero, or `None` if `len > N`.
    pub(super) fn zeroed(&mut self, len: usize) -> Option<&mut [T]> {
        if len > N {
            return None;
        }
        let p = self.0.as_mut_ptr().cast::<T>();
        // SAFETY: `p` is the start of the array's storage, `N` elements of
        // `T`, aligned for `T`. The first `len <= N` of them are written with
        // zero bytes, a valid `T` (`Zeroable`), before the slice over them is
        // made; the slice borrows `self` mutably, so nothing else reaches
        // them while it lives.
        unsafe {
            core::ptr::write_bytes(p, 0, len);
            Some(core::slice::from_raw_parts_mut(p, len))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prefix_is_zeroed_on_every_call_and_past_the_end_is_none() {
        let mut buf = StackBuf::<i16, 8>::new();
        let first = buf.zeroed(5).unwrap();
        assert_eq!(first, &[0; 5]);
        first.fill(-7);
        assert_eq!(buf.zeroed(8).unwrap(), &[0; 8]);
        assert_eq!(buf.zeroed(0).unwrap(), &[] as &[i16]);
        assert!(buf.zeroed(9).is_none());
        let mut quads = StackBuf::<[u32; 8], 3>::new();
        assert_eq!(quads.zeroed(3).unwrap(), &[[0u32; 8]; 3]);
    }
}

//! How a forward pass cuts the caller's scratch, for both precisions (in f32
//! elements for [`crate::Model`], in bytes for [`crate::quant::QuantModel`]):
//! `[act A][act B][patches][mu][sigma][policy logits][values]`.

use crate::error::{Error, Result};

/// Sizes, in elements, of the scratch regions of one forward pass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    act: usize,
    col: usize,
    latent: usize,
    actions: usize,
    values: usize,
    total: usize,
}

/// The regions of one forward pass's scratch.
pub(crate) struct Regions<'s, T> {
    /// The activation being read.
    pub cur: &'s mut [T],
    /// The activation being written (the two swap after each layer).
    pub next: &'s mut [T],
    /// Patches of the convolution being run.
    pub col: &'s mut [T],
    /// Posterior mean.
    pub mu: &'s mut [T],
    /// Sigma (pre-activation, then sigma in f32).
    pub sigma: &'s mut [T],
    /// Policy logits.
    pub policy: &'s mut [T],
    /// Values.
    pub value: &'s mut [T],
}

fn split<T>(buf: &mut [T], at: usize) -> Result<(&mut [T], &mut [T])> {
    let found = buf.len();
    buf.split_at_mut_checked(at)
        .ok_or(Error::ScratchTooSmall { needed: at, found })
}

/// An activation buffer shorter than the plan says: a planning bug.
const ACTIVATION: Error = Error::KernelLength {
    what: "activation buffer",
};

/// The first `len` elements of an activation buffer.
pub(crate) fn first<T>(buf: &[T], len: usize) -> Result<&[T]> {
    buf.get(..len).ok_or(ACTIVATION)
}

/// The first `len` elements of an activation buffer, to write.
pub(crate) fn first_mut<T>(buf: &mut [T], len: usize) -> Result<&mut [T]> {
    buf.get_mut(..len).ok_or(ACTIVATION)
}

impl Layout {
    /// Two activation buffers of `act`, a patch buffer of `col` and the
    /// heads' outputs (`latent` twice); `None` if the total overflows.
    pub fn new(
        act: usize,
        col: usize,
        latent: usize,
        actions: usize,
        values: usize,
    ) -> Option<Self> {
        let total = [act, act, col, latent, latent, actions, values]
            .iter()
            .try_fold(0usize, |acc, &n| acc.checked_add(n))?;
        Some(Self {
            act,
            col,
            latent,
            actions,
            values,
            total,
        })
    }

    /// Elements of scratch one forward pass needs.
    pub fn total(&self) -> usize {
        self.total
    }

    /// [`Error::ScratchTooSmall`] unless `scratch` holds [`Layout::total`]
    /// elements.
    pub fn check<T>(&self, scratch: &[T]) -> Result<()> {
        if scratch.len() < self.total {
            return Err(Error::ScratchTooSmall {
                needed: self.total,
                found: scratch.len(),
            });
        }
        Ok(())
    }

    /// Cut `scratch` into its regions.
    pub fn split<'s, T>(&self, scratch: &'s mut [T]) -> Result<Regions<'s, T>> {
        let (cur, rest) = split(scratch, self.act)?;
        let (next, rest) = split(rest, self.act)?;
        let (col, rest) = split(rest, self.col)?;
        let (mu, rest) = split(rest, self.latent)?;
        let (sigma, rest) = split(rest, self.latent)?;
        let (policy, rest) = split(rest, self.actions)?;
        let (value, _) = split(rest, self.values)?;
        Ok(Regions {
            cur,
            next,
            col,
            mu,
            sigma,
            policy,
            value,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_are_cut_in_order_and_short_scratch_is_an_error() {
        let l = Layout::new(5, 3, 2, 1, 4).unwrap();
        assert_eq!(l.total(), 5 + 5 + 3 + 2 + 2 + 1 + 4);
        let mut buf: [u8; 22] = core::array::from_fn(|i| i as u8);
        l.check(&buf).unwrap();
        let r = l.split(&mut buf).unwrap();
        assert_eq!(r.cur, &[0, 1, 2, 3, 4]);
        assert_eq!(r.next.len(), 5);
        assert_eq!(r.col, &[10, 11, 12]);
        assert_eq!((r.mu, r.sigma), (&mut [13, 14][..], &mut [15, 16][..]));
        assert_eq!((r.policy.len(), r.value), (1, &mut [18, 19, 20, 21][..]));
        assert_eq!(
            l.check(&buf[..21]),
            Err(Error::ScratchTooSmall {
                needed: 22,
                found: 21
            })
        );
        assert!(Layout::new(usize::MAX, 0, 0, 0, 0).is_none());
        assert_eq!(
            first(&buf, 23),
            Err(Error::KernelLength {
                what: "activation buffer"
            })
        );
    }
}

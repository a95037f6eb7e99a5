//! A uniform sample of every frame a run has offered (reservoir sampling,
//! Vitter's Algorithm R): CB-agg's memory of the frames seen so far, whose
//! current posteriors make its marginal `r(Z)`.

use rand::{Rng, SeedableRng, rngs::StdRng};

/// At most `capacity` frames of `frame_len` values, each frame offered so far
/// equally likely to be among them.
#[derive(Debug, Clone)]
pub struct FrameReservoir {
    frame_len: usize,
    capacity: usize,
    frames: Vec<f32>,
    /// Frames offered so far.
    seen: u64,
    rng: StdRng,
}

impl FrameReservoir {
    /// An empty reservoir of `capacity` frames of `frame_len` values, whose
    /// draws are seeded by `seed`.
    pub fn new(frame_len: usize, capacity: usize, seed: u64) -> Self {
        Self {
            frame_len,
            capacity,
            frames: Vec::with_capacity(capacity.saturating_mul(frame_len)),
            seen: 0,
            rng: StdRng::seed_from_u64(seed),
        }
    }

    /// Offer every whole frame of `frames` in order (a trailing partial
    /// frame is ignored): the first `capacity` are kept, then the `n`-th
    /// replaces a kept frame drawn at random with probability `capacity / n`.
    pub fn offer(&mut self, frames: &[f32]) {
        if self.frame_len == 0 || self.capacity == 0 {
            return;
        }
        for frame in frames.chunks_exact(self.frame_len) {
            self.seen += 1;
            if self.len() < self.capacity {
                self.frames.extend_from_slice(frame);
                continue;
            }
            let slot = self.rng.random_range(0..self.seen);
            if let Ok(slot) = usize::try_from(slot)
                && slot < self.capacity
            {
                let at = slot * self.frame_len;
                self.frames[at..at + self.frame_len].copy_from_slice(frame);
            }
        }
    }

    /// The kept frames, one after another.
    pub fn frames(&self) -> &[f32] {
        &self.frames
    }

    /// Frames kept.
    pub fn len(&self) -> usize {
        self.frames.len().checked_div(self.frame_len).unwrap_or(0)
    }

    /// Whether no frame is kept yet.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_first_frames_then_holds_its_capacity() {
        let mut r = FrameReservoir::new(2, 3, 7);
        r.offer(&[1.0, 1.0, 2.0, 2.0]);
        assert_eq!(r.len(), 2);
        assert_eq!(r.frames(), &[1.0, 1.0, 2.0, 2.0]);
        r.offer(&[3.0, 3.0, 4.0, 4.0, 5.0, 5.0, 9.0]);
        assert_eq!((r.len(), r.seen), (3, 5));
        // every kept frame is one of the offered ones, whole
        for f in r.frames().chunks_exact(2) {
            assert_eq!(f[0], f[1]);
            assert!((1.0..=5.0).contains(&f[0]));
        }
    }

    #[test]
    fn every_offered_frame_is_equally_likely_to_be_kept() {
        // 40 frames into 10 slots, 2,000 times: each frame kept in about a
        // quarter of the trials (binomial sd about 19 of 500).
        let mut kept = [0u32; 40];
        for trial in 0..2000 {
            let mut r = FrameReservoir::new(1, 10, trial);
            let frames: Vec<f32> = (0..40).map(|i| i as f32).collect();
            r.offer(&frames[..13]);
            r.offer(&frames[13..]);
            for &f in r.frames() {
                kept[f as usize] += 1;
            }
        }
        for (i, &k) in kept.iter().enumerate() {
            assert!((400..600).contains(&k), "frame {i} kept {k} times of 2000");
        }
    }

    #[test]
    fn an_empty_reservoir_keeps_nothing() {
        let mut r = FrameReservoir::new(4, 0, 1);
        r.offer(&[0.0; 8]);
        assert!(r.is_empty());
        assert_eq!(r.len(), 0);
    }
}

//! A synthetic greyscale camera: a bright disc drifting over a dark floor, with
//! an optional Random Box distraction (boxes of `N(0, 0.3)` pixel noise, as in
//! the paper's Section 5.1), rendered as `u8` pixels.

use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_distr::Normal;

/// Renders frames of `size x size` pixels.
pub struct Camera {
    size: usize,
    rng: StdRng,
    pos: [f32; 2],
    vel: [f32; 2],
}

impl Camera {
    /// A camera of `size x size` pixels, reproducible from `seed`.
    pub fn new(size: usize, seed: u64) -> Self {
        let c = size as f32 / 2.0;
        Self {
            size,
            rng: StdRng::seed_from_u64(seed),
            pos: [c, c],
            vel: [0.7, 0.4],
        }
    }

    /// Advance one step and render; with `distracted`, overlay 1 to 4 boxes of
    /// 7x7 pixel noise at random positions.
    pub fn frame(&mut self, distracted: bool) -> Vec<u8> {
        let n = self.size;
        for (p, v) in self.pos.iter_mut().zip(self.vel.iter_mut()) {
            *p += *v;
            if *p < 3.0 || *p > n as f32 - 3.0 {
                *v = -*v;
                *p += 2.0 * *v;
            }
        }
        let mut img = vec![0.1f32; n * n];
        for y in 0..n {
            for x in 0..n {
                let (dy, dx) = (y as f32 - self.pos[0], x as f32 - self.pos[1]);
                if dy * dy + dx * dx <= 6.25 {
                    img[y * n + x] = 0.9;
                }
            }
        }
        if distracted {
            let noise = Normal::new(0.0f32, 0.3).expect("constant parameters are valid");
            for _ in 0..self.rng.random_range(1..=4) {
                let (y0, x0) = (
                    self.rng.random_range(0..n.saturating_sub(7).max(1)),
                    self.rng.random_range(0..n.saturating_sub(7).max(1)),
                );
                for y in y0..(y0 + 7).min(n) {
                    for x in x0..(x0 + 7).min(n) {
                        img[y * n + x] += self.rng.sample(noise);
                    }
                }
            }
        }
        img.iter()
            .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_reproducible_and_distraction_changes_pixels() {
        let mut a = Camera::new(42, 1);
        let mut b = Camera::new(42, 1);
        assert_eq!(a.frame(false), b.frame(false));
        let clean = Camera::new(42, 5).frame(false);
        let noisy = Camera::new(42, 5).frame(true);
        assert_eq!(clean.len(), 42 * 42);
        assert_ne!(clean, noisy);
    }
}

//! The three task-irrelevant distractions of the paper's Section 5.1, on
//! single-channel images with pixels in [0, 1]:
//!
//! - **Random Box**: 1 to [`MAX_BOXES`] boxes of [`BOX_SIZE`] x [`BOX_SIZE`]
//!   pixels at uniformly random positions (fully inside the image, possibly
//!   overlapping); every pixel of a box gets noise `N(0, 0.3)` added.
//! - **Object**: an image of a different class, resized to [`OBJECT_SIZE`] x
//!   [`OBJECT_SIZE`] by area averaging, pasted over the image at a uniformly
//!   random position.
//! - **Pixel noise**: noise `N(0, 0.3)` added to every pixel.
//!
//! Every result is clamped to [0, 1]. The paper says only "a random number" of
//! boxes; 1 to 5 is this project's choice (5 boxes cover at most 31% of a 28x28
//! image). Noise is added rather than written over the box so the rule is the
//! same as the authors' Atari box distraction; on the black background of MNIST
//! the two are the same.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::error::TrainError;

/// Side of a Random Box, pixels.
pub const BOX_SIZE: usize = 7;
/// Most boxes in one Random Box distraction.
pub const MAX_BOXES: usize = 5;
/// Standard deviation of the pixel noise (boxes and pixel noise).
pub const NOISE_STD: f32 = 0.3;
/// Side of the pasted object, pixels.
pub const OBJECT_SIZE: usize = 12;

/// A distraction type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Distraction {
    /// Boxes of pixel noise.
    RandomBox,
    /// A shrunken image of another class.
    Object,
    /// Noise on every pixel.
    PixelNoise,
}

impl Distraction {
    /// All three, in the paper's table order (box, noise, object).
    pub const ALL: [Distraction; 3] = [Self::RandomBox, Self::PixelNoise, Self::Object];

    /// Short name used in file names and tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::RandomBox => "box",
            Self::Object => "object",
            Self::PixelNoise => "noise",
        }
    }
}

impl std::str::FromStr for Distraction {
    type Err = TrainError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "box" | "random-box" => Ok(Self::RandomBox),
            "object" => Ok(Self::Object),
            "noise" | "pixel-noise" => Ok(Self::PixelNoise),
            other => Err(TrainError::UnknownName {
                kind: "distraction",
                name: other.to_string(),
                expected: "box, object, noise".into(),
            }),
        }
    }
}

/// Image geometry the distractions work on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Geometry {
    /// Rows.
    pub height: usize,
    /// Columns.
    pub width: usize,
}

impl Geometry {
    /// Pixels per image.
    pub fn len(self) -> usize {
        self.height * self.width
    }

    /// Whether the image has no pixels.
    pub fn is_empty(self) -> bool {
        self.len() == 0
    }

    fn check(self, image: &[f32]) -> Result<(), TrainError> {
        if image.len() != self.len() || self.height < OBJECT_SIZE || self.width < OBJECT_SIZE {
            return Err(TrainError::InputShape(format!(
                "distraction on a {}-pixel image of geometry {}x{} (at least {OBJECT_SIZE}x{OBJECT_SIZE})",
                image.len(),
                self.height,
                self.width
            )));
        }
        Ok(())
    }
}

fn noise() -> Result<Normal<f32>, TrainError> {
    Normal::new(0.0, NOISE_STD).map_err(|_| TrainError::Internal("noise distribution"))
}

/// Add Random Box distraction to `image` in place.
pub fn random_box(image: &mut [f32], g: Geometry, rng: &mut impl Rng) -> Result<(), TrainError> {
    g.check(image)?;
    let n = noise()?;
    let boxes = rng.random_range(1..=MAX_BOXES);
    for _ in 0..boxes {
        let top = rng.random_range(0..=g.height - BOX_SIZE);
        let left = rng.random_range(0..=g.width - BOX_SIZE);
        for r in top..top + BOX_SIZE {
            for px in &mut image[r * g.width + left..r * g.width + left + BOX_SIZE] {
                *px = (*px + n.sample(rng)).clamp(0.0, 1.0);
            }
        }
    }
    Ok(())
}

/// Add pixel noise to every pixel of `image` in place.
pub fn pixel_noise(image: &mut [f32], g: Geometry, rng: &mut impl Rng) -> Result<(), TrainError> {
    g.check(image)?;
    let n = noise()?;
    for px in image.iter_mut() {
        *px = (*px + n.sample(rng)).clamp(0.0, 1.0);
    }
    Ok(())
}

/// Shrink `src` (geometry `g`) to `OBJECT_SIZE x OBJECT_SIZE` by averaging the
/// source pixels each output pixel covers (area resampling, fractional overlap
/// weighted).
pub fn shrink(src: &[f32], g: Geometry) -> Result<[f32; OBJECT_SIZE * OBJECT_SIZE], TrainError> {
    g.check(src)?;
    let mut out = [0.0f32; OBJECT_SIZE * OBJECT_SIZE];
    let sy = g.height as f64 / OBJECT_SIZE as f64;
    let sx = g.width as f64 / OBJECT_SIZE as f64;
    for (oy, row) in out.chunks_exact_mut(OBJECT_SIZE).enumerate() {
        let (y0, y1) = (oy as f64 * sy, (oy + 1) as f64 * sy);
        for (ox, o) in row.iter_mut().enumerate() {
            let (x0, x1) = (ox as f64 * sx, (ox + 1) as f64 * sx);
            let mut acc = 0.0f64;
            for y in y0.floor() as usize..(y1.ceil() as usize).min(g.height) {
                let wy = (y1.min(y as f64 + 1.0) - y0.max(y as f64)).max(0.0);
                for x in x0.floor() as usize..(x1.ceil() as usize).min(g.width) {
                    let wx = (x1.min(x as f64 + 1.0) - x0.max(x as f64)).max(0.0);
                    acc += wy * wx * f64::from(src[y * g.width + x]);
                }
            }
            *o = (acc / (sy * sx)) as f32;
        }
    }
    Ok(out)
}

/// Paste `donor` (an image of the same geometry, of another class), shrunk to
/// `OBJECT_SIZE x OBJECT_SIZE`, over `image` at a random position.
pub fn paste_object(
    image: &mut [f32],
    donor: &[f32],
    g: Geometry,
    rng: &mut impl Rng,
) -> Result<(), TrainError> {
    g.check(image)?;
    let patch = shrink(donor, g)?;
    let top = rng.random_range(0..=g.height - OBJECT_SIZE);
    let left = rng.random_range(0..=g.width - OBJECT_SIZE);
    for (r, row) in patch.chunks_exact(OBJECT_SIZE).enumerate() {
        let start = (top + r) * g.width + left;
        for (px, &v) in image[start..start + OBJECT_SIZE].iter_mut().zip(row) {
            *px = v.clamp(0.0, 1.0);
        }
    }
    Ok(())
}

/// Images of a split by class, to draw Object donors of a class other than the
/// corrupted image's.
pub struct DonorPool<'a> {
    images: &'a [f32],
    by_class: Vec<Vec<usize>>,
    g: Geometry,
}

impl<'a> DonorPool<'a> {
    /// A pool over `images` (`labels.len()` images of geometry `g`).
    pub fn new(images: &'a [f32], labels: &[u8], g: Geometry) -> Result<Self, TrainError> {
        if images.len() != labels.len() * g.len() {
            return Err(TrainError::InputShape(
                "donor pool: images and labels differ in count".into(),
            ));
        }
        let classes = labels
            .iter()
            .map(|&l| usize::from(l) + 1)
            .max()
            .unwrap_or(0);
        let mut by_class = vec![Vec::new(); classes];
        for (i, &l) in labels.iter().enumerate() {
            by_class[usize::from(l)].push(i);
        }
        Ok(Self {
            images,
            by_class,
            g,
        })
    }

    /// A random image of any class but `not`.
    pub fn donor(&self, not: u8, rng: &mut impl Rng) -> Result<&'a [f32], TrainError> {
        let others: usize = self
            .by_class
            .iter()
            .enumerate()
            .filter(|&(c, _)| c != usize::from(not))
            .map(|(_, v)| v.len())
            .sum();
        if others == 0 {
            return Err(TrainError::MissingData(format!(
                "no donor image of a class other than {not}"
            )));
        }
        let mut k = rng.random_range(0..others);
        for (c, members) in self.by_class.iter().enumerate() {
            if c == usize::from(not) {
                continue;
            }
            if k < members.len() {
                let i = members[k];
                return Ok(&self.images[i * self.g.len()..(i + 1) * self.g.len()]);
            }
            k -= members.len();
        }
        Err(TrainError::Internal("donor index out of range"))
    }
}

/// Apply `kind` to `image` (of class `label`), drawing an Object donor from
/// `pool`.
pub fn apply(
    kind: Distraction,
    image: &mut [f32],
    label: u8,
    pool: &DonorPool<'_>,
    rng: &mut impl Rng,
) -> Result<(), TrainError> {
    let g = pool.g;
    match kind {
        Distraction::RandomBox => random_box(image, g, rng),
        Distraction::PixelNoise => pixel_noise(image, g, rng),
        Distraction::Object => {
            let donor = pool.donor(label, rng)?;
            paste_object(image, donor, g, rng)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{SeedableRng, rngs::StdRng};

    const G: Geometry = Geometry {
        height: 28,
        width: 28,
    };

    #[test]
    fn random_box_touches_only_whole_boxes_and_stays_in_range() {
        for seed in 0..50 {
            let mut rng = StdRng::seed_from_u64(seed);
            let mut img = vec![0.5f32; G.len()];
            random_box(&mut img, G, &mut rng).unwrap();
            let changed: Vec<usize> = (0..G.len()).filter(|&i| img[i] != 0.5).collect();
            assert!(img.iter().all(|&p| (0.0..=1.0).contains(&p)));
            // At least one box of 49 pixels (a noise sample of exactly 0 is
            // vanishingly rare), at most MAX_BOXES of them.
            assert!(
                changed.len() >= 40,
                "seed {seed}: {} changed",
                changed.len()
            );
            assert!(changed.len() <= MAX_BOXES * BOX_SIZE * BOX_SIZE);
            // Every changed pixel lies in a 7x7 window fully inside the image
            // that is itself mostly changed.
            for &i in &changed {
                let (r, c) = (i / 28, i % 28);
                let inside = (r.saturating_sub(6)..=r.min(21)).any(|t| {
                    (c.saturating_sub(6)..=c.min(21)).any(|l| {
                        (t..t + 7)
                            .flat_map(|y| (l..l + 7).map(move |x| y * 28 + x))
                            .filter(|&j| img[j] != 0.5)
                            .count()
                            >= 40
                    })
                });
                assert!(inside, "seed {seed}: pixel {r},{c} outside any box");
            }
        }
    }

    #[test]
    fn pixel_noise_has_the_stated_spread_and_is_clamped() {
        let mut rng = StdRng::seed_from_u64(7);
        let mut img = vec![0.5f32; G.len()];
        let mut all = Vec::new();
        for _ in 0..50 {
            img.fill(0.5);
            pixel_noise(&mut img, G, &mut rng).unwrap();
            all.extend(img.iter().map(|&p| f64::from(p) - 0.5));
        }
        let n = all.len() as f64;
        let mean = all.iter().sum::<f64>() / n;
        let sd = (all.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n).sqrt();
        // Clamping at 0.5 +- 0.5 (1.67 sd) trims the spread slightly below 0.3.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((0.26..0.30).contains(&sd), "sd {sd}");
        let mut clamp = vec![0.95f32; G.len()];
        pixel_noise(&mut clamp, G, &mut rng).unwrap();
        assert!(clamp.iter().all(|&p| (0.0..=1.0).contains(&p)));
        assert!(clamp.contains(&1.0));
    }

    #[test]
    fn shrink_preserves_mean_and_a_constant() {
        let img: Vec<f32> = (0..G.len()).map(|i| (i % 28) as f32 / 27.0).collect();
        let s = shrink(&img, G).unwrap();
        let m_src = img.iter().sum::<f32>() / img.len() as f32;
        let m_dst = s.iter().sum::<f32>() / s.len() as f32;
        assert!((m_src - m_dst).abs() < 1e-5);
        let ones = shrink(&vec![1.0; G.len()], G).unwrap();
        assert!(ones.iter().all(|&p| (p - 1.0).abs() < 1e-6));
        // A horizontal ramp stays a ramp.
        assert!(s[..12].windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn object_is_a_12x12_patch_of_another_class() {
        let mut images = vec![0.0f32; 3 * G.len()];
        images[G.len()..2 * G.len()].fill(1.0); // class 1 is all white
        images[2 * G.len()..].fill(1.0); // class 1 too
        let labels = [0u8, 1, 1];
        let pool = DonorPool::new(&images, &labels, G).unwrap();
        for seed in 0..20 {
            let mut rng = StdRng::seed_from_u64(seed);
            let mut img = vec![0.0f32; G.len()];
            apply(Distraction::Object, &mut img, 0, &pool, &mut rng).unwrap();
            let white = img.iter().filter(|&&p| p == 1.0).count();
            assert_eq!(white, OBJECT_SIZE * OBJECT_SIZE);
        }
        // Only class 1 exists besides 0: a class-1 image has no donor.
        let mut rng = StdRng::seed_from_u64(0);
        let only_ones = [1u8, 1, 1];
        let pool = DonorPool::new(&images, &only_ones, G).unwrap();
        let mut img = vec![0.0f32; G.len()];
        assert!(apply(Distraction::Object, &mut img, 1, &pool, &mut rng).is_err());
    }

    #[test]
    fn distractions_are_seeded() {
        let run = |seed| {
            let mut rng = StdRng::seed_from_u64(seed);
            let mut img = vec![0.2f32; G.len()];
            random_box(&mut img, G, &mut rng).unwrap();
            pixel_noise(&mut img, G, &mut rng).unwrap();
            img
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }

    #[test]
    fn wrong_sizes_are_errors() {
        let mut rng = StdRng::seed_from_u64(0);
        let mut short = vec![0.0f32; 100];
        assert!(random_box(&mut short, G, &mut rng).is_err());
        assert!(pixel_noise(&mut short, G, &mut rng).is_err());
        let tiny = Geometry {
            height: 8,
            width: 8,
        };
        let mut img = vec![0.0f32; 64];
        assert!(random_box(&mut img, tiny, &mut rng).is_err());
        assert!("boxes".parse::<Distraction>().is_err());
        assert_eq!(
            "noise".parse::<Distraction>().unwrap(),
            Distraction::PixelNoise
        );
    }
}

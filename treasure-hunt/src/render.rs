//! Drawing a board state into a greyscale image.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::config::{BoxDistraction, Layout, WALL_VALUE, WorldConfig};
use crate::noise::Gaussian;

/// Pixel value of the agent's disc.
pub const AGENT_VALUE: f32 = 1.0;
/// Pixel value of the item's triangle.
pub const ITEM_VALUE: f32 = 0.6;

/// Whether pixel `(y, x)` of a `c x c` cell lies in the agent's disc (radius
/// 0.45 c around the cell centre, pixel centres tested).
fn in_disc(y: usize, x: usize, c: usize) -> bool {
    let r = 0.45 * c as f32;
    let (dy, dx) = (
        y as f32 + 0.5 - c as f32 / 2.0,
        x as f32 + 0.5 - c as f32 / 2.0,
    );
    dy * dy + dx * dx <= r * r
}

/// Whether pixel `(y, x)` of a `c x c` cell lies in the item's upward
/// triangle (apex at the top centre, base along the bottom row).
fn in_triangle(y: usize, x: usize, c: usize) -> bool {
    let half_width = (y as f32 + 1.0) / 2.0;
    ((x as f32 + 0.5) - c as f32 / 2.0).abs() <= half_width
}

/// Draw a shape into cell `(row, col)` of `img`.
fn stamp(
    img: &mut [f32],
    cfg: &WorldConfig,
    [row, col]: [u32; 2],
    value: f32,
    inside: fn(usize, usize, usize) -> bool,
) {
    let (c, side) = (cfg.cell_px as usize, cfg.image_side());
    let (y0, x0) = (row as usize * c, col as usize * c);
    for y in 0..c {
        for x in 0..c {
            if inside(y, x, c)
                && let Some(p) = img.get_mut((y0 + y) * side + x0 + x)
            {
                *p = value;
            }
        }
    }
}

/// Render the board: background 0, the agent, and the item if `item` is
/// given. `img` must hold `cfg.obs_len()` values (checked by the caller).
pub fn board(img: &mut [f32], cfg: &WorldConfig, agent: [u32; 2], item: Option<[u32; 2]>) {
    img.fill(0.0);
    if cfg.layout != Layout::Open {
        for row in 0..cfg.grid {
            for col in 0..cfg.grid {
                if cfg.is_wall([row, col]) {
                    stamp(img, cfg, [row, col], WALL_VALUE, |_, _, _| true);
                }
            }
        }
    }
    if let Some(item) = item {
        stamp(img, cfg, item, ITEM_VALUE, in_triangle);
    }
    stamp(img, cfg, agent, AGENT_VALUE, in_disc);
}

/// Add the Random Box distraction to `img` (a `side x side` image) and clamp
/// it to [0, 1]. Box positions and pixel noise come from a generator seeded
/// with `seed`, so the same seed draws the same boxes: the world keeps one
/// seed per frame instead of the frame itself.
pub fn boxes(img: &mut [f32], side: usize, spec: &BoxDistraction, seed: u64) {
    each_box_pixel(side, spec, seed, |i, noise| {
        if let Some(p) = img.get_mut(i) {
            *p = (*p + noise).clamp(0.0, 1.0);
        }
    });
}

/// Mark in `mask` (a `side x side` image) the pixels [`boxes`] changes with
/// the same `seed`; other pixels are left alone.
pub fn box_mask(mask: &mut [bool], side: usize, spec: &BoxDistraction, seed: u64) {
    each_box_pixel(side, spec, seed, |i, _| {
        if let Some(m) = mask.get_mut(i) {
            *m = true;
        }
    });
}

/// Call `f(pixel index, noise)` for every pixel of every box drawn from
/// `seed`, in drawing order (one generator sequence for both the frame and
/// its mask).
fn each_box_pixel(side: usize, spec: &BoxDistraction, seed: u64, mut f: impl FnMut(usize, f32)) {
    let s = spec.size_px as usize;
    if s == 0 || s > side {
        return; // a validated configuration never gets here
    }
    let mut rng = StdRng::seed_from_u64(seed);
    let mut noise = Gaussian::new(spec.std);
    let count = rng.random_range(spec.min_boxes..=spec.max_boxes);
    let span = (side - s) as u32;
    for _ in 0..count {
        let y0 = rng.random_range(0..=span) as usize;
        let x0 = rng.random_range(0..=span) as usize;
        for y in y0..y0 + s {
            for x in x0..x0 + s {
                f(y * side + x, noise.sample(&mut rng));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_in_a_three_pixel_cell() {
        let disc: Vec<bool> = (0..9).map(|i| in_disc(i / 3, i % 3, 3)).collect();
        let tri: Vec<bool> = (0..9).map(|i| in_triangle(i / 3, i % 3, 3)).collect();
        // a plus sign and a filled triangle: distinguishable shapes
        assert_eq!(
            disc,
            [false, true, false, true, true, true, false, true, false]
        );
        assert_eq!(
            tri,
            [false, true, false, true, true, true, true, true, true]
        );
    }
}

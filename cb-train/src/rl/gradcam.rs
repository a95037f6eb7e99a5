//! Grad-CAM (Selvaraju et al., 2017) of a trained policy, and how much of it
//! falls on the Random Box distraction: the measurement behind the paper's
//! Fig. 6 (a CB agent's policy stops attending to the boxes as training
//! goes on; the baselines' keep attending).
//!
//! For a frame, the map is `ReLU(sum_c alpha_c A_c)`, with `A` the trunk's
//! last convolutional activation ([`CbNet::conv_maps`]) and `alpha_c` the
//! spatial mean of the gradient of the chosen action's logit (the policy's
//! most probable action, before the softmax) with respect to `A_c`. The map
//! is resized to the frame bilinearly, each map cell placed at the centre of
//! its receptive field (from the convolutions' kernels, strides and padding,
//! [`receptive_centres`]). Its *distraction
//! mass* is the share of the map's sum on the pixels the boxes cover
//! ([`treasure_hunt::World::distraction_mask`]); a map spread evenly over
//! the frame scores the boxes' share of the frame's area.

use std::path::Path;

use burn::prelude::*;
use rand::{Rng, SeedableRng, rngs::StdRng};
use treasure_hunt::{Action, Onset, World, WorldConfig};

use crate::error::TrainError;
use crate::model::CbNet;

/// Distracted frames of a world and the boxes' pixels on each.
#[derive(Debug, Clone, PartialEq)]
pub struct DistractedFrames {
    /// Side of each frame in pixels.
    pub side: usize,
    /// Frames, `side * side` values each, row-major.
    pub frames: Vec<f32>,
    /// The boxes' pixels of each frame, aligned with `frames`.
    pub masks: Vec<bool>,
}

impl DistractedFrames {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len() / (self.side * self.side).max(1)
    }

    /// Whether there is no frame.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// `count` frames of a uniformly random agent on a world of `world` (its
/// onset replaced by "every frame distracted"), seeded by `seed`: the same
/// frames for every policy measured with the same settings.
pub fn distracted_frames(
    world: &WorldConfig,
    count: usize,
    seed: u64,
) -> Result<DistractedFrames, TrainError> {
    let cfg = WorldConfig {
        onset: Onset::Bernoulli { p: 1.0 },
        ..*world
    };
    let mut w = World::new(cfg, seed)?;
    let mut rng = StdRng::seed_from_u64(seed ^ 0x6CA3_0001);
    let len = cfg.obs_len();
    let mut frames = vec![0.0; count * len];
    let mut masks = vec![false; count * len];
    for (frame, mask) in frames
        .chunks_exact_mut(len)
        .zip(masks.chunks_exact_mut(len))
    {
        w.step(Action::ALL[rng.random_range(0..Action::ALL.len())]);
        w.render_into(frame)?;
        w.distraction_mask(mask)?;
    }
    Ok(DistractedFrames {
        side: cfg.image_side(),
        frames,
        masks,
    })
}

/// The Grad-CAM map of each frame (`side * side` values in `frames`, pixels
/// in [0, 1] as the policy sees them) for the policy's most probable action,
/// at frame resolution. `net` must be on an autodiff device (a checkpoint
/// loaded onto [`crate::train::training_device`]).
pub fn grad_cam(net: &CbNet, frames: &[f32], side: usize) -> Result<Vec<Vec<f32>>, TrainError> {
    let len = side * side;
    if len == 0 || frames.is_empty() || !frames.len().is_multiple_of(len) {
        return Err(TrainError::Config(format!(
            "Grad-CAM needs whole {side} x {side} frames, got {} values",
            frames.len()
        )));
    }
    let n = frames.len() / len;
    let policy = net.policy.as_ref().ok_or(TrainError::Internal(
        "Grad-CAM of a network without a policy head",
    ))?;
    let device = crate::train::training_device();
    let x = Tensor::<4>::from_data(
        TensorData::new(frames.to_vec(), [n, 1, side, side]),
        &device,
    );
    // The maps as a leaf of their own, so the gradient stops there.
    let maps = net.conv_maps(x).detach().require_grad();
    let [_, c, h, w] = maps.dims();
    let logits = policy.forward(net.features_from_maps(maps.clone()));
    let actions = logits.clone().argmax(1); // [n, 1]
    let picked = logits.gather(1, actions).sum();
    let grads = picked.backward();
    let grad = maps
        .grad(&grads)
        .ok_or(TrainError::Internal("no gradient reached the conv maps"))?;
    let alpha = grad.mean_dim(3).mean_dim(2); // [n, c, 1, 1]
    let maps = maps.inner();
    let cam = (maps * alpha).sum_dim(1); // [n, 1, h, w]
    let cam = burn::tensor::activation::relu(cam);
    let values = crate::export::values(cam)?;
    if c == 0 {
        return Err(TrainError::Internal("conv maps without channels"));
    }
    let centres = receptive_centres(&net.arch);
    Ok(values
        .chunks_exact(h * w)
        .map(|m| resize_bilinear(m, [h, w], side, centres))
        .collect())
}

/// Where the trunk's conv maps sit on the frame: map cell `j` of axis `a` is
/// centred on input pixel `scale[a] * j + offset[a]` (pixel indices), composed
/// over the convolutions before the first Flatten (a layer of kernel `k`,
/// stride `s` and padding `p` centres its output `j` on its input pixel
/// `s * j - p + (k - 1) / 2`).
pub fn receptive_centres(arch: &cb_core::blob::Architecture) -> ([f32; 2], [f32; 2]) {
    let (mut scale, mut offset) = ([1.0f32; 2], [0.0f32; 2]);
    for layer in &arch.layers {
        match *layer {
            cb_core::blob::Layer::Conv2d {
                kernel,
                stride,
                padding,
                ..
            } => {
                for a in 0..2 {
                    let half = (f32::from(kernel[a]) - 1.0) / 2.0;
                    offset[a] += scale[a] * (half - f32::from(padding[a]));
                    scale[a] *= f32::from(stride[a]);
                }
            }
            cb_core::blob::Layer::Flatten => break,
            _ => {}
        }
    }
    (scale, offset)
}

/// `src` (`h x w`, row-major) resized to `side x side` by bilinear
/// interpolation, source cell `j` of axis `a` sitting on output pixel
/// `scale[a] * j + offset[a]` (edges clamped).
pub fn resize_bilinear(
    src: &[f32],
    [h, w]: [usize; 2],
    side: usize,
    (scale, offset): ([f32; 2], [f32; 2]),
) -> Vec<f32> {
    let coord = |o: usize, n: usize, a: usize| -> (usize, usize, f32) {
        let p = ((o as f32 - offset[a]) / scale[a]).clamp(0.0, (n - 1) as f32);
        let i = p.floor() as usize;
        let j = (i + 1).min(n - 1);
        (i, j, p - i as f32)
    };
    let mut out = Vec::with_capacity(side * side);
    for y in 0..side {
        let (y0, y1, fy) = coord(y, h, 0);
        for x in 0..side {
            let (x0, x1, fx) = coord(x, w, 1);
            let at = |r: usize, c: usize| src[r * w + c];
            let top = at(y0, x0) * (1.0 - fx) + at(y0, x1) * fx;
            let bottom = at(y1, x0) * (1.0 - fx) + at(y1, x1) * fx;
            out.push(top * (1.0 - fy) + bottom * fy);
        }
    }
    out
}

/// Share of `cam`'s sum on the pixels of `mask`; `None` for an all-zero map
/// (the chosen logit does not increase with any map: no attribution).
pub fn distraction_mass(cam: &[f32], mask: &[bool]) -> Option<f64> {
    let total: f64 = cam.iter().map(|&v| f64::from(v)).sum();
    if total <= 0.0 || !total.is_finite() {
        return None;
    }
    let on: f64 = cam
        .iter()
        .zip(mask)
        .filter(|(_, m)| **m)
        .map(|(&v, _)| f64::from(v))
        .sum();
    Some(on / total)
}

/// One policy's Grad-CAM over a set of distracted frames.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CamSummary {
    /// Mean distraction mass over the frames with a non-zero map.
    pub mass: f64,
    /// Mean share of the frame's area the boxes cover (what an evenly
    /// spread map would score), over all frames.
    pub area: f64,
    /// Frames with a non-zero map.
    pub frames: usize,
}

/// Grad-CAM of `net` on `frames`, summarised.
pub fn summarise(net: &CbNet, frames: &DistractedFrames) -> Result<CamSummary, TrainError> {
    let len = frames.side * frames.side;
    let cams = grad_cam(net, &frames.frames, frames.side)?;
    let (mut mass, mut area, mut n) = (0.0, 0.0, 0usize);
    for (cam, mask) in cams.iter().zip(frames.masks.chunks_exact(len)) {
        area += mask.iter().filter(|&&b| b).count() as f64 / len as f64;
        if let Some(m) = distraction_mass(cam, mask) {
            mass += m;
            n += 1;
        }
    }
    Ok(CamSummary {
        mass: if n == 0 { f64::NAN } else { mass / n as f64 },
        area: area / cams.len().max(1) as f64,
        frames: n,
    })
}

/// Frames [`run_summaries`] measures every policy of an experiment on.
pub const FRAMES: usize = 256;

/// Grad-CAM of a run's early and last policies (`checkpoint-early/`,
/// `checkpoint/` under `run`), each `Ok(None)` where the run has no such
/// checkpoint (runs written before the early one existed) and an error
/// where one does not load (so a caller can still report the others).
pub fn run_summaries(
    run: &Path,
    frames: &DistractedFrames,
) -> [Result<Option<CamSummary>, TrainError>; 2] {
    let one = |name: &str| -> Result<Option<CamSummary>, TrainError> {
        let dir = run.join(name);
        if !dir.join("meta.json").is_file() {
            return Ok(None);
        }
        summarise(&load_policy(&dir)?, frames).map(Some)
    };
    [one(crate::rl::ppo::EARLY_CHECKPOINT), one("checkpoint")]
}

/// Load a run's policy checkpoint (`checkpoint/` or `checkpoint-early/`)
/// onto the autodiff device, ready for [`grad_cam`].
pub fn load_policy(dir: &Path) -> Result<CbNet, TrainError> {
    let optim = burn::optim::AdamConfig::new().init();
    let (net, _, _) = crate::checkpoint::load(dir, optim, &crate::train::training_device())?;
    Ok(net)
}

/// Frames the Fig. 6 figure shows (the first of the measured set).
pub const SHOWN: usize = 4;

/// One policy's row of the Fig. 6 figure.
pub struct FigureRow {
    /// Row label (method, and early or late).
    pub label: String,
    /// The policy's checkpoint folder.
    pub checkpoint: std::path::PathBuf,
}

/// The paper's Fig. 6 as a PNG at `path`: the first [`SHOWN`] frames of
/// `frames`, then one row per policy of `rows` with its Grad-CAM map over
/// each frame. A row whose checkpoint folder does not exist is left out;
/// one that does not load is left out and named in the returned list (so
/// the others are still drawn). Writes nothing when no row is left.
/// Returns whether it wrote the figure, and the rows that failed.
pub fn write_figure(
    path: &Path,
    title: &str,
    frames: &DistractedFrames,
    rows: &[FigureRow],
) -> Result<(bool, Vec<String>), TrainError> {
    use crate::plot::{OverlayRow, overlay_grid};
    let len = frames.side * frames.side;
    let shown = SHOWN.min(frames.len());
    let images: Vec<Vec<f32>> = frames
        .frames
        .chunks_exact(len.max(1))
        .take(shown)
        .map(<[f32]>::to_vec)
        .collect();
    let sub = frames.frames.get(..shown * len).unwrap_or(&[]);
    let mut grid = vec![OverlayRow {
        label: "frames".into(),
        cells: images.iter().map(|f| (f.clone(), None)).collect(),
    }];
    let mut failures = Vec::new();
    for row in rows {
        if !row.checkpoint.join("meta.json").is_file() {
            continue;
        }
        match load_policy(&row.checkpoint).and_then(|net| grad_cam(&net, sub, frames.side)) {
            Ok(cams) => grid.push(OverlayRow {
                label: row.label.clone(),
                cells: images
                    .iter()
                    .cloned()
                    .zip(cams.into_iter().map(Some))
                    .collect(),
            }),
            Err(e) => failures.push(format!("{}: {e}", row.checkpoint.display())),
        }
    }
    let written = grid.len() > 1;
    if written {
        overlay_grid(path, title, frames.side, &grid)?;
    }
    Ok((written, failures))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_resize_keeps_constants_and_interpolates_between_centres() {
        let at = ([3.0, 3.0], [1.0, 1.0]);
        assert!(
            resize_bilinear(&[2.0; 4], [2, 2], 6, at)
                .iter()
                .all(|&v| (v - 2.0).abs() < 1e-6)
        );
        // two columns 0 and 1 whose centres land at output x = 1 and 4: the
        // pixels outside hold the end values, those between interpolate
        let r = resize_bilinear(&[0.0, 1.0, 0.0, 1.0], [2, 2], 6, at);
        let want = [0.0, 0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0, 1.0];
        for row in r.chunks(6) {
            assert!(
                row.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6),
                "{row:?}"
            );
        }
    }

    #[test]
    fn receptive_centres_compose_over_the_convolutions() {
        use cb_core::blob::{Activation, Architecture, Heads, InputShape, Layer};
        let conv = |k, s, p| Layer::Conv2d {
            out_channels: 4,
            kernel: [k, k],
            stride: [s, s],
            padding: [p, p],
        };
        let arch = |layers: Vec<Layer>| Architecture {
            input: InputShape {
                channels: 1,
                height: 24,
                width: 24,
            },
            layers: heapless::Vec::from_slice(&layers).unwrap(),
            heads: Heads {
                latent: None,
                policy_actions: Some(5),
                value_outputs: None,
            },
        };
        // two 3x3 stride-2 convs padded by 1: output j centred on input 4j
        let leaky = Layer::Activation(Activation::LeakyRelu { slope: 0.2 });
        let a = arch(vec![conv(3, 2, 1), leaky, conv(3, 2, 1), Layer::Flatten]);
        assert_eq!(receptive_centres(&a), ([4.0, 4.0], [0.0, 0.0]));
        // 4x4 stride 2 unpadded: output j covers input 2j..2j+3, centre 2j + 1.5
        let b = arch(vec![conv(4, 2, 0), Layer::Flatten]);
        assert_eq!(receptive_centres(&b), ([2.0, 2.0], [1.5, 1.5]));
    }

    #[test]
    fn distraction_mass_is_the_share_on_the_mask() {
        let cam = [1.0, 3.0, 0.0, 4.0];
        let mask = [true, false, true, true];
        assert_eq!(distraction_mass(&cam, &mask), Some(5.0 / 8.0));
        assert_eq!(distraction_mass(&[0.0; 4], &mask), None);
    }

    #[test]
    fn frames_are_all_distracted_and_reproducible() {
        let world = WorldConfig::default();
        let a = distracted_frames(&world, 8, 3).unwrap();
        assert_eq!(a, distracted_frames(&world, 8, 3).unwrap());
        assert_eq!(a.len(), 8);
        let len = a.side * a.side;
        for m in a.masks.chunks_exact(len) {
            assert!(m.iter().any(|&b| b), "a frame without boxes");
        }
    }
}

//! A 2-D convolution as an explicit im2col gather and one matrix product,
//! built from burn tensor operations so that burn's autodiff differentiates
//! it.
//!
//! Why: burn-flex computes a convolution's weight gradient as another
//! convolution (input and output gradient swapped into batch and kernel),
//! and on the trainer's small networks that step alone took about a quarter
//! of a PPO update in a profile. Written as `cols(x) · W^T`, the forward pass
//! and both gradients are GEMMs (`dW = cols^T · dY`, `dcols = dY · W`), and
//! the gather's backward is a scatter-add.
//!
//! The result equals [`Conv2d::forward`] up to f32 summation order (the
//! tests compare values and gradients).

use burn::nn::conv::Conv2d;
use burn::prelude::*;

/// Which implementation computes the trunk's convolutions in burn.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum ConvKernel {
    /// im2col gather and one matrix product ([`conv2d`]): the default.
    #[default]
    Gemm,
    /// burn's own [`Conv2d::forward`].
    Burn,
}

impl ConvKernel {
    /// Name in settings files and flags.
    pub fn key(self) -> &'static str {
        match self {
            ConvKernel::Gemm => "gemm",
            ConvKernel::Burn => "burn",
        }
    }
}

impl std::fmt::Display for ConvKernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

/// The geometry of one convolution (no dilation, one group).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvGeometry {
    /// Kernel `[height, width]`.
    pub kernel: [usize; 2],
    /// Stride `[height, width]`.
    pub stride: [usize; 2],
    /// Zero padding on each side `[height, width]`.
    pub padding: [usize; 2],
}

impl ConvGeometry {
    /// Output `[height, width]` of an `h x w` input, `None` when the kernel
    /// does not fit the padded input or a stride is zero.
    pub fn output(&self, h: usize, w: usize) -> Option<[usize; 2]> {
        let side = |n: usize, k: usize, s: usize, p: usize| {
            let padded = n + 2 * p;
            (s > 0 && k > 0 && padded >= k).then(|| (padded - k) / s + 1)
        };
        Some([
            side(h, self.kernel[0], self.stride[0], self.padding[0])?,
            side(w, self.kernel[1], self.stride[1], self.padding[1])?,
        ])
    }

    /// For each kernel tap `(ky, kx)` (row-major) and each output position
    /// (row-major), the flat input index `iy * w + ix` it reads, or `h * w`
    /// (a zero appended to every input row) where it falls in the padding.
    pub fn gather_indices(&self, h: usize, w: usize) -> Option<Vec<i64>> {
        let [ho, wo] = self.output(h, w)?;
        let [kh, kw] = self.kernel;
        let [sh, sw] = self.stride;
        let [ph, pw] = self.padding;
        let mut idx = Vec::with_capacity(kh * kw * ho * wo);
        for ky in 0..kh {
            for kx in 0..kw {
                for oy in 0..ho {
                    for ox in 0..wo {
                        let iy = (oy * sh + ky).checked_sub(ph).filter(|&y| y < h);
                        let ix = (ox * sw + kx).checked_sub(pw).filter(|&x| x < w);
                        idx.push(match (iy, ix) {
                            (Some(y), Some(x)) => (y * w + x) as i64,
                            _ => (h * w) as i64,
                        });
                    }
                }
            }
        }
        Some(idx)
    }
}

/// `conv`'s output on `x` `[batch, C, H, W]` with geometry `g`, computed as
/// im2col and a matrix product. Falls back to [`Conv2d::forward`] for what
/// this form does not cover (groups, dilation) or a kernel that does not fit.
pub fn conv2d(conv: &Conv2d, g: ConvGeometry, x: Tensor<4>) -> Tensor<4> {
    let [b, c, h, w] = x.dims();
    let [o, c_w, kh, kw] = conv.weight.dims();
    let plain = conv.groups == 1 && conv.dilation == [1, 1] && c_w == c && [kh, kw] == g.kernel;
    let (Some([ho, wo]), Some(idx), true) = (g.output(h, w), g.gather_indices(h, w), plain) else {
        return conv.forward(x);
    };
    let device = x.device();
    let taps = kh * kw;
    let positions = ho * wo;
    let n = idx.len();
    let rows = x.reshape([b * c, h * w]);
    let rows = if g.padding == [0, 0] {
        rows
    } else {
        Tensor::cat(vec![rows, Tensor::zeros([b * c, 1], &device)], 1)
    };
    let idx = Tensor::<1, Int>::from_data(TensorData::new(idx, [n]), &device);
    // [b*c, taps*positions] -> [b, c*taps, positions]: already in the order
    // the product needs, so no transposed copy of the columns is made.
    let cols = rows.select(1, idx).reshape([b, c * taps, positions]);
    let weight = conv.weight.val().reshape([1, o, c * taps]);
    // [1, o, c*taps] x [b, c*taps, positions] -> [b, o, positions]
    let mut y = weight.matmul(cols);
    if let Some(bias) = &conv.bias {
        y = y + bias.val().reshape([1, o, 1]);
    }
    y.reshape([b, o, ho, wo])
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::PaddingConfig2d;
    use burn::nn::conv::Conv2dConfig;

    fn device() -> Device {
        Device::flex().autodiff()
    }

    fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        let a = a.into_data().try_into_vec::<f32>().unwrap();
        let b = b.into_data().try_into_vec::<f32>().unwrap();
        assert_eq!(a.len(), b.len());
        a.iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max)
    }

    #[test]
    fn indices_point_into_the_input_or_at_the_padding_zero() {
        let g = ConvGeometry {
            kernel: [3, 3],
            stride: [2, 2],
            padding: [1, 1],
        };
        assert_eq!(g.output(24, 24), Some([12, 12]));
        let idx = g.gather_indices(4, 4).unwrap();
        // 2 x 2 outputs, 9 taps; tap (0, 0) of output (0, 0) is padding
        assert_eq!(idx.len(), 36);
        assert_eq!(idx[0], 16);
        // tap (1, 1) (the centre) of output (1, 1) reads input (2, 2)
        assert_eq!(idx[4 * 4 + 3], 2 * 4 + 2);
        let too_big = ConvGeometry {
            kernel: [5, 5],
            stride: [1, 1],
            padding: [0, 0],
        };
        assert_eq!(too_big.output(4, 4), None);
        assert!(too_big.gather_indices(4, 4).is_none());
    }

    #[test]
    fn values_and_gradients_match_burns_convolution() {
        let device = device();
        // (channels in, out, kernel, stride, padding, input side)
        let cases = [
            (1, 8, 3, 2, 1, 24),
            (8, 16, 3, 2, 1, 12),
            (1, 16, 4, 2, 0, 28),
            (16, 32, 4, 2, 0, 13),
            (3, 5, 2, 1, 2, 7),
            (2, 4, 3, 3, 0, 10),
        ];
        for (k, &(ci, co, kernel, stride, pad, side)) in cases.iter().enumerate() {
            device.seed(k as u64);
            let conv = Conv2dConfig::new([ci, co], [kernel, kernel])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
                .init(&device);
            let g = ConvGeometry {
                kernel: [kernel, kernel],
                stride: [stride, stride],
                padding: [pad, pad],
            };
            let x = Tensor::<4>::random(
                [3, ci, side, side],
                burn::tensor::Distribution::Normal(0.0, 1.0),
                &device,
            )
            .require_grad();
            let ours = conv2d(&conv, g, x.clone());
            let theirs = conv.forward(x.clone());
            assert_eq!(ours.dims(), theirs.dims(), "case {k}");
            let diff = max_abs_diff(ours.clone(), theirs.clone());
            assert!(diff < 1e-4, "case {k}: values differ by {diff}");
            // the same scalar loss through each: every gradient agrees
            let weights = Tensor::<4>::random(
                ours.dims(),
                burn::tensor::Distribution::Normal(0.0, 1.0),
                &device,
            );
            let g_ours = (ours * weights.clone()).sum().backward();
            let g_theirs = (theirs * weights).sum().backward();
            let dx = |g: &burn::tensor::Gradients| x.grad(g).unwrap();
            let dw = |g: &burn::tensor::Gradients| conv.weight.val().grad(g).unwrap();
            let db =
                |g: &burn::tensor::Gradients| conv.bias.as_ref().unwrap().val().grad(g).unwrap();
            let diff = max_abs_diff(dx(&g_ours), dx(&g_theirs));
            assert!(diff < 1e-4, "case {k}: input gradients differ by {diff}");
            let diff = max_abs_diff(dw(&g_ours), dw(&g_theirs));
            assert!(diff < 1e-3, "case {k}: weight gradients differ by {diff}");
            let diff = max_abs_diff(db(&g_ours), db(&g_theirs));
            assert!(diff < 1e-3, "case {k}: bias gradients differ by {diff}");
        }
    }
}

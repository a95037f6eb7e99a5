//! Activations written for burn-flex's autodiff: the same functions as
//! `burn::tensor::activation`'s, built from operations that have dedicated
//! kernels.

use burn::prelude::*;
use burn::tensor::activation;

/// Leaky ReLU as `relu(x) - slope * relu(-x)`.
///
/// Same values as `burn::tensor::activation::leaky_relu` for every `x`
/// (each side is one exact product), and the same gradient everywhere but at
/// exactly 0, where it takes the other subgradient (0 instead of 1). Why:
/// burn's autodiff builds leaky ReLU from a comparison and `mask_where`,
/// whose forward and backward on burn-flex walk strided tensors element by
/// element; on the static experiment's compressor that was about a quarter
/// of a training step, and this form makes the step about 1.35x faster (a
/// cell of the experiment 1.2x)
/// (`docs/results/cb-train-trainer.md`).
pub fn leaky_relu<const D: usize>(x: Tensor<D>, slope: f32) -> Tensor<D> {
    activation::relu(x.clone()) - activation::relu(x.neg()).mul_scalar(slope)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_into_vec::<f32>().unwrap()
    }

    #[test]
    fn leaky_relu_equals_burns_in_value_and_gradient() {
        let device = crate::train::training_device();
        // non-contiguous as in the trunk (a transposed view), no exact zeros
        let v: Vec<f32> = (0..600)
            .map(|i| ((i * 7919 % 1201) as f32 - 600.5) * 1e-2)
            .collect();
        let input = || {
            Tensor::<2>::from_data(TensorData::new(v.clone(), [20, 30]), &device)
                .swap_dims(0, 1)
                .require_grad()
        };
        let upstream = Tensor::<2>::from_data(
            TensorData::new((0..600).map(|i| (i % 7) as f32 - 3.1).collect(), [30, 20]),
            &device,
        );
        for slope in [0.01f32, 0.2, 0.0] {
            let (a, b) = (input(), input());
            let ya = leaky_relu(a.clone(), slope);
            let yb = activation::leaky_relu(b.clone(), f64::from(slope));
            assert_eq!(values(ya.clone()), values(yb.clone()), "slope {slope}");
            let ga = (ya * upstream.clone()).sum().backward();
            let gb = (yb * upstream.clone()).sum().backward();
            let (ga, gb) = (a.grad(&ga).unwrap(), b.grad(&gb).unwrap());
            assert_eq!(values(ga), values(gb), "slope {slope}");
        }
    }
}

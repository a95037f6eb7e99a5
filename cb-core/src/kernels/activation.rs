//! Element-wise activations, in place.

use crate::blob::Activation;

/// Apply `act` to every element of `xs`.
pub fn apply(act: Activation, xs: &mut [f32]) {
    match act {
        Activation::Identity => {}
        // A compare and select rather than `f32::max`, which the Cortex-M4
        // (no VMAXNM) runs as a call to `fmaxf` per element; NaN maps to 0
        // as with `max`, and -0.0 to +0.0 (`max` kept -0.0; the next layer
        // adds the same products either way, as dense skips both zeros).
        Activation::Relu => xs
            .iter_mut()
            .for_each(|x| *x = if *x > 0.0 { *x } else { 0.0 }),
        Activation::LeakyRelu { slope } => xs
            .iter_mut()
            .for_each(|x| *x = if *x >= 0.0 { *x } else { *x * slope }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relu_and_leaky_relu_by_hand() {
        let mut a = [-2.0, -0.0, 0.0, 3.5];
        apply(Activation::Relu, &mut a);
        assert_eq!(a, [0.0, 0.0, 0.0, 3.5]);
        let mut b = [-2.0, 1.0, -10.0, 0.0];
        apply(Activation::LeakyRelu { slope: 0.2 }, &mut b);
        assert_eq!(b, [-0.4, 1.0, -2.0, 0.0]);
        let mut c = [-1.0, 2.0];
        apply(Activation::Identity, &mut c);
        assert_eq!(c, [-1.0, 2.0]);
    }
}

//! Element-wise int8 activations, in place: ReLU and TFLM's leaky ReLU.

use crate::blob::Requant;
use crate::quant::fixed::multiply_by_quantized_multiplier;

/// ReLU in place: real `max(x, 0)` is `max(q, zp)` on the same scale.
pub(crate) fn relu(x: &mut [i8], zp: i32) {
    let zp = zp.clamp(-128, 127) as i8;
    for v in x {
        *v = (*v).max(zp);
    }
}

/// Leaky ReLU in place, as TFLM's int8 kernel computes it: `q - in_zp`
/// rescaled by `identity` when non-negative, by `alpha` (the slope folded in)
/// when negative, plus `out_zp`, clamped to int8.
pub(crate) fn leaky_relu(x: &mut [i8], in_zp: i32, out_zp: i32, identity: Requant, alpha: Requant) {
    for v in x {
        let d = i32::from(*v) - in_zp;
        let r = if d >= 0 { identity } else { alpha };
        let y = multiply_by_quantized_multiplier(d, r).saturating_add(out_zp);
        *v = y.clamp(-128, 127) as i8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quant::fixed::quantize_multiplier;
    use crate::quant::kernels::testing::oracle;

    fn all_int8() -> [i8; 256] {
        core::array::from_fn(|i| (i as i32 - 128) as i8)
    }

    #[test]
    fn relu_clamps_at_the_zero_point() {
        for zp in [-128, -5, 0, 17, 127] {
            let mut x = all_int8();
            relu(&mut x, zp);
            for (i, &v) in x.iter().enumerate() {
                let q = i as i32 - 128;
                assert_eq!(i32::from(v), q.max(zp), "q {q} zp {zp}");
            }
        }
        let mut x = [-3i8, 4];
        relu(&mut x, 0);
        assert_eq!(x, [0, 4]);
    }

    #[test]
    fn leaky_relu_matches_the_oracle_for_every_input() {
        // Rescales that shrink, keep and grow (the last saturates both ends).
        for (id, slope, in_zp, out_zp) in [
            (0.5, 0.1, 0, 0),
            (1.0, 0.2, -128, -128),
            (0.9, 0.01, 12, -3),
            (3.0, 2.0, 0, 5),
        ] {
            let identity = quantize_multiplier(id).unwrap();
            let alpha = quantize_multiplier(id * slope).unwrap();
            let mut x = all_int8();
            leaky_relu(&mut x, in_zp, out_zp, identity, alpha);
            for (i, &v) in x.iter().enumerate() {
                let d = i64::from(i as i32 - 128 - in_zp);
                let r = if d >= 0 { identity } else { alpha };
                // `oracle` is `clamp(mbqm(d, r) + out_zp)` in i64.
                assert_eq!(
                    v,
                    oracle(d, r, out_zp),
                    "input {} ({id}, {slope})",
                    i as i32 - 128
                );
            }
        }
    }

    #[test]
    fn leaky_relu_by_hand() {
        // Identity 1, slope 0.25, zero points 0: 8 -> 8, -8 -> -2, -127 ->
        // -31.75 -> -32, 127 -> 127.
        let identity = quantize_multiplier(1.0).unwrap();
        let alpha = quantize_multiplier(0.25).unwrap();
        let mut x = [8i8, -8, -127, 127, 0];
        leaky_relu(&mut x, 0, 0, identity, alpha);
        assert_eq!(x, [8, -2, -32, 127, 0]);
    }
}

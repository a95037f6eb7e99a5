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

/// [`leaky_relu`] for a layer: one of more than 256 values goes through a
/// table of [`leaky_relu`]'s outputs for the 256 int8 inputs (it is a
/// function of the one input value), built by [`leaky_relu`] itself first,
/// so the outputs are the same bit for bit. The table costs 256 rescales
/// once per call and then a load per value, where each value's own rescale
/// takes about 40 instructions on a Cortex-M4 (the novelty demo's two
/// leaky ReLUs, 3,504 values, took 180,000 of its 770,000 instructions per
/// image). The same code on every platform and level.
pub(crate) fn leaky_relu_layer(
    x: &mut [i8],
    in_zp: i32,
    out_zp: i32,
    identity: Requant,
    alpha: Requant,
) {
    if x.len() > TABLE {
        // table[b] is the output for the input whose byte is b.
        let mut table: [i8; TABLE] = core::array::from_fn(|b| b as u8 as i8);
        leaky_relu(&mut table, in_zp, out_zp, identity, alpha);
        for v in x {
            if let Some(&y) = table.get(usize::from(*v as u8)) {
                *v = y;
            }
        }
        return;
    }
    leaky_relu(x, in_zp, out_zp, identity, alpha);
}

/// Entries of the leaky ReLU table: one per int8 value.
const TABLE: usize = 256;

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
            // Every int8 input once (the per-value loop), and three times
            // over in a scrambled order (long enough for the table).
            let once = all_int8();
            let thrice: [i8; 768] = core::array::from_fn(|i| ((i * 97 + 11) % 256) as u8 as i8);
            for x in [&once[..], &thrice[..]] {
                let mut y = [0i8; 768];
                let y = &mut y[..x.len()];
                y.copy_from_slice(x);
                leaky_relu_layer(y, in_zp, out_zp, identity, alpha);
                for (&q, &v) in x.iter().zip(y.iter()) {
                    let d = i64::from(i32::from(q) - in_zp);
                    let r = if d >= 0 { identity } else { alpha };
                    // `oracle` is `clamp(mbqm(d, r) + out_zp)` in i64.
                    assert_eq!(
                        v,
                        oracle(d, r, out_zp),
                        "{} values, input {q} ({id}, {slope})",
                        x.len()
                    );
                }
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
        leaky_relu_layer(&mut x, 0, 0, identity, alpha);
        assert_eq!(x, [8, -2, -32, 127, 0]);
    }
}

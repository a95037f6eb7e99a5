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
/// [`LeakyTable`] built for this call, one of fewer is rescaled value by
/// value. The outputs are [`leaky_relu`]'s either way, bit for bit.
pub(crate) fn leaky_relu_layer(
    x: &mut [i8],
    in_zp: i32,
    out_zp: i32,
    identity: Requant,
    alpha: Requant,
) {
    if x.len() > LeakyTable::ENTRIES {
        LeakyTable::new(in_zp, out_zp, identity, alpha).apply(x);
        return;
    }
    leaky_relu(x, in_zp, out_zp, identity, alpha);
}

/// A leaky ReLU's output for each of the 256 int8 inputs (entry `q + 128`
/// holds input `q`'s), so a lookup gives [`leaky_relu`]'s output bit for
/// bit.
///
/// A leaky ReLU is a function of its one int8 input. Each value's own
/// rescale through TFLM's general `MultiplyByQuantizedMultiplier` takes
/// about 40 instructions on a Cortex-M4 (the novelty demo's two leaky
/// ReLUs, 3,504 values, took 180,000 of its 770,000 instructions per image);
/// a layer of more values builds this table once per call, with the
/// rescale's short form where it is exact, and looks each value up, inside
/// the output stage of the layer before it where it can ([`Fused::Table`]). Built per call, it costs no memory outside the
/// forward pass (a Cortex-M4 agent holds two models in 64 KiB of RAM).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct LeakyTable([i8; LeakyTable::ENTRIES]);

impl LeakyTable {
    /// One entry per int8 value.
    pub(crate) const ENTRIES: usize = 256;

    /// The table of [`leaky_relu`] with these zero points and rescales.
    /// The int8 plan has checked that the zero points are int8 and the
    /// shifts in `-31..=30`; outside those ranges the entries are
    /// unspecified (the shifted inputs may wrap), but nothing panics.
    pub(crate) fn new(in_zp: i32, out_zp: i32, identity: Requant, alpha: Requant) -> Self {
        let mut t: [i8; Self::ENTRIES] = core::array::from_fn(|i| (i as i32 - 128) as i8);
        // The inputs below the input zero point take `alpha`, the others
        // `identity`: entries `..split` and `split..`.
        let split = (in_zp + 128).clamp(0, Self::ENTRIES as i32) as usize;
        let (below, rest) = t.split_at_mut(split);
        for (part, r) in [(below, alpha), (rest, identity)] {
            let Some(&first) = part.first() else {
                continue;
            };
            match ShortRescale::new(r) {
                Some(short) => short.fill(part, i32::from(first) - in_zp, out_zp),
                None => leaky_relu(part, in_zp, out_zp, identity, alpha),
            }
        }
        Self(t)
    }

    /// The output for input `q`.
    #[inline(always)]
    pub(crate) fn get(&self, q: i8) -> i8 {
        // `q + 128` is in 0..256, so the fallback is never taken.
        self.0
            .get((i32::from(q) + 128) as usize)
            .copied()
            .unwrap_or(q)
    }

    /// Every value of `x` replaced by its output.
    pub(crate) fn apply(&self, x: &mut [i8]) {
        for v in x {
            *v = self.get(*v);
        }
    }

    /// The address of input 0's entry (the middle of the table): an int8
    /// value, sign-extended, indexes it directly (`LDRSB t, [centre, t]`).
    #[cfg(all(target_arch = "arm", feature = "dsp"))]
    pub(crate) fn centre(&self) -> *const i8 {
        self.0.as_ptr().wrapping_add(128)
    }
}

/// TFLM's `MultiplyByQuantizedMultiplier` of an input `d` with `|d| <= 255`
/// (an int8 value less an int8 zero point), in the short form the output
/// stages use (`requant.rs`, `Prepared`): with `a = d * 2^left` and `|a| <
/// 2^30`, gemmlowp's rounding doubling high multiply is `floor((2 a M +
/// 2^31) / 2^32)` (one 32 x 32 -> 64-bit product and a shift), and the
/// rounding divide by `2^right` (`right >= 1`) is `(x + 2^(right - 1) +
/// (x >> 31)) >> right` (ties away from zero). Consecutive inputs step `2a`
/// by `2^(left + 1)`, so a table entry costs one multiply-accumulate, a few
/// adds and the clamp (about 14 instructions on a Cortex-M4, 40 through
/// the general form). `None` where `|a|` could reach `2^30` (a left shift
/// above 22), which takes the general form.
#[derive(Debug, Clone, Copy)]
struct ShortRescale {
    multiplier: i32,
    left: u32,
    right: u32,
}

impl ShortRescale {
    fn new(r: Requant) -> Option<Self> {
        (r.shift <= 22).then_some(Self {
            multiplier: r.multiplier,
            left: r.shift.max(0) as u32,
            right: (-r.shift).clamp(0, 31) as u32,
        })
    }

    /// `out[i]` = the rescale of `d = first + i` (an input less the input
    /// zero point: consecutive, all of one sign, `|d| <= 255`), plus
    /// `out_zp`, clamped to int8.
    fn fill(&self, out: &mut [i8], first: i32, out_zp: i32) {
        // 2a for each input, stepped (|2a| < 2^31: no overflow while used).
        let step = 2i32 << self.left;
        let mut a2 = (first << self.left) << 1;
        let m = i64::from(self.multiplier);
        let high = |a2: i32| ((i64::from(a2) * m + (1 << 31)) >> 32) as i32;
        let int8 = |y: i32| y.wrapping_add(out_zp).clamp(-128, 127) as i8;
        if self.right == 0 {
            for v in out {
                *v = int8(high(a2));
                a2 = a2.wrapping_add(step);
            }
        } else {
            let (nudge, right) = (1i32 << (self.right - 1), self.right);
            for v in out {
                // |x| <= |a| < 2^30: the adds do not overflow.
                let x = high(a2);
                *v = int8(x.wrapping_add(nudge).wrapping_add(x >> 31) >> right);
                a2 = a2.wrapping_add(step);
            }
        }
    }
}

/// The activation a layer's output stage applies to each int8 output as it
/// writes it: the forward pass fuses a ReLU, and a leaky ReLU on more than
/// 256 outputs, that directly follows a convolution or a dense layer on its
/// output quantisation into the layer, so its outputs are not read and
/// written a second time. The outputs are the separate activation's, bit
/// for bit.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Fused<'t> {
    /// Outputs below the floor are raised to it (a ReLU on the output's
    /// zero point); `i8::MIN` is no activation.
    Floor(i8),
    /// Every output mapped through a leaky ReLU's table.
    Table(&'t LeakyTable),
}

impl Fused<'_> {
    /// The activation of one output `q`.
    #[inline(always)]
    pub(crate) fn one(&self, q: i8) -> i8 {
        match self {
            Fused::Floor(f) => q.max(*f),
            Fused::Table(t) => t.get(q),
        }
    }

    /// The activation over already written outputs.
    pub(crate) fn apply(&self, x: &mut [i8]) {
        match self {
            Fused::Floor(f) if *f > i8::MIN => relu(x, i32::from(*f)),
            Fused::Floor(_) => {}
            Fused::Table(t) => t.apply(x),
        }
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
    fn the_table_is_the_per_value_leaky_relu_for_every_rescale() {
        // Every shift TFLM allows (the short form up to 22, the general one
        // above) on each side of the input zero point, multipliers at both ends of their range, zero, and
        // between, every input at zero points across int8 (the split of
        // the table moves with the input's), outputs that saturate.
        let multipliers = [0, 1 << 30, (1 << 30) + 1, 1_518_500_250, i32::MAX];
        let mut tables = 0;
        for shift in -31..=30 {
            for (i, &m) in multipliers.iter().enumerate() {
                let identity = Requant {
                    multiplier: m,
                    shift,
                };
                // Alpha's shift runs over all 62 in another order, so each
                // form (short, general) meets the other on the other side.
                let other = multipliers[(i + 2) % multipliers.len()];
                let alpha = Requant {
                    multiplier: other,
                    shift: (shift + 31) * 25 % 62 - 31,
                };
                for in_zp in [-128, -1, 0, 1, 37, 127] {
                    for out_zp in [-128, 0, 5, 127] {
                        let table = LeakyTable::new(in_zp, out_zp, identity, alpha);
                        let mut want = all_int8();
                        leaky_relu(&mut want, in_zp, out_zp, identity, alpha);
                        for (&q, &w) in all_int8().iter().zip(&want) {
                            assert_eq!(
                                table.get(q),
                                w,
                                "q {q} zp {in_zp}/{out_zp} {identity:?} {alpha:?}"
                            );
                        }
                        tables += 1;
                    }
                }
            }
        }
        assert_eq!(tables, 62 * 5 * 6 * 4);
    }

    #[test]
    fn a_fused_activation_is_the_separate_one() {
        let identity = quantize_multiplier(0.6).unwrap();
        let alpha = quantize_multiplier(0.6 * 0.2).unwrap();
        let table = LeakyTable::new(-7, 3, identity, alpha);
        for act in [
            Fused::Floor(i8::MIN),
            Fused::Floor(-7),
            Fused::Table(&table),
        ] {
            let mut got = all_int8();
            act.apply(&mut got);
            let mut want = all_int8();
            match act {
                Fused::Floor(i8::MIN) => {}
                Fused::Floor(f) => relu(&mut want, i32::from(f)),
                Fused::Table(_) => leaky_relu(&mut want, -7, 3, identity, alpha),
            }
            assert_eq!(got, want, "{act:?}");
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

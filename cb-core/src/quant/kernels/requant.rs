//! The output stage of every int8 conv and dense kernel: one int32
//! accumulator to one int8 output with its channel's multiplier and shift.

#[cfg(all(target_arch = "arm", feature = "dsp"))]
use super::activation::Fused;
use crate::blob::Requant;
use crate::error::{Error, Result};
use crate::quant::fixed::multiply_by_quantized_multiplier;
#[cfg(target_arch = "x86_64")]
use crate::quant::fixed::multiply_by_quantized_multiplier_inlined;
use crate::quant::linear::QLinear;

/// `clamp(acc * M[channel] + out_zp, -128, 127)` with TFLM's rounding
/// ([`multiply_by_quantized_multiplier`]) and a saturating zero-point add.
pub(super) fn requant(acc: i32, lin: &QLinear<'_>, channel: usize) -> Result<i8> {
    let r = params(lin, channel)?;
    Ok(to_int8(
        multiply_by_quantized_multiplier(acc, r),
        lin.out_zp,
    ))
}

/// The multiplier and shift of `channel`.
#[inline]
pub(super) fn params(lin: &QLinear<'_>, channel: usize) -> Result<Requant> {
    Ok(Requant {
        multiplier: lin.multiplier.get(channel).ok_or(Error::KernelLength {
            what: "int8 requantisation multiplier",
        })?,
        shift: lin.shift.get(channel).ok_or(Error::KernelLength {
            what: "int8 requantisation shift",
        })?,
    })
}

/// [`requant`] before its int8 clamp ([`clamp_int8`]), with the channel's
/// parameters already read and the rescale inlined, for the AVX2 kernels'
/// output loops: the same arithmetic, from the same definitions. (They
/// clamp in a separate loop, which compiles to vector saturation instead of
/// a branch per output: saturated outputs are common and unpredictable.)
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) fn rescale(acc: i32, r: Requant, out_zp: i32) -> i32 {
    add_zero_point(multiply_by_quantized_multiplier_inlined(acc, r), out_zp)
}

/// One channel's output stage with its constants worked out once per layer:
/// [`requant`] bit for bit, in about a third of the instructions on the
/// Cortex-M4 where the shift is a right shift (every multiplier below 1,
/// which is what a layer's output scale gives in practice) and the layer's
/// accumulators are known to stay below `2^30` in magnitude (from its bias
/// and its number of taps).
///
/// The short form, for such a channel:
/// - gemmlowp's `SaturatingRoundingDoublingHighMul(a, M)`, a nudge of `2^30`
///   (or `1 - 2^30` for a negative product) then a division by `2^31`
///   truncating towards zero, equals `floor((a M + 2^30) / 2^31)` for either
///   sign (for `a M = -n < 0` both are `-floor((n + 2^30 - 1) / 2^31)`),
///   which is `floor((2a M + 2^31) / 2^32)`: one `SMMULR` of `2a` (exact for
///   `|a| < 2^30`) and `M`. Its saturating case (`a == M == i32::MIN`)
///   cannot occur.
/// - `RoundingDivideByPOT(x, e)` (round half away from zero) is `(x +
///   2^(e-1)) >> e` for `x >= 0` and `(x + 2^(e-1) - 1) >> e` for `x < 0`
///   (`e >= 1`), with no overflow since `|x| < 2^30`; `e = 0` is `x`.
#[cfg(any(all(target_arch = "arm", feature = "dsp"), test))]
#[derive(Debug, Clone, Copy)]
pub(super) struct Prepared {
    multiplier: i32,
    /// The right shift, `0..=31`.
    right: u32,
    /// `2^(right - 1)`, or 0 for no shift.
    nudge: i32,
    /// -1 for a right shift (negative values round with one less), 0 for
    /// none.
    negative: i32,
    /// The channel's parameters where the short form does not apply (a left
    /// shift, an `i32::MIN` multiplier or possibly large accumulators).
    general: Option<Requant>,
    out_zp: i32,
}

/// The largest `|sum_i w[i] * (x[i] - zp)|` over `taps` terms: int8 weights
/// (at most 128 in magnitude) times int8 differences (at most 255), or
/// `None` if it does not fit a u64 (then no short form).
#[cfg(any(all(target_arch = "arm", feature = "dsp"), test))]
pub(super) fn sum_bound(taps: usize) -> Option<u64> {
    u64::try_from(taps).ok()?.checked_mul(128 * 255)
}

#[cfg(any(all(target_arch = "arm", feature = "dsp"), test))]
impl Prepared {
    /// The stage of a zero multiplier (every output the zero point 0): a
    /// placeholder for arrays filled with [`Prepared::new`].
    #[cfg(all(target_arch = "arm", feature = "dsp"))]
    pub(super) const ZERO: Self = Self {
        multiplier: 0,
        right: 0,
        nudge: 0,
        negative: 0,
        general: None,
        out_zp: 0,
    };

    /// Channel `channel` of `lin`, whose accumulator is its bias plus a sum
    /// of at most `bound` in magnitude ([`sum_bound`]).
    #[inline]
    pub(super) fn new(lin: &QLinear<'_>, channel: usize, bound: Option<u64>) -> Result<Self> {
        let r = params(lin, channel)?;
        let bias = lin.bias.get(channel).ok_or(Error::KernelLength {
            what: "int8 requantisation bias",
        })?;
        let small = bound
            .and_then(|b| b.checked_add(u64::from(bias.unsigned_abs())))
            .is_some_and(|b| b < 1 << 30);
        let short = small && r.shift <= 0 && r.multiplier != i32::MIN;
        let right = (-r.shift).clamp(0, 31) as u32;
        Ok(Self {
            multiplier: r.multiplier,
            right,
            nudge: if right == 0 { 0 } else { 1 << (right - 1) },
            negative: if right == 0 { 0 } else { -1 },
            general: (!short).then_some(r),
            out_zp: lin.out_zp,
        })
    }

    /// `out[i] = act(self.apply(bias + sums[i]))` over the shorter of the
    /// two (`act` a fused ReLU's floor or a leaky ReLU's table,
    /// `Fused::Floor(i8::MIN)` for none), with the stage's constants held in
    /// registers for the whole loop (out of line for that: inlined into the
    /// kernel, five of them were reloaded from the stack per output).
    #[cfg(all(target_arch = "arm", feature = "dsp"))]
    #[inline(never)]
    pub(super) fn apply_all(&self, bias: i32, sums: &[i32], out: &mut [i8], act: Fused<'_>) {
        let st = *self;
        if st.general.is_none() && st.right > 0 {
            st.short_dsp(bias, sums, out, act);
        } else if st.general.is_none() {
            for (o, &a) in out.iter_mut().zip(sums) {
                *o = act.one(to_int8(st.short(bias.wrapping_add(a)), st.out_zp));
            }
        } else {
            for (o, &a) in out.iter_mut().zip(sums) {
                *o = act.one(st.apply(bias.wrapping_add(a)));
            }
        }
    }

    /// [`Prepared::apply_all`]'s short form with a right shift (`right >=
    /// 1`, so `negative` is -1 and `(x >> 31) & negative` is `x >> 31`) as
    /// one loop of inline assembly: `SMMULR`, the rounding as two adds and
    /// an arithmetic shift, `QADD` of the zero point (the saturating add),
    /// `SSAT` (the int8 clamp), and then the activation: nothing, the
    /// floor's compare, or one `LDRSB` from the leaky ReLU's table indexed
    /// by the clamped value. 12 instructions per output, 13 with a table and
    /// 15 with a floor, where the compiler's loop took 19 (it kept the
    /// rounding as a conditional add and re-extended the floor and the
    /// clamped value every pass).
    #[cfg(all(target_arch = "arm", feature = "dsp"))]
    fn short_dsp(&self, bias: i32, sums: &[i32], out: &mut [i8], act: Fused<'_>) {
        let n = sums.len().min(out.len());
        if n == 0 || self.right == 0 || self.general.is_some() {
            return;
        }
        // One loop, with the activation's instructions or without them.
        macro_rules! stage {
            ($($act:literal,)* ; $($f:ident = $fv:expr)?) => {
                // SAFETY: each of the `n >= 1` passes reads one word of
                // `sums` and writes one byte of `out`, both at most `n` long;
                // with a table it reads the byte at `centre + t` for the
                // clamped `t` in [-128, 127], inside the table's 256 bytes
                // (`LeakyTable::centre`); only registers are written besides;
                // `subs` and `cmp` clobber the flags (QADD's Q flag is not
                // read).
                unsafe {
                    core::arch::asm!(
                        "2:",
                        "ldr {a}, [{s}], #4",
                        "add {a}, {a}, {b}",
                        "lsl {a}, {a}, #1",
                        "smmulr {a}, {a}, {m}",
                        "add {t}, {a}, {u}",
                        "add {t}, {t}, {a}, asr #31",
                        "asr {t}, {t}, {r}",
                        "qadd {t}, {t}, {z}",
                        "ssat {t}, #8, {t}",
                        $($act,)*
                        "strb {t}, [{o}], #1",
                        "subs {n}, {n}, #1",
                        "bne 2b",
                        s = inout(reg) sums.as_ptr() => _,
                        o = inout(reg) out.as_mut_ptr() => _,
                        n = inout(reg) n => _,
                        b = in(reg) bias,
                        m = in(reg) self.multiplier,
                        u = in(reg) self.nudge,
                        r = in(reg) self.right,
                        z = in(reg) self.out_zp,
                        $($f = in(reg) $fv,)?
                        a = out(reg) _,
                        t = out(reg) _,
                        options(nostack),
                    )
                }
            };
        }
        match act {
            Fused::Floor(i8::MIN) => stage!(;),
            Fused::Floor(floor) => {
                stage!("cmp {t}, {f}", "it lt", "movlt {t}, {f}", ; f = i32::from(floor))
            }
            Fused::Table(table) => stage!("ldrsb {t}, [{f}, {t}]", ; f = table.centre()),
        }
    }

    /// The short form (see the type's doc; `|acc| < 2^30`), before the zero
    /// point and the clamp.
    #[inline(always)]
    fn short(&self, acc: i32) -> i32 {
        let x = doubled_rounding_high_mul(acc.wrapping_shl(1), self.multiplier);
        (x.wrapping_add(self.nudge)
            .wrapping_add((x >> 31) & self.negative))
            >> self.right
    }

    /// The int8 output of accumulator `acc`.
    #[inline(always)]
    pub(super) fn apply(&self, acc: i32) -> i8 {
        let v = match self.general {
            None => self.short(acc),
            Some(r) => multiply_by_quantized_multiplier(acc, r),
        };
        to_int8(v, self.out_zp)
    }
}

/// `floor((a b + 2^31) / 2^32)`: ARM's `SMMULR`.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
#[inline(always)]
fn doubled_rounding_high_mul(a: i32, b: i32) -> i32 {
    let r: i32;
    // SAFETY: a register-only instruction of every ARMv7E-M core.
    unsafe {
        core::arch::asm!("smmulr {r}, {a}, {b}", r = lateout(reg) r, a = in(reg) a,
                         b = in(reg) b, options(pure, nomem, nostack, preserves_flags));
    }
    r
}

/// `floor((a b + 2^31) / 2^32)` (what `SMMULR` computes on ARM).
#[cfg(all(test, not(all(target_arch = "arm", feature = "dsp"))))]
#[inline(always)]
fn doubled_rounding_high_mul(a: i32, b: i32) -> i32 {
    ((i64::from(a) * i64::from(b) + (1 << 31)) >> 32) as i32
}

/// The zero point added (saturating) and the int8 clamp.
#[inline(always)]
fn to_int8(v: i32, out_zp: i32) -> i8 {
    clamp_int8(add_zero_point(v, out_zp))
}

/// The saturating zero-point add of the output stage.
#[inline(always)]
fn add_zero_point(v: i32, out_zp: i32) -> i32 {
    v.saturating_add(out_zp)
}

/// The int8 clamp of the output stage.
#[inline(always)]
pub(super) fn clamp_int8(v: i32) -> i8 {
    v.clamp(-128, 127) as i8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quant::kernels::testing::{Fixture, oracle};

    #[test]
    fn matches_the_oracle_per_channel_and_saturates() {
        // Channel 0 halves, channel 1 multiplies by 100 (saturates), channel 2
        // is the zero multiplier (everything maps to the zero point).
        let f = Fixture::new(&[], &[0, 0, 0], &[0.5, 100.0, 0.0], 0, -7);
        let lin = f.lin();
        for acc in [-100_000, -300, -3, -1, 0, 1, 3, 255, 300, 100_000] {
            for c in 0..3 {
                assert_eq!(
                    requant(acc, &lin, c).unwrap(),
                    oracle(i64::from(acc), f.requant(c), -7),
                    "acc {acc} channel {c}"
                );
            }
        }
        assert_eq!(requant(100_000, &lin, 1).unwrap(), 127);
        assert_eq!(requant(-100_000, &lin, 1).unwrap(), -128);
        assert_eq!(requant(12_345, &lin, 2).unwrap(), -7);
        // gemmlowp rounding: 3 * 0.5 = 1.5 -> 2, -3 * 0.5 = -1.5 -> -1.
        assert_eq!(requant(3, &lin, 0).unwrap(), 2 - 7);
        assert_eq!(requant(-3, &lin, 0).unwrap(), -1 - 7);
    }

    #[test]
    fn the_prepared_stage_is_the_reference_bit_for_bit() {
        // Right shifts of every size, a left shift (the general form), the
        // zero multiplier, and accumulators at and around every edge.
        let scales = [
            0.999, 0.5, 0.3, 1e-2, 3.7e-3, 1e-4, 6e-7, 1e-9, 4.2, 0.0, 0.75,
        ];
        let f = Fixture::new(&[], &[0; 11], &scales, 0, -3);
        let lin = f.lin();
        let mut g = crate::quant::kernels::testing::Int8s::new(5);
        let accs = crate::quant::kernels::testing::edge_accumulators(&mut g, 20_000);
        for (c, &scale) in scales.iter().enumerate() {
            // No bound: the general form everywhere.
            let p = Prepared::new(&lin, c, None).unwrap();
            assert!(p.general.is_some());
            for &acc in &accs {
                assert_eq!(p.apply(acc), requant(acc, &lin, c).unwrap(), "acc {acc}");
            }
            // The short form where it applies, on every accumulator it may
            // see (|acc| < 2^30).
            let p = Prepared::new(&lin, c, Some((1 << 30) - 1)).unwrap();
            assert_eq!(p.general.is_none(), scale < 1.0, "scale {scale}");
            for &acc in accs.iter().filter(|a| a.unsigned_abs() < 1 << 30) {
                assert_eq!(
                    p.apply(acc),
                    requant(acc, &lin, c).unwrap(),
                    "acc {acc} scale {scale}"
                );
            }
        }
        // The bound counts the bias.
        let f = Fixture::new(&[], &[1 << 20, -(1 << 20)], &[0.5, 0.5], 0, 0);
        let lin = f.lin();
        for c in 0..2 {
            let tight = (1u64 << 30) - (1 << 20);
            assert!(
                Prepared::new(&lin, c, Some(tight - 1))
                    .unwrap()
                    .general
                    .is_none()
            );
            assert!(
                Prepared::new(&lin, c, Some(tight))
                    .unwrap()
                    .general
                    .is_some()
            );
        }
        assert_eq!(sum_bound(72), Some(72 * 128 * 255));
        // A multiplier of i32::MIN (no quantiser writes one) takes the general form.
        let min = Requant {
            multiplier: i32::MIN,
            shift: -3,
        };
        let mut p = Prepared::new(&lin, 0, None).unwrap();
        p.general = Some(min);
        assert_eq!(
            p.apply(i32::MIN),
            to_int8(multiply_by_quantized_multiplier(i32::MIN, min), -3)
        );
    }

    /// `apply_all` (the assembly loop for right shifts, the Rust one
    /// otherwise) is `apply` per output, then the floor or the leaky
    /// ReLU's table.
    #[cfg(all(target_arch = "arm", feature = "dsp"))]
    #[test]
    fn apply_all_is_apply_per_output_then_the_activation() {
        extern crate std;
        use crate::quant::fixed::quantize_multiplier;
        use crate::quant::kernels::activation::LeakyTable;
        let scales = [0.999, 0.5, 0.3, 1e-2, 3.7e-3, 1e-4, 6e-7, 1e-9, 4.2, 0.0];
        let bias = [0, 12_345, -777, 1 << 20, -(1 << 20), 5, -5, 0, 99, -99];
        let mut g = crate::quant::kernels::testing::Int8s::new(11);
        let accs = crate::quant::kernels::testing::edge_accumulators(&mut g, 4_000);
        for out_zp in [-128, -3, 100] {
            let f = Fixture::new(&[], &bias, &scales, 0, out_zp);
            let lin = f.lin();
            let identity = quantize_multiplier(0.7).unwrap();
            let alpha = quantize_multiplier(0.7 * 0.2).unwrap();
            let table = LeakyTable::new(out_zp, 7, identity, alpha);
            for (c, &b) in bias.iter().enumerate() {
                let bound = (1u64 << 30) - 1 - u64::from(b.unsigned_abs());
                let p = Prepared::new(&lin, c, Some(bound)).unwrap();
                let sums: std::vec::Vec<i32> = accs
                    .iter()
                    .copied()
                    .filter(|a| u64::from(a.unsigned_abs()) <= bound)
                    .collect();
                let floors = [i8::MIN, -3, 0, 50, 127].map(Fused::Floor);
                for act in floors.into_iter().chain([Fused::Table(&table)]) {
                    let mut got = std::vec![0x55i8; sums.len()];
                    p.apply_all(b, &sums, &mut got, act);
                    for (i, (&a, &o)) in sums.iter().zip(&got).enumerate() {
                        let q = p.apply(b.wrapping_add(a));
                        let want = match act {
                            Fused::Floor(f) => q.max(f),
                            Fused::Table(t) => t.get(q),
                        };
                        assert_eq!(o, want, "zp {out_zp} c {c} {act:?} #{i} acc {a}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_zero_point_add_saturates_before_the_clamp() {
        let f = Fixture::new(&[], &[0], &[1.0], 0, 127);
        assert_eq!(requant(i32::MAX, &f.lin(), 0).unwrap(), 127);
        let f = Fixture::new(&[], &[0], &[1.0], 0, -128);
        assert_eq!(requant(i32::MIN, &f.lin(), 0).unwrap(), -128);
    }

    #[test]
    fn a_channel_past_the_tensors_is_a_kernel_length_error() {
        let f = Fixture::new(&[], &[0, 0], &[1.0, 1.0], 0, 0);
        assert_eq!(
            requant(1, &f.lin(), 2),
            Err(Error::KernelLength {
                what: "int8 requantisation multiplier"
            })
        );
    }
}

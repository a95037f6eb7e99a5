//! Test fixtures of the int8 kernels: a [`QLinear`] over owned little-endian
//! buffers, a deterministic generator, and the oracle for one output, TFLM's
//! requantisation applied to an exact (i64) accumulator.

extern crate std;

use crate::blob::Requant;
use crate::quant::fixed::{multiply_by_quantized_multiplier, quantize_multiplier};
use crate::quant::linear::{I32Le, QLinear};

/// Most weights and channels a fixture holds.
const MAX_WEIGHTS: usize = 16384;
const MAX_CHANNELS: usize = 64;

/// The tensors of one layer, owned, in the byte layout the blob has.
pub(crate) struct Fixture {
    weight: [u8; MAX_WEIGHTS],
    weights: usize,
    bias: [u8; 4 * MAX_CHANNELS],
    multiplier: [u8; 4 * MAX_CHANNELS],
    shift: [u8; 4 * MAX_CHANNELS],
    channels: usize,
    in_zp: i32,
    out_zp: i32,
}

impl Fixture {
    /// A layer with these int8 weights, one bias and one real output rescale
    /// per channel (as [`quantize_multiplier`] stores it), and zero points.
    pub fn new(weights: &[i8], bias: &[i32], scales: &[f64], in_zp: i32, out_zp: i32) -> Self {
        assert_eq!(bias.len(), scales.len());
        let mut f = Fixture {
            weight: [0; MAX_WEIGHTS],
            weights: weights.len(),
            bias: [0; 4 * MAX_CHANNELS],
            multiplier: [0; 4 * MAX_CHANNELS],
            shift: [0; 4 * MAX_CHANNELS],
            channels: bias.len(),
            in_zp,
            out_zp,
        };
        for (b, &w) in f.weight.iter_mut().zip(weights) {
            *b = w as u8;
        }
        for (c, (&b, &s)) in bias.iter().zip(scales).enumerate() {
            let r = quantize_multiplier(s).unwrap();
            f.bias[4 * c..4 * c + 4].copy_from_slice(&b.to_le_bytes());
            f.multiplier[4 * c..4 * c + 4].copy_from_slice(&r.multiplier.to_le_bytes());
            f.shift[4 * c..4 * c + 4].copy_from_slice(&r.shift.to_le_bytes());
        }
        f
    }

    /// The kernels' view of the fixture.
    pub fn lin(&self) -> QLinear<'_> {
        let n = 4 * self.channels;
        QLinear {
            weight: &self.weight[..self.weights],
            bias: I32Le::new(&self.bias[..n]),
            multiplier: I32Le::new(&self.multiplier[..n]),
            shift: I32Le::new(&self.shift[..n]),
            in_zp: self.in_zp,
            out_zp: self.out_zp,
        }
    }

    /// Weight `i` as a number.
    pub fn weight(&self, i: usize) -> i64 {
        i64::from(self.weight[i] as i8)
    }

    /// Bias of channel `c`.
    pub fn bias(&self, c: usize) -> i64 {
        i64::from(self.lin().bias.get(c).unwrap())
    }

    /// Requantisation of channel `c`.
    pub fn requant(&self, c: usize) -> Requant {
        let lin = self.lin();
        Requant {
            multiplier: lin.multiplier.get(c).unwrap(),
            shift: lin.shift.get(c).unwrap(),
        }
    }
}

/// The int8 output of an exact accumulator: TFLM's rescale, then the zero
/// point, then the int8 clamp (in i64, so nothing wraps or saturates early).
pub(crate) fn oracle(acc: i64, r: Requant, out_zp: i32) -> i8 {
    let acc = i32::try_from(acc).expect("test accumulators fit in i32");
    let y = i64::from(multiply_by_quantized_multiplier(acc, r)) + i64::from(out_zp);
    y.clamp(-128, 127) as i8
}

/// A deterministic stream of int8 values (a 32-bit LCG's high byte).
pub(crate) struct Int8s(u32);

impl Int8s {
    /// A stream from `seed`.
    pub fn new(seed: u32) -> Self {
        Self(seed)
    }

    /// The next value in `-127..=127` (weights are symmetric).
    pub fn weight(&mut self) -> i8 {
        self.int8().max(-127)
    }

    /// The next value in `-128..=127`.
    pub fn int8(&mut self) -> i8 {
        self.0 = self.0.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (self.0 >> 24) as u8 as i8
    }
}

/// Run `kernel` at every level this machine runs (the scalar kernel first):
/// all must return the same result and, when it is `Ok`, write the same
/// `out` (each level starts from a differently filled `out`, so one that
/// leaves an output unwritten disagrees). Returns that result.
pub(crate) fn at_every_level(
    out: &mut [i8],
    mut kernel: impl FnMut(crate::simd::Level, &mut [i8]) -> crate::Result<()>,
) -> crate::Result<()> {
    let mut first: Option<(crate::Result<()>, std::vec::Vec<i8>)> = None;
    for (i, level) in crate::simd::supported().enumerate() {
        out.fill(i as i8 * 37 - 50);
        let r = kernel(level, out);
        match &first {
            None => first = Some((r, out.to_vec())),
            Some((want, outs)) => {
                assert_eq!(r, *want, "{} vs the scalar kernel", level.name());
                if r.is_ok() {
                    assert_eq!(out, &outs[..], "{} vs the scalar kernel", level.name());
                }
            }
        }
    }
    first.map_or(Ok(()), |(r, _)| r)
}

/// Accumulators for the output-stage tests: every edge (the int32 limits,
/// `+-2^30`, around 0, 127 and 2^16), then `2 * n` pseudo-random words from
/// `g` (each, and each shifted right by 12).
pub(crate) fn edge_accumulators(g: &mut Int8s, n: usize) -> std::vec::Vec<i32> {
    let mut accs = std::vec![
        i32::MIN,
        i32::MIN + 1,
        -(1 << 30),
        -65_537,
        -255,
        -2,
        -1,
        0,
        1,
        2,
        127,
        65_536,
        1 << 30,
        i32::MAX - 1,
        i32::MAX,
    ];
    for _ in 0..n {
        let w = u32::from_le_bytes([g.int8(), g.int8(), g.int8(), g.int8()].map(|b| b as u8));
        accs.push(w as i32);
        accs.push((w as i32) >> 12);
    }
    accs
}

//! Integer-only Eq. (7) for cores without an FPU: the KL of the posterior from
//! `N(0, I)` from the int8 head outputs, in fixed point.
//!
//! Each head output `q` becomes a Q16.16 real `(q - zp) * scale` through a
//! [`Requant`] of `scale * 2^16` (exact to half a Q16 step, 7.6e-6). Everything
//! after that runs in Q30 with 64-bit integers (128-bit for squares):
//!
//! - `e^-t` (t >= 0): `t = k ln 2 + r`, `e^-t = 2^-k e^-r`, `e^-r` by a
//!   degree-12 Taylor polynomial on `r` in `[0, ln 2)` (truncation < 1e-12);
//! - `ln v`: `v = m 2^e` with `m` in `[1, 2)`, `ln m = 2 atanh((m - 1) / (m + 1))`
//!   by its odd series to `z^15` (truncation < 1e-8);
//! - `ln sigma = ln softplus(a)`: for `a <= 0`, with `y = e^a`, `softplus(a) =
//!   y g(y)` and `g(y) = ln(1 + y) / y` (a series in `y` for `y <= 1/2`), so
//!   `ln sigma = a + ln g(y)` stays accurate however small sigma is; for
//!   `a > 0`, `sigma = a + ln(1 + e^-a)`;
//! - the sum over dimensions of `0.5 (mu^2 + sigma^2 - 2 ln sigma - 1)`.
//!
//! The result is a Q16.16 number of nats. Against the f32 Eq. (7) on the same
//! dequantised inputs the error is at most about 1e-4 nats per dimension
//! (dominated by the Q16 input rounding), tested in `quant::tests`.
//!
//! A term is `(m(mu) + s(a)) / 2` with `m(mu) = mu^2` and `s(a) = sigma^2 - 2
//! ln sigma - 1`. The sigma pre-activation is one of 256 int8 values, so
//! [`FixedKl`] evaluates `s` (the series above, with their 64-bit divisions)
//! for all of them once, at load, and a bonus costs a squaring, a table
//! read and an add per dimension: on the Cortex-M4 the series took about
//! 200,000 instructions per frame, more than the compressor's
//! multiply-accumulates. [`kl_bonus`] is the same sum without the table (the
//! tests' oracle): the two agree bit for bit.

use crate::blob::{QParams, Requant};
use crate::error::{Error, Result};
use crate::quant::fixed::{multiply_by_quantized_multiplier, quantize_multiplier};

const Q: u32 = 30;
const ONE: i64 = 1 << Q;
/// ln 2 in Q30.
const LN2: i64 = 744_261_118;

/// A Q16.16 fixed-point number of nats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Q16(pub i64);

impl Q16 {
    /// As f32 (for reporting; the integer value is the result).
    pub fn to_f32(self) -> f32 {
        self.0 as f32 / 65536.0
    }
}

/// The fixed-point conversion of one head's int8 outputs to Q16.16 reals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ToQ16 {
    zero_point: i32,
    scale: Requant,
}

impl ToQ16 {
    /// From the head's quantisation (done once, at load).
    pub fn new(p: QParams) -> Result<Self> {
        let scale = quantize_multiplier(f64::from(p.scale) * 65536.0).ok_or(
            Error::InvalidQuantisation {
                reason: "a head scale is too large for Q16.16",
            },
        )?;
        Ok(Self {
            zero_point: p.zero_point,
            scale,
        })
    }

    /// `(q - zp) * scale` in Q16.16.
    pub fn apply(&self, q: i8) -> i32 {
        multiply_by_quantized_multiplier(i32::from(q) - self.zero_point, self.scale)
    }
}

fn mul(a: i64, b: i64) -> i64 {
    ((i128::from(a) * i128::from(b)) >> Q) as i64
}

/// `e^-t` in Q30 for `t >= 0` in Q30.
fn exp_neg(t: i64) -> i64 {
    let t = t.max(0);
    let k = t / LN2;
    let r = t - k * LN2;
    if k >= 62 {
        return 0;
    }
    // Horner: sum_{n=0}^{12} (-r)^n / n!.
    let mut acc = ONE;
    for n in (1..=12i64).rev() {
        acc = ONE - mul(acc, r) / n;
    }
    acc >> k
}

/// `ln v` in Q30 for `v > 0` in Q30.
fn ln(v: i64) -> i64 {
    if v <= 0 {
        return i64::MIN / 4;
    }
    let bits = 63 - i64::from(v.leading_zeros());
    let e = bits - i64::from(Q);
    let m = if e >= 0 { v >> e } else { v << -e };
    let z = ((m - ONE) << Q) / (m + ONE);
    let z2 = mul(z, z);
    let mut term = z;
    let mut sum = 0i64;
    for n in (1..=15i64).step_by(2) {
        sum += term / n;
        term = mul(term, z2);
    }
    e * LN2 + 2 * sum
}

/// `ln(1 + y) / y` in Q30 for `y` in `(0, 1]` (Q30).
fn ln1p_over(y: i64) -> i64 {
    if y <= ONE / 2 {
        // 1 - y/2 + y^2/3 - y^3/4 + ...; |y^n / (n + 1)| < 2^-30 by n = 26.
        let mut sum = 0i64;
        let mut term = ONE;
        for n in 0..28i64 {
            let t = term / (n + 1);
            sum += if n % 2 == 0 { t } else { -t };
            term = mul(term, y);
        }
        sum
    } else {
        (ln(ONE + y) << Q) / y
    }
}

/// `mu^2` in Q30 from `mu` in Q16.16: `((mu << 14)^2) >> 30`, which is
/// `mu^2 >> 2` exactly (no 128-bit product needed).
fn mu_part(mu: i32) -> i64 {
    let mu = i64::from(mu);
    (mu * mu) >> 2
}

/// `sigma^2 - 2 ln sigma - 1` in Q30, `sigma = softplus(a)`, from the sigma
/// pre-activation `a` in Q16.16.
fn sigma_part(a: i32) -> i64 {
    let a = i64::from(a) << (Q - 16);
    let (sigma_sq, ln_sigma) = if a <= 0 {
        let y = exp_neg(-a);
        let g = ln1p_over(y);
        let sigma = mul(y, g);
        (mul(sigma, sigma), a + ln(g))
    } else {
        let sigma = a + ln(ONE + exp_neg(a));
        (mul(sigma, sigma), ln(sigma))
    };
    sigma_sq - 2 * ln_sigma - ONE
}

/// One dimension's KL term in Q30 from `mu` and the sigma pre-activation
/// `a`, both Q16.16.
fn kl_term_q30(mu: i32, a: i32) -> i64 {
    (mu_part(mu) + sigma_part(a)) / 2
}

/// Q30 nats to Q16.16, rounding to nearest.
fn to_q16(total: i64) -> Q16 {
    Q16((total + (1 << 13)) >> 14)
}

/// `mu` and `pre` as pairs, or the length error.
fn pairs<'p>(mu: &'p [i8], pre: &'p [i8]) -> Result<impl Iterator<Item = (&'p i8, &'p i8)>> {
    if mu.len() != pre.len() {
        return Err(Error::LengthMismatch {
            expected: mu.len(),
            found: pre.len(),
        });
    }
    Ok(mu.iter().zip(pre))
}

/// Eq. (7) in fixed point from int8 `mu` and sigma pre-activations,
/// evaluating every term's series ([`FixedKl::bonus`] gives the same bits
/// from a table).
pub fn kl_bonus(mu: &[i8], mu_q: ToQ16, pre: &[i8], pre_q: ToQ16) -> Result<Q16> {
    let mut total = 0i64;
    for (&m, &a) in pairs(mu, pre)? {
        total = total.saturating_add(kl_term_q30(mu_q.apply(m), pre_q.apply(a)));
    }
    Ok(to_q16(total))
}

/// The fixed-point bonus of one compressor, with the sigma part of every
/// term tabulated over the 256 int8 sigma pre-activations (2 KiB, built
/// once, at load).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FixedKl {
    mu_q: ToQ16,
    /// `sigma_part` of pre-activation `q` at index `q as u8`.
    sigma: [i64; 256],
}

impl FixedKl {
    /// The table for the heads' quantisations.
    pub fn new(mu: QParams, sigma: QParams) -> Result<Self> {
        let pre_q = ToQ16::new(sigma)?;
        let mut table = [0i64; 256];
        for (i, t) in table.iter_mut().enumerate() {
            *t = sigma_part(pre_q.apply(i as u8 as i8));
        }
        Ok(Self {
            mu_q: ToQ16::new(mu)?,
            sigma: table,
        })
    }

    /// Eq. (7) from int8 `mu` and sigma pre-activations: [`kl_bonus`], bit
    /// for bit.
    pub fn bonus(&self, mu: &[i8], pre: &[i8]) -> Result<Q16> {
        let mut total = 0i64;
        for (&m, &a) in pairs(mu, pre)? {
            let s = self.sigma.get(usize::from(a as u8)).copied().unwrap_or(0);
            total = total.saturating_add((mu_part(self.mu_q.apply(m)) + s) / 2);
        }
        Ok(to_q16(total))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(x: i64) -> f64 {
        x as f64 / ONE as f64
    }

    #[test]
    fn exp_and_ln_are_accurate() {
        for i in 0..2000 {
            let t = i as f64 * 0.01;
            let got = f(exp_neg((t * ONE as f64) as i64));
            assert!((got - (-t).exp()).abs() < 3e-9, "exp(-{t}) = {got}");
        }
        for i in 1..4000 {
            let v = (i as f64 * 0.013 * ONE as f64) as i64;
            let got = f(ln(v));
            let want = f(v).ln();
            assert!((got - want).abs() < 2e-8, "ln {} = {got}, not {want}", f(v));
        }
        for i in 1..=100 {
            let y = (i as f64 / 100.0 * ONE as f64) as i64;
            let got = f(ln1p_over(y));
            let want = f(y).ln_1p() / f(y);
            assert!((got - want).abs() < 2e-8, "g({}) = {got}, not {want}", f(y));
        }
    }

    #[test]
    fn the_table_gives_the_series_bits_for_every_int8_pair() {
        let mu_all: [i8; 256] = core::array::from_fn(|i| i as u8 as i8);
        for (mu_scale, mu_zp, pre_scale, pre_zp) in [
            (0.05f32, 0, 0.1f32, -10),
            (0.31, 17, 0.02, 90),
            (1e-3, -128, 0.35, 127),
            (0.5, 3, 0.25, 0),
        ] {
            let mu = QParams {
                scale: mu_scale,
                zero_point: mu_zp,
            };
            let pre = QParams {
                scale: pre_scale,
                zero_point: pre_zp,
            };
            let table = FixedKl::new(mu, pre).unwrap();
            let (mq, pq) = (ToQ16::new(mu).unwrap(), ToQ16::new(pre).unwrap());
            for a in 0..=255u8 {
                let pre_all = [a as i8; 256];
                assert_eq!(
                    table.bonus(&mu_all, &pre_all).unwrap(),
                    kl_bonus(&mu_all, mq, &pre_all, pq).unwrap(),
                    "scales {mu_scale} / {pre_scale}, pre {a}"
                );
            }
        }
    }

    #[test]
    fn mu_part_is_the_q30_square() {
        for mu in [
            0i32,
            1,
            -1,
            3,
            65_536,
            -65_536,
            1 << 20,
            -(1 << 24),
            i32::MAX,
            i32::MIN,
        ] {
            let q30 = i64::from(mu) << (Q - 16);
            assert_eq!(mu_part(mu), mul(q30, q30), "mu {mu}");
        }
    }

    #[test]
    fn kl_term_matches_the_closed_form() {
        for mu in [-6.0f64, -1.0, 0.0, 0.3, 4.0] {
            for a in [-40.0f64, -12.0, -3.0, -0.5, 0.0, 0.7, 3.0, 9.0] {
                // The exact Q16.16 inputs the fixed-point path sees.
                let (mq, aq) = ((mu * 65536.0) as i32, (a * 65536.0) as i32);
                let (mu, a) = (f64::from(mq) / 65536.0, f64::from(aq) / 65536.0);
                let sp = if a > 0.0 {
                    a + (-a).exp().ln_1p()
                } else {
                    a.exp().ln_1p()
                };
                let ln_sigma = if a < -30.0 { a } else { sp.ln() };
                let want = 0.5 * (mu * mu + sp * sp - 2.0 * ln_sigma - 1.0);
                let got = f(kl_term_q30(mq, aq));
                assert!(
                    (got - want).abs() < 1e-6 * want.abs().max(1.0),
                    "mu {mu} a {a}: {got} vs {want}"
                );
            }
        }
    }
}

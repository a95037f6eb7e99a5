//! The Curiosity-Bottleneck novelty bonus: `KL[N(mu, diag sigma^2) || N(0, I)]`
//! with `sigma = softplus(pre-activation)`, Eq. (7) of the paper.
//!
//! # Numerical behaviour at the extremes
//!
//! With `a` the sigma pre-activation:
//!
//! - `softplus(a) = max(a, 0) + ln(1 + e^-|a|)` never overflows for finite `a`
//!   and equals `a` to f32 precision for `a > 17`.
//! - `ln sigma` is computed directly from `a` ([`ln_softplus`]), not as
//!   `ln(softplus(a))`: for `a < -20`, `ln sigma = a - e^a / 2` to f32
//!   precision, so the `-ln sigma^2` term stays finite (it grows like `-2a`) even
//!   where `sigma` itself underflows to 0 (`a < -103`). This is the exact KL;
//!   the authors' code instead floors it with `ln(1e-8 + sigma^2)`, which caps the
//!   term at `ln 1e8 = 18.4` per dimension once `sigma < 1e-4`.
//! - `sigma^2` overflows f32 when `a > 1.8e19`, and `mu^2` when `|mu| > 1.8e19`;
//!   the bonus is then infinite and [`kl_bonus`] callers report
//!   [`crate::Error::NonFiniteOutput`].

use crate::math;

/// `ln(1 + e^a)`, without overflow for any finite `a`.
#[inline]
pub fn softplus(a: f32) -> f32 {
    a.max(0.0) + math::ln_1p(math::exp(-a.abs()))
}

/// `ln(softplus(a))`, finite for every finite `a` (see the module docs).
#[inline]
pub fn ln_softplus(a: f32) -> f32 {
    if a < -20.0 {
        // softplus(a) = t - t^2/2 + ..., t = e^a < 2.1e-9, so
        // ln softplus(a) = a + ln(1 - t/2 + ...) = a - t/2 to f32 precision.
        a - 0.5 * math::exp(a)
    } else {
        math::ln(softplus(a))
    }
}

/// One latent dimension's share of the KL:
/// `0.5 * (mu^2 + sigma^2 - ln sigma^2 - 1)` with `sigma = softplus(a)`.
#[inline]
pub fn kl_term(mu: f32, a: f32) -> f32 {
    let sigma = softplus(a);
    0.5 * (mu * mu + sigma * sigma - 2.0 * ln_softplus(a) - 1.0)
}

/// `KL[N(mu, diag softplus(a)^2) || N(0, I)]`, summed over dimensions (nats).
///
/// `mu` and `pre_sigma` are zipped; extra elements of the longer one are ignored.
pub fn kl_bonus(mu: &[f32], pre_sigma: &[f32]) -> f32 {
    mu.iter().zip(pre_sigma).map(|(&m, &a)| kl_term(m, a)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closed form for a known sigma: 0.5 (mu^2 + s^2 - ln s^2 - 1).
    fn closed_form(mu: f64, sigma: f64) -> f64 {
        0.5 * (mu * mu + sigma * sigma - (sigma * sigma).ln() - 1.0)
    }

    /// Pre-activation that gives `sigma`: softplus^-1(s) = ln(e^s - 1).
    fn inverse_softplus(sigma: f64) -> f64 {
        sigma.exp_m1().ln()
    }

    #[test]
    fn standard_normal_posterior_has_zero_kl() {
        let a = inverse_softplus(1.0) as f32;
        let kl = kl_bonus(&[0.0; 8], &[a; 8]);
        assert!(kl.abs() < 1e-6, "kl = {kl}");
    }

    #[test]
    fn kl_matches_closed_form_over_a_grid() {
        for &mu in &[-3.0, -0.5, 0.0, 0.25, 2.0, 10.0] {
            for &sigma in &[0.01, 0.1, 0.5, 1.0, 1.5, 4.0, 20.0] {
                let a = inverse_softplus(sigma) as f32;
                let got = f64::from(kl_term(mu as f32, a));
                let want = closed_form(mu, sigma);
                let tol = 1e-5 * want.abs().max(1.0);
                assert!(
                    (got - want).abs() < tol,
                    "mu {mu} sigma {sigma}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn two_dimensions_add() {
        let a1 = inverse_softplus(0.5) as f32;
        let a2 = inverse_softplus(2.0) as f32;
        let got = f64::from(kl_bonus(&[1.0, -2.0], &[a1, a2]));
        let want = closed_form(1.0, 0.5) + closed_form(-2.0, 2.0);
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    }

    #[test]
    fn softplus_is_stable_at_the_extremes() {
        assert_eq!(softplus(1e30), 1e30);
        assert_eq!(softplus(100.0), 100.0);
        assert!(softplus(-100.0) > 0.0 && softplus(-100.0) < 1e-43);
        assert_eq!(softplus(-1e30), 0.0);
        assert!((softplus(0.0) - core::f32::consts::LN_2).abs() < 1e-7);
    }

    #[test]
    fn ln_softplus_is_finite_where_softplus_underflows() {
        assert_eq!(ln_softplus(-200.0), -200.0);
        assert_eq!(ln_softplus(-1e30), -1e30);
        // Continuity across the switch at -20 (f64 reference on both sides).
        for &a in &[-20.5f64, -20.0, -19.5] {
            let want = a.exp().ln_1p().ln();
            let got = f64::from(ln_softplus(a as f32));
            assert!(
                (got - want).abs() < 1e-5 * want.abs(),
                "a {a}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn kl_is_exact_for_tiny_sigma_not_floored() {
        // a = -50 -> sigma ~ 2e-22; -ln sigma^2 = 100 exactly to f32 precision.
        let got = kl_term(0.0, -50.0);
        assert!((got - 0.5 * (100.0 - 1.0)).abs() < 1e-4, "got {got}");
    }

    #[test]
    fn huge_pre_activation_overflows_to_infinity() {
        assert!(kl_term(0.0, 1e20).is_infinite());
        assert!(kl_term(1e20, 0.0).is_infinite());
    }
}

//! Scalar transcendental functions of the bonus: `libm` by default; with the
//! `micromath` feature, `micromath`'s faster approximate `exp`. Everything else
//! in the crate calls these, so the switch is in one place.
//!
//! Only `exp` is switched. Measured here over their working ranges, micromath's
//! `exp` has a relative error of at most 2.4e-3, but its `ln` an absolute error
//! of up to 0.118 (at 0.375), which would move the `-ln sigma^2` term of the KL
//! by up to 0.24 nats per latent dimension; `ln` and `ln_1p` therefore stay on
//! `libm` in both builds.

/// `e^x`.
#[inline]
pub fn exp(x: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        micromath::F32Ext::exp(x)
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::expf(x)
    }
}

/// Natural logarithm.
#[inline]
pub fn ln(x: f32) -> f32 {
    libm::logf(x)
}

/// `ln(1 + x)`, accurate for small `x`.
#[inline]
pub fn ln_1p(x: f32) -> f32 {
    libm::log1pf(x)
}

/// Round half away from zero (for quantisation; `f32::round` needs std).
#[inline]
pub fn round(x: f32) -> f32 {
    libm::roundf(x)
}

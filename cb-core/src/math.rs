//! Scalar transcendental functions of the bonus: `libm` by default, `micromath`'s faster
//! approximations with the `micromath` feature. Everything else in the crate
//! calls these, so the switch is in one place.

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
    #[cfg(feature = "micromath")]
    {
        micromath::F32Ext::ln(x)
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::logf(x)
    }
}

/// `ln(1 + x)`, accurate for small `x`.
#[inline]
pub fn ln_1p(x: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        // micromath has no log1p; below 1e-3 the cubic series is exact to f32.
        if x.abs() < 1e-3 {
            x - x * x * 0.5 + x * x * x * (1.0 / 3.0)
        } else {
            micromath::F32Ext::ln(1.0 + x)
        }
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::log1pf(x)
    }
}
